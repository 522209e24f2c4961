"""The engine's state: named kinds and statuses, the event bookkeeping, and the settings
and counters as NumPy records.

Everything here is shared by the event loop (``engine.loop``) and by the particle models
(``ase_needles.models``), which read a pair's relative state and store their pair
searches in the bookkeeping. Nothing here depends on a particular model.

Names instead of indices: an event's kind and a loop's outcome are ``IntEnum`` members
(numba compiles them to integer constants); the settings and counters are one-element
structured arrays (``SETTINGS``, ``COUNTERS``) whose fields numba reads and writes at
fixed offsets, as it did the integer-indexed vectors they replace (the paired A/B in
``docs/performance.md``, "The particle-model seam").
"""

import enum
from collections import namedtuple

import numpy as np
from numba import njit, types
from numba.extending import overload

from ..vec import JIT, add, axpy, row, sub


class EventKind(enum.IntEnum):
    """What a particle's collision slot holds (its cell crossing is kept apart)."""

    NO_EVENT = 0
    COLLISION = 1
    #: a pair search stopped undecided (``needle_kernels.MAX_SEARCH_STEPS``): go on
    RECHECK = 3
    #: nothing found up to the search horizon: predict again
    HORIZON = 4
    #: a wall contact (``engine.boundaries``); the partner slot holds ``-2 - face``
    WALL = 5


class PairStatus(enum.IntEnum):
    """Outcome of one pair prediction (``pair_time``)."""

    #: rejected before any contact search (or a sphere pair: no search to count)
    REJECTED = 0
    #: a contact search ran
    SEARCHED = 1
    #: a contact search stopped undecided at the time returned (no contact before it)
    UNDECIDED = 2


class Status(enum.IntEnum):
    """Why ``advance`` returned."""

    #: every particle synchronised to the stop time, which became the clock's zero
    REACHED_TIME = 0
    #: synchronised to the time of the collision that reached the count
    REACHED_COLLISIONS = 1
    #: the event budget is spent; the state is consistent but not synchronised
    EVENT_BUDGET = 2
    #: nothing will ever happen and the stop time is infinite
    NO_MORE_EVENTS = 3


#: Settings of one engine, read and written by the loop and by the dynamics class.
#:
#: - ``collision_time``: the TC model's ``t_c`` when it was set; with ``tc_energy`` > 0 it
#:   is scaled as ``sqrt(tc_energy / energy)`` (the adaptive model);
#: - ``graze``: smallest step of the needle contact search, relative;
#: - ``energy``: the kinetic energy, tracked through the loss of every collision;
#: - ``ca_steps``, ``ca_switch``: the needle search's first stage (speed only; kept as
#:   settings so that ``benchmarks/trade.py`` can measure them);
#: - ``horizon``: search horizon of full predictions, scaled as
#:   ``sqrt(horizon_energy / energy)``; 0: none;
#: - ``event_time``: time of the last processed event on the clock;
#:   ``sync_time``: the time the last synchronisation moved the clock's zero by.
SETTINGS = np.dtype([
    ("collision_time", np.float64), ("graze", np.float64), ("tc_energy", np.float64),
    ("energy", np.float64), ("ca_steps", np.int64), ("ca_switch", np.float64),
    ("horizon", np.float64), ("horizon_energy", np.float64), ("event_time", np.float64),
    ("sync_time", np.float64),
], align=True)

#: Event statistics since the engine was built (``collisions`` includes a resumed run's).
COUNTERS = np.dtype([
    ("collisions", np.int64), ("events", np.int64), ("crossings", np.int64),
    ("invalidated", np.int64), ("tc_elastic", np.int64), ("search_failures", np.int64),
    ("pair_tests", np.int64), ("pair_searches", np.int64), ("horizons", np.int64),
    ("wall_collisions", np.int64),
], align=True)

#: The event bookkeeping: the box and its linked cells, each particle's pending events,
#: its last collision, the tournament tree, the periodic images it has crossed into
#: (``image``, ``(n, 3)`` integers), the settings and counters (one-element records),
#: and the scratch space of a needle prediction (``scan_*``: the pairs waiting for their
#: search, see ``models.needles.finish_scan``).
Book = namedtuple(
    "Book",
    [
        "box", "ncell", "cell_size", "cell", "head", "nxt", "prv",
        "coll_time", "coll_kind", "coll_partner", "coll_pcount", "cross_time", "cross_dir",
        "coll_count", "tlast", "last_partner", "last_side", "tree", "tree_time", "image",
        "counters", "settings", "scan_n", "scan_idx", "scan_order", "scan_val",
    ],
)


def image_position(shift):
    """The position part of an image shift: ``shift`` itself (three numbers), or the
    first three of a sliding image's four (compiled only)."""


def image_velocity(v, shift):
    """The velocity ``v`` of the image ``shift``: ``v`` itself for a shift of three
    numbers (the periodic images), ``v + shift[3] e_x`` for a sliding image across a
    Lees-Edwards face (``engine.boundaries``; compiled only)."""


def _same_shift(shift):
    return shift


def _position_of_four(shift):
    return (shift[0], shift[1], shift[2])


def _same_velocity(v, shift):
    return v


def _sliding_velocity(v, shift):
    return (v[0] + shift[3], v[1], v[2])


def _four(shift):
    return isinstance(shift, types.BaseTuple) and len(shift) == 4


@overload(image_position, jit_options={**JIT, "forceinline": True})
def _ov_image_position(shift):
    return _position_of_four if _four(shift) else _same_shift


@overload(image_velocity, jit_options={**JIT, "forceinline": True})
def _ov_image_velocity(v, shift):
    return _sliding_velocity if _four(shift) else _same_velocity


@njit(**JIT)
def relative(p, i, j, shift, now):
    """Position of ``i`` relative to ``j``'s image ``+shift``, and relative velocity, at
    ``now`` (``i`` is at ``now``, ``j`` is moved there in the arithmetic only); and how
    far ``j`` was moved.

    ``shift``: three numbers (a periodic image), or four across a Lees-Edwards face
    (``engine.boundaries``): the image's position shift at ``now`` and its velocity
    along x, ``+-shear_rate L_y``, with which the shift grows, so the pair's relative
    motion in free flight is that of the image."""
    dtj = now - p.tref[j]
    vj = row(p.vel, j)
    rj = add(axpy(dtj, vj, row(p.pos, j)), image_position(shift))
    return sub(row(p.pos, i), rj), sub(row(p.vel, i), image_velocity(vj, shift)), dtj


@njit(**JIT)
def minimum_image(bk, x):
    """Displacement ``x`` under the minimum-image convention of the orthorhombic box.

    ``np.rint``, not ``np.round``: the same instruction (round half to even), but numba's
    ``np.round`` also compiles its branch for other numbers of decimals (0.6 s cold)."""
    b = bk.box
    return (x[0] - b[0] * np.rint(x[0] / b[0]), x[1] - b[1] * np.rint(x[1] / b[1]),
            x[2] - b[2] * np.rint(x[2] / b[2]))


def carve(specs, align=64):
    """Arrays carved out of one buffer, each starting on an ``align``-byte boundary.

    Parameters
    ----------
    specs : dict
        ``name: (shape, dtype, fill)``.

    Returns
    -------
    dict
        ``name: array``, C-contiguous (the compiled code sees ordinary arrays).

    Why one buffer: every event touches a random particle's entries in a dozen arrays,
    and in separate allocations of a few MB each those sit on 4 KiB pages (TLB misses on
    top of the cache misses). numpy advises transparent huge pages for allocations of
    4 MiB and more, so one buffer holding them all may get 2 MiB pages; whether the
    kernel grants them depends on the system (on the reference machine, with THP in
    ``madvise`` mode, it did not measurably: the buffer alone gained 2-5% at
    ``N = 2 10**5`` spheres).
    """
    offsets, total = {}, 0
    for name, (shape, dtype, _) in specs.items():
        total = -(-total // align) * align
        offsets[name] = total
        total += int(np.prod(shape)) * np.dtype(dtype).itemsize
    raw = np.empty(total + align, np.uint8)
    start = -raw.ctypes.data % align
    out = {}
    for name, (shape, dtype, fill) in specs.items():
        size = int(np.prod(shape)) * np.dtype(dtype).itemsize
        o = start + offsets[name]
        a = raw[o:o + size].view(dtype).reshape(shape)
        a[...] = fill
        out[name] = a
    return out

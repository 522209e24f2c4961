"""Boundaries of the box: what the faces do, resolved when numba compiles the loop.

A boundary is a small named tuple handed to the compiled loop next to the collision law
(``ase_needles.laws``): its type decides, when numba compiles ``engine.loop.advance`` for
a scene, which code the loop runs at the faces of the box, so a periodic scene compiles
no wall arithmetic at all (``docs/walls.md``).

- ``Periodic()``: every direction periodic, the loop as it was before boundaries were a
  type (checked bit for bit by ``benchmarks/trajectory_digest.py`` and timed by
  ``benchmarks/ab.py``, ``docs/performance.md``);
- ``Walls(kind, restitution, temperature, rng)``: per face ``f = 2 k + upper`` (``k``
  the axis, ``upper`` 0 for the face at 0 and 1 for the face at the box length) its
  ``kind`` (``OPEN``: periodic, ``HARD``: a flat hard wall of restitution
  ``restitution[f]``, ``THERMAL``: a particle leaves it with velocities drawn at
  ``temperature[f]``), and one random stream per face (``rng[f]``, splitmix64). Both
  faces of an axis are open or both walled.

What the loop asks of a boundary (all compile-time dispatched here):

- ``has_walls(boundary)``: a constant; the loop's wall code is behind it;
- ``neighbour_cell(boundary, k, c, d, n, length)``: the cell ``c + d`` along axis ``k``,
  the image shift across the face, and whether it exists (not across a wall);
- ``face_open(boundary, k, step)``: whether a particle leaving the last cell in
  direction ``step`` crosses into the periodic image (no cell crossing through a wall);
- the particle model's ``wall_time`` and ``wall_collide`` (``engine.hooks``).

- ``LeesEdwards(shear_rate, state, virial)``: every direction periodic, the images
  across the gradient faces (``y``) sliding along the flow (``x``) at ``shear_rate L_y``
  (uniform shear flow, sliding-brick boundaries; ``docs/lees_edwards.md``). ``state``
  holds the box offset at the clock's zero, reduced into ``[0, L_x)``, and the whole
  box lengths it has turned by (``OFFSET``, ``TURNS``);
  ``virial`` the running sum ``sum r_ij (x) Delta p_i`` over collisions (``3 x 3``).

What the shear adds (compile-time constants or no-ops for the other boundaries):
``is_sheared`` (and ``sheared``, the same as an argument whose type numba prunes
on), ``shear_frame`` (the offset now, its whole turns and the image's velocity),
``flow_velocity`` (the streaming velocity at a height, which an Andersen thermostat
draws about), ``add_virial`` and ``shift_clock`` (the offset carried across a
synchronisation).

A new boundary is a named tuple, its answers to the three functions above, and
``register``.
"""

import math
from collections import namedtuple
from dataclasses import dataclass

import numpy as np
from numba import njit, types
from numba.extending import overload

from ..vec import JIT

#: every direction periodic (today's behaviour)
Periodic = namedtuple("Periodic", [])
#: walls at the faces of non-periodic directions (fields: see the module's docstring)
Walls = namedtuple("Walls", ["kind", "restitution", "temperature", "rng"])
#: sliding-brick periodic boundaries of uniform shear (fields: see the module's docstring)
LeesEdwards = namedtuple("LeesEdwards", ["shear_rate", "state", "virial"])
#: the entries of ``LeesEdwards.state``: the offset at the clock's zero in ``[0, L_x)``,
#: and how many whole ``L_x`` the offset has turned by (a float holding an integer)
OFFSET = 0
TURNS = 1

#: the kinds of a face in ``Walls.kind``
OPEN = 0
HARD = 1
THERMAL = 2


@dataclass(frozen=True)
class BoundarySpec:
    """A registered boundary: its tuple class and whether it has walls."""

    cls: type
    walls: bool
    sheared: bool = False


_BOUNDARIES = {}


def register(cls, walls, sheared=False):
    """Register a boundary tuple ``cls``; ``walls``: whether the loop runs its wall code,
    ``sheared``: its Lees-Edwards code."""
    _BOUNDARIES[cls] = BoundarySpec(cls, bool(walls), bool(sheared))


register(Periodic, walls=False)
register(Walls, walls=True)
register(LeesEdwards, walls=False, sheared=True)


def boundary_of_type(numba_type):
    """The ``BoundarySpec`` of a boundary's numba type (at compile time)."""
    if (isinstance(numba_type, types.BaseNamedTuple)
            and numba_type.instance_class in _BOUNDARIES):
        return _BOUNDARIES[numba_type.instance_class]
    raise TypeError(f"not a registered boundary: {numba_type}")


def has_walls(boundary):
    """Whether ``boundary`` has walls: a compile-time constant (compiled only)."""


def neighbour_cell(boundary, k, c, d, n, length):
    """``(cell, shift, exists)`` of the cell ``c + d`` along axis ``k`` (compiled only)."""


def face_open(boundary, k, step):
    """Whether the face of axis ``k`` in direction ``step`` (+1 up, -1 down) is periodic
    (compiled only)."""


#: the boundary's answers are inlined by LLVM (``engine.hooks.FORCE_INLINE``), where a
#: periodic boundary's constants fold away: numba's own inlining of them warned
#: (``NumbaIRAssumptionWarning``) and typed them again in every caller
_INLINE = {**JIT, "forceinline": True}


def _true(boundary):
    return True


def _false(boundary):
    return False


def _periodic_neighbour(boundary, k, c, d, n, length):
    # the same arithmetic as the loop had before boundaries were a type
    x = c + d
    if x < 0:
        return x + n, -length, True
    if x >= n:
        return x - n, length, True
    return x, 0.0, True


def _walled_neighbour(boundary, k, c, d, n, length):
    x = c + d
    if x < 0:
        if boundary.kind[2 * k] != OPEN:
            return 0, 0.0, False
        return x + n, -length, True
    if x >= n:
        if boundary.kind[2 * k + 1] != OPEN:
            return 0, 0.0, False
        return x - n, length, True
    return x, 0.0, True


def _periodic_face(boundary, k, step):
    return True


def _walled_face(boundary, k, step):
    return boundary.kind[2 * k + (1 if step > 0 else 0)] == OPEN


@overload(has_walls, jit_options=_INLINE)
def _ov_has_walls(boundary):
    return _true if boundary_of_type(boundary).walls else _false


@overload(neighbour_cell, jit_options=_INLINE)
def _ov_neighbour_cell(boundary, k, c, d, n, length):
    return _walled_neighbour if boundary_of_type(boundary).walls else _periodic_neighbour


@overload(face_open, jit_options=_INLINE)
def _ov_face_open(boundary, k, step):
    return _walled_face if boundary_of_type(boundary).walls else _periodic_face


def is_sheared(boundary):
    """Whether ``boundary`` is Lees-Edwards: a compile-time constant (compiled only)."""


def sheared(boundary):
    """``boundary`` if it is Lees-Edwards, else ``None`` (compiled only).

    For a compiled function's argument: numba drops a branch on ``arg is not None`` for
    an argument typed ``None`` before it types the function (its dead-branch pruning),
    and none on ``is_sheared(boundary)``, a call, whose branches it types and lowers
    even where LLVM then removes them. ``engine.loop._predict`` takes it so: for every
    other boundary the face scan across a Lees-Edwards face (one more copy of the pair
    search, with four-number image shifts and so a second compilation of the model's
    ``pair_time``) is not compiled at all (``docs/performance.md``, "Cold start")."""


def shear_frame(boundary, bk, now):
    """``(offset, turns, image_velocity)`` at ``now``: the box offset reduced into
    ``[0, L_x)``, the whole ``L_x`` it has turned by (the unreduced offset is ``offset +
    turns L_x``), and ``shear_rate L_y``, the flow velocity of the image above relative
    to the box; ``(0.0, 0, 0.0)`` without shear (compiled only)."""


def flow_velocity(boundary, bk, y):
    """The streaming velocity along x of uniform shear flow at height ``y`` of the
    primary box, ``shear_rate (y - L_y/2)`` (``docs/lees_edwards.md``), the convention of
    ``add_shear_profile`` and of the peculiar velocities; ``0.0`` without shear
    (compiled only)."""


def add_virial(boundary, r, dp):
    """Add ``r (x) dp`` to the running collision virial (compiled only; nothing without
    shear)."""


def shift_clock(boundary, bk, t):
    """Carry the box offset across a synchronisation to ``t`` (the clock's new zero;
    compiled only; nothing without shear)."""


def image_shift(boundary, sx, sy, sz):
    """The image shift the pair searches take for a cell ``(sx, sy, sz)`` away: those
    three numbers, or under Lees-Edwards four, the image's velocity along x (0 off the
    gradient faces) last, so that every shift of a sheared scan has one type (compiled
    only)."""


def _three(boundary, sx, sy, sz):
    return (sx, sy, sz)


def _four(boundary, sx, sy, sz):
    return (sx, sy, sz, 0.0)


def _offset_at(boundary, bk, now):
    lx = bk.box[0]
    u = boundary.shear_rate * bk.box[1]
    d = boundary.state[OFFSET] + u * now
    k = math.floor(d / lx)
    d -= k * lx
    # round-off at the seam: keep the offset in [0, L_x)
    if d >= lx:
        d -= lx
        k += 1
    elif d < 0.0:
        d += lx
        k -= 1
    return d, int(boundary.state[TURNS]) + int(k), u


def _no_frame(boundary, bk, now):
    return 0.0, 0, 0.0


def _flow_at(boundary, bk, y):
    return boundary.shear_rate * (y - 0.5 * bk.box[1])


def _no_flow(boundary, bk, y):
    return 0.0


def _add_virial(boundary, r, dp):
    w = boundary.virial
    for a in range(3):
        for b in range(3):
            w[a, b] += r[a] * dp[b]


def _no_virial(boundary, r, dp):
    pass


_offset_jit = njit(**_INLINE)(_offset_at)


def _shift_clock(boundary, bk, t):
    d, k, _ = _offset_jit(boundary, bk, t)
    boundary.state[OFFSET] = d
    boundary.state[TURNS] = float(k)


def _no_shift(boundary, bk, t):
    pass


@overload(image_shift, jit_options=_INLINE)
def _ov_image_shift(boundary, sx, sy, sz):
    return _four if boundary_of_type(boundary).sheared else _three


@overload(is_sheared, jit_options=_INLINE)
def _ov_is_sheared(boundary):
    return _true if boundary_of_type(boundary).sheared else _false


def _none(boundary):
    return None


def _same(boundary):
    return boundary


@overload(sheared, jit_options=_INLINE)
def _ov_sheared(boundary):
    return _same if boundary_of_type(boundary).sheared else _none


@overload(shear_frame, jit_options=_INLINE)
def _ov_shear_frame(boundary, bk, now):
    return _offset_at if boundary_of_type(boundary).sheared else _no_frame


@overload(flow_velocity, jit_options=_INLINE)
def _ov_flow_velocity(boundary, bk, y):
    return _flow_at if boundary_of_type(boundary).sheared else _no_flow


@overload(add_virial, jit_options=_INLINE)
def _ov_add_virial(boundary, r, dp):
    return _add_virial if boundary_of_type(boundary).sheared else _no_virial


@overload(shift_clock, jit_options=_INLINE)
def _ov_shift_clock(boundary, bk, t):
    return _shift_clock if boundary_of_type(boundary).sheared else _no_shift


def lees_edwards(shear_rate, offset=0.0, box_x=None, virial=None):
    """A ``LeesEdwards`` boundary of ``shear_rate`` whose box offset is ``offset`` now
    (unreduced; reduced here into ``[0, box_x)`` with its whole turns kept) and whose
    collision virial starts at ``virial`` (9 numbers or ``3 x 3``; default zero)."""
    state = np.zeros(2)
    if box_x is not None:
        turns = math.floor(offset / box_x)
        state[OFFSET] = offset - turns * box_x
        if state[OFFSET] >= box_x:
            state[OFFSET] -= box_x
            turns += 1
        state[TURNS] = float(turns)
    else:
        state[OFFSET] = offset
    w = np.zeros((3, 3)) if virial is None else np.array(virial, dtype=np.float64
                                                         ).reshape(3, 3)
    return LeesEdwards(float(shear_rate), state, w)


def box_offset(boundary, box_x, now=0.0, box_y=None):
    """The unreduced box offset of a ``LeesEdwards`` boundary ``now`` after its clock's
    zero (``box_y`` needed when ``now`` is not 0)."""
    d = boundary.state[OFFSET] + boundary.state[TURNS] * box_x
    return float(d + (boundary.shear_rate * box_y * now if now else 0.0))


# ---------------------------------------------------------------------------------------
# random draws of the thermal walls: one splitmix64 stream per face (Steele, Lea & Flood,
# OOPSLA 2014), kept in ``Walls.rng`` so that a run is reproducible from its seeds and
# carries on across a rebuilt engine

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)


@njit(**JIT)
def next_bits(state, f):
    """The next 64 random bits of stream ``f`` of ``state`` (uint64 array)."""
    z = state[f] + _GOLDEN
    state[f] = z
    z = (z ^ (z >> np.uint64(30))) * _MIX1
    z = (z ^ (z >> np.uint64(27))) * _MIX2
    return z ^ (z >> np.uint64(31))


@njit(**JIT)
def uniform(state, f):
    """A uniform number in the open interval (0, 1) from stream ``f``."""
    return (float(next_bits(state, f) >> np.uint64(11)) + 0.5) * (1.0 / 9007199254740992.0)


@njit(**JIT)
def gaussian(state, f):
    """A standard normal number from stream ``f`` (Box-Muller, one of the pair)."""
    r = math.sqrt(-2.0 * math.log(uniform(state, f)))
    return r * math.cos(2.0 * math.pi * uniform(state, f))


@njit(**JIT)
def flux_speed(state, f):
    """``zeta >= 0`` of density ``zeta exp(-zeta^2/2)``: the normal speed, in units of
    ``sqrt(T/m)``, of the particles that cross a plane in a Maxwellian gas."""
    return math.sqrt(-2.0 * math.log(uniform(state, f)))


def seed_streams(seeds):
    """The ``Walls.rng`` state (uint64, one per face) from six seeds (``None``: from the
    operating system's entropy)."""
    out = np.zeros(6, np.uint64)
    for f, seed in enumerate(seeds):
        ss = np.random.SeedSequence(seed)
        out[f] = np.uint64(ss.generate_state(1, np.uint64)[0])
    return out


__all__ = ["Periodic", "Walls", "LeesEdwards", "OFFSET", "TURNS", "is_sheared",
           "shear_frame", "flow_velocity", "image_shift", "add_virial",
           "shift_clock",
           "lees_edwards",
           "box_offset", "OPEN", "HARD", "THERMAL", "register", "has_walls",
           "neighbour_cell", "face_open", "boundary_of_type", "uniform", "gaussian",
           "flux_speed", "seed_streams"]

"""The event engine: exact event-driven dynamics of hard needles or spheres.

Design (see ``shared/docs/engine-notes.md``):

- State is a structure of NumPy arrays: a ``Needles`` or ``Spheres`` named tuple for the
  particles and a ``Book`` for the event bookkeeping. The kernels are chosen by the type of
  the particle tuple when numba compiles the loop (``numba.extending.overload``), so a
  sphere scene carries no rotation state and runs no needle code, and there is no branch
  on the kind of particle inside the loop.
- Lubachevsky's stratagem: every particle keeps its state at its own time ``tref`` and is
  moved to the current time only when it takes part in an event.
- One pending event per particle (its earliest collision or cell crossing), a complete
  binary tournament tree over particles for the earliest of all, and invalidation by
  per-particle collision counters: ``O(log N)`` per event and no stale events in the tree.
- Linked cells at least as large as the interaction range; a particle's prediction looks
  at the 27 cells around it only up to its own next cell crossing, when it predicts again.
- Needles search a few mean free times ahead only (``search_horizon``), and a prediction
  searches its pairs in the order of the earliest time each could touch
  (``finish_scan``), so that the first contact found cuts the other searches short.
- Times are offsets from a clock that is reset at every sampling point (``synchronise``),
  so long runs do not lose precision in the time variable.
- Memory: every event touches a random particle, so the costs that grow with ``N`` are
  cache misses. Large scenes are relabelled along a Morton curve of the cells (neighbours
  get nearby labels; ``EventEngine.order`` keeps the caller's order for the outside), a
  sphere's ``pos``, ``tref``, ``vel`` and ``diameter`` share one cache line, all arrays
  live in one buffer, and the loads of a prediction's cells, of the tree
  path it will update and of the likely next event are issued ahead (``vec.prefetch``),
  so that their misses overlap instead of queueing behind mispredicted loop exits.
- The loop (``advance``) runs inside numba and returns a status code, never raises.
"""

import math
from collections import namedtuple

import numpy as np
from numba import njit, types
from numba.extending import overload

from . import needle_kernels as nk
from . import sphere_kernels as sk
from .vec import JIT, add, axpy, dot, prefetch, row, store, sub

Needles = namedtuple(
    "Needles", ["pos", "vel", "tref", "axis", "angular_velocity", "length", "mass", "inertia"]
)
Spheres = namedtuple("Spheres", ["pos", "vel", "tref", "diameter", "mass"])
Book = namedtuple(
    "Book",
    [
        "box", "ncell", "cell_size", "cell", "head", "nxt", "prv",
        "coll_time", "coll_kind", "coll_partner", "coll_pcount", "cross_time", "cross_dir",
        "coll_count", "tlast", "last_partner", "last_side", "tree", "tree_time", "counters",
        "params", "scan_n", "scan_idx", "scan_order", "scan_val",
        "now",
    ],
)

# kinds of a particle's collision slot (its cell crossing is kept apart)
NO_EVENT = 0
COLLISION = 1
RECHECK = 3  # a pair search stopped undecided (needle_kernels.MAX_SEARCH_STEPS): go on
HORIZON = 4  # nothing found up to the search horizon: predict again

# status of a pair prediction
SEARCHED = 1
UNDECIDED = 2

# counters
C_COLLISIONS = 0
C_EVENTS = 1
C_CROSSINGS = 2
C_INVALID = 3
C_TC_ELASTIC = 4
C_SEARCH_FAIL = 5
C_PAIRS = 6  # pair predictions (candidates met in the cells)
C_SEARCHES = 7  # pair predictions that passed the bounding-sphere window into a search
C_HORIZON = 8  # predictions made again at the search horizon (nothing found before it)
N_COUNTERS = 9

# params
P_RESTITUTION = 0
P_COLLISION_TIME = 1
P_GRAZE = 2
# adaptive TC model: t_c = params[P_COLLISION_TIME] * sqrt(params[P_TC_ENERGY] / E), with E
# the kinetic energy tracked through the energy lost in each collision (fixed t_c when
# P_TC_ENERGY is 0)
P_TC_ENERGY = 3
P_ENERGY = 4
# the needle search's first stage (needle_kernels.CA_STEPS, CA_SWITCH): speed only,
# kept as parameters so that benchmarks/trade.py can measure them
P_CA_STEPS = 5
P_CA_SWITCH = 6
# search horizon of full predictions: params[P_HORIZON] * sqrt(params[P_HORIZON_ENERGY] /
# params[P_ENERGY]) ahead (``search_horizon``); P_HORIZON = 0: none
P_HORIZON = 7
P_HORIZON_ENERGY = 8
N_PARAMS = 9

# status codes of ``advance``
REACHED_TIME = 0
REACHED_COLLISIONS = 1
EVENT_BUDGET = 2
NO_MORE_EVENTS = 3


def _is(tuple_type, cls):
    return isinstance(tuple_type, types.BaseNamedTuple) and tuple_type.instance_class is cls


# ---------------------------------------------------------------------------------------
# kind-specific operations, dispatched on the particle tuple's type at compile time


def move_to(p, i, t):
    """Advance particle ``i``'s reference state to time ``t`` (free flight)."""


def pair_time(p, bk, i, j, shift, now, horizon):
    """Contact time of ``i`` (at ``now``) with ``j``'s image ``+shift``, or ``inf``; and a
    status: ``SEARCHED`` if a contact search ran, ``UNDECIDED`` if it stopped undecided at
    that time (then no contact before it), 0 if the pair was rejected before any search.

    Nothing here writes to memory: a store in the loop over candidates (a counter) made
    every candidate reload the particle's own state (measured: +50% per sphere prediction).
    """


def collide(p, bk, i, j, restitution):
    """Apply the collision rule to ``i`` and ``j`` (both at the contact time); return the
    energy lost and the normal relative velocity ``V . n`` before it."""


def _move_needle(p, i, t):
    dt = t - p.tref[i]
    if dt != 0.0:
        store(p.pos, i, axpy(dt, row(p.vel, i), row(p.pos, i)))
        store(p.axis, i, nk.rotate_axis(row(p.axis, i), row(p.angular_velocity, i), dt))
        p.tref[i] = t


def _move_sphere(p, i, t):
    dt = t - p.tref[i]
    if dt != 0.0:
        store(p.pos, i, axpy(dt, row(p.vel, i), row(p.pos, i)))
        p.tref[i] = t


@overload(move_to, jit_options=JIT, inline="always")
def _ov_move_to(p, i, t):
    if _is(p, Needles):
        return _move_needle
    if _is(p, Spheres):
        return _move_sphere


@njit(**JIT)
def _relative(p, i, j, shift, now):
    """Position of ``i`` relative to ``j``'s image, and relative velocity, at ``now``."""
    dtj = now - p.tref[j]
    vj = row(p.vel, j)
    rj = add(axpy(dtj, vj, row(p.pos, j)), shift)
    return sub(row(p.pos, i), rj), sub(row(p.vel, i), vj), dtj


def _pair_time_needles(p, bk, i, j, shift, now, horizon):
    r, v, dtj = _relative(p, i, j, shift, now)
    reach = 0.5 * (p.length[i] + p.length[j])
    span = horizon - now
    if nk.sphere_miss(r, v, reach, span):
        return np.inf, 0  # the bounding spheres do not meet before the horizon
    t_in, t_out = nk.window(r, v, reach)
    if not (t_in < span and t_out > 0.0):
        return np.inf, 0
    wj = row(p.angular_velocity, j)
    ui = row(p.axis, i)
    wi = row(p.angular_velocity, i)
    # the planes of rotation, before any trigonometry (j's axis is only used if j does
    # not rotate, and then it is the same at every time)
    t_a, t_b = nk.plane_window(r, v, ui, wi, row(p.axis, j), wj, p.length[i], p.length[j])
    lo = max(t_in, t_a)
    hi = min(t_out, t_b, span)
    partners = (bk.last_partner[i] == j and bk.last_partner[j] == i
                and bk.tlast[i] == bk.tlast[j])
    if not partners:
        if not (lo < hi and hi > 0.0):
            return np.inf, 0
        uj = nk.rotate_axis(row(p.axis, j), wj, dtj)
        lo = max(lo, 0.0)
        bound = nk.first_step(r, v, ui, wi, uj, wj, p.length[i], p.length[j], lo,
                              bk.params[P_CA_SWITCH])
        if bound < hi:
            _defer(bk, j, shift, lo, bound, hi, uj)  # searched by finish_scan, earliest first
        return np.inf, 0
    # the pair that has just collided: its contact may persist, so the windows only
    # bound the search after the separation test
    uj = nk.rotate_axis(row(p.axis, j), wj, dtj)
    tau_start = 0.0
    tau_c = bk.tlast[i] - now
    r_c = axpy(tau_c, v, r)
    if dot(r_c, r_c) < 4.0 * reach * reach:
        # the pair's last collision was with each other, in this image (any other image
        # was at least box - reach >= 2 reach away then): search from where it has
        # cleared the contact, or touch again at once if it is not parting
        start = nk.separation_start(
            r_c, v, nk.rotate_axis(ui, wi, tau_c), wi, nk.rotate_axis(uj, wj, tau_c), wj,
            p.length[i], p.length[j], bk.last_side[i])
        if start < 0.0:
            return max(now, now + tau_c), SEARCHED
        if start == np.inf:
            return np.inf, SEARCHED  # no rotation: f is linear, moves away for ever
        tau_start = max(0.0, tau_c + start)
    tau, status = nk.search_contact(r, v, ui, wi, uj, wj, p.length[i], p.length[j],
                                    max(lo, tau_start), hi, bk.params[P_GRAZE],
                                    int(bk.params[P_CA_STEPS]), bk.params[P_CA_SWITCH])
    return now + tau, UNDECIDED if status == 1 else SEARCHED


@njit(**JIT, inline="always")
def _defer(bk, j, shift, lo, bound, hi, uj):
    """Keep a needle pair for ``finish_scan``: partner, image shift, the search window
    ``[lo, hi)`` relative to now, the time before which it cannot touch (``bound``), and
    the partner's axis now."""
    k = bk.scan_n[0]
    bk.scan_n[0] = k + 1
    bk.scan_idx[k] = j
    bk.scan_order[k] = k
    val = bk.scan_val
    val[k, 0] = shift[0]
    val[k, 1] = shift[1]
    val[k, 2] = shift[2]
    val[k, 3] = bound
    val[k, 4] = hi
    val[k, 5] = uj[0]
    val[k, 6] = uj[1]
    val[k, 7] = uj[2]
    val[k, 8] = lo


def finish_scan(p, bk, i, now, best, partner, kind, tally):
    """Complete a scan of cells for ``i``: search the pairs that ``pair_time`` deferred
    (needles) and return the updated ``(best, partner, kind, tally)`` as ``_scan_cell``
    does; nothing to do for spheres."""


def _finish_needles(p, bk, i, now, best, partner, kind, tally):
    n = bk.scan_n[0]
    if n == 0:
        return best, partner, kind, tally
    bk.scan_n[0] = 0
    order = bk.scan_order
    val = bk.scan_val
    # the earliest possible contacts first (insertion sort: a few dozen pairs), so that
    # the first searches set the time that cuts the later ones short or makes them moot
    for a in range(1, n):
        k = order[a]
        key = val[k, 3]
        b = a - 1
        while b >= 0 and val[order[b], 3] > key:
            order[b + 1] = order[b]
            b -= 1
        order[b + 1] = k
    ui = row(p.axis, i)
    wi = row(p.angular_velocity, i)
    graze = bk.params[P_GRAZE]
    ca_steps = int(bk.params[P_CA_STEPS])
    ca_switch = bk.params[P_CA_SWITCH]
    for q in range(n):
        k = order[q]
        if not now + val[k, 3] < best:
            break  # this and every later pair cannot touch before the time found
        j = bk.scan_idx[k]
        r, v, _ = _relative(p, i, j, (val[k, 0], val[k, 1], val[k, 2]), now)
        tau, status = nk.search_contact(
            r, v, ui, wi, (val[k, 5], val[k, 6], val[k, 7]), row(p.angular_velocity, j),
            p.length[i], p.length[j], val[k, 8], min(val[k, 4], best - now), graze,
            ca_steps, ca_switch)
        tally += 1 << 20
        t = now + tau
        if status == 1:
            tally += 1 << 40
        if t < best:
            best = t
            if status == 1:
                # undecided up to t: predict again from there
                partner = -1
                kind = RECHECK
            else:
                partner = j
                kind = COLLISION
    return best, partner, kind, tally


def _finish_spheres(p, bk, i, now, best, partner, kind, tally):
    return best, partner, kind, tally


# not inlined: numba's IR inlining of this function (it reassigns its arguments) into
# ``_predict`` lost the update of ``partner`` before ``_set_collision``, measured
@overload(finish_scan, jit_options=JIT)
def _ov_finish_scan(p, bk, i, now, best, partner, kind, tally):
    if _is(p, Needles):
        return _finish_needles
    if _is(p, Spheres):
        return _finish_spheres


def _pair_time_spheres(p, bk, i, j, shift, now, horizon):
    r, v, _ = _relative(p, i, j, shift, now)
    tau = sk.contact_time(r, v, 0.5 * (p.diameter[i] + p.diameter[j]), 0.0, horizon - now)
    return now + tau, 0


@overload(pair_time, jit_options=JIT, inline="always")
def _ov_pair_time(p, bk, i, j, shift, now, horizon):
    if _is(p, Needles):
        return _pair_time_needles
    if _is(p, Spheres):
        return _pair_time_spheres


@njit(**JIT)
def minimum_image(bk, x):
    """Displacement ``x`` under the minimum-image convention of the orthorhombic box."""
    b = bk.box
    return (x[0] - b[0] * np.round(x[0] / b[0]), x[1] - b[1] * np.round(x[1] / b[1]),
            x[2] - b[2] * np.round(x[2] / b[2]))


def _collide_needles(p, bk, i, j, restitution):
    r12 = minimum_image(bk, sub(row(p.pos, i), row(p.pos, j)))
    v1, v2 = row(p.vel, i), row(p.vel, j)
    u1, u2 = row(p.axis, i), row(p.axis, j)
    w1, w2 = row(p.angular_velocity, i), row(p.angular_velocity, j)
    a, n, s1, s2, vn, eff = nk.collision_impulse(
        r12, v1, v2, u1, u2, w1, w2, p.mass[i], p.mass[j], p.inertia[i], p.inertia[j],
        restitution)
    v1, v2, w1, w2 = nk.after_impulse(a, n, s1, s2, v1, v2, u1, u2, w1, w2,
                                      p.mass[i], p.mass[j], p.inertia[i], p.inertia[j])
    store(p.vel, i, v1)
    store(p.vel, j, v2)
    store(p.angular_velocity, i, w1)
    store(p.angular_velocity, j, w2)
    return 0.5 * (1.0 - restitution * restitution) * vn * vn / eff, vn


def _collide_spheres(p, bk, i, j, restitution):
    r12 = minimum_image(bk, sub(row(p.pos, i), row(p.pos, j)))
    a, n, vn, eff = sk.collision_impulse(r12, row(p.vel, i), row(p.vel, j), p.mass[i],
                                         p.mass[j], restitution)
    store(p.vel, i, axpy(a / p.mass[i], n, row(p.vel, i)))
    store(p.vel, j, axpy(-a / p.mass[j], n, row(p.vel, j)))
    return 0.5 * (1.0 - restitution * restitution) * vn * vn / eff, vn


@overload(collide, jit_options=JIT, inline="always")
def _ov_collide(p, bk, i, j, restitution):
    if _is(p, Needles):
        return _collide_needles
    if _is(p, Spheres):
        return _collide_spheres


# ---------------------------------------------------------------------------------------
# cells, tournament tree, prediction: the same for every kind of particle


@njit(**JIT, inline="always")
def _cell_coords(bk, c):
    nx = bk.ncell[0]
    ny = bk.ncell[1]
    return c % nx, (c // nx) % ny, c // (nx * ny)


@njit(**JIT, inline="always")
def _cell_flat(bk, cx, cy, cz):
    return cx + bk.ncell[0] * (cy + bk.ncell[1] * cz)


@njit(**JIT, inline="always")
def _cell_insert(bk, i, c):
    bk.cell[i] = c
    h = bk.head[c]
    bk.nxt[i] = h
    bk.prv[i] = -1
    if h >= 0:
        bk.prv[h] = i
    bk.head[c] = i


@njit(**JIT, inline="always")
def _cell_remove(bk, i):
    c = bk.cell[i]
    a = bk.prv[i]
    b = bk.nxt[i]
    if a >= 0:
        bk.nxt[a] = b
    else:
        bk.head[c] = b
    if b >= 0:
        bk.prv[b] = a


@njit(**JIT, inline="always")
def _crossing(p, bk, i, now):
    """Time and direction (``2*dim + (0 up | 1 down)``) of ``i`` leaving its cell."""
    cc = _cell_coords(bk, bk.cell[i])
    best = np.inf
    direction = -1
    for k in range(3):
        vk = p.vel[i, k]
        if vk > 0.0:
            dt = ((cc[k] + 1) * bk.cell_size[k] - p.pos[i, k]) / vk
            d = 2 * k
        elif vk < 0.0:
            dt = (cc[k] * bk.cell_size[k] - p.pos[i, k]) / vk
            d = 2 * k + 1
        else:
            continue
        if dt < best:
            best = dt
            direction = d
    return now + max(best, 0.0), direction


@njit(**JIT, inline="always")
def _tree_update(bk, i):
    """Particle ``i``'s event time changed: replay its path to the root.

    Every node keeps the winner's time next to its index, so the replay reads the two
    children of each node (adjacent in memory) instead of two particles' times at random
    places; it stops where the winner and its time are unchanged.
    """
    t = min(bk.coll_time[i], bk.cross_time[i])
    tt = bk.tree_time
    tree = bk.tree
    node = tree.shape[0] // 2 + i
    tt[node] = t
    node //= 2
    while node >= 1:
        a = 2 * node
        ta = tt[a]
        tb = tt[a + 1]
        if ta <= tb:
            w = tree[a]
        else:
            w = tree[a + 1]
            ta = tb
        if tree[node] == w and tt[node] == ta:
            break
        tree[node] = w
        tt[node] = ta
        node //= 2


@njit(**JIT)
def _tree_build(bk):
    tree = bk.tree
    tt = bk.tree_time
    leaves = tree.shape[0] // 2
    n = bk.cell.shape[0]
    for k in range(leaves):
        tree[leaves + k] = k
        tt[leaves + k] = min(bk.coll_time[k], bk.cross_time[k]) if k < n else np.inf
    for node in range(leaves - 1, 0, -1):
        a = 2 * node
        if tt[a] <= tt[a + 1]:
            tree[node] = tree[a]
            tt[node] = tt[a]
        else:
            tree[node] = tree[a + 1]
            tt[node] = tt[a + 1]


@njit(**JIT, inline="always")
def _neighbour(c, d, n, length):
    """Cell index ``c + d`` wrapped into ``[0, n)`` and the image shift it implies."""
    x = c + d
    if x < 0:
        return x + n, -length
    if x >= n:
        return x - n, length
    return x, 0.0


@njit(**JIT, inline="always")
def _scan_cell(p, bk, i, c, shift, now, best, partner, kind, tally):
    """Earliest contact before ``best`` of ``i`` with the particles of cell ``c`` (image
    ``+shift``); returns the updated ``(best, partner, kind, tally)``, ``tally`` counting
    candidates, searches and undecided searches as ``candidates + 2**20 * searches +
    2**40 * undecided`` (kept in a register; see ``pair_time``)."""
    j = bk.head[c]
    while j >= 0:
        if j != i:
            t, status = pair_time(p, bk, i, j, shift, now, best)
            tally += 1
            if status != 0:
                tally += 1 << 20
                if status == UNDECIDED:
                    tally += 1 << 40
            if t < best:
                best = t
                if status == UNDECIDED:
                    partner = -1
                    kind = RECHECK
                else:
                    partner = j
                    kind = COLLISION
        j = bk.nxt[j]
    return best, partner, kind, tally


@njit(**JIT, inline="always")
def _count(bk, tally):
    bk.counters[C_PAIRS] += tally & ((1 << 20) - 1)
    bk.counters[C_SEARCHES] += (tally >> 20) & ((1 << 20) - 1)
    bk.counters[C_SEARCH_FAIL] += tally >> 40


@njit(**JIT, inline="always")
def _set_collision(bk, i, t, partner, kind):
    bk.coll_time[i] = t
    bk.coll_kind[i] = kind
    bk.coll_partner[i] = partner
    if partner >= 0:
        bk.coll_pcount[i] = bk.coll_count[partner]


#: Scenes of at least this many particles prefetch (``_prefetch_cells``,
#: ``_prefetch_tree_path``, ``_prefetch_event``). Smaller ones live in the caches, where
#: the prefetching is only extra work (measured: 4% fewer collisions/s for 1000 spheres).
PREFETCH_MIN_PARTICLES = 4096


@njit(**JIT, inline="always")
def _prefetching(bk):
    return bk.cell.shape[0] >= PREFETCH_MIN_PARTICLES


@njit(**JIT, inline="always")
def _prefetch_tree_path(bk, i):
    """Start loading the nodes that ``_tree_update(bk, i)`` will read, while a prediction
    runs: their addresses are known before the new time is (the top levels stay in
    cache and are left out)."""
    node = bk.tree.shape[0] // 2 + i
    while node >= 64:
        prefetch(bk.tree_time, node)
        prefetch(bk.tree, node)
        node //= 2


@njit(**JIT, inline="always")
def _wrap(x, n):
    """``x`` in ``[-1, n]`` wrapped into ``[0, n)``, without a division or a branch."""
    x = x + n if x < 0 else x
    return x - n if x >= n else x


@njit(**JIT, inline="always")
def _prefetch_cells(p, bk, cx, cy, cz, lo, hi):
    """Start loading the first particle of each cell at offsets ``lo[k] ... hi[k]``
    from ``(cx, cy, cz)`` (the 27 cells around it, or a crossing's new layer).

    The cell walk that follows chases links cell by cell, and each cell's loop exit is a
    mispredicted branch, so its cache misses come one after another; this loop has no
    branch on the data, so its loads are in flight together (measured: +12% collisions
    per second for spheres at ``N = 32000``).
    """
    nx, ny, nz = bk.ncell[0], bk.ncell[1], bk.ncell[2]
    for dz in range(lo[2], hi[2] + 1):
        z = _wrap(cz + dz, nz)
        for dy in range(lo[1], hi[1] + 1):
            y = _wrap(cy + dy, ny)
            for dx in range(lo[0], hi[0] + 1):
                h = max(bk.head[_cell_flat(bk, _wrap(cx + dx, nx), y, z)], 0)
                prefetch(p.pos, h)
                prefetch(bk.nxt, h)


@njit(**JIT)
def _predict(p, bk, i, now, update_tree):
    """Full prediction for ``i`` at ``now``: its earliest collision with any particle in
    the 27 cells around it, and its cell crossing.

    The collision search is not cut at the crossing: a crossing does not change the
    motion, so what is found here stays valid across it (``_cross`` only adds the cells
    that the crossing brings into reach). It is cut at the search horizon: with nothing
    found before it, the stored event is a ``HORIZON`` at that time, when ``i`` predicts
    again.
    """
    move_to(p, i, now)
    best = now + search_horizon(bk.params)
    partner = -1
    kind = HORIZON if best < np.inf else NO_EVENT  # nothing found: predict again there
    tally = 0
    cx, cy, cz = _cell_coords(bk, bk.cell[i])
    nx, ny, nz = bk.ncell[0], bk.ncell[1], bk.ncell[2]
    if _prefetching(bk):
        _prefetch_cells(p, bk, cx, cy, cz, (-1, -1, -1), (1, 1, 1))
        if update_tree:
            _prefetch_tree_path(bk, i)
    for dz in range(-1, 2):
        z, sz = _neighbour(cz, dz, nz, bk.box[2])
        for dy in range(-1, 2):
            y, sy = _neighbour(cy, dy, ny, bk.box[1])
            for dx in range(-1, 2):
                x, sx = _neighbour(cx, dx, nx, bk.box[0])
                best, partner, kind, tally = _scan_cell(
                    p, bk, i, _cell_flat(bk, x, y, z), (sx, sy, sz), now, best, partner,
                    kind, tally)
    best, partner, kind, tally = finish_scan(p, bk, i, now, best, partner, kind, tally)
    _count(bk, tally)
    _set_collision(bk, i, best, partner, kind)
    bk.cross_time[i], bk.cross_dir[i] = _crossing(p, bk, i, now)
    if update_tree:
        _tree_update(bk, i)


@njit(**JIT)
def _cross(p, bk, i, now):
    """Move ``i`` into the next cell and search only the layer of cells that the move
    brings into reach.

    Invariant: a particle's stored collision is the earliest with every particle in its
    27 cells, over the whole future of free flight up to that collision (or up to its
    search horizon, stored as a ``HORIZON`` event). A crossing
    changes no motion, so the predictions with the cells that stay in reach stand; the
    new layer of 9 cells is searched up to the stored collision, which is the horizon of
    this particle's predictions anyway (at that time it predicts again in full). A stale
    stored collision (the partner changed course) makes the horizon wrong: then predict
    in full now.
    """
    move_to(p, i, now)
    d = bk.cross_dir[i]
    k = d // 2
    step = 1 if d % 2 == 0 else -1
    cx, cy, cz = _cell_coords(bk, bk.cell[i])
    c = (cx, cy, cz)[k] + step
    if c >= bk.ncell[k]:
        c = 0
        p.pos[i, k] -= bk.box[k]
    elif c < 0:
        c = bk.ncell[k] - 1
        p.pos[i, k] += bk.box[k]
    if k == 0:
        cx = c
    elif k == 1:
        cy = c
    else:
        cz = c
    _cell_remove(bk, i)
    _cell_insert(bk, i, _cell_flat(bk, cx, cy, cz))
    partner = bk.coll_partner[i]
    kind = bk.coll_kind[i]
    if kind == COLLISION and bk.coll_count[partner] != bk.coll_pcount[i]:
        bk.counters[C_INVALID] += 1
        _predict(p, bk, i, now, True)
        return
    lo = (step if k == 0 else -1, step if k == 1 else -1, step if k == 2 else -1)
    hi = (step if k == 0 else 1, step if k == 1 else 1, step if k == 2 else 1)
    if _prefetching(bk):
        _prefetch_cells(p, bk, cx, cy, cz, lo, hi)
        _prefetch_tree_path(bk, i)
    best = bk.coll_time[i]
    tally = 0
    nx, ny, nz = bk.ncell[0], bk.ncell[1], bk.ncell[2]
    # the new layer: offset ``step`` along ``k``, all 9 combinations across it
    for a in range(-1, 2):
        for b in range(-1, 2):
            if k == 0:
                dx, dy, dz = step, a, b
            elif k == 1:
                dx, dy, dz = a, step, b
            else:
                dx, dy, dz = a, b, step
            x, sx = _neighbour(cx, dx, nx, bk.box[0])
            y, sy = _neighbour(cy, dy, ny, bk.box[1])
            z, sz = _neighbour(cz, dz, nz, bk.box[2])
            best, partner, kind, tally = _scan_cell(
                p, bk, i, _cell_flat(bk, x, y, z), (sx, sy, sz), now, best, partner, kind,
                tally)
    best, partner, kind, tally = finish_scan(p, bk, i, now, best, partner, kind, tally)
    _count(bk, tally)
    if best < bk.coll_time[i]:
        _set_collision(bk, i, best, partner, kind)
    bk.cross_time[i], bk.cross_dir[i] = _crossing(p, bk, i, now)
    _tree_update(bk, i)


@njit(**JIT)
def initialise(p, bk):
    """Place every particle in its cell, predict every event and build the tree.

    Positions must be wrapped into the box and all ``tref`` equal to 0.
    """
    n = p.pos.shape[0]
    bk.head[:] = -1
    for i in range(n):
        cx = min(max(int(math.floor(p.pos[i, 0] / bk.cell_size[0])), 0), bk.ncell[0] - 1)
        cy = min(max(int(math.floor(p.pos[i, 1] / bk.cell_size[1])), 0), bk.ncell[1] - 1)
        cz = min(max(int(math.floor(p.pos[i, 2] / bk.cell_size[2])), 0), bk.ncell[2] - 1)
        _cell_insert(bk, i, _cell_flat(bk, cx, cy, cz))
    for i in range(n):
        _predict(p, bk, i, 0.0, False)
    _tree_build(bk)


@njit(**JIT)
def synchronise(p, bk, t):
    """Move every particle to ``t`` and make ``t`` the new zero of the clock."""
    n = p.pos.shape[0]
    for i in range(n):
        move_to(p, i, t)
        p.tref[i] = 0.0
    for i in range(n):
        bk.coll_time[i] -= t
        bk.cross_time[i] -= t
        bk.tlast[i] -= t
    tt = bk.tree_time
    for k in range(1, tt.shape[0]):
        tt[k] -= t
    # the last processed event, on the new clock; synchronising to a time after it (a
    # sample) makes that the reference, so that an interruption before the next event
    # does not take the particles back to the last event, behind the sample
    bk.now[0] = max(bk.now[0] - t, 0.0)
    bk.now[1] = t


@njit(**JIT, inline="always")
def search_horizon(params):
    """How far ahead a full prediction searches: ``params[P_HORIZON]``, scaled with the
    mean free time as ``E^(-1/2)`` from the energy at which it was set; ``inf`` if unset.

    A pair search costs in proportion to the stretch of time it covers, and without a
    horizon the first pairs of a prediction are searched across their whole
    bounding-sphere windows, many mean free times long in a dense gas, before any
    contact is at hand to cut the others short. Correctness does not depend on the
    value: a particle that finds nothing before its horizon predicts again there (a
    ``HORIZON`` event), and the stored event stays the earliest with every particle in
    reach up to its time, which is all that ``_cross`` and ``advance`` rely on.
    """
    h = params[P_HORIZON]
    if not h > 0.0:
        return np.inf
    e_ref, e_now = params[P_HORIZON_ENERGY], params[P_ENERGY]
    if e_ref > 0.0 and e_now > 0.0:
        return h * math.sqrt(e_ref / e_now)
    return h


def rebase_horizon(p, bk):
    """The tracked energy has halved since the horizon was set: take the exact energy
    and rescale the horizon to it, so that the tracked energy (the energy at the last
    rebase minus every loss since) never sinks into its own round-off, however far one
    call of ``advance`` cools the gas. Needles only (spheres have no horizon)."""


def _rebase_needles(p, bk):
    prm = bk.params
    h = search_horizon(prm)
    e = 0.0
    for i in range(p.vel.shape[0]):
        v = row(p.vel, i)
        w = row(p.angular_velocity, i)
        e += p.mass[i] * dot(v, v) + p.inertia[i] * dot(w, w)
    prm[P_ENERGY] = 0.5 * e
    prm[P_HORIZON] = h
    prm[P_HORIZON_ENERGY] = 0.5 * e


def _rebase_spheres(p, bk):
    pass


@overload(rebase_horizon, jit_options=JIT)
def _ov_rebase_horizon(p, bk):
    if _is(p, Needles):
        return _rebase_needles
    if _is(p, Spheres):
        return _rebase_spheres


@njit(**JIT)
def collision_time(params):
    """The TC model's ``t_c`` now: fixed, or scaled with the mean free time as
    ``E^(-1/2)`` from the kinetic energy at which it was set."""
    t_c = params[P_COLLISION_TIME]
    e_ref, e_now = params[P_TC_ENERGY], params[P_ENERGY]
    if e_ref > 0.0 and e_now > 0.0:
        return t_c * math.sqrt(e_ref / e_now)
    return t_c


@njit(**JIT, inline="always")
def _runner_up(bk):
    """The likely next event's particle: the earliest of the subtrees that the winner
    beat at the top four levels of the tree (the runner-up is among them 15 times in 16;
    the nodes are in cache)."""
    tree = bk.tree
    tt = bk.tree_time
    w = tree[1]
    node = 1
    best = np.inf
    r = w
    for _ in range(4):
        a = 2 * node
        if a >= tree.shape[0]:
            break
        if tree[a] == w:
            other, node = a + 1, a
        else:
            other, node = a, a + 1
        if tt[other] < best:
            best = tt[other]
            r = tree[other]
    return r


@njit(**JIT, inline="always")
def _prefetch_event(p, bk, i):
    """Start loading what the event of particle ``i`` reads first, while the current
    event is processed: the event's time, kind and partner, and the particle's state."""
    prefetch(bk.coll_time, i)
    prefetch(bk.cross_time, i)
    prefetch(bk.coll_kind, i)
    prefetch(bk.coll_partner, i)
    prefetch(bk.coll_pcount, i)
    prefetch(bk.cell, i)
    prefetch(p.pos, i)


@njit(**JIT)
def advance(p, bk, t_stop, collision_stop, max_events):
    """Process events up to time ``t_stop`` or collision count ``collision_stop``.

    Returns a status code: ``REACHED_TIME`` (every particle synchronised to ``t_stop``,
    which becomes the clock's zero), ``REACHED_COLLISIONS`` (synchronised to the time of
    that collision), ``EVENT_BUDGET`` (``max_events`` processed; call again) or
    ``NO_MORE_EVENTS`` (nothing will ever happen and ``t_stop`` is infinite).
    """
    restitution = bk.params[P_RESTITUTION]
    ctr = bk.counters
    for _ in range(max_events):
        i = bk.tree[1]
        t = bk.tree_time[1]
        if t > t_stop:
            synchronise(p, bk, t_stop)
            return REACHED_TIME
        if t == np.inf:
            return NO_MORE_EVENTS
        bk.now[0] = t
        ctr[C_EVENTS] += 1
        if _prefetching(bk):
            _prefetch_event(p, bk, _runner_up(bk))
        if bk.cross_time[i] < bk.coll_time[i]:
            ctr[C_CROSSINGS] += 1
            _cross(p, bk, i, t)
            continue
        kind = bk.coll_kind[i]
        if kind == COLLISION:
            j = bk.coll_partner[i]
            if bk.coll_count[j] != bk.coll_pcount[i]:
                # the partner changed course since the prediction
                ctr[C_INVALID] += 1
                _predict(p, bk, i, t, True)
                continue
            move_to(p, i, t)
            move_to(p, j, t)
            e = restitution
            t_c = collision_time(bk.params)
            if t - bk.tlast[i] < t_c or t - bk.tlast[j] < t_c:
                e = 1.0  # TC model: a collision this soon after the last one is elastic
                ctr[C_TC_ELASTIC] += 1
            loss, vn = collide(p, bk, i, j, e)
            bk.params[P_ENERGY] -= loss
            if (bk.params[P_HORIZON] > 0.0
                    and bk.params[P_ENERGY] < 0.5 * bk.params[P_HORIZON_ENERGY]):
                rebase_horizon(p, bk)
            # the side of f = r_ij . (u_i x u_j) (symmetric in i, j) the pair came from:
            # f' = |u_i x u_j| V.n at the contact, negative on the way in from f > 0
            side = 1.0 if vn <= 0.0 else -1.0
            bk.last_side[i] = side
            bk.last_side[j] = side
            bk.coll_count[i] += 1
            bk.coll_count[j] += 1
            bk.tlast[i] = t
            bk.tlast[j] = t
            bk.last_partner[i] = j
            bk.last_partner[j] = i
            ctr[C_COLLISIONS] += 1
            _predict(p, bk, i, t, True)
            _predict(p, bk, j, t, True)
            if ctr[C_COLLISIONS] >= collision_stop:
                synchronise(p, bk, t)
                return REACHED_COLLISIONS
        else:
            # RECHECK: resume the undecided search from here; HORIZON: search further
            if kind == HORIZON:
                ctr[C_HORIZON] += 1
            _predict(p, bk, i, t, True)
    return EVENT_BUDGET


# ---------------------------------------------------------------------------------------
# the Python-side handle


#: Scenes of at least this many particles are relabelled in spatial order when the engine
#: is built. The cell searches visit a particle's neighbours in the 27 cells around it; in
#: the user's labelling those sit anywhere in the arrays, and once the arrays outgrow the
#: caches every candidate is a cache miss (measured on spheres, ``phi = 0.3``: a full
#: prediction costs 1.4 us in random order against 0.7 us in cell order at ``N = 32000``).
#: Smaller scenes fit in cache and keep the user's labels, so their engine arrays read in
#: the user's order.
SORT_MIN_PARTICLES = 4096


def _spread_bits(x):
    """The 21 low bits of each integer of ``x`` spaced three apart (for a Morton code)."""
    x = np.asarray(x, dtype=np.uint64) & np.uint64(0x1FFFFF)
    out = np.zeros_like(x)
    for b in range(21):
        out |= ((x >> np.uint64(b)) & np.uint64(1)) << np.uint64(3 * b)
    return out


def spatial_order(pos, cell_size, ncell):
    """Permutation that lists particles cell by cell, the cells along a Morton curve.

    Parameters
    ----------
    pos : ndarray (n, 3)
        Positions wrapped into the box.
    cell_size, ncell : ndarray (3,)
        The engine's linked cells.

    Returns
    -------
    ndarray (n,) of int64
        ``order[k]`` is the particle that gets label ``k``. Cells close in space get close
        labels in every direction (a cell-by-cell raster keeps only the ``x`` neighbours
        close), and the particles of one cell keep their relative order.
    """
    c = np.clip(np.floor(pos / cell_size).astype(np.int64), 0, np.asarray(ncell) - 1)
    key = (_spread_bits(c[:, 0]) | (_spread_bits(c[:, 1]) << np.uint64(1))
           | (_spread_bits(c[:, 2]) << np.uint64(2)))
    return np.argsort(key, kind="stable")


def _carve(specs, align=64):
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


def _particle_arrays(arrays, kind, n):
    """The engine's particle tuple (``kind`` ``Needles`` or ``Spheres``): views of one
    record per particle, copied from ``arrays``.

    A pair prediction reads a candidate's ``pos``, ``tref``, ``vel`` and size (and for
    needles ``axis`` and ``angular_velocity``): in separate arrays that is a cache line
    per array and candidate, at random places once the arrays outgrow the caches. A
    sphere's record is 64 bytes (one line), a needle's 128 (two; inertia and mass, read
    only in a collision, fill the gaps). Measured: +9% collisions/s for needles at
    ``N = 10**5``, no change at ``10**4``.
    """
    if kind is Spheres:
        pos, vel, tref, diameter, mass = arrays
        a = _carve({"rec": ((n, 8), np.float64, 0.0), "mass": ((n,), np.float64, mass)})
        rec = a["rec"]
        rec[:, 0:3] = pos
        rec[:, 3] = tref
        rec[:, 4:7] = vel
        rec[:, 7] = diameter
        return Spheres(rec[:, 0:3], rec[:, 4:7], rec[:, 3], rec[:, 7], a["mass"])
    pos, vel, tref, axis, w, length, mass, inertia = arrays
    rec = _carve({"rec": ((n, 16), np.float64, 0.0)})["rec"]
    rec[:, 0:3] = pos
    rec[:, 3] = tref
    rec[:, 4:7] = vel
    rec[:, 7] = length
    rec[:, 8:11] = axis
    rec[:, 11] = inertia
    rec[:, 12:15] = w
    rec[:, 15] = mass
    return Needles(rec[:, 0:3], rec[:, 4:7], rec[:, 3], rec[:, 8:11], rec[:, 12:15],
                   rec[:, 7], rec[:, 15], rec[:, 11])


def _next_pow2(n):
    p = 1
    while p < n:
        p *= 2
    return p


class EventEngine:
    """Owns the compiled state of one scene and advances it.

    Parameters
    ----------
    particles : Needles or Spheres
        Particle arrays (copied), positions wrapped into the box.
    box : array_like (3,)
        Orthorhombic box lengths.
    restitution : float
        Normal restitution ``e`` in ``[0, 1]``.
    collision_time : float
        TC-model time ``t_c``: a collision less than ``t_c`` after either particle's
        previous one is elastic.
    graze : float
        Smallest step of the needle contact search, relative (see
        ``needle_kernels.contact_time``).
    time : float
        Simulation time of the initial state.
    collisions : int
        Collisions counted before the initial state (a resumed run).
    horizon : float
        Search horizon of full predictions (``search_horizon``), 0 for none; the
        dynamics class sets it from the mean free time and keeps it scaled with it.
    sort : bool or None
        Relabel the particles in spatial order (``spatial_order``); ``None``: for scenes
        of at least ``SORT_MIN_PARTICLES``. The engine's arrays are then in its own order:
        ``order`` maps it to the caller's and ``in_caller_order`` reads an array back.
    """

    def __init__(self, particles, box, *, restitution, collision_time, graze, time=0.0,
                 collisions=0, horizon=0.0, sort=None):
        n = particles.pos.shape[0]
        box = np.asarray(box, dtype=np.float64)
        reach = (particles.length.max() if isinstance(particles, Needles)
                 else particles.diameter.max())
        ncell = np.maximum(np.floor(box / reach).astype(np.int64), 1)
        arrays = [np.array(a, dtype=np.float64) for a in particles]
        arrays[0] %= box  # positions: wrapped before their cells are known
        if sort is None:
            sort = n >= SORT_MIN_PARTICLES
        #: ``order[k]``: the caller's index of the engine's particle ``k``
        self.order = spatial_order(arrays[0], box / ncell, ncell) if sort else None
        if self.order is not None:
            arrays = [a[self.order] for a in arrays]
        self.particles = _particle_arrays(arrays, type(particles), n)
        leaves = _next_pow2(max(n, 2))
        a = _carve({
            "cell": (n, np.int64, 0),
            "head": (int(np.prod(ncell)), np.int64, -1),
            "nxt": (n, np.int64, -1),
            "prv": (n, np.int64, -1),
            "coll_time": (n, np.float64, np.inf),
            "coll_kind": (n, np.int64, 0),
            "coll_partner": (n, np.int64, -1),
            "coll_pcount": (n, np.int64, 0),
            "cross_time": (n, np.float64, np.inf),
            "cross_dir": (n, np.int64, -1),
            "coll_count": (n, np.int64, 0),
            "tlast": (n, np.float64, -np.inf),
            "last_partner": (n, np.int64, -1),
            "last_side": (n, np.float64, 0.0),
            "tree": (2 * leaves, np.int64, 0),
            "tree_time": (2 * leaves, np.float64, np.inf),
        })
        self.book = Book(
            box=box,
            ncell=ncell,
            cell_size=box / ncell,
            counters=np.zeros(N_COUNTERS, np.int64),
            params=np.array([restitution, collision_time, graze, 0.0, 0.0,
                             nk.CA_STEPS, nk.CA_SWITCH, horizon, 0.0], dtype=np.float64),
            now=np.zeros(2),
            # the needle pairs of one scan of cells waiting for their search (finish_scan)
            scan_n=np.zeros(1, np.int64),
            scan_idx=np.zeros(n if isinstance(particles, Needles) else 1, np.int64),
            scan_order=np.zeros(n if isinstance(particles, Needles) else 1, np.int64),
            scan_val=np.zeros((n if isinstance(particles, Needles) else 1, 9)),
            **a,
        )
        self.book.counters[C_COLLISIONS] = collisions
        self.particles.tref[:] = 0.0
        self.clock = float(time)
        initialise(self.particles, self.book)

    def in_caller_order(self, a):
        """Per-particle array ``a`` of the engine (e.g. ``particles.pos``), as a new array
        in the caller's order of the particles."""
        if self.order is None:
            return np.array(a, copy=True)
        out = np.empty_like(a)
        out[self.order] = a
        return out

    @property
    def time(self):
        """Simulation time of the synchronised state."""
        return self.clock

    @property
    def collisions(self):
        return int(self.book.counters[C_COLLISIONS])

    def counters(self):
        """Event statistics since the start: a dict of integers."""
        c = self.book.counters
        return {"collisions": int(c[C_COLLISIONS]), "events": int(c[C_EVENTS]),
                "crossings": int(c[C_CROSSINGS]), "invalidated": int(c[C_INVALID]),
                "tc_elastic": int(c[C_TC_ELASTIC]), "search_failures": int(c[C_SEARCH_FAIL]),
                "pair_tests": int(c[C_PAIRS]), "pair_searches": int(c[C_SEARCHES]),
                "horizons": int(c[C_HORIZON])}

    def advance(self, time=np.inf, collisions=None, max_events=200_000):
        """Process events towards ``time`` (absolute) or a total collision count.

        Returns ``advance``'s status code. On ``EVENT_BUDGET`` the state is consistent but
        not synchronised; call again.
        """
        stop = np.iinfo(np.int64).max if collisions is None else int(collisions)
        status = advance(self.particles, self.book, time - self.clock, stop, max_events)
        if status == REACHED_TIME:
            self.clock = float(time)
        elif status == REACHED_COLLISIONS:
            self.clock += float(self.book.now[1])
        return status

    def synchronise(self):
        """Bring every particle to the time of the last processed event (after an
        interruption between event budgets)."""
        t = float(self.book.now[0])
        synchronise(self.particles, self.book, t)
        self.clock += t

"""The event loop: prediction, cell crossings, collisions, synchronisation.

Written once for every particle model and collision law: what is particular to them is
called through ``engine.hooks`` and resolved when numba compiles the loop for a scene.

- Lubachevsky's stratagem: every particle keeps its state at its own time ``tref`` and is
  moved to the current time only when it takes part in an event.
- One pending event per particle (its earliest collision or cell crossing), a tournament
  tree over particles for the earliest of all (``engine.tree``), and invalidation by
  per-particle collision counters: ``O(log N)`` per event and no stale events in the tree.
- A prediction looks at the 27 cells around the particle (``engine.cells``), a cell
  crossing only at the layer of 9 it brings into reach.
- Times are offsets from a clock that is reset at every sampling point (``synchronise``),
  so long runs do not lose precision in the time variable.
- ``advance`` runs inside numba and returns a ``Status``, never raises.
"""

import math
import types

import numpy as np
from numba import njit

from .._codegen import inline_only_into
from ..driving import kick, pick, schedule
from ..vec import JIT, larger, prefetch, row, scale, sub
from .boundaries import (
    add_virial,
    flow_velocity,
    has_walls,
    image_shift,
    is_sheared,
    neighbour_cell,
    shear_frame,
    sheared,
    shift_clock,
)
from .cells import (
    cell_coords,
    cell_flat,
    cell_insert,
    cell_remove,
    crossing,
    prefetch_cells,
    wrap,
)
from .hooks import (
    FORCE_INLINE,
    collide,
    defers_pairs,
    finish_scan,
    kinetic_energy,
    move_to,
    pair_time,
    wall_collide,
    wall_time,
)
from .state import EventKind, PairStatus, Status, minimum_image
from .tree import prefetch_tree_path, runner_up, tree_build, tree_update

#: Scenes of at least this many particles prefetch (``cells.prefetch_cells``,
#: ``tree.prefetch_tree_path``, ``prefetch_event``). Smaller ones live in the caches,
#: where the prefetching is only extra work (measured: 4% fewer collisions/s for 1000
#: spheres).
PREFETCH_MIN_PARTICLES = 4096


@njit(**JIT, inline="always")
def count_pair(tally, status):
    """``tally`` (pairs met, contact searches run, searches left undecided) after one
    more pair with ``status``; kept in registers, see ``hooks.pair_time``."""
    searched = 1 if status != PairStatus.REJECTED else 0
    undecided = 1 if status == PairStatus.UNDECIDED else 0
    return (tally[0] + 1, tally[1] + searched, tally[2] + undecided)


@njit(**JIT, inline="always")
def take_pair(t, status, j, best, partner, kind, tally):
    """The scan's ``(best, partner, kind, tally)`` after the pair with ``j``, predicted
    at ``t`` with ``status``: an undecided search earlier than ``best`` is a recheck at
    ``t``, any other a collision with ``j``."""
    tally = count_pair(tally, status)
    if t < best:
        best = t
        if status == PairStatus.UNDECIDED:
            partner = -1
            kind = EventKind.RECHECK
        else:
            partner = j
            kind = EventKind.COLLISION
    return best, partner, kind, tally


@njit(**JIT, inline="always")
def scan_cell(p, bk, i, c, shift, now, best, partner, kind, tally):
    """Earliest contact before ``best`` of ``i`` with the particles of cell ``c`` (image
    ``+shift``); returns the updated ``(best, partner, kind, tally)``."""
    j = np.int64(bk.head[c])
    while j >= 0:
        if j != i:
            t, status = pair_time(p, bk, i, j, shift, now, best)
            best, partner, kind, tally = take_pair(t, status, j, best, partner, kind, tally)
        j = np.int64(bk.nxt[j])
    return best, partner, kind, tally


@njit(**JIT, inline="always")
def _scan_gathered(p, bk, boundary, i, cx, cy, cz, now, best, partner, kind, tally):
    """The full prediction's scan of the 27 cells around ``i`` for a model that defers
    no pairs, off a Lees-Edwards boundary, in two loops: the cells' heads gathered into
    ``scan_idx`` without a branch on whether a cell is empty, then the members after
    them (few: at ``phi = 0.3`` 3% of the spheres' cells hold two) with the gathered
    cell each came from in ``scan_order``, and the image shift of each gathered cell in
    ``scan_val[:27, :3]``; then one loop over the candidates. Walked cell by cell, each
    cell's loop exit is a branch taken at random (45% of those cells are empty), one
    misprediction per cell; here the exits are two. Candidates in another order than
    cell by cell: the same earliest contact, up to which of two exactly equal times wins.
    """
    nx, ny, nz = bk.ncell[0], bk.ncell[1], bk.ncell[2]
    idx = bk.scan_idx
    source = bk.scan_order
    shifts = bk.scan_val
    k = 0
    for dz in range(-1, 2):
        z, sz, z_in = neighbour_cell(boundary, 2, cz, dz, nz, bk.box[2])
        if not z_in:
            continue
        for dy in range(-1, 2):
            y, sy, y_in = neighbour_cell(boundary, 1, cy, dy, ny, bk.box[1])
            if not y_in:
                continue
            for dx in range(-1, 2):
                x, sx, x_in = neighbour_cell(boundary, 0, cx, dx, nx, bk.box[0])
                if not x_in:
                    continue
                h = np.int64(bk.head[cell_flat(bk, x, y, z)])
                idx[k] = h
                source[k] = k
                shifts[k, 0] = sx
                shifts[k, 1] = sy
                shifts[k, 2] = sz
                k += np.int64(h >= 0)
    m = k
    for q in range(k):
        j = np.int64(bk.nxt[idx[q]])
        while j >= 0:
            idx[m] = j
            source[m] = q
            m += 1
            j = np.int64(bk.nxt[j])
    for q in range(m):
        j = idx[q]
        if j != i:
            c = source[q]
            t, status = pair_time(p, bk, i, j, image_shift(boundary, shifts[c, 0],
                                                            shifts[c, 1], shifts[c, 2]),
                                  now, best)
            best, partner, kind, tally = take_pair(t, status, j, best, partner, kind, tally)
    return best, partner, kind, tally


@njit(**JIT, inline="always")
def _count(bk, tally):
    ctr = bk.counters[0]
    ctr.pair_tests += tally[0]
    ctr.pair_searches += tally[1]
    ctr.search_failures += tally[2]


@njit(**JIT, inline="always")
def _set_collision(bk, i, t, partner, kind):
    bk.coll_time[i] = t
    bk.coll_kind[i] = kind
    bk.coll_partner[i] = partner
    if partner >= 0:
        bk.coll_pcount[i] = bk.coll_count[partner]


@njit(**JIT, inline="always")
def _prefetching(bk):
    return bk.cell.shape[0] >= PREFETCH_MIN_PARTICLES


@njit(**JIT, inline="always")
def _sliding(boundary, bk, now):
    """Whether the Lees-Edwards images differ from the periodic ones now (an offset or a
    shear rate); ``False`` for every other boundary."""
    delta, _, u = shear_frame(boundary, bk, now)
    return delta != 0.0 or u != 0.0


@njit(**JIT, inline="always")
def _edge_row(bk, cy):
    """Whether cell row ``cy`` touches a gradient face (its neighbours slide)."""
    return cy == 0 or cy == bk.ncell[1] - 1


@njit(**JIT, inline="always")
def _slide(p, bk, boundary, i, step, now):
    """``i`` has just wrapped across the gradient face in direction ``step`` (its ``y``
    and ``image[i, 1]`` updated): it continues as the image it was, moved by ``-step``
    times the offset along x and with ``-step shear_rate L_y`` added to ``v_x``
    (``docs/lees_edwards.md``). Keeps the continuous flow
    coordinate ``x + image_x L_x + image_y D(t)`` (``D`` the unreduced offset), so
    ``image[i, 0]`` also takes the offset's whole turns. Returns whether anything moved
    (nothing for a periodic-like boundary) and the kinetic energy gained."""
    delta, turns, u = shear_frame(boundary, bk, now)
    if delta == 0.0 and u == 0.0:
        return False, 0.0
    vx = p.vel[i, 0]
    v_new = vx - step * u
    p.vel[i, 0] = v_new
    lx = bk.box[0]
    x = p.pos[i, 0] - step * delta
    bk.image[i, 0] -= step * turns
    if x < 0.0:
        x += lx
        bk.image[i, 0] -= 1
    if x >= lx:
        x -= lx
        bk.image[i, 0] += 1
    p.pos[i, 0] = x
    return True, 0.5 * p.mass[i] * (v_new * v_new - vx * vx)


@njit(**JIT, inline="always")
def _shear_cap(boundary, bk, cy, now, best, kind):
    """The validity of a full prediction of a particle in an edge row: its window of
    cells across the gradient face (``_scan_face``) holds for the offset's motion by one
    cell width, so the prediction ends there at the latest (a ``HORIZON``)."""
    _, _, u = shear_frame(boundary, bk, now)
    if u != 0.0 and _edge_row(bk, cy):
        cap = now + bk.cell_size[0] / abs(u)
        if cap < best:
            return cap, np.int64(EventKind.HORIZON)
    return best, kind


@njit(**JIT, inline="always")
def _scan_face(p, bk, boundary, i, cx, y, z, sy, sz, now, best, partner, kind, tally):
    """Scan the cells of row ``y`` (layer ``z``) across a gradient face (``sy``: the
    image's shift along y, ``+-L_y``) for ``i`` in column ``cx``.

    The image across the upper face is the box moved by the offset ``delta`` along x and
    moving at ``u = shear_rate L_y``; across the lower face by ``-delta`` at ``-u``. A
    prediction made now holds until the offset has moved by one cell width ``w``
    (``_shear_cap``), so the offsets to cover are ``delta'`` in ``[lo, lo + w]`` (``lo =
    delta`` for ``u >= 0``, ``delta - w`` otherwise), and the partners' x, before the
    offset, must lie within ``[(cx - 1) w -+ delta', (cx + 2) w -+ delta')``: five
    columns (``docs/lees_edwards.md``). Each column ``c`` (unwrapped) is the image
    ``floor(c / n_x) L_x`` of column ``c mod n_x``. With no offset and no shear the
    window is the periodic one (three columns, the same order and shifts: a
    Lees-Edwards boundary at rest runs as a periodic one, bit for bit).
    """
    delta, _, u = shear_frame(boundary, bk, now)
    nx = bk.ncell[0]
    lx = bk.box[0]
    sgn = 1.0 if sy > 0.0 else -1.0
    if delta == 0.0 and u == 0.0:
        first, count = cx - 1, 3
    else:
        w = bk.cell_size[0]
        lo = (delta if u >= 0.0 else delta - w) / w
        if sgn > 0.0:
            first = int(math.floor(cx - 2 - lo))
        else:
            first = int(math.floor(cx - 1 + lo))
        count = 5
    for c in range(first, first + count):
        m = c // nx
        best, partner, kind, tally = scan_cell(
            p, bk, i, cell_flat(bk, c - m * nx, y, z),
            (m * lx + sgn * delta, sy, sz, sgn * u), now, best, partner, kind, tally)
    return best, partner, kind, tally


@njit(**JIT, inline="always")
def _collide_sheared(p, bk, law, boundary, i, j, elastic, t):
    """The collision of ``i`` and ``j`` at ``t`` under Lees-Edwards boundaries: ``j``
    taken as its image nearest ``i`` (across a gradient face: moved by the offset and
    at the image's velocity) for the model's collision kernel, and put back with the
    velocity change; the virial ``r_ij (x) Delta p_i`` added (``boundaries.add_virial``).
    Returns the change of the kinetic energy as the loss (``-dE``) of the velocities as
    stored, and ``V . n``."""
    delta, _, u = shear_frame(boundary, bk, t)
    ly = bk.box[1]
    ny = np.rint((p.pos[i, 1] - p.pos[j, 1]) / ly)
    xj, yj, vxj = p.pos[j, 0], p.pos[j, 1], p.vel[j, 0]
    sv = ny * u
    # at rest (no offset, no shear) the periodic arithmetic, bit for bit
    moved = ny != 0.0 and (delta != 0.0 or u != 0.0)
    if moved:
        p.pos[j, 0] = xj + ny * delta
        p.pos[j, 1] = yj + ny * ly
        p.vel[j, 0] = vxj + sv
    vi = row(p.vel, i)
    loss, vn = collide(p, bk, law, i, j, elastic)
    r = minimum_image(bk, sub(row(p.pos, i), row(p.pos, j)))
    if moved:
        p.pos[j, 0] = xj
        p.pos[j, 1] = yj
        p.vel[j, 0] -= sv
    dp = scale(p.mass[i], sub(row(p.vel, i), vi))
    add_virial(boundary, r, dp)
    # the image's velocity is the stored one + sv: the stored energy of j changes by
    # -sv dp_j,x more than the image's
    return loss - sv * dp[0], vn


@njit(**JIT)
def _predict(p, bk, boundary, i, now, direction, update_tree, shear):
    """A full prediction for ``i`` at ``now`` (``direction < 0``), or its cell crossing in
    ``direction`` (``cells.crossing``), in one compiled function.

    Full prediction: the earliest collision of ``i`` with any particle in the 27 cells
    around it, and its cell crossing. The collision search is not cut at the crossing: a
    crossing does not change the motion, so what is found here stays valid across it
    (a crossing only adds the cells it brings into reach). It is cut at the search
    horizon: with nothing found before it, the stored event is a ``HORIZON`` at that
    time, when ``i`` predicts again.

    Crossing: move ``i`` into the next cell and search only the layer of cells that the
    move brings into reach. Invariant: a particle's stored collision is the earliest with
    every particle in its 27 cells, over the whole future of free flight up to that
    collision (or up to its search horizon, stored as a ``HORIZON`` event). A crossing
    changes no motion, so the predictions with the cells that stay in reach stand; the
    new layer of 9 cells is searched up to the stored collision, which is the horizon of
    this particle's predictions anyway (at that time it predicts again in full). A stale
    stored collision (the partner changed course) makes the horizon wrong: then it
    predicts in full now.

    One compiled function for both, so that the pair search, the largest part of a
    model's code, is compiled into one library (``predict_event``: ``initialise`` calls
    it, ``advance`` inlines it), not into two (a separate ``cross`` linked and optimised
    all of the prediction's code again, with its own copy of the search). The two cell
    loops stay as they were: one loop with run-time bounds for both cost spheres 10%
    (``docs/performance.md``, "Cold start"). ``direction`` and ``update_tree`` are
    run-time values (``predict`` and ``advance`` pass them so): as constants numba would
    compile one copy for each.
    ``shear`` is ``boundaries.sheared(boundary)``: ``None`` unless the boundary is
    Lees-Edwards, so that numba drops the shear's branches before typing them.

    Walls (``boundary``, ``engine.boundaries``): a full prediction starts from the
    earliest wall contact (``hooks.wall_time``), stored as a ``WALL`` event with the
    partner ``-2 - face``; the cells do not reach across a wall. A crossing keeps it:
    the motion, and so the wall contact, is the same after it.
    """
    move_to(p, i, now)
    cx, cy, cz = cell_coords(bk, bk.cell[i])
    layer = -1  # the axis of a crossing's new layer; -1: the full search
    k = -1
    step = 0
    partner = -1
    kind = np.int64(EventKind.NO_EVENT)
    full = False  # Lees-Edwards: the crossing needs a full prediction
    if direction >= 0:
        k = direction // 2
        step = 1 if direction % 2 == 0 else -1
        c = (cx, cy, cz)[k] + step
        # a wrap at the box's face counts the periodic image, so the unwrapped motion
        # (positions + image * box) stays known for MSDs
        if c >= bk.ncell[k]:
            c = 0
            p.pos[i, k] -= bk.box[k]
            bk.image[i, k] += 1
        elif c < 0:
            c = bk.ncell[k] - 1
            p.pos[i, k] += bk.box[k]
            bk.image[i, k] -= 1
        if k == 0:
            cx = c
        elif k == 1:
            cy = c
        else:
            cz = c
        if shear is not None:
            if k == 1 and ((step > 0 and c == 0) or (step < 0 and c == bk.ncell[1] - 1)):
                slid, gain = _slide(p, bk, boundary, i, step, now)
                if slid:
                    # a new velocity: the partners' predictions with i are stale
                    cx = min(max(int(math.floor(p.pos[i, 0] / bk.cell_size[0])), 0),
                             bk.ncell[0] - 1)
                    bk.coll_count[i] += 1
                    bk.settings[0].energy += gain
                    full = True
            # in an edge row the cells across the face slide: no layer of 9 there
            if _edge_row(bk, cy) and _sliding(boundary, bk, now):
                full = True
        cell_remove(bk, i)
        cell_insert(bk, i, cell_flat(bk, cx, cy, cz))
        partner = np.int64(bk.coll_partner[i])
        kind = np.int64(bk.coll_kind[i])
        if kind == EventKind.COLLISION and bk.coll_count[partner] != bk.coll_pcount[i]:
            bk.counters[0].invalidated += 1  # and predict in full
        elif not full:
            layer = k
    tally = (0, 0, 0)
    nx, ny, nz = bk.ncell[0], bk.ncell[1], bk.ncell[2]
    if layer < 0:
        best = now + search_horizon(bk.settings)
        partner = -1
        # nothing found: predict again at the horizon. A plain integer, as a crossing
        # reads it from the book: an ``EventKind`` here would compile ``finish_scan``
        # twice
        kind = np.int64(EventKind.HORIZON if best < np.inf else EventKind.NO_EVENT)
        if has_walls(boundary):
            t_wall, face, undecided = wall_time(p, bk, boundary, i, now, best)
            if t_wall < best:
                best = t_wall
                if undecided:
                    partner = -1
                    kind = np.int64(EventKind.RECHECK)
                else:
                    partner = -2 - face
                    kind = np.int64(EventKind.WALL)
        if shear is not None:
            best, kind = _shear_cap(boundary, bk, cy, now, best, kind)
        if _prefetching(bk):
            prefetch_cells(p, bk, cx, cy, cz, (-1, -1, -1), (1, 1, 1))
            if update_tree:
                prefetch_tree_path(bk, i)
        if shear is None and not defers_pairs(p):
            best, partner, kind, tally = _scan_gathered(p, bk, boundary, i, cx, cy, cz, now,
                                                        best, partner, kind, tally)
        else:
            for dz in range(-1, 2):
                z, sz, z_in = neighbour_cell(boundary, 2, cz, dz, nz, bk.box[2])
                if not z_in:
                    continue
                for dy in range(-1, 2):
                    y, sy, y_in = neighbour_cell(boundary, 1, cy, dy, ny, bk.box[1])
                    if not y_in:
                        continue
                    if shear is not None and sy != 0.0:
                        best, partner, kind, tally = _scan_face(
                            p, bk, boundary, i, cx, y, z, sy, sz, now, best, partner, kind,
                            tally)
                        continue
                    for dx in range(-1, 2):
                        x, sx, x_in = neighbour_cell(boundary, 0, cx, dx, nx, bk.box[0])
                        if not x_in:
                            continue
                        best, partner, kind, tally = scan_cell(
                            p, bk, i, cell_flat(bk, x, y, z),
                            image_shift(boundary, sx, sy, sz), now, best, partner, kind,
                            tally)
    else:
        best = bk.coll_time[i]
        lo = (step if k == 0 else -1, step if k == 1 else -1, step if k == 2 else -1)
        hi = (step if k == 0 else 1, step if k == 1 else 1, step if k == 2 else 1)
        if _prefetching(bk):
            prefetch_cells(p, bk, cx, cy, cz, lo, hi)
            if update_tree:
                prefetch_tree_path(bk, i)
        # the new layer: offset ``step`` along ``k``, all 9 combinations across it
        for a in range(-1, 2):
            for b in range(-1, 2):
                if k == 0:
                    dx, dy, dz = step, a, b
                elif k == 1:
                    dx, dy, dz = a, step, b
                else:
                    dx, dy, dz = a, b, step
                x, sx, x_in = neighbour_cell(boundary, 0, cx, dx, nx, bk.box[0])
                y, sy, y_in = neighbour_cell(boundary, 1, cy, dy, ny, bk.box[1])
                z, sz, z_in = neighbour_cell(boundary, 2, cz, dz, nz, bk.box[2])
                if not (x_in and y_in and z_in):
                    continue
                best, partner, kind, tally = scan_cell(
                    p, bk, i, cell_flat(bk, x, y, z), image_shift(boundary, sx, sy, sz), now,
                    best, partner, kind, tally)
    if defers_pairs(p):
        best, partner, kind, tally = finish_scan(p, bk, boundary, i, now, best, partner, kind,
                                                 tally)
    _count(bk, tally)
    if layer < 0 or best < bk.coll_time[i]:
        _set_collision(bk, i, best, partner, kind)
    bk.cross_time[i], bk.cross_dir[i] = crossing(p, bk, boundary, i, now)
    if update_tree:
        tree_update(bk, i)


def _renamed(f, name):
    """A copy of the Python function ``f`` under the name ``name``: numba compiles and
    caches it apart from ``f`` (its cache files are named after the function)."""
    code = f.__code__.replace(co_name=name)
    if hasattr(code, "co_qualname"):  # Python 3.11 on
        code = code.replace(co_qualname=name)
    g = types.FunctionType(code, f.__globals__, name, f.__defaults__, f.__closure__)
    g.__qualname__ = name
    g.__doc__ = f.__doc__
    return g


#: ``_predict`` as the loop calls it (``advance``, and through ``predict`` ``initialise``
#: and ``drive``), for every model: compiled once, and inlined by LLVM into ``advance``
#: only (``_codegen.inline_only_into``, at the end of this module), after ``advance``'s
#: own optimisation; ``initialise`` and ``drive`` call its machine code. The call passes
#: the whole state, every array of the particles and of the book as its pointer, sizes
#: and strides, about 700 instructions of arguments: in the sphere loop these were where
#: the time went whenever the machine code's layout was unlucky, and the needles run 3%
#: slower with the call than inlined (``docs/performance.md``, "Spheres: where a
#: collision's time goes" and "Cold start"). A copy of ``_predict`` under its own name,
#: so that numba caches it apart from ``_predict`` (compiled for Python callers:
#: ``benchmarks/bench_memory.py``). ``forceinline`` is inherited by the functions numba
#: compiles first while typing it (the model's pair search), so that they are inlined
#: into it.
predict_event = njit(**FORCE_INLINE)(_renamed(_predict.py_func, "_predict_inlined"))


@njit(**JIT, inline="always")
def predict(p, bk, boundary, i, now, update_tree=True):
    """Full prediction for ``i`` at ``now``: its earliest collision with any particle in
    the 27 cells around it, and its cell crossing (``_predict``, through
    ``predict_event``); the tree of events updated if ``update_tree``."""
    predict_event(p, bk, boundary, i, now, np.int64(-1), np.bool_(update_tree),
                  sheared(boundary))


@njit(**JIT)
def initialise(p, bk, boundary):
    """Place every particle in its cell, predict every event and build the tree.

    Positions must be wrapped into the box (inside it along walled directions) and all
    ``tref`` equal to 0.
    """
    n = p.pos.shape[0]
    bk.head[:] = -1
    for i in range(n):
        cx = min(max(int(math.floor(p.pos[i, 0] / bk.cell_size[0])), 0), bk.ncell[0] - 1)
        cy = min(max(int(math.floor(p.pos[i, 1] / bk.cell_size[1])), 0), bk.ncell[1] - 1)
        cz = min(max(int(math.floor(p.pos[i, 2] / bk.cell_size[2])), 0), bk.ncell[2] - 1)
        cell_insert(bk, i, cell_flat(bk, cx, cy, cz))
    for i in range(n):
        predict(p, bk, boundary, i, 0.0, False)
    tree_build(bk)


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
    st = bk.settings[0]
    st.event_time = max(st.event_time - t, 0.0)
    st.sync_time = t


@njit(**JIT, inline="always")
def reset_clock(p, bk, boundary, driving, t):
    """Make ``t`` the clock's new zero: every particle synchronised to it
    (``synchronise``), and what else keeps time on the clock moved with it, the box
    offset of a sheared boundary (``shift_clock``) and the next drive event. At a sample
    and a collision stop (``advance``) and after an interruption between event budgets
    (``EventEngine.synchronise``, from Python). Inlined: as a call from ``advance``,
    spheres ran 4% slower in a paired A/B (``benchmarks/ab.py``, 3 rounds of 60 turns)."""
    shift_clock(boundary, bk, t)
    synchronise(p, bk, t)
    if driving is not None:
        driving.state[0].next_time -= t


@njit(**JIT, inline="always")
def search_horizon(settings):
    """How far ahead a full prediction searches: the ``horizon`` setting, scaled with the
    mean free time as ``E^(-1/2)`` from the energy at which it was set; ``inf`` if unset.

    A pair search costs in proportion to the stretch of time it covers, and without a
    horizon the first pairs of a prediction are searched across their whole
    bounding-sphere windows, many mean free times long in a dense gas, before any
    contact is at hand to cut the others short. Correctness does not depend on the
    value: a particle that finds nothing before its horizon predicts again there (a
    ``HORIZON`` event), and the stored event stays the earliest with every particle in
    reach up to its time, which is all that a crossing and ``advance`` rely on.
    """
    st = settings[0]
    h = st.horizon
    if not h > 0.0:
        return np.inf
    e_ref, e_now = st.horizon_energy, st.energy
    if e_ref > 0.0 and e_now > 0.0:
        return h * math.sqrt(e_ref / e_now)
    return h


@njit(**JIT)
def rebase_horizon(p, bk):
    """The tracked energy has halved since the horizon was set: take the exact energy
    and rescale the horizon to it, so that the tracked energy (the energy at the last
    rebase minus every loss since) never sinks into its own round-off, however far one
    call of ``advance`` cools the gas."""
    h = search_horizon(bk.settings)
    e = kinetic_energy(p)
    st = bk.settings[0]
    st.energy = e
    st.horizon = h
    st.horizon_energy = e


@njit(**JIT)
def collision_time(settings):
    """The TC model's ``t_c`` now: fixed, or scaled with the mean free time as
    ``E^(-1/2)`` from the kinetic energy at which it was set."""
    st = settings[0]
    t_c = st.collision_time
    e_ref, e_now = st.tc_energy, st.energy
    if e_ref > 0.0 and e_now > 0.0:
        return t_c * math.sqrt(e_ref / e_now)
    return t_c


@njit(**JIT, inline="always")
def prefetch_event(p, bk, i):
    """Start loading what the event of particle ``i`` reads, while the current event is
    processed: the event's time, kind and partner, the particle's whole state (a
    needle's second line too: ``mass`` shares it with the axis), the crossing's
    direction and cell links, and what a collision updates.

    Measured by ``benchmarks/bench_memory.py --split`` ("event ahead": all of these for
    the true next event): at ``10^5`` needles the records of the event's particle cost
    9 points of the cost per collision at ``10^3`` when only the first seven were
    prefetched."""
    prefetch(bk.coll_time, i)
    prefetch(bk.cross_time, i)
    prefetch(bk.coll_kind, i)
    prefetch(bk.coll_partner, i)
    prefetch(bk.coll_pcount, i)
    prefetch(bk.cell, i)
    prefetch(p.pos, i)
    prefetch(p.mass, i)
    prefetch(bk.cross_dir, i)
    prefetch(bk.nxt, i)
    prefetch(bk.prv, i)
    prefetch(bk.coll_count, i)
    prefetch(bk.tlast, i)
    prefetch(bk.last_partner, i)
    prefetch(bk.last_side, i)


@njit(**JIT, inline="always")
def record_collision(bk, i, j, vn, t):
    """The bookkeeping of a collision of ``i`` and ``j`` at ``t`` with normal velocity
    ``vn`` (``hooks.collide``): both have changed course (their collision counters
    invalidate every prediction with them), collided at ``t`` (the TC model's clock) and
    with each other (the needles' just-collided pair), and came from the side of
    ``f = r_ij . (u_i x u_j)`` (symmetric in ``i, j``) that ``vn`` tells: ``f' = |u_i x
    u_j| V.n`` at the contact, negative on the way in from ``f > 0``."""
    side = 1.0 if vn <= 0.0 else -1.0
    bk.last_side[i] = side
    bk.last_side[j] = side
    bk.coll_count[i] += 1
    bk.coll_count[j] += 1
    bk.tlast[i] = t
    bk.tlast[j] = t
    bk.last_partner[i] = j
    bk.last_partner[j] = i


@njit(**JIT, inline="always")
def prefetch_touches(p, bk, i):
    """Start loading, all at once, what the event of ``i`` (the next one, its records in
    cache) reads at addresses that only its records give: for a crossing, the links of
    its neighbours in the old cell, the head of the new one and of the 9 cells of the new
    layer, and the partner's collision counter that the staleness check reads; for a
    collision, that counter. Left to the event, these misses come one after another
    (each one's address waits for the one before it, or its use is behind a branch on
    it)."""
    partner = larger(np.int64(bk.coll_partner[i]), 0)
    prefetch(bk.coll_count, partner)
    if not bk.cross_time[i] < bk.coll_time[i]:
        prefetch(p.pos, partner)
        prefetch(p.mass, partner)
        prefetch(bk.tlast, partner)
        prefetch(bk.last_partner, partner)
        prefetch(bk.last_side, partner)
        return
    prefetch(bk.nxt, larger(np.int64(bk.prv[i]), 0))
    prefetch(bk.prv, larger(np.int64(bk.nxt[i]), 0))
    d = np.int64(bk.cross_dir[i])
    k = d // 2
    step = 1 if d % 2 == 0 else -1
    nx, ny, nz = bk.ncell[0], bk.ncell[1], bk.ncell[2]
    cx, cy, cz = cell_coords(bk, bk.cell[i])
    if k == 0:
        cx = wrap(cx + step, nx)
    elif k == 1:
        cy = wrap(cy + step, ny)
    else:
        cz = wrap(cz + step, nz)
    prefetch(bk.head, cell_flat(bk, cx, cy, cz))
    # the new layer, one further along k (a wall's side wraps: a hint, no harm)
    for a in range(-1, 2):
        for b in range(-1, 2):
            if k == 0:
                c = cell_flat(bk, wrap(cx + step, nx), wrap(cy + a, ny), wrap(cz + b, nz))
            elif k == 1:
                c = cell_flat(bk, wrap(cx + a, nx), wrap(cy + step, ny), wrap(cz + b, nz))
            else:
                c = cell_flat(bk, wrap(cx + a, nx), wrap(cy + b, ny), wrap(cz + step, nz))
            prefetch(bk.head, c)


@njit(**JIT)
def drive(p, bk, boundary, driving, t):
    """The drive event at ``t`` (``ase_needles.driving``): the particles it picks are
    moved to ``t`` and changed, counted as having changed course (every prediction with
    them is invalidated, as after a collision; the needles' just-collided pair is
    forgotten, since its motion since the contact is no longer free flight) and predicted
    again; the energy put in is added to the tracked energy. Under Lees-Edwards
    boundaries an Andersen draw is centred on the local flow at ``i``'s ``y`` now
    (``flow_velocity``; 0 for every other boundary)."""
    i, j = pick(driving, p.pos.shape[0])
    move_to(p, i, t)
    if j >= 0:
        move_to(p, j, t)
    de = kick(p, driving, i, j, flow_velocity(boundary, bk, p.pos[i, 1]))
    st = bk.settings[0]
    st.energy += de
    ds = driving.state[0]
    ds.events += 1
    ds.energy_in += de
    bk.coll_count[i] += 1
    bk.last_partner[i] = -1
    if j >= 0:
        ds.changed += 2
        bk.coll_count[j] += 1
        bk.last_partner[j] = -1
        predict(p, bk, boundary, i, t)
        predict(p, bk, boundary, j, t)
    else:
        ds.changed += 1
        predict(p, bk, boundary, i, t)
    schedule(driving, t)


@njit(**JIT)
def advance(p, bk, law, driving, boundary, t_stop, collision_stop, max_events):
    """Process events up to time ``t_stop`` or collision count ``collision_stop``.

    ``law`` is the collision law (``ase_needles.laws``), ``driving`` the compiled random
    driving (``ase_needles.driving``) or ``None``: numba prunes the drive's branches
    before typing for ``None``, so an undriven scene compiles the loop without them.
    ``boundary`` is what the faces of the box do (``engine.boundaries``; wall collisions
    are counted apart, in ``wall_collisions``, not in ``collision_stop``).
    Drive events come first at equal times and do not count in ``max_events``'s
    ``events`` counter (``driving.state``'s ``events`` counts them). Returns a ``Status``:
    ``REACHED_TIME`` (every particle synchronised to ``t_stop``, which becomes the
    clock's zero), ``REACHED_COLLISIONS`` (synchronised to the time of that collision),
    ``EVENT_BUDGET`` (``max_events`` processed; call again) or ``NO_MORE_EVENTS``
    (nothing will ever happen and ``t_stop`` is infinite).
    """
    ctr = bk.counters[0]
    st = bk.settings[0]
    for _ in range(max_events):
        i = np.int64(bk.tree[1])
        t = bk.tree_time[1]
        if driving is not None:
            t_drive = driving.state[0].next_time
            if t_drive <= t and t_drive <= t_stop:
                st.event_time = t_drive
                drive(p, bk, boundary, driving, t_drive)
                continue
        if t > t_stop:
            reset_clock(p, bk, boundary, driving, t_stop)
            return Status.REACHED_TIME
        if t == np.inf:
            return Status.NO_MORE_EVENTS
        st.event_time = t
        ctr.events += 1
        if _prefetching(bk):
            prefetch_touches(p, bk, i)
            prefetch_event(p, bk, runner_up(bk))
        direction = np.int64(-1)  # a crossing's direction; -1: a full prediction
        second = np.int64(-1)  # the collision's partner, predicted after i
        stop = False
        if bk.cross_time[i] < bk.coll_time[i]:
            ctr.crossings += 1
            direction = np.int64(bk.cross_dir[i])
        else:
            kind = bk.coll_kind[i]
            if kind == EventKind.COLLISION:
                j = np.int64(bk.coll_partner[i])
                if bk.coll_count[j] != bk.coll_pcount[i]:
                    # the partner changed course since the prediction
                    ctr.invalidated += 1
                else:
                    move_to(p, i, t)
                    move_to(p, j, t)
                    t_c = collision_time(bk.settings)
                    # TC model: a collision this soon after the last one is elastic
                    elastic = t - bk.tlast[i] < t_c or t - bk.tlast[j] < t_c
                    if elastic:
                        ctr.tc_elastic += 1
                    if is_sheared(boundary):
                        loss, vn = _collide_sheared(p, bk, law, boundary, i, j, elastic, t)
                    else:
                        loss, vn = collide(p, bk, law, i, j, elastic)
                    st.energy -= loss
                    if st.horizon > 0.0 and st.energy < 0.5 * st.horizon_energy:
                        rebase_horizon(p, bk)
                    record_collision(bk, i, j, vn, t)
                    ctr.collisions += 1
                    second = j
                    stop = ctr.collisions >= collision_stop
            elif has_walls(boundary) and kind == EventKind.WALL:
                face = -2 - np.int64(bk.coll_partner[i])
                move_to(p, i, t)
                # TC model: a wall contact this soon after the particle's last collision
                # is elastic, as a pair's is
                elastic = t - bk.tlast[i] < collision_time(bk.settings)
                st.energy -= wall_collide(p, bk, boundary, i, face, elastic)
                if st.horizon > 0.0 and st.energy < 0.5 * st.horizon_energy:
                    rebase_horizon(p, bk)
                bk.coll_count[i] += 1
                bk.tlast[i] = t
                # the wall as the last partner: the prediction after it skips the stretch
                # of motion that has just left this wall (``wall_time``)
                bk.last_partner[i] = -2 - face
                ctr.wall_collisions += 1
            elif kind == EventKind.HORIZON:
                # RECHECK: resume the undecided search from here; HORIZON: search further
                ctr.horizons += 1
        # every prediction of an event at this one call (i's crossing or full
        # prediction, then a collision's partner's): a call passes the whole state,
        # about 700 instructions of arguments, and with a call for each kind of event
        # the loop's hot code outgrew the instruction cache (``docs/performance.md``,
        # "Spheres: where a collision's time goes")
        who = i
        while who >= 0:
            predict_event(p, bk, boundary, who, t, direction, np.bool_(True),
                          sheared(boundary))
            who = second
            second = np.int64(-1)
            direction = np.int64(-1)
        if stop:
            reset_clock(p, bk, boundary, driving, t)
            return Status.REACHED_COLLISIONS
    return Status.EVENT_BUDGET


inline_only_into(predict_event.py_func, (advance.py_func,))

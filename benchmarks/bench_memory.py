"""Where the cost per collision goes as ``N`` grows: the memory hierarchy.

Four measurements, the second without the event loop's bookkeeping:

1. The machine: nanoseconds per dependent load (a pointer chase through a random cycle,
   one element per 64-byte cache line) against the size of the array chased.
2. The engine: nanoseconds per full prediction (``engine._predict``: a particle's 27
   cells, its earliest collision and its cell crossing) for every particle of a scene,
   in three orders:

   - ``cache``: the engine's labels in turn. Large scenes are labelled along a Morton
     curve of the cells, so consecutive predictions share most of their neighbourhood
     and it stays in cache: the cost of the arithmetic;
   - ``random``: particles drawn at random, as events come in a gas: every prediction
     starts in a neighbourhood that is not in cache;
   - ``random+ahead``: the same draws, software-pipelined: while one prediction runs,
     the particle three ahead has its cell and state prefetched, the one two ahead the
     heads of its 27 cells, the next the first particle of each. That is as much as the
     event loop could hide if it knew its next three events in advance (its
     ``_runner_up`` guess of the next one is right about 9 times in 10).

   From ``10^4`` particles on, the cost of a cell crossing (``engine._cross``) is
   measured too, in cache order and at random, each particle crossing once.

Every collision brings at least one prediction at a random place (events come at random
places in a gas), so ``random+ahead - cache``, divided by the cost of a whole collision
in a scene that fits in cache (measured here too, as in ``bench_scaling.py``), estimates
the least growth of the cost per collision that prefetching leaves an engine built on
cell lists (it counts neither the cell crossings nor the partner nor the event tree).

The scenes are those of ``bench_scaling.py`` (needles at ``n L^3 = 0.72``, spheres at
packing fraction 0.3, ``seed=1``), run for 0.2 collisions per particle first. The
predictions overwrite the particles' pending events; the scene is thrown away after.

3. ``--split``: a collision's cost split into the event tree, the partner and the rest.
   A window of the event loop is traced (each event's particle, partner, kind and time)
   and replayed from the same state with the loop's own calls, whole and with one part
   taken out: the tree updates (``no tree``), the partner's search of its 27 cells
   (``no partner search``); and with oracle prefetches one event ahead of the partner's
   state and records (``partner ahead``) or of all the records of the next event's
   particle (``event ahead``), which say how much their cache misses cost. The motion is
   the trace's in every variant, and the full replay must end in the loop's state (it
   says so if not). Each part's growth from the smallest size is printed in points of
   that size's cost per collision, the unit of the scaling targets.
4. ``--decay``: the cost per collision of ``10^5`` needles as the Morton labelling
   made at the build decays with diffusion, against the same state relabelled afresh:
   what a periodic re-sorting of the particle records could gain.

Run:  python benchmarks/bench_memory.py [--quick] [--kind spheres]
      python benchmarks/bench_memory.py --split --kind needles [--sizes 1000,100000]
      python benchmarks/bench_memory.py --decay
"""

import argparse
import time

import numpy as np
from machine import cpu_model, scaling_scene, window_rates
from numba import njit

from ase_needles import EventDrivenDynamics
from ase_needles.engine import cells, loop, tree
from ase_needles.engine.boundaries import Periodic, sheared
from ase_needles.engine.hooks import collide, move_to
from ase_needles.engine.state import EventKind
from ase_needles.vec import prefetch

CHASE_MIB = (0.03, 0.5, 2, 8, 32, 128, 512)
NEEDLES_N = (1_000, 10_000, 100_000)
SPHERES_N = (1_000, 10_000, 100_000, 1_000_000)
PREDICTIONS = 100_000
#: passes over the predictions; the fastest is kept (the machine is shared)
PASSES = 5
#: the boundary of the scenes timed here
PERIODIC = Periodic()
#: crossings are timed from this size on (a pass needs enough particles to cross once)
CROSSINGS_MIN_N = 10_000


@njit(cache=True)
def _chase(nxt, steps):
    j = 0
    for _ in range(steps):
        j = nxt[j]
    return j


def load_latency(mib, steps=2_000_000, seed=0):
    """Nanoseconds per dependent load in a random cycle over ``mib`` MiB (one element per
    cache line)."""
    lines = max(int(mib * 2**20 / 64), 2)
    perm = np.random.default_rng(seed).permutation(lines)
    nxt = np.zeros(lines * 8, np.int64)
    nxt[perm * 8] = np.roll(perm, -1) * 8
    _chase(nxt, 1000)
    start = time.perf_counter()
    _chase(nxt, steps)
    return (time.perf_counter() - start) / steps * 1e9


@njit(cache=True)
def _prefetch_heads(bk, i):
    cx, cy, cz = cells.cell_coords(bk, bk.cell[i])
    nx, ny, nz = bk.ncell[0], bk.ncell[1], bk.ncell[2]
    for dz in range(-1, 2):
        z = cells.wrap(cz + dz, nz)
        for dy in range(-1, 2):
            y = cells.wrap(cy + dy, ny)
            for dx in range(-1, 2):
                prefetch(bk.head, cells.cell_flat(bk, cells.wrap(cx + dx, nx), y, z))


@njit(cache=True)
def _predictions(p, bk, boundary, order, ahead):
    m = order.shape[0]
    for k in range(m):
        if ahead:
            # three stages, each on data the one before has loaded: a particle's cell,
            # then the heads of its 27 cells, then the first particle of each
            if k + 3 < m:
                prefetch(bk.cell, order[k + 3])
                prefetch(p.pos, order[k + 3])
            if k + 2 < m:
                _prefetch_heads(bk, order[k + 2])
            if k + 1 < m:
                cx, cy, cz = cells.cell_coords(bk, bk.cell[order[k + 1]])
                cells.prefetch_cells(p, bk, cx, cy, cz, (-1, -1, -1), (1, 1, 1))
        loop.predict(p, bk, boundary, order[k], 0.0, False)


def _relaxed_engine(kind, n):
    """The engine's particles and book of the scene after 0.2 collisions per particle,
    synchronised (every ``tref`` is 0)."""
    atoms, e = scaling_scene(kind, n)
    dyn = EventDrivenDynamics(atoms, 1.0, restitution=e, progress=False)
    dyn.run_until(collisions_per_particle=0.2)
    return dyn.engine.particles, dyn.engine.book


def prediction_costs(kind, n, predictions=PREDICTIONS, seed=0):
    """Nanoseconds per full prediction in the three orders (see the module docstring)."""
    p, bk = _relaxed_engine(kind, n)
    orders = {"cache": np.arange(predictions) % n,
              "random": np.random.default_rng(seed).integers(0, n, predictions)}
    out = {}
    for name, order, ahead in (("cache", orders["cache"], False),
                               ("random", orders["random"], False),
                               ("random+ahead", orders["random"], True)):
        _predictions(p, bk, PERIODIC, order[:100], ahead)  # compile
        best = np.inf
        for _ in range(PASSES):
            start = time.thread_time()
            _predictions(p, bk, PERIODIC, order, ahead)
            best = min(best, time.thread_time() - start)
        out[name] = best / predictions * 1e9
    return out


@njit(cache=True)
def _crossings(p, bk, boundary, order):
    for i in order:
        loop.cross(p, bk, boundary, i, bk.cross_time[i])


def crossing_costs(kind, n, passes=PASSES, seed=0):
    """Nanoseconds per cell crossing (``engine._cross``: the move to the next cell and
    the search of the layer of 9 cells it brings into reach), in cache order and at
    random, each pass on particles that have not crossed yet and whose next event is a
    crossing."""
    p, bk = _relaxed_engine(kind, n)
    crossing = np.flatnonzero(bk.cross_time < bk.coll_time)
    crossing = np.random.default_rng(seed).permutation(crossing)
    m = len(crossing) // (2 * passes)
    _crossings(p, bk, PERIODIC, crossing[:0])  # compile
    out = {"cache": np.inf, "random": np.inf}
    for k in range(passes):
        for j, name in enumerate(out):
            some = crossing[(2 * k + j) * m:(2 * k + j + 1) * m]
            order = np.sort(some) if name == "cache" else some
            start = time.thread_time()
            _crossings(p, bk, PERIODIC, order)
            out[name] = min(out[name], (time.thread_time() - start) / m * 1e9)
    return out


def collision_cost(kind, n, window, repeats=5):
    """Nanoseconds of CPU time per collision of a whole run of the scene (median of
    ``repeats`` windows of ``window`` collisions, after 2 collisions per particle), and
    the cell crossings per collision in those windows."""
    atoms, e = scaling_scene(kind, n)
    dyn = EventDrivenDynamics(atoms, 1.0, restitution=e, progress=False)
    dyn.run_until(collisions_per_particle=2.0)
    before = dyn.statistics()
    rates = window_rates(dyn, window, repeats, time.thread_time)
    after = dyn.statistics()
    crossings = ((after["crossings"] - before["crossings"])
                 / (after["collisions"] - before["collisions"]))
    return 1e9 / float(np.median(rates)), crossings


# ---------------------------------------------------------------------------------------
# 3. The split of a collision's cost: the event tree and the partner (``--split``)

#: event kinds of a trace
CROSSING, COLLISION, REPREDICT = 0, 1, 2
#: replay variants: (name, update the tree, search the partner's 27 cells, prefetch the
#: next collision's partner one event ahead)
#: "event ahead" replaces the loop's prefetch of the likely next event (``runner_up``'s
#: cell, times, kind, partner and first line of state) by the trace's next event, all of
#: its records and its whole state (two lines for a needle)
#: "no crossing search": a crossing moves the particle into its next cell and predicts
#: the crossing after, without searching the new layer of cells; "no own search": the
#: particle of a collision or a re-prediction does not search its 27 cells (its
#: partner does, as in the loop) and gets a horizon event
REPLAYS = (
    ("replay", True, True, False, False, True, True),
    ("no tree", False, True, False, False, True, True),
    ("no partner search", True, False, False, False, True, True),
    ("no crossing search", True, True, False, False, False, True),
    ("no own search", True, True, False, False, True, False),
    ("partner ahead", True, True, True, False, True, True),
    ("event ahead", True, True, False, True, True, True),
)


@njit(cache=True)
def _trace(p, bk, law, boundary, ev_i, ev_j, ev_kind, ev_t):
    """Run the event loop one event at a time (``loop.advance`` with a budget of one)
    and record each event: its particle, its partner (a collision), its kind and time."""
    m = ev_i.shape[0]
    for k in range(m):
        i = bk.tree[1]
        t = bk.tree_time[1]
        ev_i[k] = i
        ev_t[k] = t
        ev_j[k] = -1
        if bk.cross_time[i] < bk.coll_time[i]:
            ev_kind[k] = CROSSING
        elif (bk.coll_kind[i] == EventKind.COLLISION
              and bk.coll_count[bk.coll_partner[i]] == bk.coll_pcount[i]):
            ev_kind[k] = COLLISION
            ev_j[k] = bk.coll_partner[i]
        else:
            ev_kind[k] = REPREDICT
        loop.advance(p, bk, law, None, boundary, np.inf, np.iinfo(np.int64).max, 1)


@njit(cache=True)
def _prefetch_partner(p, bk, j):
    """The loads of a collision's partner before its prediction: its state and records."""
    prefetch(p.pos, j)
    prefetch(p.tref, j)
    prefetch(bk.coll_count, j)
    prefetch(bk.tlast, j)
    prefetch(bk.last_partner, j)
    prefetch(bk.last_side, j)
    prefetch(bk.cell, j)


@njit(cache=True)
def _prefetch_all(p, bk, i):
    """Every record of particle ``i`` that an event of its own reads."""
    loop.prefetch_event(p, bk, i)
    # a needle's second line of state (axis, angular velocity, mass); a sphere's mass
    prefetch(p.mass, i)
    prefetch(bk.cross_dir, i)
    prefetch(bk.nxt, i)
    prefetch(bk.prv, i)
    prefetch(bk.coll_count, i)
    prefetch(bk.tlast, i)
    prefetch(bk.last_partner, i)
    prefetch(bk.last_side, i)
    prefetch(bk.image, i)
    prefetch(bk.tree_time, bk.tree.shape[0] // 2 + i)


@njit(cache=True)
def _no_search(p, bk, boundary, i, t, tree_on):
    """What a prediction leaves besides its search: a horizon event and the crossing."""
    bk.coll_time[i] = t + loop.search_horizon(bk.settings)
    bk.coll_kind[i] = EventKind.HORIZON
    bk.coll_partner[i] = -1
    bk.cross_time[i], bk.cross_dir[i] = cells.crossing(p, bk, boundary, i, t)
    if tree_on:
        tree.tree_update(bk, i)


@njit(cache=True)
def _move_across(p, bk, boundary, i, t, tree_on):
    """A crossing without its search: ``i`` into its next cell (the periodic image
    counted at the box's face, as ``loop._predict`` does) and its next crossing."""
    move_to(p, i, t)
    d = bk.cross_dir[i]
    k = d // 2
    cc = cells.cell_coords(bk, bk.cell[i])
    c = [cc[0], cc[1], cc[2]]
    c[k] += 1 if d % 2 == 0 else -1
    if c[k] >= bk.ncell[k]:
        c[k] = 0
        p.pos[i, k] -= bk.box[k]
        bk.image[i, k] += 1
    elif c[k] < 0:
        c[k] = bk.ncell[k] - 1
        p.pos[i, k] += bk.box[k]
        bk.image[i, k] -= 1
    cells.cell_remove(bk, i)
    cells.cell_insert(bk, i, cells.cell_flat(bk, c[0], c[1], c[2]))
    bk.cross_time[i], bk.cross_dir[i] = cells.crossing(p, bk, boundary, i, t)
    if tree_on:
        tree.tree_update(bk, i)


@njit(cache=True)
def _replay(p, bk, law, boundary, ev_i, ev_j, ev_kind, ev_t, ahead, tree_on, partner_search,
            partner_ahead, event_ahead, crossing_search, own_search):
    """The traced events again, from the state the trace started in, with the work of
    ``loop.advance`` for each (the same calls, its prefetches included: the loads that
    the event's own records address, ``loop.prefetch_touches``, and the likely next
    event's, both only where the loop makes them), except what the flags take out:

    - ``tree_on`` False: no tree update (the next event comes from the trace, and the
      likely next event prefetched is the trace's next, as ``runner_up`` guesses it);
    - ``partner_search`` False: the partner of a collision moves and collides but does
      not search its 27 cells; it gets its cell crossing and a horizon event, so that
      the crossings it has later do what a crossing after a fruitless prediction does;
    - ``partner_ahead``: the state and records of the next collision's partner are
      prefetched one event or more ahead (``ahead[k]``: that partner, or -1);
    - ``event_ahead``: the next event's particle has all its records prefetched
      (``_prefetch_all``) instead of ``runner_up``'s few, at every size (an oracle);
    - ``crossing_search`` False: a crossing moves the particle into its next cell
      without searching the new layer (``_move_across``);
    - ``own_search`` False: the particle of a collision or of a re-prediction does not
      search its 27 cells (``_no_search``).

    The motion is the trace's in every variant (the collisions and the crossings are
    the same), so the variants differ by the work they leave out.
    """
    st = bk.settings[0]
    m = ev_i.shape[0]
    # the loop prefetches only in scenes that outgrow the caches (``loop._prefetching``)
    prefetching = loop._prefetching(bk)
    for k in range(m):
        i = ev_i[k]
        t = ev_t[k]
        st.event_time = t
        if prefetching:
            loop.prefetch_touches(bk, i)
        if event_ahead:
            if k + 1 < m:
                _prefetch_all(p, bk, ev_i[k + 1])
        elif prefetching and tree_on:
            loop.prefetch_event(p, bk, tree.runner_up(bk))
        elif prefetching and k + 1 < m:
            loop.prefetch_event(p, bk, ev_i[k + 1])
        if partner_ahead and ahead[k] >= 0:
            _prefetch_partner(p, bk, ahead[k])
        kind = ev_kind[k]
        if kind == CROSSING:
            if crossing_search:
                loop._predict(p, bk, boundary, i, t, np.int64(bk.cross_dir[i]), tree_on,
                              sheared(boundary))
            else:
                _move_across(p, bk, boundary, i, t, tree_on)
            continue
        if kind == REPREDICT:
            if own_search:
                loop._predict(p, bk, boundary, i, t, np.int64(-1), tree_on, sheared(boundary))
            else:
                move_to(p, i, t)
                _no_search(p, bk, boundary, i, t, tree_on)
            continue
        j = ev_j[k]
        move_to(p, i, t)
        move_to(p, j, t)
        t_c = loop.collision_time(bk.settings)
        elastic = t - bk.tlast[i] < t_c or t - bk.tlast[j] < t_c
        loss, vn = collide(p, bk, law, i, j, elastic)
        st.energy -= loss
        loop.record_collision(bk, i, j, vn, t)
        if st.horizon > 0.0 and st.energy < 0.5 * st.horizon_energy:
            loop.rebase_horizon(p, bk)
        if own_search:
            loop._predict(p, bk, boundary, i, t, np.int64(-1), tree_on, sheared(boundary))
        else:
            _no_search(p, bk, boundary, i, t, tree_on)
        if partner_search:
            loop._predict(p, bk, boundary, j, t, np.int64(-1), tree_on, sheared(boundary))
        else:
            _no_search(p, bk, boundary, j, t, tree_on)
    loop.synchronise(p, bk, ev_t[m - 1])


def _snapshot(engine):
    return [a.copy() for a in engine.particles], [a.copy() for a in engine.book]


def _restore(engine, saved):
    # in place: the engine's arrays keep their addresses (one buffer, state.carve)
    for a, b in zip(engine.particles, saved[0], strict=True):
        a[...] = b
    for a, b in zip(engine.book, saved[1], strict=True):
        if a.flags.writeable:  # the box and its cells are read-only and never change
            a[...] = b


def event_split(kind, n, collisions, rounds=3, warm=0.5):
    """Nanoseconds of thread CPU time per collision of one window of ``collisions``
    collisions, run by the event loop and replayed in the variants of ``REPLAYS``, each
    from the same state, interleaved over ``rounds``; median of the rounds for each.

    Returns ``(costs, events per collision, collisions in the window, final-state check)``
    where the check says whether the full replay ended in the loop's state.
    """
    atoms, e = scaling_scene(kind, n)
    dyn = EventDrivenDynamics(atoms, 1.0, restitution=e, progress=False)
    dyn.run_until(collisions_per_particle=warm)
    engine = dyn.engine
    saved = _snapshot(engine)
    # the trace: as many events as the window's collisions take
    c0 = engine.collisions
    e0 = engine.counters()["events"]
    engine.advance(collisions=c0 + collisions, max_events=10**9)
    events = engine.counters()["events"] - e0
    after_loop = engine.particles.pos.copy()
    _restore(engine, saved)
    ev_i = np.empty(events, np.int64)
    ev_j = np.empty(events, np.int64)
    ev_kind = np.empty(events, np.int64)
    ev_t = np.empty(events)
    _trace(engine.particles, engine.book, engine.law, engine.boundary, ev_i, ev_j, ev_kind, ev_t)
    done = int(np.sum(ev_kind == COLLISION))
    # the partner of the next collision after each event (not the event's own)
    ahead = np.full(events, -1, np.int64)
    nxt = -1
    for k in range(events - 1, -1, -1):
        ahead[k] = nxt
        if ev_kind[k] == COLLISION:
            nxt = ev_j[k]
    costs = {"event loop": []} | {name: [] for name, *_ in REPLAYS}
    same = True
    for r in range(rounds):
        _restore(engine, saved)
        start = time.thread_time()
        engine.advance(collisions=c0 + collisions, max_events=10**9)
        costs["event loop"].append((time.thread_time() - start) / done * 1e9)
        for name, *flags in REPLAYS:
            _restore(engine, saved)
            start = time.thread_time()
            _replay(engine.particles, engine.book, engine.law, engine.boundary, ev_i, ev_j,
                    ev_kind, ev_t, ahead, *flags)
            costs[name].append((time.thread_time() - start) / done * 1e9)
            if r == 0 and name == "replay":
                same = bool(np.array_equal(engine.particles.pos, after_loop))
    return {k: np.array(v) for k, v in costs.items()}, events / done, done, same


def _parts(c):
    """The parts of a collision's cost from the replays' costs (per round)."""
    return {"tree": c["replay"] - c["no tree"],
            "partner search": c["replay"] - c["no partner search"],
            "crossing searches": c["replay"] - c["no crossing search"],
            "own searches": c["replay"] - c["no own search"],
            "partner's misses": c["replay"] - c["partner ahead"],
            "event records' misses": c["replay"] - c["event ahead"]}


def _quartiles(x):
    q1, q2, q3 = np.percentile(x, (25, 50, 75))
    return f"{q2:,.0f} ({q1:,.0f} to {q3:,.0f})"


def print_split(kind, sizes, collisions, rounds):
    """The split table: each size's cost per collision by the loop and the replays, the
    parts (a replay's cost less that of the replay without the part, per round: median
    and quartiles over the rounds) and their growth from the smallest size in points of
    its cost per collision (the difference of the medians)."""
    rows = {}
    for n in sizes:
        rows[n] = event_split(kind, n, collisions, rounds)
        costs, per, done, same = rows[n]
        print(f"  {kind} N={n:,}: {done:,} collisions, {per:.2f} events each; ns per "
              "collision, median (quartiles) of the rounds:", flush=True)
        for name, c in costs.items():
            print(f"    {name:>24}: {_quartiles(c)}")
        for name, c in _parts(costs).items():
            print(f"    {'part: ' + name:>30}: {_quartiles(c)}")
        if not same:
            print("    (the replay did NOT end in the loop's state)")
    ref = rows[sizes[0]][0]
    base = float(np.median(ref["event loop"]))
    print(f"  growth from N={sizes[0]:,}, in points of its cost per collision "
          f"({base:,.0f} ns; medians):")
    p0 = {k: float(np.median(v)) for k, v in _parts(ref).items()}
    for n in sizes[1:]:
        c = rows[n][0]
        p1 = {k: float(np.median(v)) for k, v in _parts(c).items()}
        line = [f"{k} {100 * (float(np.median(c[k])) - float(np.median(ref[k]))) / base:+.0f}"
                for k in ("event loop", "replay")]
        line += [f"{k} {100 * (p1[k] - p0[k]) / base:+.0f}" for k in p1]
        print(f"    N={n:,}: " + "; ".join(line), flush=True)


def order_decay(kind, n, stages=(1, 2, 4, 8), window=20_000, repeats=3):
    """Cost per collision (ns of thread CPU time, each of ``repeats`` windows) as the
    Morton labelling of the engine decays: after the build (0.2 collisions per
    particle), then at each of ``stages`` collisions per particle, in the decayed order
    and right after the engine is rebuilt from the same state (``resync``: labelled
    along the Morton curve afresh, the physics unchanged)."""
    atoms, e = scaling_scene(kind, n)
    dyn = EventDrivenDynamics(atoms, 1.0, restitution=e, progress=False)

    def costs():
        eng = dyn.engine
        out = []
        for _ in range(repeats):
            c0 = eng.collisions
            start = time.thread_time()
            eng.advance(collisions=c0 + window, max_events=10**9)
            out.append((time.thread_time() - start) / (eng.collisions - c0) * 1e9)
        return out

    dyn.run_until(collisions_per_particle=0.2)
    rows = [(0.2, costs(), None)]
    for cpp in stages:
        dyn.run_until(collisions_per_particle=cpp)
        decayed = costs()
        dyn.resync()
        rows.append((cpp, decayed, costs()))
    return rows


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true",
                        help="needles to 10**4, spheres to 10**5, chase to 128 MiB")
    parser.add_argument("--kind", choices=("needles", "spheres", "both"), default="both")
    parser.add_argument("--split", action="store_true",
                        help="only the split of a collision's cost (tree, partner)")
    parser.add_argument("--sizes", default="1000,100000",
                        help="the sizes of --split (the first is the reference)")
    parser.add_argument("--collisions", type=int, default=20_000,
                        help="the window of --split")
    parser.add_argument("--rounds", type=int, default=3, help="rounds of --split")
    parser.add_argument("--decay", action="store_true",
                        help="only the cost as the Morton order decays (needles, 10**5)")
    args = parser.parse_args(argv)
    print(f"CPU: {cpu_model()}")
    if args.decay:
        print("ns per collision (thread CPU time) of 10**5 needles, windows of 20,000, "
              "as the Morton labelling decays, and right after relabelling:")
        for cpp, decayed, fresh in order_decay("needles", 100_000):
            line = ", ".join(f"{c:,.0f}" for c in decayed)
            if fresh is None:
                print(f"  after the build ({cpp} per particle): {line}")
            else:
                print(f"  at {cpp} collisions per particle: decayed {line}; relabelled "
                      + ", ".join(f"{c:,.0f}" for c in fresh), flush=True)
        return
    if args.split:
        kinds = ("needles", "spheres") if args.kind == "both" else (args.kind,)
        sizes = [int(s) for s in args.sizes.split(",")]
        print(f"the split of a collision's cost (ns of thread CPU time per collision, "
              f"median of {args.rounds} interleaved rounds):")
        for kind in kinds:
            print_split(kind, sizes, args.collisions, args.rounds)
        return
    print("dependent loads (pointer chase, one per cache line):")
    for mib in CHASE_MIB[:-1] if args.quick else CHASE_MIB:
        print(f"  {mib:>7.2f} MiB: {load_latency(mib):6.1f} ns", flush=True)
    print(f"full predictions, ns each (fastest of {PASSES} passes of {PREDICTIONS:,}; CPU "
          "time of the thread):")
    kinds = ("needles", "spheres") if args.kind == "both" else (args.kind,)
    for kind in kinds:
        sizes = NEEDLES_N if kind == "needles" else SPHERES_N
        # the whole cost of a collision where everything is in cache, against which the
        # out-of-cache prediction that every collision brings is weighed
        base, per = collision_cost(kind, sizes[0], 20_000 if kind == "needles" else 300_000)
        print(f"  {kind}: a collision at N={sizes[0]:,} (all in cache) costs {base:,.0f} ns; "
              f"{per:.2f} cell crossings per collision")
        for n in sizes[:-1] if args.quick else sizes:
            c = prediction_costs(kind, n)
            extra = c["random+ahead"] - c["cache"]
            print(f"  {kind:>8} N={n:>9,}: cache {c['cache']:6.0f}, random "
                  f"{c['random']:6.0f} (x{c['random'] / c['cache']:.2f}), random+ahead "
                  f"{c['random+ahead']:6.0f} (x{c['random+ahead'] / c['cache']:.2f}); "
                  f"prefetched, that prediction adds {extra / base:+.0%} to a collision",
                  flush=True)
            if n >= CROSSINGS_MIN_N:
                x = crossing_costs(kind, n)
                print(f"  {'':>8} {'':>11}  a crossing: cache {x['cache']:6.0f}, random "
                      f"{x['random']:6.0f} (x{x['random'] / x['cache']:.2f}); at random, "
                      f"{per:.2f} of them add {per * (x['random'] - x['cache']) / base:+.0%} "
                      "to a collision",
                      flush=True)


if __name__ == "__main__":
    main()

"""The event engine: exact event-driven dynamics of hard particles, written once for
every particle model and collision law.

Layout (``docs/engine.md`` has the design and the measurements behind it):

- ``engine.state``: named event kinds and statuses, the bookkeeping ``Book``, the
  settings and counters records;
- ``engine.cells``: linked cells; ``engine.tree``: the tournament tree of events;
- ``engine.loop``: prediction, crossings, collisions, synchronisation, and ``advance``,
  the whole event loop in one compiled function that returns to Python only at
  sampling points;
- ``engine.hooks``: what the loop asks of a particle model (``ase_needles.models``) and
  of a collision law (``ase_needles.laws``), resolved when numba compiles the loop for a
  scene, so a scene runs only its own model's kernels and its own law's arithmetic;
- here: ``EventEngine``, the Python handle that builds the state of one scene.

Memory: every event touches a random particle, so the costs that grow with ``N`` are
cache misses. Large scenes are relabelled along a Morton curve of the cells (neighbours
get nearby labels; ``EventEngine.order`` keeps the caller's order for the outside), a
particle's state is one record (a model's ``pack``), all bookkeeping lives in one buffer
(``state.carve``), and the loads of a prediction's cells, of the tree path it will update
and of the likely next event are issued ahead (``vec.prefetch``).
"""

import contextlib
import signal
import threading

import numpy as np

from . import relabel
from .boundaries import OPEN, Periodic
from .loop import advance, collision_time, initialise, reset_clock, search_horizon
from .state import COUNTERS, SETTINGS, Book, EventKind, PairStatus, Status, carve

#: Scenes of at least this many particles are relabelled in spatial order when the engine
#: is built. The cell searches visit a particle's neighbours in the 27 cells around it; in
#: the user's labelling those sit anywhere in the arrays, and once the arrays outgrow the
#: caches every candidate is a cache miss (measured on spheres, ``phi = 0.3``: a full
#: prediction costs 1.4 us in random order against 0.7 us in cell order at ``N = 32000``).
#: Smaller scenes fit in cache and keep the user's labels, so their engine arrays read in
#: the user's order.
SORT_MIN_PARTICLES = 4096
#: The interval to ask for (``resort_every``; off by default) when a relabelled scene is to
#: be relabelled again (``EventEngine.relabel``) once its gas has done this many collisions
#: per particle since the last ordering (``relabel_if_due``), as the
#: particles diffuse away from the order. Measured in paired long runs of needles
#: (``benchmarks/bench_resort.py``; ``docs/performance.md``, "Built: periodic
#: re-sorting along the Morton curve"): every 2 against never, the whole run 2.1%
#: faster at ``10^5`` and 0.9-2.7% at ``4 x 10^5`` (every 4: -0.1% and -0.7%); within
#: the machine's noise, the relabellings under load taking back most of a 3-4% gain, so
#: it is not on by default (it would change large needle runs in their last bits for a
#: gain not measured beyond the noise)
RESORT_COLLISIONS_PER_PARTICLE = 2.0
#: linked cells kept per particle at most (with at least ``MIN_CELL_CAP`` in all): cells
#: one interaction range wide number ``V / reach^3``, which in a dilute scene is far more
#: than the particles (mostly empty cells, and memory growing with the box, not with
#: ``N``); beyond the cap the cells are made wider, which changes no motion
MAX_CELLS_PER_PARTICLE = 32
MIN_CELL_CAP = 2**15
#: events in one call of the compiled loop when ``EventEngine.advance`` is to reach its
#: stop (``max_events=None``); between two calls Python handles a Ctrl-C
ADVANCE_CHUNK = 200_000


def cell_grid(box, reach, n):
    """Linked cells per direction: cells at least ``reach`` wide, as many as fit, but no
    more than ``MAX_CELLS_PER_PARTICLE * n`` (or ``MIN_CELL_CAP``) in all, and at least
    3 a side where the box holds 3 reaches."""
    per = np.maximum(np.floor(np.asarray(box, dtype=np.float64) / reach), 1.0)
    cap = max(MAX_CELLS_PER_PARTICLE * n, MIN_CELL_CAP)
    with np.errstate(over="ignore"):
        while np.prod(per) > cap and per.max() > 3:
            k = int(np.argmax(per))
            per[k] = max(3.0, np.floor(per[k] / 2.0))
    return per.astype(np.int64)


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
    return relabel.morton_order(c)


def _next_pow2(n):
    p = 1
    while p < n:
        p *= 2
    return p


@contextlib.contextmanager
def _interrupts_held():
    """Hold a Ctrl-C (SIGINT) that arrives inside the block until the block is done.

    A stop of the compiled loop moves the particles' clock to the stop; the engine's
    ``clock`` follows in Python right after. A ``KeyboardInterrupt`` raised between the
    two would leave ``clock`` behind the particles by the whole stop, silently. The
    compiled loop cannot be interrupted anyway, so holding the signal over the block
    delays nothing a user would see. Outside the main thread (no signal handlers there)
    or with SIGINT ignored or at the system default, the block runs as it is.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.getsignal(signal.SIGINT)
    if not callable(previous):
        yield
        return
    held = []
    signal.signal(signal.SIGINT, lambda signum, frame: held.append((signum, frame)))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if held:
        previous(*held[0])


class EventEngine:
    """Owns the compiled state of one scene and advances it.

    Parameters
    ----------
    model : models.ParticleModel
        The scene's particle model.
    positions, velocities : ndarray (n, 3)
        Positions (wrapped into the box here) and velocities; copied.
    masses : ndarray (n,)
    arrays : dict
        The model's per-particle arrays (``model.arrays``) by name; copied.
    box : array_like (3,)
        Orthorhombic box lengths.
    law : tuple
        The collision law (``laws.make_law``); its type picks the collision kernel.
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
    image : ndarray (n, 3) of int, optional
        Periodic images the particles are in already (a resumed run); the wrap of
        positions outside the box adds to them. ``images()`` gives them as they go.
    driving : tuple or None
        The compiled random driving (``ase_needles.driving.compile_driving``; ``None``:
        none). Its state (next event time on this engine's clock, generator) is used in
        place, so a rebuilt engine given the same object goes on with it.
    boundary : tuple, optional
        What the faces of the box do (``engine.boundaries``): ``Periodic()`` (the
        default) or ``Walls``, whose type picks the loop's wall code. Positions are
        wrapped along periodic directions only; along walled ones they must lie inside
        the box (the dynamics class checks).
    sort : bool or None
        Relabel the particles in spatial order (``spatial_order``); ``None``: for scenes
        of at least ``SORT_MIN_PARTICLES``. The engine's arrays are then in its own order:
        ``order`` maps it to the caller's and ``in_caller_order`` reads an array back.
    resort_every : float
        Collisions per particle between relabellings of a relabelled engine
        (``relabel_if_due``; ``RESORT_COLLISIONS_PER_PARTICLE`` is the measured choice); 0
        (the default) or ``inf``: never after the build. An engine built without ``sort``
        is never relabelled.
    """

    def __init__(self, model, positions, velocities, masses, arrays, box, *, law,
                 collision_time, graze, time=0.0, collisions=0, horizon=0.0, sort=None,
                 image=None, driving=None, boundary=None,
                 resort_every=0.0):
        self.model = model
        self.law = law
        self.driving = driving
        self.boundary = Periodic() if boundary is None else boundary
        pos = np.array(positions, dtype=np.float64)
        n = pos.shape[0]
        box = np.asarray(box, dtype=np.float64)
        state = {name: np.array(arrays[name], dtype=np.float64) for name in model.arrays}
        state["mass"] = np.array(masses, dtype=np.float64)
        ncell = cell_grid(box, model.reach(state), n)
        # wrapped before their cells are known; the wrap is counted in the images
        wrapped = pos % box
        if hasattr(self.boundary, "kind"):
            # along walled directions the positions stay as they are (inside the box)
            closed = np.asarray(self.boundary.kind)[0::2] != OPEN
            wrapped[:, closed] = pos[:, closed]
        shift = np.rint((pos - wrapped) / box).astype(np.int64)
        pos = wrapped
        if image is not None:
            shift += np.asarray(image, dtype=np.int64)
        vel = np.array(velocities, dtype=np.float64)
        if sort is None:
            sort = n >= SORT_MIN_PARTICLES
        #: ``order[k]``: the caller's index of the engine's particle ``k``
        self.order = spatial_order(pos, box / ncell, ncell) if sort else None
        if self.order is not None:
            pos, vel = pos[self.order], vel[self.order]
            state = {name: a[self.order] for name, a in state.items()}
            shift = shift[self.order]
        self.particles = model.pack(pos, vel, state)
        leaves = _next_pow2(max(n, 2))
        scan = n if model.deferred_search else 1
        # the candidates of a gathered scan (loop._scan_gathered): each particle once,
        # or along an axis of 2 cells twice, of 1 cell three times; 27 heads at least
        repeats = int(np.prod([{1: 3, 2: 2}.get(int(c), 1) for c in ncell]))
        gathered = 0 if model.deferred_search else max(27, n * repeats)
        # labels, links and counters in 32 bits, kinds and directions in 8: the integer
        # bookkeeping of 10^5 needles (cells, links, events, tree winners) is 4.6 MB
        # instead of 10.4, and what an event touches 22.7 MB instead of 28.5 beside a
        # 32 MiB L3 (paired A/B: +5% collisions/s at 10^5 needles, none at 10^3;
        # docs/performance.md, "The scaling gap"). A collision counter that wraps still
        # compares equal only to itself
        a = carve({
            "cell": (n, np.int32, 0),
            "head": (int(np.prod(ncell)), np.int32, -1),
            "nxt": (n, np.int32, -1),
            "prv": (n, np.int32, -1),
            "coll_time": (n, np.float64, np.inf),
            "coll_kind": (n, np.int8, int(EventKind.NO_EVENT)),
            "coll_partner": (n, np.int32, -1),
            "coll_pcount": (n, np.int32, 0),
            "cross_time": (n, np.float64, np.inf),
            "cross_dir": (n, np.int8, -1),
            "coll_count": (n, np.int32, 0),
            "tlast": (n, np.float64, -np.inf),
            "last_partner": (n, np.int32, -1),
            "last_side": (n, np.float64, 0.0),
            "tree": (2 * leaves, np.int32, 0),
            "tree_time": (2 * leaves, np.float64, np.inf),
            "image": ((n, 3), np.int64, 0),
        })
        a["image"][:] = shift
        settings = np.zeros(1, SETTINGS)
        s = settings[0]
        s["collision_time"] = collision_time
        s["graze"] = graze
        s["horizon"] = horizon
        for name, value in model.settings.items():
            s[name] = value
        self.book = Book(
            box=box,
            ncell=ncell,
            cell_size=box / ncell,
            counters=np.zeros(1, COUNTERS),
            settings=settings,
            # the pairs of one scan of cells waiting for their search (finish_scan)
            scan_n=np.zeros(1, np.int64),
            scan_idx=np.zeros(max(scan, gathered), np.int64),
            scan_order=np.zeros(max(scan, gathered), np.int64),
            # columns (models.needles._defer): relative position (3), bound, end,
            # partner's axis (3), start, relative velocity (3), partner's rotation
            # frame (3) and length, whether the bound is a step taken, the partner's
            # |w|, |v|; and one row more, the last, for the model's own use between
            # the two predictions of a collision (models.needles._recall)
            scan_val=np.zeros((max(scan + 1, 27), 19)),
            **a,
        )
        self.book.counters[0]["collisions"] = collisions
        self.particles.tref[:] = 0.0
        self.clock = float(time)
        initialise(self.particles, self.book, self.boundary)
        self.resort_every = float(resort_every)
        #: the collision count at the last ordering of the labels (the build's)
        self.ordered_at = int(collisions)

    @property
    def settings(self):
        """The settings record (``engine.state.SETTINGS``), writable: ``settings["energy"]``."""
        return self.book.settings[0]

    def in_caller_order(self, a):
        """Per-particle array ``a`` of the engine (e.g. ``particles.pos``), as a new array
        in the caller's order of the particles."""
        if self.order is None:
            return np.array(a, copy=True)
        out = np.empty_like(a)
        out[self.order] = a
        return out

    def relabel(self):
        """Relabel the particles along the Morton curve of the cells they are in now
        (``relabel.permute``: every per-particle array in place, partners and cell links
        mapped, the event tree rebuilt), and compose ``order`` with it, so that the
        caller's order of every array read back (``in_caller_order``) is unchanged.

        Valid whenever ``advance`` has returned; the run goes on as it would have (each
        cell's list keeps its order, so predictions visit the same candidates in the
        same sequence; only events at exactly equal times may be taken in another
        order). An engine built without ``sort`` is given an ``order`` here."""
        perm = relabel.cell_order(self.book)
        relabel.permute(self.particles, self.book, perm)
        self.order = perm if self.order is None else self.order[perm]
        self.ordered_at = self.collisions

    def relabel_if_due(self):
        """``relabel`` if the engine was built in spatial order and its gas has done
        ``resort_every`` collisions per particle since the last ordering; returns
        whether it did. The dynamics calls it at every sample, where the engine is
        synchronised."""
        n = self.book.cell.shape[0]
        if (self.order is None or not 0.0 < self.resort_every < np.inf
                or 2.0 * (self.collisions - self.ordered_at) < self.resort_every * n):
            return False
        self.relabel()
        return True

    def images(self):
        """Periodic image of every particle, ``(n, 3)`` integers in the caller's order:
        ``positions + image * box`` is the unwrapped position."""
        return self.in_caller_order(self.book.image)

    @property
    def time(self):
        """Simulation time of the synchronised state."""
        return self.clock

    @property
    def collisions(self):
        return int(self.book.counters[0]["collisions"])

    def counters(self):
        """Event statistics since the start: a dict of integers (``state.COUNTERS``)."""
        c = self.book.counters[0]
        return {name: int(c[name]) for name in COUNTERS.names}

    def advance(self, time=np.inf, collisions=None, max_events=None):
        """Process events until the clock reaches ``time`` (absolute) or the collision
        count reaches ``collisions``, whichever comes first.

        Parameters
        ----------
        time : float
            Absolute time to stop at; ``inf``: no stop in time (then ``collisions`` or
            ``max_events`` must be given).
        collisions : int or None
            Total collision count to stop at (the engine's ``collisions``, not a number
            more).
        max_events : int or None
            ``None`` (default): go on in chunks of ``ADVANCE_CHUNK`` events until the
            stop is reached, so that ``advance(time=t)`` leaves the clock at ``t``, as
            an ASE ``run`` reaches its end. An integer: one budget of at most that many
            events, after which the call returns ``Status.EVENT_BUDGET`` with the state
            consistent but not synchronised and the clock behind the stop; call again
            (or ``synchronise``). The dynamics runs in such budgets, to move its
            progress bar, check for a collapse and let Ctrl-C in between.

        Returns
        -------
        Status
            ``REACHED_TIME`` (``self.time == time``), ``REACHED_COLLISIONS``
            (synchronised at that collision), ``NO_MORE_EVENTS`` (nothing will ever
            happen), or, only with an integer ``max_events``, ``EVENT_BUDGET``.

        Raises
        ------
        ValueError
            For ``max_events=None`` with neither a finite ``time`` nor ``collisions``:
            such a call would run for ever; for a ``time`` before the clock or NaN.

        Notes
        -----
        A ``KeyboardInterrupt`` between two chunks leaves the state as after an
        ``EVENT_BUDGET``: ``synchronise`` hands it over.
        """
        time = float(time)
        # the loop takes time - clock: a stop in the past would set the clock back with
        # the particles where they are
        if np.isnan(time) or time < self.clock:
            raise ValueError(f"advance: time must not be before the engine's clock "
                             f"{self.clock!r} (got time={time!r})")
        stop = np.iinfo(np.int64).max if collisions is None else int(collisions)
        if max_events is None:
            if collisions is None and not np.isfinite(time):
                raise ValueError("advance needs a finite time, a collision count or "
                                 f"max_events (got time={time}, collisions=None)")
            status = Status.EVENT_BUDGET
            while status == Status.EVENT_BUDGET:
                status = self._advance_budget(time, stop, ADVANCE_CHUNK)
            return status
        return self._advance_budget(time, stop, int(max_events))

    def _advance_budget(self, time, stop, max_events):
        """One call of the compiled loop (``loop.advance``): at most ``max_events``
        events; the clock follows a stop reached."""
        with _interrupts_held():
            status = Status(advance(self.particles, self.book, self.law, self.driving,
                                    self.boundary,
                                    time - self.clock, stop, max_events))
            if status == Status.REACHED_TIME:
                self.clock = float(time)
            elif status == Status.REACHED_COLLISIONS:
                self.clock += float(self.settings["sync_time"])
        return status

    def synchronise(self):
        """Bring every particle to the time of the last processed event (after an
        interruption between event budgets)."""
        t = float(self.settings["event_time"])
        reset_clock(self.particles, self.book, self.boundary, self.driving, t)
        self.clock += t


__all__ = ["EventEngine", "Status", "EventKind", "PairStatus", "SETTINGS", "COUNTERS",
           "advance", "collision_time", "search_horizon", "spatial_order", "cell_grid",
           "SORT_MIN_PARTICLES", "RESORT_COLLISIONS_PER_PARTICLE", "ADVANCE_CHUNK"]

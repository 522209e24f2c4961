"""Fuzzed inputs (issue 18): random scenes and parameters, around and beyond the valid
ranges, for every particle model and collision law.

The property of every trial: it either

- is refused by ``EventDrivenDynamics`` with a ``ValueError`` (``InputTypeError`` for a
  wrong type is one) whose message names a field the trial changed, before any work
  (no engine built, ``atoms`` untouched, no trajectory file created); or
- runs a bounded number of events (``run_until`` a time and a collision count, at most
  ``trial_events``), ending with every number finite, the total momentum
  conserved and
  the kinetic energy not grown (to round-off per collision), and a state that passes the
  scene validation again (no overlapping spheres, unit axes): what a resumed run starts
  from; or
- warns before the sample starts that it would take more than ``LONG_SAMPLE`` events per
  particle (``LongSampleWarning``, made an error here so that nothing runs); or
- stops with the documented inelastic-collapse ``RuntimeError`` (``e`` near 0), its
  state finite and its momentum conserved.

The bounds are on work (engines built, events processed), never on wall time, so that
a loaded machine cannot fail a trial. Sized to about a minute by default (derandomised:
the same trials every run, so CI is reproducible). ``ASE_NEEDLES_FUZZ=nightly`` runs
twenty times as many trials from fresh random seeds (hypothesis prints the failing
example and its seed);
``ASE_NEEDLES_FUZZ=<number>`` scales the default numbers of trials by it.
"""

import math
import os
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, given, note, settings
from hypothesis import strategies as st

import ase_needles.engine as eng
from ase_needles import EventDrivenDynamics, laws, needle_gas, scene_kind, sphere_gas
from ase_needles.dynamics import EVENT_BUDGET, LONG_SAMPLE, LongSampleWarning
from ase_needles.errors import InputTypeError

_PROFILE = os.environ.get("ASE_NEEDLES_FUZZ", "ci")
_SCALE = 20.0 if _PROFILE == "nightly" else float(_PROFILE) if _PROFILE != "ci" else 1.0

#: collisions one trial may run (events besides collisions: ``trial_events``)
CAP = 300
#: events (collisions, cell and wall crossings, horizons, re-predictions) per particle
#: one trial's run may process: its work bound in place of a wall-clock limit, checked
#: between event budgets (so a hang fails instead of blocking). A sample on course to
#: take more than ``LONG_SAMPLE`` events per particle is warned of (``LongSampleWarning``,
#: an error here) at the end of an event budget (``EVENT_BUDGET`` events), projected
#: from the sample so far: twice that, plus one budget, is the most a trial may take
#: (``trial_events``)
TRIAL_EVENTS_PER_PARTICLE = 2 * LONG_SAMPLE


def trial_events(n):
    """The events a trial's run of ``n`` particles may process."""
    return int(TRIAL_EVENTS_PER_PARTICLE * n + EVENT_BUDGET)
EPS = np.finfo(float).eps


def fuzz_settings(examples):
    # CI reports a failure as drawn (note() describes it); shrinking it can take minutes
    phases = [Phase.explicit, Phase.reuse, Phase.generate, Phase.target]
    if _PROFILE == "nightly":
        phases.append(Phase.shrink)
    return settings(max_examples=max(1, int(examples * _SCALE)), deadline=None,
                    derandomize=_PROFILE == "ci", database=None, phases=phases,
                    suppress_health_check=[HealthCheck.too_slow,
                                           HealthCheck.data_too_large,
                                           HealthCheck.filter_too_much])


class TrialRanAway(Exception):
    """A trial's run went over its ``trial_events`` (raised between the engine's event
    budgets)."""


@pytest.fixture(autouse=True)
def _compiled_loops():
    """Compile every model and law before the first trial (a no-op once cached), so that
    no trial's example is the one that compiles."""
    if not _compiled_loops.done:
        for make, betas in ((lambda: needle_gas(8, side=3.5, seed=0), (-1.0, 0.5)),
                            (lambda: sphere_gas(8, 0.01, seed=0), (-1.0,)),
                            (lambda: sphere_gas(8, 0.01, rot_temperature=1.0, seed=0),
                             (-1.0, 0.5))):
            for e in (0.9, laws.Viscoelastic(0.1)):
                for beta in betas:
                    dyn = EventDrivenDynamics(make(), 0.1, restitution=e,
                                              tangential_restitution=beta, progress=False)
                    dyn.run_until(collisions=5)
                    dyn.engine.synchronise()  # what an interrupted or collapsed run calls
        _compiled_loops.done = True
    yield


_compiled_loops.done = False


def _events(engine):
    return engine.counters()["events"]


class _EventBound:
    """Counts the events the engine of ``dyn`` processes inside the block and stops it
    with ``TrialRanAway`` once they pass ``limit``: every call of an engine gets a
    budget that ends at the limit (the dynamics' own budgets, ``EVENT_BUDGET``, are
    unchanged below it, so its long-sample warning comes where it would). Patched on
    the class, so an engine the dynamics rebuilds is bounded too (it carries the event
    count on)."""

    def __init__(self, dyn, limit):
        self.dyn = dyn
        self.limit = limit
        self.used = 0

    def __enter__(self):
        start = _events(self.dyn.engine)
        self.original = original = eng.EventEngine.advance
        bound = self

        def advance(engine, time=math.inf, collisions=None, max_events=200_000):
            bound.used = _events(engine) - start
            left = bound.limit - bound.used
            if left <= 0:
                raise TrialRanAway(f"the run processed {bound.used} events, over the "
                                   f"bound of {bound.limit}")
            try:
                return original(engine, time, collisions, min(max_events, left))
            finally:
                bound.used = _events(engine) - start

        eng.EventEngine.advance = advance
        return self

    def __exit__(self, *exc):
        eng.EventEngine.advance = self.original
        return False


class _EngineBuilds:
    """Counts the engines built inside the block (``EventEngine`` constructed)."""

    def __enter__(self):
        self.count = 0
        self.cls = eng.EventEngine
        counter = self

        class Counted(self.cls):
            def __init__(self, *args, **kwargs):
                counter.count += 1
                super().__init__(*args, **kwargs)

        eng.EventEngine = Counted
        return self

    def __exit__(self, *exc):
        eng.EventEngine = self.cls
        return False


# ---------------------------------------------------------------------------------------
# what a trial may change, and the fields a refusal of each change may name

#: a change to a field may be refused under the name of another field that it makes bad
ALIASES = {
    # a positions array of another length changes len(atoms): then the others misfit
    "positions": {"positions", "must have shape", "at least one particle"},
    "momenta": {"momenta", "angular_velocity"},
    "masses": {"mass", "inertia", "momenta"},
    "cell": {"cell", "positions"},
    "pbc": {"periodic", "pbc"},
    "axis": {"axis", "angular_velocity"},
    "angular_velocity": {"angular_velocity"},
    "length": {"length", "inertia", "cell"},
    "inertia": {"inertia", "angular_velocity"},
    "diameter": {"diameter", "cell", "positions", "inertia"},
    "time": {"time"},
    "collisions": {"collisions"},
    "initial_energy": {"initial_energy"},
    # ASE gives atoms without masses its own (1 for "X"), which the inertia may not fit
    "missing": {"missing", "arrays", "inertia", "mass"},
    "foreign": {"arrays", "diameter", "axis", "length", "kind"},
}

SPECIAL = [math.nan, math.inf, -math.inf, 0.0, -0.0, -1.0, 1e308, -1e308, 5e-324, 1e-300,
           1e300, 2.0**1023]

finite_scale = st.integers(-320, 308).map(lambda k: 10.0**k)
special = st.sampled_from(SPECIAL)
weird_value = st.one_of(special, finite_scale, st.floats(allow_nan=True,
                                                         allow_infinity=True))
not_a_number = st.sampled_from(["0.8", "", None, [0.8], (0.8,), {"e": 0.8}, 1j, True,
                                np.array([0.8, 0.9]), object()])


@st.composite
def scene(draw, kind):
    """A valid scene of ``kind``: a builder's, with its parameters drawn widely."""
    seed = draw(st.integers(0, 2**32 - 1))
    if kind == "needles":
        n = draw(st.integers(1, 40))
        density = draw(st.sampled_from([1e-4, 0.01, 0.3, 1.0, 5.0]))
        side = max((n / density) ** (1 / 3), 3.0 * (1 + 1e-12))
        length = draw(st.sampled_from([1.0, 1e-3, 1e3, 1e-100, 1e100]))
        atoms = needle_gas(n, side=side * length, length=length,
                           mass=draw(st.sampled_from([1.0, 1e-5, 1e5])),
                           k=draw(st.sampled_from([2.0, 6.0, 1e3])),
                           temperature=draw(st.sampled_from([1.0, 0.0, 1e-10, 1e10])),
                           rot_temperature=draw(st.sampled_from([None, 0.0, 1.0, 1e6])),
                           seed=seed)
    else:
        n = draw(st.integers(1, 40))
        # the box must hold 3 diameters: phi <= pi n / 162
        phi = min(draw(st.sampled_from([1e-4, 0.01, 0.1, 0.3, 0.45])),
                  0.99 * math.pi * n / 162)
        spin = kind == "spinning spheres"
        t_tr = draw(st.sampled_from([1.0, 0.0, 1e-10, 1e10]))
        # spin far faster than the translation heats a rough gas by orders of magnitude
        # within one sample, which outruns the clock's resolution (test_fuzz_holes.py,
        # the one hole left open): T_rot at most 1e4 T_tr, and T_tr = 0 without spin
        t_rot = (draw(st.sampled_from([0.0, 1.0, 1e4])) * t_tr) if spin else None
        atoms = sphere_gas(n, phi, diameter=draw(st.sampled_from([1.0, 1e-3, 1e4])),
                           mass=draw(st.sampled_from([1.0, 1e-5, 1e5])),
                           temperature=t_tr, rot_temperature=t_rot, seed=seed)
    return atoms


def _element(draw, shape):
    return tuple(draw(st.integers(0, s - 1)) for s in shape)


@st.composite
def change(draw, atoms):
    """One change to a scene, applied to ``atoms``; returns the field changed and a
    description (for the failure report)."""
    kind = scene_kind(atoms)
    fields = ["positions", "momenta", "masses", "cell", "pbc", "time", "collisions",
              "initial_energy", "missing", "foreign"]
    model_fields = [f for f in ("axis", "angular_velocity", "length", "inertia", "diameter")
                    if f in atoms.arrays]
    field = draw(st.sampled_from(fields + model_fields * 2))
    n = len(atoms)
    if field == "pbc":
        pbc = draw(st.tuples(st.booleans(), st.booleans(), st.booleans()))
        atoms.set_pbc(pbc)
        return field, f"pbc = {pbc}"
    if field == "cell":
        cell = np.array(atoms.cell)
        how = draw(st.sampled_from(["scale", "element", "skew"]))
        if how == "scale":
            f = draw(finite_scale)
            cell = cell * f
        elif how == "element":
            k = draw(st.integers(0, 2))
            cell[k, k] = draw(weird_value)
        else:
            cell[1, 0] = draw(st.sampled_from([1e-300, 0.1, -0.5]))
        atoms.set_cell(cell)
        return field, f"cell ({how}) = {cell.tolist()}"
    if field in ("time", "collisions", "initial_energy"):
        value = draw(st.one_of(weird_value, not_a_number, st.integers(-5, 2**70)))
        atoms.info[field] = value
        return field, f"info[{field!r}] = {value!r}"
    if field == "missing":
        name = draw(st.sampled_from(list(atoms.arrays)))
        if name in ("numbers", "positions"):
            name = next(iter(model_fields))
        del atoms.arrays[name]
        return field, f"deleted {name}"
    if field == "foreign":
        other = "diameter" if kind == "needles" else draw(st.sampled_from(["axis", "length"]))
        shape = (n,) if other in ("diameter", "length") else (n, 3)
        atoms.arrays[other] = np.ones(shape)
        return field, f"added {other}"
    # an array: ASE's own (positions, momenta, masses) or the model's
    if field == "momenta":
        a = atoms.get_momenta()
    elif field == "masses":
        a = atoms.get_masses()
    else:
        a = np.array(atoms.arrays[field])
    how = draw(st.sampled_from(["scale", "element", "row", "dtype", "shape", "shift"]))
    if how == "scale":
        f = draw(finite_scale)
        with np.errstate(all="ignore"):
            a = a * f
        what = f"x {f!r}"
    elif how == "element":
        i = _element(draw, a.shape)
        a = a.astype(float)
        a[i] = draw(weird_value)
        what = f"[{i}] = {a[i]!r}"
    elif how == "row":
        i = draw(st.integers(0, n - 1))
        j = draw(st.integers(0, n - 1))
        a = a.astype(float)
        a[i] = a[j]  # two particles alike: the same place, axis or spin
        what = f"[{i}] = [{j}]"
    elif how == "dtype":
        dtype = draw(st.sampled_from([complex, bool, object, str, np.int64, np.float32]))
        a = a.astype(dtype)
        what = f"as {np.dtype(dtype)}"
    elif how == "shape":
        a = draw(st.sampled_from([a[:-1], a[..., None], np.stack([a, a], axis=-1),
                                  a.reshape(-1)[: max(n - 1, 1)]]))
        what = f"shape {a.shape}"
    else:
        i = draw(st.integers(0, n - 1))
        box = np.diag(np.asarray(atoms.cell))
        k = draw(st.sampled_from([1, 3, 1e3, 1e5, 1e7, 1e9, 1e12, -1e4]))
        a = a.astype(float)
        with np.errstate(all="ignore"):
            a[i] = a[i] + k * (box if a.ndim == 2 else box[0])
        what = f"[{i}] + {k} boxes"
    atoms.arrays[field] = a  # past ASE's setters, which would convert the dtype
    return field, f"{field} {how} {what}"


_LAW_PARAMS = {"restitution": st.one_of(st.floats(0, 1), st.sampled_from([0.0, 1.0]),
                                         st.builds(laws.Viscoelastic,
                                                   st.sampled_from([0.0, 0.01, 0.5, 10.0])))}
_RUN_PARAMS = {"timestep": st.one_of(st.integers(-300, 300).map(lambda k: 10.0**k),
                                     st.floats(1e-3, 10.0))}


@st.composite
def parameters(draw, kind, wild):
    """The dynamics' parameters: valid ones, or (``wild``) each possibly anything."""
    e = draw(_LAW_PARAMS["restitution"])
    beta = -1.0
    if kind != "spheres" and draw(st.booleans()):
        beta = draw(st.floats(-1, 1))
    params = {"restitution": e, "tangential_restitution": beta,
              "timestep": draw(_RUN_PARAMS["timestep"])}
    if draw(st.booleans()):
        params["collision_time"] = draw(st.sampled_from([None, "adaptive", 0.0, 1e-6]))
    if draw(st.booleans()):
        params["search_horizon"] = draw(st.sampled_from([0.5, 2.0, math.inf]))
    changed = set()
    if wild:
        bad = {"restitution": st.one_of(weird_value, not_a_number, st.floats(-2, 2),
                                        st.builds(laws.Viscoelastic, st.one_of(
                                            weird_value, not_a_number)),
                                        st.just(laws.Smooth(0.8))),
               "tangential_restitution": st.one_of(weird_value, not_a_number,
                                                   st.floats(-3, 3)),
               "timestep": st.one_of(weird_value, not_a_number),
               "collision_time": st.one_of(weird_value, not_a_number, st.just("bogus")),
               "graze": st.one_of(weird_value, not_a_number),
               "search_horizon": st.one_of(weird_value, not_a_number),
               "loginterval": st.one_of(st.integers(-3, 3), st.sampled_from(
                   [1.5, 2.0, "2", None, math.nan]))}
        for name in draw(st.lists(st.sampled_from(sorted(bad)), min_size=1, max_size=2,
                                  unique=True)):
            params[name] = draw(bad[name])
            changed.add(name)
    return params, changed


# ---------------------------------------------------------------------------------------
# one trial


def _snapshot(atoms):
    return ({k: np.array(v, copy=True) for k, v in atoms.arrays.items()},
            np.array(atoms.cell), atoms.pbc.copy(), dict(atoms.info))


def _unchanged(atoms, snap):
    arrays, cell, pbc, info = snap
    assert set(atoms.arrays) == set(arrays)
    for k, v in arrays.items():
        got = atoms.arrays[k]
        assert got.dtype == v.dtype and got.shape == v.shape, k
        assert np.array_equal(got, v, equal_nan=v.dtype.kind in "fc"), k
    assert np.array_equal(np.array(atoms.cell), cell, equal_nan=True)
    assert np.array_equal(atoms.pbc, pbc)
    assert set(atoms.info) == set(info)


def _totals(atoms):
    p = atoms.get_momenta().astype(np.float64)
    e = sum(_model_energies(atoms))
    return p.sum(axis=0), np.abs(p).sum(), e


def _model_energies(atoms):
    from ase_needles.models import model_for

    model = model_for(atoms.arrays)  # not validated: that is checked on its own
    return model.energies(atoms.get_masses(), atoms.get_velocities(),
                          {k: atoms.arrays[k] for k in model.arrays})


def run_trial(atoms, params, changed, tmp_path):
    """Feed ``atoms`` and ``params`` to the dynamics and check the property (module
    docstring); ``changed``: the fields the trial made possibly bad. Returns the
    outcome, for the statistics."""
    snap = _snapshot(atoms)
    path = tmp_path / "fuzz.extxyz"
    if path.exists():
        path.unlink()
    with _EngineBuilds() as builds:
        try:
            dyn = EventDrivenDynamics(atoms, trajectory=path, progress=False, **params)
        except ValueError as err:
            refused = err
        else:
            refused = None
    if refused is not None:
        message = str(refused)
        note(f"refused: {type(refused).__name__}: {message}")
        names = set().union(*(ALIASES.get(f, {f}) for f in changed)) if changed else set()
        assert changed, f"a valid trial was refused: {message}"
        assert any(name in message for name in names), (
            f"the message names none of {sorted(names)}: {message}")
        if isinstance(refused, TypeError):
            assert isinstance(refused, InputTypeError), refused
        assert builds.count == 0, "refused after building the engine (work done)"
        _unchanged(atoms, snap)
        assert not path.exists(), "a refused trial created its trajectory"
        return "refused"
    assert builds.count == 1, builds.count  # the construction's one engine, nothing more

    p0, p_scale, e0 = _totals(atoms)
    e_tr0 = float(atoms.get_kinetic_energy())
    t_end = dyn.get_time() + params["timestep"]
    c_end = dyn.collisions + CAP
    outcome = "ran"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # the TC model switched on
        warnings.simplefilter("error", LongSampleWarning)  # (the later filter wins)
        state = (atoms.positions.copy(), dyn.get_time())
        try:
            with _EventBound(dyn, trial_events(len(atoms))):
                dyn.run_until(t_end, collisions=c_end)
        except LongSampleWarning as w:
            # before the sample nothing has moved; inside it, the state reached is
            # handed over (and checked below like any other)
            note(f"warned: {w}")
            if dyn.get_time() == state[1]:
                assert np.array_equal(atoms.positions, state[0])
            outcome = "warned"
        except RuntimeError as err:
            assert "inelastic collapse" in str(err), err
            outcome = "collapsed"
    dyn.close()
    for name in ["positions", "momenta", *dyn.model.arrays]:
        assert np.all(np.isfinite(atoms.arrays[name])), name
    p1, p1_scale, e1 = _totals(atoms)
    # collisions may set still particles moving (rotation into translation)
    p_scale = max(p_scale, p1_scale)
    k = dyn.collisions + len(atoms)
    # round-off: a few ulps of the momenta per collision and per particle summed; along
    # a direction closed by walls (pbc false, docs/walls.md) the walls take momentum
    periodic = np.asarray(atoms.pbc, dtype=bool)
    assert np.all((np.abs(p1 - p0) <= 16 * EPS * k * p_scale) | ~periodic), (p0, p1, p_scale)
    assert e1 <= e0 * (1 + 16 * EPS * k), (e0, e1)
    try:
        scene_kind(atoms)  # the state reached is a valid scene: a run resumes from it
    except ValueError as err:
        # the one hole left open (docs/reliability.md): rough spheres whose spin heats
        # their translation by orders of magnitude within one sample outrun the clock
        heated = float(atoms.get_kinetic_energy()) > 1e4 * e_tr0
        if not ("overlap" in str(err) and heated and laws.is_rough(dyn.law)):
            raise
        note(f"the known hole: {err}")
        return "known hole"
    if outcome == "ran":
        assert dyn.get_time() == t_end or dyn.collisions == c_end
    return outcome


# ---------------------------------------------------------------------------------------
# the suites

KINDS = ["needles", "spheres", "spinning spheres"]


@pytest.mark.parametrize("kind", KINDS)
@fuzz_settings(150)
@given(data=st.data())
def test_valid_scenes_run(kind, data, tmp_path_factory):
    """Valid scenes of every model and law, their scales drawn from 1e-100 to 1e100,
    and timesteps from 1e-300 to 1e300: each runs (or warns of a long sample)."""
    atoms = data.draw(scene(kind))
    params, changed = data.draw(parameters(kind, wild=False))
    note(f"{kind}, N = {len(atoms)}, {params}")
    outcome = run_trial(atoms, params, changed, tmp_path_factory.mktemp("t"))
    assert outcome in ("ran", "warned", "collapsed", "known hole")


@pytest.mark.parametrize("kind", KINDS)
@fuzz_settings(300)
@given(data=st.data())
def test_changed_scenes_run_or_are_refused(kind, data, tmp_path_factory):
    """Valid scenes with one to three fields changed (scaled by 1e-320 to 1e308, an
    element NaN, infinite, zero, negative or huge, a row copied, another dtype or
    shape, a particle moved boxes away, an array deleted or one of another model added,
    the cell, pbc or the frame's info)."""
    atoms = data.draw(scene(kind))
    params, _ = data.draw(parameters(kind, wild=False))
    changed = set()
    descriptions = []
    for _ in range(data.draw(st.integers(1, 3))):
        field, what = data.draw(change(atoms))
        changed.add(field)
        descriptions.append(what)
        try:
            scene_kind(atoms)
        except ValueError:
            break  # further changes could only be refused for this one
    note(f"{kind}, N = {len(atoms)}, {params}; changed: {descriptions}")
    run_trial(atoms, params, changed, tmp_path_factory.mktemp("t"))


@pytest.mark.parametrize("kind", KINDS)
@fuzz_settings(150)
@given(data=st.data())
def test_wild_parameters_run_or_are_refused(kind, data, tmp_path_factory):
    """Every parameter of the dynamics possibly NaN, infinite, negative, huge, of
    another type (a string, None, a list, an array, complex, bool) or another law."""
    atoms = data.draw(scene(kind))
    params, changed = data.draw(parameters(kind, wild=True))
    note(f"{kind}, N = {len(atoms)}, {params}")
    run_trial(atoms, params, changed, tmp_path_factory.mktemp("t"))


BUILDER_ARGS = {
    "n": st.one_of(st.integers(-2, 30), st.sampled_from([0, 2.0, 2.5, "10", None, math.nan,
                                                         True])),
    "density": st.one_of(weird_value, not_a_number, st.floats(0.01, 2)),
    "k": st.one_of(weird_value, not_a_number, st.floats(1.5, 20)),
    "temperature": st.one_of(weird_value, not_a_number, st.floats(0, 10)),
    "rot_temperature": st.one_of(weird_value, not_a_number, st.floats(0, 10)),
    "length": st.one_of(weird_value, not_a_number, st.floats(0.1, 10)),
    "mass": st.one_of(weird_value, not_a_number, st.floats(0.1, 10)),
    "packing_fraction": st.one_of(weird_value, not_a_number, st.floats(0.001, 0.5)),
    "diameter": st.one_of(weird_value, not_a_number, st.floats(0.1, 10)),
    "inertia": st.one_of(weird_value, not_a_number, st.floats(0.001, 0.2)),
}


@fuzz_settings(150)
@given(data=st.data())
def test_builders_build_valid_scenes_or_refuse(data):
    """``needle_gas`` and ``sphere_gas`` with arguments drawn around and beyond their
    ranges: a ValueError naming an argument, or a scene that passes validation."""
    needles = data.draw(st.booleans())
    names = (["n", "density", "k", "temperature", "rot_temperature", "length", "mass"]
             if needles else ["n", "packing_fraction", "diameter", "mass", "temperature",
                              "rot_temperature", "inertia"])
    valid = ({"n": 20, "density": 0.5} if needles else {"n": 20, "packing_fraction": 0.1})
    chosen = data.draw(st.lists(st.sampled_from(names), min_size=1, max_size=3, unique=True))
    args = dict(valid)
    for name in chosen:
        args[name] = data.draw(BUILDER_ARGS[name])
    note(f"{'needle_gas' if needles else 'sphere_gas'}({args})")
    build = needle_gas if needles else sphere_gas
    n = args.pop("n")
    first = args.pop("density" if needles else "packing_fraction")
    # no clock: the builders' work is bounded by n (at most 30 here)
    try:
        atoms = build(n, first, seed=1, **args)
    except ValueError as err:
        message = str(err)
        assert any(name in message for name in chosen), message
        if isinstance(err, TypeError):
            assert isinstance(err, InputTypeError)
        return
    assert scene_kind(atoms) in ("needles", "spheres")

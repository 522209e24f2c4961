"""The ASE dynamics class: sampling, observers, counters, logs, trajectories, resuming."""

import math

import ase.io
import numpy as np
import pytest

from ase_needles import EventDrivenDynamics, io, needle_gas, sphere_gas
from ase_needles.analysis import rotational_energy, translational_energy

STATE = ("positions", "momenta", "masses", "axis", "angular_velocity", "length", "inertia")


def snapshot(atoms):
    out = {"positions": atoms.positions.copy(), "momenta": atoms.get_momenta().copy(),
           "masses": atoms.get_masses().copy()}
    for name in ("axis", "angular_velocity", "length", "inertia", "diameter"):
        if name in atoms.arrays:
            out[name] = atoms.arrays[name].copy()
    out["info"] = dict(atoms.info)
    return out


@pytest.fixture
def needles():
    return needle_gas(300, 0.5, seed=5)


def test_run_advances_steps_times_timestep_and_calls_observers(needles):
    dyn = EventDrivenDynamics(needles, 0.25, restitution=0.9)
    calls = []
    dyn.attach(lambda: calls.append(dyn.get_time()), interval=2)
    dyn.run(6)
    assert dyn.get_time() == pytest.approx(1.5, abs=1e-12)
    assert dyn.nsteps == 6
    # ASE convention: observers at step 0 and every interval-th step
    assert calls == pytest.approx([0.0, 0.5, 1.0, 1.5], abs=1e-12)
    assert dyn.collisions > 0
    assert dyn.collisions_per_particle == pytest.approx(2 * dyn.collisions / len(needles))
    assert needles.info["time"] == dyn.get_time()
    assert needles.info["collisions"] == dyn.collisions


def test_atoms_in_sync_and_kinetic_energy_is_translational(needles):
    dyn = EventDrivenDynamics(needles, 0.5, restitution=0.8)
    dyn.run(2)
    p = dyn.engine.particles
    assert np.array_equal(needles.positions, p.pos)
    assert np.allclose(needles.get_velocities(), p.vel, rtol=1e-15, atol=0)
    assert np.array_equal(needles.arrays["axis"], p.axis)
    v = needles.get_velocities()
    m = needles.get_masses()
    assert needles.get_kinetic_energy() == pytest.approx(0.5 * np.sum(m[:, None] * v**2),
                                                         rel=1e-13)
    # wrapped into the box
    box = needles.cell.lengths()
    assert np.all(needles.positions >= -1e-12) and np.all(needles.positions <= box + 1e-12)


def test_run_until_collisions_stops_exactly(needles):
    dyn = EventDrivenDynamics(needles, 1.0, restitution=0.8)
    dyn.run_until(collisions=123)
    assert dyn.collisions == 123
    dyn.run_until(collisions_per_particle=3.0)
    assert dyn.collisions == math.ceil(3.0 * len(needles) / 2)
    t = dyn.get_time()
    dyn.run_until(t + 0.7)
    assert dyn.get_time() == pytest.approx(t + 0.7, abs=1e-12)


def test_run_log_samples_logarithmically_and_stops_on_energy():
    atoms = needle_gas(300, 0.5, seed=6)
    dyn = EventDrivenDynamics(atoms, 0.01, restitution=0.5)
    times = []
    dyn.attach(lambda: times.append(dyn.get_time()))
    dyn.run_log(100.0, samples_per_decade=5)
    expected = [0.0] + [0.01 * 10 ** (j / 5) for j in range(21)]
    assert times == pytest.approx(expected, rel=1e-12)

    atoms = needle_gas(300, 0.5, seed=6)
    dyn = EventDrivenDynamics(atoms, 0.01, restitution=0.5)
    e0 = translational_energy(atoms) + rotational_energy(atoms)
    dyn.run_log(energy_ratio=0.05, samples_per_decade=5)
    e = translational_energy(atoms) + rotational_energy(atoms)
    assert e < 0.05 * e0
    assert dyn.initial_energy == pytest.approx(e0)


def test_run_log_stops_exactly_at_a_collision_count():
    atoms = needle_gas(200, 0.5, seed=6)
    dyn = EventDrivenDynamics(atoms, 0.01, restitution=0.8, progress=False)
    times = []
    dyn.attach(lambda: times.append(dyn.get_time()))
    dyn.run_log(samples_per_decade=5, collisions_per_particle=3.0)
    assert dyn.collisions == math.ceil(3.0 * 200 / 2)
    # log-spaced until the last sample, which is the collision that reached the count
    assert times[1:-1] == pytest.approx([0.01 * 10 ** (j / 5) for j in range(len(times) - 2)],
                                        rel=1e-12)
    assert times[-2] < times[-1] < 0.01 * 10 ** ((len(times) - 2) / 5)


@pytest.mark.parametrize("make", [lambda: needle_gas(150, 0.5, seed=8),
                                  lambda: sphere_gas(150, 0.2, seed=8)])
def test_trajectory_round_trips_every_frame_exactly(tmp_path, make):
    atoms = make()
    path = tmp_path / "run.extxyz"
    frames = []
    dyn = EventDrivenDynamics(atoms, 0.3, restitution=0.7, trajectory=path)
    dyn.attach(lambda: frames.append(snapshot(atoms)))
    dyn.run(4)
    dyn.close()
    back = ase.io.read(path, index=":")
    assert len(back) == len(frames) == 5
    for ref, got in zip(frames, back, strict=True):
        got_state = snapshot(got)
        for name in ref:
            if name == "info":
                continue
            assert np.array_equal(ref[name], got_state[name]), name
        for key in ("time", "collisions", "restitution", "collision_time"):
            assert got.info[key] == ref["info"][key], key
        assert np.array_equal(np.asarray(got.cell), np.asarray(atoms.cell))
        assert got.pbc.all()


def test_resume_from_last_frame_continues_the_run(tmp_path):
    path = tmp_path / "run.extxyz"
    # one uninterrupted run
    a = needle_gas(200, 0.5, seed=9)
    ref = EventDrivenDynamics(a, 0.25, restitution=0.8, collision_time=1e-4)
    ref.run(8)
    # the same run in two sessions, the second continuing from the file
    b = needle_gas(200, 0.5, seed=9)
    with EventDrivenDynamics(b, 0.25, restitution=0.8, collision_time=1e-4,
                             trajectory=path) as first:
        first.run(4)
    c = io.last_frame(path)
    with EventDrivenDynamics(c, 0.25, restitution=0.8, collision_time=1e-4,
                             trajectory=path, append_trajectory=True) as second:
        assert second.get_time() == pytest.approx(1.0)
        assert second.collisions == first.collisions
        second.run(4)
    frames = io.read_trajectory(path)
    assert [f.info["time"] for f in frames] == pytest.approx([0.25 * k for k in range(9)])
    assert second.collisions == ref.collisions
    # the continuation re-predicts every event from the frame, so round-off differs
    # from the uninterrupted run and grows chaotically; after ~3 collisions per needle
    # it is still far below any physical scale
    assert np.max(np.abs(c.positions - a.positions)) < 1e-8
    assert np.max(np.abs(c.get_momenta() - a.get_momenta())) < 1e-8


def test_changes_to_atoms_between_runs_are_picked_up(needles):
    dyn = EventDrivenDynamics(needles, 0.5, restitution=1.0)
    dyn.run(1)
    needles.set_momenta(2.0 * needles.get_momenta())
    expected = translational_energy(needles) + rotational_energy(needles)
    dyn.run(2)
    # elastic: the energy of the changed state is conserved, not the old one
    assert translational_energy(needles) + rotational_energy(needles) == pytest.approx(
        expected, rel=1e-12)
    assert dyn.get_time() == pytest.approx(1.5)


def test_interrupt_leaves_atoms_consistent(needles, monkeypatch):
    dyn = EventDrivenDynamics(needles, 10.0, restitution=1.0)
    engine = dyn.engine
    real = engine.advance
    calls = {"n": 0}

    def interrupted(time, collisions, max_events):
        calls["n"] += 1
        if calls["n"] == 2:
            raise KeyboardInterrupt
        return real(time, collisions, 1000)

    monkeypatch.setattr(engine, "advance", interrupted)
    with pytest.raises(KeyboardInterrupt):
        dyn.run(1)
    assert 0 < dyn.get_time() < 10.0
    assert needles.info["time"] == dyn.get_time()
    assert np.array_equal(needles.positions, engine.particles.pos)
    t_stop = dyn.get_time()
    monkeypatch.setattr(engine, "advance", real)
    dyn.run(1)
    assert dyn.get_time() == pytest.approx(t_stop + 10.0)


@pytest.mark.parametrize("make", [lambda: needle_gas(300, 0.5, seed=5),
                                  lambda: sphere_gas(400, 0.1, seed=5)])
def test_engine_tracks_the_kinetic_energy_it_dissipates(make):
    """The adaptive TC model scales t_c with the kinetic energy the engine keeps by
    subtracting each collision's loss ``(1 - e^2)(V.n)^2 / (2 m_eff)``, TC-elastic ones
    included. Within one event budget that running total must equal the energy summed
    from the velocities afterwards, to round-off."""
    from ase_needles import engine as eng

    atoms = make()
    dyn = EventDrivenDynamics(atoms, 1.0, restitution=0.7, collision_time="adaptive")
    params = dyn.engine.book.settings
    st = params[0]
    start = dyn._energy_of_engine()
    assert st["energy"] == st["tc_energy"] == start
    dyn.engine.advance(collisions=3000, max_events=10**8)  # one budget, no re-basing
    tracked, exact = st["energy"], dyn._energy_of_engine()
    assert exact < 0.5 * start  # it did cool
    assert dyn.statistics()["tc_elastic"] > 0 or dyn.kind == "spheres"
    assert abs(tracked - exact) <= 1e-12 * start
    # t_c now follows E^(-1/2): the value at the start times sqrt(start / exact)
    assert eng.collision_time(params) == pytest.approx(
        st["collision_time"] * math.sqrt(start / tracked), rel=1e-15)


def test_adaptive_collision_time_follows_the_cooling_whatever_the_sampling():
    """The same run (300 needles at e = 0.8, no rotation at the start, cooled ~35-fold)
    sampled once or twenty times ends with t_c where the adaptive rule puts it, not at
    the value of its first sample: 1e-3 of the mean free time of the state at the last
    sample, scaled since as ``E^(-1/2)`` with the kinetic energy.

    Against 1e-3 of the theory's mean free time of the final state, t_c is off by the
    factor by which ``tau sqrt(E)`` changed in between, which the ``E^(-1/2)`` scaling
    takes to be constant: it depends on T_rot/T_tr (the rotational term of the collision
    frequency, and E = (3/2) T_tr + T_rot per needle). Sampled once, the run's ratio rises
    from 0 to ~0.9-1.1 and t_c ends 7.8-8.6% above (seeds 1-10); sampled twenty times,
    within 0.5%. Whatever T_rot/T_tr, ``tau sqrt(E)`` stays within a factor
    ``G = g(0)/g(inf) = 1.148`` (k = 6), which bounds the offset of any sampling."""
    from ase_needles import theory
    from ase_needles.dynamics import COLLISION_TIME_FRACTION, mean_free_time

    def energy(atoms):
        return translational_energy(atoms) + rotational_energy(atoms)

    def g(x, k):
        """``tau sqrt(E)`` at T_tr = 1 and T_rot = x, up to a constant."""
        return math.sqrt(1.5 + x) / theory.collision_frequency(1.0, x, k=k, density=1.0)

    for samples in (1, 20):
        atoms = needle_gas(300, 0.5, seed=5, rot_temperature=0.0)
        dyn = EventDrivenDynamics(atoms, 1.0, restitution=0.8, collision_time="adaptive")
        t_c0 = dyn.collision_time
        for t in np.linspace(0, 300.0, samples + 1)[1:]:
            # t_c is set at the start of each event budget; each sample here takes one
            # (~7e4 events for the whole run, EVENT_BUDGET = 5e5)
            tau_set, energy_set = mean_free_time(atoms), energy(atoms)
            dyn.run_until(t)
        # the engine tracks E collision by collision; measured: equal to 1e-15
        assert dyn.collision_time == pytest.approx(
            COLLISION_TIME_FRACTION * tau_set * math.sqrt(energy_set / energy(atoms)),
            rel=1e-12)
        assert dyn.collision_time > 5 * t_c0  # the gas cooled more than 25-fold
        k = (atoms.get_masses().mean() * atoms.arrays["length"].mean() ** 2
             / (2.0 * atoms.arrays["inertia"].mean()))
        bound = g(0.0, k) / g(1e12, k)  # tau sqrt(E) falls monotonically with T_rot/T_tr
        assert 1.14 < bound < 1.15
        ratio = dyn.collision_time / (COLLISION_TIME_FRACTION * mean_free_time(atoms))
        assert 1.0 / bound <= ratio <= bound


def test_default_switches_the_tc_model_on_at_a_collapse(monkeypatch):
    """By default the TC model is off (exact dynamics); a collapse switches it on with a
    warning. At e = 0 pairs keep V.n = 0 after contact, which elastic collisions cannot
    undo, so the run then stops with the collapse error."""
    import ase_needles.dynamics

    monkeypatch.setattr(ase_needles.dynamics, "EVENT_BUDGET", 50_000)
    atoms = needle_gas(60, 60 / 27.0, seed=3)
    dyn = EventDrivenDynamics(atoms, 50.0, restitution=0.0)
    assert (dyn.collision_model, dyn.collision_time) == ("auto", 0.0)
    with pytest.warns(RuntimeWarning, match="switching the TC model on"):
        with pytest.raises(RuntimeError, match="inelastic collapse"):
            dyn.run(1)
    assert dyn.collision_model == "adaptive" and dyn.collision_time > 0


@pytest.mark.parametrize("bad", ["auto", "on", -1.0, math.inf, math.nan])
def test_collision_time_rejects_bad_values(needles, bad):
    with pytest.raises(ValueError, match="collision_time"):
        EventDrivenDynamics(needles, 1.0, restitution=0.8, collision_time=bad)


def test_collapse_stops_with_a_clear_error(monkeypatch):
    """e = 0 without the TC model: colliding pairs stay in contact and re-collide at ever
    shorter intervals; the run must stop and say why instead of running forever."""
    import ase_needles.dynamics

    monkeypatch.setattr(ase_needles.dynamics, "EVENT_BUDGET", 50_000)  # check sooner
    atoms = needle_gas(60, 60 / 27.0, seed=3)
    dyn = EventDrivenDynamics(atoms, 50.0, restitution=0.0, collision_time=0.0)
    with pytest.raises(RuntimeError, match="inelastic collapse"):
        dyn.run(1)
    assert atoms.info["time"] == dyn.get_time() < 50.0  # the state is handed over
    assert np.all(np.isfinite(atoms.get_velocities()))


def test_search_horizon_follows_the_energy():
    """The needle search horizon is a fixed number of mean free times: the engine scales
    it as ``E^(-1/2)`` with the energy it tracks, and re-bases that energy on the exact
    sum over the velocities each time it has halved, so that the running total of
    losses never sinks into its own round-off. 300 needles at e = 0.5 cooled by a factor
    ~1e3 within one event budget: the horizon is its start value times
    ``sqrt(E0 / E)``, and the tracked energy the exact one, to round-off."""
    from ase_needles import engine as eng

    dyn = EventDrivenDynamics(needle_gas(300, 0.5, seed=5), 1.0, restitution=0.5)
    params = dyn.engine.book.settings
    st = params[0]
    start = dyn._energy_of_engine()
    h0 = eng.search_horizon(params)
    assert h0 == pytest.approx(2.0 * dyn._mean_free_time, rel=1e-15)
    dyn.engine.advance(collisions=15000, max_events=10**8)
    exact = dyn._energy_of_engine()
    assert exact < 1e-2 * start
    assert st["horizon_energy"] < 2 * exact  # re-based since it last halved
    assert abs(st["energy"] - exact) <= 1e-12 * exact
    assert eng.search_horizon(params) == pytest.approx(h0 * math.sqrt(start / exact),
                                                       rel=1e-9)
    assert dyn.statistics()["horizons"] > 0

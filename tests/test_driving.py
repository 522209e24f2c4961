"""Random driving inside the event loop (``ase_needles.driving``): white-noise kicks and
the Andersen thermostat, against what they must do exactly and against theory.

Few compiled combinations (the event loop for smooth spheres with white noise and with
Andersen and for smooth needles with white noise; the sphere DSMC with white noise), to
keep the compile time of the file small. Tolerances: 4 standard errors of independent
seeds or blocks, each stated where it is used, and round-off bounds for what is exact.
"""

import math

import numpy as np
import pytest
from scipy import stats

from ase_needles import EventDrivenDynamics, add_shear_profile, needle_gas, sphere_gas
from ase_needles.driving import Andersen, NoDriving, WhiteNoise
from ase_needles.rng import state_from_text
from ase_needles.statistics import sonine_coefficient
from ase_needles.testing.sonine import sonine_moments
from ase_needles.theory_driven import sphere_steady_state, white_noise_a2


def _energy(atoms):
    m = atoms.get_masses()
    e = 0.5 * float(np.sum(m[:, None] * atoms.get_velocities() ** 2))
    if "angular_velocity" in atoms.arrays:
        e += 0.5 * float(np.sum(atoms.arrays["inertia"][:, None]
                                * atoms.arrays["angular_velocity"] ** 2))
    return e


def test_white_noise_keeps_momentum_and_the_tracked_energy():
    atoms = sphere_gas(300, 0.1, seed=4)
    p0 = atoms.get_momenta().sum(axis=0)
    dyn = EventDrivenDynamics(atoms, 1.0, restitution=0.8, progress=False,
                              driving=WhiteNoise(1.0, seed=1))
    scale = math.sqrt(len(atoms))  # |p| of one sphere at T ~ 1, times sqrt(N)
    for _ in range(4):
        dyn.run(1)
        # round-off only: each kick adds +-dp in floating point, ~1e-16 |p| per kick,
        # in a random walk over ~1e4 kicks: 1e-14 scale; 1e-11 leaves three decades
        assert np.max(np.abs(atoms.get_momenta().sum(axis=0) - p0)) < 1e-11 * scale
        # the engine's energy followed every kick and collision (relative round-off)
        assert dyn.engine.settings["energy"] == pytest.approx(_energy(atoms), rel=1e-10)
    state = dyn._drive.state[0]
    assert state["changed"] == 2 * state["events"]  # pairs
    # the kicks really came: tens per particle
    assert state["events"] > 10 * len(atoms)


def _heating_run(seed, n=200):
    """Elastic smooth spheres: collisions keep the energy, so all of its change is the
    driving's; returns the energy gained per particle over t = 2 over heating_rate t."""
    atoms = sphere_gas(n, 0.1, seed=seed)
    e0 = _energy(atoms)
    dyn = EventDrivenDynamics(atoms, 2.0, restitution=1.0, progress=False,
                              driving=WhiteNoise(0.5, kick_rate=30.0, seed=seed))
    dyn.run(1)
    assert dyn.collisions > n  # collisions happened in between
    return (_energy(atoms) - e0) / n / (0.5 * 2.0), int(dyn._drive.state[0]["events"])


def test_kicks_heat_at_the_set_rate_within_the_seeds_spread():
    runs = [_heating_run(seed) for seed in range(1, 9)]
    gain = np.array([g for g, _ in runs])
    kicks = np.array([k for _, k in runs])
    # independent runs: their mean is within 4 of its standard errors of exactly 1
    se = gain.std(ddof=1) / math.sqrt(len(gain))
    assert abs(gain.mean() - 1.0) < 4.0 * se
    assert se < 0.05  # and the check has teeth
    # pair kicks are Poisson at N lambda t / 2 = 200 * 30 * 2 / 2 = 6000 per run
    mean = 6000.0
    assert abs(kicks.mean() - mean) < 4.0 * math.sqrt(mean / len(kicks))


def _needle_channels(seed, n=128):
    """Needles far apart (``n L^3 = 1e-4``, no collision in t = 2) and at rest at the
    start, heated in both channels: each channel's gain per needle over ``rate * t``."""
    atoms = needle_gas(n, 1e-4, temperature=0.0, rot_temperature=0.0, seed=seed)
    dyn = EventDrivenDynamics(atoms, 2.0, restitution=0.9, progress=False,
                              driving=WhiteNoise(1.0, rot_heating_rate=0.5, kick_rate=200.0,
                                                 seed=seed))
    dyn.run(1)
    assert dyn.collisions == 0
    e_tr = 0.5 * float(np.sum(atoms.get_masses()[:, None] * atoms.get_velocities() ** 2))
    e_rot = _energy(atoms) - e_tr
    # a thin needle takes no spin about its own axis
    w, u = atoms.arrays["angular_velocity"], atoms.arrays["axis"]
    assert np.max(np.abs(np.sum(w * u, axis=1))) < 1e-9 * np.max(np.abs(w))
    return e_tr / n / (1.0 * 2.0), e_rot / n / (0.5 * 2.0)


def test_needles_far_apart_gain_each_channel_at_its_own_rate():
    gains = np.array([_needle_channels(seed) for seed in range(1, 9)])
    se = gains.std(axis=0, ddof=1) / math.sqrt(len(gains))
    # independent runs: each channel's mean gain within 4 standard errors of exactly 1
    assert np.all(np.abs(gains.mean(axis=0) - 1.0) < 4.0 * se)
    assert np.all(se < 0.05)


def test_andersen_brings_an_elastic_gas_to_the_bath_maxwellian():
    atoms = sphere_gas(400, 0.1, temperature=1.0, seed=5)
    dyn = EventDrivenDynamics(atoms, 2.0, restitution=1.0, progress=False,
                              driving=Andersen(2.0, rate=1.0, seed=6))
    dyn.run(5)  # ten resamplings per particle: the start is forgotten (e^-10)
    temps, a2s, vs = [], [], []
    for _ in range(20):
        dyn.run(1)
        m, v = atoms.get_masses(), atoms.get_velocities()
        temps.append(float(np.sum(m[:, None] * v**2)) / (3 * len(atoms)))
        a2s.append(sonine_coefficient(m * np.sum(v**2, axis=1), 3)[0])
        vs.append(v[:, 0] * np.sqrt(m))
    temps = np.array(temps)
    # one snapshot's T has the relative spread sqrt(2/(3N)); samples 2 apart in time are
    # correlated by e^(-rate dt) = 0.14 at most (resampling; collisions keep the energy)
    se = 2.0 * math.sqrt(2.0 / (3 * len(atoms))) / math.sqrt(len(temps)) * math.sqrt(
        (1 + math.exp(-2.0)) / (1 - math.exp(-2.0)))
    assert abs(temps.mean() - 2.0) < 4.0 * se
    # Maxwellian: a2 = 0 (one snapshot: sd ~ sqrt(8/3 / N) ~ 0.08) and the components
    # pass a Kolmogorov-Smirnov test against N(0, T/m) on a sample every 5 snapshots
    assert abs(np.mean(a2s)) < 4.0 * math.sqrt(8.0 / 3.0 / len(atoms)) / math.sqrt(5)
    sample = np.concatenate(vs[::5])
    assert stats.kstest(sample / math.sqrt(2.0), "norm").pvalue > 1e-3


def _sheared_andersen_blocks(atoms, shear_rate, rate, blocks, block_time, dt, bins):
    """Run ``atoms`` (started in the flow) sheared at ``shear_rate`` with an Andersen
    bath at T = 1 and ``rate``, burn in 10 time units, then per block of ``block_time``
    (samples every ``dt``): the mean peculiar ``T_tr``, ``T_rot`` (0 without spin), the
    viscous heating per particle and resampling, ``-a (<K_xy> + dW_yx/dt) / (N rate)``
    (``docs/driven.md``, "Under shear"; ``K_xy = sum m c_x c_y``, ``W_yx`` the engine's
    exact collisional virial), the slope ``cov(y, v_x) / var(y)`` of the lab velocities
    and the mean peculiar ``c_x`` in ``bins`` slabs across the gradient."""
    a, n = shear_rate, len(atoms)
    dyn = EventDrivenDynamics(atoms, dt, restitution=1.0, shear_rate=a, progress=False,
                              driving=Andersen(1.0, rate, seed=22))
    dyn.run(round(10.0 / dt))
    ly = atoms.cell[1, 1]
    dof = dyn.model.rotational_dof
    m = atoms.get_masses()
    out = []
    for _ in range(blocks):
        w0 = atoms.info["collision_virial"][3]  # W_yx, row by row
        rows = []
        for _ in range(round(block_time / dt)):
            dyn.run(1)
            y = np.mod(atoms.positions[:, 1], ly)
            v = atoms.get_velocities()
            c = v.copy()
            c[:, 0] -= a * (y - 0.5 * ly)
            t_rot = 0.0
            if dof:
                t_rot = float(np.sum(atoms.arrays["inertia"][:, None]
                                     * atoms.arrays["angular_velocity"] ** 2)) / (dof * n)
            slab = np.minimum((y / ly * bins).astype(int), bins - 1)
            rows.append((np.sum(m[:, None] * c**2) / (3 * n), t_rot,
                         np.sum(m * c[:, 0] * c[:, 1]),
                         np.cov(y, v[:, 0])[0, 1] / np.var(y, ddof=1),
                         *(np.bincount(slab, c[:, 0], bins) / np.bincount(slab, None, bins))))
        rows = np.array(rows)
        heating = -a * (rows[:, 2].mean() + (atoms.info["collision_virial"][3] - w0)
                        / block_time)
        out.append((rows[:, 0].mean(), rows[:, 1].mean(), heating / (n * rate),
                    *rows[:, 3:].mean(axis=0)))
    return np.array(out), dof


def _check_the_flow(out, a):
    """The slope within 4 standard errors of ``a`` (themselves below 0.02 a) and every
    slab's mean peculiar ``c_x`` within 4 of its standard errors of 0."""
    se = out.std(axis=0, ddof=1) / math.sqrt(len(out))
    assert se[3] < 0.02 * a
    assert abs(out[:, 3].mean() - a) < 4.0 * se[3], (out[:, 3].mean(), se[3])
    slabs, slabs_se = out[:, 4:].mean(axis=0), se[4:]
    assert np.all(np.abs(slabs) < 4.0 * slabs_se), (slabs, slabs_se)


def test_andersen_under_shear_holds_the_bath_in_the_local_frame():
    """Elastic spheres in uniform shear flow (2000 at ``phi = 0.05``, ``a = 0.05``, so
    the flow spans ``a L_y = 1.4`` thermal speeds) with an Andersen bath at ``T = 1``
    resampling once per particle per time unit, about a collision time: over 8 blocks
    of 25 time units

    - the peculiar temperature is the bath's plus the viscous heating's share
      (``T - 1 - dT``, ``dT = -a V P_xy / (3/2 N rate)`` from the block's own stress, about
      0.0013 here), zero within 4 standard errors of the blocks (measured 0.0002 +-
      0.0011);
    - the mean flow stays linear with slope ``a``: the slope of ``v_x`` on ``y`` within 4
      standard errors (measured 0.0503 +- 0.0004), and the mean peculiar velocity of each
      of 8 slabs zero within 4 of its standard errors (about 0.006).

    A bath drawing about zero instead (before the draw knew of the flow) takes the flow
    out of every resampled particle: measured on the same run, the slope falls to
    0.0072, the slabs' ``c_x`` reach +-0.47 and the peculiar temperature rises by 0.054
    (120 and 35 standard errors). The standard errors themselves are bounded (below
    0.003 and 0.02 a) so that the test cannot pass by noise alone."""
    a, rate = 0.05, 1.0
    atoms = add_shear_profile(sphere_gas(2000, 0.05, seed=21), a)
    out, _ = _sheared_andersen_blocks(atoms, a, rate, blocks=8, block_time=25.0, dt=0.5,
                                      bins=8)
    deviation = out[:, 0] - 1.0 - out[:, 2] / 1.5
    err = deviation.std(ddof=1) / math.sqrt(len(out))
    assert err < 0.003
    assert abs(deviation.mean()) < 4.0 * err, (deviation.mean(), err)
    assert 0.0 < out[:, 2].mean() < 0.01  # viscous heating, small at this shear rate
    _check_the_flow(out, a)


def test_andersen_under_shear_keeps_the_flow_of_needles():
    """Elastic needles (1000 at ``n L^3 = 0.5``, ``a = 0.1``: ``a L_y = 1.26``) with the
    bath at ``T = T_rot = 1`` resampling once per particle per time unit, 8 blocks of 10
    time units. Needles are drawn in the local frame as spheres are (the same kernel),
    their angular velocities about zero. The energy balance per particle and
    resampling, ``3/2 (T_tr - 1) + (T_rot - 1) = -a V P_xy / (N rate)`` (the bath
    resets both channels; the collisions only move energy between them), within 4
    standard errors of the blocks (measured 0.006 +- 0.009, the heating 0.007), and the
    flow as for spheres (slope measured 0.1005 +- 0.0003, 4 slabs). Drawing about zero
    (the same run before): the balance off by 0.079 (9 errors), the slope 0.029, the
    slabs' ``c_x`` at +-0.34 (40 errors). The temperature check is the weak one here
    (the spheres' test is the sharp one); the flow is what fails first."""
    a, rate = 0.1, 1.0
    atoms = add_shear_profile(needle_gas(1000, 0.5, seed=21), a)
    out, dof = _sheared_andersen_blocks(atoms, a, rate, blocks=8, block_time=10.0, dt=0.5,
                                        bins=4)
    assert dof == 2
    deviation = 1.5 * (out[:, 0] - 1.0) + (out[:, 1] - 1.0) - out[:, 2]
    err = deviation.std(ddof=1) / math.sqrt(len(out))
    assert err < 0.012  # so that the draw about zero (0.079 off) would fail
    assert abs(deviation.mean()) < 4.0 * err, (deviation.mean(), err)
    _check_the_flow(out, a)


def test_white_noise_steady_state_of_spheres_against_the_balance():
    e, phi, n = 0.8, 0.05, 500
    # the heating that keeps T = 1 by theory: (1 - e^2)/2 omega_E(1)
    theory_t, _ = sphere_steady_state(1.0, restitution=e, packing_fraction=phi)
    heat = theory_t ** -1.5  # T scales as P^(2/3): this P gives T = 1
    t_ss, _ = sphere_steady_state(heat, restitution=e, packing_fraction=phi,
                                  a2=white_noise_a2(e))
    atoms = sphere_gas(n, phi, temperature=1.0, seed=7)
    dyn = EventDrivenDynamics(atoms, 2.0, restitution=e, progress=False,
                              driving=WhiteNoise(heat, seed=8))
    dyn.run(5)
    temps = []
    for _ in range(30):
        dyn.run(1)
        temps.append(float(np.sum(atoms.get_masses()[:, None] * atoms.get_velocities() ** 2))
                     / (3 * n))
    temps = np.array(temps)
    # blocks of 5 samples (10 time units, more than the relaxation 1/zeta ~ 5) as
    # independent estimates
    blocks = temps.reshape(6, 5).mean(axis=1)
    se = blocks.std(ddof=1) / math.sqrt(len(blocks))
    # 4 standard errors, plus 1% for what Enskog's theory misses at phi = 0.05
    # (velocity correlations; docs/driven.md)
    assert abs(temps.mean() - t_ss) < 4.0 * se + 0.01 * t_ss


@pytest.mark.parametrize("driving, field", [
    (WhiteNoise(-1.0), "heating_rate"),
    (WhiteNoise("hot"), "heating_rate"),
    (WhiteNoise(0.0), "heating_rate"),
    (WhiteNoise(1.0, rot_heating_rate=1.0), "rot_heating_rate"),
    (WhiteNoise(1.0, kick_rate=0.0), "kick_rate"),
    (WhiteNoise(1.0, rot_heating_rate=math.nan), "rot_heating_rate"),
    (WhiteNoise(1.0, seed="x"), "seed"),
    (Andersen(0.0, 1.0), "temperature"),
    (Andersen(1.0, -1.0), "rate"),
    (Andersen(1.0, 1.0, rot_temperature=-2.0), "rot_temperature"),
    ("white", "driving"),
    ({"heating_rate": 1.0}, "driving"),
])
def test_bad_driving_is_refused_naming_the_field(driving, field, smooth_spheres_32,
                                                 monkeypatch):
    from ase_needles import engine

    def no_work(*args, **kwargs):
        raise AssertionError("an engine was built")

    monkeypatch.setattr(engine, "EventEngine", no_work)
    with pytest.raises(ValueError, match=field):
        EventDrivenDynamics(smooth_spheres_32, 1.0, restitution=0.9, driving=driving)


def test_no_driving_runs_as_without_the_argument():
    runs = []
    for driving in ({}, {"driving": None}, {"driving": NoDriving()}):
        atoms = sphere_gas(200, 0.2, seed=9)
        dyn = EventDrivenDynamics(atoms, 1.0, restitution=0.9, progress=False, **driving)
        dyn.run_until(collisions=2000)
        assert dyn._drive is None  # compiled to None: the loop without the drive
        assert "driving" not in atoms.info
        runs.append(np.concatenate([atoms.positions.ravel(), atoms.get_momenta().ravel()]))
    assert np.array_equal(runs[0], runs[1]) and np.array_equal(runs[0], runs[2])


def test_a_resumed_driven_run_goes_on_with_the_saved_generator(tmp_path):
    from ase.io import read

    path = tmp_path / "driven.extxyz"
    atoms = sphere_gas(100, 0.1, seed=10)
    dyn = EventDrivenDynamics(atoms, 0.5, restitution=0.8, progress=False,
                              trajectory=str(path), driving=WhiteNoise(1.0, seed=11))
    dyn.run(2)
    dyn.close()
    frame = read(path, index=-1)
    assert frame.info["driving"] == "white noise"
    saved = state_from_text(frame.info["driving_rng"])
    assert np.array_equal(saved, dyn._drive.rng)
    ends = []
    for _ in range(2):
        again = frame.copy()
        d2 = EventDrivenDynamics(again, 0.5, restitution=0.8, progress=False,
                                 driving=WhiteNoise(1.0))
        assert d2.get_time() == pytest.approx(1.0)
        # the same kick rate as the first run (from the frame), the generator goes on
        assert d2._drive.rate == pytest.approx(dyn._drive.rate)
        d2.run(2)
        ends.append(again.get_momenta().copy())
        assert d2._drive.state[0]["events"] > 0
    assert np.array_equal(ends[0], ends[1])  # reproducible from the frame alone


def test_dsmc_with_the_same_kicks_heats_exactly_and_keeps_momentum():
    from ase_needles.boltzmann import DSMC

    gains = []
    for seed in range(1, 7):
        atoms = sphere_gas(400, 0.05, seed=seed)
        gas = DSMC(atoms, restitution=1.0, seed=seed,
                   driving=WhiteNoise(0.5, kick_rate=30.0, seed=seed))
        p0 = (atoms.get_masses()[:, None] * gas.vel).sum(axis=0)
        e0 = 0.5 * float(np.sum(gas.mass[:, None] * gas.vel**2))
        gas.advance(2.0)
        assert gas.collisions > 100  # collisions in between (about 300)
        p = (gas.mass[:, None] * gas.vel).sum(axis=0)
        assert np.max(np.abs(p - p0)) < 1e-11 * math.sqrt(len(atoms))
        e = 0.5 * float(np.sum(gas.mass[:, None] * gas.vel**2))
        assert gas.driving_state["energy_in"] == pytest.approx(e - e0, rel=1e-9)
        gains.append((e - e0) / len(atoms) / (0.5 * 2.0))
    gains = np.array(gains)
    se = gains.std(ddof=1) / math.sqrt(len(gains))
    assert abs(gains.mean() - 1.0) < 4.0 * se and se < 0.05


def test_steady_state_is_where_the_two_temperature_equations_with_heating_settle():
    from scipy.integrate import solve_ivp

    from ase_needles import theory
    from ase_needles.theory_driven import needle_steady_state

    e, density, p_tr, p_rot = 0.7, 0.5, 0.8, 0.2
    t_tr, t_rot = needle_steady_state(p_tr, p_rot, restitution=e, density=density)

    def rhs(_, y):
        d_tr, d_rot = theory.energy_rates(y[0], y[1], restitution=e, density=density)
        # E_tr = 3/2 T_tr and E_rot = T_rot per needle
        return [(d_tr + p_tr) / 1.5, d_rot + p_rot]

    # from far away (a cold gas, no spin), many relaxation times
    sol = solve_ivp(rhs, (0.0, 400.0), [0.05, 0.0], rtol=1e-10, atol=1e-12)
    assert sol.y[0, -1] == pytest.approx(t_tr, rel=1e-6)
    assert sol.y[1, -1] == pytest.approx(t_rot, rel=1e-6)


def test_white_noise_a2_against_a_monte_carlo_of_the_sonine_condition():
    """The first-Sonine condition of the driven state, ``M4 = 5 (1 + eps) M2``, solved
    with collision moments sampled in plain NumPy (two Maxwellian velocities, a uniform
    normal, the smooth rule): at eps = 0 van Noije & Ernst's value, at eps = 0.02 the
    finite-kick correction of ``white_noise_a2``."""
    e = 0.5
    rng = np.random.default_rng(12)
    est = {0.0: [], 0.02: []}
    for _ in range(6):
        m20, m21, m40, m41 = sonine_moments(e, 500_000, rng, chunk=500_000)
        for eps in est:
            f = 5.0 * (1.0 + eps)
            est[eps].append((f * m20 - m40) / (m41 - f * m21))
    for eps, values in est.items():
        values = np.array(values)
        se = values.std(ddof=1) / math.sqrt(len(values))
        assert abs(values.mean() - white_noise_a2(e, 2.0 * eps)) < 4.0 * se
    # the correction is resolved: the two values differ by many standard errors
    assert white_noise_a2(e, 0.04) - white_noise_a2(e) > 10 * se

"""Velocity statistics, time correlations and pair correlations (``ase_needles.statistics``,
``docs/statistics.md``), each against a case with a known answer:

- ``a2``: Maxwellian samples give the exact finite-sample mean ``-2/(3N+2)`` and the
  spread ``sqrt(8/(15N))``, which the error from the sample's own moments reproduces;
  uniform components give their analytic ``a2`` (translation ``-6/25``, needle rotation
  ``-3/10``);
- ``T_par / T_perp`` and the spin-velocity correlation of hand-built velocities;
- MSD and VACF of ballistic motion across periodic boundaries (``<v^2> t^2`` and
  ``<v^2>``) on every lag of the multiple-tau scheme; the lags below ``lags_per_level``
  against MDAnalysis's ``EinsteinMSD``; an elastic gas's ``VACF(0) = <v^2>``;
- the live observer against the trajectory analysis of the same run (bit for bit), and
  a run with observers against the same run without (bit for bit);
- ``g(r) = 1`` of an ideal gas within binomial error, against MDAnalysis's ``InterRDF``
  on a sphere fluid; needle closest-approach distances of hand-built pairs, and the
  ideal-gas prediction against random needles.
"""

import math

import numpy as np
import pytest
from ase import Atoms

from ase_needles import EventDrivenDynamics, needle_gas, sphere_gas
from ase_needles.analysis import (
    MeanSquaredDisplacement,
    PairCorrelation,
    VelocityAutocorrelation,
    VelocityDistribution,
    anisotropy,
    excluded_volume,
    parallel_perpendicular_temperatures,
    segment_distances,
    sonine_a2,
    sonine_coefficient,
    spin_velocity_correlation,
)


def _gas(positions, velocities, side, **arrays):
    """Bare Atoms of unit masses in a cubic periodic box carrying the given arrays."""
    a = Atoms(f"H{len(positions)}", positions=positions, cell=[side] * 3, pbc=True)
    a.set_masses(np.ones(len(a)))
    a.set_velocities(velocities)
    for name, value in arrays.items():
        a.set_array(name, np.asarray(value))
    return a


def _random_unit(rng, n):
    u = rng.normal(size=(n, 3))
    return u / np.linalg.norm(u, axis=1)[:, None]


# ---------------------------------------------------------------------------------------
# Sonine coefficient


def test_a2_of_maxwellian_samples_mean_spread_and_error():
    # For N Gaussian 3-vectors x_i = v_i^2 / T is chi^2_3, and sum x_i^2 / (sum x_i)^2 is
    # independent of sum x_i, so E[a2] = 3/5 N E[sum x^2] / E[(sum x)^2] - 1
    # = 3/5 N 15 N / (3N (3N + 2)) - 1 = -2 / (3N + 2) exactly; the delta method gives
    # var(a2) -> 8 / (15 N) (docs/statistics.md)
    rng = np.random.default_rng(1)
    n, samples = 1000, 500
    a2, err = np.empty(samples), np.empty(samples)
    for k in range(samples):
        v = rng.normal(size=(n, 3))
        a2[k], err[k] = sonine_coefficient(np.sum(v * v, axis=1), 3)
    sem = a2.std(ddof=1) / math.sqrt(samples)
    assert abs(a2.mean() - (-2.0 / (3 * n + 2))) < 4 * sem
    # the sample standard deviation of 500 values: relative error 1/sqrt(2*499) = 3.2 %
    # (a2 is nearly Gaussian), so 4 of those
    expected = math.sqrt(8.0 / (15.0 * n))
    assert abs(a2.std(ddof=1) / expected - 1) < 0.13
    # each sample's own error estimate: its mean within 3 % of the asymptotic value (the
    # estimator uses 8th moments; 500 of them average to about 1 %)
    assert abs(err.mean() / expected - 1) < 0.03


def test_a2_of_uniform_components_translation_and_needle_rotation():
    # components uniform on [-1, 1]: <v^2> = 3/3 = 1, <v^4> = 3/5 + 6/9 = 19/15,
    # a2 = 3/5 * 19/15 - 1 = -6/25; in 2D: <w^2> = 2/3, <w^4> = 2/5 + 2/9 = 28/45,
    # a2 = 1/2 * (28/45) / (4/9) - 1 = -3/10
    rng = np.random.default_rng(2)
    n = 200_000
    axes = _random_unit(rng, n)
    from ase_needles.statistics import _body_basis

    e1, e2 = _body_basis(axes)
    w = rng.uniform(-1, 1, size=(n, 1)) * e1 + rng.uniform(-1, 1, size=(n, 1)) * e2
    a = _gas(np.zeros((n, 3)), rng.uniform(-1, 1, size=(n, 3)), 10.0, axis=axes,
             angular_velocity=w, inertia=np.full(n, 0.3), length=np.ones(n))
    s = sonine_a2(a)
    assert abs(s.translation - (-0.24)) < 4 * s.translation_error
    assert abs(s.rotation - (-0.3)) < 4 * s.rotation_error


def test_a2_smooth_spheres_have_no_rotation():
    s = sonine_a2(sphere_gas(32, 0.2, seed=0))
    assert math.isfinite(s.translation) and math.isnan(s.rotation)


# ---------------------------------------------------------------------------------------
# anisotropy and spin-velocity correlation


def test_anisotropy_of_hand_built_velocities():
    rng = np.random.default_rng(3)
    n = 500
    u = _random_unit(rng, n)
    from ase_needles.statistics import _body_basis

    e1, _ = _body_basis(u)
    # v = 3 u + e1 for every needle: T_par = 9 m, T_perp = m / 2, ratio 18
    a = _gas(np.zeros((n, 3)), 3 * u + e1, 10.0, axis=u, length=np.ones(n))
    t_par, t_perp = parallel_perpendicular_temperatures(a.get_masses(),
                                                        a.get_velocities(), u)
    assert t_par == pytest.approx(9.0, rel=1e-13)
    assert t_perp == pytest.approx(0.5, rel=1e-13)
    assert anisotropy(a) == pytest.approx(18.0, rel=1e-13)
    # isotropic velocities independent of the axes: 1 within its sampling error,
    # T_par from N, T_perp from 2N Gaussian squares: relative error sqrt(2/N + 1/N)
    n = 20_000
    b = _gas(np.zeros((n, 3)), rng.normal(size=(n, 3)), 10.0, axis=_random_unit(rng, n),
             length=np.ones(n))
    assert abs(anisotropy(b) - 1) < 4 * math.sqrt(3.0 / n)
    with pytest.raises(ValueError, match="axis"):
        anisotropy(sphere_gas(32, 0.2, seed=0))


def test_spin_velocity_correlation_limits():
    rng = np.random.default_rng(4)
    v = rng.normal(size=(1000, 3))
    w_perp = np.cross(v, rng.normal(size=(1000, 3)))
    assert spin_velocity_correlation(v, w_perp) == pytest.approx(-1 / 3, abs=1e-15)
    # w parallel to v: <v^4> / <v^2>^2 - 1/3, from the moments directly
    v2 = np.sum(v * v, axis=1)
    expected = np.mean(v2**2) / np.mean(v2) ** 2 - 1 / 3
    assert spin_velocity_correlation(v, -2.5 * v) == pytest.approx(expected, rel=1e-13)


# ---------------------------------------------------------------------------------------
# VelocityDistribution


def test_velocity_distribution_of_maxwellian_against_its_expectation():
    rng = np.random.default_rng(5)
    n = 20_000
    w = rng.normal(size=(n, 3)) / math.sqrt(0.4)
    a = _gas(rng.uniform(0, 10, (n, 3)), 2.0 * rng.normal(size=(n, 3)), 10.0,
             diameter=np.full(n, 0.1), angular_velocity=w, inertia=np.full(n, 0.4))
    r = VelocityDistribution([a], bins=20, c_max=4.0).run().results
    for name in ("components", "speeds", "angular_components", "angular_speeds"):
        counts, ideal = r[name][0], r[name + "_maxwell"][0]
        keep = ideal > 20
        # Poisson counts: chi^2 per bin near 1; 2 is > 4 sigma for ~15 bins
        chi2 = np.sum((counts[keep] - ideal[keep]) ** 2 / ideal[keep]) / np.sum(keep)
        assert chi2 < 2.0, name
    s = sonine_a2(a)
    assert r.a2_translation[0] == s.translation and r.a2_rotation[0] == s.rotation
    assert abs(r.a2_translation[0]) < 4 * r.a2_translation_error[0]
    assert abs(r.a2_rotation[0]) < 4 * r.a2_rotation_error[0]
    assert np.isnan(r.T_par[0]) and np.isfinite(r.spin_velocity[0])
    assert abs(r.spin_velocity[0]) < 0.05  # independent draws: O(1/sqrt(N))


def test_velocity_distribution_of_needles_matches_one_frame_functions():
    a = needle_gas(300, 0.2, seed=7)
    r = VelocityDistribution([a, a.copy()]).run().results
    assert r.anisotropy[0] == pytest.approx(anisotropy(a), rel=1e-14)
    assert r.a2_rotation[1] == sonine_a2(a).rotation
    # angular velocities are perpendicular to the axis, so their two components on the
    # body basis carry all of |w|: the scaled speeds are |w| sqrt(I / T_rot), T_rot =
    # <I w^2> / 2, histogrammed here independently
    w, inertia = a.arrays["angular_velocity"], a.arrays["inertia"]
    t_rot = np.mean(inertia * np.sum(w * w, axis=1)) / 2
    speeds = np.linalg.norm(w, axis=1) * np.sqrt(inertia / t_rot)
    assert np.array_equal(r.angular_speeds[0], np.histogram(speeds, r.speed_edges)[0])
    with pytest.raises(ValueError, match="bins"):
        VelocityDistribution([a], bins=0)


# ---------------------------------------------------------------------------------------
# time correlations


def _ballistic_frames(n_frames, dt, rng, n=50, side=5.0):
    """Free particles: r(t) = r0 + v t, wrapped into the box with their image counts."""
    r0 = rng.uniform(0, side, (n, 3))
    v = rng.normal(size=(n, 3)) * 3.0
    frames = []
    for k in range(n_frames):
        t = k * dt
        r = r0 + v * t
        image = np.floor(r / side).astype(np.int64)
        a = _gas(r - image * side, v, side, image=image)
        a.info["time"] = t
        a.info["collisions"] = 0
        frames.append(a)
    return frames, v


def test_ballistic_msd_and_vacf_on_every_lag_trajectory_and_live():
    rng = np.random.default_rng(6)
    dt = 0.7  # particles cross the box of 5 many times over 100 frames
    frames, v = _ballistic_frames(100, dt, rng)
    assert np.max(np.abs(frames[-1].arrays["image"])) > 5
    v2 = float(np.mean(np.sum(v * v, axis=1)))
    msd = MeanSquaredDisplacement(frames, lags_per_level=8).run().results
    vacf = VelocityAutocorrelation(frames, lags_per_level=8).run().results
    t = msd.lag * dt
    # positions of order 100 box lengths: round-off ~1e-14 relative of r^2
    np.testing.assert_allclose(msd.msd, v2 * t**2, rtol=1e-11, atol=1e-11)
    np.testing.assert_allclose(msd.lag_time, t, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(msd.msd_from_start, v2 * (np.arange(100) * dt) ** 2,
                               rtol=1e-11, atol=1e-11)
    np.testing.assert_allclose(vacf.vacf, v2, rtol=1e-14)
    # the multiple-tau lags: 0..7, then 4 per octave; each averaged over its origins
    assert list(msd.lag[:12]) == [0, 1, 2, 3, 4, 5, 6, 7, 8, 10, 12, 14]
    assert msd.pairs[0] == 100 and msd.pairs[list(msd.lag).index(8)] == (100 - 8 + 1) // 2
    # the observer, fed the same frames as a run would, gives the same numbers
    a = frames[0].copy()
    live = MeanSquaredDisplacement.live(a, lags_per_level=8)
    for f in frames:
        a.positions[:] = f.positions
        a.arrays["image"][:] = f.arrays["image"]
        a.info.update(f.info)
        live()
    for name in ("lag", "msd", "lag_time", "pairs", "msd_from_start"):
        assert np.array_equal(live.results[name], msd[name]), name


def test_msd_agrees_with_mdanalysis_einstein_msd():
    from MDAnalysis.analysis.msd import EinsteinMSD

    from ase_needles.mda import universe_from_atoms

    a = needle_gas(100, 0.5, seed=11)
    dyn = EventDrivenDynamics(a, 0.1, restitution=0.9, progress=False)
    frames = []
    dyn.attach(lambda: frames.append(a.copy()), interval=1)
    dyn.run(30)
    u = universe_from_atoms(frames)
    ours = MeanSquaredDisplacement(u, lags_per_level=16).run().results
    theirs = EinsteinMSD(u, select="all", msd_type="xyz", fft=False).run().results
    k = ours.lag[ours.lag < 16]
    # EinsteinMSD reads MDAnalysis's float32 positions (unwrapped, |x| < 3 box sides):
    # each coordinate rounded by at most x_max 2^-24, so a displacement d by 2 of those
    x_max = 3 * a.cell[0, 0]
    atol = 6 * x_max * 2.0**-24 * np.sqrt(ours.msd[k]) + 12 * (x_max * 2.0**-24) ** 2
    assert np.all(np.abs(ours.msd[k] - theirs.timeseries[k]) <= atol)
    assert ours.msd[15] > 0


def test_live_observers_equal_trajectory_analysis_and_leave_the_run_alone():
    def run(observe):
        a = needle_gas(60, 60 / 27, seed=3)
        dyn = EventDrivenDynamics(a, 0.02, restitution=0.8, progress=False)
        observers, frames = [], []
        if observe:
            observers = [MeanSquaredDisplacement.live(a, lags_per_level=4),
                         VelocityAutocorrelation.live(a, lags_per_level=4)]
            for obs in observers:
                dyn.attach(obs, interval=2)
            dyn.attach(lambda: frames.append(a.copy()), interval=2)
        dyn.run_log(2.0, samples_per_decade=40)
        return a, observers, frames, dyn.collisions

    a0, _, _, c0 = run(False)
    a1, (msd, vacf), frames, c1 = run(True)
    # the observers only read: the run is the same to the last bit
    assert c0 == c1 > 100
    assert np.array_equal(a0.positions, a1.positions)
    assert np.array_equal(a0.get_momenta(), a1.get_momenta())
    assert np.array_equal(a0.arrays["angular_velocity"], a1.arrays["angular_velocity"])
    traj_msd = MeanSquaredDisplacement(frames, lags_per_level=4).run().results
    traj_vacf = VelocityAutocorrelation(frames, lags_per_level=4).run().results
    assert len(frames) > 30 and msd.results.lag[-1] > 16
    for live, traj, names in ((msd, traj_msd, ("msd", "msd_from_start")),
                              (vacf, traj_vacf, ("vacf", "angular_vacf", "orientational",
                                                 "orientational_from_start"))):
        for name in names + ("lag", "pairs", "lag_time", "lag_collisions", "time",
                             "collisions_per_particle"):
            assert np.array_equal(live.results[name], traj[name]), name
    # orientational correlation starts at P2(1) = 1 and the cooling gas decorrelates
    assert traj_vacf.orientational[0] == pytest.approx(1.0, rel=1e-14)
    assert traj_vacf.orientational[-1] < 0.9


def test_elastic_gas_vacf_starts_at_mean_square_velocity():
    a = sphere_gas(64, 0.2, seed=2)
    v2 = float(np.mean(np.sum(a.get_velocities() ** 2, axis=1)))
    dyn = EventDrivenDynamics(a, 0.05, restitution=1.0, progress=False)
    vacf = VelocityAutocorrelation.live(a)
    dyn.attach(vacf, interval=1)
    dyn.run(40)
    r = vacf.results
    assert dyn.collisions > 200
    # elastic collisions conserve the energy to round-off at each collision
    assert r.vacf[0] == pytest.approx(v2, rel=1e-11)
    # and collisions decorrelate the velocities: after ~4 collisions per sphere the
    # VACF has fallen well below its start
    assert r.vacf[-1] < 0.5 * v2


def test_correlation_arguments_are_checked():
    a = needle_gas(60, 60 / 27, seed=3)
    with pytest.raises(ValueError, match="lags_per_level"):
        MeanSquaredDisplacement([a], lags_per_level=7)
    with pytest.raises(ValueError, match="level_factor"):
        VelocityAutocorrelation.live(a, level_factor=1)
    with pytest.raises(TypeError, match="ase.Atoms"):
        MeanSquaredDisplacement.live([a])


# ---------------------------------------------------------------------------------------
# pair correlation


def test_ideal_gas_g_is_one_within_binomial_error():
    rng = np.random.default_rng(8)
    n, side = 1500, 10.0
    a = _gas(rng.uniform(0, side, (n, 3)), np.zeros((n, 3)), side)
    r = PairCorrelation([a], r_max=3.0, bins=25).run().results
    counts, ideal = r.counts[0], r.ideal[0]
    # in a periodic box two pairs sharing a particle are independent events (translation
    # invariance), so each bin's count is a sum of pairwise independent Bernoulli
    # variables: variance ideal (1 - p), p = ideal / (N (N-1)/2)
    p = ideal / (0.5 * n * (n - 1))
    z = (counts - ideal) / np.sqrt(ideal * (1 - p))
    assert np.all(np.abs(z) < 4.5) and np.mean(z**2) < 2.0
    assert PairCorrelation([a], bins=2).edges[-1] == pytest.approx(side / 2)


def test_sphere_g_agrees_with_mdanalysis_interrdf():
    from MDAnalysis.analysis.rdf import InterRDF

    from ase_needles.mda import universe_from_atoms

    a = sphere_gas(400, 0.3, seed=4)
    u = universe_from_atoms([a])
    ours = PairCorrelation(u, r_max=3.0, bins=30).run().results
    theirs = InterRDF(u.atoms, u.atoms, nbins=30, range=(0.0, 3.0),
                      exclusion_block=(1, 1)).run().results
    # InterRDF counts ordered pairs; its distances are single precision, so a pair
    # within float32 round-off of a bin edge may fall in the neighbouring bin
    assert np.sum(np.abs(theirs.count - 2 * ours.counts[0])) <= 8
    np.testing.assert_allclose(ours.g_mean[ours.counts[0] > 100],
                               theirs.rdf[ours.counts[0] > 100], rtol=2e-2)
    # hard spheres of diameter 1: nothing closer than contact
    assert np.all(ours.counts[0][ours.edges[1:] <= 1.0] == 0)


def test_closest_approach_of_hand_built_needle_pairs():
    ex, ey, ez = np.eye(3)
    z = np.zeros(3)
    cases = [  # (centre a, axis a, centre b, axis b, lengths, distance)
        (z, ex, 0.3 * ez, ey, (1.0, 1.0), 0.3),                    # crossing, 0.3 apart
        (z, ex, 0.2 * ey + 0.1 * ex, ex, (1.0, 1.0), 0.2),         # parallel, side by side
        (z, ex, 1.25 * ex, ex, (1.0, 1.0), 0.25),                  # collinear, end gap
        (z, ex, (0.5 + 0.1) * ey, ey, (1.0, 1.0), 0.1),            # T: end to middle
        (z, ex, np.array([0.7, 0.0, 0.4]), ey, (1.0, 1.0), math.hypot(0.2, 0.4)),
        (z, ex, 0.05 * ez, ex, (2.0, 0.5), 0.05),                  # short one above long
        (z, ex, np.array([1.5, 0.0, 0.0]), ez, (2.0, 2.0), 0.5),   # end to middle, skew
    ]
    ca, ua, cb, ub, lengths, expected = zip(*cases, strict=True)
    la, lb = np.array(lengths).T
    d = segment_distances(np.array(ca), np.array(ua), la, np.array(cb), np.array(ub), lb)
    np.testing.assert_allclose(d, expected, rtol=1e-14, atol=1e-15)
    # through PairCorrelation, the first pair across a periodic boundary
    side = 6.0
    pos = np.array([[0.05, 3.0, 3.0], [side - 0.05, 3.0, 3.35]])
    axes = np.array([[1.0, 0, 0], [0, 1.0, 0]])
    a = _gas(pos, np.zeros((2, 3)), side, axis=axes, length=np.ones(2))
    r = PairCorrelation([a], r_max=1.0, bins=10).run().results
    # centres 0.1 apart in x through the boundary, 0.35 in z: b crosses above a's axis,
    # so the closest approach is 0.35, in the bin [0.3, 0.4)
    assert r.counts[0].tolist() == [0, 0, 0, 1, 0, 0, 0, 0, 0, 0]
    with pytest.raises(ValueError, match="r_max"):
        PairCorrelation([a], r_max=2.5)


def test_closest_approach_of_random_needles_follows_the_ideal_gas_prediction():
    # needle_gas places centres uniformly and axes isotropically and independently
    n = 2000
    a = needle_gas(n, 1.0, seed=9)
    r = PairCorrelation([a], r_max=1.5, bins=15).run().results
    counts, ideal = r.counts[0], r.ideal[0]
    pairs = 0.5 * n * (n - 1)
    z = (counts - ideal) / np.sqrt(ideal * (1 - ideal / pairs))
    assert np.all(np.abs(z) < 4.5) and np.mean(z**2) < 2.0
    # the prediction is the excluded volume: its cumulative sum is V(r_max) / V per pair
    volume = a.get_volume()
    assert np.sum(ideal) == pytest.approx(pairs * excluded_volume(r.edges[-1], 1.0, 1.0)
                                          / volume, rel=1e-12)

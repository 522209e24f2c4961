"""DSMC of the homogeneous Boltzmann equation (``ase_needles.boltzmann``).

Checked by physics, against references computed here or elsewhere independently:

- one collision: the post-collision state of ``needle_collision`` / ``sphere_collision``
  against the plain-NumPy 3x3 solve of ``testing.rough_reference`` (its own contact
  parameters, its own matrix); energy and momentum conserved to round-off at ``e = 1``
  (smooth, and perfectly rough ``beta = 1``), and otherwise the energy lost equal to the
  reported loss and to ``(1 - e^2) (V.n)^2 / (2 m_eff)`` with ``m_eff`` written out here;
- the collision frequency: the collisions counted in elastic runs (so the state stays
  Gaussian at the same temperature) against ``theory.collision_frequency`` (needles) and
  ``chi 4 n sigma^2 sqrt(pi T/m)`` (spheres), within three standard errors of the mean
  over seeds, and the kernel's direct average at ``T_rot/T_tr = 1/4``;
- cooling from an isotropic Gaussian start, over the first two mean free times, against
  ``theory.cooling_curve`` (smooth needles) and ``theory.sphere_cooling_curve`` (rough
  spheres, ``T_rot(0) != T_tr(0)``): the theories' Gaussian closure is exact at ``t = 0``
  and its corrections (``a2``, for needles ``T_par/T_perp - 1``) grow from zero; measured
  below, at ``t = 2`` they are under 0.2% in the energy, below the three standard errors
  allowed. Later times are the closure's business: ``docs/boltzmann.md`` tables them;
- seeded reproducibility, bit for bit, and bad input refused naming the field.
"""

import math

import numpy as np
import pytest

from ase_needles import needle_gas, sphere_gas, theory
from ase_needles.boltzmann import (
    DSMC,
    dsmc,
    needle_collision,
    needle_collision_rate,
    sphere_collision,
    sphere_collision_rate,
)
from ase_needles.laws import make_law
from ase_needles.testing import rough_reference as ref
from ase_needles.testing.twobody import random_perpendicular as perpendicular
from ase_needles.testing.twobody import random_unit as unit


def needle_case(rng):
    u1, u2 = unit(rng), unit(rng)
    m1, m2 = rng.uniform(0.5, 2.0, 2)
    i1, i2 = rng.uniform(0.05, 0.3, 2)
    s1, s2 = rng.uniform(-0.5, 0.5, 2)
    r2 = rng.normal(size=3)
    r1 = r2 + s2 * u2 - s1 * u1
    return dict(r1=r1, r2=r2, u1=u1, u2=u2, v1=rng.normal(size=3), v2=rng.normal(size=3),
                w1=perpendicular(rng, u1, 3.0), w2=perpendicular(rng, u2, 3.0), m1=m1, m2=m2,
                i1=i1, i2=i2), (s1, s2)


def run_needle(c, s, e, beta):
    law = make_law(e, beta)
    out = needle_collision(tuple(c["v1"]), tuple(c["v2"]), tuple(c["u1"]), tuple(c["u2"]),
                           tuple(c["w1"]), tuple(c["w2"]), c["m1"], c["m2"], c["i1"],
                           c["i2"], s[0], s[1], law, beta != -1.0)
    return [np.array(x) for x in out[:4]], out[4], out[5]


@pytest.mark.parametrize("e, beta", [(1.0, -1.0), (1.0, 1.0), (0.7, -1.0), (0.7, 0.3)])
def test_needle_collision_against_reference(e, beta):
    rng = np.random.default_rng(5)
    for _ in range(50):
        c, s = needle_case(rng)
        after, loss, vn = run_needle(c, s, e, beta)
        expected = ref.needle_rough(c, e, beta)
        for a, b in zip(after, expected, strict=True):
            # the reference's lstsq and solve carry ~1e-15 of the speeds (order 1-10)
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)
        before = ref.energy(c, c["v1"], c["v2"], c["w1"], c["w2"])
        lost = before - ref.energy(c, *after)
        # round-off: a few ulps of the energy (order 1-100)
        assert abs(lost - loss) <= 1e-13 * before
        p0 = c["m1"] * c["v1"] + c["m2"] * c["v2"]
        p1 = c["m1"] * after[0] + c["m2"] * after[1]
        np.testing.assert_allclose(p1, p0, rtol=0, atol=1e-13 * np.abs(p0).sum() + 1e-15)
        if e == 1.0:
            assert abs(lost) <= 1e-13 * before
        if beta == -1.0:
            s1, s2 = s
            eff = 1 / c["m1"] + 1 / c["m2"] + s1**2 / c["i1"] + s2**2 / c["i2"]
            assert loss == pytest.approx(0.5 * (1 - e * e) * vn * vn / eff, rel=1e-12)


@pytest.mark.parametrize("e, beta", [(1.0, -1.0), (1.0, 1.0), (0.6, -1.0), (0.6, 0.5)])
def test_sphere_collision_against_reference(e, beta):
    rng = np.random.default_rng(6)
    law = make_law(e, beta)
    for _ in range(50):
        n = unit(rng)
        d1, d2 = rng.uniform(0.5, 1.5, 2)
        c = dict(r1=0.5 * (d1 + d2) * n, r2=np.zeros(3), v1=rng.normal(size=3),
                 v2=rng.normal(size=3), w1=rng.normal(size=3), w2=rng.normal(size=3),
                 m1=rng.uniform(0.5, 2), m2=rng.uniform(0.5, 2), d1=d1, d2=d2)
        c["i1"], c["i2"] = 0.1 * c["m1"] * d1**2, 0.1 * c["m2"] * d2**2
        out = sphere_collision(tuple(c["v1"]), tuple(c["v2"]), tuple(c["w1"]), tuple(c["w2"]),
                               c["m1"], c["m2"], c["i1"], c["i2"], d1, d2, tuple(n), law,
                               beta != -1.0)
        after = [np.array(x) for x in out[:4]]
        expected = ref.sphere_rough(c, e, beta)
        for a, b in zip(after, expected, strict=True):
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)
        before = ref.energy(c, c["v1"], c["v2"], c["w1"], c["w2"])
        lost = before - ref.energy(c, *after)
        assert abs(lost - out[4]) <= 1e-13 * before
        if e == 1.0:
            assert abs(lost) <= 1e-13 * before
        p0 = c["m1"] * c["v1"] + c["m2"] * c["v2"]
        np.testing.assert_allclose(c["m1"] * after[0] + c["m2"] * after[1], p0, rtol=0,
                                   atol=1e-13)


def test_run_conserves_energy_and_momentum_when_elastic():
    gas = needle_gas(500, 0.72, seed=2)
    d = DSMC(gas, restitution=1.0, seed=1)
    p0 = d.mass @ d.vel
    e0 = d.observables()["energy"]
    d.advance(20.0)
    assert d.collisions > 4000
    # summed round-off of ~5000 collisions of energies of order 1
    assert d.observables()["energy"] == pytest.approx(e0, rel=1e-11)
    np.testing.assert_allclose(d.mass @ d.vel, p0, rtol=0, atol=1e-11)
    # the axes stay unit vectors and the angular velocities perpendicular to them
    u = d.axes()
    np.testing.assert_allclose(np.linalg.norm(u, axis=1), 1.0, atol=1e-12)
    assert np.max(np.abs(np.sum(u * d.omega, axis=1))) < 1e-10


def test_run_dissipates_what_the_rule_says():
    gas = sphere_gas(500, 0.1, rot_temperature=1.0, seed=3)
    res = dsmc(gas, [0.0, 6.0], restitution=0.7, tangential_restitution=0.2, seed=4)
    assert res.collisions_per_particle[-1] > 5
    lost = res.energy[0] - res.energy[-1]
    assert lost == pytest.approx(res.dissipated[-1], rel=1e-11)


def mean_and_error(x):
    x = np.asarray(x, dtype=float)
    return x.mean(), x.std(ddof=1) / math.sqrt(len(x))


def test_needle_collision_frequency():
    """Elastic needles at T_tr = T_rot = 1 stay in that Gaussian state (equilibrium): the
    collisions counted per needle per unit time must be ``collision_frequency``."""
    t, rates = 10.0, []
    for seed in range(4):
        gas = needle_gas(4000, 0.72, seed=seed)
        res = dsmc(gas, [t], restitution=1.0, seed=seed)
        rates.append(res.collisions_per_particle[-1] / t)
    mean, err = mean_and_error(rates)
    expected = theory.collision_frequency(1.0, 1.0, density=0.72)
    # counting statistics: about 18000 collisions a run, 0.4% each
    assert abs(mean - expected) <= 3 * err, (mean, err, expected)
    assert err < 0.005 * expected


def test_needle_kernel_average_away_from_equal_temperatures():
    """The kernel ``L^2 |u1 x u2| |V.n|`` averaged directly over a Gaussian state with
    ``T_rot = T_tr / 4`` and ``k = 2``: the square integral of ``collision_frequency``."""
    gas = needle_gas(20000, 0.5, k=2.0, temperature=1.0, rot_temperature=0.25, seed=7)
    a = gas.arrays
    rate, err = needle_collision_rate(gas.get_velocities(), a["axis"], a["angular_velocity"],
                                      a["length"], 0.5, 400_000, np.random.default_rng(1))
    expected = theory.collision_frequency(1.0, 0.25, k=2.0, density=0.5)
    assert abs(rate - expected) <= 3 * err, (rate, err, expected)


@pytest.mark.parametrize("chi", [1.0, None])
def test_sphere_collision_frequency(chi):
    t, phi, rates = 5.0, 0.1, []
    for seed in range(4):
        gas = sphere_gas(3000, phi, seed=seed)
        res = dsmc(gas, [t], restitution=1.0, seed=seed, contact_value=chi)
        rates.append(res.collisions_per_particle[-1] / t)
    mean, err = mean_and_error(rates)
    number_density = 6.0 * phi / math.pi
    factor = theory.contact_value(phi) if chi is None else chi
    expected = sphere_collision_rate(1.0, number_density=number_density, contact_value=factor)
    assert abs(mean - expected) <= 3 * err, (mean, err, expected)
    if chi is None:
        assert expected == pytest.approx(
            theory.enskog_collision_frequency(1.0, packing_fraction=phi), rel=1e-12)


@pytest.mark.parametrize("beta", [-1.0, 0.3])
def test_needle_rates_in_a_gaussian_state(beta):
    """The collision integral's energy rates, averaged by the DSMC's own draws over
    Gaussian scenes at ``T_rot/T_tr = 1/2``, against ``theory.energy_rates`` (the smooth
    closed form and, at ``beta = 0.3``, the rough integral of ``docs/theory_rough.md``).
    The error bars are the scatter over independent scenes, which holds the scenes' own
    sampling of the Gaussian besides the pairs' draws."""
    rows = []
    for seed in range(4):
        gas = needle_gas(20000, 0.72, temperature=1.0, rot_temperature=0.5, seed=seed)
        m = DSMC(gas, restitution=0.7, tangential_restitution=beta).collision_moments(
            250_000, seed=seed)
        rows.append((m["frequency"], m["dE_tr"], m["dE_rot"]))
    rows = np.array(rows)
    expected = (theory.collision_frequency(1.0, 0.5, density=0.72),
                *theory.energy_rates(1.0, 0.5, restitution=0.7, density=0.72, beta=beta))
    for k, value in enumerate(expected):
        mean, err = mean_and_error(rows[:, k])
        assert abs(mean - value) <= 3 * err, (k, mean, err, value)
        assert err < 0.02 * abs(value)


def test_rough_sphere_rates_in_a_gaussian_state():
    """As above for rough spheres against ``theory.sphere_energy_rates`` (Enskog rate)."""
    rows = []
    for seed in range(4):
        gas = sphere_gas(5000, 0.1, rot_temperature=0.3, seed=seed)
        m = DSMC(gas, restitution=0.8, tangential_restitution=0.4).collision_moments(
            250_000, seed=seed)
        rows.append((m["frequency"], m["dE_tr"], m["dE_rot"]))
    rows = np.array(rows)
    expected = (theory.enskog_collision_frequency(1.0, packing_fraction=0.1),
                *theory.sphere_energy_rates(1.0, 0.3, restitution=0.8, beta=0.4,
                                            packing_fraction=0.1))
    for k, value in enumerate(expected):
        mean, err = mean_and_error(rows[:, k])
        assert abs(mean - value) <= 3 * err, (k, mean, err, value)
        assert err < 0.03 * abs(value)


TIMES = np.array([0.5, 1.0, 1.5, 2.0])


def test_smooth_needle_cooling_in_the_gaussian_regime():
    density, e, k = 0.72, 0.8, 6.0
    runs = [dsmc(needle_gas(20000, density, k=k, seed=s), TIMES, restitution=e, seed=s)
            for s in range(3)]
    tr, rot = theory.cooling_curve(TIMES, restitution=e, k=k, density=density)
    energy = np.array([r.energy for r in runs])
    ratio = np.array([r.T_tr / r.T_rot for r in runs])
    for j in range(len(TIMES)):
        mean, err = mean_and_error(energy[:, j])
        assert abs(mean - (1.5 * tr[j] + rot[j])) <= 3 * err + 1e-4, (TIMES[j], mean, err)
        mean, err = mean_and_error(ratio[:, j])
        assert abs(mean - tr[j] / rot[j]) <= 3 * err + 1e-4, (TIMES[j], mean, err)
    # the energy has moved by many standard errors: the comparison can tell
    assert 1 - energy[:, -1].mean() / 2.5 > 30 * mean_and_error(energy[:, -1])[1] / 2.5


def test_rough_sphere_cooling_in_the_gaussian_regime():
    """Rough spheres leave the Gaussian faster (the spin distribution: ``a2_rot`` 0.02
    by ``t = 1``, and the closure's ``dE_rot/dt`` 5% off by ``t = 2``, measured with
    ``collision_moments``): the first mean free time."""
    phi, e, beta = 0.1, 0.8, 0.4
    times = TIMES / 2
    runs = [dsmc(sphere_gas(20000, phi, rot_temperature=0.3, seed=s), times, restitution=e,
                 tangential_restitution=beta, seed=s) for s in range(3)]
    tr, rot = theory.sphere_cooling_curve(times, restitution=e, beta=beta,
                                          packing_fraction=phi, T_rot0=0.3)
    for name, expected in (("T_tr", tr), ("T_rot", rot)):
        x = np.array([getattr(r, name) for r in runs])
        for j in range(len(times)):
            mean, err = mean_and_error(x[:, j])
            assert abs(mean - expected[j]) <= 3 * err + 1e-4, (name, times[j], mean, err)
    # T_tr has fallen by many standard errors
    x = np.array([r.T_tr[-1] for r in runs])
    assert 1.0 - x.mean() > 30 * mean_and_error(x)[1]


def test_seeded_runs_repeat_bit_for_bit():
    gas = needle_gas(300, 0.72, seed=1)
    a = dsmc(gas, [1.0, 2.0], restitution=0.8, tangential_restitution=0.5, seed=9)
    b = dsmc(gas, [1.0, 2.0], restitution=0.8, tangential_restitution=0.5, seed=9)
    c = dsmc(gas, [1.0, 2.0], restitution=0.8, tangential_restitution=0.5, seed=10)
    for name in ("T_tr", "T_rot", "a2_tr", "T_par", "collisions_per_particle"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert not np.array_equal(a.T_tr, c.T_tr)
    # the scene itself is left alone
    np.testing.assert_array_equal(gas.get_velocities(), needle_gas(300, 0.72, seed=1)
                                  .get_velocities())


def test_bad_input_names_the_field():
    gas = needle_gas(50, 0.72, seed=1)
    with pytest.raises(ValueError, match="restitution"):
        DSMC(gas, restitution=1.5)
    with pytest.raises(ValueError, match="tangential_restitution"):
        DSMC(gas, restitution=0.5, tangential_restitution=2.0)
    with pytest.raises(ValueError, match="contact_value"):
        DSMC(gas, restitution=0.5, contact_value=1.0)
    with pytest.raises(ValueError, match="number_density"):
        DSMC(gas, restitution=0.5, number_density=-1.0)
    with pytest.raises(ValueError, match="times"):
        dsmc(gas, [2.0, 1.0], restitution=0.5)
    spheres = sphere_gas(50, 0.1, seed=1)
    with pytest.raises(ValueError, match="tangential_restitution"):
        DSMC(spheres, restitution=0.5, tangential_restitution=0.0)
    with pytest.raises(ValueError, match="atoms"):
        DSMC(gas[:1], restitution=0.5)


def test_viscoelastic_law_comes_through():
    """A law whose ``e`` depends on the impact speed: the normal relative velocity after
    a sphere collision is ``-e(|V.n|) V.n`` with ``e`` from the NumPy
    ``laws.viscoelastic_restitution``."""
    from ase_needles.laws import Viscoelastic, viscoelastic_restitution

    law = make_law(Viscoelastic(0.3))
    rng = np.random.default_rng(8)
    for _ in range(20):
        n = unit(rng)
        v1, v2 = rng.normal(size=3) * 2, rng.normal(size=3) * 2
        if (v1 - v2) @ n > 0:
            n = -n
        out = sphere_collision(tuple(v1), tuple(v2), (0.0,) * 3, (0.0,) * 3, 1.0, 1.0, 1.0,
                               1.0, 1.0, 1.0, tuple(n), law, False)
        vn = (v1 - v2) @ n
        after = (np.array(out[0]) - np.array(out[1])) @ n
        assert after == pytest.approx(-viscoelastic_restitution(0.3, vn) * vn, rel=1e-12)
    res = dsmc(sphere_gas(300, 0.1, seed=2), [0.0, 2.0], restitution=Viscoelastic(0.3),
               seed=1)
    assert res.energy[-1] < res.energy[0]
    assert res.energy[0] - res.energy[-1] == pytest.approx(res.dissipated[-1], rel=1e-11)


def test_numba_cache_is_stamped_with_this_module():
    """``boltzmann.py`` is not one of ``_cache.COMPILED``, so its compiled loops carry its
    own stamp too: an edit of it alone makes them stale (``_cache._own_stamp``)."""
    from ase_needles import _cache, boltzmann
    from ase_needles.models import needle_kernels

    stamp = _cache._own_stamp(boltzmann.__file__)
    assert len(stamp) == 1 and stamp[0][0] == "boltzmann.py"
    assert _cache._own_stamp(needle_kernels.__file__) == ()


def test_collision_moments_without_a_seed_follow_the_dsmc_seed():
    """``collision_moments`` without a seed of its own is reproducible from the DSMC's
    seed (two DSMCs of one seed give the same numbers, call by call), each call draws
    anew (the second differs from the first), and the run's generator is untouched:
    a DSMC that called it advances bit for bit as one that did not."""
    def gas(calls):
        d = DSMC(sphere_gas(300, 0.1, seed=2), restitution=0.8, seed=9)
        out = [d.collision_moments(2000) for _ in range(calls)]
        d.advance(0.5)
        return d, out

    (a, ma), (b, mb), (c, _) = gas(2), gas(2), gas(0)
    assert ma == mb
    assert ma[0]["frequency"] != ma[1]["frequency"]
    assert np.array_equal(a.vel, c.vel) and np.array_equal(a.vel, b.vel)
    assert a.collisions == c.collisions > 0

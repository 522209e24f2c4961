"""The spin-axis closure of smooth needles (``ase_needles.theory_anisotropic``).

Its Monte Carlo collision integrals are checked against what is known independently: the
isotropic closed forms of ``theory`` (``docs/theory.md``) at ``T_b = T_a``, energy
conservation pair by pair at ``e = 1``, and detailed balance (no drift of any
temperature in elastic equilibrium). Sampling errors are the samples' own standard
errors; the tolerances are 4 of them.
"""

import math

import numpy as np
import pytest

from ase_needles import theory
from ase_needles import theory_anisotropic as ta

DENSITY = 0.72
SAMPLES = 200_000


@pytest.mark.parametrize("T_rot, e", [(1.0, 0.8), (0.3, 0.5), (0.0, 0.8), (2.0, 0.95)])
def test_isotropic_state_gives_the_closed_forms(T_rot, e):
    rates, err = ta.raw_rates(1.0, 1.0, T_rot, restitution=e, density=DENSITY,
                              samples=SAMPLES, seed=3)
    e_tr, e_rot = theory.energy_rates(1.0, T_rot, restitution=e, density=DENSITY)
    nu = theory.collision_frequency(1.0, T_rot, density=DENSITY)
    assert abs(rates.collision_frequency - nu) < 4 * err.collision_frequency
    assert abs(rates.E_tr - e_tr) < 4 * err.E_tr
    assert abs(rates.E_rot - e_rot) < 4 * err.E_rot


def test_scaling_with_length_mass_and_temperature():
    # the frequency is n L^2 sqrt(T/m) times a function of T_b/T_a, T_rot/T_a and k, the
    # energy rates n L^2 T^(3/2)/sqrt(m) times another (the same sample: to round-off).
    # Doubling L at fixed n L^3 doubles n L^2 / ... : n L^2 = (n L^3)/L.
    kw = dict(restitution=0.7, k=3.0, samples=5000, seed=1)
    r1, _ = ta.raw_rates(1.0, 0.9, 0.5, density=0.3, **kw)
    # 4x the temperatures, L = 2 and 8x n L^3 (n L^2 4x), mass 4: sqrt(T/m) unchanged
    r2, _ = ta.raw_rates(4.0, 3.6, 2.0, density=2.4, length=2.0, mass=4.0, **kw)
    assert r2.collision_frequency == pytest.approx(4 * r1.collision_frequency, rel=1e-12)
    for name in ("E_tr", "E_b", "E_rot"):
        assert getattr(r2, name) == pytest.approx(4 * 8 / 2 * getattr(r1, name), rel=1e-12)


def test_elastic_collisions_conserve_energy_and_keep_equilibrium():
    rates, err = ta.raw_rates(1.0, 1.0, 1.0, restitution=1.0, density=DENSITY,
                              samples=SAMPLES, seed=5)
    # pair by pair: translation gains what rotation loses, to round-off
    assert abs(rates.E_tr + rates.E_rot) < 1e-12 * rates.collision_frequency
    # detailed balance: an elastic Maxwellian at one temperature does not drift
    assert abs(rates.E_b) < 4 * err.E_b
    assert abs(rates.E_tr) < 4 * err.E_tr


def test_inelastic_collisions_cool_the_spin_axis_fastest():
    # the reason for the closure: at an isotropic start the velocity along w^ loses
    # more than a third of the translational loss
    rates, err = ta.raw_rates(1.0, 1.0, 1.0, restitution=0.8, density=DENSITY,
                              samples=SAMPLES, seed=7)
    assert rates.E_b * 2 < rates.E_tr / 1.5 - 8 * err.E_b


def test_control_variate_agrees_with_plain_estimate():
    kw = dict(restitution=0.8, density=DENSITY, samples=SAMPLES, seed=11)
    plain, err = ta.raw_rates(1.0, 0.85, 0.7, **kw)
    cv = ta.rates(1.0, 0.85, 0.7, **kw)
    for name in ("collision_frequency", "E_tr", "E_rot"):
        assert abs(getattr(cv, name) - getattr(plain, name)) < 4 * getattr(err, name)
    assert cv.E_b == pytest.approx(plain.E_b, rel=1e-9)


def test_cooling_curve_reaches_haff_with_fixed_ratios():
    t = np.array([0.0, 1e3, 1e4, 1e5])
    c = ta.cooling_curve(t, restitution=0.8, density=DENSITY, T_rot0=0.0, samples=20_000)
    assert c.T_tr[0] == 1.0 and c.T_rot[0] == 0.0 and c.collisions_per_particle[0] == 0.0
    ratio = c.T_tr[1:] / c.T_rot[1:]
    assert ratio[1] == pytest.approx(ratio[2], rel=1e-4)
    assert (c.T_par / c.T_perp)[2] == pytest.approx((c.T_par / c.T_perp)[3], rel=1e-4)
    # Haff's law, T = T* / (1 + t/tau)^2: 1/sqrt(T) is linear in t
    y = 1 / np.sqrt(c.T_tr[1:])
    slope = (y[2] - y[1]) / (t[3] - t[2])
    assert y[0] + slope * (t[2] - t[1]) == pytest.approx(y[1], rel=1e-4)
    # the spin axis is colder, the axis direction hotter
    assert c.T_spin_axis[3] < c.T_tr[3] < c.T_par[3]
    # T_tr = (T_par + 2 T_perp)/3 by construction of the three directions
    assert np.allclose(c.T_tr, (c.T_par + 2 * c.T_perp) / 3, rtol=1e-13)


def test_collisions_follow_the_frequency():
    # early on (t << t0) the collisions per particle are omega(0) t
    t = np.array([1e-3])
    c = ta.cooling_curve(t, restitution=0.8, density=DENSITY, samples=20_000)
    nu = theory.collision_frequency(1.0, 1.0, density=DENSITY)
    assert c.collisions_per_particle[0] == pytest.approx(nu * 1e-3, rel=1e-3)


@pytest.mark.parametrize("kw, field", [
    (dict(restitution=1.2), "restitution"),
    (dict(restitution=0.8, density=-1.0), "density"),
    (dict(restitution=0.8, k=math.nan), "k"),
    (dict(restitution=0.8, samples=10), "samples"),
    (dict(restitution=0.8, T_tr0=0.0), "T_tr0"),
    (dict(restitution=0.8, T_rot0=-1.0), "T_rot0"),
    (dict(restitution=1.0), "restitution"),
])
def test_bad_input_names_the_field(kw, field):
    kw = {"density": DENSITY, **kw}
    with pytest.raises(ValueError, match=field):
        ta.cooling_curve([0.0, 1.0], **kw)

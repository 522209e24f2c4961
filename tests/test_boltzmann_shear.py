"""DSMC of the Boltzmann gas in uniform shear flow (``ase_needles.boltzmann_shear``,
``docs/shear.md``): the exact drift of the peculiar velocities without collisions, the
energy balance of the inelastic steady state, and the Chapman-Enskog viscosity of elastic
spheres at weak shear with a thermostat.

Statistical tolerances are 4 standard errors over 10 blocks of the time series (blocks of
tens of collision times, far longer than the stress correlation time of about one).
"""

import math

import numpy as np
import pytest

from ase_needles import sphere_gas
from ase_needles import theory_shear as ts
from ase_needles.boltzmann_shear import ShearedDSMC

BLOCKS = 10


def _blocks(x):
    b = np.asarray(x)[len(x) % BLOCKS:].reshape((BLOCKS, -1) + np.shape(x)[1:]).mean(1)
    return b.mean(0), b.std(0, ddof=1) / math.sqrt(BLOCKS)


def test_drift_without_collisions_is_exact():
    """At a number density so low that no pair meets in the run, ``V_x(t) = V_x(0) -
    a V_y(0) t`` and ``V_y``, ``V_z`` stay, to round-off, however the run is cut."""
    atoms = sphere_gas(50, 0.01, seed=2)
    v0 = atoms.get_velocities()
    gas = ShearedDSMC(atoms, shear_rate=0.7, restitution=0.5, number_density=1e-12,
                      contact_value=1.0, window=0.3, seed=1)
    for t in (0.1, 1.0, 2.5):
        gas.advance(t, max_candidates=3)
        while gas.time < t:
            gas.advance(t)
    assert gas.collisions == 0
    v = gas.peculiar_velocities()
    expect = v0.copy()
    expect[:, 0] -= 0.7 * v0[:, 1] * 2.5
    assert v == pytest.approx(expect, rel=1e-13, abs=1e-14)


def test_inherited_observables_see_the_present_velocities():
    """Stopped after a few candidates, mid-window, most velocities still refer to earlier
    times: ``observables`` (what the inherited ``run`` records) brings them forward."""
    gas = ShearedDSMC(sphere_gas(200, 0.01, seed=2), shear_rate=2.0, restitution=0.8,
                      contact_value=1.0, seed=5)
    gas.advance(50.0, max_candidates=40)
    assert 0 < gas.time < 50.0 and np.count_nonzero(gas.tref != gas.time) > 100
    stale = float(np.mean(gas.mass * np.sum(gas.vel**2, axis=1))) / 3
    T = gas.observables()["T_tr"]
    v = gas.peculiar_velocities()
    assert T == pytest.approx(float(np.mean(gas.mass * np.sum(v * v, axis=1))) / 3,
                              rel=1e-14)
    assert abs(T - stale) > 1e-6 * T


def test_inelastic_steady_state_keeps_the_energy_balance():
    """``e = 0.7``: after 100 collision times the gas is steady and viscous heating
    ``-a <P_xy>/n`` equals the energy dissipated per particle per unit time."""
    atoms = sphere_gas(1000, 0.01, seed=1)
    n = len(atoms) / atoms.get_volume()
    a = ts.usf_reduced_shear_rate(0.7) * ts.viscosity_collision_frequency(1.0,
                                                                         number_density=n)
    gas = ShearedDSMC(atoms, shear_rate=a, restitution=0.7, contact_value=1.0, seed=4)
    tau = 1 / (4 * n * math.sqrt(math.pi))  # mean time between collisions at T = 1
    out = gas.sample(np.linspace(100 * tau, 400 * tau, 1001))
    heating, d_heating = _blocks(-a * out["P_per_particle"][1:, 0, 1])
    dt = np.diff(out["time"])
    loss, d_loss = _blocks(np.diff(out["dissipated"]) / dt)
    # the energy per particle changes by 3/2 dT over the run: small against the terms
    drift = 1.5 * (out["T"][-1] - out["T"][0]) / (out["time"][-1] - out["time"][0])
    assert abs(heating - loss - drift) < 4 * math.hypot(d_heating, d_loss), (
        heating, loss, drift, d_heating, d_loss)
    assert d_heating < 0.02 * heating


def test_elastic_viscosity_at_weak_shear_is_chapman_enskog():
    """Elastic spheres at ``a* = a / nu_0 = 0.1``, rescaled to ``T = 1``: ``eta = -P_xy /
    a`` is the converged Chapman-Enskog ``1.016 eta_1`` times Grad's shear thinning
    ``1 / (1 + 2 a*^2 / 3)`` (0.7 %), within 4 standard errors (0.6 % each here) plus 1 %
    for the thinning beyond Grad's (measured at ``a* = 0.2``: 3.5 %, which scales as
    ``a*^2``, so 0.9 % here; docs/shear.md)."""
    atoms = sphere_gas(4000, 0.01, seed=1)
    n = len(atoms) / atoms.get_volume()
    a = 0.1 * ts.viscosity_collision_frequency(1.0, number_density=n)
    gas = ShearedDSMC(atoms, shear_rate=a, restitution=1.0, contact_value=1.0,
                      temperature=1.0, seed=3)
    tau = 1 / (4 * n * math.sqrt(math.pi))
    out = gas.sample(np.linspace(20 * tau, 2020 * tau, 2001))
    eta, d_eta = _blocks(-out["P_per_particle"][:, 0, 1] * n / a)
    expect = ts.chapman_enskog_viscosity(1.0) / (1 + 2 * 0.1**2 / 3)
    assert abs(eta - expect) < 4 * d_eta + 0.01 * expect, (eta, d_eta, expect)
    # the test's power: a 4.5 % error in the rate or the drift would fail it; the 1.6 %
    # Sonine factor itself is resolved by the longer runs of examples/usf_dsmc.py
    assert d_eta < 0.009 * expect
    assert out["T"] == pytest.approx(1.0, abs=0.02)  # rescaled every quarter collision


def test_collisions_are_those_of_the_boltzmann_equation_of_its_own_velocities():
    """In the steady state at ``e = 0.5`` (far from Gaussian: ``zeta`` 9.6 % above the
    Maxwellian's) the DSMC's collision rate and energy loss per particle equal the
    Boltzmann integrals over its own velocities, ``n sigma^2 int dn Theta (g.n) (g.n)
    [1, m (1 - e^2)(g.n)^2 / 8]`` averaged over pairs of distinct particles of
    three snapshots per block (plain NumPy Monte Carlo, normals uniform): the check that
    the majorant windows and the lazy drift leave the collision sampling exact. The
    ratios DSMC / Monte Carlo per block are 1 within 4 standard errors over the blocks
    (each under 0.8 %), so a rate or loss off by 3 % fails."""
    atoms = sphere_gas(2000, 0.01, seed=6)
    N = len(atoms)
    n = N / atoms.get_volume()
    e = 0.5
    a = ts.usf_reduced_shear_rate(e) * ts.viscosity_collision_frequency(1.0,
                                                                       number_density=n)
    gas = ShearedDSMC(atoms, shear_rate=a, restitution=e, contact_value=1.0, seed=6)
    tau = 1 / (4 * n * math.sqrt(math.pi))
    gas.sample(np.array([100 * tau]))
    rng = np.random.default_rng(6)
    rate, loss = [], []
    for _ in range(BLOCKS):
        c0, d0, t0 = gas.collisions, gas.tally[2], gas.time
        mc = np.zeros(2)
        for _ in range(3):  # snapshots through the block: the temperature drifts in it
            gas.sample(np.array([gas.time + 5 * tau]))
            V = gas.peculiar_velocities()
            i, j = rng.integers(0, N, (2, 60_000))
            keep = i != j
            normal = rng.standard_normal((int(keep.sum()), 3))
            normal /= np.linalg.norm(normal, axis=1)[:, None]
            gn = np.abs(np.einsum("ij,ij->i", V[i[keep]] - V[j[keep]], normal))
            # 4 pi over the sphere, halved for the two orientations of one collision
            mc += n * 2 * math.pi * np.array([np.mean(gn),
                                              np.mean(gn**3) * (1 - e * e) / 8]) / 3
        dt = gas.time - t0
        rate.append(2 * (gas.collisions - c0) / N / dt / mc[0])
        loss.append((gas.tally[2] - d0) / N / dt / mc[1])
    for ratio in (rate, loss):
        r, dr = _blocks(ratio)
        assert abs(r - 1) < 4 * dr, (r, dr)
        assert dr < 0.008


def test_bad_input_names_the_field():
    atoms = sphere_gas(20, 0.01, seed=0)
    with pytest.raises(ValueError, match="shear_rate"):
        ShearedDSMC(atoms, shear_rate=math.nan, restitution=0.5)
    with pytest.raises(ValueError, match="temperature"):
        ShearedDSMC(atoms, shear_rate=1.0, restitution=1.0, temperature=-1.0)
    with pytest.raises(ValueError, match="spheres"):
        from ase_needles import needle_gas

        ShearedDSMC(needle_gas(20, 0.5, seed=0), shear_rate=1.0, restitution=0.5)

"""Inelastic spheres in uniform shear flow, event-driven under Lees-Edwards boundaries,
against the DSMC of the Boltzmann equation of the same state and Enskog's theory in the
Gaussian closure (``docs/shear.md``, "Event-driven uniform shear flow").

The runs are short (500 spheres, 300 collision times measured); the tolerances are 4
standard errors from 10 blocks of the runs themselves. The long runs and their table are
``examples/usf_event_driven.py``.
"""

import math

import numpy as np

from ase_needles import engine as eng
from ase_needles import laws, sphere_gas
from ase_needles import theory_shear as ts
from ase_needles.boltzmann_shear import ShearedDSMC
from ase_needles.engine.boundaries import lees_edwards
from ase_needles.models.spheres import MODEL
from ase_needles.theory import contact_value

BLOCKS = 5  # per run


def _blocks(x):
    x = np.asarray(x)
    return x[len(x) % BLOCKS:].reshape((BLOCKS, -1) + x.shape[1:]).mean(1)


def _advance_to(engine, t):
    # without max_events a call goes on until the clock is at t
    assert engine.advance(time=t) == eng.Status.REACHED_TIME


def _event_driven(n, phi, e, seed, a, equilibrate, duration):
    """Block means of the reduced shear rate ``a / (chi nu_0(T))``, the slab profile of
    ``v_x`` along the gradient (8 slabs, summed) and the slab counts."""
    atoms = sphere_gas(n, phi, seed=seed)
    box = np.diag(np.asarray(atoms.cell))
    density = n / float(np.prod(box))
    chi = contact_value(phi)
    v = atoms.get_velocities()
    v[:, 0] += a * (atoms.positions[:, 1] - 0.5 * box[1])
    engine = eng.EventEngine(MODEL, atoms.positions, v, np.ones(n), {"diameter": np.ones(n)},
                             box, law=laws.make_law(e, -1.0), collision_time=0.0,
                             graze=1e-6, boundary=lees_edwards(a, 0.0, box[0]))
    p = engine.particles
    tau = 1.0 / (4.0 * density * math.sqrt(math.pi))
    _advance_to(engine, equilibrate * tau)
    T, counts, vx = [], np.zeros(8), np.zeros(8)
    for k in range(1, 2 * duration + 1):
        _advance_to(engine, (equilibrate + 0.5 * k) * tau)
        y = p.pos[:, 1]
        c = p.vel[:, 0] - a * (y - 0.5 * box[1])
        T.append((np.sum(c * c) + np.sum(p.vel[:, 1:] ** 2)) / (3.0 * n))
        s = np.clip((y / box[1] * 8).astype(int), 0, 7)
        counts += np.bincount(s, minlength=8)
        vx += np.bincount(s, weights=p.vel[:, 0], minlength=8)
    T = _blocks(T)
    a_star = a / (chi * 3.2 * density * np.sqrt(math.pi * T))
    centres = (np.arange(8) + 0.5) / 8 * box[1] - 0.5 * box[1]
    return a_star, np.polyfit(centres, vx / counts, 1)[0] / a, counts / counts.mean()


def test_event_driven_shear_flow_against_dsmc_and_enskog():
    """``e = 0.7``, ``phi = 0.01``, no thermostat, sheared at the rate Grad's theory makes
    steady at ``T = 1``: the steady reduced shear rate ``a*_chi = a / (chi nu_0(T))`` of
    the event-driven runs over DSMC's (the Boltzmann equation, rate scaled by ``chi``)
    is the ratio Enskog's Gaussian closure predicts for the collisional transfer at this
    density (0.9903; ``usf_enskog_gaussian`` over ``usf_gaussian_closure``: the
    non-Gaussian part of both runs, 1.4 % here, cancels in the ratio to first order)
    within 4 standard errors from the blocks (measured 0.9823 +- 0.0061: 10 blocks of
    60 collision times of 500 spheres scatter by 1.4 %; the error itself must be under
    0.8 %), and the event-driven ``a*`` is above Grad's linear theory's by more than 2 %
    (measured 4.4 %, ``T`` 9 % below; the margin is 5 errors). The flow stays
    homogeneous: slab densities within 6 % of the mean (measured 1.2 %) and the
    profile's slope within 3 % of ``a`` (measured 0.9 and 0.2 %); a shear band or a
    cluster breaks both.

    What can fail it: a wrong velocity jump or offset at the sliding face (the runs then
    heat or cool away from the balance), collisions missed across it, the restitution
    applied in the wrong frame, a DSMC rate or drift error: anything that moves the
    ratio by more than the 2.4 % tolerance. It does not resolve the 1 % Enskog correction
    itself; the example's longer runs do (``docs/shear.md``)."""
    e, phi = 0.7, 0.01
    chi = contact_value(phi)
    atoms = sphere_gas(500, phi, seed=1)
    density = len(atoms) / atoms.get_volume()
    a = chi * ts.usf_reduced_shear_rate(e) * ts.viscosity_collision_frequency(
        1.0, number_density=density)
    runs = [_event_driven(500, phi, e, seed, a, 100, 300) for seed in (1, 2)]
    ed = np.concatenate([r[0] for r in runs])
    gas = ShearedDSMC(sphere_gas(2000, phi, seed=3), shear_rate=a, restitution=e,
                      contact_value=chi, seed=3,
                      number_density=density)
    tau = 1.0 / (4.0 * density * chi * math.sqrt(math.pi))
    out = gas.sample(np.linspace(100 * tau, 700 * tau, 1201)[1:])
    mc = a / (chi * 3.2 * density * np.sqrt(math.pi * _blocks(out["T"])))
    ratio = ed.mean() / mc.mean()
    err = ratio * math.hypot(ed.std(ddof=1) / math.sqrt(len(ed)) / ed.mean(),
                             mc.std(ddof=1) / math.sqrt(len(mc)) / mc.mean())
    expect = (ts.usf_enskog_gaussian(e, phi)["reduced_shear_rate_chi"]
              / ts.usf_gaussian_closure(e)["reduced_shear_rate"])
    assert abs(ratio - expect) < 4 * err, (ratio, err, expect, ed.mean(), mc.mean())
    assert err < 0.008
    assert ed.mean() > 1.02 * ts.usf_reduced_shear_rate(e)
    for _, slope, density_profile in runs:
        assert abs(slope - 1) < 0.03, slope
        assert np.max(np.abs(density_profile - 1)) < 0.06, density_profile

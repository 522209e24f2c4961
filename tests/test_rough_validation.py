"""Rough spheres and rough needles in the simulation against the Gaussian kinetic theory.

The checks (the issue's tolerances, kept as they are):

- rough spheres, ``e = 0.9``, ``beta = 0`` and ``0.5``, ``q = 0.4`` (uniform balls): the
  Haff-stage ``T_tr / T_rot`` within 3% of ``theory.sphere_asymptotic_ratio``;
- rough needles, ``e = 0.8``, ``k = 6``, ``beta = -0.5, 0, 0.5``: the Haff-stage
  ``T_tr / T_rot`` within 5% of ``theory.asymptotic_ratio(e, k, beta=beta)``, and the
  energy within 5% of ``theory.cooling_curve`` at every sample.

Ratios are ``T_tr / T_rot`` throughout, as in ``ase_needles.theory``. Every run starts at
``T_tr = T_rot = 1`` and is sampled by collisions per particle; its Haff-stage ratio is
the mean over the samples from ``*_STAGE`` collisions per particle on (where the theory's
own ratio is within 0.5% of its limit, checked), and the error bar is the standard error
of that mean over independent seeds. The gases are dilute and their boxes a few mean free
paths wide: rough spheres at ``phi = 0.05`` with ``N = 4000`` (16 mean free paths) grow
shear flows whose kinetic energy counts as ``T_tr`` and lifts the ratio by about 2% more,
at ``phi = 0.1`` by about 30%.

Not every tolerance holds (measured; ``docs/rough_validation.md`` has the table). Those
tests are marked ``xfail(strict=True)`` with the numbers, so that a better theory or a
changed engine shows up as an unexpected pass, and a test beside them measures the cause.

- Spheres at ``beta = 0``: the simulated ratio is 4.5% above the closed form (4.2-4.9%
  over the ensembles of the table, 0.3-0.5% standard error). Fast spheres spin fast:
  ``<v^2 w^2> / (<v^2> <w^2>) = 1.07``, a correlation the Maxwellian closure sets to 1.
  The Boltzmann collision rates evaluated on the simulation's own velocities and spins
  nearly balance at the simulated ratio; the same sample with the spins shuffled among
  the spheres, or a Gaussian at the same temperatures, does not
  (``test_sphere_gap_is_the_spin_velocity_correlation``).
- Needles: the ratio at ``beta = 0`` is 6-7% above the theory (``n L^3 = 0.1``; 8% at
  0.72), and for every ``beta`` the energy leaves ``cooling_curve`` within the first few
  collisions and runs 15-20% above it in the Haff stage. The gas dissipates 6-10% less
  than ``theory.dissipation_rate`` says a gas at its own temperatures does, so the closure
  is what is off. Recorded collision by collision, 17-19% of the collisions repeat a
  partner's previous collision (a rotating pair meets again before either meets a third
  needle, as often at ``n L^3 = 0.1`` as at 0.72); a repeat dissipates 40-50% of what a
  fresh collision does and moves energy from rotation into translation. Smooth needles
  repeat even more often, but collide 11% more often than the theory's frequency, which
  about makes up for it; rough ones collide no more often than that frequency, so the repeats
  take the place of fresh collisions (``test_needle_gap_is_the_repeated_collisions``).

Wall time on two shared cores: 116 s with the numba cache warm, 175 s with a cold one
(measured with ``NUMBA_CACHE_DIR`` pointed at an empty folder).

Run as a script for the larger ensembles of ``docs/rough_validation.md``::

    python tests/test_rough_validation.py spheres --n 8000 --seeds 10 --diagnose
    python tests/test_rough_validation.py needles --density 0.1 --seeds 12 --diagnose
"""

import argparse
import functools
import math
from dataclasses import dataclass

import numpy as np
import pytest

from ase_needles import EventDrivenDynamics, needle_gas, sphere_gas, theory
from ase_needles.analysis import temperatures
from ase_needles.testing import eventlog as el

SPHERE_E, SPHERE_Q, SPHERE_PHI = 0.9, 0.4, 0.01
SPHERE_N, SPHERE_SEEDS = 4000, tuple(range(1, 9))
#: samples at every collision per sphere; the theory's ratio is within 0.3% of its limit
#: from 35 on (beta = 0, the slowest), and the simulation's fluctuations of the ratio last
#: about ten collisions, so more seeds help more than a longer run
SPHERE_GRID = np.arange(1.0, 60.5, 1.0)
SPHERE_STAGE = 35.0

NEEDLE_E, NEEDLE_K, NEEDLE_DENSITY = 0.8, 6.0, 0.1
NEEDLE_N, NEEDLE_SEEDS = 4000, tuple(range(1, 9))
NEEDLE_GRID = np.concatenate([[0.1, 0.2, 0.5, 1.0, 2.0, 3.0, 4.0], np.arange(5.0, 30.25, 0.5)])
NEEDLE_STAGE = 10.0


@dataclass
class Ensemble:
    """Temperatures of independent runs sampled at common collision counts.

    Attributes
    ----------
    cpp : ndarray
        ``(samples,)`` collisions per particle at the samples.
    time, t_tr, t_rot : ndarray
        ``(seeds, samples)`` simulation time and temperatures.
    th_tr, th_rot : ndarray
        ``(seeds, samples)`` the theory's temperatures at each run's sample times.
    limit : float
        The theory's Haff-stage ``T_tr / T_rot``.
    snapshots : list
        Per snapshot the arrays ``(v, w)``, velocities and spins in units of
        ``sqrt(T_tr)`` (masses are 1).
    """

    cpp: np.ndarray
    time: np.ndarray
    t_tr: np.ndarray
    t_rot: np.ndarray
    th_tr: np.ndarray
    th_rot: np.ndarray
    limit: float
    snapshots: list

    def stage_ratio(self, start):
        """Mean and standard error over seeds of each run's mean ``T_tr / T_rot`` over
        the samples at ``start`` collisions per particle and later."""
        stage = self.cpp >= start
        per_seed = (self.t_tr[:, stage] / self.t_rot[:, stage]).mean(axis=1)
        return per_seed.mean(), per_seed.std(ddof=1) / math.sqrt(len(per_seed))

    def theory_ratio_at(self, start):
        """The theory's ``T_tr / T_rot`` at the first stage sample, every run."""
        j = int(np.argmax(self.cpp >= start))
        return self.th_tr[:, j] / self.th_rot[:, j]


def _ensemble(make_atoms, restitution, beta, seeds, grid, theory_curve, limit, snapshots_from,
              snapshot_every):
    """Run every seed through ``grid`` (collisions per particle) and sample it; keep the
    state every ``snapshot_every`` collisions per particle from ``snapshots_from`` on."""
    shape = (len(seeds), len(grid))
    time, t_tr, t_rot = np.zeros(shape), np.zeros(shape), np.zeros(shape)
    snapshots = []
    for s, seed in enumerate(seeds):
        atoms = make_atoms(seed)
        dyn = EventDrivenDynamics(atoms, 1.0, restitution=restitution,
                                  tangential_restitution=beta, progress=False)
        for j, c in enumerate(grid):
            dyn.run_until(collisions_per_particle=c)
            time[s, j] = dyn.get_time()
            t_tr[s, j], t_rot[s, j] = temperatures(atoms)
            if snapshot_every and c >= snapshots_from and c % snapshot_every == 0:
                scale = math.sqrt(t_tr[s, j])
                snapshots.append((atoms.get_velocities() / scale,
                                  atoms.arrays["angular_velocity"] / scale))
    th_tr, th_rot = np.zeros(shape), np.zeros(shape)
    for s in range(len(seeds)):
        th_tr[s], th_rot[s] = theory_curve(time[s])
    return Ensemble(np.asarray(grid, dtype=float), time, t_tr, t_rot, th_tr, th_rot, limit,
                    snapshots)


@functools.lru_cache(maxsize=None)
def sphere_ensemble(beta, *, n=SPHERE_N, packing_fraction=SPHERE_PHI, seeds=SPHERE_SEEDS,
                    snapshot_every=10):
    """Rough spheres (``e = SPHERE_E``, ``I = m sigma^2 / 10``) from ``T_tr = T_rot = 1``
    through ``SPHERE_GRID``; cached, the tests share the runs."""

    def make(seed):
        return sphere_gas(n, packing_fraction, rot_temperature=1.0, seed=seed)

    def curve(t):
        return theory.sphere_cooling_curve(t, restitution=SPHERE_E, beta=beta,
                                           packing_fraction=packing_fraction,
                                           inertia_factor=SPHERE_Q, T_tr0=1.0, T_rot0=1.0)

    limit = theory.sphere_asymptotic_ratio(SPHERE_E, beta, SPHERE_Q)
    return _ensemble(make, SPHERE_E, beta, seeds, SPHERE_GRID, curve, limit, SPHERE_STAGE,
                     snapshot_every)


@functools.lru_cache(maxsize=None)
def needle_ensemble(beta, *, n=NEEDLE_N, density=NEEDLE_DENSITY, seeds=NEEDLE_SEEDS):
    """Rough needles (``e = NEEDLE_E``, ``k = NEEDLE_K``) from ``T_tr = T_rot = 1``
    through ``NEEDLE_GRID``; cached, the tests share the runs."""

    def make(seed):
        return needle_gas(n, density, k=NEEDLE_K, temperature=1.0, rot_temperature=1.0,
                          seed=seed)

    def curve(t):
        return theory.cooling_curve(t, restitution=NEEDLE_E, k=NEEDLE_K, density=density,
                                    beta=beta, T_tr0=1.0, T_rot0=1.0)

    limit = theory.asymptotic_ratio(NEEDLE_E, NEEDLE_K, beta=beta)
    return _ensemble(make, NEEDLE_E, beta, seeds, NEEDLE_GRID, curve, limit, NEEDLE_STAGE, 0)


def energy_deviation(ens, rot_weight=1.0):
    """``E_sim / E_theory - 1`` per sample: mean and standard error over seeds, each run
    against the theory at its own times. ``E = 3/2 T_tr + rot_weight T_rot`` per particle:
    1 for needles (two rotational degrees of freedom), 3/2 for spheres."""
    dev = ((1.5 * ens.t_tr + rot_weight * ens.t_rot)
           / (1.5 * ens.th_tr + rot_weight * ens.th_rot) - 1.0)
    return dev.mean(axis=0), dev.std(axis=0, ddof=1) / math.sqrt(len(dev))


# ---------------------------------------------------------------------------------------
# what causes the gaps


def sphere_rate_balance(v, w, beta, rng, pairs=8_000_000, restitution=SPHERE_E,
                        inertia=0.1, batch=2_000_000):
    """``(dE_tr/dt / T_tr) / (dE_rot/dt / T_rot)`` of the Boltzmann collision integral over
    a sample of sphere velocities ``v`` and spins ``w`` (unit mass and diameter), and its
    Monte Carlo standard error.

    Random pairs of the sample meet along a random normal at the rate ``|g . n|`` (molecular
    chaos, but the sample's own one-particle distribution); the rule is applied as in
    ``docs/collision_rules.md``. 1 means the sample's ratio is stationary. The pairs are
    independent draws, so the error of the ratio of the two means follows from their
    variances and covariance (first order in ``1 / pairs``).
    """
    mu, q = 2.0, 2.0 / (4.0 * inertia)
    sums = np.zeros(6)  # count, a, b, a^2, b^2, a b
    for start in range(0, pairs, batch):
        i, j = rng.integers(len(v), size=(2, min(batch, pairs - start)))
        normal = rng.normal(size=(len(i), 3))
        normal /= np.linalg.norm(normal, axis=1, keepdims=True)
        g = v[i] - v[j]
        gn = np.einsum("ni,ni->n", g, normal)
        # a random normal approaches for half the pairs (the rest are not collisions);
        # a particle does not meet itself
        keep = (gn < 0) & (i != j)
        i, j, normal, g, gn = i[keep], j[keep], normal[keep], g[keep], gn[keep]
        rel = g - 0.5 * np.cross(w[i] + w[j], normal)
        vn = np.einsum("ni,ni->n", rel, normal)
        vt = rel - vn[:, None] * normal
        impulse = (-(1.0 + restitution) * vn[:, None] * normal / mu
                   - (1.0 + beta) * vt / (mu + q))
        spin = -np.cross(normal, impulse) / (2.0 * inertia)
        d_tr = 0.5 * (np.sum((v[i] + impulse) ** 2 + (v[j] - impulse) ** 2, axis=1)
                      - np.sum(v[i] ** 2 + v[j] ** 2, axis=1))
        d_rot = 0.5 * inertia * (np.sum((w[i] + spin) ** 2 + (w[j] + spin) ** 2, axis=1)
                                 - np.sum(w[i] ** 2 + w[j] ** 2, axis=1))
        a, b = -gn * d_tr, -gn * d_rot
        sums += (len(a), a.sum(), b.sum(), a @ a, b @ b, a @ b)
    m = sums[0]
    a_mean, b_mean = sums[1] / m, sums[2] / m
    var_a = sums[3] / m - a_mean**2
    var_b = sums[4] / m - b_mean**2
    cov = sums[5] / m - a_mean * b_mean
    t_tr = np.mean(np.sum(v * v, axis=1)) / 3.0
    t_rot = inertia * np.mean(np.sum(w * w, axis=1)) / 3.0
    ratio = (a_mean / t_tr) / (b_mean / t_rot)
    rel_var = (var_a / a_mean**2 + var_b / b_mean**2 - 2.0 * cov / (a_mean * b_mean)) / m
    return ratio, ratio * math.sqrt(rel_var)


def needle_repeats(beta, *, n=2000, density=NEEDLE_DENSITY, seed=1, start=10.0,
                   collisions=4000):
    """Record needle collisions one by one in the Haff stage and split them into repeats
    (the partner of either needle's previous collision) and fresh ones.

    ``ase_needles.testing.eventlog.record`` drives the engine one collision at a time and
    keeps the two needles' states after each; a needle's state before a collision is the one
    after its previous collision (free flight keeps ``v`` and ``w``), so every collision's
    energy change is exact. The partners before the record come from the engine's
    bookkeeping (``last_partner``); the record, the bookkeeping and ``engine.particles`` all
    use the engine's order of the needles, so ``atoms`` is not consulted.

    Returns
    -------
    dict
        ``fraction`` of repeats; per kind (``repeat``, ``fresh``) the mean ``(dE_tr,
        dE_rot)`` of a collision in units of the current ``T_tr``; ``loss_ratio``, the
        energy lost over the record against ``theory.dissipation_rate`` at the simulated
        temperatures over the same time; ``count_ratio``, the number of collisions
        against ``theory.collision_frequency`` likewise.
    """
    atoms = needle_gas(n, density, k=NEEDLE_K, temperature=1.0, rot_temperature=1.0,
                       seed=seed)
    dyn = EventDrivenDynamics(atoms, 1.0, restitution=NEEDLE_E, tangential_restitution=beta,
                              progress=False)
    dyn.run_until(collisions_per_particle=start)
    engine = dyn.engine
    last = engine.book.last_partner.copy()
    p = engine.particles
    mass, inertia = float(p.mass[0]), float(p.inertia[0])
    vel, omega = p.vel.copy(), p.angular_velocity.copy()
    log = el.record(engine, collisions)
    e_tr = 0.5 * mass * np.sum(vel**2)
    e_rot = 0.5 * inertia * np.sum(omega**2)
    rows, lost, expected, count, previous = [], 0.0, 0.0, 0.0, 0.0
    for time, (i, j), state in zip(log.times, log.pairs, log.states, strict=True):
        t_tr, t_rot = 2.0 * e_tr / (3.0 * n), e_rot / n
        # the theory's loss and collision count over the free flight up to this collision,
        # at the current state
        expected -= n * (time - previous) * theory.dissipation_rate(
            t_tr, t_rot, restitution=NEEDLE_E, k=NEEDLE_K, density=density, beta=beta)
        count += 0.5 * n * (time - previous) * theory.collision_frequency(
            t_tr, t_rot, k=NEEDLE_K, density=density)
        previous = time
        # eventlog rows: position, velocity, axis, angular velocity
        v_new, w_new = state[:, 3:6], state[:, 9:12]
        d_tr = 0.5 * mass * (np.sum(v_new**2) - np.sum(vel[[i, j]] ** 2))
        d_rot = 0.5 * inertia * (np.sum(w_new**2) - np.sum(omega[[i, j]] ** 2))
        rows.append((d_tr / t_tr, d_rot / t_tr, last[i] == j or last[j] == i))
        vel[[i, j]], omega[[i, j]] = v_new, w_new
        last[i], last[j] = j, i
        e_tr, e_rot = e_tr + d_tr, e_rot + d_rot
        lost -= d_tr + d_rot
    rows = np.array(rows)
    repeat = rows[:, 2] > 0
    return {"fraction": repeat.mean(), "repeat": rows[repeat, :2].mean(axis=0),
            "fresh": rows[~repeat, :2].mean(axis=0), "loss_ratio": lost / expected,
            "count_ratio": len(rows) / count}


def needle_first_collisions(beta, *, t_rot0=0.0, n=4000, density=NEEDLE_DENSITY,
                            seeds=tuple(range(1, 21)), collisions=100):
    """Energy moved by the first collisions of needles that had not collided before.

    Such a pair is drawn from the initial Gaussian, uncorrelated state, weighted by its
    collision rate: exactly what the theory averages over. Only the first ``collisions``
    of each run are recorded, so that few needles have collided and the ones that have
    not are hardly biased towards the slow.

    Returns
    -------
    mean, sem : ndarray
        ``(dE_tr, dE_rot)`` per collision (units of ``T_tr(0) = 1``, unit masses) and
        standard errors.
    """
    rows = []
    for seed in seeds:
        atoms = needle_gas(n, density, k=NEEDLE_K, temperature=1.0, rot_temperature=t_rot0,
                           seed=seed)
        dyn = EventDrivenDynamics(atoms, 1.0, restitution=NEEDLE_E,
                                  tangential_restitution=beta, progress=False)
        inertia = float(dyn.engine.particles.inertia[0])
        log = el.record(dyn.engine, collisions)
        vel, omega = log.vel.copy(), log.omega.copy()
        seen = np.zeros(n, dtype=bool)
        for (i, j), state in zip(log.pairs, log.states, strict=True):
            v_new, w_new = state[:, 3:6], state[:, 9:12]
            if not (seen[i] or seen[j]):
                rows.append((0.5 * (np.sum(v_new**2) - np.sum(vel[[i, j]] ** 2)),
                             0.5 * inertia * (np.sum(w_new**2) - np.sum(omega[[i, j]] ** 2))))
            seen[[i, j]] = True
            vel[[i, j]], omega[[i, j]] = v_new, w_new
    rows = np.array(rows)
    return rows.mean(axis=0), rows.std(axis=0, ddof=1) / math.sqrt(len(rows))


# ---------------------------------------------------------------------------------------
# rough spheres

SPHERE_GAP = ("measured: simulation 4.5% above sphere_asymptotic_ratio (1.822 +- 0.008 "
              "against 1.743, this ensemble; 1.816 +- 0.006 with N = 8000, 10 seeds): the "
              "spin-velocity correlation the Maxwellian closure leaves out "
              "(test_sphere_gap_is_the_spin_velocity_correlation)")


@pytest.mark.slow
@pytest.mark.parametrize("beta", [0.0, 0.5])
def test_rough_sphere_stage_is_settled_and_resolved(beta):
    """The averaging window is in the Haff stage (by the theory's own curve) and the
    error bar is small against the tolerance, so the ratio test below decides."""
    ens = sphere_ensemble(beta)
    assert np.all(np.abs(ens.theory_ratio_at(SPHERE_STAGE) / ens.limit - 1.0) < 0.005)
    mean, sem = ens.stage_ratio(SPHERE_STAGE)
    assert sem / ens.limit < 0.005, (mean, sem)


@pytest.mark.slow
@pytest.mark.parametrize("beta", [
    pytest.param(0.0, marks=pytest.mark.xfail(strict=True, reason=SPHERE_GAP)),
    0.5,
])
def test_rough_sphere_ratio_within_3_percent(beta):
    ens = sphere_ensemble(beta)
    mean, sem = ens.stage_ratio(SPHERE_STAGE)
    assert abs(mean / ens.limit - 1.0) < 0.03, (mean, sem, ens.limit)


@pytest.mark.slow
def test_sphere_gap_is_the_spin_velocity_correlation():
    """At ``beta = 0`` fast spheres spin fast, and that alone moves the balance.

    On the simulation's own Haff-stage sample the Boltzmann rates (molecular chaos) nearly
    balance at the simulated ratio; with the spins shuffled among the spheres (same
    one-particle marginals, no correlation) or with Gaussians at the same temperatures
    they do not, by the amount the theory gives for the ratio the simulation sits at.
    """
    ens = sphere_ensemble(0.0)
    v = np.concatenate([s[0] for s in ens.snapshots])
    w = np.concatenate([s[1] for s in ens.snapshots])
    v2, w2 = np.sum(v * v, axis=1), np.sum(w * w, axis=1)
    assert np.mean(v2 * w2) / (v2.mean() * w2.mean()) - 1.0 > 0.04  # measured 0.07
    rng = np.random.default_rng(0)
    own, own_err = sphere_rate_balance(v, w, 0.0, rng)
    shuffled, shuffled_err = sphere_rate_balance(v, w[rng.permutation(len(w))], 0.0, rng)
    t_tr, t_rot = v2.mean() / 3.0, 0.1 * w2.mean() / 3.0
    # Gaussians scaled to the sample's temperatures exactly: the balance depends on
    # T_rot / T_tr, whose sampling scatter would otherwise add to the comparison
    gv = rng.normal(size=v.shape)
    gw = rng.normal(size=w.shape)
    gv *= math.sqrt(3.0 * t_tr / np.mean(np.sum(gv * gv, axis=1)))
    gw *= math.sqrt(3.0 * t_rot / 0.1 / np.mean(np.sum(gw * gw, axis=1)))
    gauss, gauss_err = sphere_rate_balance(gv, gw, 0.0, rng)
    d_tr, d_rot = theory.sphere_energy_rates(t_tr, t_rot, restitution=SPHERE_E, beta=0.0,
                                             packing_fraction=SPHERE_PHI)
    closed = (d_tr / t_tr) / (d_rot / t_rot)
    # measured: own 0.9974, shuffled 1.0395, Gaussian 1.0455 (each +- 0.0017, 8e6
    # pairs; the error checked against the scatter of independent estimates), closed form
    # 1.0436
    assert max(own_err, shuffled_err, gauss_err) < 0.003
    assert abs(gauss - closed) < 4.0 * gauss_err, (gauss, gauss_err, closed)
    assert abs(shuffled - closed) < 4.0 * shuffled_err, (shuffled, shuffled_err, closed)
    assert closed > 1.02
    assert abs(own - 1.0) < 0.5 * (closed - 1.0), (own, shuffled, gauss, closed)


# ---------------------------------------------------------------------------------------
# rough needles

NEEDLE_RATIO_GAP = ("measured: simulation 6.7% above asymptotic_ratio (0.964 +- 0.004 "
                    "against 0.904, this ensemble; 8.4% at n L^3 = 0.72): the collision "
                    "statistics of the Boltzmann closure "
                    "(test_needle_gap_is_the_repeated_collisions)")
NEEDLE_ENERGY_GAP = ("measured: energy 15-20% above cooling_curve by 30 collisions per needle "
                     "for beta = -0.5, 0, 0.5, past 5% by 2-5 collisions: the gas dissipates "
                     "6-10% less than the theory at its own temperatures "
                     "(test_needle_gap_is_the_repeated_collisions)")


@pytest.mark.slow
@pytest.mark.parametrize("beta", [-0.5, 0.0, 0.5])
def test_rough_needle_stage_is_settled_and_resolved(beta):
    """As for spheres: the window is in the theory's Haff stage, the error bar small."""
    ens = needle_ensemble(beta)
    assert np.all(np.abs(ens.theory_ratio_at(NEEDLE_STAGE) / ens.limit - 1.0) < 0.005)
    mean, sem = ens.stage_ratio(NEEDLE_STAGE)
    assert sem / ens.limit < 0.005, (mean, sem)


@pytest.mark.slow
@pytest.mark.parametrize("beta", [
    -0.5,
    pytest.param(0.0, marks=pytest.mark.xfail(strict=True, reason=NEEDLE_RATIO_GAP)),
    0.5,
])
def test_rough_needle_ratio_within_5_percent(beta):
    ens = needle_ensemble(beta)
    mean, sem = ens.stage_ratio(NEEDLE_STAGE)
    assert abs(mean / ens.limit - 1.0) < 0.05, (mean, sem, ens.limit)


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason=NEEDLE_ENERGY_GAP)
@pytest.mark.parametrize("beta", [-0.5, 0.0, 0.5])
def test_rough_needle_energy_within_5_percent_of_cooling_curve(beta):
    mean, sem = energy_deviation(needle_ensemble(beta))
    assert np.all(np.abs(mean) < 0.05), (mean, sem)


def _dsmc_stage_ratio(atoms, e, beta, times, window, seed):
    from ase_needles.boltzmann import dsmc

    r = dsmc(atoms, times, restitution=e, tangential_restitution=beta, seed=seed)
    inside = (r.collisions_per_particle >= window[0]) & (r.collisions_per_particle <= window[1])
    return float(np.mean(r.ratio[inside]))


@pytest.mark.slow
def test_dsmc_splits_the_gaps_into_closure_and_correlations():
    """The homogeneous Boltzmann gas (``ase_needles.boltzmann``: the same rules and rate,
    no correlations) at ``beta = 0`` shows which of the two xfailed ratio gaps above is
    the closure's and which the correlations':

    - rough spheres: DSMC is as far above ``sphere_asymptotic_ratio`` as the
      event-driven gas (measured 1.841 +- 0.019 here, 1.829 +- 0.008 with N = 4000,
      against 1.743; event-driven 1.822 +- 0.008). The gap is the Maxwellian closure's;
      a theory with the spin-velocity correlation could close it.
    - rough needles: DSMC stays within about 1% of ``asymptotic_ratio`` (0.914 +- 0.003
      here, 0.908 +- 0.003 with N = 4000, against 0.904), while the event-driven gas is
      6.7% above. The gap is correlations (repeated collisions), which no closure of the
      one-particle distribution has.

    The bounds: DSMC's sphere excess is over 3% (the event-driven gap is 4.5%), its needle
    deviation under a third of the event-driven 6.7%.
    """
    t_coll = 1.0 / theory.enskog_collision_frequency(1.0, packing_fraction=SPHERE_PHI)
    spheres = [_dsmc_stage_ratio(sphere_gas(2000, SPHERE_PHI, rot_temperature=1.0, seed=s),
                                 SPHERE_E, 0.0, np.geomspace(0.5, 3000, 120) * t_coll,
                                 (SPHERE_STAGE, SPHERE_GRID[-1]), s) for s in range(1, 5)]
    nu = theory.collision_frequency(1.0, 1.0, k=NEEDLE_K, density=NEEDLE_DENSITY)
    needles = [_dsmc_stage_ratio(needle_gas(2000, NEEDLE_DENSITY, k=NEEDLE_K,
                                            temperature=1.0, rot_temperature=1.0, seed=s),
                                 NEEDLE_E, 0.0, np.geomspace(0.05, 1e6, 200) / nu,
                                 (NEEDLE_STAGE, NEEDLE_GRID[-1]), s) for s in range(1, 5)]
    sphere_theory = theory.sphere_asymptotic_ratio(SPHERE_E, 0.0, SPHERE_Q)
    needle_theory = theory.asymptotic_ratio(NEEDLE_E, NEEDLE_K, beta=0.0)
    s_dev = np.mean(spheres) / sphere_theory - 1.0
    s_err = np.std(spheres, ddof=1) / 2.0 / sphere_theory
    n_dev = np.mean(needles) / needle_theory - 1.0
    assert s_dev > 0.03 and s_dev > 3 * s_err, (spheres, sphere_theory)
    assert abs(n_dev) < 0.067 / 3, (needles, needle_theory)


@pytest.mark.slow
def test_needle_gap_is_the_repeated_collisions():
    """At ``beta = 0`` the simulated gas dissipates less than the theory says a gas at the
    same temperatures does, and the collisions the closure has no room for are there.

    Recorded collision by collision in the Haff stage: about one collision in six repeats
    a partner's previous collision; a repeat dissipates well under half of what a fresh
    one does and feeds translation from rotation (the spin pushes the contact back into
    the partner). Over the record the gas loses about 9% less energy than
    ``theory.dissipation_rate`` at its own temperatures, so what is off is the closure's
    collision statistics, not the temperatures the simulation reached. (The collision
    count is 0.97 of ``theory.collision_frequency``'s; smooth needles, with as many
    repeats, collide 1.11 times as often, which makes up for most of their repeats' small
    losses.)
    """
    res = needle_repeats(0.0)
    assert 0.1 < res["fraction"] < 0.3, res  # measured 0.17
    loss_repeat, loss_fresh = -res["repeat"].sum(), -res["fresh"].sum()
    assert 0.0 < loss_repeat < 0.5 * loss_fresh, res  # measured 0.56 and 1.46 T_tr
    assert res["repeat"][0] > 0.0 > res["repeat"][1], res
    assert res["loss_ratio"] < 0.95, res  # measured 0.88-0.92 over four seeds


@pytest.mark.slow
@pytest.mark.parametrize("beta", [-0.5, 0.0, 0.5])
def test_first_needle_collisions_are_the_theorys(beta):
    """Where the closure holds, engine and theory agree: the first collisions of needles
    that had not collided before move, on average, the energies the theory's collision
    average gives at the initial state (2 ``energy_rates`` / ``collision_frequency``).
    The gaps above open only with the collisions that follow.

    The gas starts without rotation: with spin the rotational energy changes have tails
    heavy enough that 2000 collisions are short of a reliable error bar (seeds 1-20 at
    ``T_rot(0) = 1``, ``beta = 0``: 3.4 standard errors off; seeds 100-299: 1 and 0.8).
    """
    mean, sem = needle_first_collisions(beta, t_rot0=0.0)
    d_tr, d_rot = theory.energy_rates(1.0, 0.0, restitution=NEEDLE_E, k=NEEDLE_K,
                                      density=NEEDLE_DENSITY, beta=beta)
    frequency = theory.collision_frequency(1.0, 0.0, k=NEEDLE_K, density=NEEDLE_DENSITY)
    expected = 2.0 * np.array([d_tr, d_rot]) / frequency
    # 4 standard errors; measured within 1.5 of them (2% of the translational part)
    assert np.all(np.abs(mean - expected) < 4.0 * sem), (mean, sem, expected)


# ---------------------------------------------------------------------------------------
# the table of docs/rough_validation.md


def _row(gas, e, beta, n, density, seeds, stage, ens):
    mean, sem = ens.stage_ratio(stage)
    return (f"| {gas} | {e:g} | {beta:+g} | {n} | {density:g} | {len(seeds)} | "
            f"{stage:g}-{ens.cpp[-1]:g} | {mean:.4f} +- {sem:.4f} | {ens.limit:.4f} | "
            f"{mean / ens.limit - 1.0:+.2%} +- {sem / ens.limit:.2%} |")


def _print_energy(ens, rot_weight, at):
    mean, sem = energy_deviation(ens, rot_weight)
    print("    E_sim/E_theory - 1 at coll./particle " + ", ".join(
        f"{c:g}: {mean[j]:+.1%} +- {sem[j]:.1%}" for j, c in enumerate(ens.cpp) if c in at))


def main(argv=None):
    parser = argparse.ArgumentParser(description="Rows of docs/rough_validation.md.")
    parser.add_argument("gas", choices=["spheres", "needles"])
    parser.add_argument("--n", type=int, default=None)
    parser.add_argument("--density", type=float, default=None,
                        help="packing fraction (spheres) or n L^3 (needles)")
    parser.add_argument("--seeds", type=int, default=8)
    parser.add_argument("--betas", type=float, nargs="+", default=None)
    parser.add_argument("--diagnose", action="store_true",
                        help="also the measurements behind the gaps")
    args = parser.parse_args(argv)
    seeds = tuple(range(1, args.seeds + 1))
    print("| gas | e | beta | N | density | seeds | stage (coll./particle) | "
          "sim T_tr/T_rot +- s.e. | theory | rel. diff. +- s.e. |")
    if args.gas == "spheres":
        n, phi = args.n or SPHERE_N, args.density or SPHERE_PHI
        for beta in args.betas or (0.0, 0.5):
            ens = sphere_ensemble(beta, n=n, packing_fraction=phi, seeds=seeds)
            print(_row("spheres", SPHERE_E, beta, n, phi, seeds, SPHERE_STAGE, ens),
                  flush=True)
            _print_energy(ens, 1.5, (1.0, 2.0, 5.0, 10.0, 20.0, 40.0, 60.0))
            if args.diagnose:
                v = np.concatenate([s[0] for s in ens.snapshots])
                w = np.concatenate([s[1] for s in ens.snapshots])
                v2, w2 = np.sum(v * v, axis=1), np.sum(w * w, axis=1)
                rng = np.random.default_rng(0)
                print(f"    <v^2 w^2>/(<v^2><w^2>) - 1 = "
                      f"{np.mean(v2 * w2) / (v2.mean() * w2.mean()) - 1:.4f}, "
                      f"3<w^4>/(5<w^2>^2) - 1 = {0.6 * np.mean(w2**2) / w2.mean()**2 - 1:.4f}, "
                      f"balance on own sample {sphere_rate_balance(v, w, beta, rng)[0]:.4f}, "
                      f"spins shuffled "
                      f"{sphere_rate_balance(v, w[rng.permutation(len(w))], beta, rng)[0]:.4f}")
    else:
        n, density = args.n or NEEDLE_N, args.density or NEEDLE_DENSITY
        for beta in args.betas or (-0.5, 0.0, 0.5):
            ens = needle_ensemble(beta, n=n, density=density, seeds=seeds)
            print(_row("needles", NEEDLE_E, beta, n, density, seeds, NEEDLE_STAGE, ens),
                  flush=True)
            _print_energy(ens, 1.0, (0.1, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 30.0))
            if args.diagnose:
                res = needle_repeats(beta, density=density)
                print(f"    repeats {res['fraction']:.3f} of collisions; (dE_tr, dE_rot)/T_tr "
                      f"per repeat {np.round(res['repeat'], 3)}, per fresh "
                      f"{np.round(res['fresh'], 3)}; energy lost / theory's at the same "
                      f"temperatures {res['loss_ratio']:.3f}, collisions / theory's "
                      f"{res['count_ratio']:.3f}")


if __name__ == "__main__":
    main()

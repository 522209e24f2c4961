"""Direct simulation Monte Carlo of the homogeneous Boltzmann equation (needles, spheres).

The spatially homogeneous Boltzmann equation for the same particles and collision laws
as ``EventDrivenDynamics``: no positions, no correlations between collisions, no excluded
volume; only the collision rule and the rate at which pairs meet. Comparing it with the
two-temperature theory (``ase_needles.theory``) isolates the Gaussian closure's error;
comparing it with the event-driven runs isolates correlations and excluded volume.
Algorithm, the needle collision kernel and the time units: ``docs/boltzmann.md``.

- The collision rules are the engine's own compiled kernels, composed as the models'
  collision hooks compose them (``models.needle_kernels.contact_frame``,
  ``after_impulse``, ``rough_impulse``, ``apply_impulse``;
  ``models.sphere_kernels.contact_normal``, ``rough_contact``, ``rough_impulse``,
  ``apply_rough_impulse``; ``laws.normal_restitution``, ``tangential_restitution``),
  applied to a touching configuration built from the sampled contact (for needles
  ``r12 = -s1 u1 + s2 u2``, for spheres ``r12 = sigma12 n``).
- Time is simulation time: a pair ``(i, j)`` collides at the rate ``(n/(N-1)) K_ij`` with
  ``n = N/V`` the number density of the scene, so each particle collides at
  ``n <K>``, the ideal-gas frequency at that density (``theory.collision_frequency`` for
  needles; ``chi * 4 n sigma^2 sqrt(pi T/m)`` for spheres, ``chi`` the contact value).
- Pairs are drawn by Poisson thinning of a majorant rate (the majorant-frequency form
  of Bird's no-time-counter scheme): exponential waiting times at the rate
  ``N n K_max / 2``, a candidate pair and contact accepted with ``K/K_max``. That is
  the exact Markov jump process of the master equation (Kac), whose one-particle
  distribution obeys the Boltzmann equation as ``N -> inf``.
- Needles rotate freely between collisions (``u`` about ``w``, ``needle_kernels.
  rotate_axis``): the homogeneous equation keeps the streaming term in orientation, which
  is what turns the velocity along the axis into velocity across it.

The whole step loop is compiled (numba, ``cache=True``) and seeded by its own
xoshiro256** generator (``ase_needles.rng``), so a run is reproducible bit for bit from its seed.
"""

import math
from collections import namedtuple
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from . import driving as drv
from . import theory
from .driving import kick, pick, schedule
from .laws import is_rough, make_law, normal_restitution, tangential_restitution
from .models import needle_kernels as nk
from .models import sphere_kernels as sk
from .rng import pick_pair as _pick_pair
from .rng import seed_state
from .rng import uniform as _uniform
from .vec import JIT, axpy, dot, norm, row, scale, store, sub

__all__ = ["DSMC", "DSMCResult", "dsmc", "needle_collision_rate", "sphere_collision_rate"]

#: accepted collisions between two exact recomputations of the majorant's speed bounds
#: (as a multiple of N); in between the bounds only grow, so the majorant stays one
REBOUND_PER_PARTICLE = 1

# ---------------------------------------------------------------------------------------
# one collision: the engine's rules on a touching configuration


@njit(**JIT)
def needle_collision(v1, v2, u1, u2, w1, w2, m1, m2, in1, in2, s1, s2, law, rough):
    """Collide two needles touching at the contact parameters ``s1, s2``.

    The touching configuration is ``r12 = r1 - r2 = -s1 u1 + s2 u2`` (the points
    ``r1 + s1 u1`` and ``r2 + s2 u2`` coincide); ``contact_frame`` recovers ``s1, s2`` from
    it, and the rule is composed as in the needle model's collision hooks
    (``models.needles._collide_smooth`` / ``_collide_rough``).

    Returns
    -------
    tuple
        ``(v1', v2', w1', w2', loss, vn)``: the new velocities and angular velocities,
        the energy dissipated and the normal relative velocity ``V . n`` before.
    """
    r12 = axpy(s2, u2, scale(-s1, u1))
    n, s1, s2, rel, vn, eff = nk.contact_frame(r12, v1, v2, u1, u2, w1, w2, m1, m2, in1, in2)
    return _needle_rule(n, s1, s2, rel, vn, eff, v1, v2, u1, u2, w1, w2, m1, m2, in1, in2,
                        law, rough)


@njit(**JIT, inline="always")
def _needle_rule(n, s1, s2, rel, vn, eff, v1, v2, u1, u2, w1, w2, m1, m2, in1, in2, law,
                 rough):
    e = normal_restitution(law, vn)
    if rough:
        beta = tangential_restitution(law)
        impulse, loss = nk.rough_impulse(n, s1, s2, rel, vn, eff, u1, u2, m1, m2, in1, in2,
                                         e, beta)
        v1, v2, w1, w2 = nk.apply_impulse(impulse, s1, s2, v1, v2, u1, u2, w1, w2, m1, m2,
                                          in1, in2)
        return v1, v2, w1, w2, loss, vn
    a = -(1.0 + e) * vn / eff
    v1, v2, w1, w2 = nk.after_impulse(a, n, s1, s2, v1, v2, u1, u2, w1, w2, m1, m2, in1, in2)
    return v1, v2, w1, w2, 0.5 * (1.0 - e * e) * vn * vn / eff, vn


@njit(**JIT)
def sphere_collision(v1, v2, w1, w2, m1, m2, in1, in2, d1, d2, normal, law, rough):
    """Collide two spheres touching along the unit ``normal`` (from sphere 2 to 1).

    The touching configuration is ``r12 = (d1 + d2)/2 normal``; the rule is composed as in
    the sphere model's collision hooks (``models.spheres._collide_smooth`` /
    ``_collide_rough``). Returns ``(v1', v2', w1', w2', loss, vn)`` as
    ``needle_collision``.
    """
    r12 = scale(0.5 * (d1 + d2), normal)
    if rough:
        n, rel = sk.rough_contact(r12, v1, v2, w1, w2, d1, d2)
        vn = dot(rel, n)
        e = normal_restitution(law, vn)
        beta = tangential_restitution(law)
        j, vn, loss = sk.rough_impulse(n, rel, m1, m2, in1, in2, d1, d2, e, beta)
        v1, v2, w1, w2 = sk.apply_rough_impulse(j, n, v1, v2, w1, w2, m1, m2, in1, in2,
                                                d1, d2)
        return v1, v2, w1, w2, loss, vn
    n, vn, eff = sk.contact_normal(r12, v1, v2, m1, m2)
    e = normal_restitution(law, vn)
    a = -(1.0 + e) * vn / eff
    return (axpy(a / m1, n, v1), axpy(-a / m2, n, v2), w1, w2,
            0.5 * (1.0 - e * e) * vn * vn / eff, vn)


# ---------------------------------------------------------------------------------------
# the step loops


@njit(**JIT)
def _needle_bounds(vel, omega, length, bounds):
    vmax = 0.0
    rmax = 0.0
    lmax = 0.0
    for i in range(vel.shape[0]):
        vmax = max(vmax, norm(row(vel, i)))
        rmax = max(rmax, 0.5 * length[i] * norm(row(omega, i)))
        lmax = max(lmax, length[i])
    bounds[0] = vmax
    bounds[1] = rmax
    bounds[2] = lmax


@njit(**JIT)
def _bring_axes(axis, omega, tref, t):
    """Rotate every axis freely to time ``t``."""
    for i in range(axis.shape[0]):
        if tref[i] != t:
            store(axis, i, nk.rotate_axis(row(axis, i), row(omega, i), t - tref[i]))
            tref[i] = t


@njit(**JIT, inline="always")
def _next_candidate(rng, n, density, kmax, t, t_end, tally):
    """The next candidate pair of the majorant process (rate ``N n K_max / 2``): the new
    time and the pair, counted in ``tally[1]``; ``i = -1`` once ``t_end`` is passed or
    nothing moves."""
    rate = 0.5 * n * density * kmax
    if rate <= 0.0:
        return t_end, -1, -1
    t += -math.log(1.0 - _uniform(rng)) / rate
    if t >= t_end:
        return t_end, -1, -1
    tally[1] += 1.0
    i, j = _pick_pair(rng, n)
    return t, i, j


#: what a drive's kick reads and writes (``driving.kick``), by the DSMC's kind of particle
DrivenSpheres = namedtuple("DrivenSpheres", ["vel", "mass"])
DrivenSpinningSpheres = namedtuple("DrivenSpinningSpheres",
                                   ["vel", "mass", "angular_velocity", "inertia"])
DrivenNeedles = namedtuple("DrivenNeedles", ["vel", "mass", "angular_velocity", "inertia",
                                             "axis"])


@njit(**JIT, inline="always")
def _drive_kick(parts, driving, i, j, t, bounds):
    """Kick ``i`` (and ``j``) as the drive does (``driving.kick``), raise the speed bound
    ``bounds[0]`` to cover them and draw the drive's next event; the energy put in."""
    de = kick(parts, driving, i, j, 0.0)  # a homogeneous gas: no flow
    ds = driving.state[0]
    ds.events += 1
    ds.changed += 1 if j < 0 else 2
    ds.energy_in += de
    bounds[0] = max(bounds[0], norm(row(parts.vel, i)))
    if j >= 0:
        bounds[0] = max(bounds[0], norm(row(parts.vel, j)))
    schedule(driving, t)
    return de


@njit(**JIT)
def _drive_spheres(parts, driving, t, bounds):
    """The drive event at ``t`` of a sphere DSMC."""
    i, j = pick(driving, parts.vel.shape[0])
    return _drive_kick(parts, driving, i, j, t, bounds)


@njit(**JIT)
def _drive_needles(parts, driving, tref, length, t, bounds):
    """The drive event at ``t`` of a needle DSMC: the axes of the particles it picks are
    brought to ``t`` first (the angular kick is across the axis), and the spin bound
    ``bounds[1]`` (max ``L |w| / 2``) raised to cover them."""
    i, j = pick(driving, parts.vel.shape[0])
    for k in (i, j):
        if k >= 0:
            store(parts.axis, k, nk.rotate_axis(row(parts.axis, k),
                                                row(parts.angular_velocity, k), t - tref[k]))
            tref[k] = t
    de = _drive_kick(parts, driving, i, j, t, bounds)
    for k in (i, j):
        if k >= 0:
            bounds[1] = max(bounds[1], 0.5 * length[k] * norm(row(parts.angular_velocity, k)))
    return de


@njit(**JIT)
def _run_needles(vel, axis, omega, tref, mass, inertia, length, law, rough, rng, density,
                 t, t_end, max_candidates, bounds, tally, driving=None, parts=None):
    """Advance from ``t`` to ``t_end`` (or ``max_candidates`` candidates); the time reached.

    ``bounds`` = (max |v|, max L|w|/2, max L), upper bounds kept by the loop; ``tally`` =
    (collisions, candidates, energy dissipated, accepted since the last exact bound).
    Candidate pairs come at the rate ``N n K_max / 2``; a pair passes the first stage with
    ``B_ij / K_max`` (``B_ij = L_i L_j (|v_ij| + L_i |w_i|/2 + L_j |w_j|/2)``, from norms
    that free rotation leaves alone), and the contact ``(s1, s2)``, drawn uniformly on the
    rods, is accepted with ``K / B_ij``, ``K = L_i L_j |u_i x u_j| |V . n|``.
    """
    n = vel.shape[0]
    rebound = REBOUND_PER_PARTICLE * n
    for _ in range(max_candidates):
        lmax = bounds[2]
        kmax = lmax * lmax * 2.0 * (bounds[0] + bounds[1])
        t, i, j = _next_candidate(rng, n, density, kmax, t, t_end, tally)
        if driving is not None:
            if driving.state[0].next_time < t:
                # the drive comes first: the candidate is dropped (the majorant process
                # is memoryless) and drawn again from the kick, at the new bounds
                if i >= 0:
                    tally[1] -= 1.0
                t = driving.state[0].next_time
                _drive_needles(parts, driving, tref, length, t, bounds)
                continue
        if i < 0:
            return t_end
        v1 = row(vel, i)
        v2 = row(vel, j)
        w1 = row(omega, i)
        w2 = row(omega, j)
        li = length[i]
        lj = length[j]
        b = li * lj * (norm(sub(v1, v2)) + 0.5 * (li * norm(w1) + lj * norm(w2)))
        if _uniform(rng) * kmax >= b:
            continue
        u1 = nk.rotate_axis(row(axis, i), w1, t - tref[i])
        u2 = nk.rotate_axis(row(axis, j), w2, t - tref[j])
        store(axis, i, u1)
        store(axis, j, u2)
        tref[i] = t
        tref[j] = t
        m1, m2, in1, in2 = mass[i], mass[j], inertia[i], inertia[j]
        nrm, s1, s2, rel, vn, eff, kernel = _needle_contact(rng, v1, v2, u1, u2, w1, w2, li,
                                                            lj, m1, m2, in1, in2)
        if _uniform(rng) * b >= kernel:
            continue
        v1, v2, w1, w2, loss, _ = _needle_rule(nrm, s1, s2, rel, vn, eff, v1, v2, u1, u2,
                                               w1, w2, m1, m2, in1, in2, law, rough)
        store(vel, i, v1)
        store(vel, j, v2)
        store(omega, i, w1)
        store(omega, j, w2)
        tally[0] += 1.0
        tally[2] += loss
        tally[3] += 1.0
        if tally[3] >= rebound:
            _needle_bounds(vel, omega, length, bounds)
            tally[3] = 0.0
        else:
            bounds[0] = max(bounds[0], norm(v1), norm(v2))
            bounds[1] = max(bounds[1], 0.5 * li * norm(w1), 0.5 * lj * norm(w2))
    return t


@njit(**JIT, inline="always")
def _needle_contact(rng, v1, v2, u1, u2, w1, w2, li, lj, m1, m2, in1, in2):
    """A contact drawn uniformly on two rods (``s1`` on the first, ``s2`` on the second)
    and its frame (``needle_kernels.contact_frame``), with the collision kernel
    ``K = L_i L_j |u_i x u_j| |V . n|`` there."""
    s1 = (_uniform(rng) - 0.5) * li
    s2 = (_uniform(rng) - 0.5) * lj
    r12 = axpy(s2, u2, scale(-s1, u1))
    nrm, s1, s2, rel, vn, eff = nk.contact_frame(r12, v1, v2, u1, u2, w1, w2, m1, m2, in1,
                                                 in2)
    kernel = li * lj * norm(nk.line_normal(u1, u2)) * abs(vn)
    return nrm, s1, s2, rel, vn, eff, kernel


@njit(**JIT, inline="always")
def collide_spheres(vel, omega, mass, inertia, diameter, i, j, v1, v2, normal, c, law,
                    rough):
    """Apply the collision law to spheres ``i`` and ``j`` along the unit ``normal``
    (turned to point from ``j`` to ``i`` when ``c = g . normal > 0``), storing their new
    velocities (and spins if ``rough``); returns the new ``v1, v2`` and the energy lost."""
    if c > 0.0:
        normal = scale(-1.0, normal)
    v1, v2, w1, w2, loss, _ = sphere_collision(
        v1, v2, row(omega, i), row(omega, j), mass[i], mass[j], inertia[i], inertia[j],
        diameter[i], diameter[j], normal, law, rough)
    store(vel, i, v1)
    store(vel, j, v2)
    if rough:
        store(omega, i, w1)
        store(omega, j, w2)
    return v1, v2, loss


@njit(**JIT)
def _sphere_bounds(vel, diameter, bounds):
    vmax = 0.0
    dmax = 0.0
    for i in range(vel.shape[0]):
        vmax = max(vmax, norm(row(vel, i)))
        dmax = max(dmax, diameter[i])
    bounds[0] = vmax
    bounds[1] = dmax


@njit(**JIT)
def _run_spheres(vel, omega, mass, inertia, diameter, chi, law, rough, rng, density,
                 t, t_end, max_candidates, bounds, tally, driving=None, parts=None):
    """``_run_needles`` for spheres: ``K = 2 pi sigma_ij^2 chi |g . n|`` with ``n``
    uniform on the sphere (turned to point from ``j`` to ``i`` on the approaching side:
    ``(v_i - v_j) . n < 0``), which is ``pi sigma^2 chi |g|`` per pair on average.
    ``bounds`` = (max |v|, max diameter)."""
    n = vel.shape[0]
    rebound = REBOUND_PER_PARTICLE * n
    for _ in range(max_candidates):
        dmax = bounds[1]
        kmax = 2.0 * math.pi * dmax * dmax * chi * 2.0 * bounds[0]
        t, i, j = _next_candidate(rng, n, density, kmax, t, t_end, tally)
        if driving is not None:
            if driving.state[0].next_time < t:
                if i >= 0:
                    tally[1] -= 1.0  # dropped, as for needles
                t = driving.state[0].next_time
                _drive_spheres(parts, driving, t, bounds)
                continue
        if i < 0:
            return t_end
        v1 = row(vel, i)
        v2 = row(vel, j)
        d12 = 0.5 * (diameter[i] + diameter[j])
        g = sub(v1, v2)
        gn = norm(g)
        # first stage |g| sigma_ij^2 against 2 vmax dmax^2, then |cos| against 1
        if _uniform(rng) * 2.0 * bounds[0] * dmax * dmax >= gn * d12 * d12:
            continue
        z = 2.0 * _uniform(rng) - 1.0
        phi = 2.0 * math.pi * _uniform(rng)
        rxy = math.sqrt(max(0.0, 1.0 - z * z))
        normal = (rxy * math.cos(phi), rxy * math.sin(phi), z)
        c = dot(g, normal)
        if _uniform(rng) * gn >= abs(c):
            continue
        v1, v2, loss = collide_spheres(vel, omega, mass, inertia, diameter, i, j, v1, v2,
                                       normal, c, law, rough)
        tally[0] += 1.0
        tally[2] += loss
        tally[3] += 1.0
        if tally[3] >= rebound:
            _sphere_bounds(vel, diameter, bounds)
            tally[3] = 0.0
        else:
            bounds[0] = max(bounds[0], norm(v1), norm(v2))
    return t


@njit(**JIT)
def _needle_moments(vel, axis, omega, mass, inertia, length, law, rough, rng, samples,
                    sums):
    """Monte Carlo sums over random pairs and contacts of ``K``, ``K dE_tr``, ``K dE_rot``
    and their squares (``sums``, 6 entries), ``K`` the needle kernel."""
    n = vel.shape[0]
    for _ in range(samples):
        i, j = _pick_pair(rng, n)
        v1, v2 = row(vel, i), row(vel, j)
        w1, w2 = row(omega, i), row(omega, j)
        u1, u2 = row(axis, i), row(axis, j)
        li, lj = length[i], length[j]
        m1, m2, in1, in2 = mass[i], mass[j], inertia[i], inertia[j]
        nrm, s1, s2, rel, vn, eff, kernel = _needle_contact(rng, v1, v2, u1, u2, w1, w2, li,
                                                            lj, m1, m2, in1, in2)
        a1, a2, b1, b2, _, _ = _needle_rule(nrm, s1, s2, rel, vn, eff, v1, v2, u1, u2, w1,
                                            w2, m1, m2, in1, in2, law, rough)
        d_tr = 0.5 * (m1 * (dot(a1, a1) - dot(v1, v1)) + m2 * (dot(a2, a2) - dot(v2, v2)))
        d_rot = 0.5 * (in1 * (dot(b1, b1) - dot(w1, w1)) + in2 * (dot(b2, b2) - dot(w2, w2)))
        _accumulate(sums, kernel, d_tr, d_rot)


@njit(**JIT, inline="always")
def _accumulate(sums, kernel, d_tr, d_rot):
    sums[0] += kernel
    sums[1] += kernel * d_tr
    sums[2] += kernel * d_rot
    sums[3] += kernel * kernel
    sums[4] += (kernel * d_tr) ** 2
    sums[5] += (kernel * d_rot) ** 2


@njit(**JIT)
def _sphere_moments(vel, omega, mass, inertia, diameter, chi, law, rough, rng, samples,
                    sums):
    """``_needle_moments`` for spheres (``K = 2 pi sigma_ij^2 chi |g . n|``, ``n``
    uniform, turned to the approaching side)."""
    n = vel.shape[0]
    for _ in range(samples):
        i, j = _pick_pair(rng, n)
        v1, v2 = row(vel, i), row(vel, j)
        w1, w2 = row(omega, i), row(omega, j)
        d12 = 0.5 * (diameter[i] + diameter[j])
        z = 2.0 * _uniform(rng) - 1.0
        phi = 2.0 * math.pi * _uniform(rng)
        rxy = math.sqrt(max(0.0, 1.0 - z * z))
        normal = (rxy * math.cos(phi), rxy * math.sin(phi), z)
        c = dot(sub(v1, v2), normal)
        if c > 0.0:
            normal = scale(-1.0, normal)
        kernel = 2.0 * math.pi * d12 * d12 * chi * abs(c)
        m1, m2, in1, in2 = mass[i], mass[j], inertia[i], inertia[j]
        a1, a2, b1, b2, _, _ = sphere_collision(v1, v2, w1, w2, m1, m2, in1, in2, diameter[i],
                                                diameter[j], normal, law, rough)
        d_tr = 0.5 * (m1 * (dot(a1, a1) - dot(v1, v1)) + m2 * (dot(a2, a2) - dot(v2, v2)))
        d_rot = 0.0
        if rough:
            d_rot = 0.5 * (in1 * (dot(b1, b1) - dot(w1, w1))
                           + in2 * (dot(b2, b2) - dot(w2, w2)))
        _accumulate(sums, kernel, d_tr, d_rot)


# ---------------------------------------------------------------------------------------
# rates (plain NumPy, for tests and docs)


def needle_collision_rate(vel, axis, omega, length, density, samples, rng):
    """Monte Carlo estimate of the collisions per needle per unit time, ``n <K>``.

    ``K = L_i L_j |u_i x u_j| |V . n|`` averaged over random pairs of the given needles
    and uniform contact points ``s_i in [-L_i/2, L_i/2]`` (``docs/boltzmann.md``): the
    frequency the DSMC runs at, by direct averaging rather than by counting.

    Returns
    -------
    tuple of float
        ``(rate, standard error)``.
    """
    n = len(vel)
    i = rng.integers(0, n, samples)
    j = (i + rng.integers(1, n, samples)) % n
    s1 = (rng.random(samples) - 0.5) * length[i]
    s2 = (rng.random(samples) - 0.5) * length[j]
    u1, u2 = axis[i], axis[j]
    cr = np.cross(u1, u2)
    nn = np.linalg.norm(cr, axis=1)
    nhat = cr / nn[:, None]
    rel = (vel[i] + s1[:, None] * np.cross(omega[i], u1)
           - vel[j] - s2[:, None] * np.cross(omega[j], u2))
    k = length[i] * length[j] * nn * np.abs(np.sum(rel * nhat, axis=1))
    return density * float(k.mean()), density * float(k.std(ddof=1)) / math.sqrt(samples)


def sphere_collision_rate(T, *, number_density, diameter=1.0, mass=1.0, contact_value=1.0):
    """``chi * 4 n sigma^2 sqrt(pi T/m)``: collisions per sphere per unit time of the
    Boltzmann (``chi = 1``) or Enskog (``chi = theory.contact_value``) gas."""
    return (contact_value * 4.0 * number_density * diameter**2
            * math.sqrt(math.pi * T / mass))


# ---------------------------------------------------------------------------------------
# the public interface


def _sonine_a2(x2, dimension):
    """``a2`` of ``statistics.sonine_coefficient`` (its definition, ``docs/statistics.md``),
    without the error; ``nan`` for a gas at rest."""
    from .statistics import sonine_coefficient

    return sonine_coefficient(x2, dimension)[0]


@dataclass
class DSMCResult:
    """Time series of a DSMC run (one entry per requested time).

    Attributes
    ----------
    time : ndarray
        Simulation time (the units of ``EventDrivenDynamics.get_time()``).
    T_tr, T_rot : ndarray
        ``m <v^2>/3``; ``I <w^2>/2`` (needles) or ``I <w^2>/3`` (spheres; 0 without spin).
    energy : ndarray
        Kinetic energy per particle.
    collisions_per_particle : ndarray
        ``2 collisions / N``, as ``EventDrivenDynamics.collisions_per_particle``.
    a2_tr, a2_rot : ndarray
        Sonine coefficients ``3/5 <c^4>/<c^2>^2 - 1`` of ``c = sqrt(m) v`` and of the
        angular velocity (``1/2 <c^4>/<c^2>^2 - 1`` for the needles' 2D ``sqrt(I) w``,
        ``3/5 ...`` for spheres; ``nan`` without spin).
    T_par, T_perp : ndarray
        Needles: ``m <(v . u)^2>`` and ``m <|v - (v . u) u|^2>/2``; ``nan`` for spheres.
    dissipated : ndarray
        Energy per particle dissipated so far, summed from the rule's losses.
    candidates : ndarray
        Candidate pairs drawn so far (for the acceptance rate).
    model : str
        ``"needles"`` or ``"spheres"``.
    n_particles : int
    number_density : float
        ``N/V`` the rates use.
    law : tuple
        The collision law (``laws.make_law``).
    seed : object
        The seed given.
    contact_value : float
        ``chi`` of the sphere rate (1 for needles).
    """

    time: np.ndarray
    T_tr: np.ndarray
    T_rot: np.ndarray
    energy: np.ndarray
    collisions_per_particle: np.ndarray
    a2_tr: np.ndarray
    a2_rot: np.ndarray
    T_par: np.ndarray
    T_perp: np.ndarray
    dissipated: np.ndarray
    candidates: np.ndarray
    model: str
    n_particles: int
    number_density: float
    law: tuple
    seed: object = None
    contact_value: float = 1.0
    interrupted: bool = field(default=False)

    @property
    def ratio(self):
        """``T_tr / T_rot``."""
        with np.errstate(divide="ignore", invalid="ignore"):
            return self.T_tr / self.T_rot


_FIELDS = ("time", "T_tr", "T_rot", "energy", "collisions_per_particle", "a2_tr", "a2_rot",
           "T_par", "T_perp", "dissipated", "candidates")


class DSMC:
    """A homogeneous Boltzmann gas started from a scene, advanced by DSMC.

    Parameters
    ----------
    atoms : ase.Atoms
        A needle scene (``needle_gas``) or a sphere scene (``sphere_gas``, with
        ``rot_temperature`` for rough laws). Only velocities, axes, angular velocities,
        masses, inertias, lengths or diameters are used, and the number density ``N/V``
        of its cell; positions are not (the gas is homogeneous). Not modified.
    restitution : float or laws.Viscoelastic
        Normal restitution, as in ``EventDrivenDynamics``.
    tangential_restitution : float
        ``beta`` in ``[-1, 1]`` (-1 smooth, the default).
    seed : int, optional
        Seed of the pair and contact draws.
    number_density : float, optional
        ``N/V`` to use instead of the cell's (particles per unit volume).
    contact_value : float, optional
        Spheres only: the factor ``chi`` on the Boltzmann rate. ``None`` (the default)
        takes Carnahan-Starling's ``theory.contact_value`` at the scene's packing
        fraction, so that time runs as in a dense event-driven run and in
        ``theory.sphere_cooling_curve``; 1 is the dilute Boltzmann gas.
    driving : ase_needles.driving.WhiteNoise or Andersen, optional
        The random driving of ``EventDrivenDynamics(..., driving=...)``, the same kicks
        (``driving.kick``) at Poisson times merged with the candidate process: at a kick
        the pending candidate is dropped and drawn again from the kick's time at the new
        speed bounds (the majorant process is memoryless, so this is exact). The default
        kick rate is per the mean free time of the scene's particle model at the start.
        ``driving_state`` holds its counters (``events``, ``energy_in``).

    Raises
    ------
    ValueError
        Naming the field, for a scene of neither kind, fewer than two particles, a rough
        law on spheres without spin, or parameters out of range.
    """

    def __init__(self, atoms, *, restitution, tangential_restitution=-1.0, seed=None,
                 number_density=None, contact_value=None, driving=None):
        from .models import detect

        self.law = make_law(restitution, tangential_restitution)
        self.rough = is_rough(self.law)
        model = detect(atoms)
        self.driving = drv.check_driving(driving, model)
        self.model = "needles" if model.kind == "needles" else "spheres"
        n = len(atoms)
        if n < 2:
            raise ValueError(f"atoms: a gas needs at least two particles, got {n}")
        if number_density is None:
            number_density = n / atoms.get_volume()
        number_density = float(number_density)
        if not 0.0 < number_density < math.inf:
            raise ValueError(f"number_density must be positive and finite, got "
                             f"{number_density!r}")
        self.number_density = number_density
        self.n = n
        self.seed = seed
        arr = atoms.arrays
        self.mass = np.ascontiguousarray(atoms.get_masses(), dtype=float)
        self.vel = np.ascontiguousarray(atoms.get_velocities(), dtype=float)
        spin = "angular_velocity" in arr
        if self.model == "needles":
            if contact_value is not None:
                raise ValueError("contact_value is for spheres: thin needles have no "
                                 "excluded volume")
            self.chi = 1.0
            self.axis = np.ascontiguousarray(arr["axis"], dtype=float).copy()
            self.length = np.ascontiguousarray(arr["length"], dtype=float).copy()
            self.size = self.length
        else:
            if self.rough and not spin:
                raise ValueError("tangential_restitution: rough collisions need spheres "
                                 "that spin (sphere_gas(..., rot_temperature=...))")
            self.size = np.ascontiguousarray(arr["diameter"], dtype=float).copy()
            if contact_value is None:
                phi = number_density * math.pi * float(np.mean(self.size**3)) / 6.0
                contact_value = theory.contact_value(phi)
            contact_value = float(contact_value)
            if not 0.0 < contact_value < math.inf:
                raise ValueError(f"contact_value must be positive and finite, got "
                                 f"{contact_value!r}")
            self.chi = contact_value
        if spin:
            self.omega = np.ascontiguousarray(arr["angular_velocity"], dtype=float).copy()
            self.inertia = np.ascontiguousarray(arr["inertia"], dtype=float).copy()
        else:
            self.omega = np.zeros((n, 3))
            self.inertia = np.ones(n)
        self.spin = spin
        self.tref = np.zeros(n)
        self.time = 0.0
        self.tally = np.zeros(4)
        self.bounds = np.zeros(3)
        self._rebound()
        self.rng = seed_state(seed)
        self._moment_calls = 0  # collision_moments without a seed of its own
        self._drive = None
        self._parts = None
        if type(self.driving) is not drv.NoDriving:
            arrays = {name: arr[name] for name in model.arrays}
            tau = model.mean_free_time(n / number_density, self.mass, self.vel, arrays)
            self._drive = drv.compile_driving(self.driving, self.mass, arr.get("inertia"),
                                              model.rotational_dof, tau)
            if self.model == "needles":
                self._parts = DrivenNeedles(self.vel, self.mass, self.omega, self.inertia,
                                            self.axis)
            elif spin:
                self._parts = DrivenSpinningSpheres(self.vel, self.mass, self.omega,
                                                    self.inertia)
            else:
                self._parts = DrivenSpheres(self.vel, self.mass)

    @property
    def driving_state(self):
        """The drive's counters (``driving.DRIVE_STATE``: ``events``, ``changed``,
        ``energy_in``, and ``next_time``, on the DSMC's clock), or ``None``."""
        return None if self._drive is None else self._drive.state[0]

    def _rebound(self):
        if self.model == "needles":
            _needle_bounds(self.vel, self.omega, self.length, self.bounds)
        else:
            _sphere_bounds(self.vel, self.size, self.bounds)

    @property
    def collisions(self):
        """Collisions so far."""
        return int(self.tally[0])

    @property
    def collisions_per_particle(self):
        """``2 collisions / N``."""
        return 2.0 * self.tally[0] / self.n

    def advance(self, time, max_candidates=None):
        """Advance to ``time`` (simulation time, not before the present), or by at most
        ``max_candidates`` candidate pairs; returns the time reached."""
        if not time >= self.time:
            raise ValueError(f"time must not be before the present {self.time!r}, got "
                             f"{time!r}")
        cap = int(max_candidates) if max_candidates is not None else 2**62
        if self.model == "needles":
            t = _run_needles(self.vel, self.axis, self.omega, self.tref, self.mass,
                             self.inertia, self.length, self.law, self.rough, self.rng,
                             self.number_density, self.time, float(time), cap, self.bounds,
                             self.tally, self._drive, self._parts)
        else:
            t = _run_spheres(self.vel, self.omega, self.mass, self.inertia, self.size,
                             self.chi, self.law, self.rough, self.rng, self.number_density,
                             self.time, float(time), cap, self.bounds, self.tally,
                             self._drive, self._parts)
        self.time = t
        return t

    def axes(self):
        """Needle axes at the present time (free rotation applied)."""
        _bring_axes(self.axis, self.omega, self.tref, self.time)
        return self.axis

    def observables(self):
        """The entries of ``DSMCResult`` at the present time, as a dict of floats."""
        m = self.mass
        v2 = np.sum(self.vel**2, axis=1)
        c2 = m * v2
        t_tr = float(np.mean(c2)) / 3.0
        out = {"time": self.time, "T_tr": t_tr,
               "collisions_per_particle": self.collisions_per_particle,
               "a2_tr": _sonine_a2(c2, 3), "dissipated": self.tally[2] / self.n,
               "candidates": self.tally[1]}
        r2 = self.inertia * np.sum(self.omega**2, axis=1)
        if self.model == "needles":
            u = self.axes()
            vpar = np.sum(self.vel * u, axis=1)
            t_par = float(np.mean(m * vpar**2))
            out["T_par"] = t_par
            out["T_perp"] = 0.5 * (3.0 * t_tr - t_par)
            out["T_rot"] = float(np.mean(r2)) / 2.0
            out["a2_rot"] = _sonine_a2(r2, 2)
            out["energy"] = 1.5 * t_tr + out["T_rot"]
        else:
            out["T_par"] = out["T_perp"] = math.nan
            out["T_rot"] = float(np.mean(r2)) / 3.0 if self.spin else 0.0
            out["a2_rot"] = _sonine_a2(r2, 3) if self.spin else math.nan
            out["energy"] = 1.5 * (t_tr + out["T_rot"])
        return out

    def collision_moments(self, samples, seed=None):
        """The collision integral's rates in the present state, by Monte Carlo.

        Averages over random pairs of the present particles and contacts drawn as the DSMC
        draws them (no majorant: every draw counts with its weight ``K``), so the state is
        not changed: the collision frequency and the energy rates the Boltzmann (Enskog)
        equation gives this very distribution. In a Gaussian state these are the
        two-temperature theory's rates exactly (``theory.collision_frequency``,
        ``energy_rates``, ``sphere_energy_rates``); in any other state (a late DSMC state,
        or velocities copied from an event-driven run) they say what the closure leaves out.

        Parameters
        ----------
        samples : int
            Pairs drawn; the standard errors fall as ``samples**-1/2``.
        seed : int, optional
            Seed of the draws. Default: derived from the run's generator as it is now
            and the number of such calls so far, so a seeded DSMC gives the same
            moments at every run of the same script, each call its own draws; the run's
            generator is read, not advanced (the run goes on as without the call).

        Returns
        -------
        dict
            ``frequency`` (collisions per particle per unit time), ``dE_tr``, ``dE_rot``
            (per particle per unit time, ``E_tr = 3/2 T_tr``; ``E_rot`` as in
            ``DSMCResult.energy``), and their standard errors ``*_err``.
        """
        samples = int(samples)
        if samples < 2:
            raise ValueError(f"samples must be at least 2, got {samples}")
        if seed is None:
            self._moment_calls += 1
            seed = [int(x) for x in self.rng] + [self._moment_calls]
        rng = seed_state(seed)
        sums = np.zeros(6)
        if self.model == "needles":
            _needle_moments(self.vel, self.axes(), self.omega, self.mass, self.inertia,
                            self.length, self.law, self.rough, rng, samples, sums)
        else:
            _sphere_moments(self.vel, self.omega, self.mass, self.inertia, self.size,
                            self.chi, self.law, self.rough, rng, samples, sums)
        out = {}
        # frequency n <K>; energy rates per particle (n/2) <K dE_pair>
        for name, k, factor in (("frequency", 0, 1.0), ("dE_tr", 1, 0.5), ("dE_rot", 2, 0.5)):
            mean = sums[k] / samples
            var = max(sums[k + 3] / samples - mean * mean, 0.0) * samples / (samples - 1)
            scale_ = factor * self.number_density
            out[name] = scale_ * mean
            out[name + "_err"] = scale_ * math.sqrt(var / samples)
        return out

    def run(self, times, *, progress=False):
        """Advance through the non-decreasing ``times`` and record the observables there.

        Ctrl-C stops cleanly: the result holds the times reached (``interrupted``).

        Parameters
        ----------
        times : array_like
            Simulation times, non-decreasing, none before the present.
        progress : bool
            Show a tqdm bar over the times.

        Returns
        -------
        DSMCResult
        """
        times = np.asarray(times, dtype=float)
        if times.ndim != 1 or times.size == 0 or not np.all(np.isfinite(times)):
            raise ValueError("times must be a non-empty 1-D array of finite times")
        if np.any(np.diff(times) < 0) or times[0] < self.time:
            raise ValueError(f"times must be non-decreasing and not before the present "
                             f"{self.time!r}")
        rows = []
        bar = None
        if progress:
            from tqdm.auto import tqdm

            bar = tqdm(total=len(times), desc=f"DSMC {self.model}", unit="sample")
        interrupted = False
        try:
            for t in times:
                # in slices, so Ctrl-C is seen between them
                while self.time < t:
                    self.advance(t, max_candidates=20 * self.n)
                rows.append(self.observables())
                if bar is not None:
                    bar.update(1)
                    bar.set_postfix(coll=f"{self.collisions_per_particle:.3g}/particle")
        except KeyboardInterrupt:
            interrupted = True
        finally:
            if bar is not None:
                bar.close()
        data = {f: np.array([r[f] for r in rows]) for f in _FIELDS}
        return DSMCResult(**data, model=self.model, n_particles=self.n,
                          number_density=self.number_density, law=self.law, seed=self.seed,
                          contact_value=self.chi, interrupted=interrupted)


def dsmc(atoms, times, *, restitution, tangential_restitution=-1.0, seed=None,
         number_density=None, contact_value=None, progress=False, driving=None):
    """Run DSMC of the homogeneous Boltzmann equation from ``atoms`` through ``times``.

    Parameters
    ----------
    atoms, restitution, tangential_restitution, seed, number_density, contact_value, driving
        As in ``DSMC``.
    times : array_like
        Non-decreasing simulation times at which to record (``0`` records the start).
    progress : bool
        Show a tqdm bar.

    Returns
    -------
    DSMCResult
        Temperatures, energy, collisions per particle, ``a2`` of translation and
        rotation, and for needles ``T_par`` and ``T_perp``, at ``times``.

    Examples
    --------
    >>> from ase_needles import needle_gas
    >>> from ase_needles.boltzmann import dsmc
    >>> gas = needle_gas(2000, 0.72, rot_temperature=0.0, seed=1)
    >>> res = dsmc(gas, [0.0, 20.0], restitution=0.8, seed=1)
    >>> res.energy[-1] < res.energy[0]
    True
    """
    gas = DSMC(atoms, restitution=restitution, tangential_restitution=tangential_restitution,
               seed=seed, number_density=number_density, contact_value=contact_value,
               driving=driving)
    return gas.run(times, progress=progress)

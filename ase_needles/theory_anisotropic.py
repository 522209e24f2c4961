"""Smooth needles beyond the two-temperature closure: the spin-axis temperature.

The two-temperature theory (``ase_needles.theory``, ``docs/theory.md``) assumes an
isotropic Gaussian velocity distribution. A smooth needle collision kicks each needle
along ``n``, perpendicular to its own axis, and turns its angular velocity ``w`` about
``u x n``; free flight then turns the axis about ``w``. So the three directions
``u``, ``w^ x u`` and ``w^ = w/|w|`` of a needle's own spin frame are not alike: free
rotation mixes the first two (it turns them into each other at the rate ``|w|``) but
never the velocity along ``w^``, which only collisions change. The simulations show it:
the velocity along the spin axis is 5-7% colder than the other two components
(``docs/theory_anisotropic.md``), and the collisions, which see only the velocity
perpendicular to the axis, cool more slowly than an isotropic Gaussian at the same
``T_tr`` would.

This module carries that as a third temperature. The closure (``docs/theory_anisotropic.md``):

- axes isotropic; ``w`` a Gaussian perpendicular to ``u`` at ``T_rot = I <w^2>/2``;
- given ``u`` and ``w``, the velocity a Gaussian with ``m <(v.u)^2> = m <(v.(w^ x u))^2>
  = T_a`` (free rotation keeps these two equal: fast mixing) and ``m <(v.w^)^2> = T_b``;
- no correlations between collision partners (Boltzmann's assumption).

So ``T_tr = (2 T_a + T_b)/3``, ``T_par = T_a`` (along the axis) and
``T_perp = (T_a + T_b)/2``. The collision integrals of this state have no closed form in
``T_b``; they are computed by Monte Carlo quadrature with a fixed sample of standard normal
numbers (common random numbers: the rates are then a smooth, deterministic function of the
temperatures, and the ODE integrator sees no noise), through the engine's own collision
rule (``models.needle_kernels.contact_frame`` and ``after_impulse``: one source of
truth). The rates of ``E_tr`` and ``E_rot`` use the isotropic closed form as a control
variate: what the sample estimates is only the change that the anisotropy makes, so their
sampling error scales with ``T_a - T_b``.
"""

import math
from typing import NamedTuple

import numpy as np
from numba import njit
from scipy.integrate import solve_ivp

from . import theory
from .models import needle_kernels as nk
from .vec import JIT, axpy, cross, dot, norm, scale

#: standard-normal sample size of the rates' Monte Carlo quadrature
SAMPLES = 400_000


def _draws(samples, seed):
    """The fixed random sample: ``(samples, 20)`` floats (two contact parameters in
    ``[-1/2, 1/2]``, then standard normals: two axes, and per needle its angular
    velocity and its velocity in its spin frame)."""
    if not (isinstance(samples, (int, np.integer)) and samples >= 1000):
        raise ValueError(f"samples must be an integer >= 1000, got {samples!r}")
    rng = np.random.default_rng(seed)
    out = np.empty((samples, 20))
    out[:, :2] = rng.uniform(-0.5, 0.5, (samples, 2))
    out[:, 2:] = rng.standard_normal((samples, 18))
    return out


@njit(**JIT)
def _axis(row, base):
    """A unit axis from three standard normals of the sample."""
    g = (row[base], row[base + 1], row[base + 2])
    return scale(1.0 / norm(g), g)


@njit(**JIT)
def _spin_frame(u, g):
    """The unit spin direction ``w^`` (the part of ``g`` perpendicular to ``u``) and
    ``w^ x u``; ``g`` is the angular velocity's standard-normal draw."""
    gp = axpy(-dot(g, u), u, g)
    wh = scale(1.0 / norm(gp), gp)
    return gp, wh, cross(wh, u)


@njit(**JIT)
def _needle(row, base, u, T_a, T_b, T_rot, mass, inertia):
    """Velocity, angular velocity and spin direction of one needle of the sample."""
    g = (row[base], row[base + 1], row[base + 2])
    gp, wh, b = _spin_frame(u, g)
    sw = math.sqrt(T_rot / inertia)
    w = scale(sw, gp)
    sa = math.sqrt(T_a / mass)
    sb = math.sqrt(T_b / mass)
    z1, z2, z3 = row[base + 3], row[base + 4], row[base + 5]
    v = (sa * (z1 * u[0] + z2 * b[0]) + sb * z3 * wh[0],
         sa * (z1 * u[1] + z2 * b[1]) + sb * z3 * wh[1],
         sa * (z1 * u[2] + z2 * b[2]) + sb * z3 * wh[2])
    return v, w, wh


@njit(**JIT)
def _spin_axis_energy(v, w, wh_before):
    """``(v . w^)^2`` after a collision (``w^`` of the new angular velocity; the old
    direction if the needle does not spin)."""
    r = norm(w)
    if r > 0.0:
        c = dot(v, w) / r
    else:
        c = dot(v, wh_before)
    return c * c


@njit(**JIT)
def _sums(draws, T_a, T_b, T_rot, restitution, length, mass, inertia):
    """Sample sums of ``W``, ``W dE_tr``, ``W dB`` and ``W dE_rot`` over the pairs, with
    ``W = |u1 x u2| |V . n|`` the collision rate's weight and ``B = m (v . w^)^2 / 2``."""
    s_w = 0.0
    s_tr = 0.0
    s_b = 0.0
    s_rot = 0.0
    for k in range(draws.shape[0]):
        row = draws[k]
        u1 = _axis(row, 2)
        u2 = _axis(row, 5)
        v1, w1, h1 = _needle(row, 8, u1, T_a, T_b, T_rot, mass, inertia)
        v2, w2, h2 = _needle(row, 14, u2, T_a, T_b, T_rot, mass, inertia)
        s1 = row[0] * length
        s2 = row[1] * length
        # touching at s1 on needle 1 and s2 on needle 2: r1 + s1 u1 = r2 + s2 u2
        r12 = (s2 * u2[0] - s1 * u1[0], s2 * u2[1] - s1 * u1[1], s2 * u2[2] - s1 * u1[2])
        cr = norm(cross(u1, u2))
        n, c1, c2, _, vn, eff = nk.contact_frame(r12, v1, v2, u1, u2, w1, w2, mass, mass,
                                                 inertia, inertia)
        a = -(1.0 + restitution) * vn / eff
        v1n, v2n, w1n, w2n = nk.after_impulse(a, n, c1, c2, v1, v2, u1, u2, w1, w2, mass,
                                              mass, inertia, inertia)
        weight = cr * abs(vn)
        d_tr = 0.5 * mass * (dot(v1n, v1n) + dot(v2n, v2n) - dot(v1, v1) - dot(v2, v2))
        d_rot = 0.5 * inertia * (dot(w1n, w1n) + dot(w2n, w2n) - dot(w1, w1) - dot(w2, w2))
        b_old = dot(v1, h1) ** 2 + dot(v2, h2) ** 2
        b_new = _spin_axis_energy(v1n, w1n, h1) + _spin_axis_energy(v2n, w2n, h2)
        s_w += weight
        s_tr += weight * d_tr
        s_b += weight * 0.5 * mass * (b_new - b_old)
        s_rot += weight * d_rot
    return s_w, s_tr, s_b, s_rot


class AnisotropicRates(NamedTuple):
    """Per needle and unit time: the collision frequency and the rates of ``E_tr``,
    ``E_b = T_b/2`` (the velocity along the spin axis) and ``E_rot = T_rot``."""

    collision_frequency: float
    E_tr: float
    E_b: float
    E_rot: float


def _check_state(T_a, T_b, T_rot):
    for name, value in (("T_a", T_a), ("T_b", T_b), ("T_rot", T_rot)):
        if not (math.isfinite(value) and value >= 0.0):
            raise ValueError(f"{name} must be a finite non-negative temperature, "
                             f"got {value!r}")
    if not (T_a > 0.0 and T_b > 0.0):
        raise ValueError("T_a and T_b must be positive (no collisions without translation)")


def _check_params(restitution, k, density, length, mass):
    if not (0.0 <= restitution <= 1.0):
        raise ValueError(f"restitution must be in [0, 1], got {restitution!r}")
    for name, value in (("k", k), ("density", density), ("length", length), ("mass", mass)):
        if not (math.isfinite(value) and value > 0.0):
            raise ValueError(f"{name} must be positive and finite, got {value!r}")


def raw_rates(T_a, T_b, T_rot, *, restitution, k=6.0, density, length=1.0, mass=1.0,
              samples=SAMPLES, seed=0, draws=None):
    """The closure's rates by plain Monte Carlo quadrature (no control variate).

    Parameters
    ----------
    T_a : float
        ``m <(v.u)^2>`` = ``m <(v.(w^ x u))^2>``.
    T_b : float
        ``m <(v.w^)^2>``, along the spin axis.
    T_rot : float
        ``I <w^2>/2``.
    restitution, k, density, length, mass
        As in ``theory.energy_rates``.
    samples, seed : int
        Size and seed of the fixed standard-normal sample.

    Returns
    -------
    AnisotropicRates
        With the sampling error of each entry as the attribute-free second tuple:
        ``(rates, errors)``.
    """
    _check_state(T_a, T_b, T_rot)
    _check_params(restitution, k, density, length, mass)
    if draws is None:
        draws = _draws(samples, seed)
    inertia = mass * length**2 / (2.0 * k)
    parts = np.empty((draws.shape[0], 4))
    _per_sample(draws, T_a, T_b, T_rot, restitution, length, mass, inertia, parts)
    c = density / length  # n L^2
    factors = np.array([c, 0.5 * c, 0.5 * c, 0.5 * c])
    mean = parts.mean(axis=0) * factors
    err = parts.std(axis=0, ddof=1) / math.sqrt(len(draws)) * factors
    return AnisotropicRates(*mean), AnisotropicRates(*err)


@njit(**JIT)
def _per_sample(draws, T_a, T_b, T_rot, restitution, length, mass, inertia, out):
    for k in range(draws.shape[0]):
        out[k] = _sums(draws[k:k + 1], T_a, T_b, T_rot, restitution, length, mass,
                       inertia)


def rates(T_a, T_b, T_rot, *, restitution, k=6.0, density, length=1.0, mass=1.0,
          samples=SAMPLES, seed=0, draws=None):
    """The closure's rates, per needle: ``AnisotropicRates``.

    ``E_tr``, ``E_rot`` and the collision frequency are the isotropic closed form
    (``theory.energy_rates`` and ``collision_frequency`` at ``T_tr = (2 T_a + T_b)/3``)
    plus the Monte Carlo estimate of what the anisotropy changes (the same sample at
    ``T_a, T_b`` and at ``T_tr, T_tr``); ``E_b`` is the plain estimate.
    """
    _check_state(T_a, T_b, T_rot)
    _check_params(restitution, k, density, length, mass)
    if draws is None:
        draws = _draws(samples, seed)
    inertia = mass * length**2 / (2.0 * k)
    T_tr = (2.0 * T_a + T_b) / 3.0
    c = density / length
    n = draws.shape[0]
    w, tr, b, rot = _sums(draws, T_a, T_b, T_rot, restitution, length, mass, inertia)
    w0, tr0, _, rot0 = _sums(draws, T_tr, T_tr, T_rot, restitution, length, mass, inertia)
    kw = dict(k=k, density=density, length=length, mass=mass)
    e_tr, e_rot = theory.energy_rates(T_tr, T_rot, restitution=restitution, **kw)
    nu = theory.collision_frequency(T_tr, T_rot, **kw)
    return AnisotropicRates(nu + c * (w - w0) / n, e_tr + 0.5 * c * (tr - tr0) / n,
                            0.5 * c * b / n, e_rot + 0.5 * c * (rot - rot0) / n)


class AnisotropicCooling(NamedTuple):
    """The closure's cooling curve at the requested times (arrays)."""

    t: np.ndarray
    T_tr: np.ndarray
    T_rot: np.ndarray
    T_par: np.ndarray
    T_perp: np.ndarray
    T_spin_axis: np.ndarray
    collisions_per_particle: np.ndarray


def cooling_curve(t, *, restitution, k=6.0, density, length=1.0, mass=1.0, T_tr0=1.0,
                  T_rot0=None, samples=SAMPLES, seed=0, rtol=1e-7):
    """Homogeneous cooling of smooth needles with the spin-axis temperature.

    Integrated like ``theory.cooling_curve`` (Haff-scaled temperatures in
    ``s = ln(1 + t/t0)``), from an isotropic start ``T_a = T_b = T_tr0``.

    Parameters
    ----------
    t : array_like
        Non-negative simulation times.
    restitution, k, density, length, mass, T_tr0, T_rot0
        As in ``theory.cooling_curve`` (``T_rot0`` defaults to ``T_tr0``; 0 is allowed).
    samples, seed : int
        The Monte Carlo quadrature's fixed sample (its size sets the rates' sampling
        error, about ``1/sqrt(samples)`` of the anisotropy's effect; run two seeds to see
        it).
    rtol : float
        Relative tolerance of the integrator.

    Returns
    -------
    AnisotropicCooling
        ``T_tr``, ``T_rot``, ``T_par = T_a``, ``T_perp = (T_a + T_b)/2``,
        ``T_spin_axis = T_b`` and the collisions per particle ``Int omega dt`` (two per
        collision, as ``EventDrivenDynamics`` counts them) at ``t``.
    """
    if T_rot0 is None:
        T_rot0 = T_tr0
    t = np.asarray(t, dtype=float)
    if t.ndim > 1 or np.any(~np.isfinite(t)) or np.any(t < 0):
        raise ValueError("t must be finite and non-negative")
    if not (math.isfinite(T_tr0) and T_tr0 > 0):
        raise ValueError(f"T_tr0 must be positive, got {T_tr0!r}")
    if not (math.isfinite(T_rot0) and T_rot0 >= 0):
        raise ValueError(f"T_rot0 must be non-negative, got {T_rot0!r}")
    _check_params(restitution, k, density, length, mass)
    draws = _draws(samples, seed)
    kw = dict(restitution=restitution, k=k, density=density, length=length, mass=mass,
              draws=draws)
    if restitution >= 1.0:
        raise ValueError("restitution must be below 1 (elastic needles do not cool; "
                         "use theory.cooling_curve)")
    r0 = rates(T_tr0, T_tr0, T_rot0, **kw)
    t0 = 1.0 / (-0.5 * (r0.E_tr + r0.E_rot) / (1.5 * T_tr0 + T_rot0))

    def rhs(s, q):
        # q = (T_a, T_b, T_rot) (1 + t/t0)^2, then the collisions per particle; the rates
        # are homogeneous of degree 3/2 in the temperatures, the frequency of degree 1/2
        a, b, rot = max(q[0], 1e-300), max(q[1], 1e-300), max(q[2], 0.0)
        r = rates(a, b, rot, **kw)
        return [t0 * (r.E_tr - r.E_b) + 2.0 * q[0], t0 * 2.0 * r.E_b + 2.0 * q[1],
                t0 * r.E_rot + 2.0 * q[2], t0 * r.collision_frequency]

    s_eval = np.log1p(t / t0)
    order = np.sort(np.unique(s_eval))
    sol = solve_ivp(rhs, (0.0, float(order[-1]) if order.size else 0.0),
                    [T_tr0, T_tr0, T_rot0, 0.0], method="RK45", t_eval=order, rtol=rtol,
                    atol=rtol * 1e-3 * (T_tr0 + T_rot0))
    if not sol.success:
        raise RuntimeError(f"cooling_curve: integration failed: {sol.message}")
    idx = np.searchsorted(sol.t, s_eval)
    g2 = (1.0 + t / t0) ** 2
    a, b, rot, coll = (sol.y[i][idx] for i in range(4))
    a, b, rot = a / g2, b / g2, rot / g2
    return AnisotropicCooling(t, (2 * a + b) / 3, rot, a, 0.5 * (a + b), b, coll)


class AsymptoticState(NamedTuple):
    """Temperature ratios of the algebraic (Haff) stage of the closure."""

    T_tr_over_T_rot: float
    T_par_over_T_perp: float
    T_spin_axis_over_T_tr: float


def asymptotic_state(restitution, k=6.0, *, samples=SAMPLES, seed=0):
    """The ratios of the Haff stage: the fixed point at which ``T_a``, ``T_b`` and
    ``T_rot`` all fall at one relative rate (independent of the density).

    Parameters
    ----------
    restitution : float
        Normal restitution in ``[0, 1)``.
    k : float
        ``m L^2 / (2 I)``.
    samples, seed : int
        The quadrature's fixed sample (as in ``cooling_curve``).

    Returns
    -------
    AsymptoticState
    """
    from scipy.optimize import fsolve

    _check_params(restitution, k, 1.0, 1.0, 1.0)
    if restitution >= 1.0:
        raise ValueError("restitution must be below 1 (elastic needles do not cool)")
    draws = _draws(samples, seed)

    def mismatch(q):
        y, x = q  # T_b/T_a and T_rot/T_a
        r = rates(1.0, max(y, 1e-6), max(x, 1e-6), restitution=restitution, k=k,
                  density=1.0, draws=draws)
        g_a = r.E_tr - r.E_b
        return [2.0 * r.E_b / y - g_a, r.E_rot / x - g_a]

    c = theory.asymptotic_ratio(restitution, k)
    (y, x), info, ok, msg = fsolve(mismatch, [1.0, 1.0 / c], full_output=True, xtol=1e-10)
    if ok != 1:
        raise RuntimeError(f"asymptotic_state: no fixed point found ({msg})")
    T_tr = (2.0 + y) / 3.0
    return AsymptoticState(T_tr / x, 2.0 / (1.0 + y), y / T_tr)

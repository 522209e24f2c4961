"""Kinetic theory of homogeneous cooling: hard needles (two temperatures) and spheres.

Equations of ``physics.md`` section 3 (Huthmann, Aspelmeier & Zippelius, PRE 60, 654
(1999), eqs. 14-16, re-derived from the collision rule).

Units and time
--------------
Everything is in the simulation's reduced units: lengths as ``length`` (or ``diameter``),
masses as ``mass`` and temperatures as energies. Times are **simulation time**, the same
as ``EventDrivenDynamics.get_time()`` reports, so theory and simulation overlay without
conversion. Temperatures are per particle: ``T_tr = m <v^2>/3`` and, for needles,
``T_rot = I <w^2>/2`` (so ``E = 3/2 T_tr + T_rot`` per needle).

``density`` is the reduced number density ``n L^3`` of needles (as in ``needle_gas``);
spheres are described by their packing fraction.

Quadrature
----------
The needle integrals run over the unit square ``rho in [-1/2, 1/2]^2`` (``s_i = rho_i L``)
with smooth integrands of ``|rho|^2``; a tensor Gauss-Legendre rule of ``QUADRATURE_ORDER``
points per axis is exact to round-off.
"""

import math
from functools import lru_cache

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

QUADRATURE_ORDER = 48


@lru_cache(maxsize=8)
def square_rule(order=QUADRATURE_ORDER):
    """Nodes ``|rho|^2`` and weights of a Gauss-Legendre rule on ``[-1/2, 1/2]^2``."""
    x, w = np.polynomial.legendre.leggauss(order)
    x = 0.5 * x
    w = 0.5 * w
    rho2 = (x[:, None] ** 2 + x[None, :] ** 2).ravel()
    weights = (w[:, None] * w[None, :]).ravel()
    rho2.setflags(write=False)
    weights.setflags(write=False)
    return rho2, weights


def _integral(values, order):
    rho2, weights = square_rule(order)
    return float(np.dot(weights, values(rho2)))


def _prefactor(density, length, mass):
    """``C = (sqrt(pi)/2) n L^2 / sqrt(m)`` with ``n = density / L^3``."""
    return 0.5 * math.sqrt(math.pi) * density / length / math.sqrt(mass)


def collision_frequency(T_tr, T_rot, *, k=6.0, density, length=1.0, mass=1.0,
                        order=QUADRATURE_ORDER):
    """Collisions per needle per unit time in a homogeneous gas.

    ``omega = (sqrt(pi)/2) n L^2 sqrt(T_tr/m) Int d^2rho sqrt(1 + x k rho^2)``, with
    ``x = T_rot/T_tr``. Thin needles have no excluded-volume correlations, so this holds
    for elastic needles at every density. The mean free time is ``1/omega``.
    """
    x = T_rot / T_tr if T_tr > 0 else 0.0
    integral = _integral(lambda r2: np.sqrt(1.0 + x * k * r2), order)
    return _prefactor(density, length, mass) * math.sqrt(T_tr) * integral


def energy_rates(T_tr, T_rot, *, restitution, k=6.0, density, length=1.0, mass=1.0,
                 order=QUADRATURE_ORDER):
    """``(dE_tr/dt, dE_rot/dt)`` per needle (physics.md section 3).

    ``E_tr = 3/2 T_tr`` and ``E_rot = T_rot``. Their sum is the total dissipation
    ``-C T_tr^(3/2) (1 - e^2)/2 Int a^(3/2)/d``.
    """
    e = restitution
    if T_tr <= 0:
        return 0.0, 0.0
    x = T_rot / T_tr

    def parts(r2):
        a = 1.0 + x * k * r2
        d = 1.0 + k * r2
        sa = np.sqrt(a)
        return np.stack([sa / d - 0.5 * (1 + e) * a * sa / d**2,
                         x * k * r2 * sa / d - 0.5 * (1 + e) * k * r2 * a * sa / d**2])

    rho2, weights = square_rule(order)
    i_tr, i_rot = parts(rho2) @ weights
    c = -_prefactor(density, length, mass) * T_tr**1.5 * (1 + e)
    return c * i_tr, c * i_rot


def dissipation_rate(T_tr, T_rot, *, restitution, k=6.0, density, length=1.0, mass=1.0,
                     order=QUADRATURE_ORDER):
    """Total ``dE/dt`` per needle, ``-C T_tr^(3/2) (1 - e^2)/2 Int a^(3/2)/d``."""
    x = T_rot / T_tr if T_tr > 0 else 0.0
    integral = _integral(lambda r2: (1.0 + x * k * r2) ** 1.5 / (1.0 + k * r2), order)
    e = restitution
    return -_prefactor(density, length, mass) * T_tr**1.5 * 0.5 * (1 - e * e) * integral


def cooling_curve(t, *, restitution, k=6.0, density, length=1.0, mass=1.0, T_tr0=1.0,
                  T_rot0=None, rtol=1e-10):
    """Solve the two coupled cooling equations; ``(T_tr, T_rot)`` at the times ``t``.

    Accurate from ``t = 0`` to far beyond ``10**6`` mean free times: the equations are
    integrated (implicit Radau) for the Haff-scaled temperatures ``T (1 + t/t0)^2`` in the
    variable ``s = ln(1 + t/t0)``, where both stay of order one.

    Parameters
    ----------
    t : array_like
        Non-negative simulation times.
    restitution, k, density, length, mass
        As in ``needle_gas`` and ``EventDrivenDynamics``.
    T_tr0, T_rot0 : float
        Initial temperatures (``T_rot0`` defaults to ``T_tr0``; 0 is allowed).
    """
    if T_rot0 is None:
        T_rot0 = T_tr0
    t = np.asarray(t, dtype=float)
    if np.any(t < 0):
        raise ValueError("t must be non-negative")
    kw = dict(restitution=restitution, k=k, density=density, length=length, mass=mass)
    if restitution >= 1.0:
        # elastic: energy is conserved and only the exchange between T_tr and T_rot runs
        t0 = 1.0 / collision_frequency(T_tr0, T_rot0, k=k, density=density,
                                       length=length, mass=mass)
    else:
        rate = -dissipation_rate(T_tr0, T_rot0, **kw) / (1.5 * T_tr0 + T_rot0)
        t0 = 1.0 / (0.5 * rate)

    def rhs(s, q):
        # T = q / g^2 with g = 1 + t/t0 = e^s; the rates are homogeneous of degree 3/2
        # in the temperatures, so dq/ds = t0 dT/dt(q) + 2 q: autonomous in s
        d_tr, d_rot = energy_rates(max(q[0], 0.0), max(q[1], 0.0), **kw)
        return [t0 * (2.0 / 3.0) * d_tr + 2.0 * q[0], t0 * d_rot + 2.0 * q[1]]

    if restitution >= 1.0:
        # without cooling the plain variables are already of order one
        s_eval = t / t0

        def rhs_plain(s, q):
            d_tr, d_rot = energy_rates(max(q[0], 0.0), max(q[1], 0.0), **kw)
            return [t0 * (2.0 / 3.0) * d_tr, t0 * d_rot]

        sol = solve_ivp(rhs_plain, (0.0, float(s_eval.max(initial=0.0))), [T_tr0, T_rot0],
                        method="Radau", t_eval=np.sort(np.unique(s_eval)), rtol=rtol,
                        atol=rtol * (T_tr0 + T_rot0))
        return _at(sol, s_eval, 1.0)
    s_eval = np.log1p(t / t0)
    sol = solve_ivp(rhs, (0.0, float(s_eval.max(initial=0.0))), [T_tr0, T_rot0],
                    method="Radau", t_eval=np.sort(np.unique(s_eval)), rtol=rtol,
                    atol=rtol * (T_tr0 + T_rot0))
    return _at(sol, s_eval, (1.0 + t / t0) ** 2)


def _at(sol, s_eval, scale):
    if not sol.success:
        raise RuntimeError(f"cooling_curve: integration failed: {sol.message}")
    idx = np.searchsorted(sol.t, s_eval)
    idx = np.clip(idx, 0, len(sol.t) - 1)
    return sol.y[0][idx] / scale, sol.y[1][idx] / scale


def paper_gamma(*, density, length=1.0, mass=1.0):
    """The paper's rate constant ``gamma = 2 sqrt(pi) n L^2 / (3 sqrt(m))``.

    The paper's eqs. (14)-(15) use the dimensionless time ``tau = gamma sqrt(T_tr(0)) t``.
    The scan prints ``gamma`` garbled as ``(2NL2?m)/(3Vym)``. Read as
    ``2 N L^2 sqrt(pi) / (3 V sqrt(m))``, it is the only factor for which the left-hand
    side of eq. (14), ``2 (dT_tr/dtau) / (T_tr^(3/2) (1 + e))``, equals minus the integral
    ``Int d^2rho [a^(1/2)/d - (1+e)/2 a^(3/2)/d^2]`` of ``energy_rates`` exactly (with
    temperatures in units of ``T_tr(0)``): ``dT_tr/dt = (2/3) dE_tr/dt =
    -(gamma/2) (1+e) T_tr^(3/2) Int[...]``.
    """
    return 2.0 * math.sqrt(math.pi) * density / length / (3.0 * math.sqrt(mass))


def paper_time(t, *, density, length=1.0, mass=1.0, T_tr0=1.0):
    """Simulation time ``t`` in the paper's units, ``tau = gamma sqrt(T_tr(0)) t``."""
    gamma = paper_gamma(density=density, length=length, mass=mass)
    return gamma * math.sqrt(T_tr0) * np.asarray(t, dtype=float)


def asymptotic_ratio(restitution, k=6.0):
    """``T_tr/T_rot`` of the algebraic (Haff) stage, set by ``e`` and ``k`` alone.

    The root of ``(2/3) (dE_tr/dt)/T_tr = (dE_rot/dt)/T_rot``; 1 at ``e = 1`` and, for
    every ``e``, at ``k = equipartition_k()``.
    """
    if restitution >= 1.0:
        return 1.0

    def mismatch(log_x):
        x = math.exp(log_x)
        d_tr, d_rot = energy_rates(1.0, x, restitution=restitution, k=k, density=1.0)
        return (2.0 / 3.0) * d_tr - d_rot / x

    log_x = brentq(mismatch, math.log(1e-6), math.log(1e6), xtol=1e-15, rtol=1e-15)
    return 1.0 / math.exp(log_x)


def equipartition_k():
    """``k*`` where the asymptotic ratio is 1 for every ``e``: root of paper eq. (16).

    ``Int d^2rho (1 - 3/2 k rho^2) / sqrt(1 + k rho^2) = 0`` (``k* = 4.3607``).
    """
    def eq16(k):
        return _integral(lambda r2: (1.0 - 1.5 * k * r2) / np.sqrt(1.0 + k * r2),
                         QUADRATURE_ORDER)

    return brentq(eq16, 2.0, 20.0, xtol=1e-14, rtol=1e-15)


# ---------------------------------------------------------------------------------------
# hard spheres


def contact_value(packing_fraction):
    """Carnahan-Starling pair correlation at contact, ``(1 - phi/2)/(1 - phi)^3``."""
    phi = packing_fraction
    return (1.0 - 0.5 * phi) / (1.0 - phi) ** 3


def enskog_collision_frequency(T, *, packing_fraction, diameter=1.0, mass=1.0):
    """Collisions per sphere per unit time, ``4 n sigma^2 chi sqrt(pi T/m)``."""
    n = 6.0 * packing_fraction / (math.pi * diameter**3)
    return 4.0 * n * diameter**2 * contact_value(packing_fraction) * math.sqrt(
        math.pi * T / mass)


def haff_temperature(t, *, restitution, packing_fraction, diameter=1.0, mass=1.0, T0=1.0):
    """Haff's law for smooth spheres: ``T0 / (1 + t/t0)^2``, ``t0 = 6/((1-e^2) omega_E(T0))``."""
    omega = enskog_collision_frequency(T0, packing_fraction=packing_fraction,
                                       diameter=diameter, mass=mass)
    e = restitution
    t0 = 6.0 / ((1.0 - e * e) * omega)
    return T0 / (1.0 + np.asarray(t, dtype=float) / t0) ** 2


def haff_temperature_collisions(collisions_per_particle, *, restitution, T0=1.0):
    """Haff's law in collision count: ``T0 exp(-(1 - e^2) c / 3)``.

    ``c`` is the number of collisions per particle, ``2 Ncoll / N`` (each collision
    involves two spheres), as ``EventDrivenDynamics.collisions_per_particle``; in terms of
    the total count this is physics.md's ``T0 exp(-2 (1 - e^2) Ncoll / (3 N))``.
    """
    e = restitution
    return T0 * np.exp(-(1.0 - e * e) * np.asarray(collisions_per_particle) / 3.0)

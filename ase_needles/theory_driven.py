"""Kinetic theory of randomly driven granular gases: steady temperatures and ``a2``.

A gas driven by white noise (``ase_needles.driving.WhiteNoise``) with heating power
``P_tr`` (and ``P_rot``) per particle reaches the state in which the driving's heating
equals the collisional loss, ``P + dE/dt|coll = 0`` for translation and rotation
(``docs/driven.md``). The collisional rates are the two-temperature theory's
(``theory.energy_rates`` for needles, ``theory.sphere_energy_rates`` for spheres); both
are homogeneous of degree 3/2 in the temperatures, ``dE/dt = T_tr^(3/2) g(x)`` with
``x = T_rot/T_tr``, so the balance is one equation for ``x``,
``P_tr g_rot(x) = P_rot g_tr(x)``, and then ``T_tr^(3/2) = -(P_tr + P_rot)/(g_tr + g_rot)``.

For smooth spheres the first Sonine correction is van Noije & Ernst's (Granular Matter 1,
57 (1998)): ``a2 = 16 (1 - e)(1 - 2 e^2) / (241 - 177 e + 30 e^2 (1 - e))``
(``white_noise_a2``; re-derived, with the correction for kicks of finite size, in
``docs/driven.md``), and it raises the cooling rate by ``1 + 3 a2 / 16``.

Homogeneous gases only: under shear (``EventDrivenDynamics(..., shear_rate=...)``) the
viscous heating ``-a P_xy / n`` per particle adds to the driving's, and these balances do
not hold (``docs/driven.md``, "Under shear").
"""

import math

import numpy as np
from scipy.optimize import brentq

from . import theory

__all__ = ["steady_state", "needle_steady_state", "sphere_steady_state", "white_noise_a2",
           "cooling_a2", "sphere_cooling_rate"]


def white_noise_a2(restitution, kick_ratio=0.0):
    """First-Sonine ``a2`` of smooth inelastic hard spheres driven by white noise (3D).

    ``a2 = 16 (1 - e)(1 - 2 e^2 + 10 eps) / (241 - 177 e + 30 (1 - e)(e^2 - eps))`` with
    ``eps = kick_ratio / 2``; at ``eps = 0`` (kicks infinitely small and frequent) van
    Noije & Ernst's white-noise value. ``eps`` is the excess fourth moment of kicks of
    finite size: Gaussian kicks of variance ``s^2`` per component at ``lambda`` per
    particle give ``d<v^4>/dt = lambda (10 <v^2> s^2 + 15 s^4)``, of which the second
    term is what a Fokker-Planck (white) noise lacks (``docs/driven.md``).

    Parameters
    ----------
    restitution : float or array_like
        Normal restitution ``e``.
    kick_ratio : float
        ``zeta / lambda``: the collisional cooling rate of the temperature,
        ``zeta = -d ln T / dt|coll`` (``sphere_cooling_rate``), over the kicks per
        particle per unit time (``WhiteNoise.kick_rate``); 0 for white noise.
    """
    e = np.asarray(restitution, dtype=float)
    eps = 0.5 * float(kick_ratio)
    a2 = (16.0 * (1.0 - e) * (1.0 - 2.0 * e * e + 10.0 * eps)
          / (241.0 - 177.0 * e + 30.0 * (1.0 - e) * (e * e - eps)))
    return a2[()] if a2.ndim == 0 else a2


def cooling_a2(restitution):
    """First-Sonine ``a2`` of the homogeneous cooling state of smooth spheres (3D),
    ``16 (1 - e)(1 - 2 e^2) / (81 - 17 e + 30 e^2 (1 - e))`` (van Noije & Ernst 1998)."""
    e = np.asarray(restitution, dtype=float)
    a2 = 16.0 * (1.0 - e) * (1.0 - 2.0 * e * e) / (81.0 - 17.0 * e + 30.0 * e * e * (1.0 - e))
    return a2[()] if a2.ndim == 0 else a2


def sphere_cooling_rate(T, *, restitution, packing_fraction, diameter=1.0, mass=1.0, a2=0.0):
    """``zeta = -d ln T/dt`` of smooth spheres by collisions,
    ``(1 - e^2) omega_E(T) / 3 (1 + 3 a2 / 16)`` (``theory.enskog_collision_frequency``)."""
    omega = theory.enskog_collision_frequency(T, packing_fraction=packing_fraction,
                                              diameter=diameter, mass=mass)
    e = restitution
    return (1.0 - e * e) * omega / 3.0 * (1.0 + 3.0 * a2 / 16.0)


def _check_power(name, value):
    value = float(value)
    if not (math.isfinite(value) and value >= 0.0):
        raise ValueError(f"{name} must be a non-negative finite number, got {value!r}")
    return value


def steady_state(rates, heating_rate, rot_heating_rate=0.0, *, x_range=(1e-8, 1e8)):
    """The temperatures at which heating balances the collisional rates.

    Parameters
    ----------
    rates : callable
        ``rates(T_tr, T_rot) -> (dE_tr/dt, dE_rot/dt)`` per particle, homogeneous of
        degree 3/2 (the two-temperature theory's).
    heating_rate, rot_heating_rate : float
        The driving's heating power per particle, ``d(E_tr/N)/dt`` and ``d(E_rot/N)/dt``.
    x_range : tuple
        Where ``x = T_rot/T_tr`` is searched.

    Returns
    -------
    tuple of float
        ``(T_tr, T_rot)``.

    Raises
    ------
    ValueError
        For no heating, or no balance (no loss: elastic and smooth, for instance).
    """
    p_tr = _check_power("heating_rate", heating_rate)
    p_rot = _check_power("rot_heating_rate", rot_heating_rate)
    if p_tr + p_rot == 0.0:
        raise ValueError("heating_rate and rot_heating_rate are both 0: no steady state")

    def mismatch(log_x):
        g_tr, g_rot = rates(1.0, math.exp(log_x))
        return p_tr * g_rot - p_rot * g_tr

    grid = np.linspace(math.log(x_range[0]), math.log(x_range[1]), 161)
    values = [mismatch(g) for g in grid]
    for k in range(len(grid) - 1):
        if values[k] == 0.0 or values[k] * values[k + 1] < 0.0:
            log_x = grid[k] if values[k] == 0.0 else brentq(mismatch, grid[k], grid[k + 1],
                                                             xtol=1e-14, rtol=1e-14)
            break
    else:
        raise ValueError("no steady state: the collisional rates never balance the heating "
                         f"for T_rot/T_tr in {x_range}")
    x = math.exp(log_x)
    g_tr, g_rot = rates(1.0, x)
    loss = -(g_tr + g_rot)
    if not loss > 0.0:
        raise ValueError("no steady state: the collisions dissipate nothing (elastic)")
    t_tr = ((p_tr + p_rot) / loss) ** (2.0 / 3.0)
    return t_tr, x * t_tr


def needle_steady_state(heating_rate, rot_heating_rate=0.0, *, restitution, density,
                        k=6.0, length=1.0, mass=1.0, beta=-1.0):
    """Steady ``(T_tr, T_rot)`` of needles driven with ``heating_rate`` (``rot_heating_rate``)
    per needle: the balance with ``theory.energy_rates`` (``T_rot = I <w^2>/2``).

    Parameters
    ----------
    heating_rate, rot_heating_rate : float
        ``WhiteNoise``'s heating powers per needle.
    restitution, density, k, length, mass, beta
        As in ``theory.energy_rates`` (``density`` is ``n L^3``).
    """
    def rates(t_tr, t_rot):
        return theory.energy_rates(t_tr, t_rot, restitution=restitution, k=k, density=density,
                                   length=length, mass=mass, beta=beta)

    return steady_state(rates, heating_rate, rot_heating_rate)


def sphere_steady_state(heating_rate, rot_heating_rate=0.0, *, restitution, packing_fraction,
                        beta=-1.0, diameter=1.0, mass=1.0, inertia_factor=0.4, a2=0.0):
    """Steady ``(T_tr, T_rot)`` of spheres driven with ``heating_rate`` (``rot_heating_rate``)
    per sphere: the balance with ``theory.sphere_energy_rates`` (``T_rot = I <w^2>/3``).

    Smooth spheres (``beta = -1``) exchange no energy with their spin: then the balance
    is translational only, ``T = (P / ((1 - e^2)/2 omega_1 (1 + 3 a2/16)))^(2/3)`` with
    ``omega_E(T) = omega_1 sqrt(T)``, and ``T_rot`` is ``nan`` (not set by it).

    Parameters
    ----------
    heating_rate, rot_heating_rate : float
        ``WhiteNoise``'s heating powers per sphere.
    restitution, packing_fraction, beta, diameter, mass, inertia_factor
        As in ``theory.sphere_energy_rates``.
    a2 : float
        Smooth spheres: the Sonine coefficient of the state, whose first-order correction
        ``1 + 3 a2/16`` of the cooling rate is applied (``white_noise_a2``); 0 for the
        Gaussian closure.
    """
    if beta == -1.0:
        p = _check_power("heating_rate", heating_rate)
        if _check_power("rot_heating_rate", rot_heating_rate) > 0.0:
            raise ValueError("rot_heating_rate: smooth spheres never lose spin energy, so "
                             "angular driving has no steady state")
        if p == 0.0:
            raise ValueError("heating_rate is 0: no steady state")
        e = float(restitution)
        if e >= 1.0:
            raise ValueError("no steady state: elastic spheres dissipate nothing")
        omega1 = theory.enskog_collision_frequency(1.0, packing_fraction=packing_fraction,
                                                   diameter=diameter, mass=mass)
        loss = 0.5 * (1.0 - e * e) * omega1 * (1.0 + 3.0 * a2 / 16.0)
        return (p / loss) ** (2.0 / 3.0), math.nan

    def rates(t_tr, t_rot):
        return theory.sphere_energy_rates(t_tr, t_rot, restitution=restitution, beta=beta,
                                          packing_fraction=packing_fraction,
                                          diameter=diameter, mass=mass,
                                          inertia_factor=inertia_factor)

    return steady_state(rates, heating_rate, rot_heating_rate)

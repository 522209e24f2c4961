"""Compiled kernels for smooth inelastic hard spheres: contact time and collision rule."""

import math

import numpy as np
from numba import njit

from .vec import JIT, dot, norm, scale, sub


@njit(**JIT)
def contact_time(r, v, diameter, tau_start, tau_end):
    """Earliest contact of two spheres in ``[tau_start, tau_end)``, ``inf`` if none.

    ``r`` and ``v`` are the relative position (periodic image chosen) and velocity at
    ``tau = 0`` and ``diameter`` the contact distance. Only approaching pairs
    (``r . v < 0``) collide, so a pair that has just collided is never found again.
    """
    b = dot(r, v)
    if b >= 0.0:
        return np.inf
    vv = dot(v, v)
    c0 = dot(r, r) - diameter * diameter
    disc = b * b - vv * c0
    if disc < 0.0:
        return np.inf
    # the smaller root, in the form without cancellation; a round-off overlap collides now
    tau = max(c0 / (math.sqrt(disc) - b), 0.0)
    if tau < tau_start or tau >= tau_end:
        return np.inf
    return tau


@njit(**JIT)
def collision_impulse(r12, v1, v2, mass1, mass2, restitution):
    """Impulse ``a`` along the unit line of centres ``n`` (on sphere 1), ``n``, the normal
    relative velocity ``V . n`` and the effective inverse mass ``1/m1 + 1/m2``."""
    n = scale(1.0 / norm(r12), r12)
    vn = dot(sub(v1, v2), n)
    eff = 1.0 / mass1 + 1.0 / mass2
    return -(1.0 + restitution) * vn / eff, n, vn, eff

"""An independent solve of rough collisions, in plain NumPy, for the tests.

The route differs from the package's kernels on purpose: the contact parameters of two
needles come from a least-squares solve of ``r1 + s1 u1 = r2 + s2 u2``, the full 3x3
matrix ``M`` is assembled from the impulse's effect on the contact points (what each
particle's velocity and spin do under a unit impulse along each axis), and ``J`` comes
from ``numpy.linalg.solve(M, V' - V)`` with ``V' = -e (V . n) n - beta V_t``
(``docs/collision_rules.md``). Nothing here imports ``ase_needles``.
"""

import numpy as np


def _target(vrel, n, e, beta):
    vn = vrel @ n
    vt = vrel - vn * n
    return -e * vn * n - beta * vt


def needle_contact(r1, r2, u1, u2):
    """``(s1, s2)`` with ``r1 + s1 u1 = r2 + s2 u2`` (least squares: the lines meet)."""
    a = np.stack([u1, -u2], axis=1)
    s, *_ = np.linalg.lstsq(a, r2 - r1, rcond=None)
    return float(s[0]), float(s[1])


def _solve(c, arm1, arm2, n, e, beta):
    """Post-collision ``(v1, v2, w1, w2)`` for contact points at ``r_i + arm_i``."""

    def contact_velocity(v1, v2, w1, w2):
        return v1 + np.cross(w1, arm1) - v2 - np.cross(w2, arm2)

    def kick(j):
        # velocities and spins after the impulse j on particle 1 (-j on particle 2)
        return (c["v1"] + j / c["m1"], c["v2"] - j / c["m2"],
                c["w1"] + np.cross(arm1, j) / c["i1"], c["w2"] - np.cross(arm2, j) / c["i2"])

    v0 = contact_velocity(c["v1"], c["v2"], c["w1"], c["w2"])
    # column k of M: the change of V under a unit impulse along axis k
    m = np.stack([contact_velocity(*kick(np.eye(3)[k])) - v0 for k in range(3)], axis=1)
    j = np.linalg.solve(m, _target(v0, n, e, beta) - v0)
    return kick(j)


def needle_rough(c, e, beta, s=None, n=None):
    """Post-collision ``(v1, v2, w1, w2)`` of two touching needles.

    ``c``: dict of numpy vectors and numbers ``r1, r2, u1, u2, v1, v2, w1, w2, m1, m2,
    i1, i2``. ``s`` and ``n`` may be given when known exactly (a constructed contact).
    """
    s1, s2 = needle_contact(c["r1"], c["r2"], c["u1"], c["u2"]) if s is None else s
    if n is None:
        n = np.cross(c["u1"], c["u2"])
        n = n / np.linalg.norm(n)
    return _solve(c, s1 * c["u1"], s2 * c["u2"], n, e, beta)


def sphere_rough(c, e, beta):
    """Post-collision ``(v1, v2, w1, w2)`` of two touching spinning spheres (``c`` with
    ``r1, r2, v1, v2, w1, w2, m1, m2, i1, i2, d1, d2``)."""
    r12 = c["r1"] - c["r2"]
    n = r12 / np.linalg.norm(r12)
    # from each centre to the contact point
    return _solve(c, -0.5 * c["d1"] * n, 0.5 * c["d2"] * n, n, e, beta)


def energy(c, v1, v2, w1, w2):
    return 0.5 * (c["m1"] * v1 @ v1 + c["m2"] * v2 @ v2 + c["i1"] * w1 @ w1
                  + c["i2"] * w2 @ w2)


def angular_momentum(c, v1, v2, w1, w2):
    """Total angular momentum about the origin: orbital plus spin."""
    return (c["m1"] * np.cross(c["r1"], v1) + c["m2"] * np.cross(c["r2"], v2)
            + c["i1"] * w1 + c["i2"] * w2)

"""Helpers for the tests: hand-built two-body scenes and small vector utilities.

Nothing here calls the package's kernels; it only builds ``ase.Atoms`` carrying the arrays
of ``ase_needles.scene`` so that hand-worked geometries can be run through the full engine.
"""

import numpy as np
from ase import Atoms

#: where a scene's origin goes, relative to the box centre: binary fractions, so that
#: coordinates like 0.5 stay exact, and off the cell boundaries (cells have side L = 1 in
#: the scenes here, so their faces lie at integer coordinates)
OFFSET = np.array([-0.125, 0.125, 0.0625])


def tup(x):
    """A 3-tuple of Python floats, as the compiled kernels take it."""
    return tuple(float(c) for c in np.asarray(x, dtype=float).reshape(3))


def random_unit(rng):
    x = rng.normal(size=3)
    return x / np.linalg.norm(x)


def random_perpendicular(rng, u, scale):
    """A random vector of about ``scale`` perpendicular to the unit vector ``u``."""
    g = rng.normal(size=3) * scale
    return g - (g @ u) * u


def needle_pair(r1, r2, u1, u2, *, v1=(0, 0, 0), v2=(0, 0, 0), w1=(0, 0, 0),
                w2=(0, 0, 0), length=1.0, mass=1.0, inertia=1.0 / 12.0, box=4.0,
                centre=None):
    """Two needles as an ``Atoms`` scene in a cubic periodic box.

    ``r1, r2`` are given relative to ``centre`` (added here; by default the box centre
    plus ``OFFSET``).
    """
    centre = box / 2 + OFFSET if centre is None else np.asarray(centre, float)
    pos = np.array([r1, r2], float) + centre
    atoms = Atoms("X2", positions=pos, cell=[box] * 3, pbc=True)
    atoms.set_masses([mass, mass])
    atoms.set_velocities(np.array([v1, v2], float))
    atoms.set_array("axis", np.array([u1, u2], float))
    atoms.set_array("angular_velocity", np.array([w1, w2], float))
    atoms.set_array("length", np.array([length, length], float))
    atoms.set_array("inertia", np.array([inertia, inertia], float))
    return atoms


def sphere_pair(r1, r2, *, v1=(0, 0, 0), v2=(0, 0, 0), diameter=1.0, mass=(1.0, 1.0),
                box=4.0, centre=None):
    """Two spheres as an ``Atoms`` scene in a cubic periodic box (``centre`` as above)."""
    centre = box / 2 + OFFSET if centre is None else np.asarray(centre, float)
    pos = np.array([r1, r2], float) + centre
    atoms = Atoms("X2", positions=pos, cell=[box] * 3, pbc=True)
    atoms.set_masses(list(mass))
    atoms.set_velocities(np.array([v1, v2], float))
    atoms.set_array("diameter", np.array([diameter, diameter], float))
    return atoms


def closest_params(r12, u1, u2):
    """``s1, s2`` of the closest points of the lines (``docs/collision_rules.md``), in NumPy."""
    r12, u1, u2 = (np.asarray(x, float) for x in (r12, u1, u2))
    c = u1 @ u2
    a = r12 @ u1
    b = r12 @ u2
    return (c * b - a) / (1 - c * c), (b - c * a) / (1 - c * c)


def rodrigues(u, w, t):
    """Free rotation of the unit axis ``u`` (perpendicular to ``w``) for a time ``t``."""
    u = np.asarray(u, float)
    w = np.asarray(w, float)
    wn = np.linalg.norm(w)
    if wn == 0.0:
        return u.copy()
    k = w / wn
    return u * np.cos(wn * t) + np.cross(k, u) * np.sin(wn * t)


def apply_rule(c, e=None):
    """The needle kernels' collision rule on a contact ``c`` (a dict of numpy vectors and
    numbers: r1, r2, u1, u2, v1, v2, w1, w2, m1, m2, i1, i2 and optionally e): the
    kernel's ``(a, n, s1, s2, V.n, m_eff^-1)`` and the new ``(v1, v2, w1, w2)``."""
    from ase_needles.models import needle_kernels as nk

    e = c["e"] if e is None else e
    a, n, s1, s2, vn, eff = nk.collision_impulse(
        tup(c["r1"] - c["r2"]), tup(c["v1"]), tup(c["v2"]), tup(c["u1"]), tup(c["u2"]),
        tup(c["w1"]), tup(c["w2"]), c["m1"], c["m2"], c["i1"], c["i2"], e)
    out = nk.after_impulse(a, n, s1, s2, tup(c["v1"]), tup(c["v2"]), tup(c["u1"]),
                           tup(c["u2"]), tup(c["w1"]), tup(c["w2"]), c["m1"], c["m2"],
                           c["i1"], c["i2"])
    return (a, np.array(n), s1, s2, vn, eff), [np.array(x) for x in out]

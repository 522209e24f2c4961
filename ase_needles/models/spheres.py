"""The sphere models: hard spheres, smooth (``spheres``) or spinning (``spinning spheres``).

A sphere has a centre, a velocity, a ``diameter`` and a mass. Smooth collisions (the
impulse along the line of centres) never change a sphere's spin, so a smooth scene keeps
none: the ``spheres`` model carries no rotation state at all. Rough collisions need the
spin: a scene whose spheres carry ``angular_velocity`` (``(N, 3)``) and ``inertia``
(``(N,)``, about any axis through the centre) is of the ``spinning spheres`` model, and
``sphere_gas(..., rot_temperature=...)`` builds one (inertia of a uniform ball,
``m sigma^2 / 10``, by default). Orientations are not tracked: a sphere looks the same
turned. Collision rules in ``docs/collision_rules.md``, kernels in
``models.sphere_kernels``, theory in ``ase_needles.theory``.
"""

import math
from collections import namedtuple
from types import SimpleNamespace

import numpy as np
from numba import njit

from ..engine.boundaries import OPEN, THERMAL, flux_speed, gaussian
from ..engine.state import PairStatus, carve, minimum_image, relative
from ..laws import normal_restitution, tangential_restitution
from ..vec import JIT, axpy, dot, row, store, sub
from . import ParticleModel, common, register
from . import sphere_kernels as sk
from .sphere_packing import place

#: the engine's state of a smooth sphere scene (a 64-byte record per sphere: ``pos``,
#: ``tref``, ``vel`` and ``diameter`` in one cache line)
Spheres = namedtuple("Spheres", ["pos", "vel", "tref", "diameter", "mass"])
#: the engine's state of spinning spheres: the same first line, then the spin, the
#: inertia and the mass, which only a collision reads
SpinningSpheres = namedtuple(
    "SpinningSpheres", ["pos", "vel", "tref", "diameter", "mass", "angular_velocity",
                        "inertia"])
#: inertia of a uniform ball, as a fraction of m sigma^2
BALL_INERTIA = 0.1
#: the largest inertia of a ball of mass m and diameter sigma (a thin shell, 2/3 m R^2)
SHELL_INERTIA = 1.0 / 6.0
#: the smallest inertia accepted, as a fraction of m sigma^2 (found by tests/test_fuzz.py:
#: at 1e-40 a rough collision multiplied the energy by 1e42)
MIN_INERTIA = 1e-12

# ---------------------------------------------------------------------------------------
# compiled hooks (inlined by engine.hooks); the same for both models except the spin


def _move(p, i, t):
    dt = t - p.tref[i]
    if dt != 0.0:
        store(p.pos, i, axpy(dt, row(p.vel, i), row(p.pos, i)))
        p.tref[i] = t


def _pair_time(p, bk, i, j, shift, now, horizon):
    r, v, _ = relative(p, i, j, shift, now)
    tau = sk.contact_time(r, v, 0.5 * (p.diameter[i] + p.diameter[j]), 0.0, horizon - now)
    return now + tau, PairStatus.REJECTED


def _collide_smooth(p, bk, law, i, j, elastic):
    r12 = minimum_image(bk, sub(row(p.pos, i), row(p.pos, j)))
    n, vn, eff = sk.contact_normal(r12, row(p.vel, i), row(p.vel, j), p.mass[i], p.mass[j])
    e = 1.0 if elastic else normal_restitution(law, vn)
    a = -(1.0 + e) * vn / eff
    store(p.vel, i, axpy(a / p.mass[i], n, row(p.vel, i)))
    store(p.vel, j, axpy(-a / p.mass[j], n, row(p.vel, j)))
    return 0.5 * (1.0 - e * e) * vn * vn / eff, vn


def _collide_rough(p, bk, law, i, j, elastic):
    r12 = minimum_image(bk, sub(row(p.pos, i), row(p.pos, j)))
    v1, v2 = row(p.vel, i), row(p.vel, j)
    w1, w2 = row(p.angular_velocity, i), row(p.angular_velocity, j)
    d1, d2 = p.diameter[i], p.diameter[j]
    n, rel = sk.rough_contact(r12, v1, v2, w1, w2, d1, d2)
    vn = dot(rel, n)
    if elastic:
        e, beta = 1.0, -1.0  # the TC model's collision: elastic and smooth
    else:
        e, beta = normal_restitution(law, vn), tangential_restitution(law)
    m1, m2, in1, in2 = p.mass[i], p.mass[j], p.inertia[i], p.inertia[j]
    j_, vn, loss = sk.rough_impulse(n, rel, m1, m2, in1, in2, d1, d2, e, beta)
    v1, v2, w1, w2 = sk.apply_rough_impulse(j_, n, v1, v2, w1, w2, m1, m2, in1, in2, d1, d2)
    store(p.vel, i, v1)
    store(p.vel, j, v2)
    store(p.angular_velocity, i, w1)
    store(p.angular_velocity, j, w2)
    return loss, vn


def _translational_energy(p):
    e = 0.0
    for i in range(p.vel.shape[0]):
        v = row(p.vel, i)
        e += p.mass[i] * dot(v, v)
    return 0.5 * e


def _wall_time(p, bk, boundary, i, now, best):
    # i is at now: its centre reaches a radius from the face it moves towards
    r = 0.5 * p.diameter[i]
    t_best = best
    face = -1
    for k in range(3):
        if boundary.kind[2 * k] == OPEN:
            continue
        vk = p.vel[i, k]
        if vk > 0.0:
            t = now + max((bk.box[k] - r - p.pos[i, k]) / vk, 0.0)
            f = 2 * k + 1
        elif vk < 0.0:
            t = now + max((p.pos[i, k] - r) / -vk, 0.0)
            f = 2 * k
        else:
            continue
        if t < t_best:
            t_best = t
            face = f
    if face < 0:
        return np.inf, -1, False
    return t_best, face, False


@njit(**JIT, inline="always")
def _sphere_wall(p, boundary, i, face, elastic):
    """The wall on a sphere's centre velocity: ``v_n -> -e v_n`` at a hard wall, a draw
    at a thermal one (``docs/walls.md``); the translational energy lost."""
    k = face // 2
    sgn = 1.0 if face % 2 == 0 else -1.0
    m = p.mass[i]
    if boundary.kind[face] != THERMAL:
        vk = p.vel[i, k]
        if not sgn * vk < 0.0:
            return 0.0  # not approaching (round-off)
        e = 1.0 if elastic else boundary.restitution[face]
        p.vel[i, k] = -e * vk
        return 0.5 * m * (1.0 - e * e) * vk * vk
    v = row(p.vel, i)
    before = m * dot(v, v)
    s1 = math.sqrt(boundary.temperature[face] / m)
    for j in range(3):
        p.vel[i, j] = (sgn * s1 * flux_speed(boundary.rng, face) if j == k
                       else s1 * gaussian(boundary.rng, face))
    v = row(p.vel, i)
    return 0.5 * (before - m * dot(v, v))


def _wall_collide(p, bk, boundary, i, face, elastic):
    return _sphere_wall(p, boundary, i, face, elastic)


def _wall_collide_spinning(p, bk, boundary, i, face, elastic):
    loss = _sphere_wall(p, boundary, i, face, elastic)
    if boundary.kind[face] == THERMAL:
        # a thermal wall also leaves the spin at its temperature (a smooth hard wall
        # acts through the centre and leaves it)
        w = row(p.angular_velocity, i)
        before = p.inertia[i] * dot(w, w)
        s2 = math.sqrt(boundary.temperature[face] / p.inertia[i])
        for j in range(3):
            p.angular_velocity[i, j] = s2 * gaussian(boundary.rng, face)
        w = row(p.angular_velocity, i)
        loss += 0.5 * (before - p.inertia[i] * dot(w, w))
    return loss


def _no_rough_rule(p, bk, law, i, j, elastic):
    raise NotImplementedError  # refused before compilation (SphereModel.can_collide)


KERNELS = SimpleNamespace(move_to=_move, pair_time=_pair_time, finish_scan=None,
                          kinetic_energy=_translational_energy,
                          collide={"smooth": _collide_smooth, "rough": _no_rough_rule},
                          wall_time=_wall_time, wall_collide=_wall_collide)
SPINNING_KERNELS = SimpleNamespace(
    move_to=_move, pair_time=_pair_time, finish_scan=None,
    kinetic_energy=common.kinetic_energy_with_spin,
    collide={"smooth": _collide_smooth, "rough": _collide_rough},
    wall_time=_wall_time, wall_collide=_wall_collide_spinning)

# ---------------------------------------------------------------------------------------
# the models


class SphereModel(ParticleModel):
    """Smooth hard spheres: no rotation state."""

    name = "spheres"
    particle = "sphere"
    kind = "spheres"
    markers = ("diameter",)
    arrays = ("diameter",)
    moving = ()
    state_type = Spheres
    kernels = KERNELS

    def matches(self, names):
        return "angular_velocity" not in names and "inertia" not in names

    def validate(self, atoms, geometry=True):
        common.check_positive_array(atoms, "diameter", "sphere")
        common.check_range(atoms, atoms.arrays["diameter"].max())
        if geometry:
            check_overlaps(atoms)

    def can_collide(self, law):
        from ..laws import is_rough

        if is_rough(law):
            return ("rough collisions turn the spheres: the scene needs the arrays "
                    "'angular_velocity' (N, 3) and 'inertia' (N,); build it with "
                    "sphere_gas(..., rot_temperature=...) or set them")
        return None

    def reach(self, arrays):
        return float(np.max(arrays["diameter"]))

    def pack(self, pos, vel, arrays):
        n = len(pos)
        a = carve({"rec": ((n, 8), np.float64, 0.0), "mass": ((n,), np.float64, 0.0)})
        rec = a["rec"]
        rec[:, 0:3] = pos
        rec[:, 4:7] = vel
        rec[:, 7] = arrays["diameter"]
        a["mass"][:] = arrays["mass"]
        return Spheres(rec[:, 0:3], rec[:, 4:7], rec[:, 3], rec[:, 7], a["mass"])

    def energies(self, mass, vel, arrays):
        return 0.5 * float(np.sum(mass[:, None] * vel**2)), 0.0

    def temperatures(self, mass, vel, arrays):
        e_tr, _ = self.energies(mass, vel, arrays)
        return 2.0 * e_tr / (3.0 * len(mass)), math.nan

    def mean_free_time(self, volume, mass, vel, arrays):
        """``1/omega`` of the Enskog collision frequency (Carnahan-Starling contact value)."""
        from .. import theory

        t_tr = self.temperatures(mass, vel, arrays)[0]
        if t_tr <= 0:
            return math.inf
        n = len(mass)
        d = float(np.mean(arrays["diameter"]))
        omega = theory.enskog_collision_frequency(
            t_tr, packing_fraction=n * math.pi * d**3 / (6.0 * volume), diameter=d,
            mass=float(np.mean(mass)))
        return 1.0 / omega

    def extent(self, arrays):
        r = 0.5 * np.asarray(arrays["diameter"], dtype=np.float64)
        return np.repeat(r[:, None], 3, axis=1)

    def viewer_columns(self, arrays):
        return [("radius", 0.5 * np.asarray(arrays["diameter"], dtype=np.float64))]


class SpinningSphereModel(SphereModel):
    """Hard spheres that carry their spin: what rough collisions act on."""

    name = "spinning spheres"
    arrays = ("diameter", "angular_velocity", "inertia")
    moving = ("angular_velocity",)
    rotational_dof = 3
    state_type = SpinningSpheres
    kernels = SPINNING_KERNELS

    def matches(self, names):
        return not SphereModel.matches(self, names)

    def validate(self, atoms, geometry=True):
        n = len(atoms)
        common.check_finite("angular_velocity", atoms.arrays["angular_velocity"], (n, 3))
        common.check_positive_array(atoms, "inertia", "sphere")
        common.check_positive_array(atoms, "diameter", "sphere")
        inertia = atoms.arrays["inertia"]
        limit = SHELL_INERTIA * atoms.get_masses() * atoms.arrays["diameter"] ** 2
        i = common.first(inertia > limit * (1.0 + 1e-12))
        if i is not None:
            raise ValueError(
                "inertia must be at most m sigma^2 / 6 (a thin spherical shell, the "
                f"physical limit); sphere {i} has inertia = {float(inertia[i])!r}, "
                f"m sigma^2 / 6 = {float(limit[i])!r}")
        small = common.first(inertia < MIN_INERTIA * atoms.get_masses()
                             * atoms.arrays["diameter"] ** 2)
        if small is not None:
            raise ValueError(
                f"inertia must be at least {MIN_INERTIA:g} m sigma^2 (a numerical limit: "
                "the round-off of a rough collision's normal impulse turns the sphere by "
                "m sigma^2 / I times too much); sphere "
                f"{small} has inertia = {float(inertia[small])!r}")
        common.check_range(atoms, atoms.arrays["diameter"].max())
        if geometry:
            check_overlaps(atoms)

    def can_collide(self, law):
        return None

    def pack(self, pos, vel, arrays):
        n = len(pos)
        rec = carve({"rec": ((n, 16), np.float64, 0.0)})["rec"]
        rec[:, 0:3] = pos
        rec[:, 4:7] = vel
        rec[:, 7] = arrays["diameter"]
        rec[:, 8:11] = arrays["angular_velocity"]
        rec[:, 11] = arrays["inertia"]
        rec[:, 12] = arrays["mass"]
        return SpinningSpheres(rec[:, 0:3], rec[:, 4:7], rec[:, 3], rec[:, 7], rec[:, 12],
                               rec[:, 8:11], rec[:, 11])

    def energies(self, mass, vel, arrays):
        w = arrays["angular_velocity"]
        return (0.5 * float(np.sum(mass[:, None] * vel**2)),
                0.5 * float(np.sum(arrays["inertia"][:, None] * w**2)))

    def temperatures(self, mass, vel, arrays):
        """``T_tr = m <v^2>/3`` and ``T_rot = I <w^2>/3`` (three rotational degrees of
        freedom, so ``E = 3/2 (T_tr + T_rot)`` per sphere)."""
        e_tr, e_rot = self.energies(mass, vel, arrays)
        n = len(mass)
        return 2.0 * e_tr / (3.0 * n), 2.0 * e_rot / (3.0 * n)


# asked first: a sphere scene carrying spin is a spinning one
SPINNING_MODEL = register(SpinningSphereModel())
MODEL = register(SphereModel())


def check_overlaps(atoms, tolerance=1e-10):
    """No two spheres closer than contact, over the periodic images of the box, or over
    the Lees-Edwards images at ``atoms.info["box_offset"]`` when ``atoms.info`` holds a
    ``shear_rate`` (a frame of a sheared run; ``docs/lees_edwards.md``)."""
    from scipy.spatial import cKDTree

    d = atoms.arrays["diameter"]
    box = np.diag(np.asarray(atoms.cell))
    if "shear_rate" in atoms.info:
        pairs, x = sheared_pairs(np.mod(atoms.positions, box), box,
                                 float(atoms.info.get("box_offset", 0.0)), d.max())
    else:
        tree = cKDTree(np.mod(atoms.positions, box), boxsize=box)
        pairs = tree.query_pairs(d.max(), output_type="ndarray")
        if len(pairs) == 0:
            return
        x = atoms.positions[pairs[:, 0]] - atoms.positions[pairs[:, 1]]
        x -= box * np.round(x / box)
    if len(pairs) == 0:
        return
    dist = np.linalg.norm(x, axis=1)
    contact = 0.5 * (d[pairs[:, 0]] + d[pairs[:, 1]])
    bad = dist < contact * (1.0 - tolerance)
    if np.any(bad):
        k = int(np.argmax(bad))
        i, j = pairs[k]
        raise ValueError(f"positions: spheres {i} and {j} overlap (distance "
                         f"{float(dist[k])!r} < contact {float(contact[k])!r})"
                         + common.outside_note(atoms.positions, box, i, "sphere")
                         + common.outside_note(atoms.positions, box, j, "sphere"))


def sheared_pairs(pos, box, offset, reach):
    """Pairs of ``pos`` (wrapped into ``box``) closer than ``reach`` over the Lees-Edwards
    images at box offset ``offset`` (flow x, gradient y), and their displacements.

    The particles within ``reach`` of a gradient face get a ghost across it (moved by
    ``+-L_y`` and ``+-offset``); the tree is periodic along x and z and, along y, of
    period ``3 L_y``, so that only the ghosts reach across the faces."""
    from scipy.spatial import cKDTree

    lx, ly, lz = box
    n = len(pos)
    low = np.nonzero(pos[:, 1] < reach)[0]
    high = np.nonzero(pos[:, 1] >= ly - reach)[0]
    up = pos[low] + np.array([offset, ly, 0.0])
    down = pos[high] - np.array([offset, ly, 0.0])
    every = np.concatenate([pos, up, down])
    every[:, 0] %= lx
    every[:, 1] += ly  # into [L_y - reach, 2 L_y + reach), inside the period 3 L_y
    owner = np.concatenate([np.arange(n), low, high])
    tree = cKDTree(every, boxsize=(lx, 3.0 * ly, lz))
    pairs = tree.query_pairs(reach, output_type="ndarray").reshape(-1, 2)
    keep = ((pairs[:, 0] < n) | (pairs[:, 1] < n)) & (owner[pairs[:, 0]]
                                                      != owner[pairs[:, 1]])
    pairs = pairs[keep]
    x = every[pairs[:, 0]] - every[pairs[:, 1]]
    x[:, 0] -= lx * np.round(x[:, 0] / lx)
    x[:, 2] -= lz * np.round(x[:, 2] / lz)
    return owner[pairs], x


# ---------------------------------------------------------------------------------------
# the scene builder


def sphere_gas(n, packing_fraction, *, diameter=1.0, mass=1.0, temperature=1.0,
               rot_temperature=None, inertia=None, seed=None, pbc=True):
    """A homogeneous fluid of ``n`` non-overlapping hard spheres in a cubic periodic box.

    Centres come from random sequential addition at a smaller diameter, pushed apart to
    the diameter and equilibrated by hard-sphere Monte Carlo (``models.sphere_packing``),
    so any packing fraction up to 0.45 (below freezing, 0.494) is reached; the pair
    structure is that of the equilibrium fluid (``tests/test_scene_structure.py``). Build
    times up to ``n = 10**6``: ``benchmarks/bench_build.py``, ``docs/performance.md``.

    Parameters
    ----------
    n : int
        Number of spheres.
    packing_fraction : float
        ``phi = n pi sigma^3 / (6 V)``, in ``(0, 0.45]``.
    diameter, mass : float
        Sphere diameter ``sigma`` and mass.
    temperature : float
        ``T = m <v^2> / 3`` (an energy); velocities are Gaussian, with zero total
        momentum, rescaled to this temperature exactly.
    rot_temperature : float, optional
        Give it for spheres that spin (what rough collisions need): Gaussian angular
        velocities rescaled to ``T_rot = I <w^2> / 3`` exactly (0: at rest), and the
        arrays ``angular_velocity`` and ``inertia``. Without it the spheres carry no
        spin (smooth spheres).
    inertia : float, optional
        Moment of inertia of every sphere (with ``rot_temperature``); default a uniform
        ball's, ``m sigma^2 / 10``. At most ``m sigma^2 / 6`` (a thin shell).
    seed : int or numpy.random.Generator, optional
        Random seed.
    pbc : bool or 3 bools
        Periodic directions (ASE's ``pbc``); walls close the others (``docs/walls.md``),
        and every sphere lies inside the cell along them. The centres are then placed as
        a periodic fluid at the larger diameter ``sigma / f``, ``f = 1 - sigma / side``,
        and squeezed by ``f`` along the walled directions into ``[sigma/2, side -
        sigma/2]``: no pair overlaps, and ``packing_fraction`` may be at most
        ``0.45 f^3``.
    """
    n = common.require_count("n", n)
    pbc = common.require_pbc(pbc)
    common.require_positive("diameter", diameter)
    common.require_positive("mass", mass)
    common.require_nonnegative("temperature", temperature)
    if rot_temperature is not None:
        common.require_nonnegative("rot_temperature", rot_temperature)
    if inertia is not None:
        if rot_temperature is None:
            raise ValueError("inertia is given for spinning spheres: give rot_temperature too")
        common.require_positive("inertia", inertia)
        if inertia > SHELL_INERTIA * mass * diameter * diameter * (1.0 + 1e-12):
            raise ValueError(f"inertia must be at most m sigma^2 / 6 (a thin shell), got "
                             f"{inertia!r}")
        if inertia < MIN_INERTIA * mass * diameter * diameter:
            raise ValueError(f"inertia must be at least {MIN_INERTIA:g} m sigma^2 (a "
                             f"numerical limit), got {inertia!r}")
    packing_fraction = common.real("packing_fraction", packing_fraction, "a number in (0, 0.45]")
    if not 0.0 < packing_fraction <= 0.45:
        raise ValueError(f"packing_fraction must be in (0, 0.45], got {packing_fraction}")
    rng = np.random.default_rng(seed)
    side = (n * math.pi * diameter * diameter * diameter / (6.0 * packing_fraction)) ** (1.0 / 3.0)
    if not (0.0 < side < math.inf and 6.0 * side**3 < math.inf):
        # diameter**3 underflows below 1e-108 and overflows above 1e102, and the box's
        # volume (6 side^3 in the packing's own packing fraction) a little above that
        raise ValueError(f"packing_fraction {packing_fraction!r} and diameter {diameter!r}: "
                         f"the box side {side!r} is not a finite positive number with a "
                         "finite volume")
    if pbc.all():
        positions = place(n, side, diameter, rng) % side
    else:
        squeeze = 1.0 - diameter / side
        if not packing_fraction <= 0.45 * squeeze**3:
            raise ValueError(
                f"packing_fraction {packing_fraction!r} is too high for walls in a box of "
                f"{side / diameter:.4g} diameters: at most 0.45 (1 - diameter/side)^3 = "
                f"{0.45 * squeeze**3:.4g}; add spheres or lower the packing fraction")
        positions = place(n, side, diameter / squeeze, rng) % side
        closed = ~pbc
        positions[:, closed] = 0.5 * diameter + squeeze * positions[:, closed]
    atoms = common.gas_atoms(positions, side, pbc)
    atoms.set_masses(np.full(n, float(mass)))
    velocities = common.thermal_velocities(rng, n, mass, temperature)
    common.require_finite_draw("velocities", velocities, temperature=temperature, mass=mass)
    atoms.set_velocities(velocities)
    atoms.set_array("diameter", np.full(n, float(diameter)))
    if rot_temperature is not None:
        inertia = (BALL_INERTIA * mass * diameter * diameter if inertia is None
                   else float(inertia))
        # T_rot = I <w^2>/3: the same draw as the velocities with I for m (no total to
        # remove: angular momentum about the centres is not conserved by rough collisions)
        w = rng.normal(size=(n, 3))
        e = np.sum(w**2)
        w *= math.sqrt(3.0 * n * rot_temperature / (inertia * e)) if e > 0 else 0.0
        common.require_finite_draw("angular velocities", w,
                                   rot_temperature=rot_temperature, inertia=inertia)
        atoms.set_array("angular_velocity", w)
        atoms.set_array("inertia", np.full(n, inertia))
    try:
        common.check_range(atoms, diameter * (1.0 - 1e-12))
    except ValueError as err:
        raise ValueError(f"{err}: {n} spheres of diameter {diameter!r} at packing_fraction "
                         f"{packing_fraction!r}; add spheres or lower the packing "
                         "fraction") from err
    return atoms

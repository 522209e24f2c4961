"""Scenes: ASE ``Atoms`` carrying the state of needles or spheres, and their validation.

A scene is any periodic, orthorhombic ``Atoms`` with positions, momenta and masses as ASE
keeps them, plus per-particle arrays:

- needles: ``axis`` (unit vectors, ``(N, 3)``), ``angular_velocity`` (``(N, 3)``,
  perpendicular to the axis), ``length`` and ``inertia`` (``(N,)``);
- spheres: ``diameter`` (``(N,)``).

These array names are public API: the trajectory files and every reader rely on them.
Units are reduced: lengths, masses and energies as the user gives them; temperatures are
energies (ASE's Kelvin conversion is not used).
"""

import math

import numpy as np
from ase import Atoms
from numba import njit

NEEDLE_ARRAYS = ("axis", "angular_velocity", "length", "inertia")
SPHERE_ARRAYS = ("diameter",)
#: tolerance for "unit" axes and "perpendicular" angular velocities
ORTHONORMAL_TOLERANCE = 1e-9
#: chemical symbol given to particles: not an element, so no viewer guesses chemistry
SYMBOL = "X"


def needle_gas(n, density=None, *, side=None, length=1.0, mass=1.0, k=6.0,
               temperature=1.0, rot_temperature=None, seed=None):
    """A homogeneous, isotropic gas of ``n`` needles in a cubic periodic box.

    Parameters
    ----------
    n : int
        Number of needles.
    density : float
        Reduced number density ``n L^3``; the box side is ``length * (n/density)**(1/3)``.
    side : float
        The box side instead of the density (give one of the two). A box given as
        ``n / side**3`` comes back from the cube root an ulp or two off ``side``: a box
        of 12 L becomes 11.999999999999998 L and the engine's cells, which may not be
        shorter than a needle, drop from 12 to 11 a side.
    length, mass : float
        Needle length ``L`` and mass ``m``.
    k : float
        Mass distribution ``k = m L^2 / (2 I)``: 6 for a uniform rod, 2 for a dumbbell
        (the smallest possible value), larger for mass concentrated at the centre.
    temperature : float
        Translational temperature ``T_tr = m <v^2> / 3`` (an energy).
    rot_temperature : float, optional
        Rotational temperature ``T_rot = I <w^2> / 2``; defaults to ``temperature``.
        0 starts every needle without rotation (the paper's Fig. 2).
    seed : int or numpy.random.Generator, optional
        Random seed.

    Returns
    -------
    ase.Atoms
        Centres uniform in the box, axes isotropic, Gaussian velocities with zero total
        momentum and angular velocities perpendicular to the axes, both rescaled so the
        instantaneous temperatures equal the requested ones exactly.
    """
    _require_positive("n", n)
    if (density is None) == (side is None):
        raise ValueError(f"give one of density and side, got density={density!r}, "
                         f"side={side!r}")
    if density is not None:
        _require_positive("density", density)
    else:
        _require_positive("side", side)
    _require_positive("length", length)
    _require_positive("mass", mass)
    if not (k >= 2.0 and math.isfinite(k)):
        raise ValueError(f"k = m L^2/(2 I) must be finite and at least 2 (a dumbbell), got {k}")
    if rot_temperature is None:
        rot_temperature = temperature
    _require_nonnegative("temperature", temperature)
    _require_nonnegative("rot_temperature", rot_temperature)
    rng = np.random.default_rng(seed)
    side = length * (n / density) ** (1.0 / 3.0) if side is None else float(side)
    inertia = mass * length**2 / (2.0 * k)

    positions = _spatial_order(rng.uniform(0.0, side, size=(n, 3)), side, length)
    axis = rng.normal(size=(n, 3))
    axis /= np.linalg.norm(axis, axis=1)[:, None]
    velocities = _thermal_velocities(rng, n, mass, temperature)
    g = rng.normal(size=(n, 3))
    omega = g - np.sum(g * axis, axis=1)[:, None] * axis
    e_rot = 0.5 * inertia * np.sum(omega**2)
    omega *= math.sqrt(rot_temperature * n / e_rot) if e_rot > 0 else 0.0

    atoms = Atoms(SYMBOL * n if n else "", positions=positions, cell=[side] * 3, pbc=True)
    atoms.set_masses(np.full(n, float(mass)))
    atoms.set_velocities(velocities)
    atoms.set_array("axis", axis)
    atoms.set_array("angular_velocity", omega)
    atoms.set_array("length", np.full(n, float(length)))
    atoms.set_array("inertia", np.full(n, inertia))
    return atoms


def sphere_gas(n, packing_fraction, *, diameter=1.0, mass=1.0, temperature=1.0, seed=None):
    """A homogeneous fluid of ``n`` non-overlapping hard spheres in a cubic periodic box.

    Spheres start on a face-centred lattice (cells per edge chosen so that the sites are
    at least a diameter apart, vacancies at random) that is melted by hard-sphere Monte
    Carlo, so any packing fraction up to 0.45 (below freezing, 0.494) is reached in about
    a second for ``n = 10**4``.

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
    seed : int or numpy.random.Generator, optional
        Random seed.
    """
    _require_positive("n", n)
    _require_positive("diameter", diameter)
    _require_positive("mass", mass)
    _require_nonnegative("temperature", temperature)
    if not 0.0 < packing_fraction <= 0.45:
        raise ValueError(f"packing_fraction must be in (0, 0.45], got {packing_fraction}")
    rng = np.random.default_rng(seed)
    side = (n * math.pi * diameter**3 / (6.0 * packing_fraction)) ** (1.0 / 3.0)
    cells = _fcc_cells(n, side)
    a = side / np.asarray(cells, dtype=float)
    basis = np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]])
    grid = np.stack(np.meshgrid(*[np.arange(c) for c in cells], indexing="ij"),
                    axis=-1).reshape(-1, 3)
    sites = ((grid[:, None, :] + basis[None, :, :]).reshape(-1, 3) + 0.25) * a
    # random vacancies; sites stay in lattice order, so neighbours stay close in memory
    positions = sites[np.sort(rng.choice(len(sites), size=n, replace=False))].copy()
    # where the lattice sites are closer than a diameter, the Monte Carlo grows the
    # spheres from the closest distance up to the diameter (a fluid compression)
    reached = _melt(positions, side, diameter, 0.2 * diameter, 200, 20_000,
                    rng.integers(2**62))
    if reached < diameter:
        raise ValueError(f"packing_fraction {packing_fraction}: could not place {n} "
                         "spheres without overlap")
    atoms = Atoms(SYMBOL * n, positions=positions % side, cell=[side] * 3, pbc=True)
    atoms.set_masses(np.full(n, float(mass)))
    atoms.set_velocities(_thermal_velocities(rng, n, mass, temperature))
    atoms.set_array("diameter", np.full(n, float(diameter)))
    return atoms


def _spatial_order(positions, side, cell):
    """Positions sorted by the linked cell (of side about ``cell``) that holds them.

    Particles are labelled arbitrarily in a random gas; giving neighbours nearby labels
    keeps their data close in memory, which the event engine's cell searches reward.
    """
    nc = max(1, int(side / cell))
    c = np.minimum((positions / (side / nc)).astype(np.int64), nc - 1)
    key = (c[:, 2] * nc + c[:, 1]) * nc + c[:, 0]
    return positions[np.argsort(key, kind="stable")]


def _fcc_nearest(a):
    """Nearest-neighbour distance of a face-centred lattice with cell edges ``a``."""
    ax, ay, az = a
    return min(ax, ay, az, 0.5 * math.hypot(ax, ay), 0.5 * math.hypot(ax, az),
               0.5 * math.hypot(ay, az))


def _fcc_cells(n, side):
    """Cells per edge ``(mx, my, mz)`` of a face-centred lattice in a cube of ``side``
    with at least ``n`` sites, chosen to keep the sites as far apart as possible."""
    m = max(1, math.ceil((n / 4.0) ** (1.0 / 3.0)))
    best, best_d = (m, m, m), -1.0
    for mx in range(max(1, m - 2), m + 1):
        for my in range(mx, m + 1):
            for mz in range(my, m + 1):
                if 4 * mx * my * mz < n:
                    continue
                d = _fcc_nearest(side / np.array([mx, my, mz], dtype=float))
                if d > best_d:
                    best, best_d = (mx, my, mz), d
    return best


def _thermal_velocities(rng, n, mass, temperature):
    v = rng.normal(size=(n, 3))
    if n > 1:
        v -= v.mean(axis=0)
    e = np.sum(v**2)
    if e > 0:
        v *= math.sqrt(3.0 * n * temperature / (mass * e))
    else:
        v[:] = 0.0
    return v


#: compiled without numba's reference counting (see ``vec.JIT``): the Monte Carlo calls
#: its helpers once per move, and counting the arrays' references took most of the time
_JIT = {"cache": True, "_nrt": False}


@njit(**_JIT)
def _cell_of(x, y, z, side, nc):
    h = side / nc
    cx = min(int((x - side * math.floor(x / side)) / h), nc - 1)
    cy = min(int((y - side * math.floor(y / side)) / h), nc - 1)
    cz = min(int((z - side * math.floor(z / side)) / h), nc - 1)
    return (cx * nc + cy) * nc + cz


@njit(**_JIT)
def _cell_lists(pos, side, nc, head, nxt, prv, cell):
    head[:] = -1
    for i in range(pos.shape[0]):
        for k in range(3):
            pos[i, k] -= side * math.floor(pos[i, k] / side)
        _push(i, _cell_of(pos[i, 0], pos[i, 1], pos[i, 2], side, nc), head, nxt, prv, cell)


@njit(**_JIT)
def _push(i, c, head, nxt, prv, cell):
    """Put sphere ``i`` at the head of cell ``c``'s list."""
    cell[i] = c
    prv[i] = -1
    nxt[i] = head[c]
    if head[c] >= 0:
        prv[head[c]] = i
    head[c] = i


@njit(**_JIT)
def _move_to_cell(i, c, head, nxt, prv, cell):
    a = prv[i]
    b = nxt[i]
    if a >= 0:
        nxt[a] = b
    else:
        head[cell[i]] = b
    if b >= 0:
        prv[b] = a
    _push(i, c, head, nxt, prv, cell)


@njit(**_JIT)
def _image(d, side):
    """``d`` under the minimum image for ``|d| < 3 side / 2``."""
    half = 0.5 * side
    if d > half:
        return d - side
    if d < -half:
        return d + side
    return d


@njit(**_JIT)
def _wrap(c, nc):
    """Cell index ``c`` in ``[-1, nc]`` wrapped into ``[0, nc)`` (no integer division)."""
    if c < 0:
        return c + nc
    if c >= nc:
        return c - nc
    return c


@njit(**_JIT)
def _closest2(x, y, z, i, pos, side, nc, head, nxt, enough):
    """Smallest squared periodic distance from the point ``(x, y, z)`` to any sphere but
    ``i`` (positions within a box length of the box); stops at the first one closer than
    ``sqrt(enough)`` (0: never)."""
    h = side / nc
    span = 1 if nc >= 3 else 0
    cx = min(int((x - side * math.floor(x / side)) / h), nc - 1)
    cy = min(int((y - side * math.floor(y / side)) / h), nc - 1)
    cz = min(int((z - side * math.floor(z / side)) / h), nc - 1)
    best = np.inf
    for dx in range(-span, span + 1):
        x_ = _wrap(cx + dx, nc)
        for dy in range(-span, span + 1):
            y_ = _wrap(cy + dy, nc)
            for dz in range(-span, span + 1):
                c = (x_ * nc + y_) * nc + _wrap(cz + dz, nc)
                j = head[c]
                while j >= 0:
                    if j != i:
                        d = _image(x - pos[j, 0], side)
                        r2 = d * d
                        d = _image(y - pos[j, 1], side)
                        r2 += d * d
                        d = _image(z - pos[j, 2], side)
                        r2 += d * d
                        if r2 < best:
                            best = r2
                            if best < enough:
                                return best
                    j = nxt[j]
    return best


def _melt(pos, side, diameter, step, sweeps, max_sweeps, seed):
    """Hard-sphere Monte Carlo in place; returns the diameter reached.

    The working diameter starts at the smallest distance in ``pos`` and grows to the
    closest distance after every sweep (random displacements that would bring two spheres
    closer than it are rejected), up to ``diameter``; then ``sweeps`` more sweeps melt the
    lattice. Cells of at least a diameter follow every accepted move, and the overlap
    test stops at the first sphere in the way (a quarter of the work of rebuilding cells
    large enough for a whole sweep's displacements once per sweep).
    """
    n = pos.shape[0]
    nc = max(1, int(side / diameter))
    if nc < 3:
        nc = 1
    head = np.empty(nc * nc * nc, np.int64)
    links = np.empty((3, n), np.int64)
    return _melt_sweeps(pos, side, diameter, step, sweeps, max_sweeps, seed, nc, head,
                        links[0], links[1], links[2])


@njit(**_JIT)
def _melt_sweeps(pos, side, diameter, step, sweeps, max_sweeps, seed, nc, head, nxt, prv,
                 cell):
    np.random.seed(seed)  # noqa: NPY002 (numba supports the legacy API only)
    n = pos.shape[0]
    _cell_lists(pos, side, nc, head, nxt, prv, cell)
    current2 = diameter * diameter
    for i in range(n):
        current2 = min(current2, _closest2(pos[i, 0], pos[i, 1], pos[i, 2], i, pos, side,
                                           nc, head, nxt, 0.0))
    current = math.sqrt(current2)
    left = -1
    for _ in range(max_sweeps):
        _cell_lists(pos, side, nc, head, nxt, prv, cell)
        for i in range(n):
            x = pos[i, 0] + step * (2.0 * np.random.random() - 1.0)  # noqa: NPY002
            y = pos[i, 1] + step * (2.0 * np.random.random() - 1.0)  # noqa: NPY002
            z = pos[i, 2] + step * (2.0 * np.random.random() - 1.0)  # noqa: NPY002
            if math.sqrt(_closest2(x, y, z, i, pos, side, nc, head, nxt,
                                   current * current)) >= current:
                pos[i, 0] = x
                pos[i, 1] = y
                pos[i, 2] = z
                c = _cell_of(x, y, z, side, nc)
                if c != cell[i]:
                    _move_to_cell(i, c, head, nxt, prv, cell)
        if current < diameter:
            _cell_lists(pos, side, nc, head, nxt, prv, cell)
            closest2 = np.inf
            for i in range(n):
                closest2 = min(closest2, _closest2(pos[i, 0], pos[i, 1], pos[i, 2], i, pos,
                                                   side, nc, head, nxt, 0.0))
            current = min(diameter, math.sqrt(closest2))
        elif left < 0:
            left = sweeps
        if left >= 0:
            left -= 1
            if left == 0:
                break
    return current


# ---------------------------------------------------------------------------------------
# validation


def _first(bad):
    """Index of the first particle flagged in ``bad``, ``None`` if none is."""
    return int(np.argmax(bad)) if np.any(bad) else None


def scene_kind(atoms):
    """Return ``"needles"`` or ``"spheres"``; raise ``ValueError`` naming any bad field.

    Checks everything the engine relies on before any work starts: a periodic,
    orthorhombic cell; finite positions, momenta and positive masses; unit axes and
    angular velocities perpendicular to them, positive lengths and inertias (needles);
    positive diameters and no overlapping pair (spheres).
    """
    has_needle = [name in atoms.arrays for name in NEEDLE_ARRAYS]
    has_sphere = "diameter" in atoms.arrays
    if any(has_needle) and has_sphere:
        raise ValueError("atoms carry both needle arrays and 'diameter': a scene holds one kind")
    if any(has_needle) and not all(has_needle):
        missing = [nm for nm, h in zip(NEEDLE_ARRAYS, has_needle, strict=True) if not h]
        raise ValueError(f"needle scene is missing the array(s) {missing}")
    if not any(has_needle) and not has_sphere:
        raise ValueError(
            "atoms carry neither needle arrays ('axis', 'angular_velocity', 'length', "
            "'inertia') nor 'diameter': use needle_gas() or sphere_gas(), or set them")
    n = len(atoms)
    if n < 1:
        raise ValueError("atoms: a scene needs at least one particle")
    _check_cell(atoms)
    _check_finite("positions", atoms.positions, (n, 3))
    _check_finite("momenta", atoms.get_momenta(), (n, 3))
    masses = atoms.get_masses()
    _check_finite("masses", masses, (n,))
    if np.any(masses <= 0):
        i = int(np.argmax(masses <= 0))
        raise ValueError(f"masses must be positive; particle {i} has mass = {float(masses[i])!r}")
    if has_sphere:
        d = atoms.arrays["diameter"]
        _check_finite("diameter", d, (n,))
        if np.any(d <= 0):
            i = int(np.argmax(d <= 0))
            raise ValueError(f"diameter must be positive; sphere {i} has diameter = "
                             f"{float(d[i])!r}")
        _check_range(atoms, d.max())
        _check_sphere_overlaps(atoms)
        return "spheres"
    axis = atoms.arrays["axis"]
    omega = atoms.arrays["angular_velocity"]
    _check_finite("axis", axis, (n, 3))
    _check_finite("angular_velocity", omega, (n, 3))
    for name in ("length", "inertia"):
        _check_finite(name, atoms.arrays[name], (n,))
        if np.any(atoms.arrays[name] <= 0):
            i = int(np.argmax(atoms.arrays[name] <= 0))
            raise ValueError(f"{name} must be positive; needle {i} has {name} = "
                             f"{float(atoms.arrays[name][i])!r}")
    # k = m L^2 / (2 I) >= 2: no rod has more inertia than a dumbbell of its mass and length
    k = masses * atoms.arrays["length"] ** 2 / (2.0 * atoms.arrays["inertia"])
    i = _first(k < 2.0 * (1.0 - 1e-12))
    if i is not None:
        raise ValueError(
            "inertia must be at most m L^2 / 4 (k = m L^2 / (2 I) >= 2, a dumbbell, the "
            f"physical limit); needle {i} has inertia = {float(atoms.arrays['inertia'][i])!r}, "
            f"k = {float(k[i])!r}")
    norm = np.linalg.norm(axis, axis=1)
    i = _first(np.abs(norm - 1.0) > ORTHONORMAL_TOLERANCE)
    if i is not None:
        raise ValueError(f"axis must hold unit vectors (to {ORTHONORMAL_TOLERANCE:g}); "
                         f"needle {i} has |axis| = {float(norm[i])!r}")
    along = np.abs(np.sum(axis * omega, axis=1))
    scale = np.linalg.norm(omega, axis=1)
    i = _first(along > ORTHONORMAL_TOLERANCE * scale)
    if i is not None:
        raise ValueError(
            "angular_velocity must be perpendicular to axis (a thin rod has no spin about "
            f"its own axis; tolerance {ORTHONORMAL_TOLERANCE:g} of |angular_velocity|); "
            f"needle {i} has angular_velocity . axis = {float(along[i])!r}")
    _check_range(atoms, atoms.arrays["length"].max())
    return "needles"


def _check_cell(atoms):
    if not np.all(atoms.pbc):
        raise ValueError(f"cell must be periodic in all three directions, got pbc={atoms.pbc}")
    cell = np.asarray(atoms.cell)
    if not np.all(np.isfinite(cell)):
        raise ValueError(f"cell must be finite, got {cell.tolist()}")
    if np.any(np.abs(cell - np.diag(np.diag(cell))) > 0):
        raise ValueError("cell must be orthorhombic (a diagonal matrix): skewed cells are "
                         f"not supported by the engine; got {cell.tolist()}")
    if np.any(np.diag(cell) <= 0):
        raise ValueError(f"cell lengths must be positive, got {np.diag(cell).tolist()}")


def _check_range(atoms, reach):
    lengths = np.diag(np.asarray(atoms.cell))
    if np.any(lengths < 3.0 * reach):
        raise ValueError(
            f"cell lengths {lengths.tolist()} must be at least 3 times the interaction range "
            f"{float(reach)!r} (needle length or sphere diameter), so that linked cells can "
            "hold it")


def _check_finite(name, value, shape):
    value = np.asarray(value)
    if value.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {value.shape}")
    if not np.all(np.isfinite(value)):
        i = int(np.argmax(~np.isfinite(value).reshape(len(value), -1).all(axis=1)))
        raise ValueError(f"{name} contains NaN or infinite values; particle {i} has "
                         f"{name} = {value[i].tolist()!r}")


def _check_sphere_overlaps(atoms, tolerance=1e-10):
    from scipy.spatial import cKDTree

    d = atoms.arrays["diameter"]
    box = np.diag(np.asarray(atoms.cell))
    tree = cKDTree(np.mod(atoms.positions, box), boxsize=box)
    pairs = tree.query_pairs(d.max(), output_type="ndarray")
    if len(pairs) == 0:
        return
    x = atoms.positions[pairs[:, 0]] - atoms.positions[pairs[:, 1]]
    x -= box * np.round(x / box)
    dist = np.linalg.norm(x, axis=1)
    contact = 0.5 * (d[pairs[:, 0]] + d[pairs[:, 1]])
    bad = dist < contact * (1.0 - tolerance)
    if np.any(bad):
        k = int(np.argmax(bad))
        i, j = pairs[k]
        raise ValueError(f"positions: spheres {i} and {j} overlap (distance "
                         f"{float(dist[k])!r} < contact {float(contact[k])!r})")


def _require_positive(name, value):
    if not (value > 0 and math.isfinite(value)):
        raise ValueError(f"{name} must be positive and finite, got {value}")


def _require_nonnegative(name, value):
    if not (value >= 0 and math.isfinite(value)):
        raise ValueError(f"{name} must be non-negative and finite, got {value}")

"""What every particle model shares: the checks of a scene's cell and of ASE's own
arrays, the checks of a number, and the random draws of a homogeneous gas."""

import math

import numpy as np

# the models take the checks of single numbers from here (they live in ``errors``, which
# the theory modules import without numba)
from ..errors import (  # noqa: F401
    InputTypeError,
    integer,
    real,
    require_count,
    require_nonnegative,
    require_positive,
    type_name,
)
from ..vec import dot, row

#: tolerance for "unit" axes and "perpendicular" angular velocities
ORTHONORMAL_TOLERANCE = 1e-9
#: how far outside the cell a position may be, in cell lengths: wrapping a coordinate
#: ``x`` into the box is exact only to an ulp of ``x``, and at 1e6 box lengths that is
#: 1e-10 of the box, the tolerance of the overlap check; farther out the wrapped place
#: means little, and such a position is more likely a unit or scaling slip than a run
FAR_OUTSIDE = 1e6
#: the largest cell length, in interaction ranges: an ulp of the far side of the box is
#: then 1e-11 of a particle's size
MAX_RANGES = 1e5
#: chemical symbol given to particles: not an element, so no viewer guesses chemistry
SYMBOL = "X"


def gas_atoms(positions, side, pbc=True):
    """``Atoms`` of ``SYMBOL`` particles at ``positions`` in a cube of ``side``, periodic
    along ``pbc`` (walls close the other directions, ``docs/walls.md``).

    Made from atomic numbers: ASE's parser of a formula string (``"X" * n``) takes
    about 25 s for a million particles (measured, ``benchmarks/bench_build.py``).
    """
    from ase import Atoms
    from ase.data import atomic_numbers

    n = len(positions)
    return Atoms(numbers=np.full(n, atomic_numbers[SYMBOL]), positions=positions,
                 cell=[side] * 3, pbc=pbc)


def require_pbc(pbc):
    """``pbc`` (one bool or three) as three bools, else an error naming ``pbc``."""
    value = np.asarray(pbc)
    if value.dtype != bool or value.shape not in ((), (3,)):
        raise ValueError(f"pbc must be True, False or three of them (periodic along x, y, "
                         f"z; walls close the others), got {pbc!r}")
    return np.broadcast_to(value, (3,)).copy()


#: how far a particle may reach beyond a wall, relative to the cell length (the
#: round-off of a state synchronised at a wall contact is far below it)
INSIDE_TOLERANCE = 1e-9


def check_walled(atoms, extent, what):
    """Every particle inside the cell along the directions walls close (``atoms.pbc``
    false): its centre at least its ``extent`` (``(N, 3)``, half its size along each
    axis: a sphere's radius, a needle's ``L |u_k| / 2``) from each wall, to
    ``INSIDE_TOLERANCE`` of the cell length."""
    closed = ~np.asarray(atoms.pbc, dtype=bool)
    if not closed.any():
        return
    lengths = np.diag(np.asarray(atoms.cell))
    pos = atoms.positions
    for k in np.flatnonzero(closed):
        tol = INSIDE_TOLERANCE * lengths[k]
        low = pos[:, k] - extent[:, k]
        high = pos[:, k] + extent[:, k]
        i = first((low < -tol) | (high > lengths[k] + tol))
        if i is not None:
            axis = "xyz"[k]
            raise ValueError(
                f"positions: {what} {i} reaches from {axis} = {float(low[i])!r} to "
                f"{float(high[i])!r}, outside the cell [0, {float(lengths[k])!r}] along "
                f"{axis}, which walls close (atoms.pbc[{k}] is False): along a walled "
                "direction every particle must lie inside the cell")


def first(bad):
    """Index of the first particle flagged in ``bad``, ``None`` if none is."""
    return int(np.argmax(bad)) if np.any(bad) else None


def check_common(atoms):
    """The cell, positions, momenta and masses of a scene of at least one particle."""
    n = len(atoms)
    if n < 1:
        raise ValueError("atoms: a scene needs at least one particle")
    check_cell(atoms)
    check_finite("positions", atoms.positions, (n, 3))
    check_inside(atoms.positions, np.diag(np.asarray(atoms.cell)))
    momenta = atoms.get_momenta()
    check_finite("momenta", momenta, (n, 3))
    check_double(atoms, ("positions", "momenta"))
    masses = atoms.get_masses()
    check_finite("masses", masses, (n,))
    if np.any(masses <= 0):
        i = int(np.argmax(masses <= 0))
        raise ValueError(f"masses must be positive; particle {i} has mass = {float(masses[i])!r}")
    check_info(atoms.info)
    with np.errstate(over="ignore"):
        velocities = momenta / masses[:, None]
    i = first(~np.isfinite(velocities).all(axis=1))
    if i is not None:
        raise ValueError(f"momenta: particle {i} has the velocity p/m = "
                         f"{velocities[i].tolist()!r} (momenta {momenta[i].tolist()!r}, mass "
                         f"{float(masses[i])!r}), beyond floating point")


def check_double(atoms, names):
    """The arrays ``names`` that a run writes its state back into are float64: ASE
    writes into an existing array in place, so integers or float32 would silently
    truncate the state at every sample."""
    for name in names:
        a = atoms.arrays.get(name)
        if a is not None and a.dtype != np.float64:
            raise InputTypeError(
                f"{name} must be a float64 array (the run writes its state back into it, "
                f"and {a.dtype} would truncate it), not {type_name(a)}; "
                f"atoms.arrays[{name!r}] = atoms.arrays[{name!r}].astype(float) converts it")


def check_info(info):
    """The entries of ``atoms.info`` a run continues from (a frame read back): ``time``
    finite, ``collisions`` a count, ``initial_energy`` non-negative and finite."""
    if "time" in info:
        t = real("atoms.info['time']", info["time"], "a finite number")
        if not math.isfinite(t):
            raise ValueError(f"atoms.info['time'] must be finite, got {info['time']!r}")
    if "collisions" in info:
        c = integer("atoms.info['collisions']", info["collisions"],
                    "a non-negative integer")
        if not 0 <= c < 2**62:
            raise ValueError(f"atoms.info['collisions'] must be a non-negative integer "
                             f"(a count), got {info['collisions']!r}")
    if "initial_energy" in info:
        e = real("atoms.info['initial_energy']", info["initial_energy"],
                 "a non-negative finite number")
        if not (e >= 0 and math.isfinite(e)):
            raise ValueError(f"atoms.info['initial_energy'] must be non-negative and "
                             f"finite, got {info['initial_energy']!r}")


def check_energy(model, atoms):
    """The scene's kinetic energy, translational and rotational, finite: a state whose
    energy overflows cannot be run (every collision computes it in part)."""
    arrays = {name: atoms.arrays[name] for name in model.arrays}
    with np.errstate(over="ignore", invalid="ignore"):
        e_tr, e_rot = model.energies(atoms.get_masses(), atoms.get_velocities(), arrays)
    for what, e, field in (("translational", e_tr, "momenta"),
                           ("rotational", e_rot, "angular_velocity")):
        if not math.isfinite(e):
            raise ValueError(f"{field}: the {what} kinetic energy of the scene overflows "
                             f"(= {e!r}); scale the {field} down, or the units")


def check_inside(positions, lengths):
    """Positions within ``FAR_OUTSIDE`` cell lengths of the cell."""
    with np.errstate(over="ignore"):
        far = np.abs(positions) / lengths
    i = first(np.any(far > FAR_OUTSIDE, axis=1))
    if i is not None:
        raise ValueError(
            f"positions: particle {i} is at {positions[i].tolist()!r}, "
            f"{float(far[i].max()):.3g} cell lengths outside the cell "
            f"{lengths.tolist()!r} (at most {FAR_OUTSIDE:g} are accepted: wrapped into the "
            "box, a position that far out keeps too few digits to place the particle; "
            "check the units and scaling of the positions)")


def outside_note(positions, lengths, i, what="particle"):
    """`` (particle i at x, outside the cell, wrapped to y)`` if ``i`` lies outside the
    cell, else an empty string: what an error about a wrapped position should say."""
    x = positions[i]
    if np.all((x >= 0) & (x < lengths)):
        return ""
    return (f" ({what} {i} was at {x.tolist()!r}, outside the cell "
            f"{lengths.tolist()!r}, and was wrapped to {np.mod(x, lengths).tolist()!r})")


def check_positive_array(atoms, name, what):
    """``atoms.arrays[name]`` finite, of shape ``(N,)`` and positive (``what``: the
    particle's name in the message)."""
    value = atoms.arrays[name]
    check_finite(name, value, (len(atoms),))
    if np.any(value <= 0):
        i = int(np.argmax(value <= 0))
        raise ValueError(f"{name} must be positive; {what} {i} has {name} = "
                         f"{float(value[i])!r}")


def check_cell(atoms):
    # a direction with pbc false is closed by walls (docs/walls.md)
    cell = np.asarray(atoms.cell)
    if not np.all(np.isfinite(cell)):
        raise ValueError(f"cell must be finite, got {cell.tolist()}")
    if np.any(np.abs(cell - np.diag(np.diag(cell))) > 0):
        raise ValueError("cell must be orthorhombic (a diagonal matrix): skewed cells are "
                         f"not supported by the engine; got {cell.tolist()}")
    if np.any(np.diag(cell) <= 0):
        raise ValueError(f"cell lengths must be positive, got {np.diag(cell).tolist()}")


def check_range(atoms, reach):
    """Cell lengths from 3 to ``MAX_RANGES`` interaction ranges ``reach``, and positions
    that keep a fine fraction of ``reach`` when wrapped into the box."""
    lengths = np.diag(np.asarray(atoms.cell))
    if np.any(lengths < 3.0 * reach):
        raise ValueError(
            f"cell lengths {lengths.tolist()} must be at least 3 times the interaction range "
            f"{float(reach)!r} (needle length or sphere diameter), so that linked cells can "
            "hold it")
    if np.any(lengths > MAX_RANGES * reach):
        raise ValueError(
            f"cell lengths {lengths.tolist()} must be at most {MAX_RANGES:g} times the "
            f"interaction range {float(reach)!r}: near the far side of a larger box a "
            "position keeps less than 1e-11 of a particle's size")
    i = first(np.any(np.abs(atoms.positions) > FAR_OUTSIDE * reach, axis=1))
    if i is not None:
        raise ValueError(
            f"positions: particle {i} is at {atoms.positions[i].tolist()!r}, more than "
            f"{FAR_OUTSIDE:g} interaction ranges ({float(reach)!r}) from the origin: "
            "wrapped into the box it would keep less than 1e-10 of a particle's size"
            + outside_note(atoms.positions, lengths, i))


def check_finite(name, value, shape):
    """``value`` real numbers of shape ``shape``, all finite."""
    value = np.asarray(value)
    if value.dtype.kind not in "iuf":
        raise InputTypeError(f"{name} must hold real numbers (integers or floats), not "
                             f"{type_name(value)}")
    if value.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {value.shape}")
    if not np.all(np.isfinite(value)):
        i = int(np.argmax(~np.isfinite(value).reshape(len(value), -1).all(axis=1)))
        raise ValueError(f"{name} contains NaN or infinite values; particle {i} has "
                         f"{name} = {value[i].tolist()!r}")


def thermal_velocities(rng, n, mass, temperature):
    """Gaussian velocities of ``n`` particles, zero total momentum, rescaled to the
    temperature ``m <v^2>/3`` exactly."""
    v = rng.normal(size=(n, 3))
    if n > 1:
        v -= v.mean(axis=0)
    e = np.sum(v**2)
    if e > 0:
        v *= math.sqrt(3.0 * n * temperature / (mass * e))
    else:
        v[:] = 0.0
    return v


def require_finite_draw(what, values, **scale):
    """Refuse a random draw ``(n, 3)`` of a scene builder that left floating point,
    naming the arguments ``scale`` that set its size (the state's own check would name
    only the array): components that overflow, or particles whose squared speed
    underflows (no energy or direction can then be computed from them)."""
    square = np.sum(values * values, axis=1)
    underflow = (square < np.finfo(np.float64).tiny) & np.any(values != 0.0, axis=1)
    if not np.all(np.isfinite(values)) or np.any(underflow):
        given = ", ".join(f"{name}={value!r}" for name, value in scale.items())
        raise ValueError(f"{what} drawn at {given} are beyond floating point (overflow "
                         "or underflow)")


def spatial_order(positions, side, cell):
    """Positions sorted by the linked cell (of side about ``cell``) that holds them.

    Particles are labelled arbitrarily in a random gas; giving neighbours nearby labels
    keeps their data close in memory, which the event engine's cell searches reward.
    """
    # at most 2^20 cells a side, so that the key fits an int64 (a dilute box of
    # 1e52 cells a side overflowed it; found by the fuzz suite)
    nc = max(1, int(min(side / cell, 2.0**20)))
    c = np.minimum((positions / (side / nc)).astype(np.int64), nc - 1)
    key = (c[:, 2] * nc + c[:, 1]) * nc + c[:, 0]
    return positions[np.argsort(key, kind="stable")]


def kinetic_energy_with_spin(p):
    """Total kinetic energy of an engine state with ``angular_velocity`` and a scalar
    ``inertia`` per particle (the compiled ``kinetic_energy`` hook of needles and of
    spinning spheres)."""
    e = 0.0
    for i in range(p.vel.shape[0]):
        v = row(p.vel, i)
        w = row(p.angular_velocity, i)
        e += p.mass[i] * dot(v, v) + p.inertia[i] * dot(w, w)
    return 0.5 * e

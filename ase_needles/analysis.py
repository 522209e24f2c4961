"""Observables of a scene: energies and temperatures per particle (physics.md section 3)."""

import numpy as np


def translational_energy(atoms):
    """Total translational kinetic energy ``sum m v^2 / 2`` (ASE's kinetic energy)."""
    return float(atoms.get_kinetic_energy())


def rotational_energy(atoms):
    """Total rotational kinetic energy ``sum I w^2 / 2`` of needles (0 for spheres)."""
    if "angular_velocity" not in atoms.arrays:
        return 0.0
    w = atoms.arrays["angular_velocity"]
    return 0.5 * float(np.sum(atoms.arrays["inertia"] * np.sum(w * w, axis=1)))


def temperatures(atoms):
    """``(T_tr, T_rot)`` per particle: ``T_tr = m <v^2>/3``, ``T_rot = I <w^2>/2``.

    ``T_rot`` is ``nan`` for spheres, which carry no rotation.
    """
    n = len(atoms)
    t_tr = 2.0 * translational_energy(atoms) / (3.0 * n)
    t_rot = rotational_energy(atoms) / n if "angular_velocity" in atoms.arrays else np.nan
    return t_tr, t_rot

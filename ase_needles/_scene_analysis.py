"""The base of the package's MDAnalysis analyses (``ase_needles.analysis`` and
``ase_needles.statistics``): the atom group of any accepted input and the
double-precision frame access. Its own module so that either of the two can be imported
first.
"""

import os

import numpy as np
from MDAnalysis.analysis.base import AnalysisBase


def _as_atomgroup(atoms):
    """An ``AtomGroup`` from a Universe, AtomGroup, file name or ASE ``Atoms`` frames."""
    import MDAnalysis as mda
    from ase import Atoms

    from . import mda as needles_mda

    if isinstance(atoms, mda.core.groups.AtomGroup):
        return atoms
    if isinstance(atoms, mda.Universe):
        return atoms.atoms
    if isinstance(atoms, (str, os.PathLike)):
        return mda.Universe(os.fspath(atoms)).atoms
    if isinstance(atoms, (Atoms, needles_mda.AtomsFrames)) or (
            isinstance(atoms, (list, tuple)) and atoms and isinstance(atoms[0], Atoms)):
        return needles_mda.universe_from_atoms(atoms).atoms
    raise TypeError(f"expected a Universe, AtomGroup, file name or ASE Atoms frames, "
                    f"got {type(atoms).__name__}")


class _SceneAnalysis(AnalysisBase):
    """Shared frame access of the analyses: double-precision state of the atom group."""

    def __init__(self, atoms, verbose=False, **kwargs):
        self.atomgroup = _as_atomgroup(atoms)
        super().__init__(self.atomgroup.universe.trajectory, verbose=verbose, **kwargs)
        self._n_system = self.atomgroup.universe.atoms.n_atoms
        self._ix = self.atomgroup.ix

    def _data(self, name, required=True):
        value = self._ts.data.get(name)
        if value is None:
            if required:
                raise KeyError(f"frame {self._ts.frame} carries no {name!r} array")
            return None
        return np.asarray(value)[self._ix]

    def _masses(self):
        m = self._data("masses", required=False)
        return self.atomgroup.masses.astype(np.float64) if m is None else m

    def _velocities(self):
        p = self._data("momenta", required=False)
        m = self._data("masses", required=False)
        if p is not None and m is not None:
            return p / m[:, None]
        return self.atomgroup.velocities.astype(np.float64)

    def _lattice(self):
        lattice = self._ts.data.get("lattice")
        if lattice is None:
            if self._ts.dimensions is None:
                raise ValueError(f"frame {self._ts.frame} has no box")
            lattice = self._ts.triclinic_dimensions
        return np.asarray(lattice, dtype=np.float64)

    def _current_lattice(self):
        ts = self.atomgroup.universe.trajectory.ts
        lattice = ts.data.get("lattice")
        if lattice is None:
            if ts.dimensions is None:
                raise ValueError("the trajectory has no box")
            lattice = ts.triclinic_dimensions
        return np.asarray(lattice, dtype=np.float64)

    def _prepare(self):
        self.results.time = np.full(self.n_frames, np.nan)
        self.results.collisions_per_particle = np.full(self.n_frames, np.nan)

    def _single_frame(self):
        i = self._frame_index
        self.results.time[i] = self._ts.time
        collisions = self._ts.data.get("collisions")
        if collisions is not None:
            self.results.collisions_per_particle[i] = 2.0 * float(collisions) / self._n_system

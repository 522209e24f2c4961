"""Extended-XYZ trajectories at full double precision, flushed per frame.

ASE's own extxyz writer prints 8 decimals; event-driven states need all 17 significant
digits to continue a run from a frame. ``ase.io.read`` reads these files back unchanged
(the columns are ASE's own array names), and so does any extended-XYZ reader.

Columns: ``species``, ``pos``, ``momenta``, ``masses`` and, for needles, ``axis``,
``angular_velocity``, ``length``, ``inertia``, or, for spheres, ``diameter``. The comment
line carries the ``Lattice`` and ``atoms.info`` (``time``, ``collisions``,
``restitution``, ``collision_time``, ...).
"""

import io as _io
import os

import numpy as np
from ase.io.extxyz import key_val_dict_to_str

from .scene import NEEDLE_ARRAYS, SPHERE_ARRAYS

_SCALAR = "%.17g"


def _columns(atoms):
    cols = [("momenta", atoms.get_momenta()), ("masses", atoms.get_masses())]
    names = NEEDLE_ARRAYS if "axis" in atoms.arrays else SPHERE_ARRAYS
    cols += [(name, atoms.arrays[name]) for name in names]
    return cols


def format_frame(atoms):
    """The extended-XYZ text of one frame, every float with 17 significant digits."""
    n = len(atoms)
    cols = [("pos", atoms.positions)] + _columns(atoms)
    props = ["species:S:1"]
    blocks = []
    for name, value in cols:
        value = np.asarray(value, dtype=np.float64).reshape(n, -1)
        props.append(f"{name}:R:{value.shape[1]}")
        blocks.append(value)
    lattice = " ".join(repr(float(x)) for x in np.asarray(atoms.cell).T.reshape(9, order="F"))
    info = dict(atoms.info)
    info["pbc"] = atoms.get_pbc()
    comment = f'Lattice="{lattice}" Properties={":".join(props)} {key_val_dict_to_str(info)}'
    data = np.hstack(blocks)
    buf = _io.StringIO()
    buf.write(f"{n}\n{comment}\n")
    symbols = atoms.get_chemical_symbols()
    # one format string for the whole row keeps this a single C-level formatting per line
    fmt = "%s " + " ".join([_SCALAR] * data.shape[1]) + "\n"
    for sym, rowdata in zip(symbols, data.tolist(), strict=True):
        buf.write(fmt % (sym, *rowdata))
    return buf.getvalue()


class ExtxyzWriter:
    """Appends frames to an extended-XYZ file, flushing (and syncing) each one.

    Parameters
    ----------
    filename : str or path
        File to write.
    append : bool
        Keep existing frames (a resumed run) instead of starting a new file.
    fsync : bool
        Also ``os.fsync`` after every frame, so a crash of the machine loses nothing.
    """

    def __init__(self, filename, append=False, fsync=False):
        self.filename = os.fspath(filename)
        self._file = open(self.filename, "a" if append else "w")
        self._fsync = fsync
        self.frames = 0

    def write(self, atoms):
        self._file.write(format_frame(atoms))
        self._file.flush()
        if self._fsync:
            os.fsync(self._file.fileno())
        self.frames += 1

    def close(self):
        if not self._file.closed:
            self._file.close()

    def __enter__(self):
        return self

    def __exit__(self, *args):
        self.close()


def read_trajectory(filename, index=":"):
    """Frames of a trajectory written here, as ASE ``Atoms`` (``ase.io.read``)."""
    from ase.io import read

    return read(filename, index=index, format="extxyz")


def last_frame(filename):
    """The last complete frame of a trajectory: the state to continue a run from."""
    return read_trajectory(filename, index=-1)

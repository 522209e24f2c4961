"""Extended-XYZ trajectories at full double precision, flushed per frame.

ASE's own extxyz writer prints 8 decimals; event-driven states need all 17 significant
digits to continue a run from a frame. ``ase.io.read`` reads these files back unchanged
(the columns are ASE's own array names), and so does any extended-XYZ reader.

Columns: ``species``, ``pos``, ``momenta``, ``masses`` and the arrays of the scene's
particle model (``ParticleModel.arrays``): for needles ``axis``, ``angular_velocity``,
``length``, ``inertia``; for spheres ``diameter``, and for spinning (rough) spheres also
``angular_velocity`` and ``inertia``. The comment
line carries the ``Lattice`` and ``atoms.info`` (``time``, ``collisions``,
``restitution``, ``collision_time``, ...).

Viewer columns follow the state, derived from it and written with 9 significant digits
(single precision, enough for a picture); they are not part of the state and
``read_trajectory`` drops them:

- needles: ``orientation`` (4 components), the unit quaternion in (x, y, z, w) order that
  rotates the local z axis onto ``axis`` (OVITO's ``Orientation`` property; ASE's own
  quaternions are (w, x, y, z)), and ``aspherical_shape`` (3 components)
  ``(r, r, L)`` with ``r = NEEDLE_DISPLAY_RADIUS * L`` (OVITO's ``Aspherical Shape``; for
  its cylinder shape x is the radius and z the length along the local z axis). In OVITO,
  set the particle shape to *Cylinder* (Particles visual element, or the particle type
  ``X``) to see the needles as rods of their true length and direction;
- spheres: ``radius`` (OVITO's ``Radius``), half the ``diameter``.

``ase gui`` reads the files as they are (it draws every particle as a ball of the radius
it keeps per element; the arrays can be inspected and used for colouring).
"""

import io as _io
import os

import numpy as np
from ase.io.extxyz import key_val_dict_to_str

from .models import model_for
from .models.needles import DISPLAY_RADIUS as NEEDLE_DISPLAY_RADIUS
from .models.needles import needle_orientation

_SCALAR = "%.17g"
#: significant digits of the viewer columns (derived from the state, for display only)
_VIEWER = "%.9g"
#: columns derived from the state for viewers; dropped by ``read_trajectory``
VIEWER_ARRAYS = ("orientation", "aspherical_shape", "radius")

__all__ = ["ExtxyzWriter", "format_frame", "complete_frames", "read_trajectory",
           "last_frame", "needle_orientation", "NEEDLE_DISPLAY_RADIUS", "VIEWER_ARRAYS"]


def _model(atoms):
    model = model_for(atoms.arrays)
    if model is None:
        raise ValueError("atoms carry the arrays of no single particle model: not a scene "
                         "of ase_needles (see ase_needles.scene)")
    return model


def _columns(atoms, model):
    cols = [("momenta", atoms.get_momenta()), ("masses", atoms.get_masses())]
    cols += [(name, atoms.arrays[name]) for name in model.arrays]
    return cols


#: the periodic images of the dynamics (``EventDrivenDynamics``), written when present
IMAGE = "image"


def format_frame(atoms):
    """The extended-XYZ text of one frame.

    The state columns carry every float with 17 significant digits; the viewer columns
    (``VIEWER_ARRAYS``, derived from the state) 9.
    """
    n = len(atoms)
    model = _model(atoms)
    cols = [("pos", atoms.positions)] + _columns(atoms, model)
    images = [(IMAGE, atoms.arrays[IMAGE])] if IMAGE in atoms.arrays else []
    viewer = model.viewer_columns(atoms.arrays)
    props = ["species:S:1"]
    blocks = []
    formats = []
    for k, (name, value) in enumerate(cols + images + viewer):
        value = np.asarray(value, dtype=np.float64).reshape(n, -1)
        integer = k >= len(cols) and k < len(cols) + len(images)
        props.append(f"{name}:{'I' if integer else 'R'}:{value.shape[1]}")
        blocks.append(value)
        form = "%d" if integer else _SCALAR if k < len(cols) else _VIEWER
        formats += [form] * value.shape[1]
    lattice = " ".join(repr(float(x)) for x in np.asarray(atoms.cell).T.reshape(9, order="F"))
    info = dict(atoms.info)
    info["pbc"] = atoms.get_pbc()
    comment = f'Lattice="{lattice}" Properties={":".join(props)} {key_val_dict_to_str(info)}'
    data = np.hstack(blocks)
    buf = _io.StringIO()
    buf.write(f"{n}\n{comment}\n")
    symbols = atoms.get_chemical_symbols()
    # one format string for the whole row keeps this a single C-level formatting per line
    fmt = "%s " + " ".join(formats) + "\n"
    for sym, rowdata in zip(symbols, data.tolist(), strict=True):
        buf.write(fmt % (sym, *rowdata))
    return buf.getvalue()


class ExtxyzWriter:
    """Appends frames to an extended-XYZ file, flushing (and syncing) each one.

    Each frame goes to the file in one unbuffered write, so a run killed between frames
    leaves whole frames only; killed during a write (a fatal signal can cut a long write
    short) it leaves whole frames and a truncated last one, which ``read_trajectory`` and
    ``last_frame`` leave out and which appending (a resumed run) first cuts off, so the
    file is whole again for every reader.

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
        if append and os.path.exists(self.filename):
            _, end = complete_frames(self.filename)
            if end < os.path.getsize(self.filename):
                os.truncate(self.filename, end)
        self._file = open(self.filename, "ab" if append else "wb", buffering=0)
        self._fsync = fsync
        self.frames = 0

    def write(self, atoms):
        view = memoryview(format_frame(atoms).encode())
        while len(view):
            view = view[self._file.write(view):]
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


def complete_frames(filename, block=1 << 20):
    """Number of complete frames at the start of an extended-XYZ file and the byte offset
    where they end.

    A frame is complete when its header line gives a particle count ``n`` and the
    ``n + 2`` lines of the frame all end with a newline (every line this module writes
    does): a run stopped while writing leaves a truncated last frame, which is not
    counted, and neither is anything after it.
    """
    count, end = 0, 0
    with open(filename, "rb") as f:
        while True:
            f.seek(end)
            head = f.readline()
            if not head.endswith(b"\n"):
                break
            try:
                n = int(head.split()[0])
            except (ValueError, IndexError):
                break
            stop = _after_lines(f, n + 1, block)
            if stop is None:
                break
            count, end = count + 1, stop
    return count, end


def _after_lines(f, lines, block):
    """Offset just past the ``lines``-th newline from the current position, or None."""
    position = f.tell()
    while lines > 0:
        chunk = f.read(block)
        if not chunk:
            return None
        newline = np.flatnonzero(np.frombuffer(chunk, dtype=np.uint8) == 10)
        if len(newline) >= lines:
            return position + int(newline[lines - 1]) + 1
        lines -= len(newline)
        position += len(chunk)
    return position


def read_trajectory(filename, index=":"):
    """Frames of a trajectory written here, as ASE ``Atoms`` (``ase.io.read``).

    Only complete frames count (``complete_frames``): a truncated last frame, left by a
    run killed while writing, is left out, and ``index`` counts the complete frames
    (``-1`` is the last complete one). The viewer columns (``VIEWER_ARRAYS``) are
    dropped, so the frames carry the state only and no derived array can go stale when a
    run continues from one.
    """
    from ase.io import read

    count, end = complete_frames(filename)
    if end == os.path.getsize(filename):
        out = read(filename, index=index, format="extxyz")
    else:
        picked = range(count)[_parse_index(index) if isinstance(index, str) else index]
        if isinstance(picked, range):
            lo = min(picked, default=0)
            block = (read(filename, index=slice(lo, max(picked) + 1), format="extxyz")
                     if len(picked) else [])
            out = [block[k - lo] for k in picked]
        else:
            out = read(filename, index=picked, format="extxyz")
    for atoms in out if isinstance(out, list) else [out]:
        for name in VIEWER_ARRAYS:
            if name in atoms.arrays:
                del atoms.arrays[name]
    return out


def _parse_index(text):
    if ":" not in text:
        return int(text)
    parts = [int(x) if x.strip() else None for x in text.split(":")]
    return slice(*parts)


def last_frame(filename):
    """The last complete frame of a trajectory: the state to continue a run from."""
    count, _ = complete_frames(filename)
    if count == 0:
        raise ValueError(f"{os.fspath(filename)}: no complete frame")
    return read_trajectory(filename, index=count - 1)

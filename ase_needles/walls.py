"""Walls closing the non-periodic directions of a scene (``docs/walls.md``).

A direction in which the scene's ``Atoms`` are not periodic (``atoms.pbc[k]`` false) is
closed by two flat walls, at the cell's faces ``x_k = 0`` and ``x_k = L_k``. Each is one
of

- ``Wall(restitution=1.0)``: a smooth hard wall; the normal velocity of the contact point
  (a sphere's centre, a needle's tip) becomes ``-restitution`` times itself;
- ``ThermalWall(temperature, seed=None)``: a particle leaves it with a velocity (and an
  angular velocity) drawn from the Maxwellian at ``temperature``, weighted by the normal
  speed of its contact point, as a gas in equilibrium at that temperature would
  (``docs/walls.md``, "Thermal wall").

``EventDrivenDynamics(atoms, dt, restitution=e, walls=...)`` takes ``walls`` as one wall
for every closed face, or a dict by face (``"x-"``, ``"x+"``, ``"y-"``, ..., ``"z+"``;
``-`` the face at 0) or by axis (``"z"``: one wall for both faces or a pair ``(lower,
upper)``); closed faces not named get an elastic ``Wall()``, and so does every closed face
when ``walls`` is ``None``.

Here the public wall objects and their translation into the compiled boundary
(``engine.boundaries.Walls``), and the record of the walls in a frame
(``atoms.info["walls"]``, ``"walls_rng"``) from which a resumed run rebuilds them
(``from_info``; ``docs/walls.md``, "Frames and resuming").
"""

import math
import re
from dataclasses import dataclass

import numpy as np

from .errors import InputTypeError, is_real, type_name

#: the faces, in the engine's order ``2 k + upper``
FACES = ("x-", "x+", "y-", "y+", "z-", "z+")
AXES = ("x", "y", "z")


def _text(x):
    """``x`` as the shortest text that reads back as the same float (``repr``), without
    a trailing ``.0``: ``1`` and ``0.6`` as before, ``0.123456789`` in full."""
    text = repr(float(x))
    return text[:-2] if text.endswith(".0") else text


def _real(name, value, what):
    if not is_real(value):
        raise InputTypeError(f"{name} must be {what}, not {type_name(value)}")
    return float(value)


@dataclass(frozen=True)
class Wall:
    """A flat, smooth, hard wall.

    Parameters
    ----------
    restitution : float
        ``e_w`` in ``[0, 1]``: the normal velocity of the contact point (a sphere's
        centre, a needle's tip) becomes ``-e_w`` times itself; 1 (the default) is
        elastic. The TC model (``collision_time``) makes a wall contact elastic too when
        it comes that soon after the particle's previous collision.
    """

    restitution: float = 1.0

    def __post_init__(self):
        e = _real("restitution", self.restitution, "a number in [0, 1]")
        if not 0.0 <= e <= 1.0:
            raise ValueError(f"Wall restitution must be in [0, 1], got {self.restitution!r}")
        object.__setattr__(self, "restitution", e)

    def describe(self):
        return f"wall(e={_text(self.restitution)})"


@dataclass(frozen=True)
class ThermalWall:
    """A thermal wall: a particle leaves it with velocities drawn at ``temperature``.

    Parameters
    ----------
    temperature : float
        Positive, an energy (as the scenes' temperatures).
    seed : int or None
        Seed of the wall's own random stream (``numpy.random.SeedSequence``);
        ``None`` draws one from the operating system. Each face has its own stream, kept
        across rebuilds of the engine, so a run is reproducible from its seeds.
    """

    temperature: float
    seed: object = None

    def __post_init__(self):
        t = _real("temperature", self.temperature, "a positive finite number")
        if not (t > 0.0 and math.isfinite(t)):
            raise ValueError(f"ThermalWall temperature must be positive and finite, got "
                             f"{self.temperature!r}")
        object.__setattr__(self, "temperature", t)
        if self.seed is not None:
            try:
                np.random.SeedSequence(self.seed)
            except (TypeError, ValueError) as err:
                raise ValueError(f"ThermalWall seed must be None or a non-negative "
                                 f"integer, got {self.seed!r}") from err

    def describe(self):
        return f"thermal(T={_text(self.temperature)})"


_WALL_TYPES = (Wall, ThermalWall)


def _check_wall(name, value):
    if not isinstance(value, _WALL_TYPES):
        raise InputTypeError(f"{name} must be a Wall or a ThermalWall, not "
                             f"{type_name(value)}")
    return value


def resolve(walls, pbc):
    """The wall of every face (``None`` on periodic faces) from the ``walls`` argument.

    Parameters
    ----------
    walls : None, Wall, ThermalWall or dict
        See the module documentation.
    pbc : 3 bools
        ``atoms.pbc``: the directions that are periodic.

    Returns
    -------
    tuple of 6
        In the order of ``FACES``.

    Raises
    ------
    ValueError
        Naming ``walls`` (and the face): an unknown face or axis, a wall on a periodic
        face, a pair that is not two walls (``InputTypeError``, also a ``TypeError``, for
        a value that is not a wall).
    """
    pbc = np.broadcast_to(np.asarray(pbc, dtype=bool), (3,))
    faces = [None if pbc[f // 2] else Wall() for f in range(6)]
    if walls is None:
        return tuple(faces)
    if isinstance(walls, _WALL_TYPES):
        if pbc.all():
            raise ValueError(f"walls={walls!r}: the cell is periodic in every direction "
                             f"(atoms.pbc = {pbc.tolist()}); set atoms.pbc[k] = False for "
                             "the directions that walls close")
        return tuple(None if pbc[f // 2] else walls for f in range(6))
    if not isinstance(walls, dict):
        raise InputTypeError(f"walls must be None, a Wall, a ThermalWall or a dict by face "
                             f"({', '.join(FACES)}) or axis (x, y, z), not {type_name(walls)}")
    named = {}
    for key, value in walls.items():
        if key in AXES:
            k = AXES.index(key)
            if isinstance(value, (tuple, list)):
                if len(value) != 2:
                    raise ValueError(f"walls[{key!r}] must be one wall or a pair (lower, "
                                     f"upper), got {len(value)} items")
                pair = (_check_wall(f"walls[{key!r}][0]", value[0]),
                        _check_wall(f"walls[{key!r}][1]", value[1]))
            else:
                pair = (_check_wall(f"walls[{key!r}]", value),) * 2
            targets = ((2 * k, pair[0]), (2 * k + 1, pair[1]))
        elif key in FACES:
            k = FACES.index(key) // 2
            targets = ((FACES.index(key), _check_wall(f"walls[{key!r}]", value)),)
        else:
            raise ValueError(f"walls: unknown face {key!r}; the faces are "
                             f"{', '.join(FACES)} and the axes x, y, z")
        if pbc[k]:
            raise ValueError(f"walls[{key!r}]: the cell is periodic along {AXES[k]} "
                             f"(atoms.pbc[{k}] is True); walls close only directions with "
                             "atoms.pbc false")
        for f, wall in targets:
            if f in named:
                raise ValueError(f"walls: the face {FACES[f]} is given twice (as "
                                 f"{named[f]!r} and as {key!r})")
            named[f] = key
            faces[f] = wall
    return tuple(faces)


def boundary(faces, rng=None):
    """The compiled boundary of the walls ``faces`` (``resolve``): ``Periodic()`` if none,
    else ``engine.boundaries.Walls`` with its random streams (``rng``: an existing state
    to carry on, else seeded from the thermal walls' seeds)."""
    # imported here: the wall objects need no numba
    from .engine.boundaries import HARD, OPEN, THERMAL, Periodic, Walls, seed_streams

    if all(w is None for w in faces):
        return Periodic()
    kind = np.array([OPEN if w is None else THERMAL if isinstance(w, ThermalWall) else HARD
                     for w in faces], dtype=np.int64)
    restitution = np.array([w.restitution if isinstance(w, Wall) else 1.0 for w in faces])
    temperature = np.array([w.temperature if isinstance(w, ThermalWall) else 0.0
                            for w in faces])
    if rng is None:
        rng = seed_streams([w.seed if isinstance(w, ThermalWall) else 0 for w in faces])
    return Walls(kind, restitution, temperature, rng)


def describe(faces):
    """The ``atoms.info["walls"]`` entry of the walls ``faces``: ``"z-:wall(e=1) ..."``
    (empty if none), every number in full (``from_info`` reads back the same walls)."""
    return " ".join(f"{name}:{w.describe()}" for name, w in zip(FACES, faces, strict=True)
                    if w is not None)


_ENTRY = re.compile(r"^(?P<face>[xyz][-+]):(?:wall\(e=(?P<e>[^()\s]+)\)"
                    r"|thermal\(T=(?P<t>[^()\s]+)\))$")


def from_info(text, pbc):
    """The walls of every face recorded in a frame's ``atoms.info["walls"]``
    (``describe``), checked against the frame's ``pbc``; thermal walls without seeds
    (their streams are ``walls_rng``'s, ``rng_from_text``).

    Raises
    ------
    ValueError
        Naming ``atoms.info['walls']``: an entry that is not ``describe``'s, a face twice,
        a wall on a face that ``pbc`` makes periodic, or a closed face without a wall (a
        frame whose ``pbc`` was changed after it was written).
    """
    pbc = np.broadcast_to(np.asarray(pbc, dtype=bool), (3,))
    faces = [None] * 6
    for entry in str(text).split():
        m = _ENTRY.match(entry)
        if m is None:
            raise ValueError(f"atoms.info['walls']: {entry!r} is not a wall record "
                             "('z-:wall(e=1)' or 'z+:thermal(T=2)')")
        f = FACES.index(m["face"])
        if faces[f] is not None:
            raise ValueError(f"atoms.info['walls']: the face {m['face']} is given twice "
                             f"in {text!r}")
        try:
            faces[f] = (Wall(float(m["e"])) if m["e"] is not None
                        else ThermalWall(float(m["t"])))
        except ValueError as err:
            raise ValueError(f"atoms.info['walls']: {entry!r}: {err}") from None
    for f in range(6):
        if (faces[f] is None) != bool(pbc[f // 2]):
            state = "periodic" if pbc[f // 2] else "closed"
            raise ValueError(
                f"atoms.info['walls'] = {text!r} contradicts atoms.pbc = {pbc.tolist()}: "
                f"the face {FACES[f]} is {state} but the record "
                f"{'has a wall there' if faces[f] is not None else 'has none'}; give "
                "walls= for the closed faces, or delete atoms.info['walls'] (or restore "
                "pbc)")
    return tuple(faces)


def rng_to_text(rng):
    """The thermal walls' streams (``Walls.rng``, six ``uint64``) as 96 hexadecimal
    digits, what ``atoms.info["walls_rng"]`` carries."""
    return "".join(f"{int(x):016x}" for x in np.asarray(rng, dtype=np.uint64))


def rng_from_text(text):
    """The streams written by ``rng_to_text``; ``ValueError`` naming
    ``atoms.info['walls_rng']`` for anything else."""
    text = str(text)
    try:
        if len(text) != 96:
            raise ValueError
        return np.array([int(text[k:k + 16], 16) for k in range(0, 96, 16)],
                        dtype=np.uint64)
    except ValueError:
        raise ValueError("atoms.info['walls_rng'] must be 96 hexadecimal digits (six "
                         f"streams), got {text!r}") from None


def has_thermal(faces):
    """Whether any face of ``faces`` is a thermal wall (draws random numbers)."""
    return any(isinstance(w, ThermalWall) for w in faces)


def resumed(walls, pbc, info):
    """The walls of a run on ``atoms`` with ``pbc`` and ``info``, and the streams to
    carry on (``None``: seed them from the walls): ``walls`` given wins, else the
    frame's record (``from_info``), else the elastic walls of ``resolve``.

    A frame's ``walls_rng`` goes on when the walls are the recorded ones and no thermal
    wall brings a seed of its own (as a driving without a seed goes on with the frame's
    ``driving_rng``), so a resumed run draws what the interrupted one would have.
    """
    faces = resolve(walls, pbc)
    text = info.get("walls") if info is not None else None
    if not text:
        return faces, None
    recorded = from_info(text, pbc) if walls is None else None
    if recorded is not None:
        faces = recorded
    elif describe(faces) != str(text):
        return faces, None  # other walls than the frame's: a new run of its own
    if "walls_rng" not in info or not has_thermal(faces):
        return faces, None
    if any(isinstance(w, ThermalWall) and w.seed is not None for w in faces):
        return faces, None
    return faces, rng_from_text(info["walls_rng"])


__all__ = ["Wall", "ThermalWall", "FACES", "resolve", "boundary", "describe", "from_info",
           "resumed", "rng_to_text", "rng_from_text", "has_thermal"]

"""``EventDrivenDynamics``: the ASE dynamics class of ase_needles.

Follows ``ase.md.md.MolecularDynamics``: ``run(steps)`` and ``irun(steps)`` advance
``steps * timestep``, ``attach(observer, interval)`` calls observers every ``interval``
samples, ``get_time()`` gives the simulation time, and ``atoms`` is in sync with the
engine at every sample. Between samples the engine processes every collision exactly;
``timestep`` is only the sampling interval.

Hard bodies have no forces and no potential energy. The dynamics never asks a
calculator for either (``_refresh_properties`` does nothing), and gives ``atoms`` a
``HardBodyCalculator`` that says so when none is attached, so that ASE's own tools work:
``atoms.get_potential_energy()`` is 0, ``atoms.get_total_energy()`` the translational
energy, and ``dyn.attach(ase.md.MDLogger(dyn, atoms, "md.log"), interval=10)`` logs.
``logfile=`` writes ``HardBodyLogger``'s lines: ASE's ``MDLogger`` columns, then ours.
``atoms.get_kinetic_energy()`` stays the translational energy (ASE's definition from the
momenta); the rotational energy is ``rotational_energy(atoms)``.

Callbacks may change the state, as with ASE's own dynamics: after each attached
callback the dynamics compares ``atoms`` with what it last wrote there and, if positions,
momenta, masses, the cell, the periodic images or any array of the particle model
changed, validates the new state as at the start and rebuilds the engine from it
(``resync``; the cost is that of building the engine, one prediction per particle).
"""

import math
import os
import sys
import warnings

import numpy as np
from ase.calculators.calculator import Calculator, all_changes
from ase.md.logger import MDLogger
from ase.md.md import MolecularDynamics
from tqdm.auto import tqdm

from . import driving as drv
from . import engine as eng
from . import laws
from . import walls as walls_
from .errors import InputTypeError, integer, real, type_name
from .flow import flow_velocity, peculiar_temperature
from .io import ExtxyzWriter
from .models import detect

#: TC-model time of the adaptive model, as a fraction of the current mean free time
COLLISION_TIME_FRACTION = 1e-3
#: default smallest step of the needle contact search (see ``needle_kernels``)
DEFAULT_GRAZE = 1e-9
#: how far ahead a needle's full prediction searches, in mean free times (``search_horizon``);
#: measured (median collisions/s, CPU time): dense scene 19,400 at 0.75, 21,000 at 1,
#: 25,000 at 1.5, 23,400 at 2, 23,000 at 3, 15,000 at 5 (no horizon: 21,000); the moderate
#: scene the same from 1.5 to 3 within the noise (60,000 to 71,000)
HORIZON_MEAN_FREE_TIMES = 2.0
#: events processed between returns to Python (progress, Ctrl-C)
EVENT_BUDGET = 500_000
#: collisions per particle per mean free time beyond which a run is stopped as collapsed
#: (a homogeneous gas has about 1; chattering needle pairs raise it to a few)
RUNAWAY_RATE = 1e4
#: events per particle (collisions and cell crossings) one sample may be expected to take
#: before the run warns that it will take very long (``LongSampleWarning``)
LONG_SAMPLE = 1e6


class LongSampleWarning(RuntimeWarning):
    """A sample is about to start that will take more than ``LONG_SAMPLE`` events per
    particle (a timestep of very many mean free times); it runs, with a progress bar,
    and Ctrl-C stops it keeping the state reached. Make it an error with
    ``warnings.simplefilter("error", LongSampleWarning)``."""


def mean_free_time(atoms, kind=None):
    """Theory's mean free time of the scene at its current temperatures.

    The scene's particle model gives it (``ParticleModel.mean_free_time``): for needles
    ``1/omega`` of ``theory.collision_frequency`` (exact for thin elastic rods), for
    spheres the Enskog value. ``inf`` when nothing moves. ``kind`` is ignored (kept for
    old callers): the model is found from the arrays.
    """
    model = detect(atoms)
    return model.mean_free_time(atoms.get_volume(), atoms.get_masses(),
                                atoms.get_velocities(), _model_arrays(model, atoms))


def _model_arrays(model, atoms):
    return {name: atoms.arrays[name] for name in model.arrays}


#: the per-particle array of periodic images (integers): ``positions + image @ cell`` is
#: the unwrapped position; written in every trajectory frame
IMAGE = "image"
#: what in ``atoms`` a change of which leaves the particles' placement as it was
KINEMATIC = frozenset({"momenta", "angular_velocity"})
#: trajectory file names written as extended XYZ at full precision (``ExtxyzWriter``)
EXTXYZ_SUFFIXES = (".extxyz", ".xyz")


def _check_trajectory(trajectory):
    """Refuse, before any work, a trajectory that could not hold the scene's state."""
    if trajectory is None:
        return
    from ase.io.trajectory import TrajectoryWriter

    if isinstance(trajectory, TrajectoryWriter):
        raise ValueError(
            "trajectory: an ase.io.Trajectory keeps positions, momenta, masses, the cell "
            "and info, but not the per-particle arrays of a scene (axis, angular_velocity, "
            "length, inertia, diameter, image), so a run could be neither resumed nor "
            "analysed from it; give a file name ending in .extxyz instead")
    if hasattr(trajectory, "write"):
        return  # any other open writer: the caller's choice
    try:
        name = os.fspath(trajectory)
    except TypeError:
        raise InputTypeError(f"trajectory must be a file name (ending in .extxyz or .xyz) "
                             f"or an open writer, got {type_name(trajectory)}") from None
    suffix = os.path.splitext(name)[1].lower()
    if suffix in EXTXYZ_SUFFIXES:
        return
    if suffix == ".traj":
        why = ("ASE's Trajectory format (.traj) keeps positions, momenta, masses, the cell "
               "and info, but not the per-particle arrays of a scene (axis, "
               "angular_velocity, length, inertia, diameter, image), so a run could be "
               "neither resumed nor analysed from it")
    else:
        why = (f"no format that can hold the scene's state is known by the extension "
               f"{suffix or '(none)'!r}")
    stem = os.path.splitext(os.path.basename(name))[0] or "md"
    raise ValueError(
        f"trajectory={name!r}: {why}; use {stem}.extxyz (extended XYZ at full precision, "
        "read by ase.io.read, ase gui, MDAnalysis and OVITO)")


class HardBodyCalculator(Calculator):
    """The ASE calculator of hard bodies: zero potential energy and zero forces.

    Hard needles and spheres interact only at contact, through the collisions the
    dynamics processes exactly, so there is no potential energy and no force between
    collisions. ``EventDrivenDynamics`` attaches one to ``atoms`` that have no
    calculator, which is what ASE's tools need: ``atoms.get_potential_energy()``,
    ``atoms.get_total_energy()`` (translational energy only, as ASE defines it) and
    ``ase.md.MDLogger``. Stress is not implemented: the collisional pressure of a hard
    gas is not a potential's virial.
    """

    implemented_properties = ["energy", "free_energy", "energies", "forces"]
    name = "hardbody"

    def calculate(self, atoms=None, properties=("energy",), system_changes=all_changes):
        super().calculate(atoms, properties, system_changes)
        n = len(self.atoms)
        self.results = {"energy": 0.0, "free_energy": 0.0, "energies": np.zeros(n),
                        "forces": np.zeros((n, 3))}


class HardBodyLogger(MDLogger):
    """ASE's ``MDLogger`` with the columns of a granular gas after its own.

    The first columns are ``MDLogger``'s, computed as ASE computes them with the
    reduced units read as ASE's (lengths in Angstrom, masses in amu, energies in eV):
    ``Time[ps]`` is ``get_time() / (1000 fs)`` (ASE's time unit is 10.18 fs),
    ``Etot[eV]``, ``Epot[eV]`` (0: hard bodies) and ``Ekin[eV]`` (translational, ASE's
    ``get_kinetic_energy``), and ``T[K]`` (ASE's ``get_temperature``,
    ``2 Ekin / (3 N k_B)`` in kelvin: ``T[K] * ase.units.kB`` is ``T_tr``). Then, in
    reduced units: ``t`` (the simulation time), ``Coll/N`` (collisions per particle),
    and for scenes that rotate ``Erot`` (rotational energy), ``T_tr`` and ``T_rot``
    (temperatures as energies, ``analysis.temperatures``). A sheared run
    (``shear_rate``) adds ``T_pec``, the translational temperature relative to the flow
    (``flow.peculiar_temperature``): ASE's columns are the lab frame's, which count the
    flow's kinetic energy too.

    Numbers are written with 7 significant digits (``MDLogger``'s fixed decimals would
    round a cooled gas to zero). Energies are totals, or per particle with
    ``peratom=True``, as in ``MDLogger``.

    Parameters
    ----------
    dyn : EventDrivenDynamics
        The dynamics (a weak reference is kept).
    atoms : ase.Atoms
        Its atoms.
    logfile : str, path or file
        ``"-"`` for standard output.
    header, peratom, mode, comm
        As for ``ase.md.MDLogger``.
    """

    def __init__(self, dyn, atoms, logfile, header=True, peratom=False, mode="a",
                 **kwargs):
        super().__init__(dyn, atoms, logfile, header=False, peratom=peratom, mode=mode,
                         **kwargs)
        self.rotating = dyn.model.rotational_dof > 0
        per = "/N" if peratom else ""
        names = ["Time[ps]", f"Etot{per}[eV]", f"Epot{per}[eV]", f"Ekin{per}[eV]",
                 "T[K]", "t", "Coll/N"]
        if self.rotating:
            names += [f"Erot{per}[eV]", "T_tr", "T_rot"]
        self.sheared = getattr(dyn, "shear_rate", None) is not None
        if self.sheared:
            names += ["T_pec"]
        self.hdr = " ".join(f"{x:>14}" for x in names)
        self.fmt = " ".join(["%14.7g"] * len(names)) + "\n"
        if header:
            self.logfile.write(self.hdr + "\n")
            self.logfile.flush()

    def _potential_energy(self):
        return 0.0  # hard bodies, whatever calculator the user attached

    def __call__(self):
        from ase import units

        a = self.atoms
        n = len(a)
        scale = 1.0 / n if self.peratom else 1.0
        model = self.dyn.model
        arrays = _model_arrays(model, a)
        e_tr, e_rot = model.energies(a.get_masses(), a.get_velocities(), arrays)
        row = [self.dyn.get_time() / (1000 * units.fs), e_tr * scale, 0.0, e_tr * scale,
               a.get_temperature(), self.dyn.get_time(), self.dyn.collisions_per_particle]
        if self.rotating:
            t_tr, t_rot = model.temperatures(a.get_masses(), a.get_velocities(), arrays)
            row += [e_rot * scale, t_tr, t_rot]
        if self.sheared:
            row += [peculiar_temperature(a.get_masses(), a.get_velocities(), a.positions,
                                         np.asarray(a.cell), self.dyn.shear_rate)]
        self.logfile.write(self.fmt % tuple(row))
        self.logfile.flush()


#: what a sheared run writes into ``atoms.info`` (``docs/lees_edwards.md``)
SHEAR_KEYS = ("shear_rate", "box_offset", "shear_axes", "collision_virial")


def add_shear_profile(atoms, shear_rate):
    """Add the flow ``u_x = shear_rate (y - L_y / 2)`` of uniform shear to the velocities
    of ``atoms`` (the gradient along y, at rest in the middle of the box, the convention
    of ``rheology.kinetic_stress``), so that a sheared run starts in the steady flow.
    Returns ``atoms``."""
    shear_rate = real("shear_rate", shear_rate, "a finite number")
    if not math.isfinite(shear_rate):
        raise ValueError(f"shear_rate must be finite, got {shear_rate!r}")
    atoms.set_velocities(atoms.get_velocities() + flow_velocity(
        atoms.positions, np.asarray(atoms.cell), shear_rate))
    return atoms


def _images(atoms):
    """The periodic images ``atoms`` carry (``IMAGE``), checked; ``None`` if none."""
    image = atoms.arrays.get(IMAGE)
    if image is None:
        return None
    image = np.asarray(image)
    if image.shape != (len(atoms), 3) or image.dtype.kind not in "iu":
        raise ValueError(f"atoms.arrays[{IMAGE!r}] must be integers of shape "
                         f"({len(atoms)}, 3) (periodic images), got {image.dtype} "
                         f"{image.shape}")
    return image


def _name(function):
    return getattr(function, "__qualname__", None) or repr(function)


class EventDrivenDynamics(MolecularDynamics):
    """Exact event-driven dynamics of inelastic hard needles or spheres, smooth or rough.

    Parameters
    ----------
    atoms : ase.Atoms
        A scene (``needle_gas``, ``sphere_gas`` or any ``Atoms`` carrying the arrays of
        ``ase_needles.scene``); validated before anything runs. A frame read back from a
        trajectory continues the run: its ``info`` carries ``time`` and ``collisions``.
    timestep : float
        Sampling interval in simulation time (not an integration step).
    restitution : float
        Normal coefficient of restitution ``e`` in ``[0, 1]``.
    tangential_restitution : float
        Tangential restitution ``beta`` in ``[-1, 1]`` (``docs/collision_rules.md``): the
        contact points' tangential relative velocity becomes ``-beta`` times itself.
        -1 (the default) is smooth and runs the smooth kernels; +1 is perfectly rough.
        Rough spheres need ``angular_velocity`` and ``inertia`` arrays
        (``sphere_gas(..., rot_temperature=...)``). A collision made elastic by the TC
        model is also smooth.
    walls : Wall, ThermalWall or dict, optional
        The walls closing the directions in which ``atoms.pbc`` is false, at the cell's
        two faces (``ase_needles.walls``, ``docs/walls.md``): one wall for every closed
        face, or a dict by face (``"z-"``, ``"z+"``, ...) or by axis (``"z"``: one wall
        or a pair ``(lower, upper)``). Closed faces not given get an elastic ``Wall()``;
        a wall on a periodic face is refused. Every particle must lie inside the cell
        along a closed direction (needles with both tips). Wall contacts are counted in
        ``statistics()["wall_collisions"]``, not in ``collisions``. The frames record
        the walls (``atoms.info["walls"]``, and ``"walls_rng"``, the thermal walls'
        streams): without ``walls`` a frame's record is rebuilt, streams and all, and a
        record contradicting ``atoms.pbc`` is refused (``docs/walls.md``).
    shear_rate : float, optional
        Uniform shear flow with Lees-Edwards (sliding-brick) boundaries
        (``docs/lees_edwards.md``): the images across the
        ``y`` faces slide along ``x`` at ``shear_rate * L_y``, the box offset growing
        as ``shear_rate L_y t`` from ``atoms.info["box_offset"]`` (0 if absent). Flow
        along x, gradient along y, vorticity along z; every direction periodic. The
        velocities are the lab ones: the flow profile is not added to them here (start
        from ``add_shear_profile``). ``None`` (the default): plain periodic; ``0`` runs
        the Lees-Edwards code at rest. The frames carry ``shear_rate``, ``box_offset``
        (unreduced), ``shear_axes`` and ``collision_virial`` (``sum r_ij (x) Delta p_i``
        over collisions, 9 numbers; ``rheology.StressTensor``), and ``image`` such that
        ``x + image_x L_x + image_y box_offset`` is the continuous flow coordinate.
        Spheres and needles, smooth or rough.
    trajectory : str, path or writer, optional
        File receiving every ``loginterval``-th sample, flushed per frame: a name ending
        in ``.extxyz`` or ``.xyz`` gets extended XYZ at full precision
        (``ase_needles.io``), with the periodic images (``atoms.arrays["image"]``) so
        that the unwrapped motion is known. Other names are refused with a
        ``ValueError`` before anything runs, ``.traj`` too: ASE's Trajectory format
        cannot hold the scene's per-particle arrays (nor can an open
        ``ase.io.Trajectory``, refused likewise). Any other open object with
        ``write(atoms)`` is called with ``atoms``.
    logfile : str or file, optional
        ``"-"`` for standard output. A ``HardBodyLogger``: ASE's ``MDLogger`` columns
        (``Time[ps]``, ``Etot[eV]``, ``Epot[eV]``, ``Ekin[eV]``, ``T[K]``, the reduced
        units read as ASE's), then the simulation time ``t``, ``Coll/N`` and, for
        rotating scenes, ``Erot``, ``T_tr`` and ``T_rot``.
    loginterval : int
        Samples between log lines and trajectory frames.
    collision_time : float or "adaptive", optional
        TC model (Luding & McNamara 1998): a collision less than ``t_c`` after either
        partner's previous collision is elastic, which stops inelastic collapse.
        ``"adaptive"``: ``t_c`` is ``COLLISION_TIME_FRACTION`` (1e-3) of the current mean
        free time, following the cooling continuously. A number fixes ``t_c``; 0 switches
        the model off. Default (``None``): off, which is exact hard-core dynamics, and
        switched to ``"adaptive"`` with a ``RuntimeWarning`` if the run collapses (see
        ``RUNAWAY_RATE``). The model's price, measured (README, "Inelastic collapse"): every
        pair of needles pressed together by rotation rattles elastically at intervals of
        ``t_c`` while in contact, so a small ``t_c`` multiplies the collision count (1e-3
        of the mean free time adds about 10% of collisions at ``e = 0.8``, 1e-6 a
        hundredfold), and a large one biases the cooling (1e-2: energy several percent
        high by ``E/E0 = 0.02``).
    graze : float
        Smallest step of the needle contact search relative to ``R / max|f'|``; grazing
        contacts shallower than about ``graze**2`` needle lengths may be passed over.
    search_horizon : float
        How far ahead, in mean free times, a needle's full prediction searches for
        contacts; a needle that finds none predicts again then. Speed only: the dynamics
        is the same for every value (``inf``: no horizon, each pair is searched over its
        whole bounding-sphere window). The default, 2, was measured among the fastest
        on the paper's dense scene, with the moderate one indifferent
        (``HORIZON_MEAN_FREE_TIMES``).
    append_trajectory : bool
        Append to an existing trajectory (a resumed run) instead of replacing it; the
        initial state, which is the file's last frame, is then not written again.
    progress : bool or None
        Show a tqdm progress bar; ``None`` shows it only on a terminal.
    driving : ase_needles.driving.NoDriving, WhiteNoise or Andersen
        Random driving inside the event loop (``docs/driven.md``): ``WhiteNoise(
        heating_rate, ...)``, Gaussian kicks to random pairs with opposite impulses at
        Poisson times (momentum kept), or ``Andersen(temperature, rate)``, single
        particles' velocities drawn anew from the Maxwellian. Default ``NoDriving()``.
        Every frame records it (``atoms.info["driving"]``, its parameters and the
        generator's state ``driving_rng``): a run resumed from a frame with the same
        driving and no seed goes on with the same random stream.
    resort_every : float or None
        Scenes of at least ``engine.SORT_MIN_PARTICLES`` particles are labelled in
        spatial order inside the engine, and relabelled at the first sample after every
        ``resort_every`` collisions per particle, as the particles diffuse away from
        that order (``EventEngine.relabel``; speed only: ``atoms``, the frames and every
        result stay in the caller's order, and the dynamics is the same).
        ``None`` or 0 (the default): never after the engine's build; 2
        (``engine.RESORT_COLLISIONS_PER_PARTICLE``) is the interval measured best, a gain
        of 1-3% over long runs of ``10^5``-``4 x 10^5`` needles, within this machine's
        noise (``docs/performance.md``, "Built: periodic re-sorting").
    """

    def __init__(self, atoms, timestep, *, restitution, tangential_restitution=-1.0,
                 walls=None, shear_rate=None, trajectory=None, logfile=None, loginterval=1,
                 collision_time=None, graze=DEFAULT_GRAZE,
                 search_horizon=HORIZON_MEAN_FREE_TIMES, append_trajectory=False,
                 progress=None, driving=None,
                 resort_every=None, **kwargs):
        self.law = laws.make_law(restitution, tangential_restitution)
        #: the wall of each face (``walls.FACES``; ``None``: periodic); a frame's
        #: record of its walls rebuilds them when ``walls`` is not given
        self.walls, wall_rng = walls_.resumed(walls, getattr(atoms, "pbc", True),
                                              getattr(atoms, "info", None))
        self.boundary = walls_.boundary(self.walls, wall_rng)
        #: the shear rate of Lees-Edwards boundaries (``None``: none)
        self.shear_rate = None
        if shear_rate is not None:
            self.boundary = self._sheared_boundary(atoms, shear_rate)
            # validation (overlaps) then looks through the sliding images
            atoms.info["shear_rate"] = self.shear_rate
            atoms.info["box_offset"] = self.box_offset_at_start
        else:
            for key in SHEAR_KEYS:
                atoms.info.pop(key, None)  # a frame of a sheared run, run periodic
        timestep = real("timestep", timestep, "a positive finite number")
        if not (timestep > 0 and math.isfinite(timestep)):
            raise ValueError(f"timestep must be positive and finite, got {timestep!r}")
        graze = real("graze", graze, "a positive finite number")
        if not (graze > 0 and math.isfinite(graze)):
            raise ValueError(f"graze must be positive and finite, got {graze!r}")
        search_horizon = real("search_horizon", search_horizon, "a positive number (inf: none)")
        if not search_horizon > 0:
            raise ValueError(f"search_horizon must be positive (inf: none), "
                             f"got {search_horizon!r}")
        if resort_every is None:
            resort_every = 0.0
        resort_every = real("resort_every", resort_every,
                            "a non-negative number of collisions per particle (0: never)")
        if not resort_every >= 0:
            raise ValueError(f"resort_every must be non-negative (0 or None: never), "
                             f"got {resort_every!r}")
        self.resort_every = float(resort_every)
        loginterval = integer("loginterval", loginterval, "a positive integer")
        if loginterval < 1:
            raise ValueError(f"loginterval must be a positive integer, got {loginterval!r}")
        _check_trajectory(trajectory)
        self.model = self._scene_model(atoms)
        #: the driving (``ase_needles.driving``), checked
        self.driving = drv.check_driving(driving, self.model)
        self._drive = None  # its compiled form, built with the first engine
        # "auto": off until a collapse; "adaptive": t_c follows the mean free time
        if collision_time is None or isinstance(collision_time, str):
            if collision_time not in (None, "adaptive"):
                raise ValueError(f'collision_time must be a number, "adaptive" or None, '
                                 f"got {collision_time!r}")
            self.collision_model = "auto" if collision_time is None else "adaptive"
            collision_time = 0.0
        else:
            collision_time = real("collision_time", collision_time,
                                  'a non-negative number, "adaptive" or None')
            self.collision_model = "fixed"
        if not (collision_time >= 0 and math.isfinite(collision_time)):
            raise ValueError(f"collision_time must be non-negative and finite, "
                             f"got {collision_time!r}")
        super().__init__(atoms, timestep, trajectory=None, logfile=None,
                         loginterval=loginterval, **kwargs)
        self.restitution = laws.restitution_of(self.law)
        self.tangential_restitution = float(laws.tangential_of(self.law))
        self.collision_time = float(collision_time)
        self.graze = float(graze)
        self.search_horizon = float(search_horizon)
        self.progress = progress
        self._long_warned = False
        self.initial_energy = float(atoms.info.get("initial_energy", self._energy_of_atoms()))
        self._build_engine()
        self._update_collision_time()
        if atoms.calc is None:
            atoms.calc = HardBodyCalculator()

        self._skip_first_frame = bool(append_trajectory)
        #: observers known not to change ``atoms``: no comparison after them
        self._readers = []
        self.trajectory = None
        if hasattr(trajectory, "write"):
            # an open writer: the caller closes it
            self.trajectory = trajectory
            self.attach(trajectory.write, loginterval, self.atoms)
        elif trajectory is not None:
            self.trajectory = self.closelater(ExtxyzWriter(trajectory,
                                                           append=append_trajectory))
            self.attach(self.trajectory.write, loginterval, self.atoms)
            self._readers.append(self.trajectory.write)
        self.logger = None
        if logfile is not None:
            self.logger = self.closelater(HardBodyLogger(self, atoms, logfile,
                                                         comm=self.comm))
            self.attach(self.logger, loginterval)
            self._readers.append(self.logger)

    def _sheared_boundary(self, atoms, shear_rate):
        """The ``LeesEdwards`` boundary of ``shear_rate``, checked, for ``atoms``."""
        from .engine.boundaries import lees_edwards

        shear_rate = real("shear_rate", shear_rate, "a finite number")
        if not math.isfinite(shear_rate):
            raise ValueError(f"shear_rate must be finite, got {shear_rate!r}")
        if any(w is not None for w in self.walls):
            raise ValueError("shear_rate: Lees-Edwards boundaries need every direction "
                             f"periodic, but atoms.pbc is {list(map(bool, atoms.pbc))} "
                             "(walls)")
        offset = atoms.info.get("box_offset", 0.0)
        offset = real("box_offset", offset, "a finite number")
        if not math.isfinite(offset):
            raise ValueError(f"atoms.info['box_offset'] must be finite, got {offset!r}")
        cell = np.asarray(atoms.cell)
        box = np.diag(np.diag(cell))
        if not np.array_equal(cell, box):
            # a frame of a sheared run read by ASE carries the tilted cell of its
            # sliding-brick images (extxyz.sheared_lattice): the same box and offset, so
            # the run resumes in its orthorhombic box
            from .extxyz import sheared_lattice

            tilted = sheared_lattice(box, offset)
            if not np.allclose(cell, tilted, rtol=0.0, atol=1e-9 * float(box[0, 0])):
                raise ValueError("shear_rate: the cell must be orthorhombic, or the tilted "
                                 "cell of a sheared frame with atoms.info['box_offset'] "
                                 f"(tilt {tilted[1, 0]!r}), got {cell.tolist()}")
            atoms.set_cell(box, scale_atoms=False)
            cell = box
        virial = atoms.info.get("collision_virial")
        if virial is not None:
            virial = np.asarray(virial, dtype=np.float64)
            if virial.size != 9 or not np.all(np.isfinite(virial)):
                raise ValueError("atoms.info['collision_virial'] must be 9 finite numbers, "
                                 f"got {virial!r}")
        self.shear_rate = shear_rate
        self.box_offset_at_start = offset
        return lees_edwards(shear_rate, offset, float(cell[0, 0]), virial)

    @property
    def box_offset(self):
        """The unreduced box offset of Lees-Edwards boundaries now (``None`` without)."""
        if self.shear_rate is None:
            return None
        from .engine.boundaries import box_offset

        return box_offset(self.boundary, float(self.engine.book.box[0]))

    @property
    def collision_virial(self):
        """``sum r_ij (x) Delta p_i`` over the collisions so far (``3 x 3``, a copy;
        ``docs/lees_edwards.md``); ``None`` without Lees-Edwards boundaries."""
        if self.shear_rate is None:
            return None
        return np.array(self.boundary.virial, copy=True)

    # ------------------------------------------------------------------ engine and sync

    @property
    def kind(self):
        """The scene's kind of particle (``scene_kind``: ``"needles"`` or ``"spheres"``)."""
        return self.model.kind

    def _energy_of_atoms(self):
        a = self.atoms
        return sum(self.model.energies(a.get_masses(), a.get_velocities(),
                                       _model_arrays(self.model, a)))

    def _build_engine(self):
        a = self.atoms
        arrays = _model_arrays(self.model, a)
        # the scene is validated already (_scene_model): no second detect()
        # the cell is fixed between rebuilds: its volume is read once per engine
        self._volume = a.get_volume()
        tau = self.model.mean_free_time(self._volume, a.get_masses(), a.get_velocities(),
                                        arrays)
        old = getattr(self, "engine", None)
        if self._drive is None:
            tau_drive = tau
            if self.shear_rate:
                # the default kick rate counts the thermal mean free time: the
                # temperature of the peculiar velocities, not the flow's energy
                # (docs/driven.md, "Under shear")
                v = a.get_velocities()
                ly = float(a.cell[1, 1])
                v[:, 0] -= self.shear_rate * (np.mod(a.positions[:, 1], ly) - 0.5 * ly)
                tau_drive = self.model.mean_free_time(a.get_volume(), a.get_masses(), v,
                                                      arrays)
            self._drive = drv.compile_driving(
                self.driving, a.get_masses(), a.arrays.get("inertia"),
                self.model.rotational_dof, tau_drive, a.info)
        self.engine = eng.EventEngine(
            self.model, a.positions, a.get_velocities(), a.get_masses(), arrays,
            np.diag(np.asarray(a.cell)), law=self.law, collision_time=self.collision_time,
            graze=self.graze, time=float(a.info.get("time", 0.0)),
            collisions=int(a.info.get("collisions", 0)), horizon=self._horizon(tau),
            image=_images(a), driving=self._drive, boundary=self.boundary,
            resort_every=self.resort_every)
        if old is not None:
            # a rebuilt engine (a changed state) continues the event statistics
            counts = self.engine.book.counters[0]
            for name, value in old.counters().items():
                if name != "collisions":
                    counts[name] = value
        self._sync_atoms()

    def _horizon(self, tau):
        """The engine's search horizon for mean free time ``tau`` (0: none; models
        whose predictions end at their cell crossings need none)."""
        h = self.search_horizon * tau
        return h if self.model.uses_horizon and math.isfinite(h) else 0.0

    def _engine_arrays(self):
        """The model's arrays as the engine holds them (its order of particles)."""
        p = self.engine.particles
        return {name: getattr(p, name) for name in self.model.arrays}

    def _sync_atoms(self):
        """Write the engine's synchronised state into ``atoms``."""
        p = self.engine.particles
        back = self.engine.in_caller_order  # the engine may keep its own labels
        a = self.atoms
        a.set_positions(back(p.pos), apply_constraint=False)
        a.set_momenta(back(p.vel * p.mass[:, None]), apply_constraint=False)
        for name in self.model.moving:
            a.set_array(name, back(getattr(p, name)))
        a.info["time"] = self.engine.time
        a.info["collisions"] = self.engine.collisions
        for key in laws.info_keys():
            a.info.pop(key, None)  # a frame of a run under another law
        a.info.update(laws.describe(self.law))
        if self.collision_model == "adaptive":
            self.collision_time = float(eng.collision_time(self.engine.book.settings))
        a.info["collision_time"] = self.collision_time
        a.info["initial_energy"] = self.initial_energy
        if self._drive is not None:
            for key in drv.INFO_KEYS:
                a.info.pop(key, None)
            a.info.update(drv.describe(self.driving, self._drive, len(a)))
        described = walls_.describe(self.walls)
        if described:
            a.info["walls"] = described
        else:
            a.info.pop("walls", None)
        if walls_.has_thermal(self.walls):
            # the thermal walls' streams now: a resumed run draws on from here
            a.info["walls_rng"] = walls_.rng_to_text(self.boundary.rng)
        else:
            a.info.pop("walls_rng", None)
        if self.shear_rate is not None:
            a.info["shear_rate"] = self.shear_rate
            a.info["box_offset"] = self.box_offset
            a.info["shear_axes"] = "xy"
            a.info["collision_virial"] = self.collision_virial.ravel()
        else:
            for key in SHEAR_KEYS:
                a.info.pop(key, None)
        a.arrays[IMAGE] = self.engine.images()
        self._synced = self._fingerprint()

    def _state_arrays(self):
        """What a user may change in ``atoms`` that the engine holds, by name (no copies)."""
        a = self.atoms
        out = {"positions": a.positions, "momenta": a.arrays.get("momenta"),
               "masses": a.arrays.get("masses"), "numbers": a.numbers,
               "cell": np.asarray(a.cell), IMAGE: a.arrays.get(IMAGE)}
        for name in self.model.arrays:
            out[name] = a.arrays.get(name)
        return out

    def _fingerprint(self):
        return {name: None if x is None else np.array(x, copy=True)
                for name, x in self._state_arrays().items()}

    def _changed(self):
        """The names of what in ``atoms`` differs from the state last written into them
        (an empty set: nothing)."""
        now = self._state_arrays()
        changed = set(now.keys() ^ self._synced.keys())
        for name, x in now.items():
            y = self._synced.get(name)
            if name in changed:
                continue
            if (x is None) != (y is None) or (
                    x is not None and (x.shape != y.shape or not np.array_equal(x, y))):
                changed.add(name)
        return changed

    def _resync_changed(self, changed):
        """``resync`` after a change of ``changed`` (names); the placement is not
        checked again when only velocities changed (a thermostat's rescaling: the
        positions, cell and shapes are the engine's own, valid by its motion)."""
        self.model = self._scene_model(self.atoms, geometry=not changed <= KINEMATIC)
        self._build_engine()

    def resync(self):
        """Rebuild the engine from ``atoms`` (validated as at the start).

        Called by the dynamics after any callback that changed ``atoms`` and before a
        run if ``atoms`` changed since the last sample; call it after changing
        ``atoms`` outside those. The time, the collision count, the periodic images and
        the event statistics carry on. Its cost is that of building the engine: a
        prediction per particle and the tree (measured by ``benchmarks/bench_resync.py``).
        """
        self._resync_changed(set(self._state_arrays()))

    def _pick_up_changes(self):
        """Rebuild the engine if the user changed ``atoms`` since the last sample."""
        changed = self._changed()
        if changed:
            self._resync_changed(changed)

    def call_observers(self):
        """Call the attached observers as ASE does (every ``interval``-th sample; a
        non-positive ``interval`` only at that sample), picking up any change a callback
        makes to ``atoms`` right after it (``resync``)."""
        for function, interval, args, kwargs in self.observers:
            due = (self.nsteps % interval == 0) if interval > 0 else (
                self.nsteps == abs(interval))
            if not due:
                continue
            function(*args, **kwargs)
            if any(function is r or function == r for r in self._readers):
                continue
            changed = self._changed()
            if changed:
                try:
                    self._resync_changed(changed)
                except ValueError as err:
                    raise ValueError(f"after the callback {_name(function)} at sample "
                                     f"{self.nsteps} (t = {self.get_time():.6g}): {err}"
                                     ) from err

    def _scene_model(self, atoms, geometry=True):
        """The validated model of ``atoms``, which must be able to run the law
        (``geometry``: as for ``models.detect``)."""
        model = detect(atoms, geometry=geometry)
        why = model.can_collide(self.law)
        if why is not None:
            raise ValueError(f"tangential_restitution={laws.tangential_of(self.law)!r}: "
                             f"{why}")
        return model

    def _engine_mean_free_time(self):
        """The theory's mean free time of the engine's current velocities."""
        p = self.engine.particles
        return self.model.mean_free_time(self._volume, p.mass, p.vel,
                                         self._engine_arrays())

    def _update_collision_time(self, tau=None):
        """Adaptive TC model: ``t_c`` a fixed fraction of the current mean free time.

        Hard-core dynamics at constant ``e`` is scale-invariant (velocities times
        ``lambda``, times over ``lambda``); a fixed ``t_c`` would break that and, as the
        gas cools, make collapsing pairs rattle ever longer at gaps of ``t_c``. Here
        ``t_c`` is set from the theory's mean free time of the current state, and between
        these updates the engine scales it as ``E^(-1/2)`` with the kinetic energy it
        tracks collision by collision, so ``t_c`` follows the cooling continuously
        whatever the sampling (updating it only per event budget made the physics depend
        on how often the user sampled). Only velocities enter, and free flight does not
        change them, so this runs between event budgets without synchronising. ``tau``:
        the mean free time of the current velocities if the caller has it.
        """
        if tau is None:
            tau = self._engine_mean_free_time()
        self._mean_free_time = tau
        settings = self.engine.settings
        energy = self._energy_of_engine()
        settings["energy"] = energy
        settings["horizon"] = self._horizon(tau)
        settings["horizon_energy"] = energy
        if self.collision_model != "adaptive":
            settings["tc_energy"] = 0.0
            return
        self.collision_time = COLLISION_TIME_FRACTION * tau if math.isfinite(tau) else 0.0
        settings["collision_time"] = self.collision_time
        settings["tc_energy"] = energy

    def _advance(self, time=math.inf, collisions=None, bar=None, tau=None):
        """Run the engine to ``time`` or a total of ``collisions``; sync ``atoms``.

        Returns the fraction of the sample that ``bar`` has been advanced by (it moves
        at every event budget, so that a long sample shows its progress). ``tau``: the
        mean free time of the velocities now, if the caller has it."""
        start = (self._engine_now(), self.engine.collisions)
        events = self.engine.book.counters[0]["events"]
        shown = 0.0
        try:
            while True:
                self._update_collision_time(tau)
                tau = None  # the velocities change in the event budget
                c0, t0 = self.engine.collisions, self._engine_now()
                status = self.engine.advance(time, collisions, EVENT_BUDGET)
                if status == eng.Status.EVENT_BUDGET:
                    done = self._sample_fraction(start, time, collisions)
                    if not self._long_warned and done > 0:
                        # the estimate before the sample can miss (pairs that never
                        # meet): what the sample has taken so far says it better
                        taken = self.engine.book.counters[0]["events"] - events
                        self._warn_long_sample(time, collisions, taken / done)
                    if bar is not None:
                        bar.update(done - shown)
                        shown = done
                if bar is not None:
                    bar.set_postfix_str(f"coll/N={self.collisions_per_particle:.4g}",
                                        refresh=False)
                if status != eng.Status.EVENT_BUDGET:
                    break
                self._check_runaway(self.engine.collisions - c0, self._engine_now() - t0)
        except BaseException:
            # between event budgets the state is consistent: hand it over and stop
            # (Ctrl-C, the collapse error, a LongSampleWarning made an error)
            self.engine.synchronise()
            self._sync_atoms()
            raise
        if status == eng.Status.NO_MORE_EVENTS:
            raise RuntimeError("no further events will ever happen (nothing moves): "
                               "give a finite time to advance to")
        # synchronised: the one moment a relabelling costs no more than its permutation
        self.engine.relabel_if_due()
        self._sync_atoms()
        return shown

    def _sample_fraction(self, start, time, collisions):
        """How far the engine is from ``start`` (time, collisions) towards ``time`` or a
        total of ``collisions``, whichever it will reach first, in ``[0, 1]``."""
        t0, c0 = start
        done = 0.0
        if math.isfinite(time) and time > t0:
            done = (self._engine_now() - t0) / (time - t0)
        if collisions is not None and collisions > c0:
            done = max(done, (self.engine.collisions - c0) / (collisions - c0))
        return min(max(done, 0.0), 1.0)

    def _warn_long_sample(self, time, collisions, projected=None, tau=None):
        """Warn (``LongSampleWarning``, once per run call) if the sample to ``time`` or a
        total of ``collisions`` is expected to take more than ``LONG_SAMPLE`` events per
        particle.

        Before the sample the expectation is the theory's: collisions at the current
        mean free time and cell crossings at the current velocities (a cooling gas slows
        down, so it errs on the long side). Inside it, ``projected`` is the sample's
        events so far over the fraction of it done. ``tau``: the mean free time of the
        velocities now, if the caller has it."""
        if self._long_warned:
            return
        p = self.engine.particles
        n = len(p.mass)
        if projected is not None:
            if projected > LONG_SAMPLE * n:
                self._long_warned = True
                warnings.warn(
                    f"the sample to t = {time:.6g} (or {collisions} collisions) is on "
                    f"course to take {projected / n:.3g} events per particle, about "
                    f"{projected:.3g} in all, at t = {self._engine_now():.6g}: it may not "
                    "end for a very long time; Ctrl-C stops it cleanly, keeping the state "
                    "reached", LongSampleWarning, stacklevel=6)
            return
        if tau is None:
            tau = self._engine_mean_free_time()
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            span = time - self._engine_now()
            # one particle never collides: its crossings run to the time
            if collisions is not None and n > 1:
                span = min(span, 2.0 * (collisions - self.collisions) / n * tau)
            crossing_rate = float(np.sum(np.abs(p.vel) / self.engine.book.cell_size)) / n
            per_collisions = span / tau if math.isfinite(tau) else 0.0
            per_crossings = span * crossing_rate if crossing_rate > 0 else 0.0
        events = per_collisions + per_crossings
        if not events > LONG_SAMPLE:
            return
        self._long_warned = True
        warnings.warn(
            f"the sample from t = {self._engine_now():.6g} to "
            f"{min(time, self._engine_now() + span):.6g} is expected to take "
            f"{events:.3g} events per particle ({per_collisions:.3g} mean free times, "
            f"{per_crossings:.3g} cell crossings), about {events * n:.3g} in all: it may "
            "not end for a very long time. Sample more often (a smaller timestep, or "
            "run_log) or stop at a collision count (run_until(collisions=...)); Ctrl-C "
            "stops it cleanly, keeping the state reached", LongSampleWarning, stacklevel=5)

    def _engine_now(self):
        """Time of the last processed event (the engine need not be synchronised)."""
        return self.engine.clock + float(self.engine.settings["event_time"])

    def _check_runaway(self, collisions, elapsed):
        """Catch a run whose collisions no longer advance time: inelastic collapse.

        With the default TC setting the adaptive model is switched on (with a warning)
        and the run goes on; otherwise the run stops with a ``RuntimeError``.
        """
        tau = self._mean_free_time
        if collisions == 0 or not math.isfinite(tau):
            return
        per_particle = 2.0 * collisions / len(self.atoms)
        if not (elapsed <= 0 or per_particle / (elapsed / tau) > RUNAWAY_RATE):
            return
        what = (f"{collisions} collisions advanced the time by only {elapsed:.3g} "
                f"({elapsed / tau:.3g} mean free times) at t = {self._engine_now():.6g}")
        if self.collision_model == "auto":
            self.collision_model = "adaptive"
            warnings.warn(f"inelastic collapse: {what}; switching the TC model on "
                          f"(collision_time='adaptive', t_c = {COLLISION_TIME_FRACTION:g} "
                          "mean free times)", RuntimeWarning, stacklevel=4)
            return
        raise RuntimeError(
            f"inelastic collapse: {what}; pairs are in sustained contact, which hard-core "
            "dynamics cannot represent. Use a larger collision_time (TC model) or a "
            "restitution away from 0.")

    # ------------------------------------------------------------------ ASE interface

    @property
    def collisions(self):
        """Total number of collisions so far (including those of a resumed run)."""
        return self.engine.collisions

    @property
    def collisions_per_particle(self):
        """Collisions per particle: ``2 * collisions / N``."""
        return 2.0 * self.engine.collisions / len(self.atoms)

    def statistics(self):
        """Event counters (collisions, cell crossings, invalidated predictions, elastic
        collisions from the TC model, contact searches given up)."""
        return self.engine.counters()

    def get_time(self):
        """Simulation time of the current state."""
        return self.engine.time

    def todict(self):
        return {"type": "molecular-dynamics", "md-type": self.__class__.__name__,
                "timestep": self.dt, "restitution": self.restitution,
                "tangential_restitution": self.tangential_restitution,
                "collision_time": self.collision_time, "graze": self.graze,
                "search_horizon": self.search_horizon,
                "driving": drv.NAMES[type(self.driving)],
                "walls": walls_.describe(self.walls)}

    def _refresh_properties(self):
        # hard bodies: no forces or energies to ask a calculator for
        return None

    def step(self):
        """Advance by one sampling interval, processing every collision in it."""
        self._advance(self.get_time() + self.dt)

    def irun(self, steps=50):
        """Advance ``steps * timestep`` as a generator, sampling every ``timestep``."""
        return self._irun(steps, lambda k: (self.get_time() + self.dt, None))

    def run(self, steps=50):
        """Advance ``steps * timestep``, sampling every ``timestep``."""
        return self._drain(self.irun(steps))

    def _collision_target(self, collisions, collisions_per_particle):
        """The total collision count to stop at (the smaller of the two), or None."""
        if collisions_per_particle is not None:
            target = math.ceil(collisions_per_particle * len(self.atoms) / 2.0)
            collisions = target if collisions is None else min(collisions, target)
        return collisions

    def irun_until(self, time=None, *, collisions=None, collisions_per_particle=None):
        """Advance to a time or a total collision count (whichever comes first), as one
        sample, as a generator."""
        collisions = self._collision_target(collisions, collisions_per_particle)
        if time is None and collisions is None:
            raise ValueError("give a time, collisions or collisions_per_particle")
        t = math.inf if time is None else float(time)
        return self._irun(1, lambda k: (t, collisions))

    def run_until(self, time=None, *, collisions=None, collisions_per_particle=None):
        """Advance to a time or a total collision count (whichever comes first)."""
        return self._drain(self.irun_until(time, collisions=collisions,
                                           collisions_per_particle=collisions_per_particle))

    def irun_log(self, time=None, *, samples_per_decade=10, energy_ratio=None,
                 collisions=None, collisions_per_particle=None):
        """Sample at logarithmically spaced times, as a generator.

        Samples are at ``t_start + timestep * 10**(j / samples_per_decade)``,
        ``j = 0, 1, ...``, up to ``time`` (absolute), until the kinetic energy falls
        below ``energy_ratio`` times ``initial_energy`` (the energy when the run began;
        kept in resumed runs), or up to a total of ``collisions`` (or
        ``collisions_per_particle``; the last sample is at that collision exactly),
        whichever comes first.
        """
        if not samples_per_decade > 0:
            raise ValueError("samples_per_decade must be positive")
        collisions = self._collision_target(collisions, collisions_per_particle)
        if time is None and energy_ratio is None and collisions is None:
            raise ValueError("give a time, an energy_ratio or a collision count to stop at")
        t_end = math.inf if time is None else float(time)
        t_start = self.get_time()
        if t_end <= t_start:
            return self._irun(0, None)
        if math.isfinite(t_end):
            # samples j = 0 .. floor(spd log10(span/dt)), plus the one clamped to t_end
            decades = math.log10((t_end - t_start) / self.dt)
            count = max(2 + math.floor(samples_per_decade * decades), 1)
        else:
            count = sys.maxsize

        def target(j):
            t = min(t_start + self.dt * 10.0 ** (j / samples_per_decade), t_end)
            return t, collisions

        def done():
            return (self.get_time() >= t_end or (
                collisions is not None and self.engine.collisions >= collisions) or (
                energy_ratio is not None and
                self._energy_of_engine() < energy_ratio * self.initial_energy))

        return self._irun(count, target, done)

    def run_log(self, time=None, *, samples_per_decade=10, energy_ratio=None,
                collisions=None, collisions_per_particle=None):
        """Sample at logarithmically spaced times (see ``irun_log``)."""
        return self._drain(self.irun_log(time, samples_per_decade=samples_per_decade,
                                         energy_ratio=energy_ratio, collisions=collisions,
                                         collisions_per_particle=collisions_per_particle))

    # ------------------------------------------------------------------ the sample loop

    @staticmethod
    def _drain(generator):
        converged = False
        for step_converged in generator:
            converged = step_converged
        return converged

    def _irun(self, steps, target, done=None):
        self._pick_up_changes()
        self.max_steps = self.nsteps + steps
        if self.nsteps == 0 and not self._skip_first_frame:
            self.call_observers()
        self._skip_first_frame = False
        yield self.nsteps >= self.max_steps
        total = steps if steps < sys.maxsize else None
        with tqdm(total=total, unit="sample", disable=self._bar_disabled(), leave=False,
                  dynamic_ncols=True) as bar:
            j = 0
            self._long_warned = False
            while self.nsteps < self.max_steps:
                t, c = target(j)
                j += 1
                # one mean free time per sample, for the warning and the engine's
                # settings (it costs an O(N) pass over the velocities)
                tau = self._engine_mean_free_time()
                self._warn_long_sample(t, c, tau=tau)
                shown = self._advance(t, c, bar, tau=tau)
                self.nsteps += 1
                bar.update(1 - shown)
                self.call_observers()
                finished = done() if done is not None else False
                yield self.nsteps >= self.max_steps or finished
                if finished:
                    break

    def _bar_disabled(self):
        if self.progress is None:
            return None  # tqdm: only on a terminal
        return not self.progress

    # ------------------------------------------------------------------ energies and log

    def _energy_of_engine(self):
        p = self.engine.particles
        return sum(self.model.energies(p.mass, p.vel, self._engine_arrays()))

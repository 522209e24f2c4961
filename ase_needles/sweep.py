"""Parameter sweeps and seed ensembles of needle cooling runs, on Dask.

An event-driven run uses one core; a study such as the paper's Fig. 3 is a grid over
restitution and mass distribution with several independent seeds per point. This module
describes such a grid and runs every point as an independent task on
``dask.distributed``: on a ``LocalCluster`` of this machine by default, or on any
scheduler (an address string, a ``dask-jobqueue`` cluster for SLURM/PBS, a ``Client``).

- ``ScenePoint`` is one run: the needle gas (``restitution``, ``k``, ``density``, ``n``,
  initial temperatures), its ``seed`` and when to stop (``energy_ratio``,
  ``collisions_per_particle`` or ``time``, whichever comes first).
- ``grid`` builds the Cartesian product of parameter lists, seeds innermost.
- ``run_point`` runs one point in the calling process: a plain function, no Dask.
- ``run_sweep`` runs the points that are not complete yet on Dask, shows a progress bar,
  and collects the summaries into one CSV table (``collect``), the theory beside each row.
- ``seed_average`` turns the rows into mean and standard error over seeds.

Results folder (one per sweep; every worker must see it at the same path, i.e. a shared
file system on a cluster)::

    <folder>/<id>.extxyz      trajectory of the point (full precision, ase_needles.io)
    <folder>/<id>.json        summary of the point; its presence means "complete"
    <folder>/<id>.error.json  parameters and traceback of the last failed attempt
    <folder>/summary.csv      one row per complete point, in the order of the sweep

``<id>`` (``ScenePoint.id``) is readable and ends in a hash of every parameter, so a
changed parameter is a new point. Files are written to a temporary name and renamed
(``os.replace``), the trajectory before the summary: a summary exists only for a run that
finished and whose trajectory is in place, and an interrupted run leaves no summary, so
rerunning the same sweep runs exactly the points that are missing.

Reproducibility: a point's numbers depend only on its parameters (the seed fixes the
initial state; the dynamics is deterministic), so the same point gives identical numbers
serially and on any worker of the same machine type. numba compiles for the host CPU, and
the dynamics is chaotic, so workers of a different CPU type may differ in the last digits
and then, over many collisions, in the trajectory, though not in its statistics.

``import ase_needles.sweep`` does not import Dask; ``run_sweep`` does
(``pip install "ase_needles[sweep]"``).
"""

import csv
import dataclasses
import datetime
import hashlib
import json
import math
import os
import platform
import sys
import traceback
import uuid
from contextlib import contextmanager
from pathlib import Path
from time import perf_counter

import numpy as np

#: version of the summary layout written by ``run_point``
SUMMARY_SCHEMA = 1
#: name of the table in the results folder
TABLE_NAME = "summary.csv"

#: parameters that select the scene and the run; ``grid`` sweeps any of them
_FLOAT_FIELDS = ("restitution", "k", "density", "temperature", "rot_temperature", "timestep",
                 "late_decades")
_OPTIONAL_FLOAT_FIELDS = ("energy_ratio", "collisions_per_particle", "time", "collision_time")
_INT_FIELDS = ("n", "seed", "samples_per_decade", "frame_interval")


@dataclasses.dataclass(frozen=True)
class ScenePoint:
    """One cooling run of a homogeneous needle gas: scene, seed and stopping rule.

    The scene is ``needle_gas(n, density, k=k, temperature=temperature,
    rot_temperature=rot_temperature, seed=seed)``, run by ``EventDrivenDynamics`` with
    ``restitution`` (and ``collision_time``). Samples are taken at logarithmically spaced
    times ``timestep * 10**(j / samples_per_decade)``, ``j = 0, 1, ...``; the run stops at
    the first sample where any of the given stopping criteria holds.

    Parameters
    ----------
    restitution : float
        Normal coefficient of restitution ``e`` in ``[0, 1]``.
    k : float
        Mass distribution ``k = m L^2 / (2 I)``: 6 uniform rod, 2 dumbbell.
    density : float
        Reduced number density ``n L^3``.
    n : int
        Number of needles.
    seed : int
        Seed of the initial state (positions, axes, velocities, angular velocities).
    energy_ratio : float, optional
        Stop once the kinetic energy has fallen below ``energy_ratio`` times its start.
    collisions_per_particle : float, optional
        Stop after this many collisions per needle (``2 * collisions / n``), exactly.
    time : float, optional
        Stop at this simulation time, exactly. At least one of ``energy_ratio``,
        ``collisions_per_particle`` and ``time`` must be given; an elastic run
        (``restitution = 1``) needs one of the last two.
    temperature, rot_temperature : float
        Initial ``T_tr`` and ``T_rot`` (energies; ``rot_temperature = 0`` starts without
        rotation, as the paper's Fig. 2).
    timestep : float
        Time of the first sample after the start (the log spacing starts here).
    samples_per_decade : int
        Samples per decade of time.
    frame_interval : int
        A trajectory frame every ``frame_interval`` samples; the first and the last sample
        are always written (the last is the state to continue from).
    late_decades : float
        The asymptotic ``T_tr/T_rot`` is the mean over the samples of the last
        ``late_decades`` decades of energy (those with energy at most ``10**late_decades``
        times the final one).
    collision_time : float, optional
        TC-model time of ``EventDrivenDynamics``; ``None`` is its adaptive default.
    """

    restitution: float
    k: float = 6.0
    density: float = 0.5
    n: int = 1000
    seed: int = 0
    energy_ratio: float | None = None
    collisions_per_particle: float | None = None
    time: float | None = None
    temperature: float = 1.0
    rot_temperature: float = 1.0
    timestep: float = 0.05
    samples_per_decade: int = 10
    frame_interval: int = 10
    late_decades: float = 2.0
    collision_time: float | None = None

    def __post_init__(self):
        # canonical types, so that ScenePoint(k=6) and ScenePoint(k=6.0) are one point
        for name in _FLOAT_FIELDS:
            object.__setattr__(self, name, _as_float(name, getattr(self, name)))
        for name in _OPTIONAL_FLOAT_FIELDS:
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, _as_float(name, value))
        for name in _INT_FIELDS:
            object.__setattr__(self, name, _as_int(name, getattr(self, name)))
        stops = (self.energy_ratio, self.collisions_per_particle, self.time)
        if all(s is None for s in stops):
            raise ValueError("give energy_ratio, collisions_per_particle or time to stop at")
        if self.energy_ratio is not None and not 0.0 < self.energy_ratio < 1.0:
            raise ValueError(f"energy_ratio must be in (0, 1), got {self.energy_ratio}")
        for name in ("collisions_per_particle", "time", "timestep", "late_decades"):
            value = getattr(self, name)
            if value is not None and not value > 0:
                raise ValueError(f"{name} must be positive, got {value}")
        if self.restitution >= 1.0 and self.collisions_per_particle is None and (
                self.time is None):
            raise ValueError("an elastic run (restitution = 1) never loses energy: give "
                             "collisions_per_particle or time")
        if self.seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {self.seed}")
        for name in ("samples_per_decade", "frame_interval"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be at least 1, got {getattr(self, name)}")

    def as_dict(self):
        """The parameters as a plain dict (JSON-ready)."""
        return dataclasses.asdict(self)

    @property
    def id(self):
        """File name stem: the main parameters, readable, and a hash of all of them."""
        blob = json.dumps(self.as_dict(), sort_keys=True).encode()
        digest = hashlib.sha256(blob).hexdigest()[:10]
        return (f"e{self.restitution:g}_k{self.k:g}_rho{self.density:g}_N{self.n}"
                f"_seed{self.seed}_{digest}")


def _as_float(name, value):
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(out):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return out


def _as_int(name, value):
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        if isinstance(value, (float, np.floating)) and float(value).is_integer():
            return int(value)
        raise ValueError(f"{name} must be an integer, got {value!r}")
    return int(value)


def grid(*, restitution, seeds=0, **parameters):
    """All combinations of the given parameter values, as a list of ``ScenePoint``.

    Every ``ScenePoint`` parameter may be a single value or a list (tuple, range, array)
    of values; the grid is their Cartesian product, in the order of ``ScenePoint``'s
    fields with the seeds innermost, so the seeds of one physical point are adjacent.

    Parameters
    ----------
    restitution : float or sequence of float
        Coefficients of restitution.
    seeds : int or sequence of int
        One seed or several (for instance ``range(4)``): independent initial states.
    **parameters
        Any other ``ScenePoint`` field (``k``, ``density``, ``n``, ``energy_ratio``,
        ``collisions_per_particle``, ``time``, ...), a value or a list of values.

    Returns
    -------
    list of ScenePoint

    Examples
    --------
    >>> points = grid(restitution=[0.5, 0.9], k=[2, 6], density=0.5, n=1000,
    ...               seeds=range(3), energy_ratio=1e-4)
    >>> len(points)
    12
    """
    names = [f.name for f in dataclasses.fields(ScenePoint)]
    unknown = sorted(set(parameters) - set(names))
    if unknown or "seed" in parameters:
        raise TypeError(f"grid() got unknown parameter(s) {unknown or ['seed']}: "
                        f"use seeds= for the seeds; the others are {names}")
    parameters["restitution"] = restitution
    axes = {}
    for name in names:
        if name == "seed":
            continue
        if name in parameters:
            axes[name] = _values(parameters[name])
    seed_values = _values(seeds)
    points = []
    keys = list(axes)
    for combo in _product([axes[k] for k in keys]):
        for seed in seed_values:
            points.append(ScenePoint(seed=seed, **dict(zip(keys, combo, strict=True))))
    return points


def _values(value):
    if isinstance(value, (list, tuple, range, np.ndarray)):
        values = value.tolist() if isinstance(value, np.ndarray) else list(value)
        if not values:
            raise ValueError("an empty list of parameter values gives an empty grid")
        return values
    return [value]


def _product(lists):
    if not lists:
        yield ()
        return
    for head in lists[0]:
        for tail in _product(lists[1:]):
            yield (head, *tail)


# ---------------------------------------------------------------------------------------
# one point


def run_point(point, folder=None, *, progress=False):
    """Run one point in this process and return its summary (no Dask involved).

    Parameters
    ----------
    point : ScenePoint
        The scene, seed and stopping rule.
    folder : str or path, optional
        Results folder. If given, the trajectory ``<id>.extxyz`` and the summary
        ``<id>.json`` are written there, each to a temporary name then renamed, the
        summary last; a stale ``<id>.error.json`` is removed. Without a folder nothing
        is written.
    progress : bool
        Show the dynamics' own progress bar.

    Returns
    -------
    dict
        The summary (also the content of ``<id>.json``): ``id``, ``point`` (the
        parameters), ``final`` (time, collisions, collisions per particle, ``T_tr``,
        ``T_rot``, their ratio, the energy ratio reached), ``asymptotic`` (mean and
        standard error of ``T_tr/T_rot`` over the last ``late_decades`` decades of
        energy, and the number of samples), ``cooling`` (time, collisions per particle,
        ``T_tr`` and ``T_rot`` at every sample), ``counters``
        (``EventDrivenDynamics.statistics()``), ``theory`` (``asymptotic_ratio(e, k)``
        and the ``cooling_curve`` temperatures at the final time), ``wall_time``
        (seconds), ``started``/``finished`` (UTC), ``host`` and ``pid`` of the process
        that ran it, ``versions`` (ase_needles and the libraries).

    Raises
    ------
    ValueError, RuntimeError
        As ``needle_gas`` and ``EventDrivenDynamics`` do (a bad scene, an inelastic
        collapse); nothing is left in ``folder`` then.
    """
    from . import __version__, theory
    from .analysis import temperatures
    from .dynamics import EventDrivenDynamics
    from .io import ExtxyzWriter
    from .scene import needle_gas

    if not isinstance(point, ScenePoint):
        raise TypeError(f"point must be a ScenePoint, got {type(point).__name__}")
    started = _now()
    clock = perf_counter()
    traj_path = tmp_path = None
    if folder is not None:
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        traj_path = folder / f"{point.id}.extxyz"
        tmp_path = _temporary(traj_path)
    writer = None
    try:
        atoms = needle_gas(point.n, point.density, k=point.k, temperature=point.temperature,
                           rot_temperature=point.rot_temperature, seed=point.seed)
        dyn = EventDrivenDynamics(atoms, point.timestep, restitution=point.restitution,
                                  collision_time=point.collision_time, progress=progress)
        n = len(atoms)
        e0 = dyn.initial_energy
        cooling = {"time": [], "collisions_per_particle": [], "T_tr": [], "T_rot": []}

        def sample():
            t_tr, t_rot = temperatures(atoms)
            cooling["time"].append(dyn.get_time())
            cooling["collisions_per_particle"].append(dyn.collisions_per_particle)
            cooling["T_tr"].append(t_tr)
            cooling["T_rot"].append(t_rot)

        # the dynamics' own log-spaced sampling: every sample to the cooling record, every
        # frame_interval-th (the first included) to the trajectory
        dyn.attach(sample)
        if tmp_path is not None:
            writer = ExtxyzWriter(tmp_path)
            dyn.attach(writer.write, point.frame_interval, atoms)
        dyn.run_log(point.time, samples_per_decade=point.samples_per_decade,
                    energy_ratio=point.energy_ratio,
                    collisions_per_particle=point.collisions_per_particle)
        frames = 0
        if writer is not None:
            if dyn.nsteps % point.frame_interval:
                writer.write(atoms)  # the final state, to continue from
            frames = writer.frames
            _close_synced(writer)
            writer = None
        summary = _summary(point, dyn, cooling, e0, n, theory)
        summary.update(
            trajectory=traj_path.name if traj_path is not None else None, frames=frames,
            wall_time=perf_counter() - clock, started=started, finished=_now(),
            host=platform.node(), pid=os.getpid(),
            versions={"ase_needles": __version__, "python": platform.python_version(),
                      **_library_versions()})
        if tmp_path is not None:
            os.replace(tmp_path, traj_path)
    except BaseException:
        if writer is not None:
            writer.close()
        if tmp_path is not None and tmp_path.exists():
            tmp_path.unlink()
        raise
    if folder is not None:
        _write_json(folder / f"{point.id}.json", summary)
        error = folder / f"{point.id}.error.json"
        if error.exists():
            error.unlink()
    return summary


def _summary(point, dyn, cooling, e0, n, theory):
    t_tr = np.asarray(cooling["T_tr"])
    t_rot = np.asarray(cooling["T_rot"])
    energy = (1.5 * t_tr + t_rot) * n / e0
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(t_rot > 0, t_tr / t_rot, np.inf)
    late = ratio[energy <= energy[-1] * 10.0 ** point.late_decades]
    m = len(late)
    mean = float(np.mean(late))
    sem = float(np.std(late, ddof=1) / math.sqrt(m)) if m > 1 else math.nan
    final_time = float(cooling["time"][-1])
    th_tr, th_rot = theory.cooling_curve(
        [final_time], restitution=point.restitution, k=point.k, density=point.density,
        T_tr0=point.temperature, T_rot0=point.rot_temperature)
    th_tr, th_rot = float(th_tr[0]), float(th_rot[0])
    return {
        "schema": SUMMARY_SCHEMA,
        "complete": True,
        "id": point.id,
        "point": point.as_dict(),
        "final": {"time": final_time, "collisions": int(dyn.collisions),
                  "collisions_per_particle": float(dyn.collisions_per_particle),
                  "T_tr": float(t_tr[-1]), "T_rot": float(t_rot[-1]),
                  "ratio": _finite(ratio[-1]), "energy_ratio": float(energy[-1]),
                  "samples": len(t_tr)},
        "asymptotic": {"ratio": _finite(mean), "sem": _finite(sem), "samples": m},
        "cooling": {key: [float(x) for x in values] for key, values in cooling.items()},
        "counters": dyn.statistics(),
        "theory": {"ratio_asymptotic": theory.asymptotic_ratio(point.restitution, point.k),
                   "T_tr_final": th_tr, "T_rot_final": th_rot,
                   "ratio_final": _finite(th_tr / th_rot if th_rot > 0 else math.inf)},
    }


def _finite(x):
    """A float for JSON: non-finite values become ``None`` (JSON has no inf or nan)."""
    x = float(x)
    return x if math.isfinite(x) else None


def _library_versions():
    out = {}
    for name in ("numpy", "numba", "ase", "scipy"):
        module = sys.modules.get(name)
        out[name] = getattr(module, "__version__", None)
    return out


def _now():
    return datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="microseconds")


def _temporary(path):
    """A unique temporary name beside ``path`` (same file system, so rename is atomic)."""
    return path.with_name(f"{path.name}.{uuid.uuid4().hex}.tmp")


def _close_synced(writer):
    """Close a trajectory writer and sync its file to disk (before it is renamed)."""
    writer.close()
    fd = os.open(writer.filename, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _write_json(path, obj):
    """Write ``obj`` as JSON to ``path`` atomically: a temporary file, synced, renamed."""
    tmp = _temporary(path)
    try:
        with open(tmp, "x") as f:
            json.dump(obj, f, indent=1, allow_nan=False)
            f.write("\n")
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if tmp.exists():
            tmp.unlink()
        raise


# ---------------------------------------------------------------------------------------
# results folder


def load_summary(point, folder):
    """The summary of ``point`` in ``folder``, or ``None`` if it is not complete.

    Complete means: ``<id>.json`` exists, parses, is marked complete, holds exactly the
    parameters of ``point``, and the trajectory it names is in the folder.
    """
    folder = Path(folder)
    path = folder / f"{point.id}.json"
    try:
        with open(path) as f:
            summary = json.load(f)
    except (OSError, ValueError):
        return None
    if not (isinstance(summary, dict) and summary.get("complete") is True and
            summary.get("point") == point.as_dict()):
        return None
    trajectory = summary.get("trajectory")
    if trajectory is None or not (folder / trajectory).is_file():
        return None
    return summary


def is_complete(point, folder):
    """Whether ``folder`` holds a complete result of ``point`` (see ``load_summary``)."""
    return load_summary(point, folder) is not None


#: the parameters that go into the table
PARAMETER_COLUMNS = ("restitution", "k", "density", "n", "seed", "temperature",
                     "rot_temperature", "energy_ratio", "collisions_per_particle", "time")
#: columns of the table: parameters, simulation results, theory, bookkeeping
TABLE_COLUMNS = (
    "id", *PARAMETER_COLUMNS,
    "final_time", "final_collisions", "final_collisions_per_particle", "final_energy_ratio",
    "T_tr", "T_rot", "ratio_final", "ratio_asymptotic", "ratio_asymptotic_sem",
    "late_samples", "tc_elastic",
    "ratio_theory", "ratio_theory_final", "T_tr_theory", "T_rot_theory",
    "wall_time", "finished", "version", "trajectory",
)


def summary_row(summary):
    """One table row (a dict keyed by ``TABLE_COLUMNS``) from a point's summary.

    ``T_tr``, ``T_rot``, ``ratio_final`` are the simulation's values at the last sample;
    ``ratio_asymptotic`` and ``ratio_asymptotic_sem`` the late-stage mean and its
    standard error over samples (the samples are correlated: use ``seed_average`` for
    error bars); ``ratio_theory`` is ``theory.asymptotic_ratio(e, k)`` and
    ``ratio_theory_final``, ``T_tr_theory``, ``T_rot_theory`` the ``cooling_curve`` at
    the final time.
    """
    p, fin, asym, th = (summary["point"], summary["final"], summary["asymptotic"],
                        summary["theory"])
    return {
        "id": summary["id"], **{name: p[name] for name in PARAMETER_COLUMNS},
        "final_time": fin["time"], "final_collisions": fin["collisions"],
        "final_collisions_per_particle": fin["collisions_per_particle"],
        "final_energy_ratio": fin["energy_ratio"], "T_tr": fin["T_tr"],
        "T_rot": fin["T_rot"], "ratio_final": fin["ratio"],
        "ratio_asymptotic": asym["ratio"], "ratio_asymptotic_sem": asym["sem"],
        "late_samples": asym["samples"], "tc_elastic": summary["counters"]["tc_elastic"],
        "ratio_theory": th["ratio_asymptotic"], "ratio_theory_final": th["ratio_final"],
        "T_tr_theory": th["T_tr_final"], "T_rot_theory": th["T_rot_final"],
        "wall_time": summary["wall_time"], "finished": summary["finished"],
        "version": summary["versions"]["ase_needles"], "trajectory": summary["trajectory"],
    }


def collect(points, folder):
    """Gather the complete points' summaries into ``<folder>/summary.csv``.

    Parameters
    ----------
    points : sequence of ScenePoint
        The sweep; rows follow its order, incomplete points are left out.
    folder : str or path
        The results folder.

    Returns
    -------
    list of dict
        The rows (see ``summary_row``), numbers as numbers; the CSV holds the same, with
        full-precision floats and empty cells for missing values.
    """
    folder = Path(folder)
    rows = []
    for point in points:
        summary = load_summary(point, folder)
        if summary is not None:
            rows.append(summary_row(summary))
    path = folder / TABLE_NAME
    tmp = _temporary(path)
    try:
        with open(tmp, "x", newline="") as f:
            out = csv.DictWriter(f, fieldnames=TABLE_COLUMNS)
            out.writeheader()
            for row in rows:
                out.writerow({k: ("" if v is None else v) for k, v in row.items()})
        os.replace(tmp, path)
    except BaseException:
        if tmp.exists():
            tmp.unlink()
        raise
    return rows


def seed_average(rows, value="ratio_asymptotic", by=None):
    """Mean and standard error of ``value`` over seeds, per physical point.

    Parameters
    ----------
    rows : list of dict
        Table rows (``SweepResult.rows`` or ``collect``).
    value : str
        Column to average.
    by : sequence of str, optional
        Columns that identify a physical point; default: every parameter but the seed
        (``restitution``, ``k``, ``density``, ``n``, initial temperatures and the
        stopping rule).

    Returns
    -------
    list of dict
        One per group, in first-seen order: the ``by`` columns, ``mean``, ``sem``
        (``std(ddof=1) / sqrt(count)``, ``nan`` for a single seed), ``count`` and
        ``seeds``. Rows whose ``value`` is missing are left out.
    """
    if by is None:
        by = tuple(name for name in PARAMETER_COLUMNS if name != "seed")
    groups = {}
    for row in rows:
        if row[value] is None:
            continue
        key = tuple(row[name] for name in by)
        groups.setdefault(key, []).append(row)
    out = []
    for key, members in groups.items():
        x = np.array([r[value] for r in members], dtype=float)
        sem = float(np.std(x, ddof=1) / math.sqrt(len(x))) if len(x) > 1 else math.nan
        out.append({**dict(zip(by, key, strict=True)), "mean": float(np.mean(x)),
                    "sem": sem, "count": len(x), "seeds": [r["seed"] for r in members]})
    return out


# ---------------------------------------------------------------------------------------
# the sweep on Dask


@dataclasses.dataclass
class Failure:
    """A point whose task raised: its parameters, the error and the worker's traceback."""

    point: ScenePoint
    id: str
    error: str
    traceback: str


@dataclasses.dataclass
class SweepResult:
    """What ``run_sweep`` did.

    Attributes
    ----------
    points : list of ScenePoint
        The sweep.
    folder : pathlib.Path
        The results folder.
    table : pathlib.Path
        ``<folder>/summary.csv``.
    rows : list of dict
        The table's rows, complete points only, in the order of the sweep.
    ran : list of str
        Ids of the points run (and completed) by this call, in order of completion.
    skipped : list of str
        Ids of the points that were already complete.
    failed : list of Failure
        Points whose task raised (or whose worker died) in this call.
    dashboard : str or None
        The Dask dashboard address, when there was one.
    """

    points: list
    folder: Path
    table: Path
    rows: list
    ran: list
    skipped: list
    failed: list
    dashboard: str | None = None

    @property
    def ok(self):
        """True when every point of the sweep has a complete result."""
        return not self.failed and len(self.rows) == len(self.points)


def run_sweep(points, folder, *, cluster=None, n_workers=None, progress=True):
    """Run every incomplete point as an independent Dask task; collect the table.

    Points whose complete result is in ``folder`` are skipped, so rerunning the same
    sweep resumes it. A point that raises is reported (``SweepResult.failed``, and
    ``<id>.error.json`` with its parameters and traceback) and does not stop the others.
    When nothing is left to run, no cluster is started.

    Parameters
    ----------
    points : sequence of ScenePoint
        The sweep, for instance from ``grid``.
    folder : str or path
        Results folder, created if needed. On a cluster it must be on a file system that
        every worker sees at the same path.
    cluster : None, str, cluster object or distributed.Client
        Where to run. ``None``: a ``LocalCluster`` of ``n_workers`` single-threaded
        worker processes on this machine, closed at the end. A string: the address of
        a running scheduler (``"tcp://host:8786"``). A cluster object (a
        ``LocalCluster``, a ``dask_jobqueue.SLURMCluster`` or ``PBSCluster`` that has
        been scaled or made adaptive, ...) or a ``Client``: used as it is and left
        running.
    n_workers : int, optional
        Workers of the default ``LocalCluster``; default: the cores available.
    progress : bool
        Show a progress bar over the points (tqdm) and print the dashboard address.

    Returns
    -------
    SweepResult

    Notes
    -----
    The ``LocalCluster``'s workers are started as new processes that import the main
    module: in a script, call ``run_sweep`` under ``if __name__ == "__main__":``.
    """
    from tqdm.auto import tqdm

    points = list(points)
    for p in points:
        if not isinstance(p, ScenePoint):
            raise TypeError(f"points must be ScenePoint objects, got {type(p).__name__}")
    ids = [p.id for p in points]
    if len(set(ids)) != len(ids):
        raise ValueError("the sweep holds the same point twice: give distinct seeds")
    folder = Path(folder).resolve()  # workers may run elsewhere: an absolute path
    folder.mkdir(parents=True, exist_ok=True)
    todo = [p for p in points if not is_complete(p, folder)]
    pending = {p.id for p in todo}
    skipped = [i for i in ids if i not in pending]
    for point in todo:
        # what an earlier attempt left: temporary files of an interrupted run, and the
        # error record of a failed one (this attempt writes its own)
        for stale in [*folder.glob(f"{point.id}.*.tmp"), folder / f"{point.id}.error.json"]:
            stale.unlink(missing_ok=True)
    ran, failed, dashboard = [], [], None
    if todo:
        with _client(cluster, n_workers) as client:
            dashboard = _dashboard(client)
            if progress and dashboard:
                print(f"Dask dashboard: {dashboard}", flush=True)
            from distributed import as_completed

            futures = {client.submit(_task, p, str(folder), key=f"run_point-{p.id}-"
                                     f"{uuid.uuid4().hex}", pure=False): p for p in todo}
            with tqdm(total=len(points), initial=len(skipped), unit="point",
                      desc="sweep", disable=not progress, dynamic_ncols=True) as bar:
                for future in as_completed(futures):
                    point = futures[future]
                    if future.status == "finished":
                        ran.append(point.id)
                    else:
                        failure = _failure(point, future, folder)
                        failed.append(failure)
                        bar.write(f"failed: {point.id}: {failure.error}", file=sys.stderr)
                    bar.update(1)
                    if failed:
                        bar.set_postfix_str(f"failed={len(failed)}", refresh=False)
                    future.release()
    rows = collect(points, folder)
    return SweepResult(points=points, folder=folder, table=folder / TABLE_NAME, rows=rows, ran=ran,
                       skipped=skipped, failed=failed, dashboard=dashboard)


def _task(point, folder):
    """The Dask task: ``run_point``; on failure write ``<id>.error.json`` and re-raise."""
    try:
        summary = run_point(point, folder)
    except Exception as exc:
        _write_error(point, folder, f"{type(exc).__name__}: {exc}", traceback.format_exc())
        raise
    return {"id": summary["id"], "wall_time": summary["wall_time"]}


def _write_error(point, folder, error, text):
    try:
        _write_json(Path(folder) / f"{point.id}.error.json",
                    {"id": point.id, "point": point.as_dict(), "error": error,
                     "traceback": text, "host": platform.node(), "time": _now()})
    except OSError:
        pass  # the failure is still reported through Dask


def _failure(point, future, folder):
    path = Path(folder) / f"{point.id}.error.json"
    try:
        exc, tb = future.exception(), future.traceback()
    except Exception as lost:  # cancelled or lost: no exception to fetch
        exc, tb = lost, None
    error = f"{type(exc).__name__}: {exc}"
    try:
        with open(path) as f:
            record = json.load(f)
        if record.get("point") == point.as_dict():
            return Failure(point, point.id, record["error"], record["traceback"])
    except (OSError, ValueError, KeyError):
        pass
    # no record from the worker (it died, or cannot write): the client's view of the error
    text = "".join(traceback.format_exception(type(exc), exc, tb))
    _write_error(point, folder, error, text)
    return Failure(point, point.id, error, text)


@contextmanager
def _client(cluster, n_workers):
    from distributed import Client, LocalCluster

    if isinstance(cluster, Client):
        yield cluster
    elif cluster is None:
        workers = n_workers or _cores()
        with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True) as local, \
                Client(local) as client:
            yield client
    else:
        # a scheduler address or a cluster object: connect, and leave it running
        with Client(cluster) as client:
            yield client


def _cores():
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


def _dashboard(client):
    try:
        if "dashboard" not in client.scheduler_info().get("services", {}):
            return None
        return client.dashboard_link
    except Exception:
        return None

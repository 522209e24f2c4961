"""Ours against the peers, side by side: DynamO and Smallenburg's EDMD on the same scenes.

What a user compares is our cost against the code they would use instead, on the same
scene, in the same minute. This script builds or finds the peers, writes one scene for
every code, runs ours and theirs in turns (A, B, A, B, ...) and prints, for each scene and
peer, our collisions per second over theirs with its spread (``docs/performance.md``,
"Peers, side by side", is its output).

The peers
---------
- **DynamO** (M. Bannerman's open event-driven code, https://github.com/toastedcrumpets/DynamO):
  ``dynarun`` on thin ``Lines`` (needles) and on hard spheres. Its ``EventsPerSec`` counts
  its ``eventCount``; the collisions are taken from the event counters of its output file
  (the ``CORE`` events of the interaction) and the rate is scaled by their share.
- **EDMD** (F. Smallenburg, Eur. Phys. J. E 45, 22 (2022), https://github.com/FSmallenburg/EDMD):
  the ``Single`` variant (one event per particle, neighbour lists: the paper's fastest)
  and the ``Cell`` variant (cell lists), hard spheres only.

Neither is shipped here. ``--build`` builds the missing ones into ``--peers-dir`` (default
``$PEERS_DIR`` or ``../peers`` beside the repository) from source trees given by
``--dynamo-src``, ``--stator-src`` and ``--edmd-src`` (git directories, bare or not: for
instance snapshots of the public repositories; DynamO needs cmake, g++, boost, eigen and
bzip2's headers). Binaries already built are found by option (``--dynarun``,
``--edmd-single``, ``--edmd-cell``), environment variable (``DYNAMO_DYNARUN``,
``EDMD_SINGLE``, ``EDMD_CELL``), ``PATH`` (``dynarun``) or in ``--peers-dir``; a peer not
found is reported and its rows are skipped.

EDMD is built as upstream's Makefile builds it (``gcc -Ofast -funroll-loops
-march=native``) from a copy patched in four places (``EDMD_PATCHES``): the thermostat of
``Single`` off (plain NVE, as ``Cell``); ``main`` takes ``maxtime``, ``warmtime`` and the
name of the start file from the command line; its ``init.sph`` reader also reads three
velocity columns, which then replace the random velocities; and a monotonic clock and
the process's CPU clock, started when the simulated time passes ``warmtime``, give its
collisions per second (``colcounter``, collisions only) with its set-up and warm-up
excluded.

The same scene for every code
-----------------------------
Each scene is built by our builders (``needle_gas``, ``sphere_gas``; ``seed=1``, or seeds
1 to ``R`` for ``R`` replicas) and relabelled along the Morton curve of our engine's
cells (the order our engine uses internally, so every code starts with the same memory
layout); positions, velocities, axes, angular velocities, lengths, inertias, diameters,
the box and the restitution are written to DynamO's XML and EDMD's start file at full
double precision. Every turn of every code starts from that state, is warmed up and then
timed over a window, replica by replica, and sums the replicas' collisions and times:

- ours: a fresh ``EventDrivenDynamics`` on a copy of the scene, run for the warm-up
  collisions, then ``engine.advance`` for the window's collisions (the thread's CPU
  time and the wall clock around the engine call, less the cost of a call that
  processes nothing, about 20 us, measured in the same turn; the collisions from the
  engine's counters; no garbage collection inside the window; the numba cache is
  warmed by a first turn that is not counted);
- EDMD: warmed for the simulated time ours took for its warm-up, timed to the end of
  the simulated time of ours' window (its own clock);
- DynamO: run for the same warm-up and window collisions; its periodic status lines
  (every tenth of the window, flushed) are time-stamped here as they arrive, and the
  rate is the events between the line at the end of the warm-up and the last one over
  the CPU time (``/proc``) or wall time between them, times the collisions' share of its
  events (the ``CORE`` events of its output file over its event count).

The needle gases of the growth (``needles-1e3``, ``-1e4``, ``-1e5``) are timed on the
same physics: ``10^5 / N`` replicas, each warmed for 0.02 and timed for 0.1 collisions
per particle, so that every size times 10,000 collisions of needles in the same state of
the cooling gas (``SCENES``: a long window at ``10^3`` timed a cooler, more clustered gas
than the short one at ``10^5`` could, and one small gas is a small sample).

The rates are per second of each process's CPU time: on a shared machine a process gets
anything from a fraction of a core to all of it. The ratios on the wall clock are
printed beside them.

The turns are paired: in each round, for each peer, ours and the peer take one turn each
(who goes first alternates), and the ratio of the pair is ours / peer. All processes run
on one core (``--cpu``, default the last). Every scene's worker is started before the
first round, and each round runs every scene (in reverse order in every other round,
our turns of two neighbouring scenes side by side), so that the growth of a cost with
``N`` is also a ratio of turns taken in the same minute: it is given per round, median
and range, beside the ratio of the medians. The table gives per scene and peer the
median ratio of the rounds with its range, and each code's median rate.

Before anything is timed, a check (``--no-check`` skips it) compares the physics of the scene
files with ours: the collisions per needle per unit time of an elastic needle gas in
DynamO, in ours and from ``theory.collision_frequency``, and DynamO's energy (kinetic,
translational and rotational) after a run at ``e = 0.8`` against ours after the same
collisions; for spheres, EDMD's and ours' collision frequencies and EDMD's temperature.
A scene a peer reads differently gives a meaningless ratio.

Run:  python benchmarks/peers.py [--quick] [--markdown FILE] [--rounds 3] [--cpu 1]
                                 [--build --dynamo-src DIR --stator-src DIR --edmd-src DIR]
"""

import argparse
import bz2
import datetime
import gc
import json
import math
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
DEFAULT_PEERS_DIR = os.environ.get("PEERS_DIR", os.path.join(os.path.dirname(REPO), "peers"))

# ---------------------------------------------------------------------------------------
# The scenes
# ---------------------------------------------------------------------------------------

#: name: (kind, builder kwargs, restitution, warm-up collisions per particle, window
#: collisions of one replica, peers, rounds or None for --rounds, replicas). Sized for a
#: full run of about 20 minutes on a shared 2-core machine: DynamO does about 1,000-2,500
#: needle collisions per second at n L^3 = 0.72, about 50 in the dense scene, and 5 x 10^4
#: sphere collisions per second; EDMD and ours 2-5 x 10^5.
#:
#: The three needle gases, whose costs per collision are compared across N (the growth
#: table), are timed on the same physics: each replica (its own seed) is warmed for 0.02
#: and timed for 0.1 collisions per particle, and the smaller gases run 10^5 / N replicas,
#: so that every size times 10,000 collisions of needles in the same state. A gas at
#: e = 0.8 cools and clusters, and its events per collision depend on that state (1,000
#: needles, 30 seeds: 6.05 events and 4.60 crossings per collision over the 0.5-8.5 per
#: particle that peers.py timed until 2026-12-24, 5.92 and 4.81 over 0.02-0.12), and a
#: single small gas is a small sample (4.4-7.1 events per collision in successive windows
#: of 500 collisions of seed 1): the window of 10^5 needles is limited by DynamO's speed
#: to about 0.1 collisions per particle, so the smaller gases are made to match it.
NEEDLE_WARM, NEEDLE_WINDOW, NEEDLE_SAMPLE = 0.02, 0.1, 100_000
SCENES = {
    "needles-1e3": ("needles", dict(n=1_000, density=0.72), 0.8, NEEDLE_WARM, 100,
                    ("dynamo",), None, 100),
    "needles-1e4": ("needles", dict(n=10_000, density=0.72), 0.8, NEEDLE_WARM, 1_000,
                    ("dynamo",), None, 10),
    "needles-1e5": ("needles", dict(n=100_000, density=0.72), 0.8, NEEDLE_WARM, 10_000,
                    ("dynamo",), None, 1),
    "dense": ("needles", dict(n=20_000, side=12.0), 0.9, 0.05, 2_000, ("dynamo",), 2, 1),
    "spheres-1e4": ("spheres", dict(n=10_000, packing_fraction=0.30), 1.0, 1.0, 600_000,
                    ("edmd-single", "edmd-cell", "dynamo"), None, 1),
    "spheres-3.2e4": ("spheres", dict(n=32_000, packing_fraction=0.30), 1.0, 0.5, 600_000,
                      ("edmd-single", "edmd-cell", "dynamo"), None, 1),
    "spheres-1e5": ("spheres", dict(n=100_000, packing_fraction=0.30), 1.0, 0.5, 600_000,
                    ("edmd-single", "edmd-cell", "dynamo"), None, 1),
    "spheres-1e6": ("spheres", dict(n=1_000_000, packing_fraction=0.30), 1.0, 0.2, 1_200_000,
                    ("edmd-single", "edmd-cell", "dynamo"), None, 1),
}
for _name, _scene in SCENES.items():
    if _name.startswith("needles-"):
        # the same state and the same sample at every N (above)
        assert _scene[4] == NEEDLE_WINDOW * _scene[1]["n"], _name
        assert _scene[7] * _scene[1]["n"] == NEEDLE_SAMPLE, _name
FULL = list(SCENES)
#: left out of the full run unless named in --scenes with --skip "": DynamO loading and
#: running a million spheres would take about a third of the run
DEFAULT_SKIP = "spheres-1e6:dynamo"
#: a few minutes: the two scenes of the issue's targets at N = 10^4 needles and 32,000
#: spheres, with shorter windows (sphere collisions) or fewer replicas (needles)
QUICK = {"needles-1e4": dict(replicas=5), "spheres-3.2e4": dict(window=300_000)}
PEER_NAMES = {"dynamo": "DynamO", "edmd-single": "EDMD Single", "edmd-cell": "EDMD Cell"}


def build_scene(kind, kwargs, seed=1):
    """One of our scenes, relabelled in the Morton order of our engine's cells."""
    from ase_needles import needle_gas, sphere_gas
    from ase_needles.engine import cell_grid, spatial_order

    kwargs = dict(kwargs)
    n = kwargs.pop("n")
    if kind == "needles":
        atoms = needle_gas(n, seed=seed, **kwargs)
        reach = float(np.max(atoms.arrays["length"]))
    else:
        atoms = sphere_gas(n, seed=seed, **kwargs)
        reach = float(np.max(atoms.arrays["diameter"]))
    box = atoms.cell.lengths()
    ncell = cell_grid(box, reach, n)
    order = spatial_order(atoms.positions % box, box / ncell, ncell)
    return atoms[order]


def velocities(atoms):
    return atoms.get_momenta() / atoms.get_masses()[:, None]


# ---------------------------------------------------------------------------------------
# EDMD: build and scene file
# ---------------------------------------------------------------------------------------

EDMD_VARIANTS = {"single": ("Single", "mdSingle"), "cell": ("Cell", "mdCell")}

_EDMD_MAIN = r'''static double peers_clock(clockid_t clock)
{
    struct timespec t; clock_gettime(clock, &t);
    return t.tv_sec + 1e-9 * t.tv_nsec;
}
int main(int argc, char** argv)
{
    double warmtime = 0;
    if (argc > 1) maxtime = atof(argv[1]);
    if (argc > 2) warmtime = atof(argv[2]);
    if (argc > 3) { strncpy(inputfilename, argv[3], 99); inputfilename[99] = 0; }
    initialconfig = 0;
    init();
    printf("Starting\n");
    while (simtime < warmtime) step();
    unsigned int c0 = colcounter; double t0 = simtime;
    double w0 = peers_clock(CLOCK_MONOTONIC), u0 = peers_clock(CLOCK_PROCESS_CPUTIME_ID);
    while (simtime <= maxtime)
    {
      step();
    }
    double w1 = peers_clock(CLOCK_MONOTONIC), u1 = peers_clock(CLOCK_PROCESS_CPUTIME_ID);
    printf("EDMD_MEASURE collisions=%u wall=%.6f cpu=%.6f simtime=%.9f\n",
           colcounter - c0, w1 - w0, u1 - u0, simtime - t0);
    simtime = maxtime;
'''

#: (pattern, replacement, variants it applies to): the changes made to a copy of EDMD
EDMD_PATCHES = [
    # a clock for the timer
    (r"#include <stdio.h>\n", "#include <stdio.h>\n#include <time.h>\n"
     "static int peers_file_velocities = 0;\n", ("single", "cell")),
    # plain NVE hard spheres in both variants (Cell has no thermostat upstream)
    (r"const int usethermostat = 1;", "const int usethermostat = 0;", ("single",)),
    # the command line, the start file and the timer
    (r'int main\(\)\s*\{\s*init\(\);\s*printf\("Starting\\n"\);\s*while \(simtime <= maxtime\)'
     r'\s*\{\s*step\(\);\s*\}\s*simtime = maxtime;\n', _EDMD_MAIN, ("single", "cell")),
    # the start file's particle lines may carry velocities: "a x y z r vx vy vz"
    (r'ftmp = sscanf\(buffer, "%c %lf  %lf  %lf %lf\\n", &tmp, &\(p->x\), &\(p->y\), '
     r'&\(p->z\), &\(p->radius\)\);',
     'ftmp = sscanf(buffer, "%c %lf %lf %lf %lf %lf %lf %lf", &tmp, &(p->x), &(p->y), '
     '&(p->z), &(p->radius), &(p->vx), &(p->vy), &(p->vz));\n'
     '        if (ftmp == 8) { peers_file_velocities = 1; ftmp = 5; }', ("single", "cell")),
    # ... which then replace the random ones
    (r"void randommovement\(\)\n\{\n", "void randommovement()\n{\n"
     '    if (peers_file_velocities) { printf("Velocities read from file\\n"); return; }\n',
     ("single", "cell")),
]


def _git_export(src, dest, commit="HEAD"):
    """Extract ``commit`` of the git directory ``src`` (bare or a work tree) into ``dest``."""
    git_dir = src if os.path.isfile(os.path.join(src, "HEAD")) else os.path.join(src, ".git")
    os.makedirs(dest, exist_ok=True)
    archive = subprocess.run(["git", "--git-dir", git_dir, "archive", commit],
                             check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", dest], input=archive, check=True)
    return subprocess.run(["git", "--git-dir", git_dir, "rev-parse", commit], check=True,
                          capture_output=True, text=True).stdout.strip()


def build_edmd(src, out):
    """Build EDMD's Single and Cell variants, patched (``EDMD_PATCHES``), into ``out``."""
    shutil.rmtree(out, ignore_errors=True)
    commit = _git_export(src, os.path.join(out, "src"))
    print(f"EDMD {commit}: building into {out}", file=sys.stderr)
    paths = {}
    for variant, (sub, stem) in EDMD_VARIANTS.items():
        path = os.path.join(out, "src", sub, stem + ".c")
        with open(path) as f:
            code = f.read()
        for pattern, replacement, applies in EDMD_PATCHES:
            if variant in applies:
                code, count = re.subn(pattern, lambda m, r=replacement: r, code, count=1)
                if count != 1:
                    raise RuntimeError(f"EDMD patch not applicable to {path}: {pattern[:40]}")
        with open(path, "w") as f:
            f.write(code)
        header = path[:-2] + ".h"
        with open(header) as f:
            h = f.read()
        with open(header, "w") as f:
            f.write(h.replace("int main();", "int main(int argc, char** argv);"))
        binary = os.path.join(out, f"edmd_{variant}")
        subprocess.run(["nice", "gcc", "-Wall", "-Ofast", "-funroll-loops", "-march=native",
                        stem + ".c", "-o", binary, "-lm"], cwd=os.path.dirname(path),
                       check=True, capture_output=True)
        paths[variant] = binary
    with open(os.path.join(out, "COMMIT"), "w") as f:
        f.write(commit + "\n")
    return paths


def write_edmd(path, atoms):
    """EDMD's start file: ``N``, the box, then ``a x y z radius vx vy vz`` per sphere."""
    masses = atoms.get_masses()
    if not np.all(masses == 1.0):
        raise ValueError("EDMD's reader gives every sphere mass 1: masses must be 1")
    box = atoms.cell.lengths()
    pos = atoms.positions % box
    vel = velocities(atoms)
    radius = 0.5 * atoms.arrays["diameter"]
    with open(path, "w") as f:
        f.write(f"{len(atoms)}\n{box[0]:.17g} {box[1]:.17g} {box[2]:.17g}\n")
        rows = np.column_stack([pos, radius, vel])
        np.savetxt(f, rows, fmt="a %.17g %.17g %.17g %.17g %.17g %.17g %.17g")


def run_edmd(binary, start_file, warm_time, end_time, workdir, cpu):
    """One timed EDMD run: its collisions, wall time and rate after the warm-up."""
    out = subprocess.run([binary, repr(end_time), repr(warm_time), start_file],
                         cwd=workdir, capture_output=True, text=True, check=True,
                         preexec_fn=_pin(cpu))
    m = re.search(r"EDMD_MEASURE collisions=(\d+) wall=([\d.]+) cpu=([\d.]+) simtime=([\d.]+)",
                  out.stdout)
    if not m or "Velocities read from file" not in out.stdout:
        raise RuntimeError(f"EDMD did not run the scene:\n{out.stdout[-2000:]}")
    temps = [float(t) for t in re.findall(r"T: ([\d.]+)", out.stdout)]
    return dict(collisions=int(m[1]), wall=float(m[2]), cpu=float(m[3]),
                rate=int(m[1]) / float(m[3]), wall_rate=int(m[1]) / float(m[2]),
                sim_time=float(m[4]), temperature=temps[-1] if temps else math.nan)


def _pin(cpu):
    if cpu is None or not hasattr(os, "sched_setaffinity"):
        return None
    return lambda: os.sched_setaffinity(0, {cpu})


# ---------------------------------------------------------------------------------------
# Ours: one worker process per scene
# ---------------------------------------------------------------------------------------

def _dispatch_cost(engine, calls=3):
    """The CPU time of calls of ``engine.advance`` that process no event (``max_events=0``):
    the Python wrapper and numba's dispatch of the engine's arrays, about 20 us, the same
    at every ``N``. Taken out of every window, since a window of 100 collisions of 1,000
    needles takes about 1 ms."""
    times = []
    for _ in range(calls):
        start = time.thread_time()
        engine.advance(max_events=0)
        times.append(time.thread_time() - start)
    return times


def our_turn(bases, restitution, warm, window):
    """A turn of ours: for each replica (a scene of ``bases``), warm up, then time
    ``window`` collisions; the sums over the replicas.

    Returns the rate (collisions per second of the thread's CPU time in the engine
    calls, less the cost of the call itself, ``_dispatch_cost``; on the wall clock
    likewise), the collisions, CPU and wall time, each replica's simulated times of the
    warm-up's end and of the window, and the events per collision in the windows (the
    engine's counters).
    """
    from ase_needles import EventDrivenDynamics
    from ase_needles.engine import Status

    done, cpu, wall, calls, dispatch, times = 0, 0.0, 0.0, 0, [], []
    counted = ("events", "crossings", "invalidated", "horizons", "pair_searches")
    sums = dict.fromkeys(counted, 0)
    for base in bases:
        atoms = base.copy()
        dyn = EventDrivenDynamics(atoms, 1.0, restitution=restitution, progress=False)
        dyn.run_until(collisions=warm)
        engine = dyn.engine
        c0, t0, k0 = engine.collisions, engine.time, engine.counters()
        # no collection of the hundred engines' garbage inside a window of 1 ms
        gc.disable()
        start, start_cpu = time.perf_counter(), time.thread_time()
        while engine.collisions < c0 + window:
            status = engine.advance(collisions=c0 + window, max_events=10**9)
            calls += 1
            if status not in (Status.REACHED_COLLISIONS, Status.EVENT_BUDGET):
                raise RuntimeError(f"our engine stopped with {status!r}")
        wall += time.perf_counter() - start
        cpu += time.thread_time() - start_cpu
        gc.enable()
        k1 = engine.counters()
        for k in counted:
            sums[k] += k1[k] - k0[k]
        done += engine.collisions - c0
        times.append((t0, engine.time - t0))
        dispatch += _dispatch_cost(engine)
    call = statistics.median(dispatch)
    net, net_wall = cpu - calls * call, wall - calls * call
    return dict(rate=done / net, wall_rate=done / net_wall, collisions=done, wall=net_wall,
                cpu=net, dispatch=call, calls=calls, replicas=times,
                warm_time=times[0][0], sim_time=times[0][1],
                per_collision={k: v / done for k, v in sums.items()})


def worker(args):
    """Build the scene's replicas, write the peers' files, warm the numba cache with one
    turn and say ``ready``; then answer every ``go`` on standard input with one turn
    (JSON)."""
    if args.cpu is not None and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {args.cpu})
    kind, kwargs, e, warm_pp, window, _, _, replicas = SCENES[args.worker]
    window = args.window or window
    replicas = args.replicas or replicas
    start = time.perf_counter()
    # replica k is the scene of seed k + 1 (seed 1 alone where there is one)
    bases = [build_scene(kind, kwargs, seed=k + 1) for k in range(replicas)]
    built = time.perf_counter() - start
    n = len(bases[0])
    warm = int(round(warm_pp * n))
    files = {}
    writes = args.writes.split(",") if args.writes else []
    if any(p.startswith("edmd") for p in writes):
        files["edmd"] = [os.path.join(args.files, f"start{k}.sph") for k in range(replicas)]
        for path, base in zip(files["edmd"], bases, strict=True):
            write_edmd(path, base)
    if "dynamo" in writes:
        files["dynamo"] = [os.path.join(args.files, f"config{k}.xml")
                           for k in range(replicas)]
        for path, base in zip(files["dynamo"], bases, strict=True):
            write_dynamo(path, base, e)
    first = our_turn(bases, e, warm, window)
    print("ready " + json.dumps(dict(n=n, warm=warm, window=window, replicas=replicas,
                                     build_s=built, files=files, first=first)), flush=True)
    for line in sys.stdin:
        if line.strip() != "go":
            break
        print(json.dumps(our_turn(bases, e, warm, window)), flush=True)


class Ours:
    """Our worker process for one scene (``worker``)."""

    def __init__(self, scene, window, files, cpu, writes=(), replicas=None):
        cmd = [sys.executable, os.path.abspath(__file__), "--worker", scene,
               "--files", files, "--writes", ",".join(writes)]
        if window:
            cmd += ["--window", str(window)]
        if replicas:
            cmd += ["--replicas", str(replicas)]
        if cpu is not None:
            cmd += ["--cpu", str(cpu)]
        self.proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     text=True, cwd=REPO)
        line = self.proc.stdout.readline()
        if not line.startswith("ready "):
            raise RuntimeError(f"our worker for {scene} failed before timing")
        self.info = json.loads(line[6:])

    def turn(self):
        self.proc.stdin.write("go\n")
        self.proc.stdin.flush()
        line = self.proc.stdout.readline()
        if not line:
            raise RuntimeError("our worker failed")
        return json.loads(line)

    def close(self):
        self.proc.stdin.close()
        self.proc.wait()


# ---------------------------------------------------------------------------------------
# DynamO: build, scene file, run
# ---------------------------------------------------------------------------------------

def build_dynamo(src, stator_src, out, jobs=1, make=True):
    """Build DynamO's ``dynarun`` and ``dynamod`` (Release, no visualiser) into ``out``.

    DynamO keeps its stator library as a git submodule (``extern/stator``) that ``git
    archive`` leaves empty: the commit DynamO pins is taken from its tree and exported
    from ``stator_src``. Needs cmake, g++ and the headers of boost, eigen and bzip2
    (Debian: ``libboost-all-dev libeigen3-dev libbz2-dev``); ``nice make -j jobs`` took
    260 s with 2 jobs on an idle 2-core machine.
    """
    shutil.rmtree(out, ignore_errors=True)
    srcdir, builddir = os.path.join(out, "src"), os.path.join(out, "build")
    commit = _git_export(src, srcdir)
    git_dir = src if os.path.isfile(os.path.join(src, "HEAD")) else os.path.join(src, ".git")
    pinned = subprocess.run(["git", "--git-dir", git_dir, "ls-tree", "HEAD", "extern/stator"],
                            check=True, capture_output=True, text=True).stdout.split()[2]
    _git_export(stator_src, os.path.join(srcdir, "extern", "stator"), pinned)
    print(f"DynamO {commit}, stator {pinned}: building into {out}", file=sys.stderr)
    os.makedirs(builddir)
    with open(os.path.join(builddir, "build.log"), "w") as log:
        subprocess.run(["cmake", "-DCMAKE_BUILD_TYPE=Release", "-DVISUALIZER_SUPPORT=OFF",
                        srcdir], cwd=builddir, check=True, stdout=log, stderr=log)
        if make:   # make=False: configure only (a check of the sources)
            subprocess.run(["nice", "make", f"-j{jobs}", "dynarun", "dynamod"],
                           cwd=builddir, check=True, stdout=log, stderr=log)
    with open(os.path.join(out, "COMMIT"), "w") as f:
        f.write(f"{commit} stator {pinned}\n")
    return os.path.join(builddir, "dynarun")


def _quaternion(axis):
    """Unit quaternions ``(w, x, y, z)`` turning DynamO's initial director ``z`` onto
    ``axis`` (rows): ``q = (1 + z.u, z x u)`` normalised; ``u = -z`` turns about ``x``."""
    u = np.asarray(axis, dtype=float)
    q = np.column_stack([1.0 + u[:, 2], -u[:, 1], u[:, 0], np.zeros(len(u))])
    flip = q[:, 0] < 1e-12
    q[flip] = (0.0, 1.0, 0.0, 0.0)
    return q / np.linalg.norm(q, axis=1)[:, None]


def rotate_director(q):
    """DynamO's ``q * z`` (its ``Quaternion::operator*(Vector)``) for rows ``(w, x, y, z)``."""
    w, img = q[:, :1], q[:, 1:]
    z = np.zeros_like(img)
    z[:, 2] = 1.0
    return z + 2.0 * np.cross(img, np.cross(img, z) + w * z)


def write_dynamo(path, atoms, restitution):
    """DynamO's configuration of one of our scenes, in our units (lengths of the needle or
    the sphere diameter, which must be 1, masses 1): thin ``Lines`` with a spherical-top
    species of our inertia, or hard spheres; ``restitution`` as the interaction's
    ``Elasticity``; periodic box; the neighbour-list scheduler and sorter that DynamO's
    own packer (``dynamod -m 9``, ``-m 0``) writes for these systems. The capture map of
    the Lines (pairs closer than ``L``) is left out: DynamO builds it when it loads."""
    box = atoms.cell.lengths()
    pos = atoms.positions % box - 0.5 * box    # DynamO's primary image is centred on 0
    vel = velocities(atoms)
    masses = atoms.get_masses()
    if not np.all(masses == 1.0):
        raise ValueError("the DynamO writer expects masses of 1")
    needles = "axis" in atoms.arrays
    size = atoms.arrays["length"] if needles else atoms.arrays["diameter"]
    if not np.all(size == 1.0):
        raise ValueError("the DynamO writer expects needle lengths or diameters of 1")
    f17 = "{:.17g}".format
    with open(path, "w") as f:
        f.write('<?xml version="1.0"?>\n<DynamOconfig version="1.5.0">\n<Simulation>\n'
                '<Scheduler Type="NeighbourList"><Sorter Type="BoundedPQMinMax3"/></Scheduler>\n'
                f'<SimulationSize x="{f17(box[0])}" y="{f17(box[1])}" z="{f17(box[2])}"/>\n'
                '<Genus>\n')
        if needles:
            inertia = atoms.arrays["inertia"]
            if not np.all(inertia == inertia[0]):
                raise ValueError("the DynamO writer expects one inertia for all needles")
            f.write('<Species Mass="1" Name="Bulk" Type="SphericalTop" '
                    f'InertiaConstant="{f17(inertia[0])}"><IDRange Type="All"/></Species>\n')
        else:
            f.write('<Species Mass="1" Name="Bulk" Type="Point"><IDRange Type="All"/>'
                    '</Species>\n')
        f.write('</Genus>\n<BC Type="PBC"/>\n<Topology/>\n<Interactions>\n')
        if needles:
            f.write(f'<Interaction Type="Lines" Length="1" Elasticity="{f17(restitution)}" '
                    'Name="Bulk"><IDPairRange Type="All"/></Interaction>\n')
        else:
            f.write(f'<Interaction Type="HardSphere" Diameter="1" '
                    f'Elasticity="{f17(restitution)}" Name="Bulk">'
                    '<IDPairRange Type="All"/></Interaction>\n')
        # the scheduler adds its own cells (a global named SchedulerNBList), as in the
        # files dynamod writes for these systems
        f.write('</Interactions>\n<Locals/>\n<Globals/>\n<SystemEvents/>\n'
                '<Dynamics Type="Newtonian"/>\n</Simulation>\n<Properties/>\n')
        f.write('<ParticleData OrientationData="Y">\n' if needles else '<ParticleData>\n')
        if needles:
            q = _quaternion(atoms.arrays["axis"])
            w = atoms.arrays["angular_velocity"]
        for i in range(len(atoms)):
            p, v = pos[i], vel[i]
            f.write(f'<Pt ID="{i}"><P x="{f17(p[0])}" y="{f17(p[1])}" z="{f17(p[2])}"/>'
                    f'<V x="{f17(v[0])}" y="{f17(v[1])}" z="{f17(v[2])}"/>')
            if needles:
                f.write(f'<O x="{f17(w[i, 0])}" y="{f17(w[i, 1])}" z="{f17(w[i, 2])}"/>'
                        f'<U x="{f17(q[i, 1])}" y="{f17(q[i, 2])}" z="{f17(q[i, 3])}" '
                        f'w="{f17(q[i, 0])}"/>')
            f.write('</Pt>\n')
        f.write('</ParticleData>\n</DynamOconfig>\n')


def read_dynamo_output(path):
    """From DynamO's output file: its events, the collisions (``CORE`` events of
    interactions), the simulated time, the temperature and its timing."""
    opener = bz2.open if path.endswith(".bz2") else open
    with opener(path, "rt") as f:
        root = ET.parse(f).getroot()
    misc = root.find("Misc")
    duration = misc.find("Duration")
    counters = {}
    for entry in misc.find("EventCounters"):
        key = (entry.get("Type"), entry.get("Name"), entry.get("Event"))
        counters[key] = int(entry.get("Count"))
    core = sum(c for (t, _, ev), c in counters.items() if t == "Interaction" and ev == "CORE")
    temperature = misc.find("Temperature")
    return dict(events=int(duration.get("Events")), collisions=core,
                sim_time=float(duration.get("Time")), counters=counters,
                runtime=float(misc.find("Timing").get("RuntimeSeconds")),
                temperature=float(temperature.get("Current")) if temperature is not None
                else math.nan)


def read_dynamo_config(path):
    """Positions, velocities, angular velocities and axes of a DynamO configuration."""
    opener = bz2.open if path.endswith(".bz2") else open
    with opener(path, "rt") as f:
        root = ET.parse(f).getroot()
    pts = root.find("ParticleData").findall("Pt")

    def vec(tag):
        out = np.empty((len(pts), 3))
        for i, pt in enumerate(pts):
            node = pt.find(tag)
            if node is None:
                return None
            out[i] = [float(node.get(c)) for c in "xyz"]
        return out

    q = None
    if pts and pts[0].find("U") is not None:
        q = np.array([[float(pt.find("U").get(c)) for c in "wxyz"] for pt in pts])
    return dict(P=vec("P"), V=vec("V"), O=vec("O"),
                axis=None if q is None else rotate_director(q / np.linalg.norm(
                    q, axis=1)[:, None]))


def _cpu_seconds(pid):
    """CPU time (user and system, all threads) of a running process, from ``/proc``."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
    except OSError:
        return math.nan
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


_DYNAMO_STATUS = re.compile(r"Events (\d+)k, t ([-+.\deE]+)")


def run_dynamo(dynarun, config, warm, window, workdir, cpu, print_every=None):
    """One timed DynamO run of ``warm + window`` of its events from ``config``.

    Its status lines come every ``print_every`` events (flushed; by default a tenth of
    the window, so that a window of 100 collisions has ten); each is time-stamped here on
    arrival. Its lines give the events in thousands, so the ``k``-th line is taken as
    ``k * print_every`` events (checked against them). The rate is the events from the
    first line at or after the warm-up to the last line, over the CPU time (``/proc``,
    in clock ticks) or wall time between them, times the share of collisions among its
    events (from its output file).
    """
    every = print_every or max(1, window // 10)
    warm = -(-warm // every) * every
    total = warm + -(-window // every) * every
    out_data = os.path.join(workdir, "output.xml")
    out_config = os.path.join(workdir, "config.out.xml")
    cmd = [dynarun, config, "-c", str(total), "-p", str(every), "--out-data-file", out_data,
           "--out-config-file", out_config]
    proc = subprocess.Popen(cmd, cwd=workdir, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, bufsize=1,
                            preexec_fn=_pin(cpu))
    stamps, text = [], []
    for line in proc.stdout:
        now, cpu = time.perf_counter(), _cpu_seconds(proc.pid)
        text.append(line)
        m = _DYNAMO_STATUS.search(line)
        if m:
            events = (len(stamps) + 1) * every
            if not int(m[1]) * 1000 <= events < (int(m[1]) + 1) * 1000:
                raise RuntimeError(f"DynamO's status line {len(stamps) + 1} says "
                                   f"{m[1]}k events, not {events}:\n{line}")
            stamps.append((events, float(m[2]), now, cpu))
    if proc.wait() != 0:
        raise RuntimeError("dynarun failed:\n" + "".join(text[-30:]))
    out = read_dynamo_output(out_data)
    after = [s for s in stamps if s[0] >= warm]
    if len(after) < 2:
        raise RuntimeError("too few DynamO status lines:\n" + "".join(text[-30:]))
    (e0, t0, w0, u0), (e1, t1, w1, u1) = after[0], after[-1]
    share = out["collisions"] / out["events"]
    return dict(rate=share * (e1 - e0) / (u1 - u0), wall_rate=share * (e1 - e0) / (w1 - w0),
                collisions=share * (e1 - e0), wall=w1 - w0, cpu=u1 - u0, sim_time=t1 - t0,
                sim_time_total=out["sim_time"], events=out["events"],
                core=out["collisions"], share=share, runtime=out["runtime"],
                temperature=out["temperature"], counters=out["counters"],
                out_config=out_config)


# ---------------------------------------------------------------------------------------
# Finding the peers
# ---------------------------------------------------------------------------------------

def find_peers(args):
    """``{peer: binary}`` of the peers found; builds the missing ones with ``--build``."""
    found = {}
    dynarun = (args.dynarun or os.environ.get("DYNAMO_DYNARUN") or shutil.which("dynarun")
               or os.path.join(args.peers_dir, "dynamo", "build", "dynarun"))
    if not os.access(dynarun, os.X_OK) and args.build and args.dynamo_src:
        stator = args.stator_src or os.path.join(os.path.dirname(os.path.abspath(
            args.dynamo_src)), "..", "toastedcrumpets+stator", "repo")
        dynarun = build_dynamo(args.dynamo_src, stator, os.path.join(args.peers_dir, "dynamo"),
                               jobs=args.jobs)
    if os.access(dynarun, os.X_OK):
        found["dynamo"] = dynarun
    for variant in EDMD_VARIANTS:
        path = (getattr(args, f"edmd_{variant}") or os.environ.get(f"EDMD_{variant.upper()}")
                or os.path.join(args.peers_dir, "edmd", f"edmd_{variant}"))
        if not os.access(path, os.X_OK) and args.build and args.edmd_src:
            path = build_edmd(args.edmd_src, os.path.join(args.peers_dir, "edmd"))[variant]
        if os.access(path, os.X_OK):
            with open(path, "rb") as f:
                if b"Velocities read from file" not in f.read():
                    print(f"{path} is not EDMD as patched here (no start-file velocities): "
                          "rebuild it with --build", file=sys.stderr)
                    continue
            found[f"edmd-{variant}"] = path
    return found


#: the line ``build_dynamo`` and ``build_edmd`` print first: the peer and the commit built
BUILD_LINE = re.compile(r"^(?:DynamO|EDMD) ([0-9a-f]{7,40})\b", re.MULTILINE)


def commit_of(path):
    """The commit a peer's binary ``path`` was built from and where that was read, or
    ``(None, None)``: the ``COMMIT`` file ``build_*`` writes (beside the binary or one
    level up, in the build's root), else the build line in a log of the build beside the
    root (``<root>.log``, as ``--build 2> <root>.log`` leaves it), else the git
    directory of the root's sources."""
    here = os.path.dirname(os.path.abspath(path))
    for root in (here, os.path.dirname(here)):
        try:
            with open(os.path.join(root, "COMMIT")) as f:
                return f.read().split()[0][:7], os.path.join(root, "COMMIT")
        except (OSError, IndexError):
            pass
    for root in (here, os.path.dirname(here)):
        log = root + ".log"
        try:
            with open(log, errors="replace") as f:
                found = BUILD_LINE.search(f.read())
        except OSError:
            continue
        if found:
            return found.group(1)[:7], log
    for root in (here, os.path.dirname(here)):
        src = os.path.join(root, "src")
        if os.path.exists(os.path.join(src, ".git")):
            head = subprocess.run(["git", "-C", src, "rev-parse", "--short=7", "HEAD"],
                                  capture_output=True, text=True)
            if head.returncode == 0:
                return head.stdout.strip(), src
    return None, None


def version_of(path):
    """The package version a CMake build beside ``path`` declares (DynamO's
    ``CPackConfig.cmake``), or ``None``."""
    try:
        with open(os.path.join(os.path.dirname(os.path.abspath(path)),
                               "CPackConfig.cmake")) as f:
            found = re.search(r'^set\(CPACK_PACKAGE_VERSION "([^"]+)"\)', f.read(),
                              re.MULTILINE)
    except OSError:
        return None
    return found.group(1) if found else None


def provenance(path):
    """What is known of the build of the binary ``path``: its commit (and where it was
    read), its version, or that neither was recorded."""
    commit, where = commit_of(path)
    version = version_of(path)
    parts = [f"commit {commit} (from {where})" if commit
             else "commit not recorded (no COMMIT file, build log or git directory)"]
    if version:
        parts.append(f"version {version}")
    return ", ".join(parts)


def _short(path):
    """A peer's build in a few words for the table's last line: its commit, else its
    version and path."""
    commit = commit_of(path)[0]
    if commit:
        return commit
    version = version_of(path)
    return f"{version + ' ' if version else ''}at {path} (commit not recorded)"


# ---------------------------------------------------------------------------------------
# The physics check of the scene files
# ---------------------------------------------------------------------------------------

def check_needles(dynarun, cpu, n=1000, collisions=20_000):
    """DynamO and ours on the same needle scene: collision frequency of the elastic gas
    against ``theory.collision_frequency``, energy conservation, and the energy after the
    same collisions at ``e = 0.8``. Returns the lines to print."""
    from ase_needles import EventDrivenDynamics, theory
    from ase_needles.analysis import rotational_energy

    base = build_scene("needles", dict(n=n, density=0.72))
    lines = []
    for e in (1.0, 0.8):
        with tempfile.TemporaryDirectory() as tmp:
            cfg = os.path.join(tmp, "config.xml")
            write_dynamo(cfg, base, e)
            d = run_dynamo(dynarun, cfg, 0, collisions, tmp, cpu,
                           print_every=collisions // 5)
            conf = read_dynamo_config(d["out_config"])
        inertia = base.arrays["inertia"][0]
        e_dyn = 0.5 * np.sum(conf["V"] ** 2) + 0.5 * inertia * np.sum(conf["O"] ** 2)
        atoms = base.copy()
        dyn = EventDrivenDynamics(atoms, 1.0, restitution=e, progress=False)
        dyn.run_until(collisions=d["core"])
        e_ours = atoms.get_kinetic_energy() + rotational_energy(atoms)
        e0 = base.get_kinetic_energy() + rotational_energy(base)
        t_ours = dyn.get_time()
        t_tr = 2 * base.get_kinetic_energy() / (3 * n)
        t_rot = rotational_energy(base) / n
        if e == 1.0:
            omega = theory.collision_frequency(t_tr, t_rot, density=0.72)
            # collisions per needle per unit time, with the Poisson error of the count
            f_dyn = 2 * d["core"] / (n * d["sim_time_total"])
            f_ours = 2 * d["core"] / (n * t_ours)
            err = 1 / math.sqrt(d["core"])
            lines.append(
                f"needles N={n} e=1: collisions per needle per unit time: DynamO "
                f"{f_dyn:.4f}, ours {f_ours:.4f}, theory {omega:.4f} (counting error "
                f"{100 * err:.1f}%); energy change over {d['core']} collisions: DynamO "
                f"{e_dyn / e0 - 1:+.1e}, ours {e_ours / e0 - 1:+.1e}")
        else:
            a, b = theory.cooling_curve([d["sim_time_total"], t_ours], restitution=e,
                                        density=0.72, T_tr0=t_tr, T_rot0=t_rot)
            e_theory = (1.5 * a + b) / (1.5 * t_tr + t_rot)
            lines.append(
                f"needles N={n} e={e}: energy after {d['core']} collisions / initial: "
                f"DynamO {e_dyn / e0:.4f} at t = {d['sim_time_total']:.2f}, ours "
                f"{e_ours / e0:.4f} at t = {t_ours:.2f}; theory.cooling_curve at those "
                f"times {e_theory[0]:.4f}, {e_theory[1]:.4f}")
    return lines


def check_spheres(edmd, cpu, n=10_000, time_span=2.0):
    """EDMD and ours on the same sphere scene: collisions per sphere per unit time against
    Enskog's (``theory.enskog_collision_frequency``, Carnahan-Starling contact value) and
    EDMD's temperature at the end. Returns the line to print."""
    from ase_needles import EventDrivenDynamics, theory

    base = build_scene("spheres", dict(n=n, packing_fraction=0.30))
    with tempfile.TemporaryDirectory() as tmp:
        start = os.path.join(tmp, "start.sph")
        write_edmd(start, base)
        d = run_edmd(edmd, start, 0.0, time_span, tmp, cpu)
    atoms = base.copy()
    dyn = EventDrivenDynamics(atoms, 1.0, restitution=1.0, progress=False)
    dyn.run_until(time_span)
    t0 = 2 * base.get_kinetic_energy() / (3 * n)
    omega = theory.enskog_collision_frequency(t0, packing_fraction=0.30)
    f_edmd = 2 * d["collisions"] / (n * d["sim_time"])
    f_ours = 2 * dyn.collisions / (n * dyn.get_time())
    t1 = 2 * atoms.get_kinetic_energy() / (3 * n)
    return (f"spheres N={n} phi=0.3 e=1: collisions per sphere per unit time: EDMD "
            f"{f_edmd:.4f}, ours {f_ours:.4f}, Enskog {omega:.4f} (counting error "
            f"{100 / math.sqrt(d['collisions']):.1f}%); temperature at the end: EDMD "
            f"{d['temperature']:.6f} (printed to 6 digits), ours {t1:.15f}, start {t0:.15f}")


# ---------------------------------------------------------------------------------------
# The side-by-side runs
# ---------------------------------------------------------------------------------------

def peer_turn(peer, binary, files, info, workdir, cpu):
    """One turn of a peer: a run of each replica, the same warm-up and window as ours
    (EDMD: their simulated times in our first turn), summed over the replicas."""
    runs = []
    for k in range(info["replicas"]):
        if peer.startswith("edmd"):
            t_warm, t_window = info["first"]["replicas"][k]
            runs.append(run_edmd(binary, files["edmd"][k], t_warm, t_warm + t_window,
                                 workdir, cpu))
        else:
            runs.append(run_dynamo(binary, files["dynamo"][k], info["warm"], info["window"],
                                   workdir, cpu))
    if len(runs) == 1:
        return runs[0]
    total = dict(runs[0])
    for key in ("collisions", "wall", "cpu", "sim_time", "sim_time_total", "events", "core",
                "runtime"):
        if key in total:
            total[key] = sum(r[key] for r in runs)
    if "counters" in total:
        total["counters"] = {key: sum(r["counters"].get(key, 0) for r in runs)
                             for key in set().union(*(r["counters"] for r in runs))}
    total["rate"] = total["collisions"] / total["cpu"]
    total["wall_rate"] = total["collisions"] / total["wall"]
    return total


def measure(scenes, peers, args, progress, tmp):
    """The paired turns of the scenes, round by round: ``{scene: (info, {peer: [(ours
    turn, peer turn), ...]})}``, the ``r``-th pair of every scene from round ``r``.

    Every scene's worker is started first; then each round runs every scene's pairs (the
    scenes in order, in reverse order in the next round), so that the turns a growth
    compares (``summarise``) are taken in the same minute, not a whole scene's rounds
    apart: the load of this machine drifts by 10-20% from one scene to the next."""
    workers, results = {}, {}
    try:
        for scene in scenes:
            wanted = [p for p in SCENES[scene][5] if p in peers and f"{scene}:{p}" not in
                      args.skip]
            quick = QUICK.get(scene, {}) if args.quick else {}
            files = os.path.join(tmp, scene)
            os.makedirs(files)
            ours = Ours(scene, quick.get("window"), files, args.cpu, writes=wanted,
                        replicas=quick.get("replicas"))
            workers[scene] = (ours, wanted, files)
            info = ours.info
            first = info["first"]
            results[scene] = (info, {p: [] for p in wanted})
            progress.write(f"{scene}: N={info['n']}, {info['replicas']} replica(s) built in "
                           f"{info['build_s']:.1f} s; each warmed for {info['warm']} "
                           f"collisions (t = {first['warm_time']:.4g}), window "
                           f"{info['window']} (t = {first['sim_time']:.4g}); first turn "
                           f"{first['rate']:,.0f}/s (an engine call's own cost "
                           f"{1e6 * first['dispatch']:.1f} us, taken out)")
        for r in range(max(SCENES[s][6] or args.rounds for s in scenes)):
            order = [s for s in (scenes if r % 2 == 0 else scenes[::-1])
                     if r < (SCENES[s][6] or args.rounds)]
            for k, scene in enumerate(order):
                ours, wanted, files = workers[scene]
                info, pairs = results[scene]
                for j, peer in enumerate(wanted):
                    got = {}
                    # peer first, then ours, then ours of the next scene: our turns of
                    # two scenes side by side (and the peers' two of ours apart); as the
                    # order of the scenes turns round, each scene's pair does too
                    for who in ((1, 0) if (k + j) % 2 == 0 else (0, 1)):
                        if who == 0:
                            got[0] = ours.turn()
                        else:
                            got[1] = peer_turn(peer, peers[peer], info["files"], info, files,
                                               args.cpu)
                        progress.update()
                    pairs[peer].append((got[0], got[1]))
                    progress.write(f"  {scene} round {r + 1} {PEER_NAMES[peer]}: ours "
                                   f"{got[0]['rate']:,.0f}/s, peer {got[1]['rate']:,.0f}/s, "
                                   f"ratio {got[0]['rate'] / got[1]['rate']:.2f}")
    finally:
        for ours, _, _ in workers.values():
            ours.close()
    return results


def _spread(values):
    return statistics.median(values), min(values), max(values)


def summarise(results):
    """Table rows (markdown) and the growth of the cost per collision with ``N``."""
    rows = []
    medians = {}
    for scene, (info, pairs) in results.items():
        kind = SCENES[scene][0]
        for peer, turns in pairs.items():
            if not turns:
                continue
            ratio = _spread([a["rate"] / b["rate"] for a, b in turns])
            wall = _spread([a["wall_rate"] / b["wall_rate"] for a, b in turns])
            ours = statistics.median(a["rate"] for a, _ in turns)
            theirs = statistics.median(b["rate"] for _, b in turns)
            medians[(kind, peer, info["n"])] = (ours, theirs)
            per = statistics.median(a["per_collision"]["events"] for a, _ in turns)
            if peer == "dynamo":
                b = turns[-1][1]
                peer_per = f"{b['events'] / b['core']:.2f} counted, " \
                           f"{sum(b['counters'].values()) / b['core']:.2f} in all"
            else:
                peer_per = "-"
            label = "dense needles" if scene == "dense" else kind
            rows.append(f"| {label} | {info['n']:,} | {PEER_NAMES[peer]} | {ours:,.0f} | "
                        f"{theirs:,.0f} | **{ratio[0]:.2f}** ({ratio[1]:.2f}-{ratio[2]:.2f}) | "
                        f"{wall[0]:.2f} ({wall[1]:.2f}-{wall[2]:.2f}) | "
                        f"{len(turns)} | {per:.2f} | {peer_per} |")
    growth = []
    for kind, names in (("needles", ("needles-1e3", "needles-1e4", "needles-1e5")),
                        ("spheres", ("spheres-1e4", "spheres-3.2e4", "spheres-1e5",
                                     "spheres-1e6"))):
        present = [name for name in names if name in results]
        if len(present) < 2:
            continue
        small, large = results[present[0]], results[present[-1]]
        for peer in PEER_NAMES:
            if small[1].get(peer) and large[1].get(peer):
                lo = medians[(kind, peer, small[0]["n"])]
                hi = medians[(kind, peer, large[0]["n"])]
                # cost per collision is 1/rate: its growth is the small scene's rate over
                # the large one's; per round, from turns minutes apart (``measure``)
                rounds = list(zip(small[1][peer], large[1][peer], strict=True))
                ours = _spread([a[0]["rate"] / b[0]["rate"] for a, b in rounds])
                theirs = _spread([a[1]["rate"] / b[1]["rate"] for a, b in rounds])
                growth.append(f"| {kind} | {small[0]['n']:,} -> {large[0]['n']:,} | "
                              f"{PEER_NAMES[peer]} | **x{ours[0]:.2f}** ({ours[1]:.2f}-"
                              f"{ours[2]:.2f}) | x{lo[0] / hi[0]:.2f} | x{theirs[0]:.2f} "
                              f"({theirs[1]:.2f}-{theirs[2]:.2f}) | x{lo[1] / hi[1]:.2f} |")
    return rows, growth


def git_commit():
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=REPO, check=True,
                              capture_output=True, text=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                               cwd=REPO, capture_output=True, text=True).stdout.strip()
        return head + (" (with uncommitted changes)" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true",
                        help=f"only {', '.join(QUICK)}, shorter windows (a few minutes)")
    parser.add_argument("--scenes", help=f"comma-separated, of {', '.join(SCENES)}")
    parser.add_argument("--skip", default=DEFAULT_SKIP,
                        help=f"scene:peer pairs not to run, comma-separated (default "
                             f"{DEFAULT_SKIP}; '' for none)")
    parser.add_argument("--rounds", type=int, default=None, help="default 3 (quick: 2)")
    parser.add_argument("--cpu", type=int, default=None,
                        help="the core every process runs on (default: the last one)")
    parser.add_argument("--markdown", help="also write the tables to this file")
    parser.add_argument("--no-check", action="store_true", help="skip the physics check")
    parser.add_argument("--peers-dir", default=DEFAULT_PEERS_DIR)
    parser.add_argument("--dynarun")
    parser.add_argument("--edmd-single")
    parser.add_argument("--edmd-cell")
    parser.add_argument("--build", action="store_true", help="build the peers not found")
    parser.add_argument("--dynamo-src")
    parser.add_argument("--stator-src")
    parser.add_argument("--edmd-src")
    parser.add_argument("--jobs", type=int, default=1, help="make -j for DynamO's build")
    parser.add_argument("--worker", help=argparse.SUPPRESS)
    parser.add_argument("--files", help=argparse.SUPPRESS)
    parser.add_argument("--writes", help=argparse.SUPPRESS)
    parser.add_argument("--window", type=int, help=argparse.SUPPRESS)
    parser.add_argument("--replicas", type=int, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker:
        worker(args)
        return
    if args.cpu is None and hasattr(os, "sched_getaffinity"):
        args.cpu = max(os.sched_getaffinity(0))
    args.skip = set(filter(None, args.skip.split(",")))
    from machine import cpu_model
    from tqdm.auto import tqdm

    started = time.perf_counter()
    load0 = os.getloadavg()
    when = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    peers = find_peers(args)
    scenes = args.scenes.split(",") if args.scenes else list(QUICK if args.quick else FULL)
    rounds = args.rounds or (2 if args.quick else 3)
    args.rounds = rounds
    header = (f"{when}; commit {git_commit()}; CPU {cpu_model()}, "
              f"{os.cpu_count()} cores, every process on core {args.cpu}; "
              f"load average {load0[0]:.2f} at the start")
    print(header, flush=True)
    for peer in PEER_NAMES:
        if peer in peers:
            print(f"{PEER_NAMES[peer]}: {peers[peer]}; {provenance(peers[peer])}")
        else:
            print(f"{PEER_NAMES[peer]}: not found (see --help: --build, --peers-dir); "
                  "its rows are skipped")
    if not peers:
        print("no peer installed: nothing to compare")
        return
    checks = []
    if not args.no_check:
        if "dynamo" in peers and any(SCENES[s][0] == "needles" for s in scenes):
            checks += check_needles(peers["dynamo"], args.cpu)
        if "edmd-single" in peers and any(SCENES[s][0] == "spheres" for s in scenes):
            checks.append(check_spheres(peers["edmd-single"], args.cpu))
        for line in checks:
            print("check: " + line, flush=True)
    results = {}
    total = sum(2 * (SCENES[s][6] or rounds) * len([p for p in SCENES[s][5] if p in peers
                                  and f"{s}:{p}" not in args.skip]) for s in scenes)
    try:
        with (tqdm(total=total, desc="turns", file=sys.stderr) as progress,
              tempfile.TemporaryDirectory(prefix="peers-") as tmp):
            results = measure(scenes, peers, args, progress, tmp)
    except KeyboardInterrupt:
        print("interrupted: no table", file=sys.stderr)
    load1 = os.getloadavg()
    rows, growth = summarise(results)
    lines = [
        f"Measured {header}, {load1[0]:.2f} at the end; {rounds} rounds; "
        f"{time.perf_counter() - started:.0f} s in all. `python benchmarks/peers.py"
        f"{''.join(' ' + a for a in (argv if argv is not None else sys.argv[1:]))}`.",
        "",
        "| scene | `N` | peer | ours, collisions/s | peer, collisions/s | "
        "ours / peer, median (range) | the same on the wall clock | pairs | "
        "our events / collision | peer's events / collision |",
        "|---|---|---|---|---|---|---|---|---|---|",
        *rows,
    ]
    if growth:
        lines += ["", "| scenes | `N` | peer | our cost per collision grows: median of the "
                  "rounds (range) | of the medians | the peer's: rounds | of the medians |",
                  "|---|---|---|---|---|---|---|", *growth]
    if checks:
        lines += ["", "Physics check of the scene files, before timing:", ""]
        lines += [f"- {c}" for c in checks]
    lines += ["", "Peers: " + "; ".join(f"{PEER_NAMES[p]} {_short(b)}"
                                         for p, b in peers.items())]
    text = "\n".join(lines)
    print()
    print(text)
    if args.markdown:
        with open(args.markdown, "w") as f:
            f.write(text + "\n")


if __name__ == "__main__":
    main()

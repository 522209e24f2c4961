"""Time to the first collision of a fresh install (numba's cache cold) and of later runs
(cache warm), per particle model and for the README's main job.

Each measurement is a fresh Python process timed from before ``import ase_needles`` to the
end of its first call of the engine (the first collision; for the models a few hundred).
Cold: the package's sources are copied into an empty folder first (no ``__pycache__``)
and ``NUMBA_CACHE_DIR`` points at an empty folder, so numba compiles everything the
scene needs, as on a fresh install. Warm: the same copy run again, loading the cache
that the cold run wrote. The same code with everything in memory takes well under
0.1 s, so the times are compilation (cold) or cache loading and imports (warm).

Jobs: ``main`` is the README's main job, ``examples/fig2_needle_cooling.py --quick``, up
to its first collision (2000 smooth needles, constant restitution 0.8, writing a
trajectory; the example imports matplotlib only to draw its figure, after the run);
``needles``, ``needles-rough``, ``spheres``, ``spinning-spheres`` are one small scene of
each model and law.

Both wall time and CPU time of the child are printed: on a loaded machine wall time
grows with the load, CPU time much less. ``--against TREE`` times another source tree
(a checkout, ``git worktree add ../base <commit>``) in the same run, interleaved (A, B,
A, B), for a before/after comparison; ``--cold N`` repeats the cold runs (A, B, B, A, ...),
each on a fresh copy, and prints their medians and every run.

Run:  python benchmarks/bench_compile.py [--jobs main,needles,...] [--repeats 2]
                                          [--cold 1] [--against TREE]
"""

import argparse
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
TREE = os.path.dirname(HERE)

#: the README's main job up to its first collision: ``examples/fig2_needle_cooling.py
#: --quick``'s scene and dynamics, built as the example builds them
MAIN = r"""
from ase_needles import EventDrivenDynamics, needle_gas
from ase_needles.analysis import temperatures
atoms = needle_gas(2000, 10000 / 24.0**3, k=6.0, temperature=1.0, rot_temperature=0.0,
                   seed=1)
temperatures(atoms)
dyn = EventDrivenDynamics(atoms, 0.01, restitution=0.8, trajectory=OUT + ".extxyz",
                          progress=False)
dyn.run_until(collisions=1)
"""
SCENE = r"""
from ase_needles import EventDrivenDynamics, needle_gas, sphere_gas
atoms = {build}
EventDrivenDynamics(atoms, 1.0, progress=False, {law}).run_until(collisions=300)
"""
JOBS = {
    "main": MAIN,
    "needles": SCENE.format(build="needle_gas(200, 0.72, seed=1)", law="restitution=0.8"),
    "needles-rough": SCENE.format(build="needle_gas(200, 0.72, seed=1)",
                                  law="restitution=0.8, tangential_restitution=0.3"),
    "spheres": SCENE.format(build="sphere_gas(200, 0.2, seed=1)", law="restitution=0.9"),
    "spinning-spheres": SCENE.format(
        build="sphere_gas(200, 0.2, seed=1, rot_temperature=1.0)",
        law="restitution=0.9, tangential_restitution=0.5"),
}
CHILD = r"""
import os, sys, time
wall, cpu = time.perf_counter(), time.process_time()
OUT = sys.argv[1]
exec(compile(sys.argv[2], "job", "exec"))
print(time.perf_counter() - wall, time.process_time() - cpu)
"""


def fresh_copy(tree, folder):
    """Copy ``tree``'s package (its sources only) into ``folder``; return the folder to
    put on ``PYTHONPATH``."""
    shutil.copytree(os.path.join(tree, "ase_needles"), os.path.join(folder, "ase_needles"),
                    ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    return folder


def run_child(path, cache, job):
    """``(wall, cpu, cpu_all)`` seconds of one child process running ``job``: its wall
    and CPU time to the first call of the engine, and the CPU time of the whole process
    and of the processes it waited for (a compilation in a second process, were there one)."""
    env = dict(os.environ, PYTHONPATH=path, NUMBA_CACHE_DIR=cache)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    out = subprocess.run([sys.executable, "-c", CHILD, os.path.join(cache, "out"), JOBS[job]],
                         env=env, check=True, capture_output=True, text=True,
                         cwd=path).stdout.split()
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu_all = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return float(out[-2]), float(out[-1]), cpu_all


def measure(trees, job, repeats, cold=1):
    """Cold and warm ``(wall, cpu, cpu_all)`` of ``job`` for every tree, interleaved:
    ``cold`` cold runs of each (each on a fresh copy, in turn, the order reversed every
    other round), then ``repeats`` warm runs of each on the last copy."""
    result = {t: {"cold": [], "warm": [], "load": []} for t in trees}
    with tempfile.TemporaryDirectory() as tmp:
        places = {}
        for r in range(cold):
            for tree in (trees if r % 2 == 0 else trees[::-1]):
                k = trees.index(tree)
                src = fresh_copy(tree, os.path.join(tmp, f"src{k}-{r}"))
                cache = os.path.join(tmp, f"cache{k}-{r}")
                os.makedirs(cache)
                places[tree] = (src, cache)
                result[tree]["load"].append(os.getloadavg()[0])
                result[tree]["cold"].append(run_child(src, cache, job))
        for _ in range(repeats):
            for tree in trees:
                result[tree]["warm"].append(run_child(*places[tree], job))
    return result


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jobs", default="main,needles,needles-rough,spheres,spinning-spheres")
    parser.add_argument("--repeats", type=int, default=2, help="warm runs per job and tree")
    parser.add_argument("--cold", type=int, default=1, help="cold runs per job and tree")
    parser.add_argument("--against", help="another source tree, timed interleaved")
    parser.add_argument("--tree", default=TREE, help="the tree to time (default: this one)")
    args = parser.parse_args(argv)
    trees = [os.path.abspath(args.tree)]
    if args.against:
        trees.insert(0, os.path.abspath(args.against))
    print(f"{'job':18s} {'tree':28s} {'cold wall':>9s} {'cold cpu':>9s} {'cpu all':>8s} "
          f"{'warm wall':>9s} {'warm cpu':>9s}  load")
    for job in args.jobs.split(","):
        res = measure(trees, job, args.repeats, args.cold)
        for tree in trees:
            cw, cc, ca = (statistics.median(x[k] for x in res[tree]["cold"]) for k in range(3))
            ww = statistics.median(w for w, _, _ in res[tree]["warm"])
            wc = statistics.median(c for _, c, _ in res[tree]["warm"])
            print(f"{job:18s} {tree[-28:]:28s} {cw:8.1f}s {cc:8.1f}s {ca:7.1f}s {ww:8.2f}s "
                  f"{wc:8.2f}s  {statistics.median(res[tree]['load']):.1f}", flush=True)
            if args.cold > 1:
                print(f"{'':18s} {'cold runs, wall/cpu:':28s} " + ", ".join(
                    f"{w:.1f}/{c:.1f}" for w, c, _ in res[tree]["cold"]), flush=True)
    print(f"cold: median of {args.cold} first runs of a fresh copy of the sources; warm: median of "
          f"{args.repeats} later runs; wall and CPU seconds of the child to its first "
          "call of the engine; cpu all: the child's whole CPU time with the processes it "
          "waited for; load: the load average before the cold "
          "run")


if __name__ == "__main__":
    main()

"""A/B: two versions of the package timed side by side on the benchmark scenes.

This machine's speed swings by 15% from minute to minute, and on a virtual machine the
two cores need not be alike either, so two versions are compared only at the same
moment and on the same core: one process per version, both pinned to one core, each
builds the same scene from the same seed and warms up (numba compilation from its own
cache, a few collisions per particle); then they take turns, A, B, A, B, ..., each
turn one call of the engine for a fixed number of collisions (about a twentieth of a
second). Each B turn is paired with the A turn before it, so slow drift of the machine
cancels in their ratio. Where a process's memory lands matters too (measured: the same
code 1.7x faster or slower at cell crossings depending on which of two engines in one
process was built first), so this is repeated in ``--rounds`` fresh pairs of processes;
the table gives the median of all ratios with its quartiles, the range of the rounds'
medians, and each version's median rate. ``python benchmarks/ab.py TREE TREE`` (the same
version twice) shows the noise floor.

A version is a source tree (a checkout of the repository: ``git worktree add ../base
<commit>``) put first on ``PYTHONPATH``; both trees need the package's dependencies in
this Python. A scene may be given as ``name:key=value,...`` to pass keyword arguments to
the dynamics of version B only (for instance ``needles:tangential_restitution=0`` against
the smooth scene of A: the cost of roughness), and as ``a_name>b_spec`` to run different
scenes in A and B (``spheres>spinning-spheres:tangential_restitution=0.5``).

Run:  python benchmarks/ab.py A_TREE B_TREE [--scenes needles,dense,spheres]
                              [--rounds 4] [--turns 100] [--cpu 1]
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import time

#: name: (builder, its arguments, restitution, warm-up collisions per particle, collisions
#: per turn); the scenes of ``bench_engine.py``
SCENES = {
    # the needles of peers.py's growth, 10^3 -> 10^5: with "needles-1e5", the ratio of
    # their B/A is what a change does to the growth of the cost per collision
    "needles-1e3": ("needle_gas", dict(n=1_000, density=0.72, seed=1), 0.8, 2, 2500),
    "needles": ("needle_gas", dict(n=10_000, density=0.72, seed=1), 0.8, 2, 2500),
    "needles-1e5": ("needle_gas", dict(n=100_000, density=0.72, seed=1), 0.8, 0.2, 2500),
    "dense": ("needle_gas", dict(n=20_000, side=12.0, seed=1), 0.9, 1, 1000),
    "spheres": ("sphere_gas", dict(n=32_000, packing_fraction=0.30, seed=1), 1.0, 2, 20_000),
    # the spheres of peers.py's growth, 10^4 -> 10^6
    "spheres-1e4": ("sphere_gas", dict(n=10_000, packing_fraction=0.30, seed=1), 1.0, 2,
                    20_000),
    "spheres-1e5": ("sphere_gas", dict(n=100_000, packing_fraction=0.30, seed=1), 1.0, 1,
                    20_000),
    "spheres-1e6": ("sphere_gas", dict(n=1_000_000, packing_fraction=0.30, seed=1), 1.0,
                    0.2, 20_000),
    "spinning-spheres": ("sphere_gas", dict(n=32_000, packing_fraction=0.30, seed=1,
                                             rot_temperature=1.0), 1.0, 2, 20_000),
    # the same scenes closed along z by elastic walls (docs/walls.md): against the
    # periodic ones, "needles>needles-walls", the cost of walls
    "needles-walls": ("needle_gas", dict(n=10_000, density=0.72, seed=1,
                                         pbc=(True, True, False)), 0.8, 2, 2500),
    "spheres-walls": ("sphere_gas", dict(n=32_000, packing_fraction=0.30, seed=1,
                                         pbc=(True, True, False)), 1.0, 2, 20_000),
}


def _parse(spec):
    name, _, extra = spec.partition(":")
    kwargs = {}
    for item in filter(None, extra.split(",")):
        key, _, value = item.partition("=")
        kwargs[key] = float(value)
    return name, kwargs


def worker(spec, cpu):
    """Run in the version's own process: warm up, say ``ready``, then for every ``go``
    line on standard input run one turn and answer with its collisions per second."""
    if cpu is not None and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {cpu})
    import ase_needles

    name, kwargs = _parse(spec)
    builder, args, e, warm, chunk = SCENES[name]
    args = dict(args)
    n = args.pop("n")
    atoms = getattr(ase_needles, builder)(n, **args)
    dyn = ase_needles.EventDrivenDynamics(atoms, 1.0, restitution=e, progress=False, **kwargs)
    dyn.run_until(collisions_per_particle=warm)
    # the engine itself: the dynamics' work between calls (sampling) is not compared
    engine = dyn.engine
    print("ready", flush=True)
    for line in sys.stdin:
        if line.strip() != "go":
            break
        c0 = engine.collisions
        start = time.perf_counter()
        engine.advance(collisions=c0 + chunk, max_events=10**9)
        rate = (engine.collisions - c0) / (time.perf_counter() - start)
        print(json.dumps(rate), flush=True)


def _start(tree, spec, cpu):
    env = dict(os.environ, PYTHONPATH=os.path.abspath(tree))
    cmd = [sys.executable, os.path.abspath(__file__), "--worker", spec]
    if cpu is not None:
        cmd += ["--cpu", str(cpu)]
    proc = subprocess.Popen(cmd, env=env, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            text=True, cwd=os.path.abspath(tree))
    return proc


def _turn(proc, message="go"):
    """One turn of a worker: send it ``message`` (a line) and read its answer (a JSON
    line)."""
    proc.stdin.write(f"{message}\n")
    proc.stdin.flush()
    line = proc.stdout.readline()
    if not line:
        raise RuntimeError("worker failed")
    return json.loads(line)


def compare(args, spec):
    """The turns of one scene: ``(A rates, B rates, B/A ratios)``."""
    a_name, _, b_spec = spec.rpartition(">")
    a_name = a_name or _parse(b_spec)[0]
    procs = [_start(args.a, a_name, args.cpu), _start(args.b, b_spec, args.cpu)]
    for p in procs:
        if p.stdout.readline().strip() != "ready":
            raise RuntimeError(f"worker failed before timing ({spec})")
    a_rates, b_rates = [], []
    for k in range(args.turns):
        # alternate which goes first, so neither always follows the other
        first, second = (0, 1) if k % 2 == 0 else (1, 0)
        r = {first: _turn(procs[first]), second: _turn(procs[second])}
        a_rates.append(r[0])
        b_rates.append(r[1])
    for p in procs:
        p.stdin.close()
        p.wait()
    return a_rates, b_rates, [b / a for a, b in zip(a_rates, b_rates, strict=True)]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("a", nargs="?")
    parser.add_argument("b", nargs="?")
    parser.add_argument("--scenes", default="needles,dense,spheres")
    parser.add_argument("--rounds", type=int, default=4)
    parser.add_argument("--turns", type=int, default=100)
    parser.add_argument("--cpu", type=int, default=None,
                        help="the core both versions run on (default: the last one)")
    parser.add_argument("--worker")
    args = parser.parse_args(argv)
    if args.worker:
        worker(args.worker, args.cpu)
        return
    if args.cpu is None and hasattr(os, "sched_getaffinity"):
        args.cpu = max(os.sched_getaffinity(0))
    from machine import cpu_model

    print(f"CPU: {cpu_model()}, core {args.cpu}; A = {args.a}, B = {args.b}; "
          f"{args.rounds} rounds of {args.turns} turns")
    print("| scene | A collisions/s (median) | B collisions/s (median) | "
          "B/A median (quartiles) | rounds' medians |")
    print("|---|---|---|---|---|")
    for spec in args.scenes.split(","):
        a_rates, b_rates, ratios, medians = [], [], [], []
        for _ in range(args.rounds):
            a, b, r = compare(args, spec)
            a_rates += a
            b_rates += b
            ratios += r
            medians.append(statistics.median(r))
        q1, q2, q3 = statistics.quantiles(ratios, n=4)
        print(f"| {spec} | {statistics.median(a_rates):,.0f} | "
              f"{statistics.median(b_rates):,.0f} | {q2:.3f} ({q1:.3f}-{q3:.3f}) | "
              f"{min(medians):.3f}-{max(medians):.3f} |", flush=True)


if __name__ == "__main__":
    main()

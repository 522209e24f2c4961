"""A/B of periodic re-sorting over a long run: the same scene relabelled and not.

Two processes (``ab.py``'s way: pinned to one core, taking turns, each B turn paired
with the A turn before it) run the same scene from the same seed for many collisions
per particle, A never relabelled after the engine's build (``resort_every=0``), B
relabelled every ``--every`` collisions per particle (``EventEngine.relabel_if_due``
after each turn, as the dynamics does at each sample; its cost is in B's turn). A turn
is one call of the engine for ``--chunk`` collisions; the dynamics' own work per sample
(writing ``atoms``) is the same in both and left out. The runs are the same trajectory
to round-off (``tests/test_resort.py``), so each pair of turns covers the same stretch
of the same run, at the same age of A's order.

Printed: per stretch of collisions per particle, the median B/A ratio of collisions per
second (B faster: above 1) with its quartiles; over the whole run, the ratio of total
times (A's time over B's: the speed-up of the run), the median of all ratios and its
quartiles; B's relabellings and their mean cost.

Run:  python benchmarks/bench_resort.py [--scene needles-1e5] [--every 4]
                                        [--collisions-per-particle 20] [--chunk 25000]
                                        [--rounds 1] [--cpu 1] [--tree B_TREE]
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import time

from ab import SCENES, _turn


def worker(scene, every, cpu, size=None):
    """Build, warm up, say ``ready``; for each ``go`` run a turn and answer with its
    collisions, seconds and the relabellings' seconds."""
    if cpu is not None and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {cpu})
    import ase_needles

    builder, args, e, warm, _ = SCENES[scene]
    args = dict(args)
    n = args.pop("n") if size is None else size
    args.pop("n", None)
    atoms = getattr(ase_needles, builder)(n, **args)
    dyn = ase_needles.EventDrivenDynamics(atoms, 1.0, restitution=e, progress=False,
                                          resort_every=every)
    dyn.run_until(collisions_per_particle=warm)
    engine = dyn.engine
    print("ready", flush=True)
    for line in sys.stdin:
        chunk = int(line)
        c0 = engine.collisions
        start = time.perf_counter()
        engine.advance(collisions=c0 + chunk, max_events=10**9)
        middle = time.perf_counter()
        relabelled = engine.relabel_if_due()
        end = time.perf_counter()
        print(json.dumps([engine.collisions - c0, end - start,
                          end - middle if relabelled else None,
                          2.0 * engine.collisions / n]), flush=True)


def _start(tree, scene, every, cpu, size):
    env = dict(os.environ, PYTHONPATH=os.path.abspath(tree))
    cmd = [sys.executable, os.path.abspath(__file__), "--worker", scene, "--every",
           str(every), "--n", str(size)]
    if cpu is not None:
        cmd += ["--cpu", str(cpu)]
    return subprocess.Popen(cmd, env=env, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            text=True, cwd=os.path.dirname(os.path.abspath(__file__)))


def one_round(args, n):
    """Turns until ``args.collisions_per_particle``: per turn ``(age, A, B)``, ``A`` and
    ``B`` the workers' answers."""
    procs = [_start(args.tree, args.scene, 0, args.cpu, n),
             _start(args.tree, args.scene, args.every, args.cpu, n)]
    for p in procs:
        if p.stdout.readline().strip() != "ready":
            raise RuntimeError("worker failed before timing")
    rows, k = [], 0
    while True:
        first, second = (0, 1) if k % 2 == 0 else (1, 0)
        r = {first: _turn(procs[first], args.chunk), second: _turn(procs[second], args.chunk)}
        rows.append((r[0][3], r[0], r[1]))
        k += 1
        if r[0][3] >= args.collisions_per_particle:
            break
    for p in procs:
        p.stdin.close()
        p.wait()
    return rows


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", default="needles-1e5")
    parser.add_argument("--every", type=float, default=4.0,
                        help="B's resort_every (collisions per particle)")
    parser.add_argument("--collisions-per-particle", type=float, default=20.0)
    parser.add_argument("--chunk", type=int, default=25_000, help="collisions per turn")
    parser.add_argument("--stretch", type=float, default=2.0,
                        help="collisions per particle per row of the table")
    parser.add_argument("--rounds", type=int, default=1)
    parser.add_argument("--n", type=int, default=None,
                        help="particles (default: the scene's, as in ab.py)")
    parser.add_argument("--cpu", type=int, default=None)
    parser.add_argument("--tree", default=os.path.dirname(os.path.dirname(
        os.path.abspath(__file__))), help="the source tree of both (default: this one)")
    parser.add_argument("--worker")
    args = parser.parse_args(argv)
    if args.worker:
        worker(args.worker, args.every, args.cpu, args.n)
        return
    if args.cpu is None and hasattr(os, "sched_getaffinity"):
        args.cpu = max(os.sched_getaffinity(0))
    from machine import cpu_model

    n = SCENES[args.scene][1]["n"] if args.n is None else args.n
    print(f"CPU: {cpu_model()}, core {args.cpu}, load {os.getloadavg()[0]:.1f}; "
          f"{args.scene} (N = {n:,}), A never relabelled, B every {args.every:g} collisions per "
          f"particle; turns of {args.chunk:,} collisions to "
          f"{args.collisions_per_particle:g} per particle, {args.rounds} round(s)")
    rows = []
    for _ in range(args.rounds):
        rows += one_round(args, n)
    print("| collisions per particle | B/A median (quartiles) | turns |")
    print("|---|---|---|")
    top = max(age for age, _, _ in rows)
    lo = 0.0
    while lo < top:
        ratios = [(b[0] / b[1]) / (a[0] / a[1]) for age, a, b in rows
                  if lo < age <= lo + args.stretch]
        if len(ratios) >= 2:
            q1, q2, q3 = statistics.quantiles(ratios, n=4)
            print(f"| {lo:g}-{lo + args.stretch:g} | {q2:.3f} ({q1:.3f}-{q3:.3f}) | "
                  f"{len(ratios)} |")
        lo += args.stretch
    ratios = [(b[0] / b[1]) / (a[0] / a[1]) for _, a, b in rows]
    q1, q2, q3 = statistics.quantiles(ratios, n=4)
    t_a, t_b = sum(a[1] for _, a, _ in rows), sum(b[1] for _, _, b in rows)
    costs = [b[2] for _, _, b in rows if b[2] is not None]
    print(f"whole run: A {t_a:.1f} s, B {t_b:.1f} s, A/B {t_a / t_b:.3f}; B/A per turn "
          f"{q2:.3f} ({q1:.3f}-{q3:.3f}), {len(ratios)} turns; B relabelled "
          f"{len(costs)} times, "
          + ", ".join(f"{1e3 * c:.0f}" for c in costs)
          + f" ms; load {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()

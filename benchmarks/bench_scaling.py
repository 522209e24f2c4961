"""Cost per collision of the event engine against the number of particles.

Needles at ``n L^3 = 0.72``, ``e = 0.8`` (``needle_gas(n, 0.72, seed=1)``) for
``N = 10**3, 10**4, 10**5``; elastic hard spheres at packing fraction 0.3
(``sphere_gas(n, 0.30, seed=1)``) for ``N = 10**3 ... 10**6``. Each scene runs in a
process of its own (so that its peak RSS is its own): it is built, warmed up for a couple
of collisions per particle (compilation, relaxation of the initial state), then timed
over ``--repeats`` windows of collisions. Printed per scene: collisions per second (median
of the windows, CPU time of the process's thread), the cost per collision relative to the
smallest ``N`` of its kind, events per collision, the bytes of the engine's arrays per
particle and the process's peak RSS, and the build times of the scene and the engine.

The performance target (issue 5) is a cost per collision flat within 30% over these
ranges. On a machine shared with other work, the CPU time of the thread is a steadier
clock than the wall clock; the spread of the windows is printed.

Run:  python benchmarks/bench_scaling.py [--repeats 3] [--quick] [--kind spheres]
"""

import argparse
import json
import resource
import statistics
import subprocess
import sys
import time

from machine import cpu_model, scaling_scene, window_rates

NEEDLES_N = (1_000, 10_000, 100_000)
SPHERES_N = (1_000, 10_000, 100_000, 1_000_000)
WARMUP_PER_PARTICLE = 2.0
#: collisions per timed window: about a second each on the reference machine
WINDOW = {"needles": 20_000, "spheres": 300_000}
QUICK_WINDOW = {"needles": 5_000, "spheres": 100_000}


def engine_bytes(engine):
    """Bytes held by the engine's particle and bookkeeping arrays (views of one buffer,
    such as the sphere records, counted once)."""
    seen, total = set(), 0
    for a in list(engine.particles) + list(engine.book):
        base = a
        while getattr(base, "base", None) is not None:
            base = base.base
        if id(base) not in seen:
            seen.add(id(base))
            total += base.nbytes
    return total


def peak_rss_bytes():
    """Peak resident set size of this process (``ru_maxrss`` is in KiB on Linux)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


def run_scene(kind, n, window, repeats):
    """Build, warm up and time one scene in this process; return a dict of results."""
    from ase_needles import EventDrivenDynamics

    t0 = time.perf_counter()
    atoms, e = scaling_scene(kind, n)
    t1 = time.perf_counter()
    dyn = EventDrivenDynamics(atoms, 1.0, restitution=e, progress=False)
    t2 = time.perf_counter()
    dyn.run_until(collisions_per_particle=WARMUP_PER_PARTICLE)
    before = dyn.statistics()
    rates = window_rates(dyn, window, repeats, time.thread_time)
    after = dyn.statistics()
    coll = max(after["collisions"] - before["collisions"], 1)
    per = {k: (after[k] - before[k]) / coll for k in ("events", "crossings", "invalidated")}
    return {"kind": kind, "n": n, "rate": statistics.median(rates), "min": min(rates),
            "max": max(rates), "per": per, "bytes_per_particle": engine_bytes(dyn.engine) / n,
            "rss_per_particle": peak_rss_bytes() / n, "rss": peak_rss_bytes(),
            "scene_s": t1 - t0, "engine_s": t2 - t1}


def run_in_subprocess(kind, n, window, repeats):
    out = subprocess.run(
        [sys.executable, __file__, "--scene", kind, str(n), "--window", str(window),
         "--repeats", str(repeats)], check=True, capture_output=True, text=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def report(r, base):
    """Print one scene's row, its cost relative to the rate ``base`` of the smallest
    ``N`` of its kind."""
    per = r["per"]
    print(f"{r['kind']:>8} N={r['n']:>9,}: {r['rate']:>10,.0f} coll/s "
          f"(min {r['min']:,.0f}, max {r['max']:,.0f}); cost x{base / r['rate']:.2f}; "
          f"events/coll {per['events']:.2f} (crossings {per['crossings']:.2f}, "
          f"invalidated {per['invalidated']:.2f}); engine {r['bytes_per_particle']:.0f} "
          f"B/particle, peak RSS {r['rss'] / 2**20:,.0f} MiB "
          f"({r['rss_per_particle']:,.0f} B/particle); build: scene {r['scene_s']:.1f} s, "
          f"engine {r['engine_s']:.1f} s", flush=True)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3, help="timed windows per scene")
    parser.add_argument("--quick", action="store_true",
                        help="shorter windows; needles to 10**4, spheres to 10**5")
    parser.add_argument("--kind", choices=("needles", "spheres", "both"), default="both")
    parser.add_argument("--window", type=int, default=None,
                        help="collisions per timed window (default: per kind)")
    parser.add_argument("--scene", nargs=2, metavar=("KIND", "N"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.scene:
        kind, n = args.scene[0], int(args.scene[1])
        print(json.dumps(run_scene(kind, n, args.window, args.repeats)))
        return
    print(f"CPU: {cpu_model()}")
    kinds = ("needles", "spheres") if args.kind == "both" else (args.kind,)
    for kind in kinds:
        sizes = NEEDLES_N if kind == "needles" else SPHERES_N
        if args.quick:
            sizes = sizes[:-1]
        window = args.window or (QUICK_WINDOW if args.quick else WINDOW)[kind]
        base = None
        for n in sizes:
            row = run_in_subprocess(kind, n, window, args.repeats)
            base = base or row["rate"]
            report(row, base)


if __name__ == "__main__":
    main()

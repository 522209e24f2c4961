"""Collisions per second of the event engine on the reference scenes.

Needles: ``N = 10**4`` at ``n L^3 = 0.72``, ``e = 0.8``, ``k = 6`` (the paper's Fig. 2
density; DynamO does about 2,500 collisions/s here). Spheres: ``N = 32000`` elastic at
packing fraction 0.3 (Smallenburg's EDMD: about 450,000/s). Each scene is first run for a
few collisions per particle (compilation, relaxation of the initial state), then timed
over ``--repeats`` windows; the median is reported with the CPU model.

Run:  python benchmarks/bench_engine.py [--repeats 5] [--collisions 200000]
"""

import argparse
import platform
import statistics
import time

from ase_needles import EventDrivenDynamics, needle_gas, sphere_gas


def cpu_model():
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def measure(atoms, restitution, warmup_per_particle, window, repeats):
    dyn = EventDrivenDynamics(atoms, 1.0, restitution=restitution, progress=False)
    dyn.run_until(collisions_per_particle=warmup_per_particle)
    rates = []
    for _ in range(repeats):
        c0 = dyn.collisions
        t0 = time.perf_counter()
        dyn.run_until(collisions=c0 + window)
        rates.append(window / (time.perf_counter() - t0))
    stats = dyn.statistics()
    per = {k: stats[k] / max(stats["collisions"], 1) for k in ("events", "crossings",
                                                               "invalidated", "tc_elastic")}
    return statistics.median(rates), min(rates), max(rates), per


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--collisions", type=int, default=200_000,
                        help="collisions per timed window")
    args = parser.parse_args(argv)
    print(f"CPU: {cpu_model()}")
    scenes = [
        ("needles N=10000 nL^3=0.72 e=0.8", needle_gas(10_000, 0.72, seed=1), 0.8, 2),
        ("spheres N=32000 phi=0.30 e=1", sphere_gas(32_000, 0.30, seed=1), 1.0, 2),
    ]
    peers = {"needles": ("DynamO", 2500.0), "spheres": ("Smallenburg EDMD", 450_000.0)}
    for name, atoms, e, warm in scenes:
        med, lo, hi, per = measure(atoms, e, warm, args.collisions, args.repeats)
        peer, peer_rate = peers[name.split()[0]]
        print(f"{name}: {med:,.0f} collisions/s (median of {args.repeats}; "
              f"min {lo:,.0f}, max {hi:,.0f}); {med / peer_rate:.2f} x {peer}")
        print("    per collision: " + ", ".join(f"{k} {v:.2f}" for k, v in per.items()))


if __name__ == "__main__":
    main()

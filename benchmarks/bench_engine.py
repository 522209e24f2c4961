"""Collisions per second of the event engine on the reference scenes.

Needles: ``N = 10**4`` at ``n L^3 = 0.72``, ``e = 0.8``, ``k = 6`` (the paper's Fig. 2
density; DynamO does about 2,500 collisions/s here). Dense needles: the paper's dense
scene (``N = 20000`` in a box of ``12 L``, ``n L^3 = 11.6``, ``e = 0.9``, as
``examples/dense_shear_bands.py`` builds it), whose rate is to stay within a factor 3 of
the moderate scene's (issue 5): its ratio to that scene is printed. Spheres: ``N = 32000``
elastic at packing fraction 0.3 (Smallenburg's EDMD: about 450,000/s). Each scene is first
run for a few collisions per particle (compilation, relaxation of the initial state; one
per needle for the dense scene, to keep the script to a few minutes), then timed over
``--repeats`` windows (a quarter of ``--collisions`` for the dense scene); the median is
reported with the CPU model.

Run:  python benchmarks/bench_engine.py [--repeats 5] [--collisions 200000]
"""

import argparse
import statistics
import time

from machine import cpu_model, window_rates

from ase_needles import EventDrivenDynamics, needle_gas, sphere_gas


def measure(atoms, restitution, warmup_per_particle, window, repeats):
    dyn = EventDrivenDynamics(atoms, 1.0, restitution=restitution, progress=False)
    dyn.run_until(collisions_per_particle=warmup_per_particle)
    rates = window_rates(dyn, window, repeats, time.perf_counter)
    stats = dyn.statistics()
    per = {k: stats[k] / max(stats["collisions"], 1)
           for k in ("events", "crossings", "invalidated", "horizons", "tc_elastic")}
    return statistics.median(rates), min(rates), max(rates), per


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--collisions", type=int, default=200_000,
                        help="collisions per timed window")
    args = parser.parse_args(argv)
    print(f"CPU: {cpu_model()}")
    scenes = [
        ("needles N=10000 nL^3=0.72 e=0.8", needle_gas(10_000, 0.72, seed=1), 0.8, 2, 1),
        ("dense needles N=20000 nL^3=11.6 e=0.9",
         needle_gas(20_000, side=12.0, k=6.0, temperature=1.0, seed=1), 0.9, 1, 4),
        ("spheres N=32000 phi=0.30 e=1", sphere_gas(32_000, 0.30, seed=1), 1.0, 2, 1),
    ]
    peers = {"needles": ("DynamO", 2500.0), "spheres": ("Smallenburg EDMD", 450_000.0)}
    moderate = None
    for name, atoms, e, warm, fewer in scenes:
        med, lo, hi, per = measure(atoms, e, warm, args.collisions // fewer, args.repeats)
        if name.startswith("dense"):
            versus = f"{moderate / med:.2f} x slower than the moderate needle scene (goal: 3)"
        else:
            peer, peer_rate = peers[name.split()[0]]
            versus = f"{med / peer_rate:.2f} x {peer}"
        if name.startswith("needles"):
            moderate = med
        print(f"{name}: {med:,.0f} collisions/s (median of {args.repeats}; "
              f"min {lo:,.0f}, max {hi:,.0f}); {versus}")
        print("    per collision: " + ", ".join(f"{k} {v:.2f}" for k, v in per.items()))


if __name__ == "__main__":
    main()

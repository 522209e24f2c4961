"""Time to build scenes: ``sphere_gas(n, phi)`` and ``needle_gas(n)`` up to ``n = 10**6``.

Each builder is called once on a small scene first (numba compilation, or loading the
compiled code from the cache), then timed ``--repeats`` times in this process, each
with its own seed; the minimum and the spread (max - min) are printed, since other
processes on the machine add to any one run. The issue's target: ``sphere_gas(10**6,
0.3)`` under 10 s. ``--lattice`` also times, in the same conditions, the placement
``sphere_gas`` used before (a face-centred lattice melted by 200 Monte Carlo sweeps,
still the fallback: ``sphere_packing._place_on_lattice``), for a ratio that the
machine's load affects less than either time.

Run:  python benchmarks/bench_build.py [--repeats 3] [--n 1000000] [--phi 0.3 0.45]
      [--lattice]
"""

import argparse
import math
import os
import time

import numpy as np
from machine import cpu_model

from ase_needles import needle_gas, sphere_gas
from ase_needles.models import sphere_packing


def timed(build, repeats):
    """Wall times of ``repeats`` calls of ``build(seed)``."""
    times = []
    for seed in range(repeats):
        start = time.perf_counter()
        build(seed + 1)
        times.append(time.perf_counter() - start)
    return times


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--n", type=int, default=10**6)
    parser.add_argument("--phi", type=float, nargs="+", default=[0.3, 0.45])
    parser.add_argument("--lattice", action="store_true",
                        help="also time the lattice placement used before")
    args = parser.parse_args()
    print(f"# {cpu_model()}, {os.cpu_count()} cores, load average "
          f"{os.getloadavg()[0]:.1f} at the start")
    sphere_gas(500, 0.3, seed=0)
    needle_gas(500, 0.72, seed=0)
    print("| scene | Monte Carlo sweeps | min | spread | all (s) |")
    print("|---|---|---|---|---|")
    rows = [(f"sphere_gas({args.n}, {phi})", sphere_packing.equilibration_sweeps(phi),
             lambda seed, phi=phi: sphere_gas(args.n, phi, seed=seed)) for phi in args.phi]
    if args.lattice:
        for phi in args.phi:
            side = (args.n * math.pi / (6.0 * phi)) ** (1.0 / 3.0)
            rows.append((f"lattice placement ({args.n}, {phi}), as before", 200,
                         lambda seed, side=side: sphere_packing._place_on_lattice(
                             args.n, side, 1.0, np.random.default_rng(seed))))
    rows.append((f"needle_gas({args.n}, 0.72)", "-",
                 lambda seed: needle_gas(args.n, 0.72, seed=seed)))
    for name, sweeps, build in rows:
        t = timed(build, args.repeats)
        print(f"| {name} | {sweeps} | {min(t):.2f} | {max(t) - min(t):.2f} | "
              f"{', '.join(f'{x:.2f}' for x in t)} |", flush=True)


if __name__ == "__main__":
    main()

"""First-call compile time of the engine, with a cold and with a warm numba cache.

Each measurement runs in a fresh Python process (so nothing is compiled in memory) and
times, from before ``import ase_needles``: building a small needle gas and a small sphere
gas, the first ``EventDrivenDynamics`` on each and a few collisions. The cold run points
``NUMBA_CACHE_DIR`` at an empty directory, so numba compiles everything and writes its
cache; the warm runs then load that cache, which is what a user sees from the second run
on. The same code with everything compiled takes well under 0.1 s, so the times printed are
compilation (cold) or cache loading (warm).

Run:  python benchmarks/bench_compile.py [--repeats 3]
"""

import argparse
import os
import statistics
import subprocess
import sys
import tempfile

CHILD = r"""
import time
start = time.perf_counter()
from ase_needles import EventDrivenDynamics, needle_gas, sphere_gas
imported = time.perf_counter()
for atoms, e in ((needle_gas(200, 0.72, seed=1), 0.8), (sphere_gas(200, 0.2, seed=1), 1.0)):
    EventDrivenDynamics(atoms, 1.0, restitution=e, progress=False).run_until(collisions=500)
done = time.perf_counter()
print(imported - start, done - start)
"""


def run_child(cache_dir):
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
    out = subprocess.run([sys.executable, "-c", CHILD], env=env, check=True,
                         capture_output=True, text=True).stdout.split()
    return float(out[0]), float(out[1])


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as cache:
        imp, cold = run_child(cache)
        print(f"cold cache: {cold:.1f} s to the first collisions (import {imp:.1f} s)")
        warm = [run_child(cache) for _ in range(args.repeats)]
        med = statistics.median(t for _, t in warm)
        imp = statistics.median(i for i, _ in warm)
        print(f"warm cache: {med:.2f} s to the first collisions (import {imp:.2f} s; "
              f"median of {args.repeats}; target < 5 s)")


if __name__ == "__main__":
    main()

"""Collisions per second of the DSMC (``ase_needles.boltzmann``) against the event-driven
engine on the same state.

Scenes: needles ``N = 10**4`` at ``n L^3 = 0.72``, ``e = 0.8``, ``k = 6`` (the reference
scene of ``bench_engine.py``); smooth spheres ``N = 32000`` at packing fraction 0.30,
``e = 0.8``; rough spheres, the same at ``beta = 0.4`` with spin. Both methods start from
the same ``Atoms`` (each its own copy), are warmed up for ``--warmup`` collisions per
particle (compilation, the transient), and then take turns, ED, DSMC, ED, DSMC, ...:
each turn a window of a fixed number of collisions, timed; each DSMC turn is paired with
the ED turn before it, so the machine's drift cancels in the ratio. Printed: each
method's median rate, and the median and quartiles of the paired ratios DSMC/ED.

Both count collisions the same way (one per colliding pair). The DSMC's rate falls as
its candidates' acceptance (printed) does; the engine's with the density of events.

Run:  python benchmarks/bench_boltzmann.py [--turns 10] [--window 100000] [--warmup 2]
"""

import argparse
import statistics
import time

import numpy as np
from machine import cpu_model

from ase_needles import EventDrivenDynamics, needle_gas, sphere_gas
from ase_needles.boltzmann import DSMC


def dsmc_window(gas, window):
    target = gas.collisions + window
    start = time.perf_counter()
    while gas.collisions < target:
        # slices of candidates, a few times the window's expected number
        gas.advance(np.inf, max_candidates=max(1000, (target - gas.collisions) * 4))
    return (gas.collisions - target + window) / (time.perf_counter() - start)


def ed_window(dyn, window):
    c0 = dyn.collisions
    start = time.perf_counter()
    dyn.run_until(collisions=c0 + window)
    return (dyn.collisions - c0) / (time.perf_counter() - start)


def measure(name, atoms, law, turns, window, warmup):
    dyn = EventDrivenDynamics(atoms.copy(), 1.0, progress=False, **law)
    gas = DSMC(atoms.copy(), seed=1, **law)
    n = len(atoms)
    dyn.run_until(collisions_per_particle=warmup)
    while gas.collisions_per_particle < warmup:
        gas.advance(np.inf, max_candidates=20 * n)
    ed, ds, ratios = [], [], []
    for _ in range(turns):
        a = ed_window(dyn, window)
        b = dsmc_window(gas, window)
        ed.append(a)
        ds.append(b)
        ratios.append(b / a)
    q = statistics.quantiles(ratios, n=4)
    accept = gas.tally[0] / max(gas.tally[1], 1.0)
    print(f"{name}: event-driven {statistics.median(ed):,.0f} collisions/s, DSMC "
          f"{statistics.median(ds):,.0f} collisions/s (acceptance {accept:.3f}); "
          f"DSMC/ED {statistics.median(ratios):.2f} (quartiles {q[0]:.2f}-{q[2]:.2f}, "
          f"{turns} paired turns of {window} collisions)", flush=True)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--turns", type=int, default=10)
    parser.add_argument("--window", type=int, default=100_000)
    parser.add_argument("--warmup", type=float, default=2.0)
    args = parser.parse_args(argv)
    print(f"CPU: {cpu_model()}")
    scenes = [
        ("needles N=10000 nL^3=0.72 e=0.8 k=6", needle_gas(10_000, 0.72, seed=1),
         dict(restitution=0.8)),
        ("spheres N=32000 phi=0.30 e=0.8", sphere_gas(32_000, 0.30, seed=1),
         dict(restitution=0.8)),
        ("rough spheres N=32000 phi=0.30 e=0.8 beta=0.4",
         sphere_gas(32_000, 0.30, rot_temperature=1.0, seed=1),
         dict(restitution=0.8, tangential_restitution=0.4)),
    ]
    for name, atoms, law in scenes:
        measure(name, atoms, law, args.turns, args.window, args.warmup)


if __name__ == "__main__":
    main()

"""Cost of a re-sync: rebuilding the engine after a callback changed ``atoms``.

A callback that changes the state (``EventDrivenDynamics.call_observers``) makes the
dynamics validate ``atoms`` and rebuild its engine (``resync``): one full prediction per
particle and the event tree. This times ``resync`` against the time the engine needs for
one collision per particle on the same scene, and the comparison that finds no change
(paid after every callback that is not the dynamics' own writer or logger).

Run:  python benchmarks/bench_resync.py [--repeat 5]
"""

import argparse
import statistics
import time

from ase_needles import EventDrivenDynamics, needle_gas, sphere_gas

SCENES = {
    "needles 10^4, n L^3 = 0.72": lambda: needle_gas(10_000, density=0.72, seed=1),
    "spheres 10^4, phi = 0.3": lambda: sphere_gas(10_000, 0.3, seed=1),
}


def median_time(f, repeat):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    for name, make in SCENES.items():
        atoms = make()
        dyn = EventDrivenDynamics(atoms, 1.0, restitution=0.9, progress=False)
        dyn.run_until(collisions_per_particle=0.5)  # compiled, in motion
        resync = median_time(dyn.resync, args.repeat)
        compare = median_time(dyn._changed, args.repeat)
        per = []
        for _ in range(args.repeat):
            c0 = dyn.collisions_per_particle
            t0 = time.perf_counter()
            dyn.run_until(collisions_per_particle=c0 + 1.0)
            per.append(time.perf_counter() - t0)
        run = statistics.median(per)
        print(f"{name}: resync {resync * 1e3:.0f} ms, no-change check "
              f"{compare * 1e3:.2f} ms, one collision per particle {run * 1e3:.0f} ms "
              f"(resync = {resync / run:.2f} of it)")


if __name__ == "__main__":
    main()

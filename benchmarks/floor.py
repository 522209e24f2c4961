"""The floor: the least a collision can cost on this machine, per scene, and our distance to it.

Two bounds, each from measurements of this run:

- **Memory.** Events come at random places in a gas and each must wait for the one
  before it (the next event is known only once the current one is done), so each event
  waits at least once for a load from wherever the working set lives. The bound is the
  events per collision (the engine's counters: collisions, cell crossings, invalidated
  and horizon re-predictions) times the latency of one dependent load in a working set
  of the engine's size (``bench_memory.load_latency``, a pointer chase, interpolated
  log-log in the size; the engine's bytes as ``bench_scaling.engine_bytes`` counts
  them). A design on cell lists waits more than once per event (particle, then its
  cells' heads, then the neighbours), so this is a bound, not a target.
- **Arithmetic.** The same events with everything in cache: the cost per collision of
  the same scene at a size that fits in the caches (1,000 particles, the same density),
  measured here. It is the floor of this engine's arithmetic, not of the physics.

A collision cannot cost less than the larger of the two (``bound``); if the waiting and
the arithmetic did not overlap at all it would cost their sum less the reference's own
waiting (``serial``: ``arithmetic + events x (latency(W) - latency(W_ref))``). The distance
is the measured cost over each. Costs are CPU time of the thread (``time.thread_time``),
median of ``--repeats`` windows after a warm-up, as in ``bench_scaling.py``.

Its output is the table of ``docs/performance.md``, "The floor".

Run:  python benchmarks/floor.py [--repeats 3] [--markdown FILE]
"""

import argparse
import datetime
import math
import os
import statistics
import time

import numpy as np
from bench_memory import CHASE_MIB, load_latency
from bench_scaling import engine_bytes
from machine import cpu_model

from ase_needles import EventDrivenDynamics, needle_gas, sphere_gas

DENSE = 20_000 / 12.0**3
#: name: (builder, kwargs, restitution, warm-up per particle, window collisions,
#: reference scene); the references are their own references
SCENES = {
    "needles 10^3": (needle_gas, dict(n=1_000, density=0.72), 0.8, 1.0, 20_000, None),
    "needles 10^4": (needle_gas, dict(n=10_000, density=0.72), 0.8, 0.5, 20_000,
                     "needles 10^3"),
    "needles 10^5": (needle_gas, dict(n=100_000, density=0.72), 0.8, 0.1, 20_000,
                     "needles 10^3"),
    "dense 10^3": (needle_gas, dict(n=1_000, density=DENSE), 0.9, 0.5, 4_000, None),
    "dense 2x10^4": (needle_gas, dict(n=20_000, side=12.0), 0.9, 0.1, 4_000, "dense 10^3"),
    "spheres 10^3": (sphere_gas, dict(n=1_000, packing_fraction=0.30), 1.0, 2.0, 300_000,
                     None),
    "spheres 10^4": (sphere_gas, dict(n=10_000, packing_fraction=0.30), 1.0, 1.0, 300_000,
                     "spheres 10^3"),
    "spheres 3.2x10^4": (sphere_gas, dict(n=32_000, packing_fraction=0.30), 1.0, 0.5,
                         300_000, "spheres 10^3"),
    "spheres 10^5": (sphere_gas, dict(n=100_000, packing_fraction=0.30), 1.0, 0.5, 300_000,
                     "spheres 10^3"),
    "spheres 10^6": (sphere_gas, dict(n=1_000_000, packing_fraction=0.30), 1.0, 0.2,
                     600_000, "spheres 10^3"),
}


def measure(builder, kwargs, restitution, warm, window, repeats):
    """Cost per collision (ns of thread CPU time, median of ``repeats`` windows), events
    per collision in those windows and the engine's bytes."""
    kwargs = dict(kwargs)
    n = kwargs.pop("n")
    atoms = builder(n, seed=1, **kwargs)
    dyn = EventDrivenDynamics(atoms, 1.0, restitution=restitution, progress=False)
    dyn.run_until(collisions_per_particle=warm)
    engine = dyn.engine
    k0 = engine.counters()
    costs = []
    for _ in range(repeats):
        c0 = engine.collisions
        start = time.thread_time()
        while engine.collisions < c0 + window:
            engine.advance(collisions=c0 + window, max_events=10**9)
        costs.append((time.thread_time() - start) / (engine.collisions - c0) * 1e9)
    k1 = engine.counters()
    done = k1["collisions"] - k0["collisions"]
    per = {k: (k1[k] - k0[k]) / done for k in ("events", "crossings", "invalidated",
                                                "horizons")}
    return statistics.median(costs), min(costs), max(costs), per, engine_bytes(engine)


def latency_at(mib, table):
    """ns per dependent load at a working set of ``mib``, log-log between measured sizes."""
    sizes = np.array(sorted(table))
    lat = np.array([table[s] for s in sizes])
    x = np.clip(math.log(mib), math.log(sizes[0]), math.log(sizes[-1]))
    return float(np.exp(np.interp(x, np.log(sizes), np.log(lat))))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--scenes", help=f"comma-separated, of: {', '.join(SCENES)}")
    parser.add_argument("--markdown")
    args = parser.parse_args(argv)
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {max(os.sched_getaffinity(0))})
    started = time.perf_counter()
    when = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    load0 = os.getloadavg()[0]
    chase = {}
    for mib in CHASE_MIB:
        chase[mib] = min(load_latency(mib) for _ in range(3))
        print(f"dependent load at {mib:g} MiB: {chase[mib]:.1f} ns", flush=True)
    names = args.scenes.split(",") if args.scenes else list(SCENES)
    for name in names:   # the references first
        ref = SCENES[name][5]
        if ref and ref not in names:
            names.insert(0, ref)
    names = sorted(set(names), key=list(SCENES).index)
    measured = {}
    for name in names:
        builder, kwargs, e, warm, window, _ = SCENES[name]
        measured[name] = measure(builder, kwargs, e, warm, window, args.repeats)
        cost, lo, hi, per, nbytes = measured[name]
        print(f"{name}: {cost:,.0f} ns per collision ({lo:,.0f}-{hi:,.0f}), "
              f"{per['events']:.2f} events per collision, {nbytes / 2**20:.1f} MiB",
              flush=True)
    rows = []
    for name in names:
        cost, lo, hi, per, nbytes = measured[name]
        ref = SCENES[name][5] or name
        arith = measured[ref][0]
        ref_wait = measured[ref][3]["events"] * latency_at(measured[ref][4] / 2**20, chase)
        lat = latency_at(nbytes / 2**20, chase)
        memory = per["events"] * lat
        bound = max(arith, memory)
        serial = arith + max(memory - ref_wait, 0.0)
        rows.append(f"| {name} | {nbytes / 2**20:,.1f} | {lat:.0f} | {per['events']:.2f} | "
                    f"{memory:,.0f} | {arith:,.0f} | {bound:,.0f} | {serial:,.0f} | "
                    f"{cost:,.0f} ({lo:,.0f}-{hi:,.0f}) | x{cost / bound:.2f} | "
                    f"x{cost / serial:.2f} |")
    lines = [
        f"Measured {when}, CPU {cpu_model()}, one core, load average {load0:.2f} at the "
        f"start and {os.getloadavg()[0]:.2f} at the end, {time.perf_counter() - started:.0f} "
        "s in all: `python benchmarks/floor.py`.",
        "",
        "| working set | " + " | ".join(f"{m:g} MiB" for m in CHASE_MIB) + " |",
        "|---|" + "---|" * len(CHASE_MIB),
        "| ns per dependent load | " + " | ".join(f"{chase[m]:.1f}" for m in CHASE_MIB) + " |",
        "",
        "| scene | engine MiB | ns per load there | events per collision | memory bound, ns | "
        "arithmetic (in cache), ns | bound: the larger | serial model | measured, ns "
        "(range) | distance to the bound | to the serial model |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
        *rows,
    ]
    text = "\n".join(lines)
    print()
    print(text)
    if args.markdown:
        with open(args.markdown, "w") as f:
            f.write(text + "\n")


if __name__ == "__main__":
    main()

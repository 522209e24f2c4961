"""The speed-accuracy trade of each knob of the needle engine, measured on fixed scenes.

For every setting of a knob (one knob varied at a time, the others at their defaults):

- **speed**: collisions per second on an elastic needle gas (``N = 2000``,
  ``n L^3 = 0.72``, ``k = 6``, seed 1), 200,000 collisions after a warm-up, timed in five
  rounds interleaved across the settings of the knob (median round); and the same on a
  dense gas (``N = 4000`` at the paper's ``n L^3 = 11.6``, 50,000 collisions), where the
  search horizon and the first stage of the search matter most;
- **energy drift per collision** in that elastic run, ``|E - E0| / E0`` over the
  collisions (round-off is about 1e-17 per collision);
- **collision frequency** of that run against the exact ideal-gas value
  ``theory.collision_frequency`` (thin needles have no excluded volume, so it holds at every
  density): the relative deviation, and its statistical error from the count;
- **missed and spurious collisions** against the independent checker of the test suite
  (``ase_needles/testing/eventlog.py``, plain NumPy, none of the package's kernels): a smaller gas
  (``N = 400``) is recorded collision by collision, elastic and at ``e = 0.8``, every pair
  is checked over every free flight for rods passing through each other (missed), and
  every collision for lines that do not meet inside both rods (spurious);
- for the TC model, which trades the dynamics itself for robustness against inelastic
  collapse: a cooling gas (``N = 2000``, ``e = 0.8``, seeds 1-4, to ``t = 400``, where
  the theory's ``E/E0`` is 5e-3): collisions, the fraction made elastic by the model, speed,
  and the energy against ``theory.cooling_curve``, next to the same runs without the model.

Writes the tables into ``docs/performance.md`` (between the ``trade`` markers) and the
plot ``docs/performance_trade.png``; ``--no-write`` only prints them.

Run:  python benchmarks/trade.py [--quick] [--no-write]
"""

import argparse
import math
import os
import time

import numpy as np
from machine import cpu_model

from ase_needles import EventDrivenDynamics, needle_gas, theory
from ase_needles import dynamics as dyn_module
from ase_needles.analysis import temperatures
from ase_needles.models import needle_kernels as nk
from ase_needles.testing import eventlog as el  # the test suite's independent checker

DENSITY = 0.72
DOCS = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "docs")
BEGIN, END = "<!-- trade:begin -->", "<!-- trade:end -->"

#: knob -> (settings, default); one varied at a time
KNOBS = {
    "graze": ([1e-12, 1e-9, 1e-6, 1e-4, 1e-2, 1e-1], dyn_module.DEFAULT_GRAZE),
    "ca_steps": ([0, 4, 16, 64], nk.CA_STEPS),
    "ca_switch": ([0.01, 0.05, 0.2, 0.5], nk.CA_SWITCH),
    "search_horizon": ([0.5, 1.0, 2.0, 5.0, math.inf], dyn_module.HORIZON_MEAN_FREE_TIMES),
}
#: the speed scenes: (N, n L^3) of the elastic gas
MODERATE, DENSE = (2000, DENSITY), (4000, 11.6)
#: TC settings: None (off, the default), fixed t_c in initial mean free times, or
#: ("adaptive", fraction of the current mean free time)
COOLING_SEEDS = (1, 2, 3, 4)
TC_SETTINGS = [None, 1e-4, 1e-3, 1e-2, ("adaptive", 1e-4), ("adaptive", 1e-3),
               ("adaptive", 1e-2)]


def configure(dyn, knob, value):
    """Set one knob on a built dynamics object."""
    settings = dyn.engine.settings
    if knob == "graze":
        dyn.graze = float(value)
        settings["graze"] = float(value)
    elif knob == "ca_steps":
        settings["ca_steps"] = int(value)
    elif knob == "ca_switch":
        settings["ca_switch"] = float(value)
    elif knob == "search_horizon":
        dyn.search_horizon = float(value)  # the engine takes it at the next advance
    else:
        raise ValueError(f"unknown knob {knob!r}")


def elastic_runs(knob, settings, collisions, warmup, rounds, scene=MODERATE):
    """Speed, energy drift per collision and collision frequency against the theory, for
    every setting of one knob on the same elastic gas.

    The settings are timed in interleaved rounds (each round runs every setting for
    ``collisions / rounds`` collisions) and the median round is kept, so that a change
    of the machine's load during the measurement falls on all settings alike.
    """
    runs = []
    n, density = scene
    for v in settings:
        atoms = needle_gas(n, density, seed=1)
        dyn = EventDrivenDynamics(atoms, 1.0, restitution=1.0, progress=False)
        configure(dyn, knob, v)
        dyn.run_until(collisions=warmup)
        runs.append(dict(dyn=dyn, atoms=atoms, e0=dyn._energy_of_engine(),
                         c0=dyn.collisions, t0=dyn.get_time(), rates=[]))
    window = collisions // rounds
    for _ in range(rounds):
        for run in runs:
            dyn = run["dyn"]
            start = time.perf_counter()
            dyn.run_until(collisions=dyn.collisions + window)
            run["rates"].append(window / (time.perf_counter() - start))
    out = []
    for run in runs:
        dyn, done = run["dyn"], run["dyn"].collisions - run["c0"]
        t_tr, t_rot = temperatures(run["atoms"])
        expected = theory.collision_frequency(t_tr, t_rot, density=density) * n / 2.0
        measured = done / (dyn.get_time() - run["t0"])
        out.append(dict(rate=float(np.median(run["rates"])),
                        drift=abs(dyn._energy_of_engine() - run["e0"]) / run["e0"] / done,
                        freq=measured / expected - 1.0, freq_err=1.0 / math.sqrt(done)))
    return out


def checked_run(knob, value, restitution, collisions, collision_time=0.0, seed=2):
    """Missed (rods passing through each other) and spurious collisions per 10^4,
    against the independent checker."""
    atoms = needle_gas(400, DENSITY, seed=seed)
    dyn = EventDrivenDynamics(atoms, 1.0, restitution=restitution, progress=False,
                              collision_time=collision_time)
    if knob is not None:
        configure(dyn, knob, value)
    dyn.run_until(collisions_per_particle=2)
    log = el.record(dyn.engine, collisions, stop_on_stall=True)
    result = el.pass_throughs(log)
    g, s = el.contacts(log)
    spurious = int(np.sum((g > 1e-9) | (s > 1.0 + 1e-9)))
    n = max(len(log.times), 1)
    return dict(missed=1e4 * (len(result["crossed"]) + len(result["unbounced"])) / n,
                spurious=1e4 * spurious / n, checked=len(log.times))


def cooling_run(setting, seed, t_end):
    """One cooling run with a TC setting: collisions, TC-elastic fraction, speed and
    energy against ``cooling_curve`` at ``t_end``."""
    atoms = needle_gas(2000, DENSITY, seed=seed)
    tau0 = dyn_module.mean_free_time(atoms)
    if setting is None:
        tc = 0.0
    elif isinstance(setting, tuple):
        dyn_module.COLLISION_TIME_FRACTION = setting[1]
        tc = "adaptive"
    else:
        tc = setting * tau0
    dyn = EventDrivenDynamics(atoms, 1.0, restitution=0.8, collision_time=tc,
                              progress=False)
    start = time.perf_counter()
    dyn.run_until(t_end)
    wall = time.perf_counter() - start
    stats = dyn.statistics()
    t_tr, t_rot = temperatures(atoms)
    th_tr, th_rot = theory.cooling_curve(np.array([t_end]), restitution=0.8,
                                         density=DENSITY, T_tr0=1.0, T_rot0=1.0)
    energy = (1.5 * t_tr + t_rot) / (1.5 * th_tr[0] + th_rot[0]) - 1.0
    return dict(collisions=stats["collisions"], tc=stats["tc_elastic"] / stats["collisions"],
                rate=stats["collisions"] / wall, wall=wall, energy=energy)


def label(setting):
    if setting is None:
        return "off (default)"
    if isinstance(setting, tuple):
        return f"adaptive, {setting[1]:g} of the current mean free time"
    return f"fixed, {setting:g} initial mean free times"


def knob_table(knob, rows, default):
    head = (f"| {knob} | collisions/s | rel. to default | dense: collisions/s (rel.) | "
            "energy drift / collision | collision frequency vs theory | "
            "missed / 10^4 (e = 1, 0.8) | spurious / 10^4 (e = 1, 0.8) |\n"
            "|---|---|---|---|---|---|---|---|")
    base = next(r for v, r in rows if v == default)["rate"]
    dense_base = next(r for v, r in rows if v == default)["dense_rate"]
    lines = [head]
    for v, r in rows:
        name = f"**{v:g}** (default)" if v == default else f"{v:g}"
        lines.append(
            f"| {name} | {r['rate']:,.0f} | {r['rate'] / base:.2f} | "
            f"{r['dense_rate']:,.0f} ({r['dense_rate'] / dense_base:.2f}) | {r['drift']:.1e} | "
            f"{100 * r['freq']:+.2f}% ± {100 * r['freq_err']:.2f}% | "
            f"{r['missed_1']:.1f}, {r['missed_08']:.1f} | "
            f"{r['spurious_1']:.1f}, {r['spurious_08']:.1f} |")
    return "\n".join(lines)


def tc_table(rows):
    head = ("| TC model | collisions per run | TC-elastic | collisions/s | wall s per run | "
            "E vs cooling_curve (mean ± s.e.) | missed / 10^4 (e = 0.8) |\n"
            "|---|---|---|---|---|---|---|")
    lines = [head]
    for s, r in rows:
        runs, check = r[:-1], r[-1]
        energy = np.array([x["energy"] for x in runs])
        lines.append(
            f"| {label(s)} | {np.mean([x['collisions'] for x in runs]):,.0f} | "
            f"{100 * np.mean([x['tc'] for x in runs]):.1f}% | "
            f"{np.mean([x['rate'] for x in runs]):,.0f} | "
            f"{np.mean([x['wall'] for x in runs]):.2f} | "
            f"{100 * energy.mean():+.1f}% ± "
            f"{100 * energy.std(ddof=1) / np.sqrt(len(energy)):.1f}% | "
            f"{check['missed']:.1f} |")
    return "\n".join(lines)


def plot(knob_rows, tc_rows, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, grid = plt.subplots(2, 3, figsize=(13, 7.5))
    axes = grid.ravel()[:len(knob_rows) + 1]
    for spare in grid.ravel()[len(knob_rows) + 1:]:
        fig.delaxes(spare)
    for ax, (knob, (rows, default)) in zip(axes[:-1], knob_rows.items(), strict=True):
        # a log axis cannot show 0 or inf: draw them at the ends and say so
        finite = [v for v, _ in rows if 0 < v < math.inf]
        ends = {0: min(finite) / 2, math.inf: max(finite) * 2}
        x = [ends.get(v, v) for v, _ in rows]
        note = ", ".join(f"{v:g} drawn at {ends[v]:g}" for v, _ in rows if v in ends)
        ax.plot(x, [r["rate"] for _, r in rows], "o-", color="C0", label="moderate")
        ax.plot(x, [r["dense_rate"] for _, r in rows], "^-", color="C4", label="dense")
        ax.set_xscale("log")
        ax.set_xticks(x, [f"{v:g}" for v, _ in rows])
        ax.minorticks_off()
        ax.set_xlabel(knob + (f" ({note})" if note else ""))
        ax.set_ylabel("collisions / s", color="C0")
        ax.set_ylim(bottom=0)
        ax.axvline(ends.get(default, default), color="0.7", ls=":")
        ax.legend(fontsize=8, loc="lower left")
        twin = ax.twinx()
        twin.plot(x, [r["missed_1"] + r["missed_08"] for _, r in rows], "s--", color="C3")
        twin.set_ylabel("missed collisions / 10^4", color="C3")
    ax = axes[-1]
    names = ["off"] + [("a " if isinstance(s, tuple) else "") +
                       f"{s[1] if isinstance(s, tuple) else s:g}" for s, _ in tc_rows[1:]]
    xs = np.arange(len(tc_rows))
    ax.bar(xs - 0.2, [100 * np.mean([x["tc"] for x in r[:-1]]) for _, r in tc_rows], 0.4,
           color="C1", label="TC-elastic %")
    ax.bar(xs + 0.2, [100 * np.mean([x["energy"] for x in r[:-1]]) for _, r in tc_rows],
           0.4, color="C2", label="E vs theory, %")
    ax.set_xticks(xs, names, rotation=45)
    ax.set_xlabel("TC t_c (a: adaptive fraction)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def write(markdown, path):
    with open(path) as f:
        text = f.read()
    a, b = text.index(BEGIN) + len(BEGIN), text.index(END)
    with open(path, "w") as f:
        f.write(text[:a] + "\n" + markdown + "\n" + text[b:])


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer collisions (minutes)")
    parser.add_argument("--no-write", action="store_true", help="print only")
    args = parser.parse_args(argv)
    collisions = 20_000 if args.quick else 200_000
    checked = 500 if args.quick else 4000
    t_end = 40.0 if args.quick else 400.0
    started = time.perf_counter()
    out = [f"CPU: {cpu_model()}; load average {os.getloadavg()[0]:.1f} at the start; "
           f"{collisions:,} timed collisions per speed measurement, {checked:,} checked "
           f"per accuracy run" + (" (--quick)" if args.quick else "")]
    knob_rows = {}
    for knob, (settings, default) in KNOBS.items():
        rows = []
        speeds = elastic_runs(knob, settings, collisions, warmup=4000, rounds=5)
        dense = elastic_runs(knob, settings, collisions // 4, warmup=8000, rounds=5,
                             scene=DENSE)
        for v, r, d in zip(settings, speeds, dense, strict=True):
            r["dense_rate"] = d["rate"]
            for e, key in ((1.0, "1"), (0.8, "08")):
                c = checked_run(knob, v, e, checked)
                r[f"missed_{key}"], r[f"spurious_{key}"] = c["missed"], c["spurious"]
            rows.append((v, r))
            print(knob, v, {k: f"{x:.3g}" for k, x in r.items()}, flush=True)
        knob_rows[knob] = (rows, default)
        out.append(f"### {knob}\n\n" + knob_table(knob, rows, default))
    tc_rows = []
    saved = dyn_module.COLLISION_TIME_FRACTION
    try:
        for s in TC_SETTINGS:
            r = [cooling_run(s, seed, t_end) for seed in COOLING_SEEDS]
            tc = ("adaptive" if isinstance(s, tuple) else
                  0.0 if s is None else s * dyn_module.mean_free_time(
                      needle_gas(400, DENSITY, seed=2)))
            r.append(checked_run(None, None, 0.8, checked, collision_time=tc))
            tc_rows.append((s, r))
            print(label(s), r, flush=True)
    finally:
        dyn_module.COLLISION_TIME_FRACTION = saved
    out.append(f"### TC model (e = 0.8, seeds {COOLING_SEEDS[0]}-{COOLING_SEEDS[-1]}, cooling "
               f"to t = {t_end:g})\n\n" + tc_table(tc_rows))
    out.append(f"Measured in {time.perf_counter() - started:.0f} s by "
               f"`python benchmarks/trade.py{' --quick' if args.quick else ''}`.")
    markdown = "\n\n".join(out)
    print(markdown)
    if not args.no_write:
        write(markdown, os.path.join(DOCS, "performance.md"))
        plot(knob_rows, tc_rows, os.path.join(DOCS, "performance_trade.png"))


if __name__ == "__main__":
    main()

"""Asymptotic ratio ``T_tr/T_rot`` of cooling needles against restitution, for several
mass distributions ``k``: the paper's Fig. 3, theory curves with simulation points.

Theory: ``ase_needles.theory.asymptotic_ratio(e, k)``, the ratio of the algebraic (Haff)
stage, for ``k = 2, 4, 6, 10`` over ``e`` in ``[0.5, 0.9]``, with equipartition at
``k* = 4.3607`` for every ``e``.

Simulation: a sweep (``ase_needles.sweep``) over ``k``, ``e`` and seeds, run as Dask tasks
on a ``LocalCluster`` of this machine (or on the scheduler given by ``--scheduler``).
Every run cools needles at ``n L^3 = 0.5`` from ``T_rot(0) = T_tr(0)`` until the energy has
fallen by ``--decades`` decades; its asymptotic ratio is the mean over the samples of the
last two decades (the algebraic stage). A point is the mean over seeds, its error bar the
standard error of that mean (``std(ddof=1) / sqrt(seeds)``).

Results go to the folder ``--results`` (default ``<out>_results``): one trajectory and
one JSON summary per run, and ``summary.csv`` with the theory beside every run. The sweep
resumes: rerunning skips the runs already complete, so a second call only redraws.

What to expect (``--quick``, measured): at ``e = 0.9`` simulation and theory agree within
0.2-1.3%; at ``e = 0.7`` the simulation lies 2-3% above, at ``e = 0.5`` 3-4% (7% for the
dumbbell, ``k = 2``). The theory averages over isotropic Gaussian velocities; collisions
kick a needle only perpendicular to its axis, so the velocity along the axis, which the
collisions do not see, runs warmer the more inelastic the gas, and ``T_tr`` comes out
above the theory's. (With the TC model on at ``1e-3`` mean free times the deviation at
``e = 0.5`` was up to 12%: two thirds of the collisions there were the model's elastic
rattling. It is off by default.)

Writes ``<out>.png`` and prints a table. Wall time on a 2-core machine (two worker
processes), from an empty results folder: ``--quick`` (``N = 500``, ``e = 0.5, 0.7,
0.9``, 3 seeds: 36 runs) measured 63 s on 2026-12-24 at a load of 5-7 (188-209 s with
an older engine); the default (``N = 1000``, ``e = 0.5`` to ``0.9`` in steps of 0.1, 4
seeds: 80 runs) not measured, about 15 to 20 minutes by the per-run times of the quick
grid then. A rerun with complete results takes about 3 s.

Run:  python examples/fig3_asymptotic_ratio.py [--quick] [--n 1000] [--seeds 4]
          [--out fig3] [--results DIR] [--scheduler ADDRESS] [--workers N]
"""

import argparse
import time

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ase_needles import theory  # noqa: E402
from ase_needles.sweep import grid, run_sweep, seed_average  # noqa: E402

K_VALUES = (2.0, 4.0, 6.0, 10.0)
DENSITY = 0.5


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true",
                        help="N = 500, e = 0.5, 0.7, 0.9 and 3 seeds (about a minute)")
    parser.add_argument("--n", type=int, default=None, help="needles per run (default 1000)")
    parser.add_argument("--seeds", type=int, default=None,
                        help="independent runs per point (default 4; --quick 3)")
    parser.add_argument("--decades", type=float, default=4.0,
                        help="decades of energy to cool through (default 4)")
    parser.add_argument("--out", default="fig3", help="output prefix (default fig3)")
    parser.add_argument("--results", default=None,
                        help="results folder of the sweep (default <out>_results)")
    parser.add_argument("--scheduler", default=None,
                        help="address of a running Dask scheduler (default: a LocalCluster)")
    parser.add_argument("--workers", type=int, default=None,
                        help="worker processes of the LocalCluster (default: the cores)")
    args = parser.parse_args(argv)
    n = args.n or (500 if args.quick else 1000)
    seeds = args.seeds or (3 if args.quick else 4)
    e_sim = (0.5, 0.7, 0.9) if args.quick else (0.5, 0.6, 0.7, 0.8, 0.9)
    results = args.results or f"{args.out}_results"

    points = grid(restitution=e_sim, k=K_VALUES, density=DENSITY, n=n, seeds=range(seeds),
                  energy_ratio=10.0 ** -args.decades, late_decades=2.0)
    start = time.perf_counter()
    sweep = run_sweep(points, results, cluster=args.scheduler, n_workers=args.workers)
    elapsed = time.perf_counter() - start
    for failure in sweep.failed:
        print(f"run failed: {failure.point}\n{failure.traceback}")

    averages = seed_average(sweep.rows, "ratio_asymptotic")
    collisions = {(g["restitution"], g["k"]): g["mean"] for g in
                  seed_average(sweep.rows, "final_collisions_per_particle")}
    walls = {(g["restitution"], g["k"]): g["mean"] * g["count"] for g in
             seed_average(sweep.rows, "wall_time")}
    print(f"{'k':>5} {'e':>5} {'theory':>9} {'simulation':>11} {'+-':>7} {'seeds':>5} "
          f"{'dev':>7} {'dev/err':>7} {'coll/N':>8} {'wall/s':>7}")
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    e_line = np.linspace(0.5, 0.9, 81)
    for j, k in enumerate(K_VALUES):
        color = f"C{j}"
        ax.plot(e_line, [theory.asymptotic_ratio(e, k) for e in e_line], "-", color=color,
                label=f"theory, k = {k:g}")
        pts = sorted((g["restitution"], g["mean"], g["sem"], g["count"])
                     for g in averages if g["k"] == k)
        for e, mean, sem, count in pts:
            th = theory.asymptotic_ratio(e, k)
            print(f"{k:5g} {e:5.2f} {th:9.4f} {mean:11.4f} {sem:7.4f} {count:5d} "
                  f"{mean / th - 1:+7.2%} {(mean - th) / sem:+7.2f} "
                  f"{collisions[e, k]:8.1f} {walls[e, k]:7.1f}")
        if pts:
            pe, pm, ps, _ = np.array(pts).T
            ax.errorbar(pe, pm, yerr=ps, fmt="o", mfc="none", color=color, capsize=3)
    ax.errorbar([], [], yerr=[], fmt="o", mfc="none", color="gray", capsize=3,
                label=f"simulation, N = {n}, $nL^3$ = {DENSITY:g}\n"
                      f"mean $\\pm$ s.e. over {seeds} seeds")
    ax.axhline(1.0, color="gray", lw=0.8, ls=":")
    ax.set_xlim(0.48, 0.92)
    ax.set_xlabel("coefficient of restitution $e$")
    ax.set_ylabel(r"asymptotic $T_{tr}\,/\,T_{rot}$")
    ax.set_title("Smooth inelastic needles, algebraic cooling stage\n"
                 rf"(equipartition for every $e$ at $k^*$ = {theory.equipartition_k():.4f})",
                 fontsize=10)
    ax.legend(fontsize=8, ncol=2)
    fig.tight_layout()
    fig.savefig(f"{args.out}.png", dpi=120)
    print(f"{len(sweep.ran)} runs done, {len(sweep.skipped)} already complete, "
          f"{len(sweep.failed)} failed, in {elapsed:.0f} s")
    print(f"wrote {args.out}.png and {sweep.table}")


if __name__ == "__main__":
    main()

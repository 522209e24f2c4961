"""Asymptotic ratio ``T_tr/T_rot`` of cooling needles against restitution, for several
mass distributions ``k``: the paper's Fig. 3, theory curves with simulation points.

Theory: ``ase_needles.theory.asymptotic_ratio(e, k)``, the ratio of the algebraic (Haff)
stage, with equipartition at ``k* = 4.3607`` for every ``e``. Simulation: needles at
``n L^3 = 0.5`` cooled from ``T_rot(0) = T_tr(0)`` until the energy has fallen by
``--decades`` decades; the ratio is averaged over the samples of the last two decades
(the algebraic stage), with the standard error of that mean as error bar.

Writes ``<out>.png`` and prints a table. Wall time (2-core Xeon, one core): about 2
minutes for the default grid with ``N = 1000``; ``--quick`` (``N = 500``, fewer points)
about 30 s.

Run:  python examples/fig3_asymptotic_ratio.py [--quick] [--n 1000] [--out fig3]
"""

import argparse
import time

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ase_needles import EventDrivenDynamics, needle_gas, theory  # noqa: E402
from ase_needles.analysis import temperatures  # noqa: E402

K_VALUES = (2.0, 4.0, 6.0, 10.0)


def simulate_ratio(e, k, n, density, decades, seed):
    """Mean and standard error of T_tr/T_rot over the last two decades of cooling."""
    atoms = needle_gas(n, density, k=k, seed=seed)
    dyn = EventDrivenDynamics(atoms, 0.05, restitution=e, progress=False)
    e0 = dyn.initial_energy
    samples = []

    def record():
        t_tr, t_rot = temperatures(atoms)
        samples.append((1.5 * t_tr + t_rot, t_tr / t_rot))

    dyn.attach(record)
    dyn.run_log(energy_ratio=10.0**-decades, samples_per_decade=10)
    energy, ratio = np.array(samples).T
    # the energy per needle relative to its start; keep the last two decades
    late = ratio[energy / (e0 / len(atoms)) < 10.0 ** (2 - decades)]
    return late.mean(), late.std(ddof=1) / np.sqrt(len(late)), dyn.collisions


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="N = 500 and fewer points")
    parser.add_argument("--n", type=int, default=1000, help="needles per run")
    parser.add_argument("--decades", type=float, default=4.0,
                        help="decades of energy to cool through (default 4)")
    parser.add_argument("--out", default="fig3", help="output prefix (default fig3)")
    args = parser.parse_args(argv)
    n = 500 if args.quick else args.n
    e_sim = (0.5, 0.9) if args.quick else (0.5, 0.7, 0.9)
    density = 0.5

    e_line = np.linspace(0.5, 0.9, 41)
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    print(f"{'k':>5} {'e':>5} {'theory':>9} {'simulation':>11} {'+-':>7} {'dev':>7} "
          f"{'collisions':>11} {'wall/s':>7}")
    for j, k in enumerate(K_VALUES):
        color = f"C{j}"
        ax.plot(e_line, [theory.asymptotic_ratio(e, k) for e in e_line], "-", color=color,
                label=f"theory, k = {k:g}")
        pts = []
        for e in e_sim:
            start = time.perf_counter()
            mean, err, coll = simulate_ratio(e, k, n, density, args.decades, seed=j + 1)
            wall = time.perf_counter() - start
            th = theory.asymptotic_ratio(e, k)
            pts.append((e, mean, err))
            print(f"{k:5g} {e:5.2f} {th:9.4f} {mean:11.4f} {err:7.4f} {mean / th - 1:+7.2%} "
                  f"{coll:11d} {wall:7.1f}")
        pe, pm, ps = np.array(pts).T
        ax.errorbar(pe, pm, yerr=ps, fmt="o", mfc="none", color=color, capsize=3)
    ax.errorbar([], [], yerr=[], fmt="o", mfc="none", color="gray",
                label=f"simulation, N = {n}, $nL^3$ = {density}")
    ax.axhline(1.0, color="gray", lw=0.8, ls=":")
    ax.set_xlabel("restitution $e$")
    ax.set_ylabel(r"asymptotic $T_{tr} / T_{rot}$")
    ax.set_title(rf"smooth needles: equipartition at $k^*$ = {theory.equipartition_k():.4f}",
                 fontsize=10)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(f"{args.out}.png", dpi=120)
    print(f"wrote {args.out}.png")


if __name__ == "__main__":
    main()

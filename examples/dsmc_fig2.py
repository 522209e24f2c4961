"""The paper's Fig. 2 needle scene by DSMC: the homogeneous Boltzmann equation against
the two-temperature theory.

Scene as ``examples/fig2_needle_cooling.py``: ``N = 10000`` smooth needles at
``n L^3 = 10000/24^3``, ``e = 0.8``, ``k = 6``, ``T_rot(0) = 0``, followed until the theory's
``E/E0`` reaches ``--energy`` (default ``7e-7``, where the event-driven full run ended).
DSMC has the same collision rule and the same collision frequency as the event-driven run
but no correlations between collisions: where it agrees with the event-driven run and
both leave ``theory.cooling_curve``, the gap is the theory's Gaussian closure; where DSMC
follows the theory and the event-driven run does not, it is correlations.

Prints, per sample time, the mean over ``--seeds`` independent runs with the standard
error from their scatter: ``E/E0`` and its deviation from the theory, ``T_tr/T_rot``
(theory beside it), collisions per needle (the theory's, ``Int omega dt``, beside it),
``T_par/T_perp`` and the Sonine coefficients ``a2`` of translation and rotation.

Wall time: about 10 s per seed of 10^4 needles on one core (2026-12-17), plus the
compilation of the DSMC loop on a cold cache.

``--quick``: 2000 needles, 2 seeds, down to ``E/E0 = 10^-4`` (with ``--event-driven`` about
a minute). Writes ``<out>.png``: the energy against the two-temperature theory, for DSMC,
the spin-axis closure (``theory_anisotropic``) and, with ``--event-driven``, the
simulation, and ``T_tr/T_rot``.

Run:  python examples/dsmc_fig2.py [--quick] [--out dsmc_fig2] [--seeds 4] [--n 10000]
                                   [--energy 7e-7] [--event-driven]
"""

import argparse
import time

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from scipy.integrate import cumulative_trapezoid  # noqa: E402

from ase_needles import needle_gas, theory  # noqa: E402
from ase_needles import theory_anisotropic as ta  # noqa: E402
from ase_needles.boltzmann import dsmc  # noqa: E402

DENSITY = 10000 / 24.0**3
RESTITUTION, K = 0.8, 6.0


def theory_table(times):
    """Theory's ``T_tr``, ``T_rot`` and collisions per needle ``Int omega dt`` at ``times``."""
    fine = np.unique(np.concatenate([[0.0], np.logspace(-3, np.log10(times.max()), 4000),
                                     times]))
    tr, rot = theory.cooling_curve(fine, restitution=RESTITUTION, k=K, density=DENSITY,
                                   T_tr0=1.0, T_rot0=0.0)
    omega = np.array([theory.collision_frequency(a, b, k=K, density=DENSITY)
                      for a, b in zip(tr, rot, strict=True)])
    coll = cumulative_trapezoid(omega, fine, initial=0.0)
    idx = np.searchsorted(fine, times)
    return tr[idx], rot[idx], coll[idx]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true",
                        help="2000 needles, 2 seeds, down to E/E0 = 1e-4")
    parser.add_argument("--out", default="dsmc_fig2", help="output prefix")
    parser.add_argument("--seeds", type=int, default=None, help="default 4 (--quick 2)")
    parser.add_argument("--n", type=int, default=None, help="default 10000 (--quick 2000)")
    parser.add_argument("--energy", type=float, default=None,
                        help="final E/E0 (default 7e-7, --quick 1e-4)")
    parser.add_argument("--event-driven", action="store_true",
                        help="also run EventDrivenDynamics from the same scenes (slower: "
                             "about a minute per seed) and print it beside DSMC")
    args = parser.parse_args(argv)
    args.seeds = args.seeds or (2 if args.quick else 4)
    args.n = args.n or (2000 if args.quick else 10000)
    args.energy = args.energy or (1e-4 if args.quick else 7e-7)

    # the time at which the theory's energy reaches --energy
    t = np.logspace(-2, 7, 2000)
    tr, rot = theory.cooling_curve(t, restitution=RESTITUTION, k=K, density=DENSITY,
                                   T_tr0=1.0, T_rot0=0.0)
    t_end = float(np.interp(np.log(args.energy), np.log((1.5 * tr + rot) / 1.5)[::-1],
                            t[::-1]))
    times = np.unique(np.concatenate([[1, 2, 5, 10, 20, 50, 100, 200, 500],
                                      np.logspace(3, np.log10(t_end), 8)]))
    th_tr, th_rot, th_coll = theory_table(times)
    th_e = (1.5 * th_tr + th_rot) / 1.5

    runs, md = [], []
    start = time.perf_counter()
    for seed in range(1, args.seeds + 1):
        gas = needle_gas(args.n, DENSITY, k=K, temperature=1.0, rot_temperature=0.0,
                         seed=seed)
        runs.append(dsmc(gas, times, restitution=RESTITUTION, seed=seed, progress=True))
    wall = time.perf_counter() - start
    if args.event_driven:
        from ase_needles import EventDrivenDynamics
        from ase_needles.analysis import temperatures

        for seed in range(1, args.seeds + 1):
            gas = needle_gas(args.n, DENSITY, k=K, temperature=1.0, rot_temperature=0.0,
                             seed=seed)
            dyn = EventDrivenDynamics(gas, 1.0, restitution=RESTITUTION, progress=False)
            rows = []
            for tj in times:
                dyn.run_until(time=tj)
                t_tr, t_rot = temperatures(gas)
                rows.append((1.5 * t_tr + t_rot, t_tr / t_rot, dyn.collisions_per_particle))
            md.append(rows)
            print(f"event-driven seed {seed} done", flush=True)
    coll = sum(r.collisions_per_particle[-1] for r in runs) * args.n / 2

    def stat(name):
        x = np.array([getattr(r, name) for r in runs])
        return x.mean(axis=0), x.std(axis=0, ddof=1) / np.sqrt(len(runs))

    e, e_err = stat("energy")
    e, e_err = e / 1.5, e_err / 1.5  # E0 = 3/2 T_tr(0) with T_rot(0) = 0
    x = np.array([r.T_tr / r.T_rot for r in runs])
    ratio, ratio_err = x.mean(axis=0), x.std(axis=0, ddof=1) / np.sqrt(len(runs))
    c, c_err = stat("collisions_per_particle")
    x = np.array([r.T_par / r.T_perp for r in runs])
    aniso = x.mean(axis=0)
    a2t, _ = stat("a2_tr")
    a2r, _ = stat("a2_rot")
    print(f"\nDSMC, N = {args.n} x {args.seeds} seeds, n L^3 = {DENSITY:.4f}, "
          f"e = {RESTITUTION}, k = {K:g}, T_rot(0) = 0: {coll:.3g} collisions in "
          f"{wall:.1f} s ({coll / wall:,.0f} collisions/s)")
    print(f"{'time':>9} {'E/E0 DSMC':>11} {'theory':>11} {'dev':>15} "
          f"{'Ttr/Trot':>16} {'theory':>7} {'coll/N':>17} {'theory':>8} {'dev':>7} "
          f"{'Tpar/Tperp':>10} {'a2_tr':>7} {'a2_rot':>7}")
    for j, tj in enumerate(times):
        print(f"{tj:9.4g} {e[j]:11.4g} {th_e[j]:11.4g} "
              f"{e[j] / th_e[j] - 1:+7.2%} +-{e_err[j] / th_e[j]:.2%} "
              f"{ratio[j]:8.4f} +-{ratio_err[j]:.4f} {th_tr[j] / th_rot[j]:7.4f} "
              f"{c[j]:9.2f} +-{c_err[j]:5.2f} {th_coll[j]:8.2f} {c[j] / th_coll[j] - 1:+7.2%} "
              f"{aniso[j]:10.4f} {a2t[j]:+7.4f} {a2r[j]:+7.4f}")
    print(f"asymptotic T_tr/T_rot (theory): {theory.asymptotic_ratio(RESTITUTION, K):.4f}")
    closure = ta.cooling_curve(times, restitution=RESTITUTION, k=K, density=DENSITY,
                               T_rot0=0.0, samples=20_000 if args.quick else 100_000)
    e_closure = (1.5 * closure.T_tr + closure.T_rot) / 1.5
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    ax[0].errorbar(times, e / th_e - 1, e_err / th_e, fmt="o-", ms=3, label="DSMC")
    ax[0].semilogx(times, e_closure / th_e - 1, "k--", label="spin-axis closure")
    ax[1].errorbar(times, ratio, ratio_err, fmt="o-", ms=3, label="DSMC")
    ax[1].semilogx(times, th_tr / th_rot, "k:", label="two-temperature theory")
    ax[1].semilogx(times, closure.T_tr / closure.T_rot, "k--", label="spin-axis closure")
    if md:
        arr = np.array(md)
        dev = arr[:, :, 0] / 1.5 / th_e - 1
        ax[0].errorbar(times, dev.mean(axis=0), dev.std(axis=0, ddof=1) / np.sqrt(len(arr)),
                       fmt="s-", ms=3, label="event-driven")
        ax[1].errorbar(times, arr[:, :, 1].mean(axis=0),
                       arr[:, :, 1].std(axis=0, ddof=1) / np.sqrt(len(arr)), fmt="s-",
                       ms=3, label="event-driven")
    ax[0].set(xscale="log", xlabel="t", ylabel="E / E(two-temperature theory) - 1")
    ax[1].set(xscale="log", xlabel="t", ylabel="T_tr / T_rot", ylim=(0.9, 1.3))
    for a_ in ax:
        a_.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(f"{args.out}.png", dpi=120)
    print(f"wrote {args.out}.png")
    if md:
        md = np.array(md)  # seed, time, (E, ratio, coll)
        se = np.sqrt(len(md))
        dev_md = md[:, :, 0] / 1.5 / th_e - 1
        dev_ds = np.array([r.energy / 1.5 for r in runs]) / th_e - 1
        print(f"\nevent-driven, the same {args.seeds} scenes: energy against the theory, "
              "and against DSMC (seed-paired)")
        print(f"{'time':>9} {'ED/theory-1':>16} {'DSMC/theory-1':>16} {'ED-DSMC':>16} "
              f"{'Ttr/Trot ED':>16} {'coll/N ED':>10} {'ED/theory-1':>11}")
        for j, tj in enumerate(times):
            diff = dev_md[:, j] - dev_ds[:, j]
            print(f"{tj:9.4g} {dev_md[:, j].mean():+8.2%} +-{dev_md[:, j].std(ddof=1) / se:.2%}"
                  f" {dev_ds[:, j].mean():+8.2%} +-{dev_ds[:, j].std(ddof=1) / se:.2%}"
                  f" {diff.mean():+8.2%} +-{diff.std(ddof=1) / se:.2%}"
                  f" {md[:, j, 1].mean():8.4f} +-{md[:, j, 1].std(ddof=1) / se:.4f}"
                  f" {md[:, j, 2].mean():10.2f} {md[:, j, 2].mean() / th_coll[j] - 1:+11.2%}")


if __name__ == "__main__":
    main()

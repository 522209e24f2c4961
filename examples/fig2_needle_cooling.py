"""Granular cooling of hard needles: simulation against the two-temperature theory.

The scene of Fig. 2 of Huthmann, Aspelmeier & Zippelius, PRE 60, 654 (1999):
``N = 10000`` smooth needles in a periodic box of side ``24 L`` (``n L^3 = 0.72``),
restitution ``e = 0.8``, uniform rods (``k = 6``), all rotation switched off at the start
(``T_rot(0) = 0``). The energy is followed down to ``E/E0 = 1e-6`` with logarithmic
sampling, and the total energy and ``T_tr/T_rot`` are plotted against time together with
``ase_needles.theory.cooling_curve``.

Writes ``<out>.extxyz`` (every sample, full precision), ``<out>.png`` and prints a table.

What to expect: the simulation follows the theory to a few parts in a thousand for the
first mean free times, where the theory's assumptions (isotropic Gaussian velocities, no
correlations) hold; in the algebraic stage its energy runs 3-6% above the curve and
``T_tr/T_rot`` scatters about 1-3% above the asymptotic ratio (seed 1, full scene:
+4.1...+5.6% from t = 80 on). The theory averages over isotropic velocities, but
collisions kick a needle only perpendicular to its axis, so the velocity along the axis
runs warmer (``T_par/T_perp`` = 1.03-1.06 measured) and the gas dissipates a little less.

Wall time (2-core Xeon, one core used): full scene 1.16 million collisions in 25 s
with sampling and the 210 MB trajectory (2026-12-15, ``docs/performance.md``);
``--quick`` (``N = 2000``, same density) 16 s on 2026-12-24 with the numba cache warm, at
a load of 5-7 (it also writes a 42 MB trajectory), plus the numba compilation of the very
first run (``benchmarks/bench_compile.py``, ``docs/performance.md``, "Cold start").

Run:  python examples/fig2_needle_cooling.py [--quick] [--energy 1e-6] [--out fig2]
"""

import argparse
import time

import numpy as np

from ase_needles import EventDrivenDynamics, needle_gas, theory
from ase_needles.analysis import temperatures


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="N = 2000 instead of 10000")
    parser.add_argument("--energy", type=float, default=1e-6,
                        help="stop when E/E0 falls below this (default 1e-6)")
    parser.add_argument("--out", default="fig2", help="output prefix (default fig2)")
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args(argv)

    n = 2000 if args.quick else 10000
    density = n / 24.0**3 * (10000 / n)  # the paper's n L^3 = 10000 / 24^3 = 0.7234
    restitution, k = 0.8, 6.0
    atoms = needle_gas(n, density, k=k, temperature=1.0, rot_temperature=0.0, seed=args.seed)
    t_tr0, _ = temperatures(atoms)
    e0 = 1.5 * t_tr0

    samples = []
    dyn = EventDrivenDynamics(atoms, 0.01, restitution=restitution,
                              trajectory=f"{args.out}.extxyz", progress=True)

    def record():
        t_tr, t_rot = temperatures(atoms)
        samples.append((dyn.get_time(), (1.5 * t_tr + t_rot) / e0,
                        t_tr / t_rot if t_rot > 0 else np.inf, dyn.collisions_per_particle))

    dyn.attach(record)
    start = time.perf_counter()
    dyn.run_log(energy_ratio=args.energy, samples_per_decade=10)
    wall = time.perf_counter() - start
    dyn.close()

    t, energy, ratio, coll = map(np.array, zip(*samples, strict=True))
    tt = np.concatenate([[0.0], np.logspace(-3, np.log10(t[-1] * 2), 400)])
    th_tr, th_rot = theory.cooling_curve(tt, restitution=restitution, k=k, density=density,
                                         T_tr0=t_tr0, T_rot0=0.0)
    th_energy = (1.5 * th_tr + th_rot) / e0
    at_tr, at_rot = theory.cooling_curve(t, restitution=restitution, k=k, density=density,
                                         T_tr0=t_tr0, T_rot0=0.0)
    at_energy = (1.5 * at_tr + at_rot) / e0

    print(f"\nN = {n}, n L^3 = {density:.4f}, e = {restitution}, k = {k}: "
          f"{dyn.collisions} collisions in {wall:.1f} s "
          f"({dyn.collisions / wall:.0f} collisions/s), TC-elastic: "
          f"{dyn.statistics()['tc_elastic']}")
    print(f"{'time':>12} {'coll/N':>9} {'E/E0 sim':>12} {'E/E0 theory':>12} {'dev':>8} "
          f"{'Ttr/Trot sim':>13} {'theory':>8}")
    for j in range(0, len(t), max(1, len(t) // 25)):
        th_ratio = at_tr[j] / at_rot[j] if at_rot[j] > 0 else np.inf
        print(f"{t[j]:12.5g} {coll[j]:9.1f} {energy[j]:12.5g} {at_energy[j]:12.5g} "
              f"{energy[j] / at_energy[j] - 1:+8.2%} {ratio[j]:13.4f} {th_ratio:8.4f}")
    print(f"asymptotic T_tr/T_rot (theory): {theory.asymptotic_ratio(restitution, k):.4f}")
    plot(args.out, n, density, restitution, k, (t, energy, ratio, at_energy),
         (tt, th_energy, th_tr, th_rot))
    print(f"wrote {args.out}.extxyz and {args.out}.png")


def plot(out, n, density, restitution, k, simulated, curve):
    """The figure: energy, ``T_tr/T_rot`` and the energy's deviation against time.

    matplotlib is imported here, not at the top: its 0.8 s of imports would otherwise
    stand before the first collision (``benchmarks/bench_compile.py``, the main job)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t, energy, ratio, at_energy = simulated
    tt, th_energy, th_tr, th_rot = curve
    fig, (ax1, ax2, ax3) = plt.subplots(3, 1, figsize=(6.4, 9.0), sharex=True,
                                        gridspec_kw={"height_ratios": [3, 3, 1.6]})
    ax1.loglog(tt[1:], th_energy[1:], "-", color="C0", label="theory (cooling_curve)")
    ax1.loglog(t[1:], energy[1:], "o", ms=4, mfc="none", color="C1",
               label=f"simulation, N = {n}")
    ax1.set_ylabel(r"$E / E_0$  ($E = \frac{3}{2} T_{tr} + T_{rot}$)")
    ax1.legend()
    ax1.set_title(rf"smooth needles, $e$ = {restitution}, $k$ = {k:g}, "
                  rf"$nL^3$ = {density:.2f}, $T_{{rot}}(0) = 0$", fontsize=10)
    good = np.isfinite(ratio)
    ax2.loglog(tt[1:], th_tr[1:] / np.where(th_rot[1:] > 0, th_rot[1:], np.nan), "-",
               color="C0", label="theory")
    ax2.loglog(t[good], ratio[good], "o", ms=4, mfc="none", color="C1", label="simulation")
    ax2.axhline(theory.asymptotic_ratio(restitution, k), color="gray", ls=":",
                label="asymptotic ratio")
    ax2.set_ylabel(r"$T_{tr} / T_{rot}$")
    ax2.legend()
    ax3.semilogx(t[1:], 100 * (energy[1:] / at_energy[1:] - 1), "o", ms=4, mfc="none",
                 color="C1")
    ax3.axhline(0.0, color="C0")
    ax3.set_ylabel("$E$: sim/theory $-$ 1 [%]")
    ax3.set_xlabel(r"time $t$  [$L\,(m/T_{tr}(0))^{1/2}$]")
    fig.tight_layout()
    fig.savefig(f"{out}.png", dpi=120)


if __name__ == "__main__":
    main()

"""The spin-axis closure of smooth needles against the two-temperature theory.

``ase_needles.theory_anisotropic`` (``docs/theory_anisotropic.md``) carries a third
temperature, the velocity along a needle's spin axis, which free rotation never mixes and
inelastic collisions cool fastest. This script draws, for the paper's Fig. 2 scene
(``n L^3 = 0.7234``, ``e = 0.8``, ``k = 6``, from ``T_rot = 0``), the closure's cooling
against ``theory.cooling_curve`` (energy ratio, ``T_tr/T_rot``, ``T_par/T_perp``), and the
asymptotic ``T_tr/T_rot`` of both against ``e`` for ``k = 2`` and ``6``, and prints the
tables of ``docs/theory_anisotropic.md``. Two seeds of the quadrature's sample show its
sampling error.

Theory only, no simulation: ``--quick`` (``2 x 10^4`` samples) about 30 s, the default
(``10^5``) about 2 minutes on a 2-core machine.

Run:  python examples/spin_axis_closure.py [--quick] [--out spin_axis_closure]
"""

import argparse

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ase_needles import theory  # noqa: E402
from ase_needles import theory_anisotropic as ta  # noqa: E402

DENSITY = 10000 / 24.0**3
E, K = 0.8, 6.0


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="2 x 10^4 samples, fewer e")
    parser.add_argument("--out", default="spin_axis_closure", help="output prefix")
    args = parser.parse_args(argv)
    samples = 20_000 if args.quick else 100_000
    t = np.geomspace(0.1, 1e4, 41)
    tr, rot = theory.cooling_curve(t, restitution=E, k=K, density=DENSITY, T_rot0=0.0)
    fig, ax = plt.subplots(1, 3, figsize=(13, 4))
    print(f"Fig. 2 scene, samples {samples}")
    print("| seed | t | E/E(two-temperature) | T_tr/T_rot (two-temp.) | T_par/T_perp | "
          "T_b/T_tr | collisions per particle |")
    for seed in (0, 1):
        c = ta.cooling_curve(t, restitution=E, k=K, density=DENSITY, T_rot0=0.0,
                             samples=samples, seed=seed)
        ratio = (1.5 * c.T_tr + c.T_rot) / (1.5 * tr + rot)
        ax[0].semilogx(t, ratio, label=f"closure, seed {seed}")
        ax[1].semilogx(t, c.T_tr / c.T_rot, label=f"closure, seed {seed}")
        ax[2].semilogx(t, c.T_par / c.T_perp, label=f"closure, seed {seed}")
        for i in np.searchsorted(t, [20.0, 200.0, 1e4]):
            i = min(i, len(t) - 1)
            print(f"| {seed} | {t[i]:.3g} | {ratio[i]:.4f} | {c.T_tr[i] / c.T_rot[i]:.4f} "
                  f"({tr[i] / rot[i]:.4f}) | {c.T_par[i] / c.T_perp[i]:.4f} | "
                  f"{c.T_spin_axis[i] / c.T_tr[i]:.4f} | {c.collisions_per_particle[i]:.1f} |")
    ax[1].semilogx(t, tr / rot, "k--", label="two-temperature")
    ax[0].set(xlabel="t", ylabel="E / E(two-temperature)", title="energy")
    ax[1].set(xlabel="t", ylabel="T_tr / T_rot", ylim=(0.8, 1.6), title="ratio")
    ax[2].set(xlabel="t", ylabel="T_par / T_perp", title="anisotropy")
    for a in ax:
        a.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(f"{args.out}_fig2.png", dpi=120)

    es = np.array([0.5, 0.7, 0.9]) if args.quick else np.linspace(0.5, 0.95, 10)
    fig, ax = plt.subplots(figsize=(5.5, 4))
    print("\n| k | e | T_tr/T_rot two-temperature | closure | shift | T_par/T_perp |")
    for k, colour in ((2.0, "C0"), (6.0, "C1")):
        old = [theory.asymptotic_ratio(e, k) for e in es]
        new = [ta.asymptotic_state(e, k, samples=samples) for e in es]
        ax.plot(es, old, "--", color=colour, label=f"two-temperature, k = {k:g}")
        ax.plot(es, [s.T_tr_over_T_rot for s in new], "-", color=colour,
                label=f"closure, k = {k:g}")
        for e, o, s in zip(es, old, new, strict=True):
            print(f"| {k:g} | {e:.2f} | {o:.4f} | {s.T_tr_over_T_rot:.4f} | "
                  f"{100 * (s.T_tr_over_T_rot / o - 1):+.2f}% | {s.T_par_over_T_perp:.4f} |")
    ax.set(xlabel="restitution e", ylabel="asymptotic T_tr / T_rot")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(f"{args.out}_ratio.png", dpi=120)
    print(f"wrote {args.out}_fig2.png and {args.out}_ratio.png")


if __name__ == "__main__":
    main()

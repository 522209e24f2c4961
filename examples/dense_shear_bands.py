"""Dense needle gas: shear bands, clusters and no alignment (paper section VII, Figs. 4-8).

The dense scene of Huthmann, Aspelmeier & Zippelius, PRE 60, 654 (1999): ``N = 20000``
smooth uniform needles (``k = 6``) in a periodic box of side ``12 L``
(``n L^3 = 11.57``), restitution ``e = 0.9``, started homogeneous with ``T_rot = T_tr``.
The run is sampled every ``--every`` collisions per needle into ``<out>.extxyz``, which
is then analysed through MDAnalysis (``ase_needles.mda``) with
``ase_needles.analysis``:

- ``S``, the kinetic energy of the flow over the internal energy, against collisions
  per needle (the paper: from 0.05 to about 2.5 in 600 collisions per needle);
- the second moment of the density fluctuations relative to its initial value (the
  paper: up six-fold after 400 collisions per needle, then down again);
- the flow field in a layer of cells (two counter-moving shear bands in the paper) and
  density maps at the start and the end;
- the histogram of ``Q`` against each needle's velocity, with the random-orientation
  prediction (the paper: no alignment).

Writes ``<out>.extxyz`` and ``<out>.png``; prints a table.

Measured, full scene (seed 1, box exactly ``12 L`` via ``needle_gas(side=12)``,
``docs/dense_shear_bands.png``, 2026-12-15): 6,000,000 collisions (600 per needle) in
309 s, 19,400 collisions per second with the 31 frames written, while a test suite ran on
the other core; TC-elastic 0; analysis of 31 frames through MDAnalysis 13.5 s. ``S``
rises from 0.052 to 3.3 (the paper: 0.05 to about 2.5); the density moment climbs to
5.1 times its start at 440 collisions per needle and falls back to 2.2-2.6 by 580-600
(the paper: up six-fold after 400, then down again); the flow field at 600 collisions per
needle is two counter-moving shear bands along ``z``; ``<Q>`` stays between 0.00 and
0.04 against the velocity (no alignment). At the end ``t = 2.8e4`` and
``T_tr = 3.0e-7`` (from 1). (An older engine took 723 s for a run of the same scene.)

``--quick`` (``N = 2500``, box ``6 L``, same density) to 300 collisions per needle
(375,000 collisions): 29 s with an older engine, plus the first run's numba compilation.
In that small box the gas stays nearly homogeneous over 300 collisions per needle (``S``
from 0.048 to about 0.07): the quick run shows the analysis, not the shear bands.

Run:  python examples/dense_shear_bands.py [--quick] [--collisions 600] [--every 20]
      [--out dense]
"""

import argparse
import time

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import MDAnalysis as mda  # noqa: E402
import numpy as np  # noqa: E402

import ase_needles.mda  # noqa: E402, F401  (registers the EXTXYZ reader)
from ase_needles import EventDrivenDynamics, needle_gas, plots  # noqa: E402
from ase_needles.analysis import (  # noqa: E402
    DensityFluctuations,
    HydrodynamicFields,
    OrientationalOrder,
    Temperatures,
)


def simulate(n, side, restitution, collisions, every, out, seed):
    atoms = needle_gas(n, side=side, k=6.0, temperature=1.0, seed=seed)
    dyn = EventDrivenDynamics(atoms, 1.0, restitution=restitution,
                              trajectory=f"{out}.extxyz")
    start = time.perf_counter()
    for c in np.arange(every, collisions + 0.5 * every, every):
        dyn.run_until(collisions_per_particle=float(c))
        wall = time.perf_counter() - start
        print(f"  {dyn.collisions_per_particle:6.0f} collisions/needle, t = "
              f"{dyn.get_time():8.4g}, wall {wall:6.0f} s", flush=True)
    dyn.close()
    return dyn, wall


def analyse(path):
    u = mda.Universe(path)
    fields = HydrodynamicFields(u).run()
    density = DensityFluctuations(u, cells=fields.cells).run()
    order = OrientationalOrder(u, direction="velocity", bins=20).run()
    temps = Temperatures(u).run()
    return u, fields, density, order, temps


def figure(fields, density, order, png):
    fig, axes = plt.subplots(2, 3, figsize=(16, 9.5), layout="constrained")
    plots.plot_flow_ratio(fields, ax=axes[0, 0])
    plots.plot_density_moment(density, ax=axes[0, 1])
    plots.plot_order_histogram(order, frames=(0, -1), ax=axes[0, 2])
    plots.plot_flow_field(fields, frame=-1, normal="x", layer="mean", ax=axes[1, 0])
    top = float(np.nanmax(fields.results.density / fields.results.density.mean(
        axis=(1, 2, 3), keepdims=True)))
    plots.plot_density_map(fields, frame=0, normal="x", ax=axes[1, 1], vmax=top)
    plots.plot_density_map(fields, frame=-1, normal="x", ax=axes[1, 2], vmax=top)
    fig.savefig(png, dpi=110)
    plt.close(fig)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true",
                        help="N = 2500 in a 6 L box (same density) instead of 20000 in 12 L")
    parser.add_argument("--collisions", type=float, default=None,
                        help="collisions per needle to run (default 600; 300 with --quick)")
    parser.add_argument("--every", type=float, default=None,
                        help="collisions per needle between frames (default 20; 10 quick)")
    parser.add_argument("--restitution", type=float, default=0.9)
    parser.add_argument("--out", default="dense", help="output prefix (default dense)")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--analyse-only", action="store_true",
                        help="skip the run and analyse an existing <out>.extxyz")
    args = parser.parse_args(argv)

    n, side = (2500, 6.0) if args.quick else (20000, 12.0)
    collisions = args.collisions or (300.0 if args.quick else 600.0)
    every = args.every or (10.0 if args.quick else 20.0)
    if not args.analyse_only:
        dyn, wall = simulate(n, side, args.restitution, collisions, every, args.out,
                             args.seed)
        print(f"N = {n}, box {side:g} L, n L^3 = {n / side**3:.2f}, e = {args.restitution}: "
              f"{dyn.collisions} collisions ({dyn.collisions_per_particle:.0f} per needle) "
              f"in {wall:.0f} s = {dyn.collisions / wall:.0f} collisions/s; "
              f"TC-elastic {dyn.statistics()['tc_elastic']}")

    start = time.perf_counter()
    u, fields, density, order, temps = analyse(f"{args.out}.extxyz")
    print(f"analysis of {len(u.trajectory)} frames through MDAnalysis: "
          f"{time.perf_counter() - start:.1f} s; grid {fields.cells} cells")
    f, d, o, t = fields.results, density.results, order.results, temps.results
    print(f"{'coll/N':>8} {'time':>10} {'S':>8} {'M2/M2(0)':>9} {'<Q>':>8} "
          f"{'T_tr':>10} {'T_rot':>10}")
    for i in range(len(f.S)):
        print(f"{f.collisions_per_particle[i]:8.0f} {f.time[i]:10.4g} {f.S[i]:8.3f} "
              f"{d.ratio[i]:9.3f} {o.mean_Q[i]:8.4f} {t.T_tr[i]:10.4g} {t.T_rot[i]:10.4g}")
    print(f"uncorrelated-gas level of M2/M2(0): {d.ideal / d.second_moment[0]:.3f}")
    figure(fields, density, order, f"{args.out}.png")
    print(f"wrote {args.out}.extxyz and {args.out}.png")


if __name__ == "__main__":
    main()

"""Sonine coefficient a2 of smooth inelastic spheres in the homogeneous cooling state:
event-driven simulation, DSMC, and van Noije & Ernst's first Sonine order.

For each restitution ``e`` (default 0.5, 0.8, 0.9) and each seed, one scene
``sphere_gas(N, phi)`` is run twice from the same velocities: by ``EventDrivenDynamics``
and by ``boltzmann.DSMC`` (Enskog rate, the same law). ``a2 = 3/5 <v^4>/<v^2>^2 - 1`` is
averaged over samples at collisions per particle ``--window`` (after the transient from
the Gaussian start, before clustering: the flow ratio ``S`` and the cell density variance,
each over its value for independent particles in the same cells, ``analysis.flow_ratio`` and
``density_second_moment``, are printed for the event-driven run at the window's end).
Error bars: standard error of the per-seed means over the seeds (independent runs).

van Noije & Ernst, Granular Matter 1, 57 (1998), eq. for the first Sonine order in 3D:
``a2 = 16 (1 - e)(1 - 2 e^2) / (81 - 17 e + 30 e^2 (1 - e))`` (re-derived in
``docs/boltzmann.md``).

The defaults make the table of ``docs/boltzmann.md`` (``phi = 0.01``, 10^4 spheres, 16
seeds, samples at 6..16 collisions per particle: about 2 minutes per ``e`` on one core);
``--phi 0.05`` and ``--phi 0.15`` its density trend. ``--check-formula`` instead checks the
first-order formula by a Monte Carlo evaluation of the linearised Sonine condition
(plain NumPy, independent of the package; about a minute).

``--quick``: 2000 spheres and 4 seeds (6 s on 2026-12-24, warm cache). Writes ``<out>.png``: ``a2``
against ``e``, both solvers' points on the first-order curve.

Run:  python examples/sonine_a2_spheres.py [--quick] [--out sonine_a2_spheres]
                                           [--n 10000] [--seeds 16] [--phi 0.01]
                                           [--restitution 0.5 0.8 0.9] [--check-formula]
"""

import argparse
import time

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ase_needles import EventDrivenDynamics, sphere_gas  # noqa: E402
from ase_needles.analysis import (  # noqa: E402
    density_second_moment,
    flow_ratio,
    grid_shape,
    hydrodynamic_fields,
)
from ase_needles.boltzmann import DSMC  # noqa: E402
from ase_needles.statistics import sonine_coefficient  # noqa: E402
from ase_needles.testing.sonine import sonine_moments  # noqa: E402


def van_noije_ernst(e):
    """First-Sonine-order ``a2`` of smooth inelastic hard spheres in 3D (HCS)."""
    return 16.0 * (1.0 - e) * (1.0 - 2.0 * e * e) / (81.0 - 17.0 * e + 30.0 * e * e * (1.0 - e))


def linear_sonine_a2(e, samples=20_000_000, seed=1, chunk=1_000_000):
    """First-Sonine ``a2`` from Monte Carlo collision moments (3D, smooth rule in NumPy).

    With ``f = phi_M (1 + a2 S2(c^2))`` (``c`` in units of ``sqrt(2T/m)``,
    ``S2(x) = x^2/2 - 5x/2 + 15/8``) the rates ``M_p`` of ``<c1^p + c2^p>`` are linear in
    ``a2``, ``M_p = m_p0 + a2 m_p1``; the scaled state is stationary when ``M4/<c^4> =
    2 M2/<c^2>``, which to first order gives ``a2 = (5 m20 - m40)/(m41 - 5 (m20 + m21))``.
    The four ``m`` are averages over two Maxwellian velocities and a uniform unit ``n`` of
    ``|g . n|`` times the change of ``c^p`` (times ``S2(c1^2) + S2(c2^2)`` for ``m_p1``).
    Also returns ``m21/m20``, exactly 3/16.
    """
    m20, m21, m40, m41 = sonine_moments(e, samples, seed, chunk)
    return (5 * m20 - m40) / (m41 - 5 * (m20 + m21)), m21 / m20


def a2_of(mass, vel):
    return sonine_coefficient(mass * np.sum(vel**2, axis=1), 3)[0]


def event_driven(atoms, e, window):
    dyn = EventDrivenDynamics(atoms, 1.0, restitution=e, progress=False)
    out = []
    for c in window:
        dyn.run_until(collisions_per_particle=c)
        out.append(a2_of(atoms.get_masses(), atoms.get_velocities()))
    cells = grid_shape(atoms.cell.array, len(atoms))
    fields = hydrodynamic_fields(atoms.positions, atoms.get_velocities(), atoms.get_masses(),
                                 atoms.cell.array, cells)
    ideal = (np.prod(cells) - 1) / len(atoms)
    # both relative to an ideal gas of independent particles in the same cells: a flow
    # ratio of about K/N and a density variance of (K - 1)/N come from counting noise alone
    noise = np.prod(cells) / len(atoms)
    return (np.mean(out), flow_ratio(fields) / noise,
            density_second_moment(fields.count) / ideal)


def boltzmann(atoms, e, window, seed):
    gas = DSMC(atoms, restitution=e, seed=seed)
    out = []
    # DSMC runs in time; step in small slices until each collision count is reached
    for c in window:
        while gas.collisions_per_particle < c:
            gas.advance(np.inf, max_candidates=len(atoms) // 4)
        out.append(gas.observables()["a2_tr"])
    return np.mean(out)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="2000 spheres, 4 seeds")
    parser.add_argument("--out", default="sonine_a2_spheres", help="output prefix")
    parser.add_argument("--n", type=int, default=None, help="spheres (default 10000)")
    parser.add_argument("--seeds", type=int, default=None, help="seeds (default 16)")
    parser.add_argument("--phi", type=float, default=0.01)
    parser.add_argument("--check-formula", action="store_true")
    parser.add_argument("--restitution", type=float, nargs="+", default=[0.5, 0.8, 0.9])
    parser.add_argument("--window", type=float, nargs=2, default=[6.0, 16.0],
                        help="collisions per particle: first and last sample")
    args = parser.parse_args(argv)
    args.n = args.n or (2000 if args.quick else 10000)
    args.seeds = args.seeds or (4 if args.quick else 16)
    if args.check_formula:
        for e in args.restitution:
            a2, ratio = linear_sonine_a2(e)
            print(f"e = {e}: linearised Sonine condition by Monte Carlo a2 = {a2:+.4f}, "
                  f"formula {van_noije_ernst(e):+.4f} (m21/m20 = {ratio:.4f}, exact 0.1875)")
        return
    window = np.arange(args.window[0], args.window[1] + 0.5, 1.0)
    print(f"smooth spheres N = {args.n}, phi = {args.phi}, {args.seeds} seeds, a2 averaged "
          f"over collisions per particle {window[0]:g}..{window[-1]:g}")
    print(f"{'e':>5} {'van Noije-Ernst':>16} {'event-driven':>18} {'DSMC':>18} "
          f"{'difference':>18} {'S/ideal':>9} {'var/ideal':>9} {'wall':>6}")
    fig, ax = plt.subplots(figsize=(5.5, 4))
    curve = np.linspace(0.3, 1.0, 200)
    ax.plot(curve, van_noije_ernst(curve), "k-", label="van Noije & Ernst, 1st Sonine")
    ax.axhline(0.0, color="0.7", lw=0.8)
    for e in args.restitution:
        md, ds, flows, fluct = [], [], [], []
        start = time.perf_counter()
        for seed in range(1, args.seeds + 1):
            atoms = sphere_gas(args.n, args.phi, seed=seed)
            ds.append(boltzmann(atoms.copy(), e, window, seed))
            a, s, f = event_driven(atoms, e, window)
            md.append(a)
            flows.append(s)
            fluct.append(f)
        wall = time.perf_counter() - start
        md, ds = np.array(md), np.array(ds)
        se = np.sqrt(len(md))
        diff = md - ds
        print(f"{e:5.2f} {van_noije_ernst(e):+16.4f} {md.mean():+10.4f} +-{md.std(ddof=1) / se:.4f}"
              f" {ds.mean():+10.4f} +-{ds.std(ddof=1) / se:.4f}"
              f" {diff.mean():+10.4f} +-{diff.std(ddof=1) / se:.4f}"
              f" {np.mean(flows):9.4f} {np.mean(fluct):9.3f} {wall:6.0f}", flush=True)
        for x, data, style, name in ((e - 0.005, md, "o", "event-driven"),
                                     (e + 0.005, ds, "s", "DSMC")):
            ax.errorbar(x, data.mean(), data.std(ddof=1) / se, fmt=style, ms=4,
                        color="C0" if name == "DSMC" else "C1",
                        label=name if e == args.restitution[0] else None)
    ax.set(xlabel="restitution e", ylabel="a2", title=f"smooth spheres, phi = {args.phi:g}")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(f"{args.out}.png", dpi=120)
    print(f"wrote {args.out}.png")


if __name__ == "__main__":
    main()

"""Smooth spheres against smooth needles: one-stage (Haff) against two-stage cooling.

Both gases start at ``T_tr = 1`` with restitution ``e = 0.8``: spheres at packing
fraction 0.1 (no rotation: Haff's law ``T = T0/(1 + t/t0)^2``) and needles at
``n L^3 = 0.72`` starting without rotation (``T_rot(0) = 0``: first an exponential approach
to a fixed ``T_tr/T_rot``, then ``E ~ t^-2``). Time is in units of each system's initial
mean free time ``tau0`` (``ase_needles.mean_free_time``), energy in units of its start.
Theory lines: ``theory.haff_temperature`` and ``theory.cooling_curve``.

The lower panel is ``S``, the kinetic energy of the coarse-grained flow over the internal
kinetic energy (cells of about 20 particles, about 1/20 for a structureless gas). It shows
why the spheres leave Haff's law after about 50 mean free times: their box is some 35
mean free paths wide, beyond the size at which the homogeneous cooling state is unstable
(Goldhirsch & Zanetti, PRL 70, 1619 (1993)), so vortices grow (``S`` 0.045 to 0.45
measured), their kinetic energy is not dissipated by collisions, and the energy ends up
2.3 times Haff's at ``t = 1e4 tau0``. The needles at this density stay homogeneous
(``S`` flat at 0.06), as the paper reports, and follow their theory to a few percent.

Writes ``<out>.png`` and prints a table. Wall time (2-core Xeon, one core): 68 s with
other jobs sharing the cores (``--quick``: smaller systems, 7 s on 2026-12-24 at a load
of 5-7), plus numba compilation on the first run.

Run:  python examples/needles_vs_spheres.py [--quick] [--energy 1e-5] [--out needles_vs_spheres]
"""

import argparse

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ase_needles import (  # noqa: E402
    EventDrivenDynamics,
    mean_free_time,
    needle_gas,
    sphere_gas,
    theory,
)
from ase_needles.analysis import (  # noqa: E402
    flow_ratio,
    grid_shape,
    hydrodynamic_fields,
    rotational_energy,
    translational_energy,
)


def flow_to_heat(atoms):
    """``S``: kinetic energy of the coarse-grained flow over the internal kinetic energy
    (cells of about 20 particles; a structureless gas gives about 1/20)."""
    cells = grid_shape(atoms.cell[:], len(atoms))
    return flow_ratio(hydrodynamic_fields(atoms.positions, atoms.get_velocities(),
                                          atoms.get_masses(), atoms.cell[:], cells))


def cool(atoms, restitution, energy_ratio):
    """Log-sampled cooling run: times, energies relative to the start, and ``S``."""
    tau0 = mean_free_time(atoms)
    dyn = EventDrivenDynamics(atoms, 0.01 * tau0, restitution=restitution, progress=True)
    e0 = dyn.initial_energy
    samples = []
    dyn.attach(lambda: samples.append(
        (dyn.get_time(), (translational_energy(atoms) + rotational_energy(atoms)) / e0,
         flow_to_heat(atoms))))
    dyn.run_log(energy_ratio=energy_ratio, samples_per_decade=8)
    t, energy, flow = np.array(samples).T
    return t, energy, flow, tau0, dyn.collisions


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--energy", type=float, default=1e-5,
                        help="stop when E/E0 falls below this (default 1e-5)")
    parser.add_argument("--out", default="needles_vs_spheres")
    args = parser.parse_args(argv)
    e, phi, density = 0.8, 0.1, 0.72
    n_spheres, n_needles = (2000, 1000) if args.quick else (8000, 4000)

    spheres = sphere_gas(n_spheres, phi, seed=1)
    ts, es, fs, tau_s, cs = cool(spheres, e, args.energy)
    needles = needle_gas(n_needles, density, rot_temperature=0.0, seed=1)
    tn, en, fn, tau_n, cn = cool(needles, e, args.energy)

    line = np.logspace(-2, np.log10(max(ts[-1] / tau_s, tn[-1] / tau_n) * 2), 300)
    haff = theory.haff_temperature(line * tau_s, restitution=e, packing_fraction=phi)
    th_tr, th_rot = theory.cooling_curve(line * tau_n, restitution=e, density=density,
                                         T_tr0=1.0, T_rot0=0.0)
    needle_line = (1.5 * th_tr + th_rot) / 1.5

    print(f"spheres: N = {n_spheres}, phi = {phi}, tau0 = {tau_s:.4g}, {cs} collisions")
    print(f"needles: N = {n_needles}, n L^3 = {density}, tau0 = {tau_n:.4g}, {cn} collisions")
    print(f"{'t/tau0':>10} {'spheres sim':>12} {'Haff':>10} {'S':>7} {'needles sim':>12} "
          f"{'theory':>10} {'S':>7}")
    for x in np.logspace(-1, np.log10(min(ts[-1] / tau_s, tn[-1] / tau_n)), 12):
        s_sim = np.interp(x, ts / tau_s, es)
        n_sim = np.interp(x, tn / tau_n, en)
        s_th = float(theory.haff_temperature(x * tau_s, restitution=e, packing_fraction=phi))
        a, b = theory.cooling_curve([x * tau_n], restitution=e, density=density, T_tr0=1.0,
                                    T_rot0=0.0)
        print(f"{x:10.4g} {s_sim:12.5g} {s_th:10.5g} {np.interp(x, ts / tau_s, fs):7.3f} "
              f"{n_sim:12.5g} {(1.5 * a[0] + b[0]) / 1.5:10.5g} "
              f"{np.interp(x, tn / tau_n, fn):7.3f}")

    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(6.4, 7.2), sharex=True,
                                  gridspec_kw={"height_ratios": [3, 1.5]})
    ax.loglog(line, haff, "-", color="C0", label="spheres: Haff's law")
    ax.loglog(ts[1:] / tau_s, es[1:], "o", ms=4, mfc="none", color="C0",
              label=rf"spheres, N = {n_spheres}, $\phi$ = {phi}")
    ax.loglog(line, needle_line, "-", color="C3", label="needles: two-temperature theory")
    ax.loglog(tn[1:] / tau_n, en[1:], "s", ms=4, mfc="none", color="C3",
              label=rf"needles, N = {n_needles}, $nL^3$ = {density}, $T_{{rot}}(0)=0$")
    ax.set_ylabel(r"kinetic energy $E / E_0$")
    ax.set_ylim(args.energy / 3, 2)
    ax.set_title(f"smooth inelastic spheres and needles, e = {e}", fontsize=10)
    ax.legend(fontsize=8)
    ax2.loglog(ts / tau_s, fs, "o", ms=4, mfc="none", color="C0", label="spheres")
    ax2.loglog(tn / tau_n, fn, "s", ms=4, mfc="none", color="C3", label="needles")
    ax2.set_ylabel("flow / internal\nkinetic energy $S$")
    ax2.set_xlabel(r"time $t / \tau_0$ (initial mean free time of each gas)")
    ax2.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(f"{args.out}.png", dpi=120)
    print(f"wrote {args.out}.png")


if __name__ == "__main__":
    main()

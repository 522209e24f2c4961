"""A gas between a hot and a cold thermal wall: the steady density and temperature
profiles (``docs/walls.md``).

Elastic spheres (packing fraction 0.03) and elastic needles (``n L^3 = 0.2``), each in a
cube periodic along x and y and closed along z by a thermal wall at ``T = 2`` (``z = 0``)
and one at ``T = 0.5`` (``z = L``). After a relaxation the profiles are pooled over the
samples (``analysis.WallProfiles.live``): the temperature falls from near the hot wall's
to near the cold wall's, with a jump at each wall (the gas next to a thermal wall is not
at the wall's temperature: the Knudsen layer), and the density rises towards the cold
wall so that the pressure stays the same across the gas (the gas is at rest: the normal
stress is uniform). For the spheres that pressure is Enskog's,
``p = n T (1 + 4 phi g(sigma))`` with the local packing fraction (Carnahan-Starling
``g``, ``theory.contact_value``): the table gives it relative to its mean, and the kinetic
part ``n T`` alone. Infinitely thin needles have the ideal equation of state (a contact's
impulse is along u1 x u2, to which the centres' separation is perpendicular at contact,
so the collisional virial vanishes), so ``n T`` is their pressure, up to the anisotropy
of the velocities that a heat flux brings at these Knudsen numbers (box ~ 3 mean free
paths). The slabs at the walls hold the layer no centre reaches (a radius, or
``L |u_z| / 2``), so their density over the slab's volume is lower.
Writes ``<out>.png`` (``docs/walls_profiles.png``) and prints the profiles. Wall time:
``--quick`` 38 s on 2026-12-24 at a load of 5-7 (the full run was 25 s with an older
engine on a quieter machine), plus numba compilation on the first run.

Run:  python examples/hot_cold_walls.py [--quick] [--out walls_profiles]
"""

import argparse

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ase_needles import (  # noqa: E402
    EventDrivenDynamics,
    ThermalWall,
    needle_gas,
    sphere_gas,
    theory,
)
from ase_needles.analysis import WallProfiles  # noqa: E402

HOT, COLD = 2.0, 0.5
BINS = 10


def profiles(atoms, relax, samples, dt, seed):
    walls = {"z": (ThermalWall(HOT, seed=seed), ThermalWall(COLD, seed=seed + 1))}
    dyn = EventDrivenDynamics(atoms, relax, restitution=1.0, walls=walls, progress=False)
    dyn.run(1)
    dyn.dt = dt
    live = WallProfiles.live(atoms, axis="z", bins=BINS)
    dyn.attach(live, interval=1)
    dyn.run(samples)
    return live.results, dyn


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--out", default="walls_profiles")
    args = parser.parse_args(argv)
    scale = 0.25 if args.quick else 1.0
    scenes = {
        "spheres, phi = 0.03": sphere_gas(600, 0.03, seed=1, pbc=(True, True, False)),
        "needles, n L^3 = 0.2": needle_gas(400, 0.2, seed=1, pbc=(True, True, False)),
    }
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.6))
    for (name, atoms), colour in zip(scenes.items(), ("C0", "C1"), strict=True):
        side = atoms.cell[2, 2]
        r, dyn = profiles(atoms, 300.0, int(1200 * scale), 0.5, seed=7)
        z = r.centres / side
        t = r.temperature_mean
        n = r.density_mean
        pressure = n * t
        if "spheres" in name:
            phi = n * np.pi / 6.0  # diameter 1
            pressure = pressure * (1.0 + 4.0 * phi * theory.contact_value(phi))
        print(f"# {name}: {len(atoms)} particles, box {side:.3f}, "
              f"{dyn.collisions} collisions, {dyn.statistics()['wall_collisions']} wall "
              f"contacts in the run")
        print("#  z/L    n        T_tr    T_rot   nT/<nT>  p/<p>")
        inner = slice(1, BINS - 1)  # the slabs at the walls hold an excluded layer
        for k in range(BINS):
            print(f"  {z[k]:.3f}  {n[k]:.5f}  {t[k]:.4f}  {r.rot_temperature_mean[k]:.4f}"
                  f"  {n[k] * t[k] / np.mean(n[inner] * t[inner]):.4f}"
                  f"   {pressure[k] / pressure[inner].mean():.4f}")
        axes[0].plot(z, t, "o-", color=colour, label=f"{name}: T_tr")
        if np.isfinite(r.rot_temperature_mean).any():
            axes[0].plot(z, r.rot_temperature_mean, "s--", color=colour, mfc="none",
                         label=f"{name}: T_rot")
        axes[1].plot(z, n / n.mean(), "o-", color=colour, label=name)
        axes[2].plot(z, pressure / pressure[1:-1].mean(), "o-", color=colour,
                     label=name + (": Enskog p" if "spheres" in name else ": n T"))
    axes[0].axhline(HOT, color="0.6", lw=0.8)
    axes[0].axhline(COLD, color="0.6", lw=0.8)
    axes[0].set_ylabel("temperature")
    axes[1].set_ylabel("n / <n>")
    axes[2].set_ylabel("pressure / interior mean")
    axes[2].set_ylim(0.8, 1.2)
    for ax in axes:
        ax.set_xlabel("z / L (hot wall at 0, cold at 1)")
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(f"{args.out}.png", dpi=120)
    print(f"wrote {args.out}.png")


if __name__ == "__main__":
    main()

"""Sheared needles: nematic order, alignment angle and viscosity against shear rate and
density, beside hard spheres at the same collision frequency.

Elastic smooth needles (``needle_gas``, ``k = 6``) in uniform shear flow
(``EventDrivenDynamics(..., shear_rate=a)``: Lees-Edwards boundaries, flow along x,
gradient along y) at densities ``n L^3`` (``--densities``) and reduced shear rates
``a* = a / omega`` (``--rates``), ``omega`` the needles' collision frequency at ``T = 1``
(``theory.collision_frequency``, exact for thin elastic needles at rest).

**Why elastic needles with a thermostat.** Hard particles have no energy scale. An
inelastic gas in steady shear settles where viscous heating balances the collisional
loss, and that fixes ``a*`` by the restitution alone (for spheres
``theory_shear.usf_reduced_shear_rate(e)``): at a given ``e``, changing ``a`` changes the
temperature, not ``a*``, so ``S`` does not depend on ``a``. To put ``S`` against the shear
rate the heat must be taken out instead: the runs are elastic and
``rheology.ShearThermostat`` rescales the peculiar velocities (about the flow) and the
angular velocities (keeping their total: no torque) to ``T_tr = T_rot = 1`` every
``0.025 / a*^2`` mean free times (at most 2; the gas heats by 1 to 4 % between calls,
``(2/5) eta* a*^2`` per mean free time for needles, ``(2/3) eta* a*^2`` for spheres),
``a*`` then being set by ``a`` alone. The table gives the measured mean temperature and
the ``a*`` at it; the viscosity is reported as ``eta* = eta omega(T) / (n T)`` at the
measured ``T``, which hard-particle scaling makes independent of ``T``.

**Measured.** Over ``--blocks`` blocks of each run after ``--burn`` mean free times:

- ``Q = (3 <u u> - 1)/2`` averaged over samples every 0.1 mean free time; ``S``, the
  director and its angle to the flow (``rheology.order_statistics``; positive towards
  the gradient, ``+45`` the extensional axis). Error bars from the spread of the block
  means of all seeds (independent stretches of independent runs, each block tens of
  mean free times, much longer than the orientational correlation time); ``S_noise`` is
  the ``S`` that noise of the measured size alone would give, ``2.07`` times the
  standard error of ``Q_xy`` (``rheology.isotropic_order_mean``'s Gaussian ensemble).
- The pressure tensor ``P = (int sum m c c dt + Delta W) / (V t)``: the kinetic part by
  the trapezoid rule over the samples (the value just after each rescaling taken as the
  start of the next interval), the collisional part from the engine's exact
  ``dyn.collision_virial``; ``eta = -(P_xy + P_yx)/(2 a)``
  (``rheology.shear_viscosity``), errors from the blocks. ``eta_heat`` is the same from
  the thermostat's heat, ``heat / t = -a V (P^k_xy + P^c_yx)`` (the energy balance of
  ``docs/lees_edwards.md``), an independent check of the stress.
- The angle of the kinetic pressure tensor's major axis in the flow-gradient plane, the
  needles' mean spin ``<w_z>`` over the flow's rotation ``-a/2`` (half its vorticity;
  the thermostat leaves the mean spin to the collisions), and the collision frequency
  measured over the theory's.

**Spheres at the same collision frequency.** For each density, elastic smooth spheres
at the same number density ``n``, mass and temperature, with the diameter ``sigma``
solving ``theory.enskog_collision_frequency(1, phi = pi n sigma^3 / 6, sigma) = omega``
(Enskog's rate with the Carnahan-Starling contact value), are sheared at the same
``a`` with the same thermostat: the same ``n``, ``T``, ``a`` and ``omega``, so the
ratio of viscosities is that of the momentum each collision carries. Their Enskog
viscosity (``theory_shear.enskog_viscosity``, the Newtonian limit ``a* -> 0``) is
beside them; at finite ``a*`` hard spheres shear-thin (``docs/shear.md``).

**Theory.** In the Newtonian limit ``a* -> 0`` the only symmetric traceless tensor of
first order in the velocity gradient is the strain rate ``E``, so ``Q`` and the traceless
``P`` are proportional to it: ``S -> 0`` linearly in ``a*`` and the director and the
pressure's major axis tend to ``+-45`` degrees, the sign being that of the coefficient,
which only the simulation gives. No theory of the needles' viscosity is implemented (no
Chapman-Enskog solution for needles): their ``eta*`` is measured only.

``--quick`` (500 needles, 2000 spheres, ``n L^3 = 0.5, 2, 6``, ``a* = 0.15, 0.3``, two
seeds of 5 blocks of 12 mean free times): about a minute of CPU (58 s measured; 4 min 47 s
of wall time on the shared machine at load 11-13). The full run (defaults): 9.7 min of
CPU. Writes ``<out>.png``; results of both in ``docs/shear.md``, "Sheared needles".

Run:  python examples/sheared_needles.py [--quick] [--n 1000] [--spheres 2000]
          [--densities 0.5 2 8] [--rates 0.1 0.2 0.3 0.45] [--seeds 2]
          [--blocks 5] [--block-time 40] [--burn 10] [--out sheared_needles]
"""

import argparse
import math
import time

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from scipy.optimize import brentq  # noqa: E402
from tqdm.auto import tqdm  # noqa: E402

from ase_needles import (  # noqa: E402
    EventDrivenDynamics,
    add_shear_profile,
    needle_gas,
    sphere_gas,
    theory,
    theory_shear,
)
from ase_needles.rheology import (  # noqa: E402
    ShearThermostat,
    isotropic_order_mean,
    kinetic_stress,
    nematic_tensor,
    order_statistics,
    shear_viscosity,
)

#: samples per mean free time
SAMPLES_PER_TAU = 10
#: temperature rise allowed between two rescalings (a fraction of T)
HEATING_PER_CALL = 0.025
#: the S of Gaussian noise of standard deviation 1 on Q's off-diagonal components, per
#: isotropic_order_mean (whose ensemble has s^2 = 3/20 for one axis)
NOISE_S = isotropic_order_mean(1) / math.sqrt(3.0 / 20.0)


def needle_frequency(density, T=1.0):
    """Collisions per needle per unit time (``theory.collision_frequency``, ``k = 6``)."""
    return theory.collision_frequency(T, T, density=density)


def matched_sphere(density, omega):
    """``(diameter, packing fraction)`` of spheres at number density ``density`` whose
    Enskog collision frequency at ``T = 1`` is ``omega``."""
    def mismatch(sigma):
        phi = math.pi * density * sigma**3 / 6.0
        return theory.enskog_collision_frequency(1.0, packing_fraction=phi,
                                                 diameter=sigma) - omega

    sigma = brentq(mismatch, 1e-3, (0.45 * 6.0 / (math.pi * density)) ** (1 / 3),
                   xtol=1e-14)
    return sigma, math.pi * density * sigma**3 / 6.0


class Sampler:
    """Samples of one run: the kinetic stress integrated by the trapezoid rule, and
    ``Q`` for needles. ``before`` is attached ahead of the thermostat at every sample,
    ``after`` behind it at the thermostat's samples: an interval starts from the state
    after the rescaling."""

    def __init__(self, dyn, shear_rate):
        self.dyn, self.a = dyn, shear_rate
        self.needles = "axis" in dyn.atoms.arrays
        self.after()
        self.reset()

    def _kinetic(self):
        g = self.dyn.atoms
        return kinetic_stress(g.get_masses(), g.get_velocities(), 1.0,
                              positions=g.positions, lattice=g.cell, shear_rate=self.a)

    def reset(self):
        self.integral = np.zeros((3, 3))
        self.Q = np.zeros((3, 3))
        self.spin = 0.0
        self.samples = 0

    def before(self):
        k, t = self._kinetic(), self.dyn.get_time()
        self.integral += 0.5 * (t - self.time) * (self.last + k)
        self.last, self.time = k, t
        self.samples += 1
        if self.needles:
            g = self.dyn.atoms
            self.Q += nematic_tensor(g.arrays["axis"])
            self.spin += float(np.mean(g.arrays["angular_velocity"][:, 2]))

    def after(self):
        self.last, self.time = self._kinetic(), self.dyn.get_time()


def run(atoms, density, reduced_rate, blocks, block_time, burn, label):
    """One sheared, thermostatted run; per block: ``Q`` (needles), ``P``, and the rest."""
    omega = needle_frequency(density)
    tau = 1.0 / omega
    a = reduced_rate * omega
    n_atoms = len(atoms)
    add_shear_profile(atoms, a)
    dt = tau / SAMPLES_PER_TAU
    dyn = EventDrivenDynamics(atoms, dt, restitution=1.0, shear_rate=a, progress=False)
    interval = min(2.0, HEATING_PER_CALL / reduced_rate**2)  # mean free times
    every = max(1, int(round(interval * SAMPLES_PER_TAU)))
    thermostat = ShearThermostat(dyn, 1.0)
    sampler = Sampler(dyn, a)
    dyn.attach(sampler.before, interval=1)
    dyn.attach(thermostat, interval=every)
    dyn.attach(sampler.after, interval=every)
    per_block = int(round(block_time * SAMPLES_PER_TAU))
    # whole thermostat periods per block, so that each block holds the same sawtooth
    per_block = max(every, per_block - per_block % every)
    dyn.run(int(round(burn * SAMPLES_PER_TAU / every)) * every)
    volume = atoms.get_volume()
    out = []
    for _ in range(blocks):
        sampler.reset()
        w0, t0, c0, h0 = dyn.collision_virial, dyn.get_time(), dyn.collisions, thermostat.heat
        dyn.run(per_block)
        span = dyn.get_time() - t0
        kin = sampler.integral / (volume * span)
        coll = (dyn.collision_virial - w0) / (volume * span)
        heat = (thermostat.heat - h0) / span
        out.append({"P": kin + coll, "Pk": kin, "Pc": coll,
                    "Q": sampler.Q / max(sampler.samples, 1),
                    "spin": sampler.spin / max(sampler.samples, 1),
                    "T": float(np.trace(kin)) / (3.0 * n_atoms / volume),
                    "frequency": 2.0 * (dyn.collisions - c0) / n_atoms / span,
                    "eta_heat": heat / (a * a * volume)})
    return {"blocks": out, "a": a, "omega": omega, "every": every * dt / tau,
            "collisions": dyn.collisions, "label": label}


def pool(runs, needles):
    """Means and standard errors over the blocks of all seeds."""
    blocks = [b for r in runs for b in r["blocks"]]
    a, omega = runs[0]["a"], runs[0]["omega"]
    m = len(blocks)

    def mean_se(values):
        x = np.asarray(values, dtype=float)
        return float(x.mean()), float(x.std(ddof=1) / math.sqrt(len(x)))

    T, T_se = mean_se([b["T"] for b in blocks])
    P = np.array([b["P"] for b in blocks])
    etas = shear_viscosity(P, a)
    eta, eta_se = mean_se(etas)
    eta_k, _ = mean_se(shear_viscosity(np.array([b["Pk"] for b in blocks]), a))
    eta_h, eta_h_se = mean_se([b["eta_heat"] for b in blocks])
    Pk = np.mean([b["Pk"] for b in blocks], axis=0)
    angle_P = 0.5 * math.degrees(math.atan2(2.0 * Pk[0, 1], Pk[0, 0] - Pk[1, 1]))
    freq, freq_se = mean_se([b["frequency"] for b in blocks])
    omega_T = omega * math.sqrt(T)  # hard particles: omega grows as sqrt(T)
    out = {"a": a, "omega": omega, "T": T, "T_se": T_se, "a_star_T": a / omega_T,
           "eta": eta, "eta_se": eta_se, "eta_kinetic": eta_k, "eta_heat": eta_h,
           "eta_heat_se": eta_h_se, "angle_P": angle_P, "frequency": freq / omega_T,
           "frequency_se": freq_se / omega_T, "blocks": m,
           "every": runs[0]["every"], "collisions": sum(r["collisions"] for r in runs)}
    if needles:
        stats = order_statistics([b["Q"] for b in blocks])
        qxy = np.array([b["Q"][0, 1] for b in blocks])
        out.update(S=stats["S"], S_se=stats["S_error"], angle=stats["angle"],
                   angle_se=stats["angle_error"],
                   S_noise=NOISE_S * float(qxy.std(ddof=1)) / math.sqrt(m),
                   spin=mean_se([b["spin"] / (-0.5 * a) for b in blocks]))
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--n", type=int, default=None, help="needles (default 1000)")
    parser.add_argument("--spheres", type=int, default=2000, help="spheres")
    parser.add_argument("--densities", type=float, nargs="+", default=None,
                        help="n L^3 (default 0.5 2 8)")
    parser.add_argument("--rates", type=float, nargs="+", default=None,
                        help="a / omega (default 0.1 0.2 0.3 0.45)")
    parser.add_argument("--seeds", type=int, default=None, help="default 2")
    parser.add_argument("--blocks", type=int, default=5, help="blocks per run")
    parser.add_argument("--block-time", type=float, default=None,
                        help="mean free times per block (default 40)")
    parser.add_argument("--burn", type=float, default=10.0, help="mean free times")
    parser.add_argument("--out", default="sheared_needles")
    args = parser.parse_args(argv)
    quick = args.quick
    args.n = args.n or (500 if quick else 1000)
    args.densities = args.densities or ([0.5, 2.0, 6.0] if quick else [0.5, 2.0, 8.0])
    args.rates = args.rates or ([0.15, 0.3] if quick else [0.1, 0.2, 0.3, 0.45])
    args.seeds = args.seeds or 2
    args.block_time = args.block_time or (12.0 if quick else 40.0)
    for name in ("n", "spheres", "seeds", "blocks"):
        if getattr(args, name) < 1:
            raise ValueError(f"--{name} must be a positive integer")
    if min(args.densities) <= 0 or min(args.rates) <= 0:
        raise ValueError("--densities and --rates must be positive")
    start = time.perf_counter()
    jobs = [(d, r, s) for d in args.densities for r in args.rates
            for s in range(1, args.seeds + 1)]
    needle_runs, sphere_runs = {}, {}
    spheres = {d: matched_sphere(d, needle_frequency(d)) for d in args.densities}
    for d, r, s in tqdm(jobs, desc="runs", unit="point"):
        gas = needle_gas(args.n, d, seed=s)
        needle_runs.setdefault((d, r), []).append(
            run(gas, d, r, args.blocks, args.block_time, args.burn, "needles"))
        sigma, phi = spheres[d]
        gas = sphere_gas(args.spheres, phi, diameter=sigma, seed=s)
        sphere_runs.setdefault((d, r), []).append(
            run(gas, d, r, args.blocks, args.block_time, args.burn, "spheres"))
    rows = []
    for d in args.densities:
        sigma, phi = spheres[d]
        enskog = theory_shear.enskog_viscosity(1.0, packing_fraction=phi, diameter=sigma)
        for r in args.rates:
            nd = pool(needle_runs[(d, r)], True)
            sp = pool(sphere_runs[(d, r)], False)
            rows.append((d, r, sigma, phi, enskog, nd, sp))
    elapsed = time.perf_counter() - start
    report(args, rows, elapsed)
    figure(args, rows)
    print(f"wrote {args.out}.png ({time.perf_counter() - start:.0f} s)")


def report(args, rows, elapsed):
    n_needle = sum(nd["collisions"] for *_, nd, _ in rows)
    n_sphere = sum(sp["collisions"] for *_, sp in rows)
    print(f"\n{args.n} elastic needles (k = 6) and {args.spheres} elastic spheres, T held "
          f"at 1 by ShearThermostat; {args.seeds} seeds x {args.blocks} blocks of "
          f"{args.block_time:g} mean free times after {args.burn:g}; {n_needle} needle "
          f"and {n_sphere} sphere collisions in {elapsed:.0f} s\n")
    print("Needles (errors: standard errors over the blocks of all seeds):\n")
    print("| n L^3 | a* | T | a* at T | S | S_noise | angle (deg) | P^k axis (deg) | "
          "<w_z>/(-a/2) | eta* | eta*_heat | collisional share | omega / theory |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for d, r, _, _, _, nd, _ in rows:
        scale = nd["omega"] * math.sqrt(nd["T"]) / (d * nd["T"])  # eta* = eta omega/(nT)
        print(f"| {d:g} | {r:g} | {nd['T']:.4f} | {nd['a_star_T']:.4f} | "
              f"{nd['S']:.4f} +- {nd['S_se']:.4f} | {nd['S_noise']:.4f} | "
              f"{nd['angle']:+.1f} +- {nd['angle_se']:.1f} | {nd['angle_P']:+.1f} | "
              f"{nd['spin'][0]:.3f} +- {nd['spin'][1]:.3f} | "
              f"{nd['eta'] * scale:.4f} +- {nd['eta_se'] * scale:.4f} | "
              f"{nd['eta_heat'] * scale:.4f} +- {nd['eta_heat_se'] * scale:.4f} | "
              f"{1 - nd['eta_kinetic'] / nd['eta']:.3f} | "
              f"{nd['frequency']:.4f} +- {nd['frequency_se']:.4f} |")
    print("\nSpheres at the same n, T, a and collision frequency (Enskog: eta at a* -> 0):\n")
    print("| n L^3 | sigma / L | phi | a* | T | eta* | eta*_heat | Enskog eta* | "
          "eta / Enskog | collisional share | omega / Enskog | eta_needles / eta_spheres |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for d, r, sigma, phi, enskog, nd, sp in rows:
        scale = sp["omega"] * math.sqrt(sp["T"]) / (d * sp["T"])
        # Enskog's eta grows as sqrt(T) too
        ens = enskog * math.sqrt(sp["T"])
        ratio = nd["eta"] / sp["eta"]
        ratio_se = ratio * math.hypot(nd["eta_se"] / nd["eta"], sp["eta_se"] / sp["eta"])
        print(f"| {d:g} | {sigma:.4f} | {phi:.4f} | {r:g} | {sp['T']:.4f} | "
              f"{sp['eta'] * scale:.4f} +- {sp['eta_se'] * scale:.4f} | "
              f"{sp['eta_heat'] * scale:.4f} +- {sp['eta_heat_se'] * scale:.4f} | "
              f"{ens * scale:.4f} | {sp['eta'] / ens:.4f} +- {sp['eta_se'] / ens:.4f} | "
              f"{1 - sp['eta_kinetic'] / sp['eta']:.3f} | "
              f"{sp['frequency']:.4f} +- {sp['frequency_se']:.4f} | "
              f"{ratio:.4f} +- {ratio_se:.4f} |")


def figure(args, rows):
    fig, axes = plt.subplots(2, 2, figsize=(10, 8))
    ax_s, ax_a, ax_e, ax_r = axes.ravel()
    for i, d in enumerate(args.densities):
        mine = [row for row in rows if row[0] == d]
        rates = np.array([row[1] for row in mine])
        nd = [row[5] for row in mine]
        sp = [row[6] for row in mine]
        color = f"C{i}"
        ax_s.errorbar(rates, [x["S"] for x in nd], [x["S_se"] for x in nd], fmt="o-",
                      color=color, capsize=3, label=f"n L^3 = {d:g}")
        ax_s.plot(rates, [x["S_noise"] for x in nd], ":", color=color, lw=0.8)
        ax_a.errorbar(rates, [x["angle"] for x in nd], [x["angle_se"] for x in nd],
                      fmt="o-", color=color, capsize=3, label=f"director, n L^3 = {d:g}")
        ax_a.plot(rates, [x["angle_P"] for x in nd], "x--", color=color, lw=0.8,
                  label=f"P^k major axis, n L^3 = {d:g}")

        def star(x, d=d):
            return x["omega"] * math.sqrt(x["T"]) / (d * x["T"])

        ax_e.errorbar(rates, [x["eta"] * star(x) for x in nd],
                      [x["eta_se"] * star(x) for x in nd], fmt="o-", color=color,
                      capsize=3, label=f"needles, n L^3 = {d:g}")
        ax_e.errorbar(rates, [x["eta"] * star(x) for x in sp],
                      [x["eta_se"] * star(x) for x in sp], fmt="s--", color=color,
                      mfc="none", capsize=3, label=f"spheres, phi = {mine[0][3]:.3f}")
        enskog = mine[0][4] * mine[0][5]["omega"] / d  # eta* of Enskog at T = 1
        ax_e.plot([0.0], [enskog], "*", color=color, ms=10)
    for j, r in enumerate(args.rates):
        mine = [row for row in rows if row[1] == r]
        dens = np.array([row[0] for row in mine])
        ratio = np.array([row[5]["eta"] / row[6]["eta"] for row in mine])
        err = ratio * np.hypot([row[5]["eta_se"] / row[5]["eta"] for row in mine],
                               [row[6]["eta_se"] / row[6]["eta"] for row in mine])
        ax_r.errorbar(dens, ratio, err, fmt="o-", color=f"C{j}", capsize=3,
                      label=f"a* = {r:g}")
    ax_s.axhline(0.0, color="0.7", lw=0.6)
    ax_s.set(xlabel="a* = a / omega", ylabel="S", xlim=(0, None),
             title="nematic order (dotted: S of the noise alone)")
    ax_a.axhline(45.0, color="0.7", lw=0.6)
    ax_a.axhline(-45.0, color="0.7", lw=0.6)
    ax_a.axhline(0.0, color="0.7", lw=0.6)
    ax_a.set(xlabel="a* = a / omega", ylabel="angle to the flow (degrees)", xlim=(0, None),
             ylim=(-50, 50), title="director (o) and kinetic pressure axis (x)")
    ax_e.set(xlabel="a* = a / omega", ylabel="eta* = eta omega / (n T)", xlim=(-0.02, None),
             title="viscosity (stars: Enskog, spheres, a* -> 0)")
    ax_r.axhline(1.0, color="0.7", lw=0.6)
    ax_r.set(xlabel="n L^3", ylabel="eta_needles / eta_spheres", xscale="log",
             title="needles over spheres at the same collision frequency")
    ax_r.set_xticks(args.densities, [f"{d:g}" for d in args.densities])
    ax_r.minorticks_off()
    for ax in (ax_s, ax_a, ax_r):
        ax.legend(fontsize=7)
    ax_e.legend(fontsize=7, loc="upper right")  # the Enskog stars are at a* = 0
    fig.suptitle(f"elastic sheared needles, T held at 1 ({args.n} needles, "
                 f"{args.seeds} seeds)")
    fig.tight_layout()
    fig.savefig(f"{args.out}.png", dpi=120)


if __name__ == "__main__":
    main()

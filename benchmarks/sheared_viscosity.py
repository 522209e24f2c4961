"""Shear viscosity of elastic hard spheres under Lees-Edwards boundaries, against Enskog.

Elastic spheres in uniform shear flow at a small reduced shear rate ``a* = a / nu_0``
(``nu_0 = (16/5) n sigma^2 sqrt(pi T/m)``), kept at ``T = 1`` by rescaling the peculiar
velocities (about ``u_x = a (y - L_y/2)``) at every thermostat interval
(``rheology.ShearThermostat`` attached to ``EventDrivenDynamics``; after each rescaling
the dynamics rebuilds its engine, which predicts afresh). The pressure tensor
is measured as ``P = (int sum m c c dt + Delta W) / (V t)`` over blocks (the kinetic
part by the trapezoid rule on samples, the collisional part from the engine's exact
``collision_virial`` W), and ``eta = -(P_xy + P_yx) / (2 a)``, with the standard error
over blocks pooled over seeds (``docs/lees_edwards.md``).

The reference is Enskog's viscosity with the converged Sonine factor; ``--theory`` names
a file holding the shear-theory module (``theory_shear.py`` of the shear-theory branch)
if the package does not have it yet.

Run:  python benchmarks/sheared_viscosity.py [--phi 0.05,0.1] [--n 4000] [--time 3000]
                                             [--seeds 3] [--reduced-rate 0.05] [--quick]
"""

import argparse
import importlib.util
import math
import time

import numpy as np
from tqdm.auto import tqdm

from ase_needles import EventDrivenDynamics, add_shear_profile, sphere_gas
from ase_needles.rheology import ShearThermostat, kinetic_stress, shear_viscosity


def theory_module(path):
    try:
        from ase_needles import theory_shear
        return theory_shear
    except ImportError:
        spec = importlib.util.spec_from_file_location("theory_shear", path)
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        return mod


def run(n, phi, seed, reduced_rate, duration, equilibrate, sample=0.05, thermostat=0.5,
        blocks=10):
    atoms = sphere_gas(n, phi, seed=seed)
    volume = atoms.get_volume()
    density = n / volume
    nu0 = 16.0 / 5.0 * density * math.sqrt(math.pi)
    a = reduced_rate * nu0
    add_shear_profile(atoms, a)
    dyn = EventDrivenDynamics(atoms, sample, restitution=1.0, shear_rate=a,
                              collision_time=0.0, progress=False)
    per_thermostat = int(round(thermostat / sample))
    state = {}

    def kinetic():
        # sum m c c of the peculiar velocities about u_x = a (y - L_y/2)
        return kinetic_stress(atoms.get_masses(), atoms.get_velocities(), 1.0,
                              positions=atoms.positions, lattice=atoms.cell, shear_rate=a)

    def before():
        # the trapezoid rule from the state after the last rescaling
        k, t = kinetic(), dyn.get_time()
        state["integral"] += 0.5 * (t - state["t"]) * (state["k"] + k)
        state["k"], state["t"] = k, t

    def after():
        state["k"], state["t"] = kinetic(), dyn.get_time()

    after()
    state["integral"] = np.zeros((3, 3))
    dyn.attach(before, interval=1)
    dyn.attach(ShearThermostat(dyn, 1.0), interval=per_thermostat)
    dyn.attach(after, interval=per_thermostat)
    dyn.run(int(round(equilibrate / sample)))
    block_len = int(round(duration / sample)) // blocks
    results = []
    for _ in range(blocks):
        state["integral"] = np.zeros((3, 3))
        w0, t0 = dyn.collision_virial, dyn.get_time()
        dyn.run(block_len)
        P = (state["integral"] + dyn.collision_virial - w0) / (volume * (dyn.get_time() - t0))
        results.append(shear_viscosity(P, a))
    return np.array(results), a, dyn.collisions


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--phi", default="0.05,0.1")
    parser.add_argument("--n", type=int, default=4000)
    parser.add_argument("--time", type=float, default=3000.0)
    parser.add_argument("--equilibrate", type=float, default=50.0)
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--reduced-rate", type=float, default=0.05)
    parser.add_argument("--theory", default="theory_shear.py")
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args(argv)
    if args.quick:
        args.n, args.time, args.seeds = 1000, 300.0, 2
    ts = theory_module(args.theory)
    for phi in (float(x) for x in args.phi.split(",")):
        etas, t0 = [], time.time()
        for seed in tqdm(range(args.seeds), desc=f"phi={phi}", leave=False):
            eta, a, ncoll = run(args.n, phi, seed, args.reduced_rate, args.time,
                                args.equilibrate)
            etas.append(eta)
        etas = np.concatenate(etas)
        mean = float(etas.mean())
        err = float(etas.std(ddof=1) / math.sqrt(len(etas)))
        ref = ts.enskog_viscosity(1.0, packing_fraction=phi)
        print(f"phi={phi:.3f} N={args.n} a={a:.5f} (a*={args.reduced_rate}) "
              f"t={args.time:g} x {args.seeds} seeds, {ncoll} collisions per run: "
              f"eta = {mean:.5f} +- {err:.5f}; Enskog {ref:.5f}; ratio "
              f"{mean / ref:.4f} +- {err / ref:.4f} ({time.time() - t0:.0f} s)", flush=True)


if __name__ == "__main__":
    main()

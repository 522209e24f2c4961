"""Inelastic spheres in uniform shear flow: event-driven runs under Lees-Edwards boundaries
against the DSMC of the Boltzmann equation of the same state and against kinetic theory.

Smooth inelastic spheres (``e = 0.9, 0.8, 0.7, 0.5``) at low packing fraction are
sheared at ``u_x = a (y - L_y/2)`` with no thermostat; they heat by viscous work and cool
by collisions until the two balance. Each run is sheared at the rate Grad's theory makes
steady at ``T = 1`` for a dilute gas with the Enskog collision rate (``a = chi a*_Grad(e)
nu_0(1)``), started in the flow at ``T = 1``, left for ``--equilibrate`` collision times
and then measured for ``--time`` more (``docs/shear.md``, "Event-driven uniform shear
flow"):

- the temperature ``T`` of the peculiar velocities ``c = v - a (y - L_y/2) e_x`` and the
  kinetic pressure tensor ``P^k = n <m c c>`` (sample means), the collisional one from the
  engine's exact virial ``P^c = Delta W / (V t)``;
- the reduced shear rate ``a*_chi = a / (chi nu_0(T))``, which for the Boltzmann gas
  with the rate scaled by ``chi`` is the dilute ``a*`` (``T`` scales as ``(a/a*)^2``);
- homogeneity: the density and the mean ``v_x`` in 8 slabs along the gradient, the
  profile's fitted slope over ``a``, the largest relative deviation of a slab's density
  from the mean and the largest deviation of the profile from its straight line over the
  flow's span ``a L_y`` (clusters or shear bands show here).

The same state is solved by ``boltzmann_shear.ShearedDSMC`` (the Boltzmann equation
with the rate scaled by ``chi``, no collisional transfer: positions are not kept), and
by three theories of ``theory_shear``: Grad's linear 13-moment solution, the Gaussian
closure (the anisotropic Maxwellian carrying the pressure tensor, all orders in it) and
its Enskog version with collisional transfer at the run's ``phi`` (``Enskog-G``: the
kinetic ``P/p``, the total ``P_xy`` over ``n T`` and ``a*_chi``).
Errors are the spread of the seeds' means over ``sqrt(seeds)``.

Defaults: 2000 spheres at ``phi = 0.01``, 4 seeds, 200 + 800 collision times (21 minutes
on the shared 2-core machine at load 6-12); the other rows of the table in
``docs/shear.md`` come from ``--phi 0.0025 --n 1000 --seeds 3 --restitution 0.9 0.7 0.5
--time 600`` and ``--phi 0.05 0.1 --seeds 3 --equilibrate 100 --time 400``. ``--quick``:
1000 spheres at ``phi = 0.01``, ``e = 0.9, 0.5``, 3 seeds, 150 + 300 collision times.
Writes ``usf_event_driven.png``.

Run:  python examples/usf_event_driven.py [--quick] [--phi 0.01 0.05]
                                          [--restitution 0.9 0.8 0.7 0.5] [--seeds 4]
"""

import argparse
import math
import time

import numpy as np
from tqdm.auto import tqdm

from ase_needles import engine as eng
from ase_needles import laws, sphere_gas
from ase_needles import theory_shear as ts
from ase_needles.boltzmann_shear import ShearedDSMC
from ase_needles.engine.boundaries import lees_edwards
from ase_needles.models.spheres import MODEL
from ase_needles.theory import contact_value

SLABS = 8


def collision_time(number_density, T=1.0):
    """Mean time between collisions of a sphere in the dilute gas, ``1 / (4 n sqrt(pi T))``
    (diameter and mass 1)."""
    return 1.0 / (4.0 * number_density * math.sqrt(math.pi * T))


def advance_to(engine, t):
    """``engine.advance`` to the clock at ``t`` (without ``max_events`` it goes on until
    there: counters read after a call that stopped early would belong to an earlier
    time)."""
    status = engine.advance(time=t)
    assert status == eng.Status.REACHED_TIME, status


def event_driven(n, phi, e, seed, equilibrate, duration, samples_per_time=4):
    """One event-driven run of uniform shear flow; returns the measured means.

    Returns
    -------
    dict
        ``T``, ``Pk`` (kinetic ``P / p``, ``p = n T``), ``P`` (total over ``n T``),
        ``a_star_chi``, ``slope`` (fitted ``du_x/dy`` over ``a``), ``density_dev`` and
        ``profile_dev`` (largest relative slab density deviation; largest residual of the
        straight profile over ``a L_y``), ``collisions``,
        ``rate`` (collisions per second).
    """
    atoms = sphere_gas(n, phi, seed=seed)
    box = np.diag(np.asarray(atoms.cell))
    volume = float(np.prod(box))
    density = n / volume
    chi = contact_value(phi)
    a = chi * ts.usf_reduced_shear_rate(e) * ts.viscosity_collision_frequency(
        1.0, number_density=density)
    v = atoms.get_velocities()
    v[:, 0] += a * (atoms.positions[:, 1] - 0.5 * box[1])
    boundary = lees_edwards(a, 0.0, box[0])
    engine = eng.EventEngine(MODEL, atoms.positions, v, np.ones(n),
                             {"diameter": np.ones(n)}, box, law=laws.make_law(e, -1.0),
                             collision_time=0.0, graze=1e-6, boundary=boundary)
    p = engine.particles
    tau = collision_time(density)
    advance_to(engine, equilibrate * tau)
    w0, c0, t0 = boundary.virial.copy(), engine.collisions, time.perf_counter()
    times = equilibrate * tau + np.arange(1, int(duration * samples_per_time) + 1) * (
        tau / samples_per_time)
    K = np.zeros((3, 3))
    counts = np.zeros(SLABS)
    vx_sum = np.zeros(SLABS)
    for t in times:
        advance_to(engine, t)
        y = p.pos[:, 1]
        c = p.vel.copy()
        c[:, 0] -= a * (y - 0.5 * box[1])
        K += c.T @ c
        s = np.clip((y / box[1] * SLABS).astype(int), 0, SLABS - 1)
        counts += np.bincount(s, minlength=SLABS)
        vx_sum += np.bincount(s, weights=p.vel[:, 0], minlength=SLABS)
    span = times[-1] - equilibrate * tau
    Pk = K / (len(times) * volume)
    Pc = (boundary.virial - w0) / (volume * span)
    T = float(np.trace(Pk)) / (3.0 * density)
    p_kin = density * T
    # the profile: slab means of v_x against the slab centres, a straight line fitted; its
    # slope over a, and the largest residual over the flow's span a L_y
    centres = (np.arange(SLABS) + 0.5) / SLABS * box[1] - 0.5 * box[1]
    u = vx_sum / counts
    slope, icpt = np.polyfit(centres, u, 1)
    mean_count = counts.mean()
    return {
        "T": T, "Pk": Pk / p_kin, "P": (Pk + Pc) / p_kin, "a": a,
        "a_star_chi": a / (chi * ts.viscosity_collision_frequency(T, number_density=density)),
        "slope": slope / a,
        "profile_dev": float(np.max(np.abs(u - (slope * centres + icpt))) / (a * box[1])),
        "density_dev": float(np.max(np.abs(counts / mean_count - 1.0))),
        "collisions": engine.collisions - c0,
        "rate": (engine.collisions - c0) / (time.perf_counter() - t0),
        "box": box[1],
    }


def dsmc(n, e, seed, chi, equilibrate, duration):
    """The same state by DSMC of the Boltzmann equation with the rate scaled by ``chi``:
    ``T``, ``Pk`` (``P / p``) and ``a_star_chi`` as in ``event_driven``."""
    atoms = sphere_gas(n, 0.01, seed=seed)
    density = n / atoms.get_volume()
    a = chi * ts.usf_reduced_shear_rate(e) * ts.viscosity_collision_frequency(
        1.0, number_density=density)
    gas = ShearedDSMC(atoms, shear_rate=a, restitution=e, contact_value=chi, seed=seed)
    tau = collision_time(density) / chi
    out = gas.sample(np.linspace(equilibrate * tau, (equilibrate + duration) * tau,
                                 int(4 * duration) + 1)[1:])
    P = out["P_per_particle"].mean(0)
    T = float(np.trace(P)) / 3.0
    return {"T": T, "Pk": P / T,
            "a_star_chi": a / (chi * ts.viscosity_collision_frequency(T,
                                                                      number_density=density))}


def mean_error(values):
    x = np.asarray(values, dtype=float)
    return x.mean(0), x.std(0, ddof=1) / math.sqrt(len(x))


def fmt(values, digits=4):
    m, s = mean_error(values)
    return f"{m:.{digits}f}({round(s * 10**digits):d})"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--phi", type=float, nargs="+", default=[0.01])
    parser.add_argument("--restitution", type=float, nargs="+",
                        default=[0.9, 0.8, 0.7, 0.5])
    parser.add_argument("--n", type=int, default=2000)
    parser.add_argument("--seeds", type=int, default=4)
    parser.add_argument("--equilibrate", type=float, default=200.0)
    parser.add_argument("--time", type=float, default=800.0)
    parser.add_argument("--figure", default="usf_event_driven.png")
    args = parser.parse_args(argv)
    if args.quick:
        args.n, args.phi, args.restitution = 1000, [0.01], [0.9, 0.5]
        args.seeds, args.equilibrate, args.time = 3, 150.0, 300.0
    rows = []
    try:
        for phi in args.phi:
            chi = contact_value(phi)
            print(f"\nphi = {phi}, chi = {chi:.5f}, N = {args.n}, {args.seeds} seeds, "
                  f"{args.equilibrate:g} + {args.time:g} collision times", flush=True)
            print(f"{'e':>4} {'a*_chi ED':>12} {'DSMC':>12} {'Grad':>7} {'Gauss':>7} "
                  f"{'Enskog-G':>8} {'T/T_Grad ED':>12} {'DSMC':>12} {'Pxx/p':>12} "
                  f"{'Pyy/p':>12} {'Pzz/p':>12} {'Pxy/p':>12} {'(DSMC xx yy zz xy)':>28} "
                  f"{'(Enskog-G xx yy zz xy)':>28} {'Pxy tot/p':>12} {'Enskog-G':>8} "
                  f"{'slope':>8} {'dens dev':>8} {'prof dev':>8} {'coll/s':>8}", flush=True)
            for e in args.restitution:
                ed = [event_driven(args.n, phi, e, 100 + s, args.equilibrate, args.time)
                      for s in tqdm(range(args.seeds), desc=f"ED e={e}", leave=False)]
                mc = [dsmc(4000, e, 200 + s, chi, args.equilibrate, args.time)
                      for s in range(args.seeds)]
                grad = ts.usf_reduced_shear_rate(e)
                gauss = ts.usf_gaussian_closure(e)["reduced_shear_rate"]
                enskog = ts.usf_enskog_gaussian(e, phi)
                Pk = np.array([r["Pk"] for r in ed])
                Pm = np.array([r["Pk"] for r in mc]).mean(0)
                Pe = enskog["kinetic_pressure_tensor"]
                row = {"phi": phi, "e": e, "grad": grad, "gauss": gauss,
                       "enskog": enskog["reduced_shear_rate_chi"],
                       "ed": mean_error([r["a_star_chi"] for r in ed]),
                       "Pk": mean_error(Pk),
                       "dsmc": mean_error([r["a_star_chi"] for r in mc])}
                rows.append(row)
                print(f"{e:4.2f} {fmt([r['a_star_chi'] for r in ed]):>12} "
                      f"{fmt([r['a_star_chi'] for r in mc]):>12} {grad:7.4f} {gauss:7.4f} "
                      f"{enskog['reduced_shear_rate_chi']:8.4f} "
                      f"{fmt([r['T'] for r in ed]):>12} {fmt([r['T'] for r in mc]):>12} "
                      f"{fmt(Pk[:, 0, 0]):>12} {fmt(Pk[:, 1, 1]):>12} "
                      f"{fmt(Pk[:, 2, 2]):>12} {fmt(Pk[:, 0, 1]):>12} "
                      f"  {Pm[0, 0]:.4f} {Pm[1, 1]:.4f} {Pm[2, 2]:.4f} {Pm[0, 1]:.4f} "
                      f"  {Pe[0, 0]:.4f} {Pe[1, 1]:.4f} {Pe[2, 2]:.4f} {Pe[0, 1]:.4f} "
                      f"{fmt([r['P'][0, 1] for r in ed]):>12} "
                      f"{enskog['pressure_tensor'][0, 1]:8.4f} "
                      f"{np.mean([r['slope'] for r in ed]):8.4f} "
                      f"{max(r['density_dev'] for r in ed):8.3f} "
                      f"{max(r['profile_dev'] for r in ed):8.2f} "
                      f"{np.mean([r['rate'] for r in ed]):8.3g}", flush=True)
    except KeyboardInterrupt:
        print("interrupted: the rows so far are kept")
    if rows and args.figure:
        figure(rows, args.figure)


def figure(rows, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 5.2))
    es = np.linspace(0.45, 0.98, 40)
    grad = np.array([ts.usf_reduced_shear_rate(x) for x in es])
    closure = [ts.usf_gaussian_closure(x) for x in es]
    gauss = np.array([c["reduced_shear_rate"] for c in closure])
    # T / T_Grad = (a*_Grad / a*)^2 at a fixed shear rate
    left.axhline(1.0, color="k", lw=1, label="Grad (linear)")
    left.plot(es, (grad / gauss) ** 2, "k--", label="Gaussian closure (dilute)")
    for phi, marker in zip(sorted({r["phi"] for r in rows}), "os^v", strict=False):
        sel = [r for r in rows if r["phi"] == phi]
        x = np.array([r["e"] for r in sel])
        g = np.array([r["grad"] for r in sel])
        m = np.array([r["ed"][0] for r in sel])
        left.errorbar(x, (g / m) ** 2, 2 * (g / m) ** 2 * np.array([r["ed"][1] for r in sel])
                      / m, fmt=marker, mfc="none", label=f"event-driven, phi = {phi}")
        left.plot(x, (g / np.array([r["enskog"] for r in sel])) ** 2, marker, ms=3,
                  color="k", label=f"Enskog, Gaussian closure, phi = {phi}")
    sel = [r for r in rows if r["phi"] == rows[0]["phi"]]
    g = np.array([r["grad"] for r in sel])
    m = np.array([r["dsmc"][0] for r in sel])
    left.errorbar([r["e"] for r in sel], (g / m) ** 2, 2 * (g / m) ** 2
                  * np.array([r["dsmc"][1] for r in sel]) / m, fmt="x", color="C3",
                  label="DSMC (Boltzmann)")
    left.set_xlabel("restitution e")
    left.set_ylabel(r"$T / T_{\rm Grad}$ at the same shear rate")
    left.legend(fontsize=7, ncol=2, loc="upper center", bbox_to_anchor=(0.5, -0.14))
    # the kinetic pressure tensor of the most dilute runs against the closures
    phi = min(r["phi"] for r in rows)
    sel = [r for r in rows if r["phi"] == phi]
    grad_P = [ts.usf_pressure_tensor(x) for x in es]
    for (i, j, sign), colour in zip(((0, 0, 1), (1, 1, 1), (2, 2, 1), (0, 1, -1)),
                                    ("C0", "C1", "C2", "C3"), strict=True):
        name = f"{'-' if sign < 0 else ''}P_{{{'xyz'[i]}{'xyz'[j]}}}/p"
        right.plot(es, [sign * c["pressure_tensor"][i, j] for c in closure], "--",
                   color=colour)
        right.plot(es, [sign * G[i, j] for G in grad_P], ":", color=colour)
        right.errorbar([r["e"] for r in sel], [sign * r["Pk"][0][i, j] for r in sel],
                       [r["Pk"][1][i, j] for r in sel], fmt="o", mfc="none",
                       color=colour, label=f"${name}$ event-driven")
    right.set_xlabel("restitution e")
    right.set_ylabel(f"kinetic $P_{{ij}}/p$, phi = {phi}")
    right.set_title("dashed: Gaussian closure, dotted: Grad", fontsize=9)
    right.legend(fontsize=7, ncol=2, loc="upper center", bbox_to_anchor=(0.5, -0.14))
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    print(f"figure: {path}")


if __name__ == "__main__":
    main()

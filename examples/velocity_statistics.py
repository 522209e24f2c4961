"""Velocity statistics of cooling needles and spheres: theory, the spin-axis closure, DSMC
and event-driven simulation side by side.

For needles at ``n L^3 = 0.72`` (``e = 0.5, 0.8``; ``k = 2, 6``; from ``T_rot = T_tr``),
each seed's scene is run twice from the same velocities and axes:
- by ``EventDrivenDynamics`` (the real gas);
- by ``boltzmann.DSMC`` (the homogeneous Boltzmann equation: the same collision rule and
  rate, no correlations).

Both are compared with the two-temperature theory (``theory.cooling_curve``) and with the
spin-axis closure (``theory_anisotropic.cooling_curve``). At the end (the theory's energy
fallen to ``--energy``) the table gives the energy against each theory and the collisions
per particle. Over the last three samples (the Haff stage) it gives ``T_tr/T_rot``,
``T_par/T_perp`` and the Sonine ``a2`` of translation.

For smooth spheres (``e = 0.5, 0.8, 0.9``, packing fraction ``--phi``), ``a2`` of the
homogeneous cooling state is measured by both solvers, between 6 and 12 collisions per
particle (after the transient from the Gaussian start). It is tabled beside van Noije &
Ernst's first Sonine order, ``16 (1 - e)(1 - 2 e^2) / (81 - 17 e + 30 e^2 (1 - e))``.

Errors are standard errors over the seeds (independent runs). What the numbers mean is in
``docs/statistics.md``, ``docs/boltzmann.md`` and ``docs/theory_anisotropic.md``.

Figures (``<out>.png``):
- ``a2(t)`` of the needles, event-driven and DSMC;
- the distribution of a scaled velocity component at three times, against the Maxwellian
  (``analysis.VelocityDistribution``), for needles at ``e = 0.5``, ``k = 6``.

``--quick``: 1000 needles and 2000 spheres, 2 seeds, energy down to ``10^-3``.
The default: 3000 needles and 5000 spheres, 6 seeds, down to ``10^-4``.

Run:  python examples/velocity_statistics.py [--quick] [--seeds 6] [--out velocity_statistics]
"""

import argparse
import time

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ase_needles import EventDrivenDynamics, needle_gas, sphere_gas, theory  # noqa: E402
from ase_needles import theory_anisotropic as ta  # noqa: E402
from ase_needles.analysis import VelocityDistribution, anisotropy, sonine_a2  # noqa: E402
from ase_needles.boltzmann import dsmc  # noqa: E402

NEEDLE_POINTS = ((0.8, 6.0), (0.8, 2.0), (0.5, 6.0), (0.5, 2.0))
SPHERE_E = (0.5, 0.8, 0.9)
DENSITY = 0.72
LATE = 3  # samples of the Haff stage


def van_noije_ernst(e):
    """First-Sonine-order ``a2`` of smooth inelastic hard spheres in 3D (HCS)."""
    return 16 * (1 - e) * (1 - 2 * e * e) / (81 - 17 * e + 30 * e * e * (1 - e))


def _sem(x):
    x = np.asarray(x, dtype=float)
    return x.std(axis=0, ddof=1) / np.sqrt(len(x)) if len(x) > 1 else np.full(x.shape[1:], np.nan)


def _needle_times(e, k, energy):
    """Log-spaced sample times up to the theory's energy ``energy`` (of the start's)."""
    t = np.geomspace(1e-2, 1e7, 600)
    a, b = theory.cooling_curve(t, restitution=e, k=k, density=DENSITY)
    t_end = t[np.searchsorted(-(1.5 * a + b) / 2.5, -energy)]
    return np.geomspace(t_end / 300, t_end, 12)


def needle_point(e, k, n, seeds, energy, keep_frames=False):
    """Event-driven and DSMC rows of one needle point: dict of per-seed arrays."""
    times = _needle_times(e, k, energy)
    ed, ds, frames = [], [], []
    for seed in range(seeds):
        atoms = needle_gas(n, DENSITY, k=k, temperature=1.0, rot_temperature=1.0,
                           seed=1000 + seed)
        res = dsmc(atoms, times, restitution=e, seed=2000 + seed)
        ds.append(np.column_stack([res.energy, res.ratio, res.T_par / res.T_perp, res.a2_tr,
                                   res.collisions_per_particle]))
        dyn = EventDrivenDynamics(atoms, 1.0, restitution=e, progress=False)
        rows = []
        for j, t in enumerate(times):
            dyn.run_until(time=t)
            m = atoms.get_masses()
            v = atoms.get_velocities()
            w = atoms.arrays["angular_velocity"]
            t_tr = np.mean(m * np.sum(v * v, axis=1)) / 3
            t_rot = np.mean(atoms.arrays["inertia"] * np.sum(w * w, axis=1)) / 2
            rows.append([1.5 * t_tr + t_rot, t_tr / t_rot, anisotropy(atoms),
                         sonine_a2(atoms).translation, dyn.collisions_per_particle])
            if keep_frames and seed == 0 and j in (0, len(times) // 2, len(times) - 1):
                frames.append(atoms.copy())
        ed.append(rows)
    return times, np.array(ed), np.array(ds), frames


def sphere_point(e, n, phi, seeds):
    """``a2`` per seed, between 6 and 12 collisions per particle, by both solvers."""
    ed, ds = [], []
    for seed in range(seeds):
        atoms = sphere_gas(n, phi, temperature=1.0, seed=3000 + seed)
        t_coll = 1.0 / theory.enskog_collision_frequency(1.0, packing_fraction=phi)
        cpp = np.linspace(6.0, 12.0, 7)
        # DSMC samples on a time grid spanning the window, kept where its own count is in it
        taus = _haff_time(np.linspace(4.0, 14.0, 41), e, t_coll)
        res = dsmc(atoms, taus, restitution=e, seed=4000 + seed)
        inside = (res.collisions_per_particle >= 6.0) & (res.collisions_per_particle <= 12.0)
        ds.append(np.mean(res.a2_tr[inside]))
        dyn = EventDrivenDynamics(atoms, 1.0, restitution=e, progress=False)
        a2 = []
        for c in cpp:
            dyn.run_until(collisions_per_particle=c)
            a2.append(sonine_a2(atoms).translation)
        ed.append(np.mean(a2))
    return np.array(ed), np.array(ds)


def _haff_time(cpp, e, t_coll):
    """Roughly the time at which a Haff gas has had ``cpp`` collisions per particle
    (only to place the DSMC samples; the window is cut by the measured count)."""
    # T = T0 / (1 + t/t0)^2, omega = omega0 / (1 + t/t0), dT/dt = -eps omega T
    # with eps = (1 - e^2)/3: collisions c(t) = (2/eps) ln(1 + eps t / (2 t_coll))
    eps = (1.0 - e * e) / 3.0
    return 2.0 * t_coll / eps * np.expm1(eps * cpp / 2.0)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true",
                        help="1000 needles, 2000 spheres, 2 seeds, energy to 1e-3")
    parser.add_argument("--seeds", type=int, default=None)
    parser.add_argument("--phi", type=float, default=0.01,
                        help="packing fraction of the spheres (default 0.01: dilute, where "
                             "DSMC's Boltzmann gas applies)")
    parser.add_argument("--out", default="velocity_statistics", help="output prefix")
    args = parser.parse_args(argv)
    n_needles, n_spheres = (1000, 2000) if args.quick else (3000, 5000)
    seeds = args.seeds or (2 if args.quick else 6)
    energy = 1e-3 if args.quick else 1e-4
    samples = 20_000 if args.quick else 100_000
    start = time.perf_counter()

    fig, ax = plt.subplots(1, 3, figsize=(14, 4))
    print(f"needles: N = {n_needles}, n L^3 = {DENSITY}, {seeds} seeds, to E/E0 = {energy:g}")
    print("| e | k | E/E(two-temp.): DSMC | ED | E/E(closure): DSMC | ED | "
          "T_tr/T_rot: two-temp. | closure | DSMC | ED | T_par/T_perp: closure | DSMC | ED | "
          "a2: DSMC | ED | coll./particle: theory | DSMC | ED |")
    print("|---" * 19 + "|")
    for e, k in NEEDLE_POINTS:
        keep = (e, k) == (0.5, 6.0)
        times, ed, ds, frames = needle_point(e, k, n_needles, seeds, energy, keep)
        a, b = theory.cooling_curve(times, restitution=e, k=k, density=DENSITY)
        c = ta.cooling_curve(times, restitution=e, k=k, density=DENSITY, samples=samples)
        e_two, e_new = 1.5 * a[-1] + b[-1], 1.5 * c.T_tr[-1] + c.T_rot[-1]
        coll = c.collisions_per_particle[-1]
        cells = []
        for ref in (e_two, e_new):
            for run in (ds, ed):
                x = run[:, -1, 0] / ref
                cells.append(f"{x.mean():.4f} +- {_sem(x[:, None])[0]:.4f}")
        late = [run[:, -LATE:, :].mean(axis=1) for run in (ds, ed)]
        cells += [f"{theory.asymptotic_ratio(e, k):.4f}", f"{c.T_tr[-1] / c.T_rot[-1]:.4f}"]
        cells += [f"{x[:, 1].mean():.4f} +- {_sem(x[:, 1:2])[0]:.4f}" for x in late]
        cells += [f"{c.T_par[-1] / c.T_perp[-1]:.4f}"]
        cells += [f"{x[:, 2].mean():.4f} +- {_sem(x[:, 2:3])[0]:.4f}" for x in late]
        cells += [f"{x[:, 3].mean():+.4f} +- {_sem(x[:, 3:4])[0]:.4f}" for x in late]
        cells += [f"{coll:.1f}"]
        cells += [f"{run[:, -1, 4].mean():.1f} +- {_sem(run[:, -1, 4:5])[0]:.1f}"
                  for run in (ds, ed)]
        print(f"| {e:g} | {k:g} | " + " | ".join(cells) + " |", flush=True)
        if k == 6.0:
            for run, style, name in ((ed, "-", "event-driven"), (ds, "--", "DSMC")):
                ax[0].semilogx(times, run[:, :, 3].mean(axis=0), style,
                               label=f"{name}, e = {e:g}")
        if frames:
            vd = VelocityDistribution(frames).run()
            mid = 0.5 * (vd.component_edges[1:] + vd.component_edges[:-1])
            width = np.diff(vd.component_edges)
            for j, frame_t in enumerate((times[0], times[len(times) // 2], times[-1])):
                total = vd.results.components[j].sum()
                ax[1].semilogy(mid, vd.results.components[j] / total / width, "o", ms=3,
                               label=f"t = {frame_t:.3g}")
            ax[1].semilogy(mid, vd.results.components_maxwell[0] / total / width, "k-",
                           label="Maxwellian")
            ax[2].plot(mid, vd.results.components[-1] / vd.results.components_maxwell[-1]
                       - 1, "o-", ms=3, label=f"t = {times[-1]:.3g}")
    ax[0].set(xlabel="t", ylabel="a2 (translation)", title="needles, k = 6")
    ax[1].set(xlabel="c = v sqrt(m / T_tr)", ylabel="density", ylim=(1e-5, 1),
              title="needles, e = 0.5, k = 6")
    ax[2].set(xlabel="c", ylabel="histogram / Maxwellian - 1", ylim=(-0.5, 0.5),
              title="deviation from the Maxwellian")
    for a_ in ax:
        a_.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(f"{args.out}.png", dpi=120)

    print(f"\nsmooth spheres: N = {n_spheres}, phi = {args.phi}, {seeds} seeds, "
          "a2 at 6-12 collisions per particle")
    print("| e | van Noije & Ernst | DSMC | event-driven |")
    print("|---|---|---|---|")
    for e in SPHERE_E:
        ed, ds = sphere_point(e, n_spheres, args.phi, seeds)
        print(f"| {e:g} | {van_noije_ernst(e):+.4f} | {ds.mean():+.4f} +- "
              f"{_sem(ds[:, None])[0]:.4f} | {ed.mean():+.4f} +- {_sem(ed[:, None])[0]:.4f} |",
              flush=True)
    print(f"wrote {args.out}.png ({time.perf_counter() - start:.0f} s)")


if __name__ == "__main__":
    main()

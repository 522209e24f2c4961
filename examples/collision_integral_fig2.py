"""Where the Fig. 2 gap comes from: the collision integral of the simulated velocities.

The event-driven run of the paper's Fig. 2 scene (``N = 10^4`` smooth needles,
``n L^3 = 10000/24^3``, ``e = 0.8``, ``k = 6``, ``T_rot(0) = 0``) is stopped at a few times.
There, over a window of one collision per needle, three rates are compared:

- ``theory``: ``theory.collision_frequency`` and ``dissipation_rate`` at the state's
  ``T_tr`` and ``T_rot`` (isotropic Gaussian closure);
- ``Boltzmann``: the same rates of the Boltzmann collision integral evaluated on the
  simulated velocities, axes and angular velocities themselves
  (``boltzmann.DSMC.collision_moments``): the one-particle distribution as it is, but no
  correlations between the colliding partners;
- ``simulation``: what the event-driven run does over the window (collisions counted and
  energy lost).

``Boltzmann/theory - 1`` is the part of the gap the closure leaves out (the distribution's
shape: ``T_par/T_perp``, ``a2``); ``simulation/Boltzmann - 1`` is correlations (thin needles
have no excluded volume). The Boltzmann and theory rates are averaged over the window by
the quadratic through their values at its start, at half its collisions and at its end,
integrated over the window's time (the rates fall as ``t^-3`` in the algebraic stage: the
mean of the two ends alone is 0.5% high over a window of two collisions per needle, and
Simpson's weights at half the collisions, which come before half the time, 0.13%).

``--dsmc`` runs the same measurement on a DSMC run of the same scene instead: there
``simulation/Boltzmann - 1`` must vanish (the calibration of the method), and
``Boltzmann/theory - 1`` is the closure's error on DSMC's own distribution.
``--anisotropy`` evaluates that error on Gaussian states made anisotropic by hand
(``T_par/T_perp`` from 1 to 1.08 at the Haff ratio of the temperatures).

``--quick``: 2000 needles, ``2 x 10^5`` samples, windows at ``t = 20`` and ``200`` (about a
minute). Writes ``<out>.png``: the frequency and the loss, Boltzmann against theory and
simulation against Boltzmann, per window.

Run:  python examples/collision_integral_fig2.py [--quick] [--out collision_integral_fig2]
                                              [--n 10000] [--seed 1] [--samples 2000000]
                                              [--times 20 200 2000 20000] [--window 1]
                                              [--dsmc] [--anisotropy]
"""

import argparse

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ase_needles import EventDrivenDynamics, needle_gas, theory  # noqa: E402
from ase_needles.analysis import temperatures  # noqa: E402
from ase_needles.boltzmann import DSMC  # noqa: E402

DENSITY = 10000 / 24.0**3
RESTITUTION, K = 0.8, 6.0


def rates(atoms, samples, seed):
    t_tr, t_rot = temperatures(atoms)
    gas = DSMC(atoms, restitution=RESTITUTION)
    m = gas.collision_moments(samples, seed=seed)
    u = atoms.arrays["axis"]
    v = atoms.get_velocities()
    t_par = float(np.mean(atoms.get_masses() * np.sum(v * u, axis=1) ** 2))
    return dict(
        T_tr=t_tr, T_rot=t_rot, aniso=t_par / (0.5 * (3 * t_tr - t_par)),
        a2=gas.observables()["a2_tr"],
        freq_b=m["frequency"], freq_b_err=m["frequency_err"],
        loss_b=-(m["dE_tr"] + m["dE_rot"]),
        loss_b_err=float(np.hypot(m["dE_tr_err"], m["dE_rot_err"])),
        freq_th=theory.collision_frequency(t_tr, t_rot, k=K, density=DENSITY),
        loss_th=-theory.dissipation_rate(t_tr, t_rot, restitution=RESTITUTION, k=K,
                                         density=DENSITY))


class EventDriven:
    def __init__(self, atoms):
        self.atoms = atoms
        self.dyn = EventDrivenDynamics(atoms, 1.0, restitution=RESTITUTION, progress=False)

    def to_time(self, t):
        self.dyn.run_until(time=t)

    def by_collisions(self, c):
        self.dyn.run_until(collisions=self.dyn.collisions + c)

    def now(self):
        return self.dyn.get_time(), self.dyn.collisions, self.atoms.copy()


class Boltzmann:
    def __init__(self, atoms, seed):
        self.atoms = atoms.copy()
        self.gas = DSMC(atoms, restitution=RESTITUTION, seed=seed)

    def to_time(self, t):
        self.gas.advance(t)

    def by_collisions(self, c):
        target = self.gas.collisions + c
        while self.gas.collisions < target:
            self.gas.advance(np.inf, max_candidates=4 * (target - self.gas.collisions))

    def now(self):
        # the DSMC state written into a copy of the scene (positions play no part)
        snap = self.atoms.copy()
        snap.set_velocities(self.gas.vel)
        snap.arrays["axis"][:] = self.gas.axes()
        snap.arrays["angular_velocity"][:] = self.gas.omega
        return self.gas.time, self.gas.collisions, snap


def anisotropy_table(samples):
    """Boltzmann loss over the closure's for Gaussian states at the Haff ratio
    ``T_tr/T_rot = 1.0377`` whose velocity along the axis is hotter by ``T_par/T_perp``
    (``T_tr`` kept): the closure's error that the anisotropy alone makes."""
    for ratio in (1.0, 1.02, 1.04, 1.06, 1.08):
        out = []
        for seed in range(4):
            gas = needle_gas(20000, DENSITY, k=K, temperature=1.0,
                             rot_temperature=1.0 / theory.asymptotic_ratio(RESTITUTION, K),
                             seed=seed)
            v, u = gas.get_velocities(), gas.arrays["axis"]
            along = np.sum(v * u, axis=1)[:, None] * u
            across = v - along
            t_perp = 3.0 / (ratio + 2.0)
            gas.set_velocities(along * np.sqrt(ratio * t_perp / np.mean(np.sum(along**2, 1)))
                               + across * np.sqrt(2 * t_perp / np.mean(np.sum(across**2, 1))))
            r = rates(gas, samples, seed)
            out.append(r["loss_b"] / r["loss_th"] - 1)
        print(f"Gaussian, T_par/T_perp = {ratio:.2f}: Boltzmann loss / closure - 1 = "
              f"{np.mean(out):+.2%} +-{np.std(out, ddof=1) / 2:.2%} (4 scenes of 20000)")


def window_mean(ta, tb, tc):
    """Weights of three values at ``ta < tb < tc`` for the mean over ``[ta, tc]`` of the
    quadratic through them (Simpson's 1/6, 2/3, 1/6 when ``tb`` is the midpoint)."""
    x = (tb - ta) / (tc - ta)
    return 0.5 - 1.0 / (6.0 * x), 1.0 / (6.0 * x * (1.0 - x)), (1.0 / 3.0 - 0.5 * x) / (1.0 - x)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true",
                        help="2000 needles, 2e5 samples, windows at t = 20 and 200")
    parser.add_argument("--out", default="collision_integral_fig2", help="output prefix")
    parser.add_argument("--n", type=int, default=None, help="default 10000")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--samples", type=int, default=None, help="default 2000000")
    parser.add_argument("--times", type=float, nargs="+", default=None,
                        help="window starts (default 20 200 2000 20000)")
    parser.add_argument("--window", type=float, default=1.0,
                        help="collisions per needle in each window (default 1)")
    parser.add_argument("--dsmc", action="store_true",
                        help="measure a DSMC run instead (the method's calibration)")
    parser.add_argument("--anisotropy", action="store_true",
                        help="only the closure's error on anisotropic Gaussian states")
    args = parser.parse_args(argv)
    args.n = args.n or (2000 if args.quick else 10000)
    args.samples = args.samples or (200_000 if args.quick else 2_000_000)
    args.times = args.times or ([20.0, 200.0] if args.quick else [20.0, 200.0, 2000.0, 20000.0])
    if args.anisotropy:
        anisotropy_table(args.samples)
        return
    atoms = needle_gas(args.n, DENSITY, k=K, temperature=1.0, rot_temperature=0.0,
                       seed=args.seed)
    run = Boltzmann(atoms, args.seed) if args.dsmc else EventDriven(atoms)
    half = int(args.window * args.n / 4)
    print(f"Fig. 2 scene, N = {args.n}, seed {args.seed}, {'DSMC' if args.dsmc else 'event-driven'}"
          f"; rates per needle, windows of {args.window:g} collisions per needle")
    late, rows = [], []
    print(f"{'t':>7} {'E/E0':>9} {'Tpar/Tperp':>10} {'a2':>7} | {'freq: Boltz/th-1':>17} "
          f"{'sim/Boltz-1':>12} | {'loss: Boltz/th-1':>17} {'sim/Boltz-1':>12}")
    for t in args.times:
        run.to_time(t)
        ends = []
        for step in range(3):
            if step:
                run.by_collisions(half)
            time_, coll, snap = run.now()
            r = rates(snap, args.samples, step + 1)
            r.update(time=time_, coll=coll, energy=1.5 * r["T_tr"] + r["T_rot"])
            ends.append(r)
        a, b, c = ends
        span = c["time"] - a["time"]
        freq_sim = 2.0 * (c["coll"] - a["coll"]) / args.n / span
        loss_sim = (a["energy"] - c["energy"]) / span
        wa, wb, wc = window_mean(a["time"], b["time"], c["time"])
        mean = {k: wa * a[k] + wb * b[k] + wc * c[k] for k in a}
        fb, lb = mean["freq_b"], mean["loss_b"]
        print(f"{t:7.0f} {a['energy'] / 1.5:9.3g} {mean['aniso']:10.4f} {mean['a2']:+7.4f} | "
              f"{fb / mean['freq_th'] - 1:+8.2%} +-{mean['freq_b_err'] / fb:.2%} "
              f"{freq_sim / fb - 1:+12.2%} | "
              f"{lb / mean['loss_th'] - 1:+8.2%} +-{mean['loss_b_err'] / lb:.2%} "
              f"{loss_sim / lb - 1:+12.2%}", flush=True)
        rows.append((t, fb / mean["freq_th"] - 1, freq_sim / fb - 1,
                     lb / mean["loss_th"] - 1, loss_sim / lb - 1))
        if t >= 100:
            late.append((fb / mean["freq_th"] - 1, freq_sim / fb - 1,
                         lb / mean["loss_th"] - 1, loss_sim / lb - 1))
    if len(late) > 1:
        x = np.array(late)
        m, se = x.mean(axis=0), x.std(axis=0, ddof=1) / np.sqrt(len(x))
        print(f"mean over the {len(x)} windows from t = 100 (standard error of the mean): "
              f"frequency Boltzmann/theory {m[0]:+.2%} +-{se[0]:.2%}, simulation/Boltzmann "
              f"{m[1]:+.2%} +-{se[1]:.2%}; loss Boltzmann/theory {m[2]:+.2%} +-{se[2]:.2%}, "
              f"simulation/Boltzmann {m[3]:+.2%} +-{se[3]:.2%}")
    x = np.array(rows)
    fig, ax = plt.subplots(figsize=(6, 4))
    labels = ("frequency: Boltzmann/theory", "frequency: simulation/Boltzmann",
              "loss: Boltzmann/theory", "loss: simulation/Boltzmann")
    for j, label in enumerate(labels):
        ax.semilogx(x[:, 0], 100 * x[:, j + 1], "o-", label=label)
    ax.axhline(0.0, color="0.7", lw=0.8)
    ax.set(xlabel="t (window start)", ylabel="deviation (%)",
           title=f"Fig. 2 scene, {'DSMC' if args.dsmc else 'event-driven'}, N = {args.n}")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(f"{args.out}.png", dpi=120)
    print(f"wrote {args.out}.png")


if __name__ == "__main__":
    main()

"""Cost of the live MSD and VACF observers on a cooling run (``docs/statistics.md``).

``MeanSquaredDisplacement.live`` and ``VelocityAutocorrelation.live`` (for needles the
latter also carries the angular velocity and ``<P2(u(0).u(t))>``) are attached to an
``EventDrivenDynamics`` with ``interval=1``, so they are called at every sample; the
same run without them is the reference. Both runs start from the same state (a copy of
the scene after warm-up), do the same collisions (the observers only read, which
``tests/test_statistics.py`` checks bit for bit) and are timed in turns, A B, B A, ...,
over ``--rounds`` rounds, each ratio paired with its neighbour so slow drift of the
machine cancels. Times are the process's CPU time (``time.process_time``; the engine and
the observers run on one thread): on a machine shared with other jobs the wall time
also counts the time the process waits for a core, which swung the paired wall-time
ratios by 20% here. ``--control`` adds the same comparison with no observers on either
side: the noise floor. Before each timed run with observers they are fed ``--prefill`` samples
of the starting state so that their lag scheme is as deep as in a long run (memory and
work per sample grow with its depth).

The cost is per sample, so it is given for several sampling intervals (``--intervals``,
in mean free times of the starting state), and for a cooling run as one is run
(``"log"``): ``run_log`` with its ten samples a decade from a first sample at 0.01 mean
free times to ``--log-until`` mean free times, observers at every sample. The table
prints the collisions per particle per sample, the median ratio of CPU times with
observers to without and the range of the rounds, the share of the run spent inside the
observers (timed directly: the ratio also holds the dynamics' check that a callback
left ``atoms`` alone, and the machine's noise), and the engine's rate without observers.

Run:  python benchmarks/bench_observers.py [--rounds 4] [--samples 20] [--control]
          [--intervals 0.1,0.3,1,log] [--log-until 30] [--lags-per-level 8]
          [--scenes needles,spheres] [--dot-chunk 8192]
"""

import argparse
import statistics
import time

from ase_needles import EventDrivenDynamics, mean_free_time, needle_gas, sphere_gas
from ase_needles.analysis import MeanSquaredDisplacement, VelocityAutocorrelation

#: name: (builder, restitution); N = 10^4 each, the densities of bench_engine.py
SCENES = {
    "needles": (lambda: needle_gas(10_000, density=0.72, seed=1), 0.8),
    "spheres": (lambda: sphere_gas(10_000, 0.30, seed=1), 0.9),
}


class Timed:
    """An observer wrapped so that the time spent inside it is summed."""

    def __init__(self, observer):
        self.observer = observer
        self.seconds = 0.0

    def __call__(self):
        t0 = time.process_time()
        self.observer()
        self.seconds += time.process_time() - t0


def one_run(start, restitution, timestep, samples, observe, prefill, log_until=None,
            lags_per_level=8):
    """CPU time of ``samples`` samples from a copy of ``start`` (or of ``run_log`` to
    ``log_until``, ten samples a decade); the observers' time; the collisions."""
    atoms = start.copy()
    dyn = EventDrivenDynamics(atoms, timestep, restitution=restitution, progress=False)
    observers = []
    if observe:
        observers = [Timed(MeanSquaredDisplacement.live(atoms, lags_per_level)),
                     Timed(VelocityAutocorrelation.live(atoms, lags_per_level))]
        for obs in observers:
            for _ in range(prefill):
                obs.observer()
            dyn.attach(obs, interval=1)
    c0 = dyn.collisions
    t0 = time.process_time()
    if log_until is None:
        dyn.run(samples)
    else:
        dyn.run_log(log_until, samples_per_decade=10)
    cpu = time.process_time() - t0
    checks = 0.0
    if observers:
        # after each observer call the dynamics checks that atoms were left alone
        # (call_observers): that comparison's time, per call, times the calls made
        timings = []
        for _ in range(5):
            t1 = time.process_time()
            assert not dyn._changed()
            timings.append(time.process_time() - t1)
        checks = statistics.median(timings) * len(observers) * (dyn.nsteps + 1)
    return (cpu, sum(o.seconds for o in observers), dyn.collisions - c0, dyn.nsteps,
            checks)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=4)
    ap.add_argument("--samples", type=int, default=20)
    ap.add_argument("--prefill", type=int, default=256)
    ap.add_argument("--intervals", default="0.1,0.3,1,log")
    ap.add_argument("--log-until", type=float, default=30.0)
    ap.add_argument("--lags-per-level", type=int, default=8)
    ap.add_argument("--dot-chunk", type=int, default=None,
                    help="the observers' dot-product chunk (statistics.DOT_CHUNK); a "
                         "huge one lets OpenBLAS thread the whole dot")
    ap.add_argument("--scenes", default="needles,spheres")
    ap.add_argument("--control", action="store_true",
                    help="also time the run without observers against itself")
    args = ap.parse_args()
    if args.dot_chunk is not None:
        from ase_needles import statistics as stats

        stats.DOT_CHUNK = args.dot_chunk
    intervals = args.intervals.split(",")
    variants = [(False, True)] + ([(False, False)] if args.control else [])
    print(f"{'scene':8s} {'interval/tau':>16s} {'coll/N/sample':>13s} {'ratio':>7s} "
          f"{'rounds min-max':>15s} {'in observers':>12s} {'checks':>7s} {'ms/call':>7s} "
          f"{'coll/s':>9s}"
          "  (CPU time)")
    for name in args.scenes.split(","):
        build, restitution = SCENES[name]
        atoms = build()
        dyn = EventDrivenDynamics(atoms, 1.0, restitution=restitution, progress=False)
        dyn.run_until(collisions_per_particle=0.5)  # compiled, in motion, cooling
        start = atoms.copy()
        tau = mean_free_time(start)
        n = len(start)
        for interval, (a_observes, b_observes) in (
                (i, v) for i in intervals for v in variants):
            ratios, shares, check_shares, rates, per_sample = [], [], [], [], []
            per_call = []
            for r in range(args.rounds):
                order = ((0, a_observes), (1, b_observes))
                order = order if r % 2 == 0 else order[::-1]
                result = {}
                for side, observe in order:
                    if interval == "log":
                        result[side] = one_run(start, restitution, 0.01 * tau, None,
                                               observe, args.prefill,
                                               log_until=args.log_until * tau,
                                               lags_per_level=args.lags_per_level)
                    else:
                        result[side] = one_run(start, restitution, float(interval) * tau,
                                               args.samples, observe, args.prefill,
                                               lags_per_level=args.lags_per_level)
                (cpu_a, _, coll, samples, _), (cpu_b, inside, coll_b, _, checks) = (
                    result[0], result[1])
                assert coll == coll_b, "the observers changed the run"
                ratios.append(cpu_b / cpu_a)
                shares.append(inside / cpu_b)
                check_shares.append(checks / cpu_b)
                per_call.append(inside / (samples + 1))
                rates.append(coll / cpu_a)
                per_sample.append(2.0 * coll / n / samples)
            label = f"log {args.log_until:g}" if interval == "log" else interval
            label += "" if b_observes else " A/A"
            print(f"{name:8s} {label:>16s} {statistics.median(per_sample):13.3g} "
                  f"{statistics.median(ratios):7.3f} "
                  f"{min(ratios):7.3f}-{max(ratios):<7.3f} "
                  f"{100 * statistics.median(shares):11.1f}% "
                  f"{100 * statistics.median(check_shares):6.2f}% "
                  f"{1e3 * statistics.median(per_call):7.2f} "
                  f"{statistics.median(rates):9.3g}", flush=True)


if __name__ == "__main__":
    main()

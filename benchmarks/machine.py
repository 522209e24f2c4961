"""What the benchmarks print about the machine they ran on."""

import platform


def cpu_model():
    """The CPU's model name (``/proc/cpuinfo``), or what ``platform`` knows."""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def window_rates(dyn, window, repeats, clock):
    """Collisions per second of ``repeats`` consecutive windows of ``window`` collisions
    of a dynamics object, timed with ``clock`` (e.g. ``time.perf_counter``)."""
    rates = []
    for _ in range(repeats):
        c0 = dyn.collisions
        start = clock()
        dyn.run_until(collisions=c0 + window)
        rates.append(window / (clock() - start))
    return rates


def scaling_scene(kind, n):
    """The scenes of the scaling benchmarks: ``(atoms, restitution)`` for needles at
    ``n L^3 = 0.72``, ``e = 0.8``, or elastic spheres at packing fraction 0.3."""
    from ase_needles import needle_gas, sphere_gas

    if kind == "needles":
        return needle_gas(n, 0.72, seed=1), 0.8
    return sphere_gas(n, 0.30, seed=1), 1.0

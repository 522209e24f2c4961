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

"""``sincos``: sine and cosine of one angle together, for the free rotation of needles.

The needle search evaluates both axes of a pair at each step, two ``(sin, cos)`` pairs per
evaluation; through the C library these took 37% of the needle engine's run time
(``__sincos_fma``, about 23 ns a pair on the benchmark machine). This inlined version takes
a few nanoseconds and is as accurate for the angles that occur (``|x| < 2**20 pi/2``; larger
ones go to the C library): Cody-Waite reduction to ``[-pi/4, pi/4]`` with ``pi/2`` split in
three parts of 33 bits (each product with the quadrant count is exact), then the minimax
kernels of fdlibm (``k_sin.c``, ``k_cos.c``: below one ulp on the reduced range). Measured
against ``math.sin``/``math.cos`` in ``tests/test_trig.py``: at most 1 ulp of difference in
either (the larger of the two and 1e-300 as the unit), at most a few 1e-17 absolute.
"""

import math

from numba import njit

from .vec import JIT

_INV_PIO2 = 6.36619772367581382433e-01  # 2/pi
_PIO2_1 = 1.57079632673412561417e+00  # first 33 bits of pi/2
_PIO2_2 = 6.07710050630396597660e-11  # next 33 bits
_PIO2_3 = 2.02226624871116645580e-21  # next 33 bits
_LARGE = 1.0e6  # |x| beyond which the C library reduces the angle (2**20 pi/2 = 1.6e6)

_S1 = -1.66666666666666324348e-01
_S2 = 8.33333333332248946124e-03
_S3 = -1.98412698298579493134e-04
_S4 = 2.75573137070700676789e-06
_S5 = -2.50507602534068634195e-08
_S6 = 1.58969099521155010221e-10

_C1 = 4.16666666666666019037e-02
_C2 = -1.38888888888741095749e-03
_C3 = 2.48015872894767294178e-05
_C4 = -2.75573143513906633035e-07
_C5 = 2.08757232129817482790e-09
_C6 = -1.13596475577881948265e-11


@njit(**JIT, inline="always")
def _kernels(x):
    """``(sin x, cos x)`` for ``|x| <= pi/4`` (fdlibm's kernels with a zero tail)."""
    z = x * x
    w = z * z
    r = _S2 + z * (_S3 + z * _S4) + z * w * (_S5 + z * _S6)
    s = x + z * x * (_S1 + z * r)
    r = z * (_C1 + z * (_C2 + z * _C3)) + w * w * (_C4 + z * (_C5 + z * _C6))
    hz = 0.5 * z
    w = 1.0 - hz
    c = w + (((1.0 - w) - hz) + z * r)
    return s, c


@njit(**JIT, forceinline=True)
def sincos(x):
    """``(sin x, cos x)``.

    Inlined by LLVM (``forceinline``), not by numba's IR inlining: its selects are
    branches in numba's IR, whose copy at each call site took about 1 s of a cold start
    (``docs/performance.md``, "Cold start"); the machine code and the values are the same.

    Without a branch on the angle below ``_LARGE``: whether it needs reducing and its
    quadrant are selects, not jumps. The angles of the needle searches (``|w| tau``, from
    a few hundredths to a few radians) fall on either side of ``pi/4`` and in any
    quadrant from one search to the next (with the call of the deferred searches made
    lighter, +2% on needles in a paired A/B: ``docs/performance.md``, "Needles per
    collision"). The values are those of the form with jumps, bit for bit: the same
    reduction, kernels and signs, only selected.
    """
    if not abs(x) < _LARGE:
        return math.sin(x), math.cos(x)  # also NaN and infinities
    small = abs(x) <= 0.7853981633974483
    fn = math.floor(x * _INV_PIO2 + 0.5)
    reduced = ((x - fn * _PIO2_1) - fn * _PIO2_2) - fn * _PIO2_3
    r = x if small else reduced
    q = 0 if small else int(fn) & 3
    s, c = _kernels(r)
    # quadrant q: (s, c), (c, -s), (-s, -c), (-c, s)
    odd = (q & 1) != 0
    a = c if odd else s
    b = s if odd else c
    sa = -a if (q & 2) != 0 else a
    sb = -b if ((q + 1) & 2) != 0 else b
    return sa, sb

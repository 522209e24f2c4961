"""The inlined ``sincos`` of the needle kernels against the C library."""

import math

import numpy as np
from numba import njit

from ase_needles.trig import sincos


@njit
def _both(xs):
    s = np.empty_like(xs)
    c = np.empty_like(xs)
    for k in range(xs.size):
        s[k], c[k] = sincos(xs[k])
    return s, c


def test_sincos_within_one_ulp_of_the_c_library():
    """Within 1 ulp of the larger of ``|sin|, |cos|`` (what a rotated unit vector needs)
    over the angles the engine meets and beyond, multiples of pi/4 included; exact
    fall-back to the C library for huge and non-finite angles."""
    rng = np.random.default_rng(3)
    xs = np.concatenate([
        rng.uniform(-10, 10, 100_000), rng.uniform(-1e6, 1e6, 100_000),
        rng.uniform(-1e-3, 1e-3, 10_000), np.arange(-4000, 4000) * (math.pi / 4),
        10.0 ** rng.uniform(-300, 5.9, 10_000), [0.0, -0.0, 1e300, -1e300],
    ])
    s, c = _both(xs)
    unit = np.spacing(np.maximum(np.maximum(np.abs(np.sin(xs)), np.abs(np.cos(xs))), 1e-300))
    assert np.max(np.abs(s - np.sin(xs)) / unit) <= 1.0
    assert np.max(np.abs(c - np.cos(xs)) / unit) <= 1.0
    s, c = _both(np.array([np.nan, np.inf]))
    assert np.all(np.isnan(s)) and np.all(np.isnan(c))

"""3-vectors as tuples of floats for the compiled kernels: no heap allocation."""

import math

from numba import njit


@njit(cache=True)
def row(a, i):
    return (a[i, 0], a[i, 1], a[i, 2])


@njit(cache=True)
def store(a, i, x):
    a[i, 0] = x[0]
    a[i, 1] = x[1]
    a[i, 2] = x[2]


@njit(cache=True)
def add(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@njit(cache=True)
def sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@njit(cache=True)
def scale(c, a):
    return (c * a[0], c * a[1], c * a[2])


@njit(cache=True)
def axpy(c, a, b):
    """``c a + b``."""
    return (c * a[0] + b[0], c * a[1] + b[1], c * a[2] + b[2])


@njit(cache=True)
def dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@njit(cache=True)
def cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@njit(cache=True)
def norm(a):
    return math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])

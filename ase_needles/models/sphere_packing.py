"""Placing hard spheres without overlap: a face-centred lattice melted by hard-sphere
Monte Carlo (the scene builder of ``models.spheres``)."""

import math

import numpy as np
from numba import njit


def _fcc_nearest(a):
    """Nearest-neighbour distance of a face-centred lattice with cell edges ``a``."""
    ax, ay, az = a
    return min(ax, ay, az, 0.5 * math.hypot(ax, ay), 0.5 * math.hypot(ax, az),
               0.5 * math.hypot(ay, az))


def _fcc_cells(n, side):
    """Cells per edge ``(mx, my, mz)`` of a face-centred lattice in a cube of ``side``
    with at least ``n`` sites, chosen to keep the sites as far apart as possible."""
    m = max(1, math.ceil((n / 4.0) ** (1.0 / 3.0)))
    best, best_d = (m, m, m), -1.0
    for mx in range(max(1, m - 2), m + 1):
        for my in range(mx, m + 1):
            for mz in range(my, m + 1):
                if 4 * mx * my * mz < n:
                    continue
                d = _fcc_nearest(side / np.array([mx, my, mz], dtype=float))
                if d > best_d:
                    best, best_d = (mx, my, mz), d
    return best


#: compiled without numba's reference counting (see ``vec.JIT``): the Monte Carlo calls
#: its helpers once per move, and counting the arrays' references took most of the time
_JIT = {"cache": True, "_nrt": False}


@njit(**_JIT)
def _cell_of(x, y, z, side, nc):
    h = side / nc
    cx = min(int((x - side * math.floor(x / side)) / h), nc - 1)
    cy = min(int((y - side * math.floor(y / side)) / h), nc - 1)
    cz = min(int((z - side * math.floor(z / side)) / h), nc - 1)
    return (cx * nc + cy) * nc + cz


@njit(**_JIT)
def _cell_lists(pos, side, nc, head, nxt, prv, cell):
    head[:] = -1
    for i in range(pos.shape[0]):
        for k in range(3):
            pos[i, k] -= side * math.floor(pos[i, k] / side)
        _push(i, _cell_of(pos[i, 0], pos[i, 1], pos[i, 2], side, nc), head, nxt, prv, cell)


@njit(**_JIT)
def _push(i, c, head, nxt, prv, cell):
    """Put sphere ``i`` at the head of cell ``c``'s list."""
    cell[i] = c
    prv[i] = -1
    nxt[i] = head[c]
    if head[c] >= 0:
        prv[head[c]] = i
    head[c] = i


@njit(**_JIT)
def _move_to_cell(i, c, head, nxt, prv, cell):
    a = prv[i]
    b = nxt[i]
    if a >= 0:
        nxt[a] = b
    else:
        head[cell[i]] = b
    if b >= 0:
        prv[b] = a
    _push(i, c, head, nxt, prv, cell)


@njit(**_JIT)
def _image(d, side):
    """``d`` under the minimum image for ``|d| < 3 side / 2``."""
    half = 0.5 * side
    if d > half:
        return d - side
    if d < -half:
        return d + side
    return d


@njit(**_JIT)
def _wrap(c, nc):
    """Cell index ``c`` in ``[-1, nc]`` wrapped into ``[0, nc)`` (no integer division)."""
    if c < 0:
        return c + nc
    if c >= nc:
        return c - nc
    return c


@njit(**_JIT)
def _closest2(x, y, z, i, pos, side, nc, head, nxt, enough):
    """Smallest squared periodic distance from the point ``(x, y, z)`` to any sphere but
    ``i`` (positions within a box length of the box); stops at the first one closer than
    ``sqrt(enough)`` (0: never)."""
    h = side / nc
    span = 1 if nc >= 3 else 0
    cx = min(int((x - side * math.floor(x / side)) / h), nc - 1)
    cy = min(int((y - side * math.floor(y / side)) / h), nc - 1)
    cz = min(int((z - side * math.floor(z / side)) / h), nc - 1)
    best = np.inf
    for dx in range(-span, span + 1):
        x_ = _wrap(cx + dx, nc)
        for dy in range(-span, span + 1):
            y_ = _wrap(cy + dy, nc)
            for dz in range(-span, span + 1):
                c = (x_ * nc + y_) * nc + _wrap(cz + dz, nc)
                j = head[c]
                while j >= 0:
                    if j != i:
                        d = _image(x - pos[j, 0], side)
                        r2 = d * d
                        d = _image(y - pos[j, 1], side)
                        r2 += d * d
                        d = _image(z - pos[j, 2], side)
                        r2 += d * d
                        if r2 < best:
                            best = r2
                            if best < enough:
                                return best
                    j = nxt[j]
    return best


def _melt(pos, side, diameter, step, sweeps, max_sweeps, seed):
    """Hard-sphere Monte Carlo in place; returns the diameter reached.

    The working diameter starts at the smallest distance in ``pos`` and grows to the
    closest distance after every sweep (random displacements that would bring two spheres
    closer than it are rejected), up to ``diameter``; then ``sweeps`` more sweeps melt the
    lattice. Cells of at least a diameter follow every accepted move, and the overlap
    test stops at the first sphere in the way (a quarter of the work of rebuilding cells
    large enough for a whole sweep's displacements once per sweep).
    """
    n = pos.shape[0]
    # no more cells than 8 per sphere: a dilute box of diameter-wide cells would need
    # memory for its volume (1e-300 packing: more cells than an array can have)
    nc = max(1, int(min(side / diameter, (8.0 * n) ** (1.0 / 3.0) + 3.0)))
    if nc < 3:
        nc = 1
    head = np.empty(nc * nc * nc, np.int64)
    links = np.empty((3, n), np.int64)
    return _melt_sweeps(pos, side, diameter, step, sweeps, max_sweeps, seed, nc, head,
                        links[0], links[1], links[2])


@njit(**_JIT)
def _melt_sweeps(pos, side, diameter, step, sweeps, max_sweeps, seed, nc, head, nxt, prv,
                 cell):
    np.random.seed(seed)  # noqa: NPY002 (numba supports the legacy API only)
    n = pos.shape[0]
    _cell_lists(pos, side, nc, head, nxt, prv, cell)
    current2 = diameter * diameter
    for i in range(n):
        current2 = min(current2, _closest2(pos[i, 0], pos[i, 1], pos[i, 2], i, pos, side,
                                           nc, head, nxt, 0.0))
    current = math.sqrt(current2)
    left = -1
    for _ in range(max_sweeps):
        _cell_lists(pos, side, nc, head, nxt, prv, cell)
        for i in range(n):
            x = pos[i, 0] + step * (2.0 * np.random.random() - 1.0)  # noqa: NPY002
            y = pos[i, 1] + step * (2.0 * np.random.random() - 1.0)  # noqa: NPY002
            z = pos[i, 2] + step * (2.0 * np.random.random() - 1.0)  # noqa: NPY002
            if math.sqrt(_closest2(x, y, z, i, pos, side, nc, head, nxt,
                                   current * current)) >= current:
                pos[i, 0] = x
                pos[i, 1] = y
                pos[i, 2] = z
                c = _cell_of(x, y, z, side, nc)
                if c != cell[i]:
                    _move_to_cell(i, c, head, nxt, prv, cell)
        if current < diameter:
            _cell_lists(pos, side, nc, head, nxt, prv, cell)
            closest2 = np.inf
            for i in range(n):
                closest2 = min(closest2, _closest2(pos[i, 0], pos[i, 1], pos[i, 2], i, pos,
                                                   side, nc, head, nxt, 0.0))
            current = min(diameter, math.sqrt(closest2))
        elif left < 0:
            left = sweeps
        if left >= 0:
            left -= 1
            if left == 0:
                break
    return current

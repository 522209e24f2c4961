"""Linked cells: at least one interaction range wide, doubly linked lists per cell.

A particle's prediction covers the 27 cells around its own; its cell crossing is an
event of its own (``crossing``), which the loop handles by searching only the layer of 9
cells the move brings into reach.
"""

import numpy as np
from numba import njit

from ..vec import JIT, larger, prefetch
from .boundaries import face_open
from .hooks import prefetch_second


@njit(**JIT, inline="always")
def cell_coords(bk, c):
    nx = bk.ncell[0]
    ny = bk.ncell[1]
    return c % nx, (c // nx) % ny, c // (nx * ny)


@njit(**JIT, inline="always")
def cell_flat(bk, cx, cy, cz):
    return cx + bk.ncell[0] * (cy + bk.ncell[1] * cz)


@njit(**JIT, inline="always")
def cell_insert(bk, i, c):
    bk.cell[i] = c
    h = bk.head[c]
    bk.nxt[i] = h
    bk.prv[i] = -1
    if h >= 0:
        bk.prv[h] = i
    bk.head[c] = i


@njit(**JIT, inline="always")
def cell_remove(bk, i):
    c = bk.cell[i]
    a = bk.prv[i]
    b = bk.nxt[i]
    if a >= 0:
        bk.nxt[a] = b
    else:
        bk.head[c] = b
    if b >= 0:
        bk.prv[b] = a


@njit(**JIT, inline="always")
def crossing(p, bk, boundary, i, now):
    """Time and direction (``2*dim + (0 up | 1 down)``) of ``i`` leaving its cell; none
    through a wall (``boundaries.face_open``: a particle meets the wall first)."""
    cc = cell_coords(bk, bk.cell[i])
    best = np.inf
    direction = -1
    for k in range(3):
        vk = p.vel[i, k]
        if vk > 0.0:
            if not face_open(boundary, k, 1) and cc[k] == bk.ncell[k] - 1:
                continue
            dt = ((cc[k] + 1) * bk.cell_size[k] - p.pos[i, k]) / vk
            d = 2 * k
        elif vk < 0.0:
            if not face_open(boundary, k, -1) and cc[k] == 0:
                continue
            dt = (cc[k] * bk.cell_size[k] - p.pos[i, k]) / vk
            d = 2 * k + 1
        else:
            continue
        if dt < best:
            best = dt
            direction = d
    return now + larger(best, 0.0), direction


@njit(**JIT, inline="always")
def neighbour(c, d, n, length):
    """Cell index ``c + d`` wrapped into ``[0, n)`` and the image shift it implies."""
    x = c + d
    if x < 0:
        return x + n, -length
    if x >= n:
        return x - n, length
    return x, 0.0


@njit(**JIT, inline="always")
def wrap(x, n):
    """``x`` in ``[-1, n]`` wrapped into ``[0, n)``, without a division or a branch."""
    x = x + n if x < 0 else x
    return x - n if x >= n else x


@njit(**JIT, inline="always")
def prefetch_cells(p, bk, cx, cy, cz, lo, hi):
    """Start loading the first particle of each cell at offsets ``lo[k] ... hi[k]``
    from ``(cx, cy, cz)`` (the 27 cells around it, or a crossing's new layer).

    The cell walk that follows chases links cell by cell, and each cell's loop exit is a
    mispredicted branch, so its cache misses come one after another; this loop has no
    branch on the data, so its loads are in flight together (measured: +12% collisions
    per second for spheres at ``N = 32000``).
    """
    nx, ny, nz = bk.ncell[0], bk.ncell[1], bk.ncell[2]
    # a record of two lines (a needle's: the axis and angular velocity are in the second)
    two_lines = p.pos.strides[0] > 64
    for dz in range(lo[2], hi[2] + 1):
        z = wrap(cz + dz, nz)
        for dy in range(lo[1], hi[1] + 1):
            y = wrap(cy + dy, ny)
            for dx in range(lo[0], hi[0] + 1):
                h = larger(np.int64(bk.head[cell_flat(bk, wrap(cx + dx, nx), y, z)]), 0)
                prefetch(p.pos, h)
                if two_lines:
                    prefetch(p.mass, h)
                prefetch(bk.nxt, h)
    if not prefetch_second(p):
        return
    # and, where the model asks for it (needles), the second of each cell (a fifth of
    # the candidates at n L^3 = 0.72): its index is in the line of nxt the pass above
    # asked for; again without a branch on the data
    for dz in range(lo[2], hi[2] + 1):
        z = wrap(cz + dz, nz)
        for dy in range(lo[1], hi[1] + 1):
            y = wrap(cy + dy, ny)
            for dx in range(lo[0], hi[0] + 1):
                h = larger(np.int64(bk.head[cell_flat(bk, wrap(cx + dx, nx), y, z)]), 0)
                s = larger(np.int64(bk.nxt[h]), 0)
                prefetch(p.pos, s)
                if two_lines:
                    prefetch(p.mass, s)

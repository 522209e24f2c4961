"""Linked cells: at least one interaction range wide, per cell a doubly linked list or a
block of members.

A particle's prediction covers the 27 cells around its own; its cell crossing is an
event of its own (``crossing``), which the loop handles by searching only the layer of 9
cells the move brings into reach.

Two layouts, chosen by the model (``hooks.block_cells``, a constant of its kernels, so
each model compiles one):

- linked lists (needles): ``head[c]``, ``nxt[i]``, ``prv[i]``; each candidate's label
  comes from the one before it, so a scan's loads wait on one another;
- blocks (spheres): ``members[c, :]``, the labels of cell ``c``'s particles, then ``-1``
  up to the block's width, ``count[c]`` of them and each particle's ``slot`` in its
  block; a particle joins at the end and leaves by moving the last one into its slot.
  A scan's loads of the blocks are independent of one another, all in flight at once.
  The width is a bound on a cell's occupancy that no state of the model can exceed
  (``block_capacity``: the spheres' excluded volume); an insert into a full block is
  counted (``cell_overflows``) and refused by the engine, never written.
"""

import math

import numpy as np
from numba import njit

from ..vec import JIT, larger, prefetch
from .boundaries import face_open
from .hooks import block_cells, prefetch_second

#: relative margin of ``block_capacity`` for the round-off of positions and contacts
_CAPACITY_MARGIN = 1e-9


def block_capacity(cell_size, spacing):
    """The most points at mutual distances of at least ``spacing`` in a box of sides
    ``cell_size``, bounded from above (each with a relative margin for round-off).

    Two bounds, the smaller taken. Cut each side into ``k_a = ceil(sqrt(3) s_a / d)``
    half-open parts: two points in one part are closer than its diagonal, at most
    ``d``, so each holds at most one, ``prod(k_a)`` in all (8 for cells less than
    ``2 / sqrt(3) = 1.155`` diameters wide, the spheres' cells in all but small or
    dilute boxes). And the balls of diameter ``d`` around the points lie in the box
    grown by ``d``; repeated periodically, these boxes make a packing, whose density is at
    most ``pi / sqrt(18)`` (Kepler's bound, Hales' theorem): ``N <= sqrt(2) prod(s_a +
    d) / d^3``.

    Parameters
    ----------
    cell_size : array_like (3,)
        The sides of a cell.
    spacing : float
        The smallest distance of two centres (the smallest diameter, for spheres).

    Returns
    -------
    int
    """
    s = np.asarray(cell_size, dtype=np.float64) * (1.0 + _CAPACITY_MARGIN)
    d = float(spacing) * (1.0 - _CAPACITY_MARGIN)
    parts = int(np.prod(np.ceil(math.sqrt(3.0) * s / d)))
    kepler = int(math.floor(math.sqrt(2.0) * float(np.prod(s + d)) / d**3))
    return max(min(parts, kepler), 1)


def block_width(capacity):
    """A block's width for ``capacity`` members: a power of two up to 16, a multiple of
    16 above, so that a block of 32-bit labels never straddles a cache line more than it
    must (the blocks start on one: ``state.carve``)."""
    w = 1
    while w < min(capacity, 16):
        w *= 2
    return w if capacity <= 16 else -(-capacity // 16) * 16


@njit(**JIT, inline="always")
def cell_coords(bk, c):
    nx = bk.ncell[0]
    ny = bk.ncell[1]
    return c % nx, (c // nx) % ny, c // (nx * ny)


@njit(**JIT, inline="always")
def cell_flat(bk, cx, cy, cz):
    return cx + bk.ncell[0] * (cy + bk.ncell[1] * cz)


@njit(**JIT, inline="always")
def cell_insert(p, bk, i, c):
    """Put ``i`` into cell ``c``: at the head of its list, or at the end of its block."""
    bk.cell[i] = c
    if block_cells(p):
        s = bk.count[c]
        if s < bk.members.shape[1]:
            bk.members[c, s] = i
            bk.slot[i] = s
            bk.count[c] = s + 1
        else:
            bk.slot[i] = -1
            bk.counters[0].cell_overflows += 1
        return
    h = bk.head[c]
    bk.nxt[i] = h
    bk.prv[i] = -1
    if h >= 0:
        bk.prv[h] = i
    bk.head[c] = i


@njit(**JIT, inline="always")
def cell_remove(p, bk, i):
    """Take ``i`` out of its cell (a block's last member moves into its slot)."""
    c = bk.cell[i]
    if block_cells(p):
        s = bk.slot[i]
        if s < 0:
            return
        last = bk.count[c] - 1
        m = bk.members[c, last]
        bk.members[c, s] = m
        bk.slot[m] = s
        bk.members[c, last] = -1
        bk.count[c] = last
        return
    a = bk.prv[i]
    b = bk.nxt[i]
    if a >= 0:
        bk.nxt[a] = b
    else:
        bk.head[c] = b
    if b >= 0:
        bk.prv[b] = a


@njit(**JIT, inline="always")
def clear_cells(p, bk):
    """Every cell empty."""
    if block_cells(p):
        bk.members[:] = -1
        bk.count[:] = 0
    else:
        bk.head[:] = -1


@njit(**JIT, inline="always")
def prefetch_own_links(p, bk, i):
    """Start loading what taking ``i`` out of its cell reads first: its links, or its
    slot."""
    if block_cells(p):
        prefetch(bk.slot, i)
    else:
        prefetch(bk.nxt, i)
        prefetch(bk.prv, i)


@njit(**JIT, inline="always")
def prefetch_unlink(p, bk, i):
    """Start loading what taking ``i`` (its links in cache) out of its cell writes: its
    neighbours' links, or its block and the block's count."""
    if block_cells(p):
        c = bk.cell[i]
        prefetch(bk.members, c)
        prefetch(bk.count, c)
    else:
        prefetch(bk.nxt, larger(np.int64(bk.prv[i]), 0))
        prefetch(bk.prv, larger(np.int64(bk.nxt[i]), 0))


@njit(**JIT, inline="always")
def prefetch_cell(p, bk, c):
    """Start loading the start of cell ``c``: its head, or its block."""
    if block_cells(p):
        prefetch(bk.members, c)
    else:
        prefetch(bk.head, c)


@njit(**JIT, inline="always")
def prefetch_entry(p, bk, c):
    """Start loading what putting a particle into cell ``c`` touches."""
    if block_cells(p):
        prefetch(bk.count, c)
        prefetch(bk.members, c)
    else:
        prefetch(bk.head, c)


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
    if block_cells(p):
        # the blocks hold the labels: no chain to start
        for dz in range(lo[2], hi[2] + 1):
            z = wrap(cz + dz, nz)
            for dy in range(lo[1], hi[1] + 1):
                y = wrap(cy + dy, ny)
                for dx in range(lo[0], hi[0] + 1):
                    prefetch(bk.members, cell_flat(bk, wrap(cx + dx, nx), y, z))
        return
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

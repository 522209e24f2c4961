"""Placing hard spheres without overlap in a periodic cube (the scene builder of
``models.spheres``).

``place`` builds a homogeneous fluid in three steps, on cells at least a diameter wide:

1. random sequential addition at a working diameter ``d0 <= sigma`` small enough that
   addition is quick (packing fraction ``RSA_FRACTION`` at ``d0``), cell by cell: each
   cell gets its share of the spheres (as equal as the numbers allow), each sphere the
   first of up to ``CELL_TRIES`` uniform trial points of its cell no closer than ``d0``
   to a sphere placed before (else a point anywhere). Cell by cell, the search stays in
   the caches and the spheres come out numbered along the cells. No lattice is ever
   present, so no lattice order has to be melted away;
2. at ``sigma``, pairs closer than ``sigma`` are pushed apart along their line of
   centres to ``sigma (1 + PUSH_MARGIN)``, in rounds, until none is left;
3. ``equilibration_sweeps(phi)`` sweeps of hard-sphere Monte Carlo (``_melt``) bring the
   pair structure the push leaves (too many pairs just beyond the margin, too few
   farther out) to the equilibrium one.

Long-wavelength density fluctuations start below their equilibrium level (equal shares
per cell), as they did from the lattice this replaces; the dynamics brings them up
within a sound crossing time. Should addition or the push stall (a box of a few
diameters), ``place`` falls back on a face-centred lattice melted by ``_melt``: slower
(200 sweeps) but sure. Measured figures: ``benchmarks/bench_build.py``.
"""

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
def _try_add(i, x0, y0, z0, width, pos, d0, side, nc, head, nxt, prv, cell, tries):
    """Sphere ``i`` at a uniform random point of the cube ``(x0, y0, z0) + [0, width)^3``
    no closer than ``d0`` to any sphere placed; ``tries`` trial points at most. Returns
    success."""
    for _ in range(tries):
        x = x0 + width * np.random.random()  # noqa: NPY002
        y = y0 + width * np.random.random()  # noqa: NPY002
        z = z0 + width * np.random.random()  # noqa: NPY002
        if _closest2(x, y, z, i, pos, side, nc, head, nxt, d0 * d0) >= d0 * d0:
            pos[i, 0] = x
            pos[i, 1] = y
            pos[i, 2] = z
            _push(i, _cell_of(x, y, z, side, nc), head, nxt, prv, cell)
            return True
    return False


@njit(**_JIT)
def _add(pos, d0, side, nc, counts, head, nxt, prv, cell, seed):
    """Step 1 of ``place``: ``counts[c]`` spheres into cell ``c`` at working diameter
    ``d0``, the cells in order (so that the spheres come out numbered along the cells and
    the search stays in the caches); a sphere that does not fit its cell goes anywhere.
    Returns the number placed."""
    np.random.seed(seed)  # noqa: NPY002 (numba supports the legacy API only)
    head[:] = -1  # spheres not placed yet are in no cell, so never looked at
    h = side / nc
    i = 0
    stray = 0
    for c in range(nc * nc * nc):
        x0, y0, z0 = h * (c // (nc * nc)), h * ((c // nc) % nc), h * (c % nc)
        for _ in range(counts[c]):
            if _try_add(i, x0, y0, z0, h, pos, d0, side, nc, head, nxt, prv, cell,
                        CELL_TRIES):
                i += 1
            else:
                stray += 1
    for _ in range(stray):
        if not _try_add(i, 0.0, 0.0, 0.0, side, pos, d0, side, nc, head, nxt, prv, cell,
                        100 * pos.shape[0] + 10_000):
            return i
        i += 1
    return i


@njit(**_JIT)
def _push_apart(pos, diameter, margin, side, nc, head, nxt, prv, cell, active, max_rounds):
    """Step 2 of ``place`` in place: a pair closer than ``diameter`` is pushed apart along
    its line of centres to ``diameter * (1 + margin)``, sphere by sphere. A round
    looks at the spheres moved in the round before (all in the first): a pair's distance
    changes only when one of the two moves, so a round that moves nothing leaves no
    pair closer than ``diameter``. Returns the rounds taken, ``-1`` if ``max_rounds``
    were not enough. ``active`` is work space of ``n`` booleans."""
    n = pos.shape[0]
    target = diameter * (1.0 + margin)
    h = side / nc
    span = 1 if nc >= 3 else 0
    _cell_lists(pos, side, nc, head, nxt, prv, cell)
    active[:] = True
    for rounds in range(max_rounds):
        pushed = 0
        for i in range(n):
            if not active[i]:
                continue
            active[i] = False
            cx = min(int(pos[i, 0] / h), nc - 1)
            cy = min(int(pos[i, 1] / h), nc - 1)
            cz = min(int(pos[i, 2] / h), nc - 1)
            for dx in range(-span, span + 1):
                x_ = _wrap(cx + dx, nc)
                for dy in range(-span, span + 1):
                    y_ = _wrap(cy + dy, nc)
                    for dz in range(-span, span + 1):
                        j = head[(x_ * nc + y_) * nc + _wrap(cz + dz, nc)]
                        while j >= 0:
                            k = nxt[j]  # before j may move to another cell's list
                            if j != i:
                                ex = _image(pos[i, 0] - pos[j, 0], side)
                                ey = _image(pos[i, 1] - pos[j, 1], side)
                                ez = _image(pos[i, 2] - pos[j, 2], side)
                                r2 = ex * ex + ey * ey + ez * ez
                                if r2 < diameter * diameter:
                                    pushed += 1
                                    r = math.sqrt(r2)
                                    if r == 0.0:  # coincident: any direction will do
                                        ex, r = 1.0, 1.0
                                    a = 0.5 * (target - r) / r
                                    _shift(i, a * ex, a * ey, a * ez, pos, side, nc, head,
                                           nxt, prv, cell)
                                    _shift(j, -a * ex, -a * ey, -a * ez, pos, side, nc,
                                           head, nxt, prv, cell)
                                    active[i] = True
                                    active[j] = True
                            j = k
        if pushed == 0:
            return rounds
    return -1


@njit(**_JIT)
def _shift(i, dx, dy, dz, pos, side, nc, head, nxt, prv, cell):
    """Move sphere ``i`` by ``(dx, dy, dz)``, wrapped into the box, keeping its cell."""
    x = pos[i, 0] + dx
    y = pos[i, 1] + dy
    z = pos[i, 2] + dz
    _move(i, x - side * math.floor(x / side), y - side * math.floor(y / side),
          z - side * math.floor(z / side), pos, side, nc, head, nxt, prv, cell)


@njit(**_JIT)
def _move(i, x, y, z, pos, side, nc, head, nxt, prv, cell):
    """Put sphere ``i`` at ``(x, y, z)`` and into the list of that point's cell."""
    pos[i, 0] = x
    pos[i, 1] = y
    pos[i, 2] = z
    c = _cell_of(x, y, z, side, nc)
    if c != cell[i]:
        _move_to_cell(i, c, head, nxt, prv, cell)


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
                _move(i, x, y, z, pos, side, nc, head, nxt, prv, cell)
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


#: packing fraction of the random sequential addition at the working diameter (its
#: jamming limit is 0.384). Cell by cell with equal shares, addition slows down well
#: before that: for 10^5 spheres 0.6 s at 0.2 but 4.3 s at 0.25, with the same push after
#: it (9 rounds at phi = 0.3)
RSA_FRACTION = 0.2
#: pairs pushed apart go this much (relative) beyond contact: pushing to contact only
#: leaves the next push to undo it (at phi = 0.45, 138 rounds instead of 18 with 0.05),
#: and a wider margin leaves less excess at contact for the Monte Carlo to remove
#: (at phi = 0.3, addition at 0.25, after 10 sweeps: largest deviation of g(r) from
#: equilibrium 8 counting errors with 0.02, 3.5 with 0.1, 2.4 with 0.15)
PUSH_MARGIN = 0.15
#: plain Monte Carlo sweeps after the push at packing fractions up to 0.3, and at 0.45
#: (``equilibration_sweeps``; ``tests/test_scene_structure.py`` compares the pair
#: structure with that of the gas after 20 elastic collisions per sphere). Measured on
#: 20,000 spheres, the largest deviation of g(r) in [1, 1.6) diameters in counting
#: errors (the test allows 4): at 0.3, 21.6 after no sweep, 4.1 after 10, 2.7 after 20;
#: at 0.45 (addition at 0.25), 12 after 50, 5 after 150, 3 after 200: caged spheres
#: relax slowly
SWEEPS_DILUTE, SWEEPS_DENSE = 20, 200
#: trial points of a sphere in its own cell before it is placed anywhere
CELL_TRIES = 100
#: Monte Carlo step (half-width of the uniform trial displacement), in diameters
STEP = 0.2


def equilibration_sweeps(packing_fraction):
    """Monte Carlo sweeps ``place`` runs after the push: ``SWEEPS_DILUTE`` up to a packing
    fraction of 0.3, rising exponentially to ``SWEEPS_DENSE`` at 0.45."""
    if packing_fraction <= 0.3:
        return SWEEPS_DILUTE
    x = min(1.0, (packing_fraction - 0.3) / 0.15)
    return int(round(SWEEPS_DILUTE * (SWEEPS_DENSE / SWEEPS_DILUTE) ** x))


def place(n, side, diameter, rng, sweeps=None):
    """Centres of ``n`` non-overlapping spheres of ``diameter`` in a periodic cube of edge
    ``side``, a homogeneous fluid (the module's docstring says how).

    Parameters
    ----------
    n : int
        Number of spheres.
    side : float
        Edge of the cube.
    diameter : float
        Sphere diameter ``sigma``.
    rng : numpy.random.Generator
        Source of the seeds.
    sweeps : int, optional
        Plain Monte Carlo sweeps after the push; default ``equilibration_sweeps`` of the
        packing fraction.

    Returns
    -------
    numpy.ndarray
        ``(n, 3)`` centres in ``[0, side)``.

    Raises
    ------
    ValueError
        If the spheres could not be placed.
    """
    phi = n * math.pi * diameter**3 / (6.0 * side**3)
    if sweeps is None:
        sweeps = equilibration_sweeps(phi)
    d0 = diameter * min(1.0, (RSA_FRACTION / phi) ** (1.0 / 3.0))
    # no more cells than 64 per sphere (every packing fraction over 0.0082 keeps its
    # diameter-wide cells): a dilute box would need memory for its volume
    nc = max(1, int(min(side / diameter, (64.0 * n) ** (1.0 / 3.0))))
    if nc < 3:
        nc = 1
    pos = np.zeros((n, 3))
    head = np.empty(nc**3, np.int64)
    links = np.empty((3, n), np.int64)
    # as equal shares of the cells as can be: no more density fluctuation than needed
    counts = np.full(nc**3, n // nc**3, np.int64)
    counts[rng.choice(nc**3, size=n % nc**3, replace=False)] += 1
    if _add(pos, d0, side, nc, counts, head, links[0], links[1], links[2],
            rng.integers(2**62)) < n:
        return _place_on_lattice(n, side, diameter, rng)
    active = np.empty(n, np.bool_)
    if _push_apart(pos, diameter, PUSH_MARGIN, side, nc, head, links[0], links[1], links[2],
                   active, 1000) < 0:
        return _place_on_lattice(n, side, diameter, rng)
    # at the diameter now, so _melt only runs the sweeps asked
    if _melt(pos, side, diameter, STEP * diameter, sweeps, sweeps,
             rng.integers(2**62)) < diameter:
        return _place_on_lattice(n, side, diameter, rng)
    return pos % side


def _place_on_lattice(n, side, diameter, rng):
    """The sure way: a face-centred lattice (vacancies at random) melted by ``_melt``."""
    cells = _fcc_cells(n, side)
    a = side / np.asarray(cells, dtype=float)
    basis = np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]])
    grid = np.stack(np.meshgrid(*[np.arange(c) for c in cells], indexing="ij"),
                    axis=-1).reshape(-1, 3)
    sites = ((grid[:, None, :] + basis[None, :, :]).reshape(-1, 3) + 0.25) * a
    # sites stay in lattice order, so neighbours stay close in memory
    positions = sites[np.sort(rng.choice(len(sites), size=n, replace=False))].copy()
    # where the lattice sites are closer than a diameter, the Monte Carlo grows the
    # spheres from the closest distance up to the diameter (a fluid compression)
    reached = _melt(positions, side, diameter, STEP * diameter, 200, 20_000,
                    rng.integers(2**62))
    if reached < diameter:
        raise ValueError(f"packing fraction {n * math.pi * diameter**3 / (6 * side**3)}: "
                         f"could not place {n} spheres without overlap")
    return positions % side

"""Relabelling the particles of a built engine along the Morton curve of its cells.

A large scene is labelled in spatial order when its engine is built (``spatial_order``),
so that the particles a prediction visits sit close in memory. The gas diffuses and that
order decays (``docs/performance.md``, "Built: periodic re-sorting"): ``permute``
relabels a running engine in place, every per-particle array of its state and
bookkeeping at once, so that the event loop goes on as it would have under the old
labels (up to the order of events at exactly the same time).

What a relabelling keeps, and why the run stays the same run:

- every particle's state, pending events and history move with it (its record, its
  collision and cell-crossing slots, its counters, its last collision, its images);
- labels stored as values (a pending collision's partner, the last partner, the cell
  lists' links and heads) are mapped to the new labels; negative ones (none, a wall's
  face) are kept;
- each cell's list keeps its order, so every prediction visits its candidates in the
  same sequence as before (only the labels differ);
- the tournament tree is rebuilt from the event times (``tree_build``): a node's winner
  is a function of the leaves below it, so the tree is the one the loop would keep,
  except where two events have exactly the same time (the lower label wins).

The permutation is of NumPy arrays in place (the compiled loop holds these same
arrays); ``BOOK_FIELDS`` classifies every field of the bookkeeping, so that a field
added to ``state.Book`` and not classified here is refused rather than left behind.
"""

import numpy as np

from .tree import tree_build

#: How each field of ``state.Book`` is relabelled: ``"state"``, a per-particle array
#: moved with its particle; ``"label"``, a per-particle array of labels, moved and
#: mapped; ``"cells"``, per cell, holding labels (mapped, not moved); ``"tree"``, rebuilt;
#: ``None``, not per particle (or scratch of one prediction, dead between events).
BOOK_FIELDS = {
    "box": None, "ncell": None, "cell_size": None,
    "cell": "state", "head": "cells", "nxt": "label", "prv": "label",
    "coll_time": "state", "coll_kind": "state", "coll_partner": "label",
    "coll_pcount": "state", "cross_time": "state", "cross_dir": "state",
    "coll_count": "state", "tlast": "state", "last_partner": "label",
    "last_side": "state", "tree": "tree", "tree_time": "tree", "image": "state",
    "counters": None, "settings": None,
    "scan_n": None, "scan_idx": None, "scan_order": None, "scan_val": None,
}


def _spread_bits(x):
    """The 21 low bits of each integer of ``x`` spaced three apart (for a Morton code)."""
    x = np.asarray(x, dtype=np.uint64) & np.uint64(0x1FFFFF)
    out = np.zeros_like(x)
    for b in range(21):
        out |= ((x >> np.uint64(b)) & np.uint64(1)) << np.uint64(3 * b)
    return out


def morton_order(c):
    """Permutation listing cells ``c`` (``(n, 3)`` integer coordinates, non-negative)
    along a Morton curve, equal cells in their given order (a stable sort).

    The bits are spread once per coordinate value, not per particle: a box has a few
    hundred cells a side, so the tables are small and the particles' keys are three
    look-ups (measured with the sort, ``4 x 10^5`` particles, a loaded machine: 130-160
    ms against 200-220 ms bit by bit)."""
    c = np.asarray(c, dtype=np.int64)
    key = np.zeros(len(c), np.uint64)
    for k in range(3):
        table = _spread_bits(np.arange(int(c[:, k].max(initial=0)) + 1)) << np.uint64(k)
        key |= table[c[:, k]]
    return np.argsort(key, kind="stable")


def cell_order(bk):
    """The permutation that lists the particles along the Morton curve of the cells they
    are in now (``bk.cell``, the cells the loop keeps them in, not a fresh floor of their
    positions: a particle on a cell face is in the cell its crossing took it to).

    ``order[k]`` is the current label of the particle that gets label ``k``; the
    particles of one cell keep their relative order."""
    flat = np.asarray(bk.cell)
    nx, ny = int(bk.ncell[0]), int(bk.ncell[1])
    c = np.stack([flat % nx, (flat // nx) % ny, flat // (nx * ny)], axis=1)
    return morton_order(c)


def _records(particles, n):
    """Arrays that together hold every field of ``particles``, each field in exactly one:
    the records (``ParticleModel.pack`` keeps a particle's fields in one row of a
    buffer, ``state.carve``) as whole rows where the fields lie in one, else the fields.

    Why whole rows: permuting a 128-byte record at once moves each line once, where
    field by field moves it once per field (measured at ``10^5`` needles: 24 ms for the
    eight fields, a few ms for the rows)."""
    groups, out = {}, []
    for a in particles:
        base = a.base
        if (base is None or a.dtype != np.float64 or a.ndim not in (1, 2)
                or not (a.ndim == 1 or a.strides[1] == a.itemsize)
                or not isinstance(base, np.ndarray) or not base.flags.c_contiguous):
            out.append(a)
            continue
        groups.setdefault((id(base), a.strides[0]), []).append(a)
    for (_, stride), fields in groups.items():
        base = fields[0].base
        start = min(a.ctypes.data for a in fields)
        end = max(a.ctypes.data + (a.shape[1] if a.ndim == 2 else 1) * a.itemsize
                  for a in fields)
        offset = start - base.ctypes.data
        width = (end - start) // 8
        if (len(fields) == 1 or end - start > stride or (start - end) % 8
                or offset < 0 or offset + (n - 1) * stride + 8 * width > base.nbytes):
            out.extend(fields)
            continue
        out.append(np.ndarray((n, width), np.float64, buffer=base, offset=offset,
                              strides=(stride, 8)))
    return out


def _mapped(labels, inverse):
    """``labels`` mapped through ``inverse`` (new label of each old one), negative
    entries (no particle, a wall's face) kept."""
    return np.where(labels >= 0, inverse[np.maximum(labels, 0)], labels)


def permute(particles, bk, perm):
    """Relabel an engine's particles in place: old label ``perm[k]`` becomes ``k``.

    Parameters
    ----------
    particles : namedtuple of ndarray
        The model's particle state (``ParticleModel.pack``); every field per particle.
    bk : state.Book
        The bookkeeping, between two events (any time the loop has returned).
    perm : ndarray (n,) of int
        A permutation of ``range(n)``.

    Returns
    -------
    ndarray (n,) of int64
        The inverse permutation: ``inverse[old] = new``.
    """
    n = bk.cell.shape[0]
    perm = np.asarray(perm, dtype=np.int64)
    if perm.shape != (n,):
        raise ValueError(f"a permutation of {n} particles expected, got shape {perm.shape}")
    if n and (perm.min() < 0 or perm.max() >= n or np.bincount(perm, minlength=n).max() != 1):
        raise ValueError("not a permutation")
    inverse = np.empty(n, np.int64)
    inverse[perm] = np.arange(n)
    unknown = set(bk._fields) ^ set(BOOK_FIELDS)
    if unknown:
        raise RuntimeError(f"relabel.BOOK_FIELDS does not classify {sorted(unknown)}")
    for a in particles:
        if a.shape[0] != n:
            raise RuntimeError("a particle field that is not per particle")
    for a in _records(particles, n):
        a[...] = a[perm]
    for name, how in BOOK_FIELDS.items():
        a = getattr(bk, name)
        if how == "state":
            a[...] = a[perm]
        elif how == "label":
            a[...] = _mapped(a[perm], inverse)
        elif how == "cells":
            a[...] = _mapped(a, inverse)
    tree_build(bk)
    return inverse

"""The complete binary tournament tree over particles: the earliest pending event.

Leaf ``leaves + i`` holds particle ``i``'s earliest event time (collision slot or cell
crossing); every inner node keeps the index and time of its subtree's winner, so that
``tree[1]`` is the next event and an update replays one path, ``O(log N)``.
"""

import numpy as np
from numba import njit

from ..vec import JIT, prefetch, smaller


@njit(**JIT, inline="always")
def tree_update(bk, i):
    """Particle ``i``'s event time changed: replay its path to the root.

    Every node keeps the winner's time next to its index, so the replay reads the two
    children of each node (adjacent in memory) instead of two particles' times at random
    places; it stops where the winner and its time are unchanged.
    """
    t = smaller(bk.coll_time[i], bk.cross_time[i])
    tt = bk.tree_time
    tree = bk.tree
    node = tree.shape[0] // 2 + i
    tt[node] = t
    node //= 2
    while node >= 1:
        a = 2 * node
        ta = tt[a]
        tb = tt[a + 1]
        if ta <= tb:
            w = tree[a]
        else:
            w = tree[a + 1]
            ta = tb
        if tree[node] == w and tt[node] == ta:
            break
        tree[node] = w
        tt[node] = ta
        node //= 2


@njit(**JIT)
def tree_build(bk):
    tree = bk.tree
    tt = bk.tree_time
    leaves = tree.shape[0] // 2
    n = bk.cell.shape[0]
    for k in range(leaves):
        tree[leaves + k] = k
        tt[leaves + k] = min(bk.coll_time[k], bk.cross_time[k]) if k < n else np.inf
    for node in range(leaves - 1, 0, -1):
        a = 2 * node
        if tt[a] <= tt[a + 1]:
            tree[node] = tree[a]
            tt[node] = tt[a]
        else:
            tree[node] = tree[a + 1]
            tt[node] = tt[a + 1]


@njit(**JIT, inline="always")
def runner_up(bk):
    """The likely next event's particle: the earliest of the subtrees that the winner
    beat at the top four levels of the tree (the runner-up is among them 15 times in 16;
    the nodes are in cache)."""
    tree = bk.tree
    tt = bk.tree_time
    w = tree[1]
    node = 1
    best = np.inf
    r = w
    for _ in range(4):
        a = 2 * node
        if a >= tree.shape[0]:
            break
        if tree[a] == w:
            other, node = a + 1, a
        else:
            other, node = a, a + 1
        if tt[other] < best:
            best = tt[other]
            r = tree[other]
    return r


@njit(**JIT, inline="always")
def prefetch_tree_path(bk, i):
    """Start loading the nodes that ``tree_update(bk, i)`` will read, while a prediction
    runs: their addresses are known before the new time is (the top levels stay in
    cache and are left out)."""
    node = bk.tree.shape[0] // 2 + i
    while node >= 64:
        prefetch(bk.tree_time, node)
        prefetch(bk.tree, node)
        node //= 2

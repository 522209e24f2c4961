"""How a needle prediction's candidates fall through its filters, and what a search costs.

Replays, in Python with the package's own compiled kernels, the full prediction of a
sample of needles in a gas at ``n L^3 = 0.72`` after one collision per particle (every
needle synchronised to one time): the candidates of the 27 cells, how many pass the
bounding spheres within the search horizon (``sphere_miss``, ``window``), the planes of
rotation (``plane_window``) and the first step (``first_step``), how many of those the
earliest-first order searches, and how many find a contact. Then, for a quarter of the
sample, the searches again through ``search_contact``'s Python form with counting
wrappers: evaluations of the axes in conservative advancement, of the contact function,
of ``_refine`` and of ``_valid_contact`` per search. Each evaluation of the axes or of
``f`` is two sines and cosines.

``--discs`` adds a filter that was considered and not built: each rotating rod stays in
the disc of radius ``L/2`` its axis sweeps, so the rods can touch only where the two
discs' chords on the line where their planes meet overlap. Counted are the pairs it
rejects (a necessary condition in closed form, and the exact one on a grid of times),
and the searches and contacts among them.

Run:  python benchmarks/pair_stages.py [--n 10000] [--sample 2000] [--discs]
"""

import argparse
import collections
import math

import numpy as np

import ase_needles
from ase_needles.engine.loop import search_horizon, synchronise
from ase_needles.models import needle_kernels as nk


def candidates(p, bk, i):
    """``(j, shift)`` of every needle in the 27 cells around ``i``."""
    c0 = [int(math.floor(p.pos[i, k] / bk.cell_size[k])) % bk.ncell[k] for k in range(3)]
    out = []
    for dz in (-1, 0, 1):
        for dy in (-1, 0, 1):
            for dx in (-1, 0, 1):
                cc, shift = [c0[0] + dx, c0[1] + dy, c0[2] + dz], np.zeros(3)
                for k in range(3):
                    if cc[k] < 0:
                        cc[k] += bk.ncell[k]
                        shift[k] = -bk.box[k]
                    elif cc[k] >= bk.ncell[k]:
                        cc[k] -= bk.ncell[k]
                        shift[k] = bk.box[k]
                j = bk.head[(cc[2] * bk.ncell[1] + cc[1]) * bk.ncell[0] + cc[0]]
                while j >= 0:
                    if j != i:
                        out.append((j, shift))
                    j = bk.nxt[j]
    return out


def disc_tests(r, v, w1, w2, lo, hi, reach=0.5, grid=400):
    """Whether the disc filter rejects the pair in ``[lo, hi)``: ``(closed form, exact
    on a grid)``. Closed form: ``g^2 + 2 a^2 + 2 b^2 <= 4 R^2`` (from ``sqrt(x) + sqrt(y)
    <= sqrt(2 (x + y))``), with ``a, b`` the distances of the centres from the line of
    the planes and ``g`` their separation along it, all linear in time."""
    n1, n2 = w1 / np.linalg.norm(w1), w2 / np.linalg.norm(w2)
    e = np.cross(n1, n2)
    s = np.linalg.norm(e)
    if s < 1e-6:
        return False, False
    e /= s
    g0, g1, a0, a1 = e @ r, e @ v, n2 @ r / s, n2 @ v / s
    b0, b1 = n1 @ r / s, n1 @ v / s
    qa = g1 * g1 + 2 * a1 * a1 + 2 * b1 * b1
    qb = 2 * (g0 * g1 + 2 * a0 * a1 + 2 * b0 * b1)
    qc = g0 * g0 + 2 * a0 * a0 + 2 * b0 * b0 - 4 * reach * reach
    disc = qb * qb - 4 * qa * qc
    if disc <= 0:
        closed = True
    else:
        sq = math.sqrt(disc)
        closed = not max(lo, (-qb - sq) / (2 * qa)) < min(hi, (-qb + sq) / (2 * qa))
    exact = True
    for t in np.linspace(lo, hi, grid):
        x = r + v * t
        a, b, g = n2 @ x / s, n1 @ x / s, e @ x
        if (abs(a) <= reach and abs(b) <= reach and abs(g) <= math.sqrt(reach**2 - a * a)
                + math.sqrt(reach**2 - b * b)):
            exact = False
            break
    return closed, exact


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=10_000)
    parser.add_argument("--sample", type=int, default=2000)
    parser.add_argument("--discs", action="store_true")
    args = parser.parse_args(argv)
    atoms = ase_needles.needle_gas(args.n, density=0.72, seed=1)
    dyn = ase_needles.EventDrivenDynamics(atoms, 1.0, restitution=0.8, progress=False)
    dyn.run_until(collisions_per_particle=1)
    p, bk = dyn.engine.particles, dyn.engine.book
    synchronise(p, bk, float(np.max(p.tref)))
    span = search_horizon(bk.settings)
    st = bk.settings[0]
    graze, ca_steps, ca_switch = float(st["graze"]), int(st["ca_steps"]), float(st["ca_switch"])
    rng = np.random.default_rng(0)
    count = collections.Counter()
    evals = collections.Counter()
    # counting wrappers around what search_contact's Python form calls
    originals = {name: getattr(nk, name) for name in
                 ("_axes_at", "_contact_function", "_refine", "_valid_contact")}
    framed = nk.search_framed
    phase = ["main"]

    def counted(name, key):
        def wrapper(*a):
            evals[key if name != "_contact_function" else f"f, {phase[0]}"] += 1
            if name == "_refine":
                phase[0] = "refine"
                out = originals[name].py_func(*a)
                phase[0] = "main"
                return out
            return originals[name](*a)
        return wrapper

    searches = 0
    sample = rng.choice(args.n, args.sample, replace=False)
    for q, i in enumerate(sample):
        python_search = q % 4 == 0
        waiting = []
        for j, shift in candidates(p, bk, i):
            count["candidates"] += 1
            r, v = p.pos[i] - p.pos[j] - shift, p.vel[i] - p.vel[j]
            rt, vt = tuple(r), tuple(v)
            if nk.sphere_miss(rt, vt, 1.0, span):
                continue
            t_in, t_out = nk.window(rt, vt, 1.0)
            if not (t_in < span and t_out > 0.0):
                continue
            count["bounding spheres meet within the horizon"] += 1
            ui, uj = tuple(p.axis[i]), tuple(p.axis[j])
            wi, wj = tuple(p.angular_velocity[i]), tuple(p.angular_velocity[j])
            t_a, t_b = nk.plane_window(rt, vt, ui, wi, uj, wj, 1.0, 1.0)
            lo, hi = max(t_in, t_a, 0.0), min(t_out, t_b, span)
            if not lo < hi:
                continue
            count["and the planes of rotation"] += 1
            if args.discs:
                closed, exact = disc_tests(r, v, p.angular_velocity[i],
                                           p.angular_velocity[j], lo, hi)
                count["  of which the discs reject (closed form)"] += closed
                count["  of which the discs reject (exact, grid)"] += exact
            else:
                closed = False
            bound, _ = nk.first_step(rt, vt, ui, wi, uj, wj, 1.0, 1.0, lo, ca_switch)
            if bound < hi:
                count["and the first step (deferred)"] += 1
                waiting.append((bound, lo, hi, rt, vt, ui, wi, uj, wj, closed))
        waiting.sort(key=lambda a: a[0])
        best = span
        if python_search:
            for name in originals:
                setattr(nk, name, counted(name, name))
            # search_contact's Python form calls search_framed: its Python form too
            nk.search_framed = framed.py_func
        for bound, lo, hi, rt, vt, ui, wi, uj, wj, closed in waiting:
            if not bound < best:
                break
            search = nk.search_contact.py_func if python_search else nk.search_contact
            tau, _ = search(rt, vt, ui, wi, uj, wj, 1.0, 1.0, lo, min(hi, best), graze,
                            ca_steps, ca_switch)
            count["searched"] += 1
            searches += python_search
            if args.discs:
                count["  searched, rejected by the discs (closed form)"] += closed
            if tau < np.inf:
                count["contacts found"] += 1
                if args.discs:
                    count["  contacts found, rejected by the discs (must be 0)"] += closed
            best = min(best, tau)
        for name, f in originals.items():
            setattr(nk, name, f)
        nk.search_framed = framed
        count["predictions finding a contact within the horizon"] += best < span
    print(f"{args.n} needles at n L^3 = 0.72 after one collision per particle; "
          f"{args.sample} full predictions, horizon {span:.3f}")
    print("per full prediction:")
    for key, value in count.items():
        print(f"  {value / args.sample:7.3f}  {key}")
    print(f"per search ({searches} searches in Python):")
    for key in ("_axes_at", "f, main", "_refine", "f, refine", "_valid_contact"):
        print(f"  {evals[key] / max(searches, 1):7.2f}  {key}")


if __name__ == "__main__":
    main()

"""Collision-by-collision recording of an engine run and an independent pass-through check.

Nothing here calls the package's kernels. ``record`` drives an ``EventEngine`` one
collision at a time (``advance(collisions=c + 1)`` synchronises every needle at the
collision) and keeps the initial state and, for every collision, its time, the pair and
the two needles' states right after it. Between two of its collisions a needle flies
freely, so the log gives every trajectory exactly, and ``pass_throughs`` checks every
pair over every stretch in which neither of its needles collided:

- the relative motion is evaluated in free flight (NumPy, ``docs/collision_rules.md``) wherever
  the bounding spheres of some periodic image overlap, on a grid fine against the rotation
  (``<= 0.1 / (|w1| + |w2|)``) and the approach (``<= 0.02 R / |v12|``, ``R`` the mean
  half-length);
- a sign change of ``g = r12 . (u1 x u2) / |u1 x u2|``, the signed distance of the two
  lines, whose root (bisected to round-off; ``g`` must vanish there, which it does not
  where the rods turn parallel and the normal flips) lies inside both rods is a
  pass-through (a needle went through the other without a collision);
- across each collision of the pair itself ``g`` must keep its sign (the pair bounced
  back), checked with samples at ``1e-9, 1e-6, 1e-3`` of the stretches on either side.

``|g|`` below ``NOISE`` times the contact distance is round-off and carries no sign, and
roots within ``TIP`` (relative) of a rod's end may go either way. A needle pair closer
than ``R`` is the only way to touch, and the box holds at least ``3 R`` (the engine
refuses less), so only the 27 images around the minimum image need looking at.
"""

import math

import numpy as np

from ase_needles import engine as eng

#: |g| below this (relative to the contact distance) is round-off and carries no sign
NOISE = 1e-12
#: a root counts as inside a rod when |s| <= L/2 (1 - TIP) (tips are decided either way)
TIP = 1e-9
#: refuse checks needing more samples than this (keeps a test bounded)
MAX_SAMPLES = 40_000_000


class Log:
    """Initial state (arrays ``pos, vel, axis, omega``) at ``t0 = 0``, ``length`` and
    ``box``; per collision ``times``, ``pairs`` and ``states`` (the pair's two rows
    ``(pos, vel, axis, omega)`` after it); ``t_end``, the time the record ends;
    ``stalled``, whether it ended because a collision did not advance the time.

    Times count from the start of the record (``start``, the engine's time then), summed
    from the engine's own offsets with compensation: the engine's clock is a running
    float sum, good to an ulp of the absolute time (1e-12 at t = 4000), too coarse to
    place a collision relative to a free flight to round-off."""

    def __init__(self, engine):
        p = engine.particles
        self.start = engine.time
        self.t0 = 0.0
        self.pos = p.pos.copy()
        self.vel = p.vel.copy()
        self.axis = p.axis.copy()
        self.omega = p.angular_velocity.copy()
        self.length = p.length.copy()
        self.box = engine.book.box.copy()
        self.times = []
        self.pairs = []
        self.states = []
        self.t_end = 0.0
        self.stalled = False


def _row_state(p, i):
    return np.concatenate([p.pos[i], p.vel[i], p.axis[i], p.angular_velocity[i]])


def record(engine, collisions, t_end=np.inf, max_events=2_000_000, stop_on_stall=False):
    """Run ``engine`` for up to ``collisions`` collisions (or to the engine time
    ``t_end``), one at a time.

    Checks at every collision, independently of the engine's bookkeeping: every number
    finite, positions inside the box (to ``1e-12`` of it), and the collision strictly
    later than the previous one, with exactly two needles taking part. A collision at the
    same instant as the one before (the clock stalled, as in an inelastic collapse) fails,
    or with ``stop_on_stall`` ends the record (``log.stalled``). A call running out of
    ``max_events`` events without a collision fails, so nothing can hang.
    """
    log = Log(engine)
    p = engine.particles
    elapsed, carry = 0.0, 0.0  # Neumaier's compensated sum of the engine's offsets
    target = engine.collisions
    for _ in range(collisions):
        target += 1
        status = engine.advance(time=t_end, collisions=target, max_events=max_events)
        assert status != eng.Status.EVENT_BUDGET, f"{max_events} events without a collision"
        for a in p:
            assert np.all(np.isfinite(a)), "non-finite state"
        lo, hi = -1e-12 * log.box, log.box * (1 + 1e-12)
        assert np.all((p.pos >= lo) & (p.pos <= hi)), "position outside the box"
        step = float(engine.settings["sync_time"])  # since the previous synchronisation
        total = elapsed + step
        carry += (elapsed - total) + step if abs(elapsed) >= abs(step) else \
            (step - total) + elapsed
        elapsed = total
        if status != eng.Status.REACHED_COLLISIONS:
            break
        pair = np.nonzero(engine.book.tlast == 0.0)[0]
        if len(pair) != 2 or not step > 0.0:
            if stop_on_stall:
                log.stalled = True
                break
            raise AssertionError(f"collision {target} at {step!r} after the previous, "
                                 f"needles {pair} at that instant: the clock stalled")
        log.times.append(elapsed + carry)
        log.pairs.append((int(pair[0]), int(pair[1])))
        log.states.append(np.stack([_row_state(p, pair[0]), _row_state(p, pair[1])]))
    log.t_end = log.times[-1] if log.stalled and log.times else elapsed + carry
    return log


# ---------------------------------------------------------------------------------------
# free flight and line geometry in NumPy


def rotate(u, w, t):
    """Rodrigues rotation of unit rows ``u`` (perpendicular to ``w``) for times ``t``."""
    wn = np.linalg.norm(w, axis=-1, keepdims=True)
    k = w / np.where(wn > 0, wn, 1.0)
    ang = wn * t
    return u * np.cos(ang) + np.cross(k, u) * np.sin(ang)


def normal(u1, u2):
    """``u1 x u2`` for rows, as ``u1 x (u2 -+ u1)``: the difference of nearly equal
    components is exact, so the product keeps full relative precision for nearly parallel
    axes (the plain product has an absolute error ~1e-16)."""
    flip = np.where(np.einsum("ij,ij->i", u1, u2) >= 0, 1.0, -1.0)[:, None]
    return np.cross(u1, u2 - flip * u1)


def geometry(d, u1, u2):
    """``g`` (signed distance of the lines) and the closest-point parameters ``s1, s2``
    (``docs/collision_rules.md``, with ``1 - c^2`` written as ``|u1 x u2|^2``, exact to any
    angle), for rows; ``nan`` or ``inf`` for parallel lines."""
    n = normal(u1, u2)
    nn = np.einsum("ij,ij->i", n, n)
    with np.errstate(divide="ignore", invalid="ignore"):
        g = np.einsum("ij,ij->i", d, n) / np.sqrt(nn)
        s1 = -np.einsum("ij,ij->i", d, np.cross(u2, n)) / nn
        s2 = np.einsum("ij,ij->i", d, np.cross(n, u1)) / nn
    return g, s1, s2


def _ranges(starts, counts):
    """Concatenated ``arange(s, s + c)`` for every ``(s, c)``."""
    counts = np.asarray(counts, np.int64)
    total = int(counts.sum())
    if total == 0:
        return np.zeros(0, np.int64)
    first = np.repeat(np.cumsum(counts) - counts, counts)
    return np.repeat(np.asarray(starts, np.int64), counts) + np.arange(total) - first


class _Segments:
    """Free flights of every needle: ``t`` (start), ``x`` (state at the start: pos, vel,
    axis, omega), ``event`` (collision index, -1 for the initial state), stored at
    ``offset[i] + k`` for the ``k``-th flight of needle ``i``."""

    def __init__(self, log):
        n = len(log.pos)
        k = len(log.times)
        owner = np.concatenate([np.arange(n), np.array(log.pairs, np.int64).reshape(-1)])
        t = np.concatenate([np.full(n, log.t0), np.repeat(np.array(log.times, float), 2)])
        x0 = np.hstack([log.pos, log.vel, log.axis, log.omega])
        x = np.vstack([x0] + ([np.array(log.states).reshape(2 * k, 12)] if k else []))
        event = np.concatenate([np.full(n, -1), np.repeat(np.arange(k), 2)])
        order = np.lexsort((event, t, owner))  # by needle, then time
        self.t, self.x, self.event = t[order], x[order], event[order]
        self.count = np.bincount(owner, minlength=n)
        self.offset = np.cumsum(self.count) - self.count

    def at(self, s, t, cols):
        """Position and velocity (``cols = 6``) or the whole state (12) of flights ``s``
        at times ``t``."""
        x = self.x[s]
        dt = (t - self.t[s])[:, None]
        pos = x[:, 0:3] + x[:, 3:6] * dt
        if cols == 6:
            return np.hstack([pos, x[:, 3:6]])
        return np.hstack([pos, x[:, 3:6], rotate(x[:, 6:9], x[:, 9:12], dt), x[:, 9:12]])


def _pair_intervals(log, seg, pairs):
    """Stretches where neither needle of a pair collided, as arrays: needles ``i, j``,
    ``ta, tb``, the flights ``si, sj`` in force, and whether the pair collided with each
    other at ``ta`` (``hit_a``) and at ``tb`` (``hit_b``)."""
    pairs = np.asarray(pairs, np.int64).reshape(-1, 2)
    pi, pj = pairs[:, 0], pairs[:, 1]
    ci, cj = seg.count[pi], seg.count[pj]
    # one entry per flight start of either needle, per pair
    pid = np.concatenate([np.repeat(np.arange(len(pairs)), ci),
                          np.repeat(np.arange(len(pairs)), cj)])
    sidx = np.concatenate([_ranges(seg.offset[pi], ci), _ranges(seg.offset[pj], cj)])
    is_i = np.concatenate([np.ones(int(ci.sum()), bool), np.zeros(int(cj.sum()), bool)])
    t, ev = seg.t[sidx], seg.event[sidx]
    order = np.lexsort((ev, t, pid))
    pid, is_i, t, ev = pid[order], is_i[order], t[order], ev[order]
    # the flights of i and j in force from each entry on: running counts in the group
    group_start = np.r_[True, pid[1:] != pid[:-1]]
    gid = np.cumsum(group_start) - 1
    first = np.nonzero(group_start)[0]

    def running(mask):
        c = np.cumsum(mask)
        return c - np.r_[0, c][first][gid]

    si = seg.offset[pi[pid]] + running(is_i) - 1
    sj = seg.offset[pj[pid]] + running(~is_i) - 1
    last = np.r_[pid[1:] != pid[:-1], True]
    tb = np.where(last, log.t_end, np.r_[t[1:], 0.0])
    # a collision of the pair with each other gives two adjacent entries with its index
    same = (ev[1:] >= 0) & (ev[1:] == ev[:-1]) & (pid[1:] == pid[:-1])
    hit_a = np.r_[False, same]  # the stretch from the second of them starts in contact
    hit_b = np.r_[same[1:], False, False] & ~last  # the one before the first ends so
    # Where one of the needles collided with a third at the same instant just before
    # (a three-body chatter), the stretch marked is empty and dropped: the pair's
    # approach is the stretch before it, which ends at the same instant.
    empty = ~(tb > t)
    moved = np.nonzero(hit_b & empty & ~group_start)[0]
    while moved.size:
        hit_b[moved - 1] = True
        moved = moved - 1
        moved = moved[empty[moved] & ~group_start[moved]]
    keep = ~empty & (si >= seg.offset[pi[pid]]) & (sj >= seg.offset[pj[pid]])
    return dict(i=pi[pid[keep]], j=pj[pid[keep]], ta=t[keep], tb=tb[keep], si=si[keep],
                sj=sj[keep], hit_a=hit_a[keep], hit_b=hit_b[keep])


def candidate_pairs(log):
    """Pairs that could come within contact distance during the log: all pairs of small
    scenes; for large ones those closer than the contact distance plus twice the longest
    path any needle travels (a periodic k-d tree on the initial positions)."""
    n = len(log.pos)
    all_pairs = np.array(np.triu_indices(n, 1)).T
    if n <= 64:
        return all_pairs
    from scipy.spatial import cKDTree

    seg = _Segments(log)
    owner = np.repeat(np.arange(n), seg.count)
    t_next = np.r_[seg.t[1:], 0.0]
    t_next[seg.offset + seg.count - 1] = log.t_end
    path = np.bincount(owner, np.linalg.norm(seg.x[:, 3:6], axis=1) * (t_next - seg.t),
                       minlength=n)
    cut = log.length.max() * (1 + 1e-6) + 2 * path.max()
    if cut >= log.box.min() / 2:
        return all_pairs
    tree = cKDTree(np.mod(log.pos, log.box), boxsize=log.box)
    return tree.query_pairs(cut, output_type="ndarray")


_OFFSETS = np.array([[a, b, c] for a in (-1, 0, 1) for b in (-1, 0, 1) for c in (-1, 0, 1)
                     if (a, b, c) != (0, 0, 0)], float)


def _windows(d0, v, dur, reach, box):
    """Stretches of each interval in which a periodic image of the pair is within
    ``reach``: arrays ``k`` (interval), ``shift`` (added to ``d0``), ``lo, hi`` (times
    after the interval's start; an end of the interval is returned exactly).

    An interval is cut into chunks of relative displacement at most half the smallest box
    side. In a chunk the minimum image at its start is looked at, and the 26 around it
    only where a coordinate can come within ``reach`` of a box face."""
    speed = np.linalg.norm(v, axis=1)
    nchunk = np.maximum(np.ceil(speed * dur / (0.5 * box.min())), 1).astype(np.int64)
    k = np.repeat(np.arange(len(dur)), nchunk)
    c = _ranges(np.zeros(len(dur), np.int64), nchunk)
    width = dur[k] / nchunk[k]
    t0 = c * width
    t1 = np.where(c == nchunk[k] - 1, dur[k], (c + 1) * width)
    x = d0[k] + v[k] * t0[:, None]
    shift0 = -box * np.round(x / box)
    span = t1 - t0
    vk = v[k]
    far = np.any(np.abs(x + shift0) + np.abs(vk) * span[:, None] >= box - reach[k, None], 1)
    fk = np.nonzero(far)[0]
    rows = np.concatenate([np.arange(len(k)), np.repeat(fk, 26)])
    shift = np.vstack([shift0, np.repeat(shift0[fk], 26, axis=0)
                       + np.tile(_OFFSETS * box, (len(fk), 1))])
    r = x[rows] + shift
    vv = vk[rows]
    a2 = np.einsum("ij,ij->i", vv, vv)
    b = np.einsum("ij,ij->i", r, vv)
    c0 = np.einsum("ij,ij->i", r, r) - reach[k[rows]] ** 2
    disc = b * b - a2 * c0
    moving = a2 > 0
    with np.errstate(divide="ignore", invalid="ignore"):
        sq = np.sqrt(np.maximum(disc, 0.0))
        lo = np.where(moving, (-b - sq) / a2, np.where(c0 <= 0, 0.0, np.inf))
        hi = np.where(moving, (-b + sq) / a2, np.where(c0 <= 0, np.inf, -np.inf))
    lo = np.where(moving & (disc <= 0), np.inf, lo)
    sp = span[rows]
    ok = np.maximum(lo, 0.0) < np.minimum(hi, sp)
    rows, lo, hi, sp, shift = rows[ok], lo[ok], hi[ok], sp[ok], shift[ok]
    start = t0[rows]
    lo_abs = np.where(lo > 0, start + lo, start)
    hi_abs = np.where(hi < sp, start + hi, t1[rows])
    return k[rows], shift, lo_abs, hi_abs


def pass_throughs(log, pairs=None, batch=400_000):
    """Independent check of a recorded run (see the module notes). Returns a dict:
    ``crossed``, pass-throughs inside free flights as ``(i, j, time)``; ``unbounced``,
    collisions of a pair after which it is on the other side, ``(i, j, time)``; and the
    work done, so a test can show it was not vacuous: ``intervals`` (pair stretches of
    free flight), ``windows`` (stretches of them within reach), ``samples``, ``roots``
    (sign changes of ``g`` examined), ``grazes`` (of them, dips through zero between two
    samples of one sign) and ``bounces`` (collisions of pairs checked)."""
    pairs = candidate_pairs(log) if pairs is None else pairs
    seg = _Segments(log)
    iv = _pair_intervals(log, seg, pairs)
    out = dict(crossed=[], unbounced=[], intervals=len(iv["ta"]), windows=0, samples=0,
               roots=0, grazes=0, bounces=int(np.sum(iv["hit_b"])))
    after, before = {}, {}
    for start in range(0, len(iv["ta"]), batch):
        part = {key: val[start:start + batch] for key, val in iv.items()}
        _check_batch(log, seg, part, out, after, before)
    for key, sign in before.items():
        if key in after and sign != 0 and after[key] != 0 and sign != after[key]:
            out["unbounced"].append(key)
    return out


def _check_batch(log, seg, iv, out, after, before):
    ta, dur = iv["ta"], iv["tb"] - iv["ta"]
    xi = seg.at(iv["si"], ta, 6)
    xj = seg.at(iv["sj"], ta, 6)
    reach_iv = 0.5 * (log.length[iv["i"]] + log.length[iv["j"]])
    d0 = xi[:, 0:3] - xj[:, 0:3]
    v = xi[:, 3:6] - xj[:, 3:6]
    k, shift, lo, hi = _windows(d0, v, dur, reach_iv * (1 + 1e-6), log.box)
    out["windows"] += len(k)
    if len(k) == 0:
        return
    # the windows' pairs in full (with axes) at the start of their interval
    flight = _Flight(seg.at(iv["si"][k], ta[k], 12), seg.at(iv["sj"][k], ta[k], 12), shift)
    reach = reach_iv[k]
    wsum = flight.w1 + flight.w2
    speed = np.linalg.norm(flight.v, axis=1)
    with np.errstate(divide="ignore"):
        h = np.minimum(0.02 * reach / speed, 0.1 / wsum)
    m = np.ceil((hi - lo) / np.minimum(h, np.maximum(hi - lo, 1e-300))).astype(np.int64) + 1
    total = out["samples"] + int(np.minimum(m, MAX_SAMPLES).sum())
    assert total <= MAX_SAMPLES, f"check too large for a test ({total} samples)"
    at_a = iv["hit_a"][k] & (lo == 0.0)
    at_b = iv["hit_b"][k] & (hi == dur[k])
    ends = np.cumsum(m)
    first = 0
    while first < len(k):
        last = max(first + 1, int(np.searchsorted(ends, ends[first] - m[first] + 2_000_000)))
        sl = slice(first, last)
        _check_windows(log, iv, k[sl], flight.part(sl), lo[sl], hi[sl], m[sl], at_a[sl],
                       at_b[sl], dur[k[sl]], reach[sl], out, after, before)
        first = last


class _Flight:
    """Relative free flight of the pairs of a set of windows, for evaluation at many
    times: ``d(t) = d0 + v t``, ``u(t) = u cos(|w| t) + p sin(|w| t)`` per needle."""

    def __init__(self, xi, xj, shift):
        if xi is None:
            return
        self.d0 = xi[:, 0:3] - xj[:, 0:3] + shift
        self.v = xi[:, 3:6] - xj[:, 3:6]
        self.u1, self.p1, self.w1 = _frame(xi[:, 6:9], xi[:, 9:12])
        self.u2, self.p2, self.w2 = _frame(xj[:, 6:9], xj[:, 9:12])

    def part(self, sl):
        f = _Flight(None, None, None)
        for name in ("d0", "v", "u1", "p1", "w1", "u2", "p2", "w2"):
            setattr(f, name, getattr(self, name)[sl])
        return f

    def at(self, w, tau, with_s=False):
        """``g`` (and ``s1, s2``) at times ``tau`` of windows ``w``."""
        d = self.d0[w] + self.v[w] * tau[:, None]
        a1 = (self.w1[w] * tau)[:, None]
        a2 = (self.w2[w] * tau)[:, None]
        u1 = self.u1[w] * np.cos(a1) + self.p1[w] * np.sin(a1)
        u2 = self.u2[w] * np.cos(a2) + self.p2[w] * np.sin(a2)
        if with_s:
            return geometry(d, u1, u2)
        n = normal(u1, u2)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.einsum("ij,ij->i", d, n) / np.sqrt(np.einsum("ij,ij->i", n, n))


def _frame(u, w):
    wn = np.linalg.norm(w, axis=1)
    k = w / np.where(wn > 0, wn, 1.0)[:, None]
    return u, np.cross(k, u), wn


def _check_windows(log, iv, k, flight, lo, hi, m, at_a, at_b, dur, reach, out, after,
                   before):
    idx = _ranges(np.zeros(len(m), np.int64), m)
    w = np.repeat(np.arange(len(m)), m)
    tau = lo[w] + idx / np.maximum(m[w] - 1, 1) * (hi - lo)[w]
    end = idx == m[w] - 1
    tau[end] = hi[w][end]
    # samples close to a collision of the pair, and none at its instant
    near_a, near_b = np.nonzero(at_a)[0], np.nonzero(at_b)[0]
    if len(near_a) or len(near_b):
        w = np.concatenate([w, np.repeat(near_a, 3), np.repeat(near_b, 3)])
        tau = np.concatenate([
            tau, (dur[near_a][:, None] * np.array([1e-9, 1e-6, 1e-3])).reshape(-1),
            (dur[near_b][:, None] * (1 - np.array([1e-3, 1e-6, 1e-9]))).reshape(-1)])
        keep = (~(at_a[w] & (tau <= 0.0)) & ~(at_b[w] & (tau >= dur[w]))
                & (tau >= lo[w]) & (tau <= hi[w]))
        w, tau = w[keep], tau[keep]
        order = np.lexsort((tau, w))
        w, tau = w[order], tau[order]
    out["samples"] += len(tau)
    g = flight.at(w, tau)
    sig = np.where(np.abs(g) > NOISE * reach[w], np.sign(g), 0.0)
    nz = np.nonzero(sig)[0]
    if len(nz) == 0:
        return
    # bounce signs: the first signed sample after a collision of the pair, the last before
    wz = w[nz]
    new = np.r_[True, wz[1:] != wz[:-1]]
    ivk = k[w]
    for q in nz[new]:
        if at_a[w[q]]:
            key = (int(iv["i"][ivk[q]]), int(iv["j"][ivk[q]]), float(iv["ta"][ivk[q]]))
            after[key] = sig[q]
    for q in nz[np.r_[new[1:], True]]:
        if at_b[w[q]]:
            key = (int(iv["i"][ivk[q]]), int(iv["j"][ivk[q]]), float(iv["tb"][ivk[q]]))
            before[key] = sig[q]
    # sign changes between consecutive signed samples of one window
    a, b = nz[:-1], nz[1:]
    flip = (w[a] == w[b]) & (sig[a] != sig[b])
    a, b = a[flip], b[flip]
    wa, t_lo, t_hi, side = w[a], tau[a], tau[b], sig[a]
    # grazes: |g| smallest at a sample between two of the same sign may dip through zero
    # between them (two close roots); the minimum of sign * g there is found by golden
    # section and, if below zero, its first root is examined like the others
    c = nz[1:-1]
    left, right = nz[:-2], nz[2:]
    mins = ((w[left] == w[c]) & (w[right] == w[c]) & (sig[left] == sig[c])
            & (sig[right] == sig[c]) & (np.abs(g[c]) <= np.abs(g[left]))
            & (np.abs(g[c]) <= np.abs(g[right])))
    if np.any(mins):
        c, left, right = c[mins], left[mins], right[mins]
        lo_t, hi_t, sd, wc = tau[left], tau[right], sig[c], w[c]
        ratio = 0.5 * (math.sqrt(5.0) - 1.0)
        for _ in range(80):
            x1 = hi_t - ratio * (hi_t - lo_t)
            x2 = lo_t + ratio * (hi_t - lo_t)
            lower = sd * flight.at(wc, x1) < sd * flight.at(wc, x2)
            hi_t = np.where(lower, x2, hi_t)
            lo_t = np.where(lower, lo_t, x1)
        t_min = 0.5 * (lo_t + hi_t)
        dips = sd * flight.at(wc, t_min) < -NOISE * reach[wc]
        out["grazes"] += int(np.sum(dips))
        wa = np.concatenate([wa, wc[dips]])
        t_lo = np.concatenate([t_lo, tau[left][dips]])
        t_hi = np.concatenate([t_hi, t_min[dips]])
        side = np.concatenate([side, sd[dips]])
    out["roots"] += len(wa)
    if len(wa) == 0:
        return
    t_lo, t_hi = t_lo.copy(), t_hi.copy()
    half1 = 0.5 * log.length[iv["i"][k[wa]]]
    half2 = 0.5 * log.length[iv["j"][k[wa]]]
    # bisection to 1e-8 of the sample spacing; roots then beyond 1.01 L/2 on either rod
    # are crossings of the lines away from the rods (s moves by far less than 1% over
    # the bracket unless the lines are within ~1e-6 rad of parallel, where |s| is huge)
    # and are dropped; the others are bisected on to 1e-18 of the spacing
    for rounds, final in ((27, False), (33, True)):
        for _ in range(rounds):
            mid = 0.5 * (t_lo + t_hi)
            same = np.sign(flight.at(wa, mid)) == side
            t_lo = np.where(same, mid, t_lo)
            t_hi = np.where(same, t_hi, mid)
        g_lo, s1, s2 = flight.at(wa, t_lo, with_s=True)
        ratio = np.maximum(np.abs(s1) / half1, np.abs(s2) / half2)
        if final:
            # g also changes sign, without passing zero, where the rods turn parallel
            # (the normal u1 x u2 flips): a root must have the lines meet
            ratio = np.where(np.abs(g_lo) <= 1e-9 * (half1 + half2), ratio, np.inf)
            break
        near = ~(ratio > 1.01)  # keeps nan (parallel) too
        wa, t_lo, t_hi, side, half1, half2 = (x[near] for x in (wa, t_lo, t_hi, side,
                                                                half1, half2))
    ki = k[wa]
    for q in np.nonzero(ratio <= 1 - TIP)[0]:
        out["crossed"].append((int(iv["i"][ki[q]]), int(iv["j"][ki[q]]),
                               float(iv["ta"][ki[q]] + t_lo[q])))


def contacts(log):
    """For every logged collision, from the pair's states at it: the distance of the
    lines ``|g|`` over the contact distance, and the larger ``|s| / (L/2)`` of the two
    rods, with the minimum image of the centres. A real contact has the first at
    round-off and the second at most 1."""
    if not log.times:
        return np.zeros(0), np.zeros(0)
    st = np.array(log.states)
    pairs = np.array(log.pairs)
    d = st[:, 0, 0:3] - st[:, 1, 0:3]
    d -= log.box * np.round(d / log.box)
    g, s1, s2 = geometry(d, st[:, 0, 6:9], st[:, 1, 6:9])
    half1 = 0.5 * log.length[pairs[:, 0]]
    half2 = 0.5 * log.length[pairs[:, 1]]
    return np.abs(g) / (half1 + half2), np.maximum(np.abs(s1) / half1, np.abs(s2) / half2)


def free_flight(log, t_end):
    """The same initial state with every collision left out: a log of no collisions."""
    ghost = Log.__new__(Log)
    ghost.__dict__.update({key: val for key, val in log.__dict__.items()})
    ghost.times, ghost.pairs, ghost.states = [], [], []
    ghost.t_end = t_end
    ghost.stalled = False
    return ghost


def flight_bound(log, cell):
    """Upper bound on the cell crossings of the logged run: in a flight of duration ``dt``
    at velocity ``v`` a needle crosses at most ``sum_k (|v_k| dt / cell_k + 1)`` faces."""
    seg = _Segments(log)
    t_next = np.r_[seg.t[1:], 0.0]
    t_next[seg.offset + seg.count - 1] = log.t_end
    dt = (t_next - seg.t)[:, None]
    return float(np.sum(np.abs(seg.x[:, 3:6]) * dt / cell + 1.0))

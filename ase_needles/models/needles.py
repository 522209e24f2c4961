"""The needle model: infinitely thin hard rods, smooth or rough.

A needle has a centre, a velocity, a unit ``axis``, an ``angular_velocity``
perpendicular to it (a thin rod keeps no spin about its own axis), a ``length``, a mass
and an ``inertia`` about any axis through its centre perpendicular to the rod
(``k = m L^2 / (2 I)``: 6 uniform rod, 2 dumbbell, the least possible). Geometry and the
collision rules are in ``docs/collision_rules.md``; the compiled kernels in
``models.needle_kernels``; the theory in ``ase_needles.theory``.

The engine's hooks (``engine.hooks``) are the functions of ``KERNELS``:

- ``pair_time``: bounding spheres, then the planes of rotation, then one conservative
  step on the rod-rod distance, after which the pair waits in the engine's scratch space
  (``_defer``) for ``finish_scan``, which searches the waiting pairs earliest first and
  stops at the first that cannot beat the contact found. The pair that has just collided
  is searched at once, from where it has cleared the contact, by the first of the two
  partners to predict; the second takes what that search returned (``_recall``);
- ``collide``: the smooth rule (impulse along ``u1 x u2``) or the rough one (the full
  solve of ``M J = V' - V``), chosen by the collision law's type at compile time.
"""

import enum
import math
from collections import namedtuple
from types import SimpleNamespace

import numpy as np
from numba import njit

from ..engine.boundaries import OPEN, THERMAL, flux_speed, gaussian
from ..engine.state import (
    EventKind,
    PairStatus,
    carve,
    minimum_image,
    relative,
)
from ..laws import normal_restitution, tangential_restitution
from ..vec import JIT, axpy, cross, dot, norm, row, scale, store, sub
from . import ParticleModel, register
from . import needle_kernels as nk
from .common import (
    ORTHONORMAL_TOLERANCE,
    check_finite,
    check_positive_array,
    check_range,
    first,
    gas_atoms,
    kinetic_energy_with_spin,
    real,
    require_count,
    require_finite_draw,
    require_nonnegative,
    require_pbc,
    require_positive,
    spatial_order,
    thermal_velocities,
)

#: the engine's state of a needle scene (views of one 128-byte record per needle)
Needles = namedtuple(
    "Needles", ["pos", "vel", "tref", "axis", "angular_velocity", "length", "mass", "inertia"]
)
ARRAYS = ("axis", "angular_velocity", "length", "inertia")
#: radius of the cylinder drawn for a needle, as a fraction of its length
DISPLAY_RADIUS = 0.02
#: the largest k = m L^2 / (2 I) accepted (found by tests/test_fuzz.py: one needle at
#: k = 1e203 sent a rough run's positions to inf)
K_MAX = 1e12

# ---------------------------------------------------------------------------------------
# compiled hooks (inlined by engine.hooks)


def _move(p, i, t):
    dt = t - p.tref[i]
    if dt != 0.0:
        store(p.pos, i, axpy(dt, row(p.vel, i), row(p.pos, i)))
        store(p.axis, i, nk.rotate_axis(row(p.axis, i), row(p.angular_velocity, i), dt))
        p.tref[i] = t


def _pair_time(p, bk, i, j, shift, now, horizon):
    r, v, dtj = relative(p, i, j, shift, now)
    length_i = p.length[i]
    length_j = p.length[j]
    reach = 0.5 * (length_i + length_j)
    span = horizon - now
    if nk.sphere_miss(r, v, reach, span):
        return np.inf, PairStatus.REJECTED  # the bounding spheres do not meet in time
    t_in, t_out = nk.window(r, v, reach)
    if not (t_in < span and t_out > 0.0):
        return np.inf, PairStatus.REJECTED
    ui = row(p.axis, i)
    wi = row(p.angular_velocity, i)
    wj = row(p.angular_velocity, j)
    # each rod's |w|, w/|w| and rotation frame once for all the stages below
    wni, invi, ni = nk.spin(wi)
    wnj, invj, nj = nk.spin(wj)
    # the planes of rotation, before any trigonometry (j's axis is only used if j does
    # not rotate, and then it is the same at every time)
    t_a, t_b = nk.plane_window_spun(r, v, ui, wi, wni, ni, row(p.axis, j), wj, wnj, nj,
                                    length_i, length_j)
    lo = max(t_in, t_a)
    hi = min(t_out, t_b, span)
    partners = (bk.last_partner[i] == j and bk.last_partner[j] == i
                and bk.tlast[i] == bk.tlast[j])
    st = bk.settings[0]
    if not partners:
        if not (lo < hi and hi > 0.0):
            return np.inf, PairStatus.REJECTED
        pi = nk.sweep(ui, wi, wni, invi)
        uj = nk.rotate_axis(row(p.axis, j), wj, dtj)
        pj = nk.sweep(uj, wj, wnj, invj)
        speed = norm(v)
        lo = max(lo, 0.0)
        bound, stepped = nk.first_step_framed(r, v, speed, ui, pi, wni, uj, pj, wnj,
                                              length_i, length_j, lo, st.ca_switch)
        if bound < hi:
            # searched by finish_scan, earliest first
            _defer(bk, j, r, v, speed, lo, bound, stepped, hi, uj, pj, wnj, length_j)
        return np.inf, PairStatus.REJECTED
    # the pair that has just collided: its contact may persist, so the windows only
    # bound the search after the separation test. Both partners' predictions take it in
    # one frame, (lower label, higher label), so that they agree to the last bit: the
    # contact function's normal (nk.line_normal) and conservative advancement's rod
    # distance round differently with the rods' roles swapped
    uj = nk.rotate_axis(row(p.axis, j), wj, dtj)
    first = i < j
    sign = 1.0 if first else -1.0
    r_f = scale(sign, r)
    v_f = scale(sign, v)
    u1 = ui if first else uj
    u2 = uj if first else ui
    w1 = wi if first else wj
    w2 = wj if first else wi
    length_1 = length_i if first else length_j
    length_2 = length_j if first else length_i
    tau_start = 0.0
    tau_c = bk.tlast[i] - now
    r_c = axpy(tau_c, v_f, r_f)
    if dot(r_c, r_c) < 4.0 * reach * reach:
        # the pair's last collision was with each other, in this image (any other image
        # was at least box - reach >= 2 reach away then): search from where it has
        # cleared the contact, or touch again at once if it is not parting (the side of
        # f that it came from is the same in either frame)
        start = nk.separation_start(
            r_c, v_f, nk.rotate_axis(u1, w1, tau_c), w1, nk.rotate_axis(u2, w2, tau_c), w2,
            length_1, length_2, bk.last_side[i])
        if start < 0.0:
            return max(now, now + tau_c), PairStatus.SEARCHED
        if start == np.inf:
            # no rotation: f is linear, moves away for ever
            return np.inf, PairStatus.SEARCHED
        tau_start = max(0.0, tau_c + start)
    lo = max(lo, tau_start)
    known, tau, status = _recall(bk, i, j, r_f, v_f, lo, hi, now)
    if known:
        return now + tau, PairStatus.UNDECIDED if status == 1 else PairStatus.REJECTED
    pi = nk.sweep(ui, wi, wni, invi)
    pj = nk.sweep(uj, wj, wnj, invj)
    tau, status = nk.search_framed(
        r_f, v_f, norm(v), u1, pi if first else pj, wni if first else wnj, u2,
        pj if first else pi, wnj if first else wni, length_1, length_2, lo, hi, st.graze,
        st.ca_steps, st.ca_switch, -np.inf)
    _remember(bk, i, j, r_f, v_f, lo, hi, now, tau, status)
    return now + tau, PairStatus.UNDECIDED if status == 1 else PairStatus.SEARCHED


class Memo(enum.IntEnum):
    """Columns of the kept search of the pair that has just collided (``_remember``,
    ``_recall``), in the last row of the book's ``scan_val``."""

    #: the partner that searched (its label) and the other
    FIRST = 0
    SECOND = 1
    #: the instant of the search, the pair's collision
    INSTANT = 2
    #: the two partners' collision counters then
    FIRST_COUNT = 3
    SECOND_COUNT = 4
    #: three columns each: the pair's separation and relative velocity in its frame
    SEPARATION = 5
    RELATIVE_VELOCITY = 8
    #: the search window ``[lo, hi)``
    WINDOW_START = 11
    WINDOW_END = 12
    #: what the search returned: the time from the instant and its ``PairStatus``
    TIME = 13
    STATUS = 14


@njit(**JIT, inline="always")
def _remember(bk, i, j, r, v, lo, hi, now, tau, status):
    """Keep the search of the pair that has just collided, made by the first of the two
    partners to predict, for the second (``_recall``): what it was given (``r, v`` in
    the pair's frame, the window ``[lo, hi)``; the rest is the partners' state, which
    their collision counters key) and what it returned. Kept in the last row of
    ``scan_val``, which ``_defer`` never reaches (a prediction defers at most ``n - 1``
    pairs)."""
    m = bk.scan_val[bk.scan_val.shape[0] - 1]
    m[Memo.FIRST] = i
    m[Memo.SECOND] = j
    m[Memo.INSTANT] = now
    m[Memo.FIRST_COUNT] = bk.coll_count[i]
    m[Memo.SECOND_COUNT] = bk.coll_count[j]
    for k in range(3):
        m[Memo.SEPARATION + k] = r[k]
        m[Memo.RELATIVE_VELOCITY + k] = v[k]
    m[Memo.WINDOW_START] = lo
    m[Memo.WINDOW_END] = hi
    m[Memo.TIME] = tau
    m[Memo.STATUS] = status


@njit(**JIT, inline="always")
def _recall(bk, i, j, r, v, lo, hi, now):
    """``(known, tau, status)``: the search of the pair kept by ``j``'s prediction
    (``_remember``) if it was given exactly what ``i``'s would be, so that it returned
    what ``i``'s would return, to the last bit; ``known`` is ``False`` otherwise.

    After a collision both partners predict in full at its instant, and each searches
    the pair in the same frame (``_pair_time``): with the same rods' state (neither
    partner has changed course since: their collision counters), the same ``r``, ``v``
    (exactly: the negation of a difference rounds as the difference; across a periodic
    or sliding image the two partners may round the image's shift apart) and the same
    window (the search horizon; a wall or the shear's cap of one partner's prediction
    may cut its window shorter). The search it saves is the costly one of a
    prediction's: it starts at the contact, a graze of the rods, in the smallest
    steps."""
    m = bk.scan_val[bk.scan_val.shape[0] - 1]
    # at the instant of their collision (a time in the clock's frame: one kept before a
    # synchronisation shifted the clock matches no later collision but by a coincidence
    # of all the bits of two times)
    known = (m[Memo.FIRST] == j and m[Memo.SECOND] == i and m[Memo.INSTANT] == now
             and now == bk.tlast[i]
             and m[Memo.FIRST_COUNT] == bk.coll_count[j]
             and m[Memo.SECOND_COUNT] == bk.coll_count[i]
             and m[Memo.SEPARATION] == r[0] and m[Memo.SEPARATION + 1] == r[1]
             and m[Memo.SEPARATION + 2] == r[2]
             and m[Memo.RELATIVE_VELOCITY] == v[0] and m[Memo.RELATIVE_VELOCITY + 1] == v[1]
             and m[Memo.RELATIVE_VELOCITY + 2] == v[2]
             and m[Memo.WINDOW_START] == lo and m[Memo.WINDOW_END] == hi)
    return known, m[Memo.TIME], np.int64(m[Memo.STATUS])


@njit(**JIT, inline="always")
def _defer(bk, j, r, v, speed, lo, bound, stepped, hi, uj, pj, wnj, length_j):
    """Keep a needle pair for ``finish_scan``: partner, the search window ``[lo, hi)``
    relative to now, the time before which it cannot touch (``bound``) and whether it is
    the search's first step already taken (``first_step``), and what the search reads of
    the pair now: the relative position and velocity (of the partner's image, as
    ``relative`` gave them) and its norm, the partner's axis, rotation frame
    (``nk.sweep``), ``|w|`` and length.

    Kept rather than read again from the particle state, so that ``_search_deferred``
    is called with the scratch arrays and ``i``'s own state only: numba passes every
    array argument as 7-9 words on the stack, and the particle state alone was 64 of
    the words pushed per prediction (``docs/performance.md``, "Needles per collision")."""
    k = bk.scan_n[0]
    bk.scan_n[0] = k + 1
    bk.scan_idx[k] = j
    bk.scan_order[k] = k
    val = bk.scan_val
    val[k, 0] = r[0]
    val[k, 1] = r[1]
    val[k, 2] = r[2]
    val[k, 3] = bound
    val[k, 4] = hi
    val[k, 5] = uj[0]
    val[k, 6] = uj[1]
    val[k, 7] = uj[2]
    val[k, 8] = lo
    val[k, 9] = v[0]
    val[k, 10] = v[1]
    val[k, 11] = v[2]
    val[k, 12] = pj[0]
    val[k, 13] = pj[1]
    val[k, 14] = pj[2]
    val[k, 15] = length_j
    val[k, 16] = 1.0 if stepped else 0.0
    val[k, 17] = wnj
    val[k, 18] = speed


def _finish_scan(p, bk, boundary, i, now, best, partner, kind, tally):
    if bk.scan_n[0] == 0:
        return best, partner, kind, tally
    ui = row(p.axis, i)
    wi = row(p.angular_velocity, i)
    wni, inv, _ = nk.spin(wi)
    pi = nk.sweep(ui, wi, wni, inv)
    length_i = p.length[i]
    # a call with the scratch arrays and i's own state only (``_defer``)
    return _search_deferred(bk.scan_n, bk.scan_order, bk.scan_val, bk.scan_idx,
                            bk.settings, ui, pi, wni, length_i, now, best, partner, kind,
                            tally)


@njit(**JIT)
def _search_deferred(scan_n, order, val, scan_idx, settings, ui, pi, wni, length_i, now,
                     best, partner, kind, tally):
    """Search the pairs that ``_pair_time`` kept for the end of the scan (``_defer``),
    earliest possible contact first; the updated ``(best, partner, kind, tally)``."""
    n = scan_n[0]
    scan_n[0] = 0
    # the earliest possible contacts first (insertion sort: a few dozen pairs), so that
    # the first searches set the time that cuts the later ones short or makes them moot
    for a in range(1, n):
        k = order[a]
        key = val[k, 3]
        b = a - 1
        while b >= 0 and val[order[b], 3] > key:
            order[b + 1] = order[b]
            b -= 1
        order[b + 1] = k
    st = settings[0]
    graze = st.graze
    ca_steps = st.ca_steps
    ca_switch = st.ca_switch
    searches = 0
    undecided = 0
    budget = ca_steps - 1  # what is left of conservative advancement after first_step's
    q = 0
    # the start and remaining budget of conservative advancement of the next pair, if
    # it has been advanced alongside the one before it (``_advance_two``)
    ahead = -np.inf
    ahead_done = False
    while q < n:
        k = order[q]
        if not now + val[k, 3] < best:
            break  # this and every later pair cannot touch before the time found
        # resume after the step of conservative advancement that first_step took (one
        # evaluation of the rods' distance of the ~11 a search makes); where it took
        # none, the rods are within the switch distance and the search on f starts
        stepped = val[k, 16] != 0.0 and ca_steps > 0
        start = val[k, 3] if stepped else -np.inf
        steps = budget if stepped else 0
        if ahead_done:
            start = ahead
            steps = 0
            ahead_done = False
        elif steps > 0 and q + 1 < n:
            k2 = order[q + 1]
            if val[k2, 16] != 0.0 and now + val[k2, 3] < best:
                # two pairs advanced together: their chains of dependent steps overlap.
                # The second's window is cut at the time found so far, perhaps later
                # than after the first's search: it is only advanced further than
                # needed (the steps are those of its own search, which stops at the
                # first step at or past its window's end, see search_framed)
                start, ahead = _advance_two(val, k, k2, ui, pi, wni, length_i,
                                            min(val[k, 4], best - now),
                                            min(val[k2, 4], best - now), budget, ca_switch)
                steps = 0
                ahead_done = True
        tau, status = nk.search_framed(
            (val[k, 0], val[k, 1], val[k, 2]), (val[k, 9], val[k, 10], val[k, 11]),
            val[k, 18], ui, pi, wni, (val[k, 5], val[k, 6], val[k, 7]),
            (val[k, 12], val[k, 13], val[k, 14]), val[k, 17], length_i, val[k, 15],
            val[k, 8], min(val[k, 4], best - now), graze, steps, ca_switch, start)
        searches += 1
        q += 1
        t = now + tau
        if status == 1:
            undecided += 1
        if t < best:
            best = t
            if status == 1:
                # undecided up to t: predict again from there
                partner = -1
                kind = EventKind.RECHECK
            else:
                partner = scan_idx[k]
                kind = EventKind.COLLISION
    return best, partner, kind, (tally[0], tally[1] + searches, tally[2] + undecided)


@njit(**JIT, forceinline=True)
def _advance_two(val, k1, k2, ui, pi, wni, length_i, hi1, hi2, steps, ca_switch):
    """Conservative advancement of two deferred pairs (``_defer``) side by side, each
    from its first step (``first_step``) for at most ``steps`` more steps: where each of
    them gets to, as ``search_framed``'s first stage would, step for step (so that its
    search on ``f`` can start there with no steps left; at or past ``hi`` it finds
    nothing). One search's steps wait for each other (sines, a division, a square root,
    a division by the speed bound); two searches' steps do not."""
    r1, v1, u1, p1, w1, half1, near1, t1, inv1, on1 = _deferred_start(
        val, k1, length_i, wni, hi1, ca_switch)
    r2, v2, u2, p2, w2, half2, near2, t2, inv2, on2 = _deferred_start(
        val, k2, length_i, wni, hi2, ca_switch)
    half_i = 0.5 * length_i
    for _ in range(steps):
        if not (on1 or on2):
            break
        if on1:
            t1, on1 = _advance_step(t1, hi1, ui, pi, wni, half_i, r1, v1, u1, p1, w1, half1,
                                    near1, inv1)
        if on2:
            t2, on2 = _advance_step(t2, hi2, ui, pi, wni, half_i, r2, v2, u2, p2, w2, half2,
                                    near2, inv2)
    return t1, t2


@njit(**JIT, forceinline=True)
def _deferred_start(val, k, length_i, wni, hi, ca_switch):
    """What ``_advance_two`` reads of deferred pair ``k`` (``_defer``): its relative
    position and velocity, the partner's axis, rotation frame and ``|w|``, half length,
    the switch distance, where its advancement starts, ``1/v_max`` (as
    ``search_framed``'s) and whether it has steps to take."""
    r = (val[k, 0], val[k, 1], val[k, 2])
    v = (val[k, 9], val[k, 10], val[k, 11])
    u = (val[k, 5], val[k, 6], val[k, 7])
    p = (val[k, 12], val[k, 13], val[k, 14])
    w = val[k, 17]
    vmax = val[k, 18] + 0.5 * (length_i * wni + val[k, 15] * w)
    near = ca_switch * (0.5 * (length_i + val[k, 15]))
    t = max(val[k, 8], val[k, 3])
    inv = 1.0 / vmax if vmax > 0.0 else 0.0
    return r, v, u, p, w, 0.5 * val[k, 15], near, t, inv, t < hi and vmax > 0.0


@njit(**JIT, forceinline=True)
def _advance_step(t, hi, ui, pi, wni, half_i, r, v, u, p, w, half, near, inv):
    """One step of conservative advancement of a deferred pair from ``t``: the new time
    and whether the pair steps on (not yet within ``near``, still before ``hi``)."""
    a, b, _, _ = nk._axes_at(t, ui, pi, wni, u, p, w)
    gap = nk.segment_distance(axpy(t, v, r), a, b, half_i, half)
    if gap <= near:
        return t, False
    t += (gap - 0.5 * near) * inv
    return t, t < hi


@njit(**JIT, inline="always")
def _state_at_contact(p, bk, i, j):
    r12 = minimum_image(bk, sub(row(p.pos, i), row(p.pos, j)))
    return (r12, row(p.vel, i), row(p.vel, j), row(p.axis, i), row(p.axis, j),
            row(p.angular_velocity, i), row(p.angular_velocity, j))


@njit(**JIT, inline="always")
def _store(p, i, j, v1, v2, w1, w2):
    store(p.vel, i, v1)
    store(p.vel, j, v2)
    store(p.angular_velocity, i, w1)
    store(p.angular_velocity, j, w2)


def _collide_smooth(p, bk, law, i, j, elastic):
    r12, v1, v2, u1, u2, w1, w2 = _state_at_contact(p, bk, i, j)
    m1, m2, in1, in2 = p.mass[i], p.mass[j], p.inertia[i], p.inertia[j]
    n, s1, s2, _, vn, eff = nk.contact_frame(r12, v1, v2, u1, u2, w1, w2, m1, m2, in1, in2)
    e = 1.0 if elastic else normal_restitution(law, vn)
    a = -(1.0 + e) * vn / eff
    v1, v2, w1, w2 = nk.after_impulse(a, n, s1, s2, v1, v2, u1, u2, w1, w2, m1, m2, in1, in2)
    _store(p, i, j, v1, v2, w1, w2)
    return 0.5 * (1.0 - e * e) * vn * vn / eff, vn


def _collide_rough(p, bk, law, i, j, elastic):
    r12, v1, v2, u1, u2, w1, w2 = _state_at_contact(p, bk, i, j)
    m1, m2, in1, in2 = p.mass[i], p.mass[j], p.inertia[i], p.inertia[j]
    n, s1, s2, rel, vn, eff = nk.contact_frame(r12, v1, v2, u1, u2, w1, w2, m1, m2, in1, in2)
    if elastic:
        e, beta = 1.0, -1.0  # the TC model's collision: elastic and smooth
    else:
        e, beta = normal_restitution(law, vn), tangential_restitution(law)
    impulse, loss = nk.rough_impulse(n, s1, s2, rel, vn, eff, u1, u2, m1, m2, in1, in2, e,
                                     beta)
    v1, v2, w1, w2 = nk.apply_impulse(impulse, s1, s2, v1, v2, u1, u2, w1, w2, m1, m2, in1,
                                      in2)
    _store(p, i, j, v1, v2, w1, w2)
    return loss, vn


def _wall_time(p, bk, boundary, i, now, best):
    # i is at now (the prediction moved it); each walled face is searched in turn, up
    # to the earliest contact found so far
    pr, wn = nk.rotation_frame(row(p.axis, i), row(p.angular_velocity, i))
    half = 0.5 * p.length[i]
    t_best = best
    face = -1
    undecided = False
    for k in range(3):
        if boundary.kind[2 * k] == OPEN:
            continue
        for upper in range(2):
            f = 2 * k + upper
            sgn = 1.0 - 2.0 * upper
            h0 = p.pos[i, k] if upper == 0 else bk.box[k] - p.pos[i, k]
            tau_skip = bk.tlast[i] - now if bk.last_partner[i] == -2 - f else -np.inf
            tau, status = nk.wall_contact(h0, sgn * p.vel[i, k], sgn * p.axis[i, k],
                                          sgn * pr[k], wn, half, tau_skip, t_best - now)
            if now + tau < t_best:
                t_best = now + tau
                face = f
                undecided = status == 1
    if face < 0:
        return np.inf, -1, False
    return t_best, face, undecided


def _wall_collide(p, bk, boundary, i, face, elastic):
    k = face // 2
    sgn = 1.0 if face % 2 == 0 else -1.0
    nrm = (sgn if k == 0 else 0.0, sgn if k == 1 else 0.0, sgn if k == 2 else 0.0)
    v = row(p.vel, i)
    u = row(p.axis, i)
    w = row(p.angular_velocity, i)
    m = p.mass[i]
    inertia = p.inertia[i]
    half = 0.5 * p.length[i]
    if boundary.kind[face] != THERMAL:
        e = 1.0 if elastic else boundary.restitution[face]
        v2, w2, loss, _, _ = nk.wall_impulse(v, u, w, nrm, m, inertia, half, e)
        store(p.vel, i, v2)
        store(p.angular_velocity, i, w2)
        return loss
    # thermal: the state leaving the wall drawn from the Maxwellian at the wall's
    # temperature weighted by the tip's normal speed g (docs/walls.md, "Thermal wall")
    _, _, _, _, s = nk.wall_impulse(v, u, w, nrm, m, inertia, half, 1.0)
    before = m * dot(v, v) + inertia * dot(w, w)
    temp = boundary.temperature[face]
    rng = boundary.rng
    s1 = math.sqrt(temp / m)
    s2 = math.sqrt(temp / inertia)
    lever_vec = cross(u, nrm)
    lever = norm(lever_vec)
    if lever > 0.0:
        chat = scale(1.0 / lever, lever_vec)
    else:
        # the needle along the normal: the tip does not turn, any direction across
        chat = (1.0 if k == 1 else 0.0, 1.0 if k == 2 else 0.0, 1.0 if k == 0 else 0.0)
    dhat = cross(u, chat)
    c = s * half * lever
    sg = math.sqrt(s1 * s1 + c * c * s2 * s2)
    al = s1 / sg
    be = c * s2 / sg
    zeta = flux_speed(rng, face)
    xi = gaussian(rng, face)
    vn = s1 * (al * zeta - be * xi)
    wc = s2 * (be * zeta + al * xi)
    wd = s2 * gaussian(rng, face)
    for j in range(3):
        p.vel[i, j] = sgn * vn if j == k else s1 * gaussian(rng, face)
    store(p.angular_velocity, i, axpy(wc, chat, scale(wd, dhat)))
    v = row(p.vel, i)
    w = row(p.angular_velocity, i)
    return 0.5 * (before - m * dot(v, v) - inertia * dot(w, w))


KERNELS = SimpleNamespace(move_to=_move, pair_time=_pair_time, finish_scan=_finish_scan,
                          kinetic_energy=kinetic_energy_with_spin,
                          collide={"smooth": _collide_smooth, "rough": _collide_rough},
                          wall_time=_wall_time, wall_collide=_wall_collide,
                          # a needle's prediction is long: the second particle of each
                          # cell arrives in time (needles 10^5 +3.7% in a paired A/B)
                          prefetch_second=True)

# ---------------------------------------------------------------------------------------
# the model


class NeedleModel(ParticleModel):
    name = "needles"
    particle = "needle"
    kind = "needles"
    markers = ("axis", "length")
    arrays = ARRAYS
    moving = ("axis", "angular_velocity")
    rotational_dof = 2
    uses_horizon = True
    deferred_search = True
    state_type = Needles
    kernels = KERNELS
    settings = {"ca_steps": nk.CA_STEPS, "ca_switch": nk.CA_SWITCH}

    def validate(self, atoms, geometry=True):
        n = len(atoms)
        masses = atoms.get_masses()
        axis = atoms.arrays["axis"]
        omega = atoms.arrays["angular_velocity"]
        check_finite("axis", axis, (n, 3))
        check_finite("angular_velocity", omega, (n, 3))
        for name in ("length", "inertia"):
            check_positive_array(atoms, name, "needle")
        # k = m L^2 / (2 I) >= 2: no rod has more inertia than a dumbbell of its mass and
        # length
        k = masses * atoms.arrays["length"] ** 2 / (2.0 * atoms.arrays["inertia"])
        i = first(~(k <= K_MAX))
        if i is not None:
            raise ValueError(
                f"inertia must be at least m L^2 / (2 {K_MAX:g}) (k = m L^2 / (2 I) at most "
                f"{K_MAX:g}, a numerical limit: a rough collision's impulse then turns the "
                f"needle by k times its round-off); needle {i} has inertia = "
                f"{float(atoms.arrays['inertia'][i])!r}, k = {float(k[i])!r}")
        i = first(k < 2.0 * (1.0 - 1e-12))
        if i is not None:
            raise ValueError(
                "inertia must be at most m L^2 / 4 (k = m L^2 / (2 I) >= 2, a dumbbell, the "
                f"physical limit); needle {i} has inertia = "
                f"{float(atoms.arrays['inertia'][i])!r}, k = {float(k[i])!r}")
        norm = np.linalg.norm(axis, axis=1)
        off = np.abs(norm - 1.0)
        i = first(off > ORTHONORMAL_TOLERANCE)
        if i is not None:
            raise ValueError(f"axis must hold unit vectors (to {ORTHONORMAL_TOLERANCE:g}); "
                             f"needle {i} has |axis| = {float(norm[i])!r}"
                             + _rounding_hint(off.max()))
        with np.errstate(over="ignore", invalid="ignore"):
            along = np.abs(np.sum(axis * omega, axis=1))
            scale = np.linalg.norm(omega, axis=1)
        i = first(along > ORTHONORMAL_TOLERANCE * scale)
        if i is not None:
            raise ValueError(
                "angular_velocity must be perpendicular to axis (a thin rod has no spin "
                f"about its own axis; tolerance {ORTHONORMAL_TOLERANCE:g} of "
                f"|angular_velocity|); needle {i} has angular_velocity . axis = "
                f"{float(along[i])!r}"
                + _rounding_hint(float(np.max(along / np.where(scale > 0, scale, 1.0)))))
        check_range(atoms, atoms.arrays["length"].max())

    def reach(self, arrays):
        return float(np.max(arrays["length"]))

    def pack(self, pos, vel, arrays):
        """One record per needle (``engine.state.carve``): a prediction reads a
        candidate's ``pos``, ``tref``, ``vel``, ``length``, ``axis`` and
        ``angular_velocity``, which in separate arrays would be a cache line each at
        random places once the arrays outgrow the caches. The record is 128 bytes (two
        lines; inertia and mass, read only in a collision, fill the gaps). Measured:
        +9% collisions/s at ``N = 10**5``, no change at ``10**4``."""
        n = len(pos)
        rec = carve({"rec": ((n, 16), np.float64, 0.0)})["rec"]
        rec[:, 0:3] = pos
        rec[:, 4:7] = vel
        rec[:, 7] = arrays["length"]
        rec[:, 8:11] = arrays["axis"]
        rec[:, 11] = arrays["inertia"]
        rec[:, 12:15] = arrays["angular_velocity"]
        rec[:, 15] = arrays["mass"]
        return Needles(rec[:, 0:3], rec[:, 4:7], rec[:, 3], rec[:, 8:11], rec[:, 12:15],
                       rec[:, 7], rec[:, 15], rec[:, 11])

    def energies(self, mass, vel, arrays):
        w = arrays["angular_velocity"]
        return (0.5 * float(np.sum(mass[:, None] * vel**2)),
                0.5 * float(np.sum(arrays["inertia"][:, None] * w**2)))

    def temperatures(self, mass, vel, arrays):
        e_tr, e_rot = self.energies(mass, vel, arrays)
        n = len(mass)
        return 2.0 * e_tr / (3.0 * n), e_rot / n

    def mean_free_time(self, volume, mass, vel, arrays):
        """``1/omega`` of ``theory.collision_frequency``: exact for thin elastic rods,
        which have no excluded-volume correlations."""
        from .. import theory

        n = len(mass)
        t_tr, t_rot = self.temperatures(mass, vel, arrays)
        if t_tr <= 0:
            return math.inf
        m = float(np.mean(mass))
        ell = float(np.mean(arrays["length"]))
        omega = theory.collision_frequency(
            t_tr, t_rot, k=m * ell**2 / (2.0 * float(np.mean(arrays["inertia"]))),
            density=n * ell**3 / volume, length=ell, mass=m)
        return 1.0 / omega

    def extent(self, arrays):
        half = 0.5 * np.asarray(arrays["length"], dtype=np.float64)
        return half[:, None] * np.abs(np.asarray(arrays["axis"], dtype=np.float64))

    def viewer_columns(self, arrays):
        length = np.asarray(arrays["length"], dtype=np.float64)
        r = DISPLAY_RADIUS * length
        return [("orientation", needle_orientation(arrays["axis"])),
                ("aspherical_shape", np.stack([r, r, length], axis=1))]


#: off unit length (or perpendicular) by less than this looks like a file's rounding
ROUNDING = 1e-6


def _rounding_hint(worst):
    """What to do about axes or angular velocities off by ``worst``, if that looks like
    the rounding of a file written with few digits (ASE's writers keep 8)."""
    if not worst < ROUNDING:
        return ""
    return (f"; every needle is within {ROUNDING:g}, which looks like numbers rounded by "
            "a file written with few digits (ase.io.write keeps 8): renormalise "
            "(axis /= |axis|, then remove the part of angular_velocity along it) or write "
            "and read trajectories with ase_needles.io, which keeps all 17")


def needle_orientation(axis):
    """Unit quaternions, in (x, y, z, w) order, rotating the z axis onto each ``axis``.

    The rotation is the shortest one, about ``z x u`` by the angle between ``z`` and
    ``u``: ``q = (-u_y, u_x, 0, 1 + u_z) / sqrt(2 (1 + u_z))``. For ``u_z < 0`` the factor
    ``1 + u_z`` is computed as ``(u_x^2 + u_y^2) / (1 - u_z)``, which keeps full precision
    down to antiparallel axes; ``u = -z`` gives the half turn about x, ``(1, 0, 0, 0)``.

    Parameters
    ----------
    axis : (N, 3) array_like
        Unit vectors.

    Returns
    -------
    (N, 4) ndarray
        ``(x, y, z, w)`` per needle (OVITO's ``Orientation`` convention).
    """
    u = np.asarray(axis, dtype=np.float64).reshape(-1, 3)
    ux, uy, uz = u[:, 0], u[:, 1], u[:, 2]
    perp2 = ux * ux + uy * uy
    with np.errstate(divide="ignore", invalid="ignore"):
        one_plus = np.where(uz >= 0.0, 1.0 + uz, perp2 / (1.0 - uz))
        norm = np.sqrt(2.0 * one_plus)
        q = np.stack([-uy / norm, ux / norm, np.zeros_like(ux), one_plus / norm], axis=1)
    flipped = ~(one_plus > 0.0)  # u = -z exactly: any half turn about an axis in xy
    q[flipped] = (1.0, 0.0, 0.0, 0.0)
    return q


MODEL = register(NeedleModel())

# ---------------------------------------------------------------------------------------
# the scene builder


def needle_gas(n, density=None, *, side=None, length=1.0, mass=1.0, k=6.0,
               temperature=1.0, rot_temperature=None, seed=None, pbc=True):
    """A homogeneous, isotropic gas of ``n`` needles in a cubic periodic box.

    Parameters
    ----------
    n : int
        Number of needles.
    density : float
        Reduced number density ``n L^3``; the box side is ``length * (n/density)**(1/3)``.
    side : float
        The box side instead of the density (give one of the two). A box given as
        ``n / side**3`` comes back from the cube root an ulp or two off ``side``: a box
        of 12 L becomes 11.999999999999998 L and the engine's cells, which may not be
        shorter than a needle, drop from 12 to 11 a side.
    length, mass : float
        Needle length ``L`` and mass ``m``.
    k : float
        Mass distribution ``k = m L^2 / (2 I)``: 6 for a uniform rod, 2 for a dumbbell
        (the smallest possible value), larger for mass concentrated at the centre.
    temperature : float
        Translational temperature ``T_tr = m <v^2> / 3`` (an energy).
    rot_temperature : float, optional
        Rotational temperature ``T_rot = I <w^2> / 2``; defaults to ``temperature``.
        0 starts every needle without rotation (the paper's Fig. 2).
    seed : int or numpy.random.Generator, optional
        Random seed.
    pbc : bool or 3 bools
        Periodic directions (ASE's ``pbc``); walls close the others (``docs/walls.md``).
        Along them every needle lies inside the cell with both tips: a needle drawn with
        a tip outside is drawn again (position and axis), so the centres and axes are
        those of an ideal gas of needles between the walls.

    Returns
    -------
    ase.Atoms
        Centres uniform in the box, axes isotropic, Gaussian velocities with zero total
        momentum and angular velocities perpendicular to the axes, both rescaled so the
        instantaneous temperatures equal the requested ones exactly.
    """
    n = require_count("n", n)
    pbc = require_pbc(pbc)
    if (density is None) == (side is None):
        raise ValueError(f"give one of density and side, got density={density!r}, "
                         f"side={side!r}")
    if density is not None:
        require_positive("density", density)
    else:
        require_positive("side", side)
    require_positive("length", length)
    require_positive("mass", mass)
    k = real("k", k, "a number of at least 2")
    if not (2.0 <= k <= K_MAX):
        raise ValueError(f"k = m L^2/(2 I) must be at least 2 (a dumbbell) and at most "
                         f"{K_MAX:g} (a numerical limit), got {k}")
    if rot_temperature is None:
        rot_temperature = temperature
    require_nonnegative("temperature", temperature)
    require_nonnegative("rot_temperature", rot_temperature)
    rng = np.random.default_rng(seed)
    side = length * (n / density) ** (1.0 / 3.0) if side is None else float(side)
    if not math.isfinite(side):
        raise ValueError(f"cell lengths of {n} needles of length {length!r} at density "
                         f"{density!r} overflow (side {side!r})")
    inertia = mass * length * length / (2.0 * k)  # (** raises OverflowError; * gives inf)

    positions = spatial_order(rng.uniform(0.0, side, size=(n, 3)), side, length)
    axis = rng.normal(size=(n, 3))
    axis /= np.linalg.norm(axis, axis=1)[:, None]
    closed = ~pbc
    if closed.any():
        half = 0.5 * length
        for _ in range(10_000):
            reach = half * np.abs(axis[:, closed])
            x = positions[:, closed]
            bad = np.flatnonzero(np.any((x < reach) | (x > side - reach), axis=1))
            if len(bad) == 0:
                break
            positions[bad] = rng.uniform(0.0, side, size=(len(bad), 3))
            a = rng.normal(size=(len(bad), 3))
            axis[bad] = a / np.linalg.norm(a, axis=1)[:, None]
    velocities = thermal_velocities(rng, n, mass, temperature)
    g = rng.normal(size=(n, 3))
    omega = g - np.sum(g * axis, axis=1)[:, None] * axis
    e_rot = 0.5 * inertia * np.sum(omega**2)
    omega *= math.sqrt(rot_temperature * n / e_rot) if e_rot > 0 else 0.0
    require_finite_draw("velocities", velocities, temperature=temperature, mass=mass)
    require_finite_draw("angular velocities", omega, rot_temperature=rot_temperature,
                        mass=mass, length=length, k=k)

    atoms = gas_atoms(positions, side, pbc)
    atoms.set_masses(np.full(n, float(mass)))
    atoms.set_velocities(velocities)
    atoms.set_array("axis", axis)
    atoms.set_array("angular_velocity", omega)
    atoms.set_array("length", np.full(n, float(length)))
    atoms.set_array("inertia", np.full(n, inertia))
    # a box under 3 L (or over 1e5 L) is one the engine refuses: say so here, at the cause
    try:
        # everything the engine checks (a box under 3 L, an inertia that overflows...),
        # said here, at the cause
        check_range(atoms, length * (1.0 - 1e-12))
        MODEL.validate(atoms)
    except ValueError as err:
        raise ValueError(f"{err}: {n} needles of length {length!r}, mass {mass!r} and k "
                         f"{k!r} at density {density!r} (side {side!r})") from err
    return atoms

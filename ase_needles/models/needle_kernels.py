"""Compiled kernels for inelastic hard needles (infinitely thin rods).

Small pure functions on 3-tuples (``vec``): free flight of a rigid rod, the contact
function of two rods and its derivative bounds, the contact-time search, and the
collision rules, smooth and rough. Notation follows ``docs/collision_rules.md``: ``r``
centre, ``v`` velocity, ``u`` unit axis, ``w`` angular velocity (perpendicular to
``u``), ``s1, s2`` the positions of the closest points of the two lines along the rods.

The search (``contact_time``) first advances on the rod-rod distance
(``segment_distance``), which no pair of material points can close faster than
``|v12| + L1 |w1|/2 + L2 |w2|/2``; this skips, far from contact, the crossings of the
infinite lines outside the rods (1.7x faster searches on a gas at ``n L^3 = 0.72``). Near
contact it is conservative advancement on
``f(t) = r12(t) . (u1(t) x u2(t))``: inside the bounding-sphere window ``|r12| <= R`` the
second derivative obeys ``|f''| <= F2 = 2 |v12| W + R W**2`` with ``W = |w1| + |w2|``, so a
step that keeps the quadratic lower bound of ``|f|`` positive cannot skip a root; where the
quadratic upper bound reaches zero before its vertex a root is bracketed and ``f`` is
monotone there, and it is refined by safeguarded Newton to round-off.
"""

import math

import numpy as np
from numba import njit

from ..trig import sincos
from ..vec import JIT, add, axpy, cross, dot, norm, scale, sub

#: Give up a single pair search after this many steps (counted as a search failure).
MAX_SEARCH_STEPS = 100_000
#: Conservative-advancement steps on the rod-rod distance before the search on ``f``,
CA_STEPS = 16
#: which takes over once the rods are closer than this fraction of their mean length
CA_SWITCH = 0.05
#: largest distance of the lines, relative to the mean half-length, at a contact
MEET_TOLERANCE = 1e-9
#: normal speeds below this fraction of the largest relative speed of material points
#: count as round-off (a pair that has just collided at e = 0 is not moving apart)
SEPARATION = 1e-12


@njit(**JIT)
def rotation_frame(u, w):
    """``(p, |w|)`` with ``p = w/|w| x u``, so that ``u(t) = u cos(|w| t) + p sin(|w| t)``."""
    wn = norm(w)
    if wn == 0.0:
        return (0.0, 0.0, 0.0), 0.0
    return scale(1.0 / wn, cross(w, u)), wn


@njit(**JIT)
def spin(w):
    """``(|w|, 1/|w|, w/|w|)`` of an angular velocity, zeros if it vanishes: what the
    pair filters and searches read of a rod's rotation, computed once per rod and
    prediction rather than once per pair and stage (``models.needles._pair_context``).
    The same values, bit for bit, as ``rotation_frame`` and ``plane_window`` compute."""
    wn = norm(w)
    if wn == 0.0:
        return 0.0, 0.0, (0.0, 0.0, 0.0)
    inv = 1.0 / wn
    return wn, inv, scale(inv, w)


@njit(**JIT)
def sweep(u, w, wn, inv):
    """``p`` of ``rotation_frame`` from ``spin``'s ``|w|`` and ``1/|w|``, bit for bit."""
    if wn == 0.0:
        return (0.0, 0.0, 0.0)
    return scale(inv, cross(w, u))


@njit(**JIT)
def rotate_axis(u, w, dt):
    """Axis after free rotation for a time ``dt``, renormalised against drift.

    A phase ``|w| dt`` beyond floating point (``|w| > 1.8e8`` over ``dt = 1e300``) would
    be ``inf`` and the axis NaN; the rotation is periodic, so ``dt`` is then taken modulo
    the period ``2 pi / |w|``. The angle so found is as good as any other: a phase that
    large is uncertain by far more than ``2 pi`` (the rounding of ``|w|`` alone), and the
    axis stays a unit vector turned about ``w``. Finite phases are not touched.
    """
    p, wn = rotation_frame(u, w)
    if wn == 0.0 or dt == 0.0:
        return u
    phase = wn * dt
    if math.isinf(phase):
        phase = wn * (dt % (2.0 * math.pi / wn))
    s, c = sincos(phase)
    x = axpy(c, u, scale(s, p))
    return scale(1.0 / norm(x), x)


@njit(**JIT)
def line_normal(u1, u2):
    """``u1 x u2`` to full relative precision however close to parallel the axes are.

    Written ``u1 x (u2 - u1)`` (``u1 x (u2 + u1)`` for antiparallel axes): the difference
    of nearly equal components is exact, so no product cancels. The plain cross product
    carries an absolute error ~1e-16, which at an angle of 1e-15 turns its direction by
    ~0.1 rad, leaving it off perpendicular to the rods: the contact function's roots
    move by ~0.1 L and an elastic collision no longer conserves energy.
    """
    # a select, not a jump: the sign of u1 . u2 changes from pair to pair
    same = dot(u1, u2) >= 0.0
    d = sub(u2, u1)
    e = add(u2, u1)
    return cross(u1, (d[0] if same else e[0], d[1] if same else e[1],
                      d[2] if same else e[2]))


@njit(**JIT)
def closest_points(r12, u1, u2):
    """Parameters ``s1, s2`` of the closest points of the lines through two rods.

    Returns ``inf`` for parallel lines, which never count as a contact. The forms of
    ``docs/collision_rules.md``, ``(c b - a) / (1 - c^2)`` and ``(b - c a) / (1 - c^2)`` with
    ``c = u1 . u2``, ``a = r12 . u1``, ``b = r12 . u2``, are written with ``n = u1 x u2``
    (``1 - c^2 = |n|^2``, ``u1 - c u2 = u2 x n``, ``u2 - c u1 = n x u1``): ``1 - c^2``
    rounds to 0 below an angle of about 1e-8 rad, ``|n|^2`` keeps full relative precision
    down to any angle.
    """
    n = line_normal(u1, u2)
    denom = dot(n, n)
    if denom <= 0.0:
        return np.inf, np.inf
    return -dot(r12, cross(u2, n)) / denom, dot(r12, cross(n, u1)) / denom


@njit(**JIT, forceinline=True)
def _axes_at(tau, u1, p1, w1, u2, p2, w2):
    s1, c1 = sincos(w1 * tau)
    s2, c2 = sincos(w2 * tau)
    a = axpy(c1, u1, scale(s1, p1))
    b = axpy(c2, u2, scale(s2, p2))
    da = scale(w1, sub(scale(c1, p1), scale(s1, u1)))
    db = scale(w2, sub(scale(c2, p2), scale(s2, u2)))
    return a, b, da, db


@njit(**JIT, forceinline=True)
def _contact_function(tau, r, v, u1, p1, w1, u2, p2, w2):
    """``f`` and ``f'`` at time ``tau`` after the reference state of the pair."""
    a, b, da, db = _axes_at(tau, u1, p1, w1, u2, p2, w2)
    x = axpy(tau, v, r)
    n = line_normal(a, b)
    f = dot(x, n)
    fp = dot(v, n) + dot(x, cross(da, b)) + dot(x, cross(a, db))
    return f, fp


@njit(**JIT)
def _valid_contact(tau, r, v, u1, p1, w1, u2, p2, w2, length1, length2):
    """Whether the lines meet inside both rods at ``tau`` (a root of ``f``).

    ``f = r12 . (u1 x u2)`` also vanishes where the rods turn parallel (``u1 x u2 = 0``)
    with the lines apart, so the distance of the lines, ``|f| / |u1 x u2|``, must vanish
    too: within ``MEET_TOLERANCE`` of the mean half-length (at a root refined to
    round-off it is round-off).
    """
    a, b, _, _ = _axes_at(tau, u1, p1, w1, u2, p2, w2)
    x = axpy(tau, v, r)
    n = line_normal(a, b)
    gap = MEET_TOLERANCE * 0.25 * (length1 + length2)
    f = dot(x, n)
    if not f * f <= gap * gap * dot(n, n):
        return False
    s1, s2 = closest_points(x, a, b)
    return abs(s1) <= 0.5 * length1 and abs(s2) <= 0.5 * length2


@njit(**JIT, forceinline=True)
def segment_distance(r12, u1, u2, half1, half2):
    """Distance between two rods (centres ``r12`` apart, unit axes, half-lengths).

    The closest points of the lines, clamped to the rods in turn (Ericson, *Real-Time
    Collision Detection*, 5.1.9). Rods within about ``1e-7`` rad of parallel are treated as
    parallel, which is exact for parallel rods and off by about angle x length otherwise.
    """
    b = dot(u1, u2)
    c = dot(u1, r12)
    f = dot(u2, r12)
    denom = 1.0 - b * b
    s = (b * f - c) / denom if denom > 1e-14 else 0.0
    s = min(max(s, -half1), half1)
    t = f + s * b
    # the clamp to rod 2 and the point of rod 1 nearest it, computed always and
    # selected: the same values as the form with a jump, whose branch changes from one
    # call of conservative advancement to the next in 14% of the calls (docs/performance.md)
    outside = (t < -half2) | (t > half2)
    t_clamped = min(max(t, -half2), half2)
    s_clamped = min(max(t_clamped * b - c, -half1), half1)
    s = s_clamped if outside else s
    t = t_clamped if outside else t
    return norm(sub(axpy(s, u1, r12), scale(t, u2)))


@njit(**JIT, forceinline=True)
def _sign(x):
    return 1.0 if x >= 0.0 else -1.0


@njit(**JIT)
def _refine(lo, hi, x, side, r, v, u1, p1, w1, u2, p2, w2):
    """Root of ``f`` in ``[lo, hi]`` (``side*f(lo) >= 0 >= side*f(hi)``), starting at ``x``.

    Newton steps where they shrink the bracket fast enough, bisection otherwise (as in
    Numerical Recipes' ``rtsafe``), to round-off. Returns the bracket's end on the
    approach side, so that after the collision the pair has not crossed the contact plane.

    Round-off ends the search in one of two ways: the bracket is 4e-16 of the time wide,
    or a Newton step has converged (it is below the time's round-off or below the root's
    own uncertainty, the rounding error of ``f``, a few ulps of ``|r12|``, over ``|f'|``)
    and a step of that size past the estimate closes the bracket. Plain rtsafe leaves the
    far end of the bracket in place after Newton converges (Newton approaches from one
    side) and bisects all the way down: 40 to 50 steps in a quarter of the calls. Where
    round-off keeps the sign of ``f`` over a few ulps the step past the estimate doubles.
    """
    f_noise = 8.0e-16 * max(norm(axpy(lo, v, r)), norm(axpy(hi, v, r)))
    dx_old = hi - lo
    grow = 1.0
    closing = 0.0  # width of the bracket if the last step crossed the root
    for _ in range(200):
        f, fp = _contact_function(x, r, v, u1, p1, w1, u2, p2, w2)
        if f == 0.0:
            return x
        if side * f > 0.0:
            lo = x
        else:
            hi = x
        width = hi - lo
        scale_ = max(abs(lo), abs(hi))
        if width <= 4.0e-16 * scale_ + 1.0e-300 or width <= closing:
            break
        closing = 0.0
        xn = lo - 1.0
        nudged = False
        if fp != 0.0:
            step = f / fp
            tol = max(3.0e-16 * scale_, f_noise / abs(fp)) * grow + 1.0e-300
            if abs(step) < tol:
                # converged: step past the estimate
                step = tol if step > 0.0 else -tol
                grow *= 2.0
                nudged = True
            xn = x - step
        if not (lo < xn < hi) or not (nudged or abs(2.0 * f) <= abs(dx_old * fp)):
            xn = lo + 0.5 * width
            nudged = False
        if nudged:
            closing = abs(xn - x) * (1.0 + 1.0e-12)
        dx_old = abs(xn - x)
        if xn == x:
            break
        x = xn
    return lo


@njit(**JIT)
def window(r, v, reach):
    """Interval ``(tau_in, tau_out)`` where ``|r + v tau| <= reach``; empty as ``(inf, inf)``."""
    vv = dot(v, v)
    b = dot(r, v)
    c0 = dot(r, r) - reach * reach
    if vv == 0.0:
        if c0 > 0.0:
            return np.inf, np.inf
        return -np.inf, np.inf
    disc = b * b - vv * c0
    if disc <= 0.0:
        return np.inf, np.inf
    sq = math.sqrt(disc)
    # the two roots in the forms without cancellation
    if b < 0.0:
        t_in = (-b - sq) / vv
        t_out = c0 / (vv * t_in) if t_in != 0.0 else (-b + sq) / vv
    else:
        t_out = (-b + sq) / vv
        t_in = c0 / (vv * t_out) if t_out != 0.0 else (-b - sq) / vv
    return t_in, t_out


@njit(**JIT, inline="always")
def sphere_miss(r, v, reach, span):
    """Whether two bounding spheres of radius sum ``reach`` (centres ``r`` apart,
    relative velocity ``v``) stay apart for ``0 <= tau < span``.

    No square root and no division: most candidates of a prediction in a dense gas are
    apart and either receding, passing wide, or meeting only after the time already
    found, and are rejected here before ``window`` computes their interval. Conservative
    in the sense that matters: ``True`` only where ``window`` would also reject, up to the
    rounding of a tie at ``span`` (a contact at that time is no earlier than the one
    already found).
    """
    c0 = dot(r, r) - reach * reach
    b = dot(r, v)
    vv = dot(v, v)
    disc = b * b - vv * c0
    # they meet at (-b - sqrt(disc)) / vv, which is >= span iff -b - vv span >= sqrt(disc)
    late = -b - vv * span
    # apart now, and receding, or passing wide, or meeting late; bitwise, without
    # branches: which way each candidate goes is unpredictable
    return (c0 > 0.0) & ((b >= 0.0) | (disc <= 0.0) | ((late >= 0.0) & (late * late >= disc)))


@njit(**JIT)
def _slab(r, v, n, half_width):
    """Interval of ``tau`` where ``|n . (r + v tau)| <= half_width``; empty as ``(inf, inf)``."""
    a = dot(n, r)
    b = dot(n, v)
    if b == 0.0:
        if abs(a) <= half_width:
            return -np.inf, np.inf
        return np.inf, np.inf
    t1 = (-half_width - a) / b
    t2 = (half_width - a) / b
    return min(t1, t2), max(t1, t2)


@njit(**JIT)
def plane_window(r, v, u1, om1, u2, om2, length1, length2):
    """Interval of ``tau`` outside which two free rods cannot touch, from their planes of
    rotation (no trigonometry; ``(-inf, inf)`` if neither rotates).

    A rotating rod stays in the plane through its centre perpendicular to its angular
    velocity, and the other rod, whatever its angle, stays within ``L/2 sin(angle between
    the two angular velocities)`` of its own centre along that plane's normal ``n``
    (its axis sweeps a circle, whose extent along ``n`` is ``sqrt(1 - (n . w_hat)**2)``;
    ``L/2 |n . u|`` if it does not rotate). The rods can only touch while
    ``|n . r12(tau)|`` is below that extent: a slab of times, one per rotating rod.
    Axes are taken as perpendicular to their angular velocities up to the 1e-9 that scene
    validation allows, and the slabs are widened by that much.
    """
    w1, _, n1 = spin(om1)
    w2, _, n2 = spin(om2)
    return plane_window_spun(r, v, u1, om1, w1, n1, u2, om2, w2, n2, length1, length2)


@njit(**JIT)
def plane_window_spun(r, v, u1, om1, w1, n1, u2, om2, w2, n2, length1, length2):
    """``plane_window`` with each rod's ``|w|`` and ``w/|w|`` given (``spin``)."""
    lo = -np.inf
    hi = np.inf
    slack = 1.0e-9 * (length1 + length2)
    if w1 > 0.0:
        a, b = _rotation_slab(r, v, n1, u2, om2, w2, length2, slack)
        lo = max(lo, a)
        hi = min(hi, b)
    if w2 > 0.0:
        a, b = _rotation_slab(r, v, n2, u1, om1, w1, length1, slack)
        lo = max(lo, a)
        hi = min(hi, b)
    return lo, hi


@njit(**JIT)
def _rotation_slab(r, v, n, u_other, om_other, w_other, length_other, slack):
    """``plane_window``'s slab for one rod rotating about the unit vector ``n``: the
    times at which the other rod's centre is within its reach of the plane of rotation."""
    if w_other > 0.0:
        c = dot(n, om_other) / w_other
        extent = 0.5 * length_other * math.sqrt(max(0.0, 1.0 - c * c))
    else:
        extent = 0.5 * length_other * abs(dot(n, u_other))
    return _slab(r, v, n, extent + slack)


@njit(**JIT)
def contact_time(r, v, u1, om1, u2, om2, length1, length2, tau_start, tau_end, graze,
                 ca_steps=CA_STEPS, ca_switch=CA_SWITCH):
    """Earliest contact of two free-flying needles in ``[tau_start, tau_end)``.

    Parameters
    ----------
    r, v : tuple of 3 floats
        Relative centre position ``r1 - r2`` (periodic image already chosen) and relative
        velocity at ``tau = 0``.
    u1, om1, u2, om2 : tuple of 3 floats
        Axes and angular velocities at ``tau = 0``.
    length1, length2 : float
        Rod lengths.
    tau_start, tau_end : float
        Search interval, relative to ``tau = 0``.
    graze : float
        Smallest step of the search, as a fraction of ``R / max|f'|`` with ``R`` the mean
        half-length: grazing contacts shallower than about ``graze**2 R`` may be passed over.
    ca_steps, ca_switch : int, float
        Step budget of the first stage (conservative advancement on the rod-rod distance)
        and the distance, relative to the mean length, at which the search on ``f`` takes
        over (defaults ``CA_STEPS``, ``CA_SWITCH``). They change the speed only: the
        second stage alone finds every contact.

    Returns
    -------
    tau : float
        Contact time, ``inf`` if there is none in the interval; with status 1, the time
        the search reached (later than ``tau_start``): no contact before it.
    status : int
        0 normal, 1 the search hit ``MAX_SEARCH_STEPS`` before deciding (a needle
        spinning ``10**6`` times faster than the pair closes crosses the other's line
        ``10**5`` times in one window); the engine searches again from ``tau``.
    """
    t_in, t_out = window(r, v, 0.5 * (length1 + length2))
    lo = max(t_in, tau_start)
    hi = min(t_out, tau_end)
    if not lo < hi:
        return np.inf, 0
    t_in, t_out = plane_window(r, v, u1, om1, u2, om2, length1, length2)
    return search_contact(r, v, u1, om1, u2, om2, length1, length2, max(t_in, lo),
                          min(t_out, hi), graze, ca_steps, ca_switch)


@njit(**JIT)
def first_step(r, v, u1, om1, u2, om2, length1, length2, lo, ca_switch=CA_SWITCH):
    """Where ``search_contact`` started at ``lo`` takes its first step to: no contact
    comes before it. ``inf`` if the pair does not move relative to itself. Also whether
    it is a step of conservative advancement (the rods farther apart than the switch
    distance), after which the search may resume there (``search_contact``'s ``start``)
    instead of taking the same step again.

    The engine takes this step for every pair before it searches any (it costs one
    evaluation of the rods' distance), and then searches the pairs in the order of it,
    so that the earliest contacts come first and cut the searches of the others short,
    or make them unnecessary.
    """
    p1, w1 = rotation_frame(u1, om1)
    p2, w2 = rotation_frame(u2, om2)
    return first_step_framed(r, v, norm(v), u1, p1, w1, u2, p2, w2, length1, length2, lo,
                             ca_switch)


@njit(**JIT)
def first_step_framed(r, v, speed, u1, p1, w1, u2, p2, w2, length1, length2, lo, ca_switch):
    """``first_step`` with the rotation frames (``rotation_frame``) and ``speed = |v|``
    given: the engine computes the predicting rod's once per prediction."""
    vmax = speed + 0.5 * (length1 * w1 + length2 * w2)
    if vmax == 0.0:
        return np.inf, False
    near = ca_switch * 0.5 * (length1 + length2)
    if lo == 0.0:
        # most pairs that get here overlap now: the axes are at hand, no trigonometry
        gap = segment_distance(r, u1, u2, 0.5 * length1, 0.5 * length2)
    else:
        a, b, _, _ = _axes_at(lo, u1, p1, w1, u2, p2, w2)
        gap = segment_distance(axpy(lo, v, r), a, b, 0.5 * length1, 0.5 * length2)
    if gap <= near:
        return lo, False
    # as in search_contact: half the switch distance kept in hand
    return lo + (gap - 0.5 * near) / vmax, True


@njit(**JIT)
def search_contact(r, v, u1, om1, u2, om2, length1, length2, lo, hi, graze,
                   ca_steps=CA_STEPS, ca_switch=CA_SWITCH, start=-np.inf):
    """``contact_time`` inside a window ``[lo, hi)`` that already lies within the
    bounding-sphere window and the planes-of-rotation window (``window``,
    ``plane_window``): the engine has both at hand when it gets here, and computing them
    again cost two square roots and four divisions per search.

    Arguments and results as for ``contact_time``; ``start``, if later than ``lo``, is
    where conservative advancement from ``lo`` has already got to (``first_step``'s
    step, with ``ca_steps`` counting the steps still to take): the search goes on from
    there exactly as it would have after taking that step itself.
    """
    if not lo < hi:
        return np.inf, 0
    p1, w1 = rotation_frame(u1, om1)
    p2, w2 = rotation_frame(u2, om2)
    return search_framed(r, v, norm(v), u1, p1, w1, u2, p2, w2, length1, length2, lo, hi,
                         graze, ca_steps, ca_switch, start)


@njit(**JIT)
def search_framed(r, v, speed, u1, p1, w1, u2, p2, w2, length1, length2, lo, hi, graze,
                  ca_steps, ca_switch, start):
    """``search_contact`` with the rotation frames (``rotation_frame``) and ``speed =
    |v|`` given: the engine computes the predicting rod's once per prediction and the
    partner's once per pair (``models.needles._pair_time``)."""
    if not lo < hi:
        return np.inf, 0
    reach = 0.5 * (length1 + length2)
    wsum = w1 + w2
    f2max = 2.0 * speed * wsum + reach * wsum * wsum
    min_step = graze * 0.5 * reach / (speed + reach * wsum + 1e-300)

    # conservative advancement on the rod-rod distance, which no pair of material points
    # can close faster than vmax: far from contact it skips the crossings of the infinite
    # lines (roots of f outside the rods) that the search on f would have to resolve
    vmax = speed + 0.5 * (length1 * w1 + length2 * w2)
    if vmax == 0.0:
        return np.inf, 0  # neither moves relative to the other: nothing ever changes
    # once per search: each step of conservative advancement waits for the one before,
    # and a division is four times a product's latency
    inv_vmax = 1.0 / vmax
    near = ca_switch * reach
    t = max(lo, start)
    if t >= hi:
        return np.inf, 0
    for _ in range(ca_steps):
        a, b, _, _ = _axes_at(t, u1, p1, w1, u2, p2, w2)
        gap = segment_distance(axpy(t, v, r), a, b, 0.5 * length1, 0.5 * length2)
        if gap <= near:
            break
        # keep half the switch distance in hand: the distance of nearly parallel rods is
        # taken as for parallel ones, off by about angle x length (and it covers the
        # rounding of the reciprocal, a few 1e-16 of the step, many times over)
        t += (gap - 0.5 * near) * inv_vmax
        if t >= hi:
            return np.inf, 0
    f, fp = _contact_function(t, r, v, u1, p1, w1, u2, p2, w2)
    if f == 0.0 and fp != 0.0:
        # touching now and moving through the contact plane (e.g. a contact at the very
        # instant of a cell crossing, found by the prediction made at the crossing); the
        # pair that has just collided never starts here (its search starts later)
        if _valid_contact(t, r, v, u1, p1, w1, u2, p2, w2, length1, length2):
            return t, 0
    if f2max == 0.0:
        # no rotation: f is linear in time, solve directly
        if f * fp >= 0.0:
            return np.inf, 0
        root = t - f / fp
        if root < hi and _valid_contact(root, r, v, u1, p1, w1, u2, p2, w2, length1, length2):
            return root, 0
        return np.inf, 0

    flat = 0
    for _ in range(MAX_SEARCH_STEPS):
        if f == 0.0 and fp == 0.0:
            # no information here; exactly zero at three successive points, f vanishes
            # identically (f is analytic in t): the lines stay coplanar, e.g. a rod
            # turning in the plane of a parallel one. The contact function cannot see a
            # contact there, nor could the rule act (its normal u1 x u2 is normal to the
            # plane of the motion): a degenerate case the model leaves out; decide now
            # rather than creep on in minimum steps
            flat += 1
            if flat >= 3:
                return np.inf, 0
        else:
            flat = 0
        side = _sign(f) if f != 0.0 else _sign(fp)
        h = side * f
        hp = side * fp
        if hp < 0.0:
            # largest step keeping the lower bound h + hp dt - F2 dt^2/2 positive
            step = 2.0 * h / (math.sqrt(hp * hp + 2.0 * f2max * h) - hp)
            d2 = hp * hp - 2.0 * f2max * h
            if d2 >= 0.0:
                # the upper bound h + hp dt + F2 dt^2/2 reaches zero before its vertex:
                # a root is bracketed and f is monotone up to there
                t_hit = t + 2.0 * h / (math.sqrt(d2) - hp)
                bnd = min(t_hit, hi)
                f_bnd, _ = _contact_function(bnd, r, v, u1, p1, w1, u2, p2, w2)
                if side * f_bnd > 0.0 and bnd >= hi:
                    return np.inf, 0  # monotone and still on this side at the window's end
                if side * f_bnd <= 0.0:
                    root = _refine(t, bnd, min(t + step, bnd), side,
                                   r, v, u1, p1, w1, u2, p2, w2)
                    if _valid_contact(root, r, v, u1, p1, w1, u2, p2, w2, length1, length2):
                        return root, 0
                    # the lines cross away from the rods; the next root is at least
                    # 2|f'|/F2 later
                    _, fp_root = _contact_function(root, r, v, u1, p1, w1, u2, p2, w2)
                    t = root + max(2.0 * abs(fp_root) / f2max, min_step)
                    if t >= hi:
                        return np.inf, 0
                    f, fp = _contact_function(t, r, v, u1, p1, w1, u2, p2, w2)
                    continue
        else:
            step = (hp + math.sqrt(hp * hp + 2.0 * f2max * h)) / f2max
        step = max(step, min_step)
        t_new = min(t + step, hi)
        f_new, fp_new = _contact_function(t_new, r, v, u1, p1, w1, u2, p2, w2)
        if side * f_new <= 0.0 and (f_new != 0.0 or side * fp_new < 0.0):
            # a sign change within a forced minimum step (or the window's last stretch),
            # or a step landing on the root, f = 0.0 exactly (from a gap near round-off
            # the lower bound's step is Newton's to the last bits): with the side taken
            # from f' there the search would go on from the far side, through the contact
            root = _refine(t, t_new, t, side, r, v, u1, p1, w1, u2, p2, w2)
            if _valid_contact(root, r, v, u1, p1, w1, u2, p2, w2, length1, length2):
                return root, 0
        if t_new >= hi:
            return np.inf, 0
        t = t_new
        f = f_new
        fp = fp_new
    # undecided: report how far the search got (every step advanced it), so that the
    # caller resumes there instead of taking it for no contact
    return (t, 1) if t > lo else (np.inf, 1)


@njit(**JIT)
def separation_start(r, v, u1, om1, u2, om2, length1, length2, side):
    """Where to start the search for the next contact of a pair that has just collided.

    ``r, v, u1, om1, u2, om2`` are the pair's state at the contact (``tau = 0``), just
    after the collision, and ``side`` the sign of ``f`` on the side it came from. Returns
    ``inf`` (a pair without rotation never returns: ``f`` is linear), a positive time (no
    contact before it), or ``-1`` if the pair is not moving apart: the contact persists.

    - Moving apart (``side f' > 0`` beyond round-off): ``f`` cannot return to zero within
      ``2 |f'| / F2``; the search starts half-way, so that round-off in the sign of ``f``
      at the contact cannot make it re-find the collision just processed.
    - Not moving apart at any resolvable rate (``e = 0``, or the end of a chatter whose
      gaps shrink by ``e``): ``f''`` decides. Rotation pressing the rods together
      (``side f'' <= 0``) is a contact that persists, which hard-core dynamics cannot
      represent: the engine collides the pair again at once, and the run's collapse guard
      stops it. Otherwise the rods part as ``f''`` tau^2 / 2 and the search starts once
      that is clear of round-off. (Taking the side from the sign of ``f`` here, which is
      round-off, let pairs pressed together pass through each other.)
    """
    p1, w1 = rotation_frame(u1, om1)
    p2, w2 = rotation_frame(u2, om2)
    wsum = w1 + w2
    reach = 0.5 * (length1 + length2)
    speed = norm(v)
    f2max = 2.0 * speed * wsum + reach * wsum * wsum
    if f2max == 0.0:
        return np.inf
    _, fp = _contact_function(0.0, r, v, u1, p1, w1, u2, p2, w2)
    nn = norm(line_normal(u1, u2))
    resolvable = SEPARATION * nn * (speed + reach * wsum)
    if side * fp > resolvable:
        return abs(fp) / f2max
    # f'' = 2 v . n' + r . n'' with n = u1 x u2, u' = w (p cos - u sin), u'' = -w^2 u
    d1 = scale(w1, p1)
    d2 = scale(w2, p2)
    n1 = add(cross(d1, u2), cross(u1, d2))
    n2 = axpy(-(w1 * w1 + w2 * w2), cross(u1, u2), scale(2.0, cross(d1, d2)))
    fpp = 2.0 * dot(v, n1) + dot(r, n2)
    if not side * fpp > resolvable * wsum:
        return -1.0
    return math.sqrt(2.0 * SEPARATION * reach * nn / abs(fpp))


@njit(**JIT)
def contact_frame(r12, v1, v2, u1, u2, om1, om2, mass1, mass2, inertia1, inertia2):
    """The contact of two needles touching at ``r12`` (``docs/collision_rules.md``).

    Returns the unit normal ``n = u1 x u2/|u1 x u2|``, the contact parameters ``s1, s2``,
    the relative velocity ``V`` of the contact points and its normal part ``V . n``, and
    the effective inverse mass along the normal ``1/m1 + 1/m2 + s1^2/I1 + s2^2/I2``.
    """
    s1, s2 = closest_points(r12, u1, u2)
    n = line_normal(u1, u2)
    n = scale(1.0 / norm(n), n)
    # contact-point velocities v + s (w x u)
    rel = sub(axpy(s1, cross(om1, u1), v1), axpy(s2, cross(om2, u2), v2))
    vn = dot(rel, n)
    eff = 1.0 / mass1 + 1.0 / mass2 + s1 * s1 / inertia1 + s2 * s2 / inertia2
    return n, s1, s2, rel, vn, eff


@njit(**JIT)
def collision_impulse(r12, v1, v2, u1, u2, om1, om2, mass1, mass2, inertia1, inertia2,
                      restitution):
    """Smooth-needle collision at contact (``docs/collision_rules.md``).

    Returns the impulse ``a`` along the unit normal ``n = u1 x u2/|u1 x u2|`` (on needle
    1; ``-a n`` on needle 2), ``n``, the contact parameters ``s1, s2``, the normal
    relative velocity ``V . n`` of the contact points and the effective inverse mass
    ``1/m1 + 1/m2 + s1^2/I1 + s2^2/I2``.
    """
    n, s1, s2, _, vn, eff = contact_frame(r12, v1, v2, u1, u2, om1, om2, mass1, mass2,
                                          inertia1, inertia2)
    a = -(1.0 + restitution) * vn / eff
    return a, n, s1, s2, vn, eff


@njit(**JIT)
def rough_impulse(n, s1, s2, rel, vn, eff, u1, u2, mass1, mass2, inertia1, inertia2,
                  restitution, tangential):
    """The impulse ``J`` on needle 1 of a rough collision, and the energy it dissipates.

    Solves ``M J = V' - V`` with ``V' = -e (V . n) n - beta V_t`` and
    ``M = (1/m1 + 1/m2) 1 + (s1^2/I1) P1 + (s2^2/I2) P2``, ``Pi = 1 - ui ui^T``
    (``docs/collision_rules.md``). ``n`` is an eigenvector of ``M`` (eigenvalue ``eff``),
    so the normal part is the smooth rule; the tangential part is a 2x2 solve in the
    orthonormal basis ``t1 = u1``, ``t2 = n x u1`` of the plane of the axes, in which
    ``u2 = (c, s)`` and ``M = [[mu + a2 s^2, -a2 c s], [-a2 c s, mu + a1 + a2 c^2]]``.
    Its determinant is at least ``mu^2``: the solve is as well conditioned for parallel
    axes as for crossed ones (what is ill-conditioned there is ``n`` and ``s1, s2``,
    which ``line_normal`` and ``closest_points`` keep to full relative precision).

    Returns ``(J, loss)`` with ``loss = (1 - e^2) vn^2 / (2 eff) +
    (1 - beta^2) V_t . M^-1 V_t / 2 >= 0``.
    """
    mu = 1.0 / mass1 + 1.0 / mass2
    a1 = s1 * s1 / inertia1
    a2 = s2 * s2 / inertia2
    t2 = cross(n, u1)
    c = dot(u2, u1)
    s = dot(u2, t2)
    m11 = mu + a2 * s * s
    m12 = -a2 * c * s
    m22 = mu + a1 + a2 * c * c
    det = m11 * m22 - m12 * m12
    # V_t in the plane's basis (its normal part drops out of both projections)
    x1 = dot(rel, u1)
    x2 = dot(rel, t2)
    y1 = (m22 * x1 - m12 * x2) / det
    y2 = (m11 * x2 - m12 * x1) / det
    jn = -(1.0 + restitution) * vn / eff
    jt = -(1.0 + tangential)
    impulse = axpy(jn, n, axpy(jt * y1, u1, scale(jt * y2, t2)))
    loss = (0.5 * (1.0 - restitution * restitution) * vn * vn / eff
            + 0.5 * (1.0 - tangential * tangential) * (x1 * y1 + x2 * y2))
    return impulse, loss


@njit(**JIT)
def apply_impulse(j, s1, s2, v1, v2, u1, u2, om1, om2, mass1, mass2, inertia1, inertia2):
    """Velocities and angular velocities ``(v1', v2', w1', w2')`` after the impulse ``j``
    on needle 1 (``-j`` on needle 2) at the contact parameters ``s1, s2``."""
    v1n = axpy(1.0 / mass1, j, v1)
    v2n = axpy(-1.0 / mass2, j, v2)
    om1n = axpy(s1 / inertia1, cross(u1, j), om1)
    om2n = axpy(-s2 / inertia2, cross(u2, j), om2)
    return v1n, v2n, om1n, om2n


@njit(**JIT)
def after_impulse(a, n, s1, s2, v1, v2, u1, u2, om1, om2, mass1, mass2, inertia1, inertia2):
    """Velocities and angular velocities ``(v1', v2', w1', w2')`` after the impulse
    ``a n`` of ``collision_impulse``."""
    return apply_impulse(scale(a, n), s1, s2, v1, v2, u1, u2, om1, om2, mass1, mass2,
                         inertia1, inertia2)


# ---------------------------------------------------------------------------------------
# a needle and a flat wall (``docs/walls.md``)

#: a wall search gives up after this many stretches of constant tip (``wall_contact``)
#: and is resumed from where it got (a ``RECHECK``)
MAX_WALL_PIECES = 10_000
#: Newton steps on one stretch at most; a grazing contact (a double root) converges
#: linearly, to round-off in about 60
MAX_WALL_NEWTON = 100


@njit(**JIT, forceinline=True)
def wall_gap(tau, h0, a, q0, q1, w, half, sig):
    """Distance from the wall of the tip ``-sig`` of a free needle, and its rate.

    ``h(tau) = h0 + a tau - half sig q(tau)`` with ``q(tau) = q0 cos(w tau) +
    q1 sin(w tau)`` the axis component along the wall's inward normal. On a stretch of
    time where ``sig = sign(q)`` this is the nearer tip's distance, a convex function
    of ``tau`` (``h'' = half w^2 |q| >= 0``).
    """
    s, c = sincos(w * tau)
    q = q0 * c + q1 * s
    dq = w * (q1 * c - q0 * s)
    return h0 + a * tau - half * sig * q, a - half * sig * dq


@njit(**JIT)
def wall_contact(h0, a, q0, q1, w, half, tau_skip, tau_end):
    """Earliest time ``tau`` in ``[0, tau_end]`` at which a tip of a free needle reaches a
    flat wall (``docs/walls.md``, "Contact time").

    Parameters
    ----------
    h0, a : float
        Distance of the centre from the wall at ``tau = 0`` and its rate (negative:
        approaching).
    q0, q1 : float
        The axis' component along the wall's inward normal at ``tau = 0`` and that of
        ``p = w_hat x u``, so that it is ``q0 cos(w tau) + q1 sin(w tau)``.
    w : float
        ``|angular_velocity|``.
    half : float
        Half the needle's length.
    tau_skip : float
        The time of a contact with this wall just processed (the needle's last
        collision; ``-inf`` if it was not this wall): its stretch of constant tip holds
        no later contact, and the search starts after it.
    tau_end : float
        End of the search (``inf``: none).

    Returns
    -------
    tau, status : float, int
        The contact time, ``inf`` if none in the interval; status 1 if the search stopped
        after ``MAX_WALL_PIECES`` stretches with no contact before ``tau`` (search again
        from there).

    The nearer tip's distance ``h(tau) = h0 + a tau - half |q(tau)|`` has a kink where
    the needle is parallel to the wall (``q = 0``, the nearer tip changes) and is convex
    between kinks. On each such stretch, Newton's method started from its left end never
    passes the first root (on a convex function the tangent lies below it) and stops at
    a point where ``h' >= 0`` or the tangent's root lies beyond the stretch: then there is
    no root on it. So the search visits the stretches in order, and only within the
    window where the centre is within ``half |amplitude of q|`` of the wall.
    """
    amp = math.sqrt(q0 * q0 + q1 * q1)
    reach = half * amp
    if a < 0.0:
        lo = (h0 - reach) / -a
        # the centre at the wall: a tip is past it (now, for a centre a hair past the
        # wall by round-off)
        hi = max(h0 / -a, 0.0)
    elif h0 > reach:
        return np.inf, 0  # receding or still, and out of reach
    else:
        lo = 0.0
        hi = (reach - h0) / a if a > 0.0 else np.inf
    lo = max(lo, 0.0)
    hi = min(hi, tau_end)
    if not lo <= hi:
        return np.inf, 0
    if w == 0.0 or amp == 0.0:
        if tau_skip > -np.inf or not a < 0.0:
            return np.inf, 0
        # a fixed orientation: the tip's distance is linear
        return max((h0 - half * abs(q0)) / -a, 0.0), 0
    phase = math.atan2(q1, q0)
    # stretch j lies between the kinks at (phase + pi/2 + j pi) / w; q < 0 on even j
    t = lo
    j = math.floor((w * t - phase - 0.5 * math.pi) / math.pi)
    if tau_skip > -np.inf:
        js = math.floor((w * tau_skip - phase - 0.5 * math.pi) / math.pi)
        if js >= j:
            j = js + 1
            t = max(t, (phase + 0.5 * math.pi + j * math.pi) / w)
    for _ in range(MAX_WALL_PIECES):
        if t > hi:
            return np.inf, 0
        end = min((phase + 0.5 * math.pi + (j + 1) * math.pi) / w, hi)
        sig = -1.0 if j % 2 == 0 else 1.0
        x = t
        for _ in range(MAX_WALL_NEWTON):
            g, gp = wall_gap(x, h0, a, q0, q1, w, half, sig)
            if g <= 0.0:
                if gp < 0.0:
                    return x, 0  # at the wall (or round-off past it) and approaching
                break  # at the wall and leaving: rising from here on this stretch
            if gp >= 0.0:
                break  # positive and rising: none on this stretch
            xn = x - g / gp
            if xn > end:
                break  # the tangent, a lower bound, stays positive to the stretch's end
            if not xn > x:
                return x, 0  # converged to round-off
            x = xn
        else:
            return x, 0  # a graze (double root), converged linearly
        if end >= hi:
            return np.inf, 0
        t = end
        j += 1
    return t, 1


@njit(**JIT)
def wall_impulse(v, u, w, nrm, mass, inertia, half, restitution):
    """A smooth flat wall of inward normal ``nrm`` and restitution ``e`` on the needle
    touching it with a tip (``docs/walls.md``, "Rules").

    The tip ``s`` is the one nearer the wall (``s = -sign(u . nrm)``; for a needle
    parallel to it, the one approaching). Its normal velocity is
    ``g = v . n + s (L/2) w . (u x n)``; the impulse ``J n`` at the tip, with
    ``J = -(1 + e) g / (1/m + (L/2)^2 |u x n|^2 / I)``, makes it ``-e g``. Returns
    ``(v', w', loss, g, s)``; nothing changes if the tip is not approaching (``g >= 0``).
    """
    q = dot(u, nrm)
    lever = cross(u, nrm)
    if q > 0.0:
        s = -1.0
    elif q < 0.0:
        s = 1.0
    else:
        s = -1.0 if dot(w, lever) > 0.0 else 1.0
    g = dot(v, nrm) + s * half * dot(w, lever)
    if not g < 0.0:
        return v, w, 0.0, g, s
    inv_eff = 1.0 / mass + half * half * dot(lever, lever) / inertia
    jn = -(1.0 + restitution) * g / inv_eff
    v2 = axpy(jn / mass, nrm, v)
    w2 = axpy(jn * s * half / inertia, lever, w)
    return v2, w2, 0.5 * (1.0 - restitution * restitution) * g * g / inv_eff, g, s

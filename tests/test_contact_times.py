"""Contact times of analytic two-body scenes, through the kernels and the full engine.

Each expected time is worked out by hand in the test. The kernel refines a bracketed root
of ``f`` to round-off (the bracket is shrunk to ~4e-16 relative) and the engine adds only
the offsets of the box centre, so times agree to round-off; 1e-12 relative is ample and
still far below any physical error (a missed root, a wrong root, a wrong rotation).
"""

import math

import numpy as np
import pytest

import ase_needles
from ase_needles.models import needle_kernels as nk
from ase_needles.models import sphere_kernels as sk
from ase_needles.testing.twobody import closest_params, needle_pair, rodrigues, sphere_pair, tup

RTOL = 1e-12
GRAZE = 1e-9  # the package's default smallest search step (relative)
X, Y, Z = (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)
ZERO = (0.0, 0.0, 0.0)


def kernel_time(r1, r2, u1, u2, v1=ZERO, v2=ZERO, w1=ZERO, w2=ZERO, length=1.0,
                tau_end=math.inf):
    r = tup(np.subtract(r1, r2))
    v = tup(np.subtract(v1, v2))
    tau, status = nk.contact_time(r, v, tup(u1), tup(w1), tup(u2), tup(w2), length, length,
                                  0.0, tau_end, GRAZE)
    assert status == 0
    return tau


def engine_time(r1, r2, u1, u2, v1=ZERO, v2=ZERO, w1=ZERO, w2=ZERO, max_time=100.0,
                box=4.0):
    """Time of the first collision of the pair as a scene (box 4 L), or None if there is
    none before ``max_time`` (finite, so that a missed contact fails instead of hanging)."""
    atoms = needle_pair(r1, r2, u1, u2, v1=v1, v2=v2, w1=w1, w2=w2, box=box)
    dyn = ase_needles.EventDrivenDynamics(atoms, 1.0, restitution=1.0, collision_time=0.0)
    dyn.run_until(max_time, collisions=1)
    return dyn.get_time() if dyn.collisions == 1 else None


def state_at(tau, r1, r2, u1, u2, v1=ZERO, v2=ZERO, w1=ZERO, w2=ZERO):
    """Free flight written out here: ``r12``, ``u1``, ``u2`` at ``tau``."""
    r12 = np.subtract(r1, r2) + tau * np.subtract(v1, v2)
    return r12, rodrigues(u1, w1, tau), rodrigues(u2, w2, tau)


# ---------------------------------------------------------------------------------------
# (i) perpendicular, non-rotating, approaching along the common normal

# needle 1 along x at the origin; needle 2 along y at (0.1, -0.2, 0.7), moving with
# (0.03, 0.01, -0.5). f = r12 . (x X y) = z-gap, so contact at t = 0.7 / 0.5 = 1.4, at
# s1 = 0.1 + 0.03 t = 0.142 and s2 = -(y of needle 2) = 0.2 - 0.01 t = 0.186: inside.
PERP = dict(r1=(0, 0, 0), r2=(0.1, -0.2, 0.7), u1=X, u2=Y, v2=(0.03, 0.01, -0.5))
PERP_TIME = 0.7 / 0.5


def test_perpendicular_approach_kernel():
    tau = kernel_time(**PERP)
    assert tau == pytest.approx(PERP_TIME, rel=RTOL)
    s1, s2 = closest_params(*state_at(tau, **PERP))
    assert s1 == pytest.approx(0.1 + 0.03 * PERP_TIME, rel=1e-12)
    assert s2 == pytest.approx(0.2 - 0.01 * PERP_TIME, rel=1e-12)


def test_perpendicular_approach_engine():
    assert engine_time(**PERP) == pytest.approx(PERP_TIME, rel=RTOL)


@pytest.mark.parametrize("gap,speed,box", [(0.9, 1.0, 4.0), (1.5, 0.25, 4.0),
                                           (3.0, 0.25, 8.0), (0.01, 2.0, 4.0)])
def test_perpendicular_head_on_gap_over_speed(gap, speed, box):
    """Starting inside and outside the bounding-sphere window, and several cells away in
    the engine (gap < box/2, so the nearest image is the one above): t = gap / speed."""
    scene = dict(r1=(0, 0, gap), r2=(0, 0, 0), u1=X, u2=Y, v1=(0, 0, -speed))
    assert kernel_time(**scene) == pytest.approx(gap / speed, rel=RTOL)
    assert engine_time(**scene, box=box) == pytest.approx(gap / speed, rel=RTOL)


def test_receding_pair_never_touches():
    scene = dict(r1=(0, 0, 0.3), r2=(0, 0, 0), u1=X, u2=Y, v1=(0, 0, 0.5))
    assert kernel_time(**scene) == math.inf


# ---------------------------------------------------------------------------------------
# (ii) a rotating needle sweeping into a resting one
#
# Needle 1 centred at the origin, along x, rotating about z at rate w: u1 = (cos wt,
# sin wt, 0). Needle 2 along z through (0, b, 0), at rest. With r12 = (0, -b, 0) and
# u1 X u2 = (sin wt, -cos wt, 0): f = b cos wt, zero first at wt = pi/2, when
# u1 = y and the meeting point (0, b, 0) is at s1 = b, s2 = 0: a contact if b <= L/2.


@pytest.mark.parametrize("b,w", [(0.3, 1.0), (0.45, 7.5), (0.1, 0.2)])
def test_rotating_needle_sweeps_into_resting_one(b, w):
    scene = dict(r1=(0, 0, 0), r2=(0, b, 0), u1=X, u2=Z, w1=(0, 0, w))
    expected = 0.5 * math.pi / w
    tau = kernel_time(**scene)
    assert tau == pytest.approx(expected, rel=RTOL)
    s1, s2 = closest_params(*state_at(tau, **scene))
    assert s1 == pytest.approx(b, rel=1e-12)
    assert s2 == pytest.approx(0.0, abs=1e-12)
    assert engine_time(**scene) == pytest.approx(expected, rel=RTOL)


def test_rotating_needle_with_counter_rotation_direction():
    """Rotating the other way (w along -z) the line reaches needle 2's line at
    wt = pi/2 again, now with u1 = -y and s1 = -b."""
    b, w = 0.3, 2.0
    scene = dict(r1=(0, 0, 0), r2=(0, b, 0), u1=X, u2=Z, w1=(0, 0, -w))
    tau = kernel_time(**scene)
    assert tau == pytest.approx(0.5 * math.pi / w, rel=RTOL)
    s1, _ = closest_params(*state_at(tau, **scene))
    assert s1 == pytest.approx(-b, rel=1e-12)


# ---------------------------------------------------------------------------------------
# (iii) roots of f away from the rods are not contacts
#
# As in (ii) with b = 0.3 and w = 1, but needle 2 also moves along z: centre
# (0, b, -Z0 + vz t). f = b cos t does not depend on z, so its roots stay at t = pi/2,
# 3 pi/2, ...; the meeting point (0, b, 0) is at s2 = Z0 - vz t on needle 2. With
# vz = 0.3 and Z0 = vz * 3 pi/2: at t = pi/2, s2 = 0.3 pi = 0.94 > L/2 (the lines cross
# below the rod; |r12| = 0.99 < L, so inside the search window); at t = 3 pi/2, s2 = 0:
# the real contact, with s1 = -b. Needle 2's rod spans z = 0 only for
# t in [(Z0 - 0.5)/vz, (Z0 + 0.5)/vz] = [3.05, 6.38], so nothing touches before.

VZ = 0.3
Z0 = VZ * 1.5 * math.pi
CROSS_AWAY = dict(r1=(0, 0, 0), r2=(0, 0.3, -Z0), u1=X, u2=Z, w1=(0, 0, 1.0),
                  v2=(0, 0, VZ))


def test_root_outside_the_rods_is_skipped():
    # the first root is in the window and outside needle 2
    r12, u1, u2 = state_at(0.5 * math.pi, **CROSS_AWAY)
    assert np.linalg.norm(r12) < 1.0
    s1, s2 = closest_params(r12, u1, u2)
    assert abs(s1) <= 0.5 < abs(s2)
    # not reported on its own ...
    assert kernel_time(**CROSS_AWAY, tau_end=3.0) == math.inf
    # ... and the later real contact is
    tau = kernel_time(**CROSS_AWAY)
    assert tau == pytest.approx(1.5 * math.pi, rel=RTOL)
    s1, s2 = closest_params(*state_at(tau, **CROSS_AWAY))
    assert s1 == pytest.approx(-0.3, rel=1e-12)
    assert s2 == pytest.approx(0.0, abs=1e-12)
    assert engine_time(**CROSS_AWAY) == pytest.approx(1.5 * math.pi, rel=RTOL)


def test_linear_root_outside_the_rods_is_no_contact():
    """Non-rotating: needle 2 (along y) passes needle 1's line at x = 0.7 > L/2."""
    scene = dict(r1=(0, 0, 0), r2=(0.7, 0, 0.4), u1=X, u2=Y, v2=(0, 0, -1.0))
    assert kernel_time(**scene) == math.inf
    assert engine_time(**scene, max_time=5.0) is None
    # the same pass at x = 0.45 is a contact at t = 0.4
    scene["r2"] = (0.45, 0, 0.4)
    assert kernel_time(**scene) == pytest.approx(0.4, rel=RTOL)


# ---------------------------------------------------------------------------------------
# (iv) contacts exactly at a tip


@pytest.mark.parametrize("side", [1.0, -1.0])
def test_rotating_tip_touches_exactly_at_half_length(side):
    """(ii) with b = L/2: the tip reaches (0, b, 0) at wt = pi/2 with s1 = L/2 exactly;
    b a hair beyond L/2 never touches (the meeting point is off the rod at every root)."""
    w = 1.7
    scene = dict(r1=(0, 0, 0), r2=(0, side * 0.5, 0), u1=X, u2=Z, w1=(0, 0, w))
    tau = kernel_time(**scene)
    assert tau == pytest.approx(0.5 * math.pi / w, rel=RTOL)
    s1, _ = closest_params(*state_at(tau, **scene))
    assert abs(s1) == pytest.approx(0.5, abs=1e-12)
    assert engine_time(**scene) == pytest.approx(0.5 * math.pi / w, rel=RTOL)

    scene["r2"] = (0, side * 0.5 * (1 + 1e-9), 0)
    assert kernel_time(**scene, tau_end=20.0) == math.inf
    assert engine_time(**scene, max_time=20.0) is None
    scene["r2"] = (0, side * 0.5 * (1 - 1e-9), 0)
    assert kernel_time(**scene) == pytest.approx(0.5 * math.pi / w, rel=RTOL)


@pytest.mark.parametrize("tip", [0.5, -0.5])
def test_translating_tip_contact(tip):
    """Needle 2 (along y) falls onto needle 1's tip: at x = +-L/2 it touches at t = 0.4,
    at x = +-(L/2 + 1e-12) it misses; the same for needle 2's own tip."""
    scene = dict(r1=(0, 0, 0), r2=(tip, 0, 0.4), u1=X, u2=Y, v2=(0, 0, -1.0))
    assert kernel_time(**scene) == pytest.approx(0.4, rel=RTOL)
    scene["r2"] = (tip * (1 + 2e-12), 0, 0.4)
    assert kernel_time(**scene) == math.inf
    # the tip of needle 2 on the middle of needle 1
    scene["r2"] = (0, tip, 0.4)
    assert kernel_time(**scene) == pytest.approx(0.4, rel=RTOL)
    scene["r2"] = (0, tip * (1 + 2e-12), 0.4)
    assert kernel_time(**scene) == math.inf


# ---------------------------------------------------------------------------------------
# (v) parallel needles


def test_parallel_non_rotating_needles_never_collide():
    """Exactly parallel, in different planes, sliding past each other: no contact, and the
    search returns at once (f is identically zero)."""
    for r2, v2 in [((0.2, 0.6, 0.2), (0, -1, 0)), ((0.0, 0.0, 0.3), (0.5, 0.2, 0)),
                   ((0.1, 0.05, 0.0), (0, 0, 0))]:
        scene = dict(r1=(0, 0, 0), r2=r2, u1=X, u2=X, v2=v2)
        assert kernel_time(**scene) == math.inf
        assert kernel_time(**scene, tau_end=1e3) == math.inf
    scene = dict(r1=(0, 0, 0), r2=(0.2, 0.6, 0.2), u1=X, u2=X, v2=(0, -1, 0))
    assert engine_time(**scene, max_time=10.0) is None


def test_rotating_needle_parallel_at_every_root():
    """Needle 1 rotates in the plane z = 0, needle 2 lies along x in the plane z = 0.1:
    they never touch. f = 0.1 sin wt vanishes exactly when the rods are parallel (w t =
    k pi), which must not count as a contact nor stall the search."""
    scene = dict(r1=(0, 0, 0), r2=(0, 0.3, 0.1), u1=X, u2=X, w1=(0, 0, 2.0))
    assert kernel_time(**scene, tau_end=30.0) == math.inf
    assert engine_time(**scene, max_time=30.0) is None


# ---------------------------------------------------------------------------------------
# (vi) spheres


def sphere_kernel_time(r, v, diameter=1.0):
    return sk.contact_time(tup(r), tup(v), diameter, 0.0, math.inf)


def sphere_engine_time(r, v, max_time=100.0):
    atoms = sphere_pair((0, 0, 0), tuple(-np.asarray(r, float)), v1=tuple(v))
    dyn = ase_needles.EventDrivenDynamics(atoms, 1.0, restitution=1.0, collision_time=0.0)
    dyn.run_until(max_time, collisions=1)
    return dyn.get_time() if dyn.collisions == 1 else None


def test_spheres_head_on():
    # centres 1.5 apart, closing at 2: contact after (1.5 - 1)/2
    r, v = (1.5, 0, 0), (-2.0, 0, 0)
    assert sphere_kernel_time(r, v) == pytest.approx(0.25, rel=RTOL)
    assert sphere_engine_time(r, v) == pytest.approx(0.25, rel=RTOL)


@pytest.mark.parametrize("b", [0.0, 0.6, 0.99])
def test_spheres_with_impact_parameter(b):
    """Impact parameter b (< sigma): contact when the separation along v is
    sqrt(sigma^2 - b^2), i.e. t = (1.5 - sqrt(1 - b^2)) / 2; also the general quadratic
    t = (|r.v| - sqrt((r.v)^2 - v^2 (r^2 - sigma^2))) / v^2."""
    r, v = np.array([1.5, b, 0.0]), np.array([-2.0, 0.0, 0.0])
    geometric = (1.5 - math.sqrt(1 - b * b)) / 2.0
    rv, vv, rr = r @ v, v @ v, r @ r
    quadratic = (abs(rv) - math.sqrt(rv * rv - vv * (rr - 1.0))) / vv
    assert geometric == pytest.approx(quadratic, rel=1e-12)
    assert sphere_kernel_time(r, v) == pytest.approx(geometric, rel=RTOL)
    assert sphere_engine_time(r, v) == pytest.approx(geometric, rel=RTOL)


def test_spheres_oblique_3d():
    rng = np.random.default_rng(3)
    for _ in range(100):
        r = rng.normal(size=3)
        r *= rng.uniform(1.05, 3.0) / np.linalg.norm(r)
        v = rng.normal(size=3)
        rv, vv, rr = r @ v, v @ v, r @ r
        disc = rv * rv - vv * (rr - 1.0)
        want = (abs(rv) - math.sqrt(disc)) / vv if rv < 0 and disc >= 0 else math.inf
        got = sphere_kernel_time(r, v)
        if want == math.inf:
            assert got == math.inf
        else:
            assert got == pytest.approx(want, rel=1e-10)
            x = r + got * v
            assert x @ x == pytest.approx(1.0, rel=1e-10)


def test_spheres_missing_or_receding():
    assert sphere_kernel_time((1.5, 1.01, 0), (-2.0, 0, 0)) == math.inf  # b > sigma
    assert sphere_kernel_time((1.5, 0, 0), (2.0, 0, 0)) == math.inf  # receding
    assert sphere_engine_time((1.5, 1.01, 0), (-2.0, 0, 0), max_time=1.0) is None


# ---------------------------------------------------------------------------------------
# contacts at the very start or end of a search interval (both once missed: a contact
# at the instant of a cell crossing let the needles pass through each other)


@pytest.mark.parametrize("z1", [0.5, 0.6])
def test_contact_coinciding_with_a_cell_crossing(z1):
    """Needle 1 (along x) rises at 0.25 into needle 2 (along y, at rest) dead centre.
    Needle 2 sits at z = 2, on a face of the engine's cells (box 4 L, cells of side L),
    and needle 1 starts two cells below, out of needle 2's neighbourhood: the contact is
    found only by needle 1's prediction, and it falls exactly on needle 1's crossing of
    that face, at t = (2 - z1) / 0.25."""
    scene = dict(r1=(0, 0, z1 - 2.0), r2=(0, 0, 0), u1=X, u2=Y, v1=(0, 0, 0.25))
    atoms = needle_pair(**scene, centre=(2.0, 2.0, 2.0))
    dyn = ase_needles.EventDrivenDynamics(atoms, 1.0, restitution=1.0, collision_time=0.0)
    dyn.run_until(12.0, collisions=1)
    assert dyn.collisions == 1
    assert dyn.get_time() == pytest.approx((2.0 - z1) / 0.25, rel=RTOL)


def test_contact_on_a_cell_face_found_from_the_neighbouring_cell():
    """Control for the case above: starting in the adjacent cell (z1 = 1.3), needle 2's
    own prediction finds the contact at t = 0.7 / 0.25."""
    scene = dict(r1=(0, 0, -0.7), r2=(0, 0, 0), u1=X, u2=Y, v1=(0, 0, 0.25))
    atoms = needle_pair(**scene, centre=(2.0, 2.0, 2.0))
    dyn = ase_needles.EventDrivenDynamics(atoms, 1.0, restitution=1.0, collision_time=0.0)
    dyn.run_until(12.0, collisions=1)
    assert dyn.collisions == 1
    assert dyn.get_time() == pytest.approx(0.7 / 0.25, rel=RTOL)


@pytest.mark.parametrize("w1", [ZERO, (0.0, 0.5, 0.0)])
def test_contact_at_the_start_of_the_interval(w1):
    """Two rods touching at their centres now (f = 0, s1 = s2 = 0), needle 1 moving
    through needle 2 at speed 1: the contact is at tau = 0, inside [0, inf)."""
    assert kernel_time((0, 0, 0), (0, 0, 0), X, Y, v1=(0, 0, -1.0), w1=w1) == 0.0


def test_segment_distance_against_brute_force_minimum():
    """The rod-rod distance behind the search's first stage: against the minimum over a
    fine grid of points on both rods (grid error at most h/sqrt(2), h the spacing)."""
    rng = np.random.default_rng(7)
    m = 1201
    for _ in range(40):
        u1, u2 = (x / np.linalg.norm(x) for x in rng.normal(size=(2, 3)))
        if rng.random() < 0.2:
            u2 = u1 + 1e-9 * rng.normal(size=3)  # nearly parallel
            u2 /= np.linalg.norm(u2)
        half1, half2 = rng.uniform(0.2, 1.0, size=2)
        r12 = rng.normal(scale=0.8, size=3)
        s = np.linspace(-half1, half1, m)
        t = np.linspace(-half2, half2, m)
        p1 = r12 + s[:, None] * u1
        p2 = t[:, None] * u2
        grid = np.sqrt(((p1[:, None, :] - p2[None, :, :]) ** 2).sum(-1)).min()
        got = nk.segment_distance(tuple(r12), tuple(u1), tuple(u2), half1, half2)
        h = 2 * max(half1, half2) / (m - 1)
        # nearly parallel rods are taken as parallel: off by about angle x length
        angle = math.asin(min(1.0, float(np.linalg.norm(np.cross(u1, u2)))))
        assert got <= grid + 1e-12 + 2 * angle * (half1 + half2)
        assert got >= grid - h / math.sqrt(2)


def _random_contact(rng, kind):
    """A pair built backwards from a contact at a random time ``T``: the rods cross at
    ``s1, s2`` inside both at ``T``; then free flight back to ``tau = 0``. ``kind``:
    both rotating, one rotating, parallel angular velocities, neither rotating."""
    def unit():
        x = rng.normal(size=3)
        return x / np.linalg.norm(x)

    def perp(u):
        g = rng.normal(scale=3.0, size=3)
        return g - g.dot(u) * u

    big_t = rng.uniform(0.01, 3.0)
    u1, u2 = unit(), unit()
    s1, s2 = rng.uniform(-0.5, 0.5, size=2)
    cross_point = rng.normal(size=3)
    c1, c2 = cross_point - s1 * u1, cross_point - s2 * u2
    w1, w2 = perp(u1), perp(u2)
    if kind == "one":
        w2 = np.zeros(3)
    elif kind == "parallel":
        # both angular velocities along u1 x u2, so perpendicular to both axes
        n = np.cross(u1, u2)
        n /= np.linalg.norm(n)
        w1, w2 = 2.5 * n, -1.5 * n
    elif kind == "none":
        w1, w2 = np.zeros(3), np.zeros(3)
    v1, v2 = rng.normal(size=3), rng.normal(size=3)
    r = (c1 - v1 * big_t) - (c2 - v2 * big_t)
    return (big_t, tup(r), tup(v1 - v2), tup(rodrigues(u1, w1, -big_t)), tup(w1),
            tup(rodrigues(u2, w2, -big_t)), tup(w2))


@pytest.mark.parametrize("kind", ["both", "one", "parallel", "none"])
def test_plane_window_holds_every_contact(kind):
    """The search's trigonometry-free filter: a rotating rod stays in its plane of
    rotation, the other within ``L/2 sin(angle of the angular velocities)`` of it. Every
    contact of pairs built backwards from a known contact lies inside the window, and the
    window is not trivially everything (it rejects some of them shifted in time)."""
    rng = np.random.default_rng(11)
    narrowed = 0
    for _ in range(2000):
        big_t, r, v, u1, w1, u2, w2 = _random_contact(rng, kind)
        lo, hi = nk.plane_window(r, v, u1, w1, u2, w2, 1.0, 1.0)
        assert lo <= big_t <= hi
        narrowed += math.isfinite(hi - lo)
    if kind != "none":
        assert narrowed == 2000


def test_search_from_a_gap_of_round_off_does_not_step_onto_the_root_and_past_it():
    """A three-body chatter (e = 0.01, needles 5, 7 and 10 of the smallest box, seed 3,
    recorded on branch h19s-memo): needle 5 has just collided with 10, 1e-8 after its
    collision with 7, and searches 7 afresh (its partner record is 10's now) at a gap of
    ``f = -2.9e-11``, closing at ``f' = 0.092``. The search's first step, the largest
    keeping the lower bound of ``f`` on the approach side, is at such a gap Newton's step
    to the last bits: it landed on the root with ``f = 0.0`` exactly, and taking the side
    from ``f'`` there the search went on from the far side, past the contact (the record
    showed the pair passed through each other). The state as the engine passed it; the
    contact is where the line ``f(0) + f'(0) t`` meets zero (``f''`` moves it by at most
    ``F2 t / 2 f'``, ~1e-7 of it), inside both rods."""
    r = (-0.21244739152513992, -0.2760968231087082, 0.5313877596033958)
    v = (-1.8948899378445372, -1.0064706373570451, 1.297006026871872)
    u1 = (0.6439356260253947, 0.42769896757372605, -0.6343662212568164)
    p1 = (0.7368548951672268, -0.5698312771751385, 0.36378177389892136)
    w1 = 2.297737873818795
    u2 = (-0.38889304746075454, 0.2712535704488061, -0.8804451704424654)
    p2 = (0.4913380837790019, 0.8694831545401445, 0.05085205403223622)
    w2 = 3.9366805442935706
    speed = 2.507152898039593
    f0, fp0 = nk._contact_function(0.0, r, v, u1, p1, w1, u2, p2, w2)
    assert f0 == pytest.approx(-2.947e-11, rel=1e-3) and fp0 == pytest.approx(0.0923, rel=1e-3)
    tau, status = nk.search_framed(r, v, speed, u1, p1, w1, u2, p2, w2, 1.0, 1.0, 0.0,
                                   0.004338711309037495, GRAZE, 0, 0.05, -math.inf)
    assert status == 0
    assert tau == pytest.approx(-f0 / fp0, rel=1e-6, abs=0.0)
    assert nk._valid_contact(tau, r, v, u1, p1, w1, u2, p2, w2, 1.0, 1.0)

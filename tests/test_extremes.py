"""Numerical stability at the extremes (issue 6): every extreme runs the engine.

In every case the run is recorded collision by collision (``eventlog.record``: every
number finite, positions in the box, each collision strictly later than the one before)
and checked independently of the engine (``eventlog.pass_throughs``: no pair passes
through another, every colliding pair bounces back), and its event count is bounded by
what its trajectories allow (``assert_bounded_events``). Collapsing runs must stop with
the collapse guard's ``RuntimeError`` instead of hanging.
"""

import math
import warnings

import numpy as np
import pytest

from ase_needles import EventDrivenDynamics, needle_gas, theory
from ase_needles import engine as eng
from ase_needles.dynamics import HORIZON_MEAN_FREE_TIMES, mean_free_time
from ase_needles.testing import eventlog as el
from ase_needles.testing.twobody import needle_pair

X, Y, Z = (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)


def dynamics(atoms, restitution=1.0, collision_time=0.0, **kw):
    return EventDrivenDynamics(atoms, 1.0, restitution=restitution,
                               collision_time=collision_time, progress=False, **kw)


def assert_bounded_events(engine, log, horizon):
    """The engine's event count against what the recorded trajectories allow: crossings
    at most the cell faces the free flights can reach, and besides them one event per
    collision, a few invalidated predictions per collision, one resumption per undecided
    search, and one new prediction per search horizon reached. ``horizon`` is the
    engine's search horizon at the start (``eng.search_horizon``), the shortest of the
    run (it grows as the gas cools): a needle reaches its horizon at most once per
    horizon of time, since each horizon event predicts afresh."""
    c = engine.counters()
    cell = engine.book.cell_size
    n = len(log.pos)
    assert c["crossings"] <= el.flight_bound(log, cell)
    assert c["invalidated"] <= 5 * c["collisions"] + n
    assert c["horizons"] <= n * log.t_end / horizon * (1 + 1e-9)
    assert c["events"] <= (c["crossings"] + c["collisions"] + c["invalidated"]
                           + c["search_failures"] + c["horizons"])


def checked_run(atoms, collisions, t_end=np.inf, restitution=1.0, **kw):
    """Record a run through the engine and check it; returns the log, the check and the
    dynamics object."""
    dyn = dynamics(atoms, restitution, **kw)
    horizon = eng.search_horizon(dyn.engine.book.settings)
    log = el.record(dyn.engine, collisions, t_end=t_end)
    result = el.pass_throughs(log)
    assert result["crossed"] == [], "a pair passed through another"
    assert result["unbounced"] == [], "a colliding pair did not bounce"
    assert result["bounces"] == len(log.times)
    assert_real_contacts(log)
    assert_bounded_events(dyn.engine, log, horizon)
    return log, result, dyn


def assert_real_contacts(log):
    """Every collision the engine processed was a contact: the lines meet (distance at
    round-off of the contact distance) inside both rods, in the minimum image."""
    gap, reach = el.contacts(log)
    assert np.all(gap <= 1e-9)
    assert np.all(reach <= 1 + 1e-9)


def energy(p):
    return 0.5 * (np.sum(p.mass[:, None] * p.vel**2)
                  + np.sum(p.inertia[:, None] * p.angular_velocity**2))


# ---------------------------------------------------------------------------------------
# the checker has teeth


def test_checker_flags_free_flight_through_a_gas():
    """The same gas with every collision left out passes through itself: the checker
    finds those crossings (as many as the engine has collisions, roughly)."""
    atoms = needle_gas(12, 12 / 27, rot_temperature=1.0, seed=1)
    log, result, _ = checked_run(atoms, 200, restitution=0.8)
    assert result["roots"] > 500 and result["intervals"] > 2000  # it looked
    ghost = el.pass_throughs(el.free_flight(log, log.t_end))
    assert len(ghost["crossed"]) >= 100


def test_checker_flags_a_collision_without_impulse():
    """A head-on contact (needle 2 along y falls onto needle 1 along x at t = 0.5) logged
    with the states before the collision (no impulse: the pair goes on through) fails
    the bounce test, and the real collision passes it."""
    atoms = needle_pair((0, 0, 0), (0.1, 0.2, 0.5), X, Y, v2=(0, 0, -1.0), w1=(0, 0, 0.3))
    log, result, _ = checked_run(atoms, 5, t_end=0.7)
    assert log.times == pytest.approx([0.5], rel=1e-12) and log.t_end == 0.7
    assert result["bounces"] == 1 and result["unbounced"] == []
    fake = el.free_flight(log, log.t_end)
    fake.times, fake.pairs = list(log.times), list(log.pairs)
    x0 = np.hstack([log.pos, log.vel, log.axis, log.omega])
    x = x0.copy()
    x[:, 0:3] += x[:, 3:6] * 0.5
    x[:, 6:9] = el.rotate(x[:, 6:9], x[:, 9:12], 0.5)
    fake.states = [x]
    bad = el.pass_throughs(fake)
    assert len(bad["unbounced"]) == 1


# ---------------------------------------------------------------------------------------
# nearly parallel and parallel needles


@pytest.mark.parametrize("angle", [1e-6, 1e-9, 1e-12, 1e-15])
def test_nearly_parallel_needles_collide(angle):
    """Needle 2, at the angle to needle 1 in the plane z = 0.5, falls onto it centre on
    centre: contact at t = 0.5 at s1 = s2 = 0 with normal z, so (e = 1, equal masses)
    the velocities are exchanged; needle 1 then meets needle 2's periodic image every
    box length (4), and the pair must collide every time.

    Both failed: below ~1e-8 rad ``1 - (u1.u2)^2`` rounds to 0 and the contact was taken
    for parallel lines (the needles passed through each other); and after a collision a
    pair without rotation was never searched again, in any image."""
    u2 = (math.cos(angle), math.sin(angle), 0.0)
    atoms = needle_pair((0, 0, 0), (0, 0, 0.5), X, u2, v2=(0, 0, -1.0))
    log, _, dyn = checked_run(atoms, 5, t_end=20.0)
    np.testing.assert_allclose(log.times, [0.5, 4.5, 8.5, 12.5, 16.5], rtol=1e-12)
    assert [tuple(p) for p in log.pairs] == [(0, 1)] * 5
    p = dyn.engine.particles
    # five exchanges: needle 1 moves, needle 2 rests, no spin
    np.testing.assert_allclose(p.vel, [[0, 0, -1.0], [0, 0, 0]], atol=1e-12)
    np.testing.assert_allclose(p.angular_velocity, 0.0, atol=1e-12)


@pytest.mark.parametrize("angle", [1e-6, 1e-9, 1e-12, 1e-15])
def test_nearly_parallel_needles_turning_through_parallel(angle):
    """The scene above with needle 1 turning about z at -4 angle per unit time: the rods
    become exactly parallel at t = 0.25 (0.25 apart: f = 0 there is no contact) and meet
    at t = 0.5 at the angle -angle, centre on centre (no torque: s1 = s2 = 0)."""
    u2 = (math.cos(angle), math.sin(angle), 0.0)
    atoms = needle_pair((0, 0, 0), (0, 0, 0.5), X, u2, v2=(0, 0, -1.0),
                        w1=(0, 0, -4 * angle))
    log, _, dyn = checked_run(atoms, 1, t_end=3.0)
    assert log.times == pytest.approx([0.5], rel=1e-12)
    np.testing.assert_allclose(dyn.engine.particles.vel, [[0, 0, -1.0], [0, 0, 0]],
                               atol=1e-12)


@pytest.mark.parametrize("angle", [1e-6, 1e-9, 1e-12, 1e-15])
def test_nearly_parallel_needles_in_general_orientation(angle):
    """Needle 2 at the angle to needle 1, falling onto it so that the lines meet at
    s1 = 0.3, s2 = 0.2 at t = 0.5, the scene turned to a general orientation. The axes
    are no longer exact in binary, so the angle is known only to ~1e-16 and at 1e-15 rad
    the meeting point only to ~0.1 L; but the gap along the normal closes at t = 0.5 to
    round-off, and with e = 1 momentum and energy hold to round-off. The plain cross
    product u1 x u2 (absolute error 1e-16) had turned the normal by ~0.1 rad at 1e-15:
    the contact came ~0.1 L early and the elastic collision lost 1e-5 of the energy."""
    rng = np.random.default_rng(int(-math.log10(angle)))
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    u2 = q @ np.array([math.cos(angle), math.sin(angle), 0.0])
    r2 = q @ np.array([0.3, 0.0, 0.5]) - 0.2 * u2
    atoms = needle_pair((0, 0, 0), tuple(r2), tuple(q @ X), tuple(u2),
                        v2=tuple(-q @ np.array(Z)))
    dyn = dynamics(atoms)
    p = dyn.engine.particles
    e0, m0 = energy(p), (p.mass[:, None] * p.vel).sum(0)
    horizon = eng.search_horizon(dyn.engine.book.settings)
    log = el.record(dyn.engine, 6, t_end=20.0)
    assert log.times[0] == pytest.approx(0.5, rel=1e-12)
    res = el.pass_throughs(log)
    assert res["crossed"] == [] and res["unbounced"] == []
    assert energy(p) == pytest.approx(e0, rel=1e-13)
    np.testing.assert_allclose((p.mass[:, None] * p.vel).sum(0), m0, atol=1e-14)
    assert_bounded_events(dyn.engine, log, horizon)


PARALLEL = {
    # coplanar, at rest relative to each other (once a division by zero in the search)
    "coplanar-at-rest": dict(r1=(0, 0, 0), r2=(0, 0.3, 0), u1=X, u2=X),
    "coplanar-sliding": dict(r1=(0, 0, 0), r2=(0, 0.3, 0), u1=X, u2=X, v2=(0, -1, 0)),
    "collinear-approach": dict(r1=(0, 0, 0), r2=(0.9, 0, 0), u1=X, u2=X, v2=(-1, 0, 0)),
    "coincident": dict(r1=(0, 0, 0), r2=(0, 0, 0), u1=X, u2=X, v2=(0, 0, 0.1)),
    # stacked in parallel planes, one turning in its plane: f = 0.2 sin(wt) vanishes
    # where the rods are parallel, 0.2 apart (once taken for contacts)
    "stacked-turning": dict(r1=(0, 0, 0), r2=(0, 0, 0.2), u1=X, u2=X, w1=(0, 0, 1.0)),
    # turning in the plane the two share: f vanishes identically (DynamO's case: its
    # search re-checked at t = 0 for ever)
    "coplanar-turning": dict(r1=(0, 0, 0), r2=(0, 0, 0.2), u1=X, u2=X, w1=(0, 1.0, 0)),
    "coplanar-turning-inplane": dict(r1=(0, 0, 0), r2=(0, 0.3, 0), u1=X, u2=X,
                                     w1=(0, 0, 1.0)),
    "coincident-turning": dict(r1=(0, 0, 0), r2=(0, 0, 0), u1=X, u2=X, w1=(0, 0, 1.0),
                               w2=(0, 1.0, 0)),
}


@pytest.mark.parametrize("name", list(PARALLEL))
def test_exactly_parallel_needles_inside_each_others_reach(name):
    """Exactly parallel needles within each other's bounding sphere: every search
    advances the time or decides. The run reaches t = 10 within a few hundred events and
    no collision is reported: parallel rods in parallel planes cannot touch, and where the
    motion keeps both rods in one plane (f = r12 . (u1 x u2) = 0 identically) the smooth
    needle model has no contact to offer (its normal u1 x u2 is normal to that plane:
    such in-plane contacts, a measure-zero set, are left out and not checked here)."""
    atoms = needle_pair(**PARALLEL[name])
    dyn = dynamics(atoms)
    status = dyn.engine.advance(time=10.0, max_events=1000)
    assert status == eng.Status.REACHED_TIME
    assert dyn.get_time() == 10.0
    c = dyn.engine.counters()
    assert c["collisions"] == 0
    assert c["events"] <= 100
    for a in dyn.engine.particles:
        assert np.all(np.isfinite(a))


def test_parallel_at_the_start_then_colliding():
    """Parallel at t = 0: needle 1 along x turning about z (w = 1) in the plane z = 0,
    needle 2 along x at y = 0.05 falling from z = 0.2 at speed 1. f = (0.2 - t) sin t
    vanishes at t = 0, where the rods are parallel and 0.2 apart (no contact), and at
    t = 0.2, where needle 2 reaches the plane and the lines meet at s1 = 0.05 / sin 0.2,
    s2 = s1 cos 0.2 (inside both rods): the first collision."""
    atoms = needle_pair((0, 0, 0), (0, 0.05, 0.2), X, X, v2=(0, 0, -1.0), w1=(0, 0, 1.0))
    log, _, _ = checked_run(atoms, 5, t_end=1.0)
    assert log.times[0] == pytest.approx(0.2, rel=1e-12)


# ---------------------------------------------------------------------------------------
# angular speed against translation


@pytest.mark.parametrize("search_horizon", [math.inf, HORIZON_MEAN_FREE_TIMES])
def test_spinning_needle_a_million_times_faster_than_it_moves(search_horizon):
    """Needle 1 spins at w = 1e6 about z (the centre at rest), needle 2 (along z) crosses
    its plane at y = 0.1 moving at v = 1 along -x: rotation is 1e6 times the rate |v|/L.
    The contact comes when needle 2 enters the disc swept by needle 1 (x = 0.49, after
    0.5 time units inside the bounding sphere, about 80,000 turns): the search must take
    the ~160,000 crossings of the lines away from the rods in its stride. It once gave up
    after 100,000 steps and took that for no contact, letting the needles pass through;
    an undecided search now resumes where it stopped (counted in ``search_failures``).
    With the default search horizon (2 mean free times, here about 5e-4: the spin makes
    the theory's collision rate high) the search goes on in stretches of the horizon
    instead, and must find the same contact. The checker samples 10 points per radian
    of the relative rotation."""
    atoms = needle_pair((0, 0, 0), (1.2, 0.1, 0.0), X, Z, v2=(-1.0, 0, 0),
                        w1=(0, 0, 1e6))
    dyn = dynamics(atoms, search_horizon=search_horizon)
    horizon = eng.search_horizon(dyn.engine.book.settings)
    log = el.record(dyn.engine, 1, t_end=0.75)
    res = el.pass_throughs(log)
    assert res["crossed"] == [] and res["unbounced"] == []
    assert res["roots"] > 100_000  # the checker saw the crossings of the lines
    # the first time the tip circle reaches needle 2's line, within a turn
    enter = 1.2 - math.sqrt(0.25 - 0.01)
    assert len(log.times) == 1
    assert enter <= log.times[0] <= enter + 2 * math.pi / 1e6
    if search_horizon == math.inf:
        assert horizon == math.inf
        assert dyn.engine.counters()["search_failures"] >= 1  # it did resume
    else:
        assert dyn.engine.counters()["horizons"] >= 100  # it went on in stretches
    assert_bounded_events(dyn.engine, log, horizon)


def first_contact(atoms, t_end):
    """The first time the pair of ``atoms`` would pass through each other in free flight,
    found by the checker alone (no engine): the reference contact time."""
    dyn = dynamics(atoms)
    log = el.record(dyn.engine, 0)
    crossed = el.pass_throughs(el.free_flight(log, t_end))["crossed"]
    return min(t for _, _, t in crossed) if crossed else None


def test_slowly_turning_needle_a_million_times_slower_than_it_moves():
    """The reverse: needle 2 falls at speed 1 onto needle 1, which turns at 1e-6 (its
    tips at 5e-7): the contact is at the free-flight crossing found by the checker,
    within 1e-12, a hair away from the non-rotating 1.4."""
    scene = dict(r1=(0, 0, 0), r2=(0.1, -0.2, 0.7), u1=X, u2=Y, v2=(0.03, 0.01, -0.5),
                 w1=(0, 1e-6, 0))
    want = first_contact(needle_pair(**scene), 3.0)
    assert want == pytest.approx(1.4, rel=1e-6) and want != 1.4
    log, _, _ = checked_run(needle_pair(**scene), 5, t_end=3.0)
    assert log.times[0] == pytest.approx(want, rel=1e-12)


# ---------------------------------------------------------------------------------------
# tips and grazing contacts

TIP_OFF = 1e-12


@pytest.mark.parametrize("a,b,hit", [
    (0.5 * (1 - TIP_OFF), 0.0, True), (-0.5 * (1 - TIP_OFF), 0.0, True),
    (0.5 * (1 + TIP_OFF), 0.0, False), (0.0, 0.5 * (1 - TIP_OFF), True),
    (0.0, -0.5 * (1 + TIP_OFF), False),
    # tip on tip
    (0.5 * (1 - TIP_OFF), 0.5 * (1 - TIP_OFF), True),
    (-0.5 * (1 - TIP_OFF), 0.5 * (1 - TIP_OFF), True),
    (0.5, -0.5, True),  # exactly at both tips (exact in binary): the ends belong to the rods
    (0.5 * (1 + TIP_OFF), 0.5 * (1 - TIP_OFF), False),
    (0.5 * (1 - TIP_OFF), -0.5 * (1 + TIP_OFF), False),
])
def test_tip_contacts(a, b, hit):
    """Needle 2 (along y) falls onto needle 1 (along x); their lines meet at s1 = a on
    needle 1 and s2 = -b on needle 2 at t = 0.4: within 1e-12 of a tip it is a contact
    (e = 0.7, then they part), 1e-12 beyond one it is not, and either way nothing passes
    through the rods."""
    scene = dict(r1=(0, 0, 0), r2=(a, b, 0.4), u1=X, u2=Y, v2=(0, 0, -1.0))
    log, _, dyn = checked_run(needle_pair(**scene), 5, t_end=2.0, restitution=0.7)
    if hit:
        assert log.times[0] == pytest.approx(0.4, rel=1e-12)
        assert len(log.times) == 1
        # V'.n = -e V.n at the contact: needle 2's tip point rises at 0.7 relative
        p = dyn.engine.particles
        vc = (p.vel[1] - p.vel[0] + (-b) * np.cross(p.angular_velocity[1], Y)
              - a * np.cross(p.angular_velocity[0], X))
        assert vc[2] == pytest.approx(0.7, rel=1e-12)
    else:
        assert log.times == []


@pytest.mark.parametrize("b,hit", [(0.5 * (1 - TIP_OFF), True), (0.5 * (1 + TIP_OFF), False),
                                   (0.5, True)])
def test_rotating_tip_contacts(b, hit):
    """Needle 1 turning about z at w = 3 sweeps its tip into needle 2 (along z through
    (0, b, 0)): contact at w t = pi/2 with s1 = b."""
    scene = dict(r1=(0, 0, 0), r2=(0, b, 0), u1=X, u2=Z, w1=(0, 0, 3.0))
    log, _, _ = checked_run(needle_pair(**scene), 5, t_end=2.0)
    if hit:
        assert log.times[0] == pytest.approx(0.5 * math.pi / 3.0, rel=1e-12)
    else:
        assert log.times == []


def grazing_scene(depth):
    """Needle 1 along x turning about z at w = 1; needle 2 along z through (x2(t), b, 0),
    x2 = x0 + vx t. Then f = b cos t - x2 sin t, and with vx = -b / sin^2(theta) and
    x0 = b cot(theta) - vx theta, f and f' vanish together at t = theta: needle 1's line
    just touches needle 2 at s1 = b / sin(theta) = 0.23, s2 = 0 (f > 0 around it). Moving
    needle 2 by depth / sin(theta) along x dips f to about -depth there: two contacts
    about 2 sqrt(depth / f''(theta)/2) apart, a grazing one; depth < 0 misses."""
    b, theta = 0.2, math.pi / 3
    vx = -b / math.sin(theta) ** 2
    x0 = b / math.tan(theta) - vx * theta + depth / math.sin(theta)
    return dict(r1=(0, 0, 0), r2=(x0, b, 0), u1=X, u2=Z, w1=(0, 0, 1.0), v2=(vx, 0, 0))


def _grazing_f(t, scene):
    """f = b cos t - x2(t) sin t of ``grazing_scene`` (w = 1), written out."""
    x0, b, _ = scene["r2"]
    return b * math.cos(t) - (x0 + scene["v2"][0] * t) * math.sin(t)


def _first_root_near(scene, t_star, half_width):
    """First root of f in [t_star - half_width, t_star + half_width], by golden section
    for the minimum and bisection below it (NumPy-free scalar arithmetic); None if f
    stays positive."""
    lo, hi = t_star - half_width, t_star + half_width
    ratio = 0.5 * (math.sqrt(5.0) - 1.0)
    a, b = lo, hi
    for _ in range(200):
        x1, x2 = b - ratio * (b - a), a + ratio * (b - a)
        if _grazing_f(x1, scene) < _grazing_f(x2, scene):
            b = x2
        else:
            a = x1
    t_min = 0.5 * (a + b)
    if _grazing_f(t_min, scene) >= 0:
        return None
    a, b = lo, t_min
    assert _grazing_f(a, scene) > 0
    for _ in range(200):
        mid = 0.5 * (a + b)
        if _grazing_f(mid, scene) > 0:
            a = mid
        else:
            b = mid
    return a


@pytest.mark.parametrize("depth", [1e-2, 1e-5, 1e-8, 1e-11, 1e-14, -1e-12, -1e-6])
def test_grazing_contact_near_a_double_root(depth):
    """A grazing contact (two roots of f about 2 sqrt(depth / f'') apart; depth 1e-2 down
    to 1e-14 of L) is found at its first root, computed here from f written out; a near
    miss (negative depth) is no contact there, and the first collision is the next real
    crossing, which the checker finds in free flight. The search's smallest step (graze
    = 1e-9) only lets contacts shallower than ~1e-18 L pass. The checker itself resolves
    dips of 1e-12 L (its noise floor) and deeper."""
    scene = grazing_scene(depth)
    t_star = math.pi / 3
    want = _first_root_near(scene, t_star, 0.3)
    log, _, _ = checked_run(needle_pair(**scene), 5, t_end=3.0)
    ghost = first_contact(needle_pair(**scene), 3.0)
    if depth > 0:
        assert want is not None and abs(want - t_star) < 10 * math.sqrt(depth)
        assert log.times[0] == pytest.approx(want, rel=1e-9)
        if depth >= 1e-11:
            assert ghost == pytest.approx(want, rel=1e-9)
    else:
        assert want is None
        assert log.times[0] > t_star + 0.5
        assert log.times[0] == pytest.approx(ghost, rel=1e-9)


@pytest.mark.parametrize("slope", [1e-3, 1e-6, 1e-9, 1e-12, 1e-15])
def test_tangent_approach(slope):
    """Needle 2 (along y) slides along needle 1 (along x) at speed 1, sinking at slope
    1e-3 to 1e-15 of it: contact when the gap 0.4 slope closes, at t = 0.4, s1 = -0.1;
    the impulse is tiny but the normal velocity still reverses (e = 1)."""
    scene = dict(r1=(0, 0, 0), r2=(0.3, 0, 0.4 * slope), u1=X, u2=Y, v2=(-1.0, 0, -slope))
    atoms = needle_pair(**scene)
    # the gap as stored (coordinates near 2 hold it to 4e-16: at slope 1e-15 it is an ulp,
    # and the contact comes when that closes)
    gap = atoms.positions[1, 2] - atoms.positions[0, 2]
    assert gap == pytest.approx(0.4 * slope, rel=0.2)
    log, _, dyn = checked_run(atoms, 5, t_end=1.0)
    # every lazy move of needle 2 (at its cell crossings) rounds z to an ulp, 4.4e-16, so
    # the gap, and the time, are known to about that over the slope; at 1e-15 that is
    # the whole gap and only the collision and its bounce are checked
    assert len(log.times) == 1
    if slope >= 1e-12:
        ulp = np.spacing(4.0)
        assert log.times[0] == pytest.approx(gap / slope, rel=1e-12, abs=8 * ulp / slope)
    p = dyn.engine.particles
    s1 = 0.3 - log.times[0]
    vc = p.vel[1] - p.vel[0] - s1 * np.cross(p.angular_velocity[0], X)
    assert vc[2] == pytest.approx(slope, rel=1e-9)


# ---------------------------------------------------------------------------------------
# restitution


def _collapse_budget(monkeypatch):
    """Check for collapse every 20,000 events instead of 500,000 (the guard is then hit
    within a second instead of about a minute; nothing else changes)."""
    import ase_needles.dynamics

    monkeypatch.setattr(ase_needles.dynamics, "EVENT_BUDGET", 20_000)


@pytest.mark.parametrize("collision_time", [0.0, "adaptive", None])
def test_totally_inelastic_needles_collapse_with_a_clear_error(monkeypatch, collision_time,
                                                               smallest_box_needles):
    """e = 0: after a collision the contact points have no normal relative velocity, and
    in about half of all contacts the rotation presses the rods on into each other
    (measured: 1001 of 2000 random contacts); such a contact persists, which hard-core
    dynamics cannot represent. The engine collides the pair again at once (the clock
    stalls) and the run stops with the collapse guard's RuntimeError, with the TC model
    or without it (an elastic collision cannot part a pair without normal velocity); the
    default (TC off, switched on at a collapse) warns first. Before the engine knew which
    side a pair came from, such pairs passed through each other: the record up to the
    stall is checked for that."""
    _collapse_budget(monkeypatch)
    atoms = smallest_box_needles()
    log = el.record(dynamics(smallest_box_needles(), 0.0, collision_time).engine,
                    2000, stop_on_stall=True)
    assert log.stalled
    res = el.pass_throughs(log)
    assert res["crossed"] == [] and res["unbounced"] == []

    dyn = dynamics(atoms, 0.0, collision_time)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with pytest.raises(RuntimeError, match="inelastic collapse"):
            dyn.run(100)
    switched = [w for w in caught if issubclass(w.category, RuntimeWarning)
                and "TC model on" in str(w.message)]
    assert len(switched) == (1 if collision_time is None else 0)
    assert atoms.info["time"] == dyn.get_time() < 100.0
    for x in (atoms.positions, atoms.get_velocities(), atoms.arrays["angular_velocity"]):
        assert np.all(np.isfinite(x))
    assert dyn.statistics()["events"] <= 3 * 20_000  # stopped at the first checks


@pytest.mark.parametrize("collision_time,duration", [(0.0, 20.0), ("adaptive", 0.3)])
def test_nearly_totally_inelastic_needles(monkeypatch, collision_time, duration,
                                          smallest_box_needles):
    """e = 0.01. Without the TC model, a pair that rotation presses together chatters,
    the gaps shrinking a hundredfold per bounce, until its normal velocity is round-off
    and it is a persisting contact as at e = 0: depending on the (chaotic) trajectory a
    run collapses (stopped by the guard) or cools on (measured: this gas cools to
    E/E0 = 0.002 by t = 20). With the TC model such pairs rattle elastically instead at
    intervals of t_c, which keeps the clock going at the price of most collisions
    (measured here: over 99% of them elastic, ~1.6e5 collisions per unit time; run for
    0.3 only). Either way: no hang, no NaN, no pass-through (checked on the record up to
    its stall at the end of a chatter without the TC model, on 3000 recorded collisions
    with it), and a collision rate the guard allows."""
    _collapse_budget(monkeypatch)
    dyn = dynamics(smallest_box_needles(), 0.01, collision_time)
    log = el.record(dyn.engine, 3000, stop_on_stall=True)
    res = el.pass_throughs(log)
    assert res["crossed"] == [] and res["unbounced"] == []
    assert res["bounces"] == len(log.times)  # every recorded collision checked
    if collision_time == 0.0:
        # What the check is for is the chatter: pass-throughs of this scene have come in
        # its last bounces, at gaps of round-off. Without the TC model a pressed pair's
        # intervals shrink ~e = 1/100 per bounce, a series that converges, so the record
        # ends there in a stall, after however many collisions the trajectory took to
        # press a pair (measured, seeds 1-30: all stalled, after 8 to 541 collisions, so
        # a count of collisions guarantees nothing). That the check saw the chatter down
        # to round-off: the last interval is below 1e-5 of the mean interval (between
        # independent collisions a chance of ~1e-5, and at least three bounces of a
        # chatter; measured at most 6.4e-7), at the end of an unbroken run of at least
        # four collisions involving a needle of the last pair (measured 5 to 21).
        assert log.stalled
        times = np.diff(np.concatenate([[0.0], log.times]))
        assert times[-1] < 1e-5 * log.t_end / len(log.times)
        last = set(log.pairs[-1])
        run = next((k for k, pair in enumerate(reversed(log.pairs)) if not last & set(pair)),
                   len(log.pairs))
        assert run >= 4
    else:
        # a pair colliding again within t_c bounces elastically, keeping its normal
        # velocity: the clock cannot stall (measured, seeds 1-30: 3000 of 3000 recorded)
        assert not log.stalled and len(log.times) == 3000

    atoms = smallest_box_needles()
    dyn = EventDrivenDynamics(atoms, 0.1, restitution=0.01, collision_time=collision_time,
                              progress=False)
    try:
        dyn.run_until(duration)
        assert dyn.get_time() == pytest.approx(duration)
        completed = True
    except RuntimeError as err:
        assert "inelastic collapse" in str(err)
        completed = False
    assert np.all(np.isfinite(atoms.get_velocities()))
    stats = dyn.statistics()
    if completed:
        rate = 2 * stats["collisions"] / len(atoms) / (dyn.get_time() / dyn._mean_free_time)
        assert rate <= 1e4
    if collision_time == "adaptive":
        assert stats["tc_elastic"] > 0.5 * stats["collisions"]


def test_three_body_chatter_at_one_instant_is_checked(monkeypatch):
    """The same e = 0.01 chatter, seed 48 of the scene (found among seeds 31-230): its
    record stalls with needle 46 colliding with 48 and then with 50 at the same instant.
    The second collision's approach must be checked like any other: before the checker
    carried the collision's mark back over the empty stretch between the two, it counted
    85 bounces of 86 collisions. The case depends on the trajectory's last bits: where
    the engine's round-off changes, the first assertion fails, and a seed with the case
    has to be found again (``np.diff(log.times) == 0``)."""
    _collapse_budget(monkeypatch)
    dyn = dynamics(needle_gas(60, 60 / 27, seed=48), 0.01, 0.0)
    log = el.record(dyn.engine, 3000, stop_on_stall=True)
    times = np.asarray(log.times)
    assert np.any(np.diff(times) == 0.0)  # the case itself: else the test checks nothing
    res = el.pass_throughs(log)
    assert res["crossed"] == [] and res["unbounced"] == []
    assert res["bounces"] == len(log.times)


@pytest.mark.slow
def test_elastic_needles_conserve_energy_over_a_million_collisions():
    """e = 1, 10**6 collisions of 1000 needles (n L^3 = 0.4; about 90 s): the kinetic
    energy, translational plus rotational, drifts by less than 1e-9 of itself (measured
    ~1e-13; each collision conserves it to round-off, so the drift is a random walk of
    ~1e-16 steps), momentum stays zero to round-off; the record of the last 300
    collisions is checked for pass-throughs."""
    atoms = needle_gas(1000, 0.4, seed=1)
    dyn = dynamics(atoms)
    p = dyn.engine.particles
    e0 = energy(p)
    drift = 0.0
    for k in range(1, 11):
        dyn.run_until(collisions=k * 100_000)
        drift = max(drift, abs(energy(p) - e0) / e0)
        for a in p:
            assert np.all(np.isfinite(a))
    print(f"\nrelative energy drift over {dyn.collisions} collisions: {drift:.3g}")
    assert dyn.collisions == 10**6
    assert drift <= 1e-9
    momentum = (p.mass[:, None] * p.vel).sum(0)
    assert np.abs(momentum).max() <= 1e-10 * np.abs(p.mass[:, None] * p.vel).sum()
    log = el.record(dyn.engine, 300)
    res = el.pass_throughs(log)
    assert res["crossed"] == [] and res["unbounced"] == [] and res["bounces"] == 300


# ---------------------------------------------------------------------------------------
# mass distribution and rotation of a gas

GASES = {"k=2 (dumbbell)": dict(k=2.0), "k=1000": dict(k=1000.0),
         "no rotation at start": dict(rot_temperature=0.0),
         # |w| L / |v| = sqrt(2 T_rot / I) / sqrt(3 T_tr / m) ~ 3e6 and ~3e-7
         "rotation 1e6 times translation": dict(temperature=1e-12, rot_temperature=1.0),
         "translation 1e6 times rotation": dict(rot_temperature=1e-12)}


@pytest.mark.parametrize("restitution", [1.0, 0.8])
@pytest.mark.parametrize("name", list(GASES))
def test_gas_extremes(name, restitution):
    """16 needles at n L^3 = 0.6 for 1500 collisions, every one checked: the mass
    distribution at the dumbbell limit k = 2 and at k = 1000 (inertia 1/500 of a uniform
    rod's: angular speeds ~60 |v|/L), no rotation at all at the start, and rotation
    dominating translation a millionfold, and the reverse (the first collisions share
    the energy out). With e = 1 the energy and momentum are conserved to round-off."""
    atoms = needle_gas(16, 16 / 27, seed=4, **GASES[name])
    dyn = dynamics(atoms, restitution)
    p = dyn.engine.particles
    e0, m0 = energy(p), (p.mass[:, None] * p.vel).sum(0)
    log, res, dyn = checked_run(atoms, 1500, restitution=restitution)
    assert len(log.times) == 1500
    assert res["roots"] > 1000
    p = dyn.engine.particles
    if restitution == 1.0:
        assert energy(p) == pytest.approx(e0, rel=1e-12)
        scale = np.abs(p.mass[:, None] * p.vel).sum()
        np.testing.assert_allclose((p.mass[:, None] * p.vel).sum(0), m0, atol=1e-13 * scale)
    else:
        assert energy(p) < e0


# ---------------------------------------------------------------------------------------
# deep cooling
#
# How precision is kept: the engine's times are offsets from a clock reset at every
# sample (and at every collision a run stops at), so the time variable never carries the
# absolute time; positions are wrapped into the box at every cell crossing. Nothing else
# has a scale: doubles are floating point, so velocities of 1e-8 (E/E0 = 1e-16) are held
# to the same 16 digits as velocities of 1, and in the algebraic (Haff) stage the mean
# free time grows like t itself, so a time offset within a sampling interval is resolved
# to ~1e-15 of it however late. No rescaling is needed; the test shows that the dynamics
# at E/E0 = 1e-16, 1e9 mean free times in, is that of the same state with the velocities
# scaled back up by 2^26 (a power of two, so the scaling itself is exact): the same
# collisions, the times scaled by 2^-26 to 1e-14, the positions identical bit for bit.


def _deep_cooling_run(seed):
    """64 needles at n L^3 = 0.5, e = 0.5 cooled to E/E0 = 1e-16 (``run_log``), each
    sample checked and the cooling checked against Haff's law; ``(atoms, dynamics, tau0,
    E t^2 over the theory's)``."""
    atoms = needle_gas(64, 0.5, seed=seed)
    tau0 = mean_free_time(atoms)
    dyn = EventDrivenDynamics(atoms, tau0, restitution=0.5, progress=False)
    box = np.diag(atoms.cell)
    rows = []

    def sample():
        x = atoms.positions
        assert np.all(np.isfinite(x)) and np.all(np.isfinite(atoms.get_velocities()))
        assert np.all((x >= 0) & (x <= box))
        rows.append((dyn.get_time() / tau0, dyn._energy_of_engine() / dyn.initial_energy))

    dyn.attach(sample)
    dyn.run_log(energy_ratio=1e-16, samples_per_decade=4)
    t, e = np.array(rows).T
    assert np.all(np.diff(t) > 0)
    assert e[-1] < 1e-16 and t[-1] > 1e8
    late = t > t[-1] / 1e4
    assert late.sum() >= 16
    slope = np.polyfit(np.log(t[late]), np.log(e[late]), 1)[0]
    assert slope == pytest.approx(-2.0, abs=0.1)
    stats = dyn.statistics()
    assert stats["search_failures"] == 0 and stats["events"] < 10 * stats["collisions"]
    th_tr, th_rot = theory.cooling_curve(t[late] * tau0, restitution=0.5, density=0.5)
    th_et2 = (1.5 * th_tr + th_rot) / 2.5 * t[late] ** 2
    et2 = np.exp(np.mean(np.log(e[late] * t[late] ** 2)))
    return atoms, dyn, tau0, et2 / np.exp(np.mean(np.log(th_et2)))


def test_deep_cooling_to_1e_minus_16():
    """64 needles at n L^3 = 0.5, e = 0.5, sampled at log-spaced times until the energy
    is 1e-16 of its start: that takes ~17,000 collisions and 1.8e9 initial mean free times.
    Every sample is finite, in the box and later than the one before; over the last four
    decades of time E ~ t^-2 (Haff's law for needles: fitted exponent within 0.1 of -2,
    E t^2 within 25% of the theory's, on the mean of four such runs). Then the rescaling
    test above, with the 2000 collisions on either side recorded and checked for
    pass-throughs."""
    atoms, _, tau0, ratio = _deep_cooling_run(2)
    ratios = [ratio] + [_deep_cooling_run(seed)[3] for seed in (3, 4, 5)]
    # the amplitude is the theory's: E t^2 (geometric mean over the stage) against
    # cooling_curve's, 182 for seed 2. Measured over seeds 1-20: 1.04-1.20 of it on
    # d68b572 (mean 1.114, standard deviation 0.048), 1.02-1.26 after the just-collided
    # pair was taken in one frame by both partners (1.108, 0.058; other trajectories
    # from the last bits on): +11% (the anisotropy that puts the Fig. 2 scene 4% high is
    # stronger at e = 0.5), and one run scatters by 5-6%, which puts a single run's
    # bound 2.5 scatters away (seed 2 alone failed it at 1.258); the mean of four runs
    # halves the scatter
    assert np.exp(np.mean(np.log(ratios))) == pytest.approx(1.0, rel=0.25)

    scale = 2.0**26
    fast = atoms.copy()
    fast.set_momenta(atoms.get_momenta() * scale)
    fast.arrays["angular_velocity"] = atoms.arrays["angular_velocity"] * scale
    fast.info.update(time=0.0, collisions=0)
    slow, quick = dynamics(atoms, 0.5), dynamics(fast, 0.5)
    assert slow.engine.time > 1e8 * tau0
    log_slow = el.record(slow.engine, 2000)
    log_quick = el.record(quick.engine, 2000)
    assert log_slow.pairs == log_quick.pairs
    t_slow = np.array(log_slow.times) - log_slow.t0
    np.testing.assert_allclose(t_slow, scale * np.array(log_quick.times), rtol=1e-14)
    assert np.array_equal(slow.engine.particles.pos, quick.engine.particles.pos)
    for log in (log_slow, log_quick):
        res = el.pass_throughs(log)
        assert res["crossed"] == [] and res["unbounced"] == [] and res["bounces"] == 2000
        assert_real_contacts(log)


# ---------------------------------------------------------------------------------------
# density and box size


def test_entangled_needles_at_n_L3_50():
    """n L^3 = 50, the smallest box the engine takes (1350 needles in 3 L): 1000
    collisions recorded and every pair within reach checked (about 240,000 pairs)."""
    atoms = needle_gas(1350, 50.0, seed=1)
    assert np.allclose(np.diag(atoms.cell), 3.0)
    log, res, _ = checked_run(atoms, 1000, restitution=0.9)
    assert res["intervals"] > 500_000 and res["roots"] > 1000


def test_search_horizon_changes_nothing_but_the_work():
    """The paper's dense density (n L^3 = 11.6, e = 0.9; 400 needles in 3.26 L) with the
    search horizon off, at its default (2 mean free times) and forced down to 0.05 mean
    free times, where needles reach their horizon dozens of times between collisions
    and predict again: 1200 collisions (6 per needle) recorded and checked each time,
    and the same collisions in the same order at the same times (to 1e-9; measured
    1e-12: the runs differ by the round-off of where each search stops, which the
    chaotic dynamics amplifies collision by collision)."""
    atoms = needle_gas(400, 11.6, k=6.0, temperature=1.0, seed=5)
    runs = {}
    for h in (math.inf, HORIZON_MEAN_FREE_TIMES, 0.05):
        log, _, dyn = checked_run(atoms.copy(), 1200, restitution=0.9, search_horizon=h)
        runs[h] = (log, dyn.engine.counters())
    ref = runs[math.inf][0]
    assert runs[math.inf][1]["horizons"] == 0
    assert runs[HORIZON_MEAN_FREE_TIMES][1]["horizons"] > 0
    assert runs[0.05][1]["horizons"] > 5 * runs[0.05][1]["collisions"]
    for h in (HORIZON_MEAN_FREE_TIMES, 0.05):
        log = runs[h][0]
        assert log.pairs == ref.pairs
        np.testing.assert_allclose(log.times, ref.times, rtol=1e-9)


@pytest.mark.parametrize("restitution", [1.0, 0.8])
def test_two_needles(restitution):
    """N = 2 in a 3 L box, meeting again and again through the periodic images: 500
    collisions checked; at e = 1 energy and momentum conserved."""
    atoms = needle_gas(2, 2 / 27, seed=7)
    p0 = atoms.get_momenta().sum(0)
    log, _, dyn = checked_run(atoms, 500, restitution=restitution)
    assert len(log.times) == 500
    p = dyn.engine.particles
    np.testing.assert_allclose((p.mass[:, None] * p.vel).sum(0), p0, atol=1e-13)


def test_one_needle_never_meets_itself():
    """A single needle, moving and spinning fast, in a box of exactly 3 L: its periodic
    images are at least 3 L away and it never collides, for 10**4 box crossings."""
    atoms = needle_gas(1, 1 / 27, seed=3, rot_temperature=100.0)
    dyn = dynamics(atoms)
    speed = np.abs(dyn.engine.particles.vel).sum()
    status = dyn.engine.advance(time=3e4 / speed, max_events=10**6)
    assert status == eng.Status.REACHED_TIME
    c = dyn.engine.counters()
    assert c["collisions"] == 0 and 1000 < c["crossings"] <= 10**5


@pytest.mark.parametrize("box", [(3.0 * (1 + 1e-12),) * 3, (3.0 * (1 + 1e-12), 3.5, 4.25)])
def test_box_barely_three_lengths(box):
    """A cell barely larger than 3 L (the engine's three linked cells then cover the whole
    box, each needle meeting every other once per search): 20 needles, 1000 collisions
    checked; each is between two distinct needles, in the minimum image, at a real
    contact. A box a hair smaller is refused (test_validation)."""
    atoms = needle_gas(20, 20 / 27, seed=5)
    atoms.set_cell(box, scale_atoms=True)
    log, _, dyn = checked_run(atoms, 1000)
    assert list(dyn.engine.book.ncell) == [int(b // 1.0) for b in box]
    assert all(i != j for i, j in log.pairs)


# ---------------------------------------------------------------------------------------
# nothing lost: interrupted and killed runs, truncated trajectories, resuming

STATE_ARRAYS = ("axis", "angular_velocity", "length", "inertia")


def assert_same_state(a, b):
    np.testing.assert_array_equal(a.positions, b.positions)
    np.testing.assert_array_equal(a.get_momenta(), b.get_momenta())
    for name in STATE_ARRAYS:
        np.testing.assert_array_equal(a.arrays[name], b.arrays[name])
    assert a.info["time"] == b.info["time"]
    assert a.info["collisions"] == b.info["collisions"]


def test_truncated_trajectory_keeps_every_complete_frame(tmp_path):
    """A trajectory cut anywhere (inside a number, at a line end, inside the header of
    the next frame, just before the final newline): every complete frame reads back
    whole with ase.io.read (by index) and with read_trajectory, last_frame gives the
    last complete one, and appending (a resumed run) first cuts off the broken frame,
    after which ase.io.read reads the whole file again."""
    from ase.io import read

    from ase_needles import io

    path = tmp_path / "run.extxyz"
    atoms = needle_gas(40, 0.5, seed=3)
    dyn = dynamics(atoms, 0.8, trajectory=path)
    frames = []
    dyn.attach(lambda: frames.append(atoms.copy()))
    dyn.run(3)
    dyn.close()
    data = path.read_bytes()
    starts = [0]
    for _ in range(4):
        starts.append(starts[-1] + sum(len(x) for x in
                                       data[starts[-1]:].splitlines(True)[:42]))
    assert starts[-1] == len(data)
    last = starts[3]
    cuts = {"final newline": len(data) - 1, "inside a number": len(data) - 7,
            "at a line end": last + len(b"".join(data[last:].splitlines(True)[:20])),
            "after the header": last + len(data[last:].splitlines(True)[0]),
            "inside the header": last + 1, "at a frame end": last}
    for what, cut in cuts.items():
        broken = tmp_path / "cut.extxyz"
        broken.write_bytes(data[:cut])
        assert io.complete_frames(broken) == (3, last), what
        back = io.read_trajectory(broken)
        assert len(back) == 3, what
        for k in range(3):
            assert_same_state(back[k], frames[k])
            assert_same_state(read(broken, index=k), frames[k])
        assert_same_state(io.last_frame(broken), frames[2])
        with io.ExtxyzWriter(broken, append=True) as w:
            w.write(frames[3])
        whole = read(broken, index=":")
        assert len(whole) == 4, what
        assert_same_state(whole[3], frames[3])


_KILLED_RUN = """
import sys
from ase_needles import EventDrivenDynamics, needle_gas
atoms = needle_gas(400, 0.5, seed=11)
dyn = EventDrivenDynamics(atoms, 0.02, restitution=0.9, trajectory=sys.argv[1],
                          progress=False)
dyn.run(10**6)
"""


def test_killed_run_leaves_whole_frames_and_resumes(tmp_path):
    """A process writing a trajectory is killed (SIGKILL) three times, after 5, 12 and 20
    frames plus a few milliseconds (between or during writes): every complete frame
    reads back whole with ase.io.read and read_trajectory, each a state of the run (times
    k dt); a truncated last frame, if the kill came during a write, is left out. The run
    then resumes from last_frame, appending, for 50 more samples (about one collision per
    needle), and matches the uninterrupted run to round-off: not bitwise, since the
    resumed engine predicts every event afresh from the frame where the uninterrupted one
    kept its predictions, and the two differ in the last bits of the collision times;
    the dynamics amplifies that (measured: positions agree to ~1e-13 of the box)."""
    import os
    import signal
    import subprocess
    import sys
    import time
    from pathlib import Path

    from ase.io import read

    from ase_needles import io

    root = Path(__file__).resolve().parents[1]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(root)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]))
    dt = 0.02
    for run, (frames_before, delay) in enumerate([(5, 0.0), (12, 0.003), (20, 0.007)]):
        path = tmp_path / f"killed{run}.extxyz"
        proc = subprocess.Popen([sys.executable, "-c", _KILLED_RUN, str(path)], env=env)
        try:
            deadline = time.monotonic() + 120
            while (not path.exists() or io.complete_frames(path)[0] < frames_before):
                assert proc.poll() is None, "the run ended by itself"
                assert time.monotonic() < deadline, "no frames written"
                time.sleep(0.001)
            time.sleep(delay)
        finally:
            proc.send_signal(signal.SIGKILL)
            proc.wait()
        count, end = io.complete_frames(path)
        assert count >= frames_before
        print(f"\nkilled after {count} frames, {path.stat().st_size - end} bytes of a "
              "truncated frame after them")
        back = io.read_trajectory(path)
        assert len(back) == count
        for k, frame in enumerate(back):
            assert frame.info["time"] == pytest.approx(k * dt, abs=1e-12)
            assert_same_state(read(path, index=k), frame)
            for x in (frame.positions, frame.get_momenta(), frame.arrays["axis"]):
                assert np.all(np.isfinite(x))
        assert_same_state(io.last_frame(path), back[-1])

    # resume the last of them and compare with the run never interrupted
    resumed_from = io.last_frame(path)
    k0 = count - 1
    more = 50
    dyn = EventDrivenDynamics(resumed_from, dt, restitution=0.9, trajectory=path,
                              append_trajectory=True, progress=False)
    dyn.run(more)
    dyn.close()
    whole = read(path, index=":")  # the broken tail, if any, is gone
    assert len(whole) == k0 + 1 + more
    assert whole[-1].info["time"] == pytest.approx((k0 + more) * dt, abs=1e-12)
    reference = needle_gas(400, 0.5, seed=11)
    ref = EventDrivenDynamics(reference, dt, restitution=0.9, progress=False)
    ref.run(k0 + more)
    got = whole[-1]
    box = np.diag(reference.cell)
    d = got.positions - reference.positions
    d -= box * np.round(d / box)
    dv = np.abs(got.get_velocities() - reference.get_velocities()).max()
    print(f"\nresumed after {k0} samples, {more} more: max position difference "
          f"{np.abs(d).max():.3g}, velocity {dv:.3g}, collisions {got.info['collisions']} "
          f"vs {ref.collisions}")
    assert got.info["collisions"] == ref.collisions
    assert np.abs(d).max() <= 1e-9 * box.max()
    assert dv <= 1e-9 * np.abs(reference.get_velocities()).max()


def test_keyboard_interrupt_leaves_whole_frames(tmp_path, monkeypatch):
    """Ctrl-C in the middle of a sample: the frames written so far read back whole, atoms
    hold the state reached (not a frame), and the run goes on from there."""
    from ase.io import read

    import ase_needles.dynamics

    monkeypatch.setattr(ase_needles.dynamics, "EVENT_BUDGET", 50)
    path = tmp_path / "run.extxyz"
    atoms = needle_gas(200, 0.5, seed=2)
    dyn = EventDrivenDynamics(atoms, 0.5, restitution=0.9, trajectory=path, progress=False)
    real = dyn.engine.advance
    calls = {"n": 0}

    def interrupted(*args, **kw):
        status = real(*args, **kw)
        calls["n"] += 1
        if calls["n"] == 7:
            raise KeyboardInterrupt  # arrives as the engine hands back to Python
        return status

    monkeypatch.setattr(dyn.engine, "advance", interrupted)
    with pytest.raises(KeyboardInterrupt):
        dyn.run(100)
    frames = read(path, index=":")
    assert 1 <= len(frames) and frames[-1].info["time"] < dyn.get_time()
    assert [f.info["time"] for f in frames] == pytest.approx(
        [0.5 * k for k in range(len(frames))])
    t = dyn.get_time()
    dyn.run(1)
    assert dyn.get_time() == pytest.approx(t + 0.5)
    dyn.close()
    assert len(read(path, index=":")) == len(frames) + 1


def test_interrupt_right_after_a_sample_keeps_the_sample(monkeypatch):
    """Ctrl-C before the engine has processed an event past a sample: the state stays
    at the sample. (It once went back to the sample's last event, behind the frame just
    written.)"""
    atoms = needle_gas(100, 0.5, seed=2)
    dyn = EventDrivenDynamics(atoms, 0.5, restitution=0.9, progress=False)
    dyn.run(2)
    positions = atoms.positions.copy()

    def interrupted(*args, **kw):
        raise KeyboardInterrupt

    monkeypatch.setattr(dyn.engine, "advance", interrupted)
    with pytest.raises(KeyboardInterrupt):
        dyn.run(1)
    assert dyn.get_time() == 1.0 and atoms.info["time"] == 1.0
    np.testing.assert_array_equal(atoms.positions, positions)

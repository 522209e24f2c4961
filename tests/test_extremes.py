"""Numerical stability at the extremes (issue 6): every extreme runs the engine.

In every case the run is recorded collision by collision (``eventlog.record``: every
number finite, positions in the box, each collision strictly later than the one before)
and checked independently of the engine (``eventlog.pass_throughs``: no pair passes
through another, every colliding pair bounces back), and its event count is bounded by
what its trajectories allow (``assert_bounded_events``). Collapsing runs must stop with
the collapse guard's ``RuntimeError`` instead of hanging.
"""

import math

import eventlog as el
import numpy as np
import pytest
from twobody import needle_pair

from ase_needles import EventDrivenDynamics, needle_gas
from ase_needles import engine as eng

X, Y, Z = (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)


def dynamics(atoms, restitution=1.0, collision_time=0.0, **kw):
    return EventDrivenDynamics(atoms, 1.0, restitution=restitution,
                               collision_time=collision_time, progress=False, **kw)


def assert_bounded_events(engine, log):
    """The engine's event count against what the recorded trajectories allow: crossings
    at most the cell faces the free flights can reach, and besides them one event per
    collision, a few invalidated predictions per collision, and one resumption per
    undecided search."""
    c = engine.counters()
    cell = engine.book.cell_size
    n = len(log.pos)
    assert c["crossings"] <= el.flight_bound(log, cell)
    assert c["invalidated"] <= 5 * c["collisions"] + n
    assert c["events"] <= (c["crossings"] + c["collisions"] + c["invalidated"]
                           + c["search_failures"])


def checked_run(atoms, collisions, t_end=np.inf, restitution=1.0, **kw):
    """Record a run through the engine and check it; returns the log, the check and the
    dynamics object."""
    dyn = dynamics(atoms, restitution, **kw)
    log = el.record(dyn.engine, collisions, t_end=t_end)
    result = el.pass_throughs(log)
    assert result["crossed"] == [], "a pair passed through another"
    assert result["unbounced"] == [], "a colliding pair did not bounce"
    assert result["bounces"] == len(log.times)
    assert_bounded_events(dyn.engine, log)
    return log, result, dyn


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
    log = el.record(dyn.engine, 6, t_end=20.0)
    assert log.times[0] == pytest.approx(0.5, rel=1e-12)
    res = el.pass_throughs(log)
    assert res["crossed"] == [] and res["unbounced"] == []
    assert energy(p) == pytest.approx(e0, rel=1e-13)
    np.testing.assert_allclose((p.mass[:, None] * p.vel).sum(0), m0, atol=1e-14)
    assert_bounded_events(dyn.engine, log)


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
    assert status == eng.REACHED_TIME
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


def test_spinning_needle_a_million_times_faster_than_it_moves():
    """Needle 1 spins at w = 1e6 about z (the centre at rest), needle 2 (along z) crosses
    its plane at y = 0.1 moving at v = 1 along -x: rotation is 1e6 times the rate |v|/L.
    The contact comes when needle 2 enters the disc swept by needle 1 (x = 0.49, after
    0.5 time units inside the bounding sphere, about 80,000 turns): the search must take
    the ~160,000 crossings of the lines away from the rods in its stride. It once gave up
    after 100,000 steps and took that for no contact, letting the needles pass through;
    an undecided search now resumes where it stopped (counted in ``search_failures``).
    The checker samples 10 points per radian of the relative rotation."""
    atoms = needle_pair((0, 0, 0), (1.2, 0.1, 0.0), X, Z, v2=(-1.0, 0, 0),
                        w1=(0, 0, 1e6))
    dyn = dynamics(atoms)
    log = el.record(dyn.engine, 1, t_end=0.75)
    res = el.pass_throughs(log)
    assert res["crossed"] == [] and res["unbounced"] == []
    assert res["roots"] > 100_000  # the checker saw the crossings of the lines
    # the first time the tip circle reaches needle 2's line, within a turn
    enter = 1.2 - math.sqrt(0.25 - 0.01)
    assert len(log.times) == 1
    assert enter <= log.times[0] <= enter + 2 * math.pi / 1e6
    assert dyn.engine.counters()["search_failures"] >= 1  # it did resume
    assert_bounded_events(dyn.engine, log)

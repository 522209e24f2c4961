"""Property-based tests (hypothesis) of the collision rule and of the contact-time search.

The collision rule (``collision_impulse`` and ``after_impulse``) on random approaching
contacts: masses, inertias (any ``k >= 2``), lengths, contact points anywhere on the rods
including the tips, axes down to 1e-6 rad of parallel, ``e`` in ``[0, 1]``. Expected
values come from ``docs/collision_rules.md``, computed here in NumPy at the contact point the kernel
reports (``s1, s2``; checked against the constructed one). Round-off: a few dozen flops
on O(1) numbers, conditioned by ``1/|u1 x u2|`` for the contact point; tolerances are
``1e-12`` of the natural scale.

The contact-time search (``contact_time``) on random pairs: centres within 1.6 contact
distances, any axes, relative speeds and angular speeds over four decades each. A
predicted contact must be a real one, checked in NumPy free flight at that time: the
lines meet (distance below 1e-9 of the contact distance) inside both rods (within
1e-9); and no earlier contact may exist, nor any contact within the horizon when none is
predicted: checked with the independent free-flight checker of ``eventlog`` (a grid
fine against rotation and approach, sign changes and grazing dips of the line distance
bisected to round-off), which resolves dips of 1e-12 of the contact distance.

Examples are derived deterministically (``derandomize=True``, no example database), so
CI sees the same cases every run.
"""

import math

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ase_needles.models import needle_kernels as nk
from ase_needles.testing import eventlog as el
from ase_needles.testing.twobody import apply_rule, tup

SETTINGS = dict(deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow])
RTOL = 1e-12


def unit(v):
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


vectors = st.tuples(*[st.floats(-1.0, 1.0, allow_nan=False)] * 3).filter(
    lambda v: np.linalg.norm(v) > 1e-3)
log_scale = st.floats(-2.0, 2.0)  # decades


def perpendicular(g, u, size):
    """``g`` made perpendicular to the unit ``u`` (projected twice, so to round-off even
    when ``g`` is nearly along ``u``) and scaled to ``size``; zero if ``g`` is along
    ``u``."""
    g = np.asarray(g, dtype=float)
    norm0 = np.linalg.norm(g)
    for _ in range(2):
        g = g - (g @ u) * u
    norm = np.linalg.norm(g)
    return g * (size / norm) if norm > 1e-3 * norm0 else np.zeros(3)


@st.composite
def contacts(draw):
    """Two needles touching: the lines meet at ``s1, s2`` inside both rods (tips often)
    and the contact points approach each other."""
    u1 = unit(draw(vectors))
    p = perpendicular(draw(vectors), u1, 1.0)
    if not np.any(p):
        p = unit(np.cross(u1, [0.3, -0.7, 0.2]))
    angle = 10.0 ** draw(st.floats(-6.0, math.log10(0.5 * math.pi)))  # to 1e-6 rad
    u2 = unit(u1 * math.cos(angle) + p * math.sin(angle))
    if draw(st.booleans()):
        u2 = -u2  # nearly antiparallel as often
    length1, length2 = draw(st.floats(0.2, 3.0)), draw(st.floats(0.2, 3.0))
    ends = st.one_of(st.floats(-0.5, 0.5), st.sampled_from([-0.5, 0.5]))
    s1, s2 = draw(ends) * length1, draw(ends) * length2
    r2 = np.array(draw(vectors)) * 3.0
    r1 = r2 + s2 * u2 - s1 * u1
    m1, m2 = draw(st.floats(0.1, 10.0)), draw(st.floats(0.1, 10.0))
    k1, k2 = draw(st.floats(2.0, 1000.0)), draw(st.floats(2.0, 1000.0))
    i1, i2 = m1 * length1**2 / (2 * k1), m2 * length2**2 / (2 * k2)
    v1 = np.array(draw(vectors)) * 10.0 ** draw(log_scale)
    v2 = np.array(draw(vectors)) * 10.0 ** draw(log_scale)
    w1 = perpendicular(draw(vectors), u1, 10.0 ** draw(log_scale))
    w2 = perpendicular(draw(vectors), u2, 10.0 ** draw(log_scale))
    n = unit(np.cross(u1, u2))
    vel = v1 - v2 + s1 * np.cross(w1, u1) - s2 * np.cross(w2, u2)
    if vel @ n > 0:  # approaching: reverse every velocity
        v1, v2, w1, w2 = -v1, -v2, -w1, -w2
    return dict(r1=r1, r2=r2, u1=u1, u2=u2, s1=s1, s2=s2, v1=v1, v2=v2, w1=w1, w2=w2,
                m1=m1, m2=m2, i1=i1, i2=i2, e=draw(st.floats(0.0, 1.0)))


def contact_velocity(c, s1, s2, v1, v2, w1, w2):
    """``V`` of ``docs/collision_rules.md`` at the contact point ``s1, s2``."""
    return v1 - v2 + s1 * np.cross(w1, c["u1"]) - s2 * np.cross(w2, c["u2"])


def energy(c, v1, v2, w1, w2):
    return 0.5 * (c["m1"] * v1 @ v1 + c["m2"] * v2 @ v2 + c["i1"] * w1 @ w1
                  + c["i2"] * w2 @ w2)


def velocity_scale(c, s1, s2):
    return (np.linalg.norm(c["v1"]) + np.linalg.norm(c["v2"])
            + abs(s1) * np.linalg.norm(c["w1"]) + abs(s2) * np.linalg.norm(c["w2"]))


@settings(max_examples=3000, **SETTINGS)
@given(contacts())
def test_collision_rule(c):
    """Momentum conserved, V'.n = -e V.n, energy change -(1-e^2)(V.n)^2/(2 M) with
    M = 1/m1 + 1/m2 + s1^2/I1 + s2^2/I2, and the angular velocities stay perpendicular
    to the axes."""
    e = c["e"]
    (a, n, s1, s2, _, _), new = apply_rule(c, e)
    sin = np.linalg.norm(np.cross(c["u1"], c["u2"]))
    # the contact point, to the conditioning of the closest points of the lines
    scale_r = np.linalg.norm(c["r1"]) + np.linalg.norm(c["r2"]) + 1.0
    assert abs(s1 - c["s1"]) <= 1e-14 * scale_r / sin**2 + 1e-12
    assert abs(s2 - c["s2"]) <= 1e-14 * scale_r / sin**2 + 1e-12
    np.testing.assert_allclose(n, unit(np.cross(c["u1"], c["u2"])), rtol=0,
                               atol=1e-15 / sin + 1e-14)
    before = (c["v1"], c["v2"], c["w1"], c["w2"])
    vn = contact_velocity(c, s1, s2, *before) @ n
    # approaching, to the accuracy of n just checked (1e-15 / sin: nearly parallel axes
    # turn the normal by round-off over sin)
    assert vn <= (1e-12 + 1e-15 / sin) * velocity_scale(c, s1, s2)
    scale = velocity_scale(c, s1, s2)
    # momentum
    p0 = c["m1"] * c["v1"] + c["m2"] * c["v2"]
    p1 = c["m1"] * new[0] + c["m2"] * new[1]
    pscale = c["m1"] * np.linalg.norm(c["v1"]) + c["m2"] * np.linalg.norm(c["v2"]) + abs(a)
    np.testing.assert_allclose(p1, p0, rtol=0, atol=RTOL * pscale)
    # restitution of the normal velocity of the contact points
    vn_after = contact_velocity(c, s1, s2, *new) @ n
    assert abs(vn_after + e * vn) <= RTOL * scale
    # energy
    eff = 1 / c["m1"] + 1 / c["m2"] + s1**2 / c["i1"] + s2**2 / c["i2"]
    e0, e1 = energy(c, *before), energy(c, *new)
    assert abs((e1 - e0) + (1 - e * e) * vn**2 / (2 * eff)) <= RTOL * e0
    assert e1 <= e0 * (1 + RTOL)
    # no spin about the axis
    for w, u in ((new[2], c["u1"]), (new[3], c["u2"])):
        assert abs(w @ u) <= RTOL * (np.linalg.norm(w) + scale)


@settings(max_examples=1000, **SETTINGS)
@given(contacts())
def test_elastic_collision_conserves_energy(c):
    """e = 1: the energy is the same before and after, and the normal velocity reverses."""
    (_, n, s1, s2, _, _), new = apply_rule(c, 1.0)
    before = (c["v1"], c["v2"], c["w1"], c["w2"])
    e0 = energy(c, *before)
    assert abs(energy(c, *new) - e0) <= RTOL * e0
    vn = contact_velocity(c, s1, s2, *before) @ n
    assert abs(contact_velocity(c, s1, s2, *new) @ n + vn) <= RTOL * velocity_scale(c, s1,
                                                                                   s2)


# ---------------------------------------------------------------------------------------
# the contact-time search

BOX = 40.0  # large: no periodic image comes near in the horizon
HORIZON = 4.0


@st.composite
def pairs(draw):
    """Two free needles near each other: centres up to 1.6 contact distances apart, any
    axes, relative speed and angular speeds each over four decades (up to 30 |v|/L)."""
    length1, length2 = draw(st.floats(0.3, 2.0)), draw(st.floats(0.3, 2.0))
    reach = 0.5 * (length1 + length2)
    r = np.array(draw(vectors))
    r = unit(r) * reach * draw(st.floats(0.0, 1.6))
    u1, u2 = unit(draw(vectors)), unit(draw(vectors))
    speed = 10.0 ** draw(st.floats(-1.5, 0.5))
    v = unit(draw(vectors)) * speed
    if draw(st.booleans()):  # half of them heading for each other
        v = -unit(r + 1e-3 * unit(draw(vectors))) * speed
    w1 = perpendicular(draw(vectors), u1, 10.0 ** draw(st.floats(-2.0, 1.5)))
    w2 = perpendicular(draw(vectors), u2, 10.0 ** draw(st.floats(-2.0, 1.5)))
    if draw(st.integers(0, 4)) == 0:
        w1 = np.zeros(3)
    return dict(r=r, v=v, u1=u1, u2=u2, w1=w1, w2=w2, length1=length1, length2=length2)


def flight_log(pair, t_end):
    """The pair as a log of the checker: needle 2 at the origin, needle 1 at
    ``r``, in free flight to ``t_end``."""
    log = el.Log.__new__(el.Log)
    centre = np.zeros(3)  # exact differences (positions need not lie in the box)
    log.t0 = 0.0
    log.pos = np.array([centre + pair["r"], centre])
    log.vel = np.array([pair["v"], np.zeros(3)])
    log.axis = np.array([pair["u1"], pair["u2"]])
    log.omega = np.array([pair["w1"], pair["w2"]])
    log.length = np.array([pair["length1"], pair["length2"]])
    log.box = np.full(3, BOX)
    log.times, log.pairs, log.states = [], [], []
    log.t_end = t_end
    log.stalled = False
    return log


def state_at(pair, tau):
    """Relative position and axes after free flight for ``tau`` (NumPy)."""
    d = pair["r"] + pair["v"] * tau
    u1 = el.rotate(pair["u1"][None], pair["w1"][None], tau)[0]
    u2 = el.rotate(pair["u2"][None], pair["w2"][None], tau)[0]
    return d, u1, u2


@settings(max_examples=1500, **SETTINGS)
@given(pairs())
def test_contact_time_search(pair):
    """A predicted contact is a real contact (the lines meet inside both rods then) and
    no contact comes earlier; with none predicted there is none in the horizon."""
    tau, status = nk.contact_time(tup(pair["r"]), tup(pair["v"]), tup(pair["u1"]),
                                  tup(pair["w1"]), tup(pair["u2"]), tup(pair["w2"]),
                                  pair["length1"], pair["length2"], 0.0, HORIZON, 1e-9)
    reach = 0.5 * (pair["length1"] + pair["length2"])
    assert status == 0 or 0.0 < tau < HORIZON  # undecided: it got somewhere
    if status == 0 and math.isfinite(tau):
        assert 0.0 <= tau < HORIZON
        d, u1, u2 = state_at(pair, tau)
        g, s1, s2 = el.geometry(d[None], u1[None], u2[None])
        assert abs(g[0]) <= 1e-9 * reach
        assert abs(s1[0]) <= 0.5 * pair["length1"] * (1 + 1e-9)
        assert abs(s2[0]) <= 0.5 * pair["length2"] * (1 + 1e-9)
    # nothing earlier (nothing at all in the horizon when no contact is predicted)
    until = min(tau, HORIZON) * (1 - 1e-9)
    if until > 0:
        crossed = el.pass_throughs(flight_log(pair, until))["crossed"]
        assert crossed == [], f"contact at {crossed[0][2]!r} before {tau!r}"


@settings(max_examples=400, **SETTINGS)
@given(pairs())
def test_predicted_contact_is_the_first_crossing_in_free_flight(pair):
    """Against the checker in the other direction: where free flight passes through the
    rods within the horizon, the search predicts a contact at (or, for a grazing touch
    the checker's noise floor hides, before) the first such crossing."""
    crossed = el.pass_throughs(flight_log(pair, HORIZON))["crossed"]
    if not crossed:
        return
    first = min(t for _, _, t in crossed)
    tau, status = nk.contact_time(tup(pair["r"]), tup(pair["v"]), tup(pair["u1"]),
                                  tup(pair["w1"]), tup(pair["u2"]), tup(pair["w2"]),
                                  pair["length1"], pair["length2"], 0.0, HORIZON, 1e-9)
    assert status == 0
    assert tau <= first * (1 + 1e-9) + 1e-12

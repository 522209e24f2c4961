"""The smooth collision rule of needles and spheres (``docs/collision_rules.md``).

Every expected value is computed here from ``docs/collision_rules.md``: the contact-point
velocity ``V``,
the effective inverse mass, momentum, angular momentum and energy, or worked by hand for
simple geometries. Tolerances are round-off tolerances: the operations involved are a few
dozen flops on O(1) numbers, so identities hold to about 1e-15 relative; the configurations
keep ``|u1 x u2| >= 0.2`` so the closest-point parameters (conditioned by ``1/(1-c^2)``)
lose at most a factor ~25; 1e-12 relative to the natural scale leaves a wide margin and
still fails on any error in a formula.
"""

import numpy as np
import pytest

import ase_needles
from ase_needles.models import needle_kernels as nk
from ase_needles.models import sphere_kernels as sk
from ase_needles.testing.rough_reference import angular_momentum, energy
from ase_needles.testing.twobody import (
    apply_rule,
    needle_pair,
    random_perpendicular,
    random_unit,
    sphere_pair,
    tup,
)

RTOL = 1e-12


def random_contact(rng):
    """Two needles touching: the lines meet at ``s1, s2`` inside both rods."""
    length1, length2 = rng.uniform(0.5, 2.0, size=2)
    while True:
        u1, u2 = random_unit(rng), random_unit(rng)
        if np.linalg.norm(np.cross(u1, u2)) >= 0.2:
            break
    s1 = rng.uniform(-0.5, 0.5) * length1
    s2 = rng.uniform(-0.5, 0.5) * length2
    if rng.random() < 0.2:  # often exactly at a tip
        s1 = 0.5 * length1 * rng.choice([-1.0, 1.0])
    r2 = rng.uniform(-3, 3, size=3)
    r1 = r2 + s2 * u2 - s1 * u1  # so that r1 + s1 u1 = r2 + s2 u2
    m1, m2 = rng.uniform(0.3, 3.0, size=2)
    k1, k2 = rng.uniform(2.0, 20.0, size=2)  # k = m L^2 / (2 I) >= 2
    i1 = m1 * length1**2 / (2 * k1)
    i2 = m2 * length2**2 / (2 * k2)
    v1, v2 = rng.normal(size=3), rng.normal(size=3)
    w1 = random_perpendicular(rng, u1, 3.0)
    w2 = random_perpendicular(rng, u2, 3.0)
    n = np.cross(u1, u2)
    n /= np.linalg.norm(n)
    big_v = v1 - v2 + s1 * np.cross(w1, u1) - s2 * np.cross(w2, u2)
    if big_v @ n > 0:  # make it an approaching contact: reverse every velocity
        v1, v2, w1, w2 = -v1, -v2, -w1, -w2
    return dict(r1=r1, r2=r2, u1=u1, u2=u2, s1=s1, s2=s2, v1=v1, v2=v2, w1=w1, w2=w2,
                m1=m1, m2=m2, i1=i1, i2=i2, e=rng.uniform(0.0, 1.0))


def contact_velocity(c, v1, v2, w1, w2):
    """``V`` of ``docs/collision_rules.md``: relative velocity of the contact points."""
    return (v1 - v2 + c["s1"] * np.cross(w1, c["u1"]) - c["s2"] * np.cross(w2, c["u2"]))


CONFIGS = [random_contact(np.random.default_rng(seed)) for seed in range(300)]


def velocity_scale(c):
    return (np.linalg.norm(c["v1"]) + np.linalg.norm(c["v2"])
            + abs(c["s1"]) * np.linalg.norm(c["w1"]) + abs(c["s2"]) * np.linalg.norm(c["w2"]))


def test_random_contacts_satisfy_the_rule():
    """V'.n = -e V.n, momentum and angular momentum conserved, w stays perpendicular to
    u, and the energy change is -(1-e^2)(V.n)^2 / (2 eff), on 300 random contacts."""
    for c in CONFIGS:
        n = np.cross(c["u1"], c["u2"])
        n /= np.linalg.norm(n)
        eff = 1 / c["m1"] + 1 / c["m2"] + c["s1"] ** 2 / c["i1"] + c["s2"] ** 2 / c["i2"]
        vel = (c["v1"], c["v2"], c["w1"], c["w2"])
        vn = contact_velocity(c, *vel) @ n
        assert vn <= 0.0  # approaching (by construction)
        (a, n_k, s1_k, s2_k, vn_k, eff_k), new = apply_rule(c)
        scale = velocity_scale(c)

        # the kernel's bookkeeping agrees with ``docs/collision_rules.md`` (n up to the sign
        # convention
        # n = u1 x u2 / |u1 x u2| that it fixes)
        np.testing.assert_allclose(n_k, n, rtol=0, atol=RTOL)
        assert s1_k == pytest.approx(c["s1"], rel=0, abs=RTOL * 4)
        assert s2_k == pytest.approx(c["s2"], rel=0, abs=RTOL * 4)
        assert vn_k == pytest.approx(vn, rel=0, abs=RTOL * scale)
        assert eff_k == pytest.approx(eff, rel=RTOL)
        assert a * n_k @ n == pytest.approx(-(1 + c["e"]) * vn / eff, rel=RTOL,
                                            abs=RTOL * scale / eff)

        # restitution of the normal contact-point velocity
        vn_after = contact_velocity(c, *new) @ n
        assert vn_after == pytest.approx(-c["e"] * vn, rel=0, abs=RTOL * scale)

        # linear and angular momentum
        p0 = c["m1"] * c["v1"] + c["m2"] * c["v2"]
        p1 = c["m1"] * new[0] + c["m2"] * new[1]
        pscale = c["m1"] * np.linalg.norm(c["v1"]) + c["m2"] * np.linalg.norm(c["v2"]) + abs(a)
        np.testing.assert_allclose(p1, p0, rtol=0, atol=RTOL * pscale)
        l0 = angular_momentum(c, *vel)
        l1 = angular_momentum(c, *new)
        lscale = pscale * (np.linalg.norm(c["r1"]) + np.linalg.norm(c["r2"]) + 1.0)
        np.testing.assert_allclose(l1, l0, rtol=0, atol=RTOL * lscale)

        # a thin rod never spins about its own axis
        for w, u in ((new[2], c["u1"]), (new[3], c["u2"])):
            assert abs(w @ u) <= RTOL * (np.linalg.norm(w) + 1.0)

        # energy
        e0 = energy(c, *vel)
        e1 = energy(c, *new)
        expected = -(1 - c["e"] ** 2) * vn**2 / (2 * eff)
        assert e1 - e0 == pytest.approx(expected, rel=0, abs=RTOL * e0)


def test_elastic_collisions_conserve_energy():
    for c in CONFIGS:
        (_, _, _, _, vn, _), new = apply_rule(c, e=1.0)
        e0 = energy(c, c["v1"], c["v2"], c["w1"], c["w2"])
        assert energy(c, *new) == pytest.approx(e0, rel=RTOL)
        n = np.cross(c["u1"], c["u2"])
        n /= np.linalg.norm(n)
        assert contact_velocity(c, *new) @ n == pytest.approx(
            -vn, rel=0, abs=RTOL * velocity_scale(c))


def test_totally_inelastic_collision_stops_normal_motion():
    for c in CONFIGS[:50]:
        _, new = apply_rule(c, e=0.0)
        n = np.cross(c["u1"], c["u2"])
        n /= np.linalg.norm(n)
        assert abs(contact_velocity(c, *new) @ n) <= RTOL * velocity_scale(c)


# ---------------------------------------------------------------------------------------
# hand-worked needle collisions
#
# Needle 1 at rest along x, centred at the origin; needle 2 along y, touching it at the
# point (s1, 0, 0) with its own parameter s2 (centre (s1, -s2, 0)), moving along +z with
# speed v. Then n = x X y = z, V = v1 - v2 = -v z, V.n = -v, and with m = 1, I the same
# for both: a = (1+e) v / (2 + (s1^2 + s2^2)/I),
#   v1' = a z, v2' = (v - a) z, w1' = (s1/I) x X (a z) = -(s1 a/I) y,
#   w2' = -(s2/I) y X (a z) = -(s2 a/I) x.


def hand_rule(s1, s2, v, e, inertia):
    a = (1 + e) * v / (2 + (s1**2 + s2**2) / inertia)
    return (np.array([0, 0, a]), np.array([0, 0, v - a]), np.array([0, -s1 * a / inertia, 0]),
            np.array([-s2 * a / inertia, 0, 0]))


HAND_CASES = [(0.5, 0.0), (0.5, -0.5), (-0.5, 0.5), (0.2, 0.3), (0.0, 0.0), (-0.35, 0.1)]


@pytest.mark.parametrize("s1,s2", HAND_CASES)
@pytest.mark.parametrize("e", [1.0, 0.8, 0.0])
def test_hand_worked_needle_collision(s1, s2, e):
    inertia, v = 1.0 / 12.0, 1.3
    x, y, z = np.eye(3)
    out = nk.collision_impulse(tup(-np.array([s1, -s2, 0.0])), tup(0 * z), tup(v * z),
                               tup(x), tup(y), tup(0 * z), tup(0 * z), 1.0, 1.0, inertia,
                               inertia, e)
    a, n, ks1, ks2, _, _ = out
    new = nk.after_impulse(a, n, ks1, ks2, tup(0 * z), tup(v * z), tup(x), tup(y),
                           tup(0 * z), tup(0 * z), 1.0, 1.0, inertia, inertia)
    for got, want in zip(new, hand_rule(s1, s2, v, e, inertia), strict=True):
        np.testing.assert_allclose(np.array(got), want, rtol=0, atol=RTOL)


def test_hand_worked_tip_collision_numbers():
    """The tip case worked out completely: L = 1, I = 1/12, m = 1, v = 1, e = 1, s1 = L/2.
    a = 2/(2 + 0.25*12) = 0.4, v1' = 0.4 z, v2' = 0.6 z, w1' = -(0.5*0.4*12) y = -2.4 y;
    energy 0.08 + 0.18 + 0.24 = 0.5 as before."""
    x, y, z = np.eye(3)
    a, n, s1, s2, vn, eff = nk.collision_impulse(
        (-0.5, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), tup(x), tup(y), (0.0, 0.0, 0.0),
        (0.0, 0.0, 0.0), 1.0, 1.0, 1 / 12, 1 / 12, 1.0)
    assert (s1, s2) == (0.5, 0.0)  # exact: r12 = -0.5 x, u1.u2 = 0
    assert vn == -1.0
    assert eff == pytest.approx(5.0, rel=RTOL)
    v1, v2, w1, w2 = nk.after_impulse(a, n, s1, s2, (0.0, 0.0, 0.0), (0.0, 0.0, 1.0),
                                      tup(x), tup(y), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0),
                                      1.0, 1.0, 1 / 12, 1 / 12)
    np.testing.assert_allclose(v1, [0, 0, 0.4], atol=RTOL)
    np.testing.assert_allclose(v2, [0, 0, 0.6], atol=RTOL)
    np.testing.assert_allclose(w1, [0, -2.4, 0], atol=RTOL)
    np.testing.assert_allclose(w2, [0, 0, 0], atol=RTOL)


@pytest.mark.parametrize("s1,s2", [(0.4, 0.0), (0.25, -0.375), (0.0, 0.0)])
@pytest.mark.parametrize("e", [1.0, 0.7])
def test_hand_worked_collision_through_the_engine(s1, s2, e):
    """The same geometry as a scene: needle 2 starts 0.25 below needle 1 and approaches at
    v = 0.5, so they touch at t = 0.5 at the point (s1, 0, 0), inside both rods; afterwards
    the engine must hold the hand-worked velocities to round-off."""
    inertia, v = 1.0 / 12.0, 0.5
    atoms = needle_pair((0, 0, 0), (s1, -s2, -0.25), (1, 0, 0), (0, 1, 0), v2=(0, 0, v),
                        inertia=inertia)
    dyn = ase_needles.EventDrivenDynamics(atoms, 1.0, restitution=e, collision_time=0.0)
    dyn.run_until(collisions=1)
    assert dyn.get_time() == pytest.approx(0.25 / v, rel=RTOL)
    p = dyn.engine.particles
    v1, v2, w1, w2 = hand_rule(s1, s2, v, e, inertia)
    np.testing.assert_allclose(p.vel, [v1, v2], rtol=0, atol=RTOL)
    np.testing.assert_allclose(p.angular_velocity, [w1, w2], rtol=0, atol=RTOL)
    # the ASE side is synchronised too
    np.testing.assert_allclose(atoms.get_velocities(), [v1, v2], rtol=0, atol=RTOL)
    np.testing.assert_allclose(atoms.arrays["angular_velocity"], [w1, w2], rtol=0, atol=RTOL)


# ---------------------------------------------------------------------------------------
# spheres


def sphere_after(r12, v1, v2, m1, m2, e):
    a, n, vn, eff = sk.collision_impulse(tup(r12), tup(v1), tup(v2), m1, m2, e)
    n = np.array(n)
    return np.asarray(v1) + a * n / m1, np.asarray(v2) - a * n / m2, vn, eff


def test_spheres_head_on_equal_masses_elastic_exchange_velocities():
    v1, v2 = np.array([-1.5, 0.0, 0.0]), np.array([0.25, 0.0, 0.0])
    n1, n2, vn, eff = sphere_after((1.0, 0.0, 0.0), v1, v2, 1.0, 1.0, 1.0)
    assert vn == -1.75 and eff == 2.0
    np.testing.assert_allclose(n1, v2, atol=RTOL)
    np.testing.assert_allclose(n2, v1, atol=RTOL)


@pytest.mark.parametrize("e", [0.0, 0.3, 0.9, 1.0])
@pytest.mark.parametrize("m1,m2", [(1.0, 1.0), (1.0, 3.0), (2.5, 0.4)])
def test_spheres_head_on_general(e, m1, m2):
    """1D textbook result: v1' = ((m1 - e m2) v1 + (1+e) m2 v2)/(m1+m2), and the mirror."""
    u1, u2 = 0.7, -1.1
    new1, new2, _, _ = sphere_after((-1.0, 0.0, 0.0), (u1, 0, 0), (u2, 0, 0), m1, m2, e)
    want1 = ((m1 - e * m2) * u1 + (1 + e) * m2 * u2) / (m1 + m2)
    want2 = ((m2 - e * m1) * u2 + (1 + e) * m1 * u1) / (m1 + m2)
    np.testing.assert_allclose(new1, [want1, 0, 0], atol=RTOL)
    np.testing.assert_allclose(new2, [want2, 0, 0], atol=RTOL)


def test_spheres_oblique_random():
    """Tangential velocities unchanged, normal restitution, momentum, energy loss
    (1-e^2) (V.n)^2 / (2 (1/m1 + 1/m2))."""
    rng = np.random.default_rng(7)
    for _ in range(200):
        n = random_unit(rng)
        d = rng.uniform(0.5, 2.0)
        v1, v2 = rng.normal(size=3), rng.normal(size=3)
        if (v1 - v2) @ n > 0:
            v1, v2 = -v1, -v2
        m1, m2 = rng.uniform(0.3, 3, size=2)
        e = rng.uniform()
        new1, new2, vn, _ = sphere_after(d * n, v1, v2, m1, m2, e)
        scale = np.linalg.norm(v1) + np.linalg.norm(v2)
        vrel, vrel_new = v1 - v2, new1 - new2
        assert vn == pytest.approx(vrel @ n, abs=RTOL * scale)
        assert vrel_new @ n == pytest.approx(-e * (vrel @ n), abs=RTOL * scale)
        np.testing.assert_allclose(vrel_new - (vrel_new @ n) * n, vrel - (vrel @ n) * n,
                                   atol=RTOL * scale)
        np.testing.assert_allclose(m1 * new1 + m2 * new2, m1 * v1 + m2 * v2,
                                   atol=RTOL * (m1 + m2) * scale)
        e0 = 0.5 * (m1 * v1 @ v1 + m2 * v2 @ v2)
        e1 = 0.5 * (m1 * new1 @ new1 + m2 * new2 @ new2)
        want = -(1 - e**2) * (vrel @ n) ** 2 / (2 * (1 / m1 + 1 / m2))
        assert e1 - e0 == pytest.approx(want, abs=RTOL * e0)


@pytest.mark.parametrize("e", [1.0, 0.6])
def test_sphere_collision_through_the_engine(e):
    """Head-on pair (unequal masses) through the engine: contact at t = (1.5 - 1)/2 and
    the 1D result afterwards."""
    m1, m2 = 1.0, 3.0
    atoms = sphere_pair((-0.75, 0, 0), (0.75, 0, 0), v1=(1.0, 0, 0), v2=(-1.0, 0, 0),
                        mass=(m1, m2))
    dyn = ase_needles.EventDrivenDynamics(atoms, 1.0, restitution=e, collision_time=0.0)
    dyn.run_until(collisions=1)
    assert dyn.get_time() == pytest.approx(0.25, rel=RTOL)
    want1 = ((m1 - e * m2) * 1.0 + (1 + e) * m2 * -1.0) / (m1 + m2)
    want2 = ((m2 - e * m1) * -1.0 + (1 + e) * m1 * 1.0) / (m1 + m2)
    np.testing.assert_allclose(dyn.engine.particles.vel, [[want1, 0, 0], [want2, 0, 0]],
                               atol=RTOL)

"""No collision is missed or invented: the engine against an independent brute force, and
a pass-through detector on finely sampled dense runs.

1. ``reference.BruteForce`` (plain NumPy, all pairs on a time grid, written from
   ``docs/collision_rules.md``) and the engine must produce the same sequence of
   collisions: the same pairs in the same order at the same times. Both bisect each contact
   to round-off, so the first times agree to ~1e-16; the dynamics is chaotic and the
   difference grows by roughly an order of magnitude every few collisions (measured: ~1e-12
   after 20 collisions, the first disagreement beyond 1e-8 after 33 to 40 collisions on
   these seeds). Comparing 20 collisions at 1e-8 relative keeps four decades of margin; a
   missed, extra or wrong collision changes the sequence at once.
2. Between two samples a pair that did not collide (neither needle did) moves in free
   flight, so ``f = r12 . (u1 x u2)`` changing sign while the lines meet inside both rods
   means the needles passed through each other. The detector is shown to have teeth on a
   constructed pass-through and on the same gas run without collisions.
"""

import numpy as np
import pytest

import ase_needles
from ase_needles.testing.reference import BruteForce
from ase_needles.testing.twobody import needle_pair

N_NEEDLES = 12
BOX = 3.0  # 3 L: n L^3 = 12/27
N_COMPARE = 20
TIME_RTOL = 1e-8


def engine_sequence(atoms, restitution, count, beta=-1.0):
    dyn = ase_needles.EventDrivenDynamics(atoms, 1.0, restitution=restitution,
                                          tangential_restitution=beta, collision_time=0.0)
    engine = dyn.engine
    events = []
    for _ in range(count):
        engine.advance(collisions=engine.collisions + 1)
        pair = np.nonzero(engine.book.tlast == 0.0)[0]
        assert len(pair) == 2  # exactly the two needles of the last collision
        events.append((engine.time, int(pair[0]), int(pair[1])))
    p = engine.particles
    return events, p.vel.copy(), p.angular_velocity.copy()


# smooth (beta = -1) and rough needles
@pytest.fixture(scope="module",
                params=[(s, e, -1.0) for s in (1, 2, 3) for e in (0.8, 1.0)]
                + [(1, 0.8, 0.0), (2, 1.0, 1.0), (3, 0.9, 0.5)],
                ids=lambda p: f"seed{p[0]}-e{p[1]}-beta{p[2]}")
def sequences(request):
    seed, e, beta = request.param
    atoms = ase_needles.needle_gas(N_NEEDLES, N_NEEDLES / BOX**3, rot_temperature=1.0,
                                   seed=seed)
    assert np.allclose(np.diag(atoms.cell), BOX, rtol=1e-15)
    bf = BruteForce(atoms.positions, atoms.get_velocities(), atoms.arrays["axis"],
                    atoms.arrays["angular_velocity"], 1.0, 1.0, atoms.arrays["inertia"][0],
                    np.diag(atoms.cell), e, beta)
    ref = bf.run(N_COMPARE, dt_grid=2e-3)
    got, vel, omega = engine_sequence(atoms, e, N_COMPARE, beta)
    return ref, got, (bf.v, bf.w), (vel, omega)


def test_collision_sequence_matches_brute_force(sequences):
    ref, got, _, _ = sequences
    assert len(ref) == len(got) == N_COMPARE
    for k, ((t_ref, i_ref, j_ref), (t, i, j)) in enumerate(zip(ref, got, strict=True)):
        assert (i, j) == (min(i_ref, j_ref), max(i_ref, j_ref)), f"collision {k}"
        assert t == pytest.approx(t_ref, rel=TIME_RTOL), f"collision {k}"


def test_state_after_sequence_matches_brute_force(sequences):
    """Velocities after the 20 collisions: same rule applied to the same pairs. The
    states carry the same chaotic amplification as the times (measured: at most 2e-10
    of the largest component after 20 collisions on these seeds); 1e-8 of it keeps a
    factor 50 of margin, while any error in the rule is O(1)."""
    _, _, (v_ref, w_ref), (v, w) = sequences
    np.testing.assert_allclose(v, v_ref, rtol=0, atol=TIME_RTOL * np.abs(v_ref).max())
    np.testing.assert_allclose(w, w_ref, rtol=0, atol=TIME_RTOL * np.abs(w_ref).max())


# ---------------------------------------------------------------------------------------
# pass-through detector


def _rotate(u, w, dt):
    """Free rotation (Rodrigues, w perpendicular to u) of rows of unit vectors."""
    wn = np.linalg.norm(w, axis=-1, keepdims=True)
    k = w / np.where(wn > 0, wn, 1.0)
    return u * np.cos(wn * dt) + np.cross(k, u) * np.sin(wn * dt)


def _pair_geometry(d, ui, uj):
    """``f`` and the closest-point parameters (``docs/collision_rules.md``) for rows of pairs."""
    f = np.sum(d * np.cross(ui, uj), -1)
    c = np.sum(ui * uj, -1)
    a = np.sum(d * ui, -1)
    b = np.sum(d * uj, -1)
    den = 1 - c * c
    with np.errstate(divide="ignore", invalid="ignore"):
        return f, (c * b - a) / den, (b - c * a) / den


def pass_throughs(samples, box, length, chunk=1000):
    """Pairs that crossed each other between consecutive samples without colliding.

    ``samples`` is a list of ``(time, pos, vel, axis, omega, coll_count)``. For each
    interval and each pair within reach of which neither needle collided in it, the free
    flight from the earlier sample is evaluated at both ends. Returns two lists of
    ``(interval, i, j)``: pairs whose ``f`` changes sign with the closest points inside
    both rods at both ends, and pairs whose ``f`` changes sign and whose root (bisected in
    free flight) lies inside both rods; then the number of pair-intervals checked and
    the number left out because a needle of the pair collided.
    """
    t, pos, vel, axis, omega, count = (np.array(x) for x in zip(*samples, strict=True))
    n = pos.shape[1]
    pi, pj = np.triu_indices(n, 1)
    half = 0.5 * length
    flagged_ends, flagged_root, checked, excluded = [], [], 0, 0
    for start in range(0, len(t) - 1, chunk):
        k = np.arange(start, min(start + chunk, len(t) - 1))
        dt = (t[k + 1] - t[k])[:, None, None]
        quiet = count[k + 1] == count[k]
        keep = quiet[:, pi] & quiet[:, pj]
        d0 = pos[k][:, pi] - pos[k][:, pj]
        d0 -= box * np.round(d0 / box)
        # contacts need |r12| <= L; no pair closes 0.1 L in one interval (that would take
        # a relative speed of 100 at dt = 1e-3; thermal speeds here are ~2)
        near = np.linalg.norm(d0, axis=-1) < 1.1 * length
        excluded += int(np.sum(near & ~keep))
        mask = near & keep
        checked += int(np.sum(mask))
        ui, uj = axis[k][:, pi], axis[k][:, pj]
        wi, wj = omega[k][:, pi], omega[k][:, pj]
        dv = vel[k][:, pi] - vel[k][:, pj]
        f0, a1, a2 = _pair_geometry(d0, ui, uj)
        f1, b1, b2 = _pair_geometry(d0 + dv * dt, _rotate(ui, wi, dt), _rotate(uj, wj, dt))
        r, c = np.nonzero(mask & (np.sign(f0) * np.sign(f1) < 0))
        keys = np.stack([k[r], pi[c], pj[c]], axis=1)
        inside = np.maximum.reduce([abs(a1[r, c]), abs(a2[r, c]), abs(b1[r, c]),
                                    abs(b2[r, c])]) <= half
        flagged_ends += [tuple(int(x) for x in key) for key in keys[inside]]
        # bisect every sign change at once, in free flight from the earlier sample
        d, v, u1, w1, u2, w2 = d0[r, c], dv[r, c], ui[r, c], wi[r, c], uj[r, c], wj[r, c]
        lo, hi, flo = np.zeros(len(r)), dt[r, 0, 0].copy(), f0[r, c]
        for _ in range(64):  # dt / 2**64 is far below round-off
            mid = 0.5 * (lo + hi)[:, None]
            fm = _pair_geometry(d + v * mid, _rotate(u1, w1, mid), _rotate(u2, w2, mid))[0]
            same = np.sign(fm) == np.sign(flo)
            hi = np.where(same, hi, mid[:, 0])
            lo = np.where(same, mid[:, 0], lo)
            flo = np.where(same, fm, flo)
        tau = lo[:, None]
        _, s1, s2 = _pair_geometry(d + v * tau, _rotate(u1, w1, tau), _rotate(u2, w2, tau))
        on_rods = np.maximum(abs(s1), abs(s2)) <= half
        flagged_root += [tuple(int(x) for x in key) for key in keys[on_rods]]
    return flagged_ends, flagged_root, checked, excluded


def sample_engine(engine, dt, count):
    p, b = engine.particles, engine.book
    out = []
    for k in range(count + 1):
        if k:
            engine.advance(time=engine.time + dt)
        out.append((engine.time, p.pos.copy(), p.vel.copy(), p.axis.copy(),
                    p.angular_velocity.copy(), b.coll_count.copy()))
    return out


def sample_free_flight(atoms, dt, count):
    """The 'engine' that ignores every collision: exact free flight, no counts."""
    pos, vel = atoms.positions.copy(), atoms.get_velocities()
    axis, omega = atoms.arrays["axis"].copy(), atoms.arrays["angular_velocity"].copy()
    zero = np.zeros(len(atoms), np.int64)
    return [(k * dt, pos + vel * (k * dt), vel, _rotate(axis, omega, k * dt), omega, zero)
            for k in range(count + 1)]


def test_detector_flags_a_constructed_pass_through():
    """Needle 2 (along y) passes straight through needle 1 (along x) at s1 = 0.2,
    s2 = -0.1 between t = 0.0100 and 0.0101; and a pair whose lines cross off the rods
    (at s1 = 0.7) is not flagged."""
    box = 4.0
    for x_cross, expected in ((0.2, 1), (0.7, 0)):
        atoms = needle_pair((0, 0, 0), (x_cross, 0.1, 0.0101), (1, 0, 0), (0, 1, 0),
                            v2=(0, 0, -1.0), w1=(0, 0, 0.3), box=box)
        samples = sample_free_flight(atoms, 1e-3, 20)
        ends, root, checked, excluded = pass_throughs(samples, box, 1.0)
        assert (checked, excluded) == (20, 0)
        assert len(ends) == len(root) == expected
        if expected:
            assert ends[0][1:] == (0, 1) and ends[0][0] == 10


DT = 1e-3
SAMPLES = 16000
N_DENSE = 16


@pytest.fixture(scope="module", params=[1.0, 0.8], ids=lambda e: f"e{e}")
def dense_run(request):
    """16 needles at n L^3 = 0.59, sampled every 1e-3 for 16 time units (~100
    collisions), with the adaptive TC model on (t_c = 1e-3 of the mean free time; the
    engine, driven directly, scales it with the energy it tracks), so that its elastic
    collisions are checked too; and the same gas in free flight."""
    atoms = ase_needles.needle_gas(N_DENSE, N_DENSE / BOX**3, rot_temperature=1.0,
                                   seed=11)
    ghost = sample_free_flight(atoms, DT, SAMPLES)
    dyn = ase_needles.EventDrivenDynamics(atoms, DT, restitution=request.param,
                                          collision_time="adaptive")
    assert dyn.collision_time > 0
    samples = sample_engine(dyn.engine, DT, SAMPLES)
    return samples, ghost, dyn.engine


def test_no_pass_through_in_dense_run(dense_run):
    samples, _, engine = dense_run
    ends, root, checked, excluded = pass_throughs(samples, BOX, 1.0)
    assert ends == []
    assert root == []
    # not vacuous: many collisions, and few pair-intervals near contact left out
    assert engine.collisions >= 30
    assert excluded < 0.01 * checked


def test_detector_catches_a_gas_without_collisions(dense_run):
    """The same gas in free flight over the same samples: every contact it passes through
    is flagged; an engine that skipped collisions would fail the test above the same
    way. Free flight crosses at least as many pairs as the engine collides (rarely fewer,
    since recollisions add to the engine's count; half of it is a safe floor)."""
    samples, ghost, engine = dense_run
    ends, root, _, _ = pass_throughs(ghost, BOX, 1.0)
    assert len(root) >= max(10, engine.collisions // 2)
    assert len(ends) >= 0.9 * len(root)


def test_free_flight_between_samples(dense_run):
    """Needles that did not collide in an interval move in exact free flight (so the
    detector's assumption holds and the engine's lazy moves are right): velocities and
    angular velocities unchanged, positions (modulo the box) and axes as computed here,
    to round-off of O(1) numbers (1e-12)."""
    samples, _, _ = dense_run
    t, pos, vel, axis, omega, count = (np.array(x) for x in zip(*samples, strict=True))
    quiet = count[1:] == count[:-1]
    assert quiet.mean() > 0.99
    np.testing.assert_array_equal(vel[1:][quiet], vel[:-1][quiet])
    np.testing.assert_array_equal(omega[1:][quiet], omega[:-1][quiet])
    dt = (t[1:] - t[:-1])[:, None, None]
    d = pos[1:] - (pos[:-1] + vel[:-1] * dt)
    d -= BOX * np.round(d / BOX)
    assert np.abs(d[quiet]).max() <= 1e-12
    u = _rotate(axis[:-1], omega[:-1], dt)
    assert np.abs(axis[1:][quiet] - u[quiet]).max() <= 1e-12

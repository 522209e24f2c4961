"""Walls (``docs/walls.md``): hard and thermal walls closing the directions with ``pbc``
false, for spheres and needles.

- hand-worked single-particle contacts: a sphere, and a rotating needle's tip (contact
  time in closed form, impulse by hand, angular momentum about the contact point);
- the needle's contact time against a brute-force fine-step scan of the tip's distance,
  and no particle ever outside the walls in runs;
- elastic walls conserve the energy over 10^5 collisions, spheres and needles;
- between two thermal walls at one temperature an elastic gas reaches it in every slab
  (error bars from independent seeds);
- bad input refused with a ``ValueError`` naming the field, before any work.
"""

import math

import numpy as np
import pytest
from ase import Atoms
from scipy.optimize import brentq

from ase_needles import EventDrivenDynamics, ThermalWall, Wall, needle_gas, sphere_gas
from ase_needles.analysis import WallProfiles
from ase_needles.models import needle_kernels as nk

SLAB = (True, True, False)


def one_sphere(position, velocity, side=5.0, diameter=1.0, mass=2.0):
    atoms = Atoms("X", positions=[position], cell=[side] * 3, pbc=SLAB)
    atoms.set_masses([mass])
    atoms.set_velocities([velocity])
    atoms.set_array("diameter", np.array([diameter]))
    return atoms


def one_needle(position, velocity, axis, angular_velocity, side=4.0, length=1.0,
               mass=1.0, inertia=1.0 / 12.0):
    atoms = Atoms("X", positions=[position], cell=[side] * 3, pbc=SLAB)
    atoms.set_masses([mass])
    atoms.set_velocities([velocity])
    atoms.set_array("axis", np.array([axis], dtype=float))
    atoms.set_array("angular_velocity", np.array([angular_velocity], dtype=float))
    atoms.set_array("length", np.array([length]))
    atoms.set_array("inertia", np.array([inertia]))
    return atoms


def tips(atoms):
    half = 0.5 * atoms.arrays["length"][:, None] * atoms.arrays["axis"]
    return atoms.positions - half, atoms.positions + half


def reach_outside(atoms):
    """How far any particle reaches beyond a wall along z (0: all inside)."""
    side = atoms.cell[2, 2]
    if "axis" in atoms.arrays:
        a, b = tips(atoms)
        low = np.minimum(a[:, 2], b[:, 2])
        high = np.maximum(a[:, 2], b[:, 2])
    else:
        r = 0.5 * atoms.arrays["diameter"]
        low, high = atoms.positions[:, 2] - r, atoms.positions[:, 2] + r
    return max(0.0, -low.min(), high.max() - side)


# ---------------------------------------------------------------------------------------
# hand-worked contacts


def test_sphere_at_a_hard_wall_by_hand():
    """A sphere of radius 1/2 at z = 2 moving down at speed 1 meets the wall at z = 0 at
    t = 1.5 and leaves with v_z = +e = 0.6: at t = 2.5 it is at z = 0.5 + 0.6, having
    lost m (1 - e^2) v_z^2 / 2 = 0.64."""
    atoms = one_sphere((2.5, 2.5, 2.0), (0.3, -0.2, -1.0))
    dyn = EventDrivenDynamics(atoms, 2.5, restitution=1.0, walls={"z-": Wall(0.6)},
                              progress=False)
    dyn.run(1)
    np.testing.assert_allclose(atoms.get_velocities()[0], [0.3, -0.2, 0.6], rtol=0, atol=1e-15)
    np.testing.assert_allclose(atoms.positions[0], [2.5 + 0.75, 2.5 - 0.5, 0.5 + 0.6],
                               rtol=0, atol=1e-14)
    assert dyn.statistics()["wall_collisions"] == 1
    assert dyn.collisions == 0
    e = 0.5 * 2.0 * (0.3**2 + 0.2**2 + 0.6**2)
    assert abs(atoms.get_kinetic_energy() - e) < 1e-14
    assert atoms.info["walls"] == "z-:wall(e=0.6) z+:wall(e=1)"


def test_rotating_needle_tip_by_hand():
    """A needle of length 1 (uniform rod: I = m L^2/12, m = 1) parallel to the wall at
    height z0 = L/4, centre drifting along x, turning about y at w = 2: its axis is
    (cos wt, 0, -sin wt), so the lower tip is at z0 - sin(wt)/2 and touches the wall at
    sin(wt) = 1/2, t* = pi/12, with normal speed g = -cos(pi/6). The wall (e = 0.5)
    gives the impulse J = (1 + e) |g| / (1/m + (L/2)^2 |u x n|^2 / I) at the tip, with
    |u x n|^2 = 3/4; the spin changes by J (L/2) (u x n) / I."""
    w, z0, e = 2.0, 0.25, 0.5
    atoms = one_needle((2.0, 2.0, z0), (0.2, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, w, 0.0))
    t_star = math.pi / 12.0
    dt = 0.01  # after the contact, well before the next (the spin is small then)
    dyn = EventDrivenDynamics(atoms, t_star + dt, restitution=1.0,
                              walls={"z": (Wall(e), Wall(1.0))}, progress=False)
    dyn.run(1)
    assert dyn.statistics()["wall_collisions"] == 1
    g = -math.cos(math.pi / 6.0)
    inv_eff = 1.0 + 0.25 * 0.75 * 12.0  # 1/m + (L/2)^2 |u x n|^2 / I = 3.25
    jn = (1.0 + e) * -g / inv_eff
    lever = -math.sqrt(3.0) / 2.0  # (u x n)_y at the contact, u = (cos 30, 0, -sin 30)
    w_after = w + jn * 0.5 * lever * 12.0
    np.testing.assert_allclose(atoms.get_velocities()[0], [0.2, 0.0, jn], rtol=0, atol=1e-12)
    np.testing.assert_allclose(atoms.arrays["angular_velocity"][0], [0.0, w_after, 0.0],
                               rtol=0, atol=1e-12)
    # the tip's normal speed became -e g; the axis turned on at the new rate
    angle = w * t_star + w_after * dt
    np.testing.assert_allclose(atoms.arrays["axis"][0],
                               [math.cos(angle), 0.0, -math.sin(angle)], atol=1e-12)
    np.testing.assert_allclose(atoms.positions[0], [2.0 + 0.2 * (t_star + dt), 2.0,
                                                    z0 + jn * dt], atol=1e-12)
    # energy: lost (1 - e^2) g^2 / (2 inv_eff)
    e0 = 0.5 * 0.2**2 + 0.5 / 12.0 * w * w
    e1 = 0.5 * (0.2**2 + jn**2) + 0.5 / 12.0 * w_after**2
    assert abs((e0 - e1) - 0.5 * (1 - e * e) * g * g / inv_eff) < 1e-13
    # angular momentum about the contact point (the impulse passes through it), along y:
    # L = I w_y + (r_cm - r_c) x m v, with r_cm - r_c = -(L/2) u_contact
    u_c = np.array([math.cos(math.pi / 6), 0.0, -math.sin(math.pi / 6)])
    arm = -0.5 * u_c
    before = 1.0 / 12.0 * w + np.cross(arm, [0.2, 0.0, 0.0])[1]
    after = 1.0 / 12.0 * w_after + np.cross(arm, [0.2, 0.0, jn])[1]
    assert abs(before - after) < 1e-13


def test_needle_thermal_wall_leaves_with_tip_moving_away():
    """Every draw of a thermal wall sends the touching tip away from the wall, and the
    draws average to the wall's temperature (see the steady-state test)."""
    rng = np.random.default_rng(2)
    for trial in range(20):
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        u[2] = -abs(u[2])  # the lower tip is at +L/2 u
        z0 = 0.5 * abs(u[2]) + 0.3
        atoms = one_needle((2.0, 2.0, z0), (0.1, 0.0, -1.0), u, (0.0, 0.0, 0.0))
        dyn = EventDrivenDynamics(atoms, 0.3 + 1e-9, restitution=1.0,
                                  walls={"z-": ThermalWall(1.0, seed=trial)}, progress=False)
        dyn.run(1)
        assert dyn.statistics()["wall_collisions"] == 1
        v = atoms.get_velocities()[0]
        om = atoms.arrays["angular_velocity"][0]
        axis = atoms.arrays["axis"][0]
        tip_velocity = v + 0.5 * np.cross(om, axis) * np.sign(-axis[2])
        assert tip_velocity[2] > 0.0
        assert abs(np.dot(om, axis)) < 1e-12 * max(1.0, np.linalg.norm(om))


# ---------------------------------------------------------------------------------------
# contact time against brute force


def _gap(t, h0, a, q0, q1, w, half):
    return h0 + a * t - half * np.abs(q0 * np.cos(w * t) + q1 * np.sin(w * t))


def test_needle_wall_contact_time_against_a_fine_scan():
    """``wall_contact`` against the earliest sign change of the nearer tip's distance on
    a grid of 20,000 steps over [0, 4], refined by Brent's method (an independent solve of
    the same function): the same root to 1e-9, for 400 random needles near a wall with
    spins up to 20 rad per unit time. Where the scan sees no sign change, the search may
    only report a graze shallower than the scan can see (the distance's minimum between
    grid points is above -w^2 (L/2) dt^2, 2e-5 here)."""
    rng = np.random.default_rng(7)
    t_end, steps = 4.0, 20_000
    grid = np.linspace(0.0, t_end, steps + 1)
    agree = found = 0
    for _ in range(400):
        half = 0.5
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        spin = rng.normal(size=3)
        spin -= np.dot(spin, u) * u
        spin *= rng.uniform(0.0, 20.0) / max(np.linalg.norm(spin), 1e-300)
        p, w = nk.rotation_frame(tuple(u), tuple(spin))
        q0, q1 = u[2], p[2]
        h0 = half * abs(q0) + rng.uniform(0.0, 1.0)
        a = rng.uniform(-1.0, 0.5)
        tau, status = nk.wall_contact(h0, a, q0, q1, w, half, -np.inf, t_end)
        assert status == 0
        g = _gap(grid, h0, a, q0, q1, w, half)
        below = np.flatnonzero(g <= 0.0)
        if len(below):
            k = below[0]
            ref = brentq(_gap, grid[k - 1], grid[k], args=(h0, a, q0, q1, w, half),
                         xtol=1e-15, rtol=1e-15)
            assert tau <= ref + 1e-9, (tau, ref)
            if tau < ref - 1e-9:
                # an earlier graze between grid points: shallow, and a true contact
                assert abs(_gap(tau, h0, a, q0, q1, w, half)) < 1e-12
                assert np.min(g[:k]) < w * w * half * (t_end / steps) ** 2
            else:
                agree += 1
            found += 1
        else:
            if tau < np.inf:
                assert abs(_gap(tau, h0, a, q0, q1, w, half)) < 1e-12
                assert g.min() < w * w * half * (t_end / steps) ** 2
    assert found > 200 and agree >= found - 2


def test_needle_just_off_a_wall_finds_the_next_contact():
    """After a contact, the search skips the stretch of constant tip that has just left
    the wall but finds the next contact: a needle spinning next to the wall, its centre at
    rest at 0.4 (the tips reach 0.5), parallel to the wall at t = 0, so that the axis'
    normal component is sin(w t): contacts where |sin(w t)| = 0.8, first with one tip at
    w t = asin(0.8), then with the other at w t = pi + asin(0.8)."""
    half, w, h0 = 0.5, 3.0, 0.4
    tau, _ = nk.wall_contact(h0, 0.0, 0.0, 1.0, w, half, -np.inf, np.inf)
    assert abs(tau - math.asin(0.8) / w) < 1e-12
    nxt, _ = nk.wall_contact(h0, 0.0, 0.0, 1.0, w, half, tau, np.inf)
    assert abs(nxt - (math.pi + math.asin(0.8)) / w) < 1e-12
    # searched again from later on the same stretch (a prediction after another event)
    later, _ = nk.wall_contact(h0, 0.0, 0.0, 1.0, w, half, tau, 0.5 * np.pi / w)
    assert later == np.inf


def _axis_at(u, w, t):
    wn = np.linalg.norm(w)
    if wn == 0.0:
        return u
    return u * np.cos(wn * t) + np.cross(w / wn, u) * np.sin(wn * t)


def _reference_contact(r, v, u, w, lz, restitution, half, mass, inertia, dt=4e-4,
                       t_max=15.0):
    """The next wall contact of one free needle between walls at z = 0 and z = lz, by a
    scan of both tips' distances on a grid of ``dt`` (from 1e-7 on, past a contact just
    made) refined by Brent's method, and the impulse by the hand formula of
    ``docs/walls.md``: plain NumPy, none of the package's kernels. ``None`` if none
    before ``t_max``."""
    grid = np.arange(1e-7, t_max, dt)
    wn = np.linalg.norm(w)
    p = np.cross(w / wn, u) if wn > 0 else np.zeros(3)
    uz = u[2] * np.cos(wn * grid) + p[2] * np.sin(wn * grid)
    best = None
    for face in (0, 1):
        z = r[2] + v[2] * grid
        h = (z if face == 0 else lz - z) - half * np.abs(uz)
        below = np.flatnonzero(h <= 0.0)
        if len(below) == 0:
            continue

        def gap(t, face=face):
            z = r[2] + v[2] * t
            return (z if face == 0 else lz - z) - half * abs(_axis_at(u, w, t)[2])
        k = below[0]
        t = brentq(gap, grid[k - 1], grid[k], xtol=1e-15, rtol=1e-15)
        if best is None or t < best[0]:
            best = (t, face)
    if best is None:
        return None
    t, face = best
    r = r + v * t
    u = _axis_at(u, w, t)
    u = u / np.linalg.norm(u)
    n = np.array([0.0, 0.0, 1.0 if face == 0 else -1.0])
    s = -np.sign(u @ n)
    lever = np.cross(u, n)
    g = v @ n + s * half * (w @ lever)
    jn = -(1.0 + restitution[face]) * g / (1.0 / mass + half * half * (lever @ lever) / inertia)
    return t, r, v + jn / mass * n, u, w + jn * s * half / inertia * lever


def test_needle_contacts_against_a_brute_force_reference():
    """Four needles (spin 3, random velocities) between walls of e_w = 0.9 and 1, in a box
    of three needle lengths along z, followed for 15 contacts each by the reference above;
    from the reference state after each contact the engine runs to 1e-9 past the
    reference's next contact: exactly one wall contact, and the velocities and spin after
    it agree to 1e-12 (measured: 1e-14). One step at a time: over many contacts the two
    part ways (a spinning rod between walls is chaotic: a difference of 1e-15 grew to 1e-2
    within 16 contacts), so each step starts both from the same state."""
    rng = np.random.default_rng(0)
    steps = 0
    for _ in range(4):
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        w = rng.normal(size=3)
        w -= (w @ u) * u
        w *= 3.0 / np.linalg.norm(w)
        v = rng.normal(size=3)
        r = np.array([2.0, 2.0, 1.5])
        for _ in range(15):
            nxt = _reference_contact(r, v, u, w, 3.0, (0.9, 1.0), 0.5, 1.0, 1.0 / 12.0)
            if nxt is None:
                break
            t, r_c, v_c, u_c, w_c = nxt
            atoms = one_needle(r, v, u, w, side=4.0)
            atoms.set_cell([4.0, 4.0, 3.0])
            dyn = EventDrivenDynamics(atoms, t + 1e-9, restitution=1.0,
                                      walls={"z": (Wall(0.9), Wall(1.0))}, progress=False)
            dyn.run(1)
            assert dyn.statistics()["wall_collisions"] == 1
            np.testing.assert_allclose(atoms.get_velocities()[0], v_c, rtol=0, atol=1e-12)
            np.testing.assert_allclose(atoms.arrays["angular_velocity"][0], w_c, rtol=0,
                                       atol=1e-12)
            steps += 1
            r, v, u, w = r_c.copy(), v_c, u_c, w_c
            r[:2] %= 4.0
    assert steps > 40


def test_needle_at_or_past_the_wall_collides_at_once():
    """Round-off may leave a needle lying along the wall a hair past it: approaching, it
    collides now, it is not let through; leaving, nothing happens."""
    for h0 in (0.0, -1e-15):
        tau, _ = nk.wall_contact(h0, -0.5, 0.0, 1.0, 2.0, 0.5, -np.inf, np.inf)
        assert tau == 0.0
        tau, _ = nk.wall_contact(h0, -0.5, 0.0, 0.0, 0.0, 0.5, -np.inf, np.inf)
        assert tau == 0.0
    tau, _ = nk.wall_contact(0.0, 0.5, 0.0, 0.0, 0.0, 0.5, -np.inf, np.inf)
    assert tau == np.inf


@pytest.mark.parametrize("kind", ["needles", "spheres"])
def test_nothing_leaves_the_box(kind):
    """A gas between walls, sampled 400 times: no particle ever reaches beyond a wall
    (a missed wall contact sends it out for good, so a sample sees it)."""
    if kind == "needles":
        atoms = needle_gas(150, 0.4, seed=5, pbc=SLAB, rot_temperature=4.0)
        dt = 0.02
    else:
        atoms = sphere_gas(150, 0.1, seed=5, pbc=SLAB)
        dt = 0.05
    dyn = EventDrivenDynamics(atoms, dt, restitution=0.95, walls=Wall(0.8), progress=False)
    worst = 0.0
    for _ in range(400):
        dyn.run(1)
        worst = max(worst, reach_outside(atoms))
    assert dyn.statistics()["wall_collisions"] > 200
    assert worst < 1e-12 * atoms.cell[2, 2]


# ---------------------------------------------------------------------------------------
# conservation


@pytest.mark.parametrize("kind", ["needles", "spheres"])
def test_elastic_walls_conserve_energy(kind):
    """Elastic particles between elastic walls: the kinetic energy after 10^5 collisions
    (pair and wall contacts together) equals the initial one to 1e-11 (each collision
    keeps it to round-off, 1e-16 relative, so 10^5 of them drift by 1e-11 at most even if
    every rounding went one way; measured 1.7e-13 spheres, 4e-14 needles), and the
    momentum along the periodic directions is kept to round-off."""
    if kind == "needles":
        atoms = needle_gas(200, 0.5, seed=11, pbc=SLAB)
    else:
        atoms = sphere_gas(200, 0.1, seed=11, pbc=SLAB)
    dyn = EventDrivenDynamics(atoms, 1.0, restitution=1.0, progress=False)
    e0 = dyn._energy_of_engine()
    p0 = atoms.get_momenta().sum(axis=0)
    total = 0
    while total < 100_000:
        dyn.run_until(collisions=dyn.collisions + 20_000)
        total = dyn.collisions + dyn.statistics()["wall_collisions"]
    assert dyn.statistics()["wall_collisions"] > 2000
    assert abs(dyn._energy_of_engine() / e0 - 1.0) < 1e-11
    p1 = atoms.get_momenta().sum(axis=0)
    scale = np.sqrt(2.0 * e0 * atoms.get_masses().sum())
    assert np.all(np.abs((p1 - p0)[:2]) < 1e-12 * scale)
    assert reach_outside(atoms) < 1e-12 * atoms.cell[2, 2]


# ---------------------------------------------------------------------------------------
# thermal walls


SEEDS = 6


def _thermal_profile(kind, seed, temperature):
    if kind == "needles":
        atoms = needle_gas(200, 0.3, seed=seed, pbc=SLAB, temperature=1.0)
        relax, samples, dt = 200.0, 300, 1.0
    else:
        atoms = sphere_gas(300, 0.05, seed=seed, pbc=SLAB, temperature=1.0)
        relax, samples, dt = 200.0, 300, 1.0
    walls = {"z": (ThermalWall(temperature, seed=2 * seed),
                   ThermalWall(temperature, seed=2 * seed + 1))}
    dyn = EventDrivenDynamics(atoms, relax, restitution=1.0, walls=walls, progress=False)
    dyn.run(1)
    dyn.dt = dt
    profile = WallProfiles.live(atoms, axis="z", bins=8)
    dyn.attach(profile, interval=1)
    dyn.run(samples)
    return profile.results


@pytest.mark.parametrize("kind", ["spheres", "needles"])
def test_thermal_walls_at_one_temperature_make_it_everywhere(kind):
    """An elastic gas started at T = 1 between two thermal walls at T_w = 2 reaches
    T_w in every one of 8 slabs: the pooled slab temperatures of 6 independent runs
    (seeds, 300 samples each) average to T_w within 4 standard errors of that mean (the
    spread of the runs over sqrt(6), pooled over the slabs), and the whole profile is
    flat: chi^2 of the
    8 slabs against T_w
    under the 99.9% point of chi^2 with 8 degrees of freedom (26.1). Needles' rotational
    temperature too. The standard errors are below 3%, so a wall draw off by 10% in
    temperature would fail."""
    t_wall = 2.0
    runs = [_thermal_profile(kind, seed, t_wall) for seed in range(SEEDS)]
    for name in (["temperature_mean", "rot_temperature_mean"] if kind == "needles"
                 else ["temperature_mean"]):
        values = np.array([getattr(r, name) for r in runs])
        mean = values.mean(axis=0)
        # the runs' spread pooled over the slabs (which hold the same number of particles
        # on average, and so the same variance): 8 x 5 degrees of freedom, where one
        # slab's own 5 would make a 4-sigma test fail by chance in one run of ten
        err = math.sqrt(np.mean(values.var(axis=0, ddof=1)) / SEEDS)
        assert err < 0.03 * t_wall, (name, err)
        assert np.all(np.abs(mean - t_wall) < 4.0 * err), (name, mean, err)
        assert np.sum(((mean - t_wall) / err) ** 2) < 26.1, (name, mean, err)
    assert np.all(runs[0].counts.sum(axis=1) == (200 if kind == "needles" else 300))


# ---------------------------------------------------------------------------------------
# profiles


def test_wall_profiles_live_and_on_frames_agree():
    """The live observer and the analysis of the same frames give the same profiles,
    and the slab counts add up to N."""
    atoms = sphere_gas(100, 0.1, seed=3, pbc=SLAB, rot_temperature=1.0)
    frames = []
    dyn = EventDrivenDynamics(atoms, 0.5, restitution=0.9, tangential_restitution=0.2,
                              walls=ThermalWall(1.5, seed=1), progress=False)
    live = WallProfiles.live(atoms, bins=5)
    dyn.attach(live, interval=1)
    dyn.attach(lambda: frames.append(atoms.copy()), interval=1)
    dyn.run(6)
    off = WallProfiles(frames, axis="z", bins=5).run().results
    on = live.results
    assert np.all(on.counts.sum(axis=1) == 100)
    np.testing.assert_allclose(on.counts, off.counts)
    np.testing.assert_allclose(on.temperature_mean, off.temperature_mean, rtol=1e-12)
    np.testing.assert_allclose(on.rot_temperature_mean, off.rot_temperature_mean,
                               rtol=1e-12)
    slab = atoms.get_volume() / 5
    np.testing.assert_allclose(on.density, on.counts / slab)


# ---------------------------------------------------------------------------------------
# bad input


@pytest.fixture
def slab_spheres():
    return sphere_gas(32, 0.1, seed=0, pbc=SLAB)


@pytest.mark.parametrize("walls, match", [
    ({"x-": Wall()}, r"walls\['x-'\].*periodic along x"),
    ({"z": (Wall(), Wall(), Wall())}, r"walls\['z'\].*pair"),
    ({"top": Wall()}, r"walls: unknown face 'top'"),
    ({"z": Wall(), "z+": Wall(0.5)}, r"walls: the face z\+ is given twice"),
    ({"z": 0.5}, r"walls\['z'\] must be a Wall"),
    ("hard", r"walls must be"),
])
def test_bad_walls_argument(slab_spheres, walls, match, tmp_path):
    path = tmp_path / "never.extxyz"
    with pytest.raises(ValueError, match=match):
        EventDrivenDynamics(slab_spheres, 0.1, restitution=0.9, walls=walls,
                            trajectory=path)
    assert not path.exists()


def test_walls_on_a_periodic_scene_refused():
    atoms = sphere_gas(32, 0.1, seed=0)
    with pytest.raises(ValueError, match=r"walls=.*periodic in every direction"):
        EventDrivenDynamics(atoms, 0.1, restitution=0.9, walls=Wall())


@pytest.mark.parametrize("make, match", [
    (lambda: Wall(1.5), r"restitution must be in \[0, 1\], got 1.5"),
    (lambda: Wall(math.nan), r"restitution"),
    (lambda: Wall("1"), r"restitution must be a number"),
    (lambda: ThermalWall(-1.0), r"temperature must be positive and finite, got -1.0"),
    (lambda: ThermalWall(math.inf), r"temperature"),
    (lambda: ThermalWall(1.0, seed=-3), r"seed"),
])
def test_bad_wall_objects(make, match):
    with pytest.raises(ValueError, match=match):
        make()


def test_particle_beyond_a_wall_refused(slab_spheres):
    slab_spheres.positions[3, 2] = 0.2  # radius 0.5: reaches below z = 0
    with pytest.raises(ValueError, match=r"positions: sphere 3 reaches from z = -0.3"):
        EventDrivenDynamics(slab_spheres, 0.1, restitution=0.9)


def test_builders_refuse_bad_pbc_and_crowded_walls():
    with pytest.raises(ValueError, match="pbc must be"):
        sphere_gas(32, 0.1, pbc=(True, False))
    with pytest.raises(ValueError, match="pbc must be"):
        needle_gas(32, 0.5, pbc="z")
    with pytest.raises(ValueError, match=r"packing_fraction 0.4 is too high for walls"):
        sphere_gas(64, 0.4, pbc=SLAB)


def test_builders_put_everything_inside():
    atoms = needle_gas(300, 2.0, seed=1, pbc=(False, False, False))
    a, b = tips(atoms)
    for k in range(3):
        assert min(a[:, k].min(), b[:, k].min()) >= 0.0
        assert max(a[:, k].max(), b[:, k].max()) <= atoms.cell[k, k]
    spheres = sphere_gas(300, 0.2, seed=1, pbc=(True, False, False))
    r = 0.5
    for k in (1, 2):
        assert spheres.positions[:, k].min() >= r
        assert spheres.positions[:, k].max() <= spheres.cell[k, k] - r
    assert reach_outside(spheres) == 0.0


# ---------------------------------------------------------------------------------------
# frames and resuming


def _walled_run(path):
    """100 elastic spheres between a thermal wall (T = 2) below and an inelastic hard
    wall above, with a restitution no short format keeps, frames 1 time unit apart
    (5 with the start)."""
    atoms = sphere_gas(100, 0.05, seed=12, pbc=SLAB)
    walls = {"z": (ThermalWall(2.0, seed=5), Wall(0.123456789))}
    dyn = EventDrivenDynamics(atoms, 1.0, restitution=1.0, walls=walls, trajectory=path,
                              progress=False)
    dyn.run(4)
    dyn.close()
    return dyn, atoms


def test_a_walled_run_resumes_with_its_walls(tmp_path):
    """A frame read back from the trajectory rebuilds the walls without ``walls=``: the
    same faces, restitution to the last bit, temperature, and the thermal wall's stream
    where the run had it (``walls_rng``), so the resumed run draws what the
    uninterrupted one drew.

    What holds is not bit-identity: the resumed engine predicts every event afresh from
    the frame, and a contact time computed from the synchronised state differs in the
    last bits from the one the uninterrupted run predicted earlier. Over the 2 time
    units resumed (about 80 pair and 25 wall collisions) that round-off grows by the
    chaos of hard spheres to 4e-14 in the positions and 7e-14 in the velocities
    (measured; 3e-13 and 5e-13 for seeds 13 and 14), while the elastic walls the frame
    gave before moved particles by 10 and velocities by 5: positions and velocities are
    compared to 1e-8. The same collisions are counted and the thermal wall's stream
    ends where the uninterrupted run's does (the same number of draws). Two resumes of
    one frame are bit-identical."""
    from ase.io import read

    path = tmp_path / "walled.extxyz"
    dyn, end = _walled_run(path)
    assert end.info["walls"] == "z-:thermal(T=2) z+:wall(e=0.123456789)"
    assert len(end.info["walls_rng"]) == 96
    frames = read(path, index=":")
    assert len(frames) == 5
    start = frames[2].copy()
    frame = frames[2]
    resumed = EventDrivenDynamics(frame, 1.0, restitution=1.0, progress=False)
    assert resumed.walls[4] == ThermalWall(2.0)  # the record, without the seed
    assert resumed.walls[5] == Wall(0.123456789)
    assert resumed.walls[:4] == (None,) * 4
    for name in ("kind", "restitution", "temperature"):
        np.testing.assert_array_equal(getattr(resumed.boundary, name),
                                      getattr(dyn.boundary, name))
    np.testing.assert_array_equal(resumed.boundary.rng, _rng_of(start))
    resumed.run(2)
    assert resumed.statistics()["wall_collisions"] > 10
    assert resumed.collisions == end.info["collisions"]
    assert frame.info["walls_rng"] == end.info["walls_rng"]  # the same draws, in order
    np.testing.assert_allclose(frame.positions, end.positions, rtol=0, atol=1e-8)
    np.testing.assert_allclose(frame.get_velocities(), end.get_velocities(), rtol=0,
                               atol=1e-8)
    twice = start.copy()  # a second resume from the frame: the first, bit for bit
    EventDrivenDynamics(twice, 1.0, restitution=1.0, progress=False).run(2)
    assert np.array_equal(twice.positions, frame.positions)
    assert np.array_equal(twice.get_momenta(), frame.get_momenta())

    # given walls= the same walls without seeds go on with the stream too; a seed of its
    # own starts another
    same = EventDrivenDynamics(start.copy(), 1.0, restitution=1.0, progress=False,
                               walls={"z": (ThermalWall(2.0), Wall(0.123456789))})
    np.testing.assert_array_equal(same.boundary.rng, _rng_of(start))
    other = EventDrivenDynamics(start.copy(), 1.0, restitution=1.0, progress=False,
                                walls={"z": (ThermalWall(2.0, seed=6), Wall(0.123456789))})
    assert not np.array_equal(other.boundary.rng, _rng_of(start))


def _rng_of(frame):
    from ase_needles.walls import rng_from_text

    return rng_from_text(frame.info["walls_rng"])


def test_a_frame_whose_walls_contradict_its_pbc_is_refused(tmp_path):
    """A walled frame made periodic along z, or a record that is not one, is refused
    naming ``atoms.info['walls']``, before any work; removing the record runs it as
    the new scene it is."""
    path = tmp_path / "walled.extxyz"
    _, end = _walled_run(path)
    periodic = end.copy()
    periodic.pbc = True
    with pytest.raises(ValueError, match=r"atoms.info\['walls'\].*contradicts atoms.pbc"):
        EventDrivenDynamics(periodic, 0.5, restitution=1.0)
    bad = end.copy()
    bad.info["walls"] = "z-:sticky z+:wall(e=1)"
    with pytest.raises(ValueError, match=r"atoms.info\['walls'\]: 'z-:sticky'"):
        EventDrivenDynamics(bad, 0.5, restitution=1.0)
    bad.info["walls"] = "z-:wall(e=1.5) z+:wall(e=1)"
    with pytest.raises(ValueError, match=r"atoms.info\['walls'\].*restitution"):
        EventDrivenDynamics(bad, 0.5, restitution=1.0)
    bad.info["walls"] = "z-:thermal(T=2) z+:wall(e=1)"
    bad.info["walls_rng"] = "00ff"
    with pytest.raises(ValueError, match=r"atoms.info\['walls_rng'\]"):
        EventDrivenDynamics(bad, 0.5, restitution=1.0)
    del periodic.info["walls"], periodic.info["walls_rng"]
    dyn = EventDrivenDynamics(periodic, 0.5, restitution=1.0, progress=False)
    assert dyn.walls == (None,) * 6 and "walls" not in periodic.info

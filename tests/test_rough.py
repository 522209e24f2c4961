"""Rough collisions (tangential restitution ``beta``): the kernels against an independent
solve, conservation laws, the smooth limit, the extremes and the input checks.

``ase_needles/testing/rough_reference.py`` solves ``M J = V' - V`` with the full 3x3 matrix
assembled from the impulse's effect on the contact points, by another route than the
kernels' eigen-decomposition (needles: a 2x2 solve in the plane of the axes; spheres: the
tangent plane as one eigenspace).
"""

import math

import numpy as np
import pytest

from ase_needles import EventDrivenDynamics, io, laws, needle_gas, sphere_gas
from ase_needles import engine as eng
from ase_needles.analysis import Temperatures, temperatures
from ase_needles.models import detect
from ase_needles.models import needle_kernels as nk
from ase_needles.models import sphere_kernels as sk
from ase_needles.testing import rough_reference as ref
from ase_needles.testing.twobody import (
    apply_rule,
    needle_pair,
    random_perpendicular,
    random_unit,
    tup,
)

X, Z = (1.0, 0.0, 0.0), (0.0, 0.0, 1.0)


def random_needle_contact(rng):
    """Two needles touching at a random point of both rods, random motion, masses and
    inertias (``k`` from 2 to 20)."""
    u1, u2 = random_unit(rng), random_unit(rng)
    s1, s2 = rng.uniform(-0.5, 0.5, size=2)
    point = rng.uniform(-1, 1, size=3)
    m1, m2 = rng.uniform(0.5, 2.0, size=2)
    k1, k2 = rng.uniform(2.0, 20.0, size=2)
    return dict(r1=point - s1 * u1, r2=point - s2 * u2, u1=u1, u2=u2,
                v1=rng.normal(size=3), v2=rng.normal(size=3),
                w1=random_perpendicular(rng, u1, 3.0), w2=random_perpendicular(rng, u2, 3.0),
                m1=m1, m2=m2, i1=m1 / (2 * k1), i2=m2 / (2 * k2))


def needle_kernel(c, e, beta):
    """The model's rough rule (``models.needles._collide_rough``) on a contact dict."""
    args = (tup(c["r1"] - c["r2"]), tup(c["v1"]), tup(c["v2"]), tup(c["u1"]),
            tup(c["u2"]), tup(c["w1"]), tup(c["w2"]), c["m1"], c["m2"], c["i1"], c["i2"])
    n, s1, s2, rel, vn, eff = nk.contact_frame(*args)
    j, loss = nk.rough_impulse(n, s1, s2, rel, vn, eff, tup(c["u1"]), tup(c["u2"]),
                               c["m1"], c["m2"], c["i1"], c["i2"], e, beta)
    out = nk.apply_impulse(j, s1, s2, tup(c["v1"]), tup(c["v2"]), tup(c["u1"]),
                           tup(c["u2"]), tup(c["w1"]), tup(c["w2"]), c["m1"], c["m2"],
                           c["i1"], c["i2"])
    return [np.array(x) for x in out], loss, vn


def random_sphere_contact(rng):
    n = random_unit(rng)
    d1, d2 = rng.uniform(0.5, 2.0, size=2)
    m1, m2 = rng.uniform(0.5, 2.0, size=2)
    q1, q2 = rng.uniform(0.05, 1 / 6, size=2)  # inertia / (m sigma^2), up to a shell
    r2 = rng.uniform(-1, 1, size=3)
    return dict(r1=r2 + 0.5 * (d1 + d2) * n, r2=r2, v1=rng.normal(size=3),
                v2=rng.normal(size=3), w1=rng.normal(size=3) * 3, w2=rng.normal(size=3) * 3,
                m1=m1, m2=m2, i1=q1 * m1 * d1**2, i2=q2 * m2 * d2**2, d1=d1, d2=d2)


def sphere_kernel(c, e, beta):
    n, rel = sk.rough_contact(tup(c["r1"] - c["r2"]), tup(c["v1"]), tup(c["v2"]),
                              tup(c["w1"]), tup(c["w2"]), c["d1"], c["d2"])
    j, vn, loss = sk.rough_impulse(n, rel, c["m1"], c["m2"], c["i1"], c["i2"], c["d1"],
                                   c["d2"], e, beta)
    out = sk.apply_rough_impulse(j, n, tup(c["v1"]), tup(c["v2"]), tup(c["w1"]),
                                 tup(c["w2"]), c["m1"], c["m2"], c["i1"], c["i2"], c["d1"],
                                 c["d2"])
    return [np.array(x) for x in out], loss, vn


CASES = [(e, beta) for e in (0.0, 0.5, 0.8, 1.0) for beta in (-1.0, -0.5, 0.0, 0.7, 1.0)]


@pytest.mark.parametrize("model", ["needles", "spheres"])
def test_kernel_against_independent_solve(model):
    """200 random contacts per (e, beta): the kernel's velocities and spins agree with
    the 3x3 solve to round-off, its loss is the energy change, and linear and angular
    momentum (orbital plus spin, about the origin) are conserved to round-off."""
    rng = np.random.default_rng(13)
    make, kernel, solve = ((random_needle_contact, needle_kernel, ref.needle_rough)
                           if model == "needles" else
                           (random_sphere_contact, sphere_kernel, ref.sphere_rough))
    for e, beta in CASES:
        for _ in range(200):
            c = make(rng)
            got, loss, _ = kernel(c, e, beta)
            want = solve(c, e, beta)
            scale = max(np.abs(np.hstack([c["v1"], c["v2"], c["w1"], c["w2"]])).max(), 1.0)
            for g, w in zip(got, want, strict=True):
                np.testing.assert_allclose(g, w, rtol=0, atol=1e-12 * scale)
            before = (c["v1"], c["v2"], c["w1"], c["w2"])
            e0, e1 = ref.energy(c, *before), ref.energy(c, *got)
            assert e0 - e1 == pytest.approx(loss, rel=1e-9, abs=1e-13 * e0)
            assert loss >= -1e-14 * e0
            np.testing.assert_allclose(c["m1"] * got[0] + c["m2"] * got[1],
                                       c["m1"] * c["v1"] + c["m2"] * c["v2"],
                                       rtol=0, atol=1e-13 * scale)
            np.testing.assert_allclose(ref.angular_momentum(c, *got),
                                       ref.angular_momentum(c, *before),
                                       rtol=0, atol=1e-12 * scale)


@pytest.mark.parametrize("model", ["needles", "spheres"])
def test_rule_reverses_the_contact_velocity_as_asked(model):
    """After the kernel, the contact points' relative velocity is ``-e Vn n - beta Vt``
    (the definition of the two coefficients), worked out from the new velocities."""
    rng = np.random.default_rng(5)
    for e, beta in CASES:
        c = random_needle_contact(rng) if model == "needles" else random_sphere_contact(rng)
        got, _, _ = (needle_kernel if model == "needles" else sphere_kernel)(c, e, beta)
        if model == "needles":
            s = ref.needle_contact(c["r1"], c["r2"], c["u1"], c["u2"])
            arm1, arm2 = s[0] * c["u1"], s[1] * c["u2"]
            n = np.cross(c["u1"], c["u2"])
        else:
            n = c["r1"] - c["r2"]
            n = n / np.linalg.norm(n)
            arm1, arm2 = -0.5 * c["d1"] * n, 0.5 * c["d2"] * n
        n = n / np.linalg.norm(n)

        def vrel(v1, v2, w1, w2, arm1=arm1, arm2=arm2):
            return v1 + np.cross(w1, arm1) - v2 - np.cross(w2, arm2)

        v0 = vrel(c["v1"], c["v2"], c["w1"], c["w2"])
        v1 = vrel(*got)
        vn = v0 @ n
        np.testing.assert_allclose(v1, -e * vn * n - beta * (v0 - vn * n), atol=1e-11)


def test_smooth_limit_of_the_rough_kernel_is_the_smooth_kernel():
    """``beta = -1`` in the rough needle kernel gives the smooth kernel's result."""
    rng = np.random.default_rng(2)
    for _ in range(200):
        c = random_needle_contact(rng)
        e = float(rng.uniform())
        got, loss, _ = needle_kernel(c, e, -1.0)
        (_, _, _, _, vn, eff), smooth = apply_rule(c, e)
        for g, w in zip(got, smooth, strict=True):
            np.testing.assert_allclose(g, w, rtol=1e-15, atol=1e-15)
        assert loss == pytest.approx(0.5 * (1 - e * e) * vn * vn / eff, rel=1e-14)


@pytest.mark.parametrize("angle", [1e-6, 1e-10, 1e-14])
def test_nearly_parallel_rough_contact(angle):
    """Axes at ``angle`` meeting at ``s1 = 0.3, s2 = -0.2``, built exactly in binary
    (``u1 = x``, ``u2 = (cos, sin, 0)``: the normal is z). The tangential solve is as well
    conditioned as for crossed axes (``det M >= mu^2``) and the contact parameters keep
    full relative precision (``closest_points``), so the kernel agrees with the
    independent solve given the exact ``s`` and ``n``, and a perfectly rough elastic
    collision keeps the energy."""
    u1 = np.array(X)
    u2 = np.array([math.cos(angle), math.sin(angle), 0.0])
    c = dict(r1=-0.3 * u1, r2=0.2 * u2, u1=u1, u2=u2, v1=np.array([0.3, -0.2, -1.0]),
             v2=np.array([-0.1, 0.4, 0.5]), w1=np.array([0.0, 1.5, -0.7]),
             w2=np.array([0.0, 0.0, 2.0]) + np.array([-2e-3 * angle, 2e-3, 0.0]),
             m1=1.0, m2=1.3, i1=1 / 12, i2=1.3 / 20)
    c["w2"] -= (c["w2"] @ u2) * u2
    got, loss, _ = needle_kernel(c, 1.0, 1.0)
    want = ref.needle_rough(c, 1.0, 1.0, s=(0.3, -0.2), n=np.array(Z))
    for g, w in zip(got, want, strict=True):
        np.testing.assert_allclose(g, w, rtol=0, atol=1e-12)
    before = ref.energy(c, c["v1"], c["v2"], c["w1"], c["w2"])
    assert ref.energy(c, *got) == pytest.approx(before, rel=1e-14)
    assert abs(loss) < 1e-14


@pytest.mark.parametrize("angle", [1e-9, 1e-14])
def test_nearly_parallel_rough_needles_in_the_engine(angle):
    """Needle 2 falls onto needle 1 at the angle while needle 1 slides along its axis,
    through the whole engine at ``e = 1, beta = 1``: the lines meet at t = 0.5 at
    ``s1 = 0.1``, ``s2 = 0.2``; the sliding turns into spin, energy and momentum hold
    to round-off."""
    u2 = (math.cos(angle), math.sin(angle), 0.0)
    r2 = (0.25 - 0.2 * u2[0], -0.2 * u2[1], 0.5)
    atoms = needle_pair((0, 0, 0), r2, X, u2, v1=(0.3, 0.0, 0.0), v2=(0.0, 0.0, -1.0))
    dyn = EventDrivenDynamics(atoms, 0.1, restitution=1.0, tangential_restitution=1.0,
                              progress=False)
    e0 = _energy(atoms)
    p0 = atoms.get_momenta().sum(0)
    dyn.run_until(collisions=1)
    assert dyn.get_time() == pytest.approx(0.5, rel=1e-12)
    assert _energy(atoms) == pytest.approx(e0, rel=1e-13)
    np.testing.assert_allclose(atoms.get_momenta().sum(0), p0, atol=1e-14)
    assert np.abs(atoms.arrays["angular_velocity"]).max() > 0.1


def _energy(atoms):
    model = detect(atoms)
    return sum(model.energies(atoms.get_masses(), atoms.get_velocities(),
                              {k: atoms.arrays[k] for k in model.arrays}))


# ---------------------------------------------------------------------------------------
# runs


def _scene(model, n, seed, *, density=0.72, packing_fraction=0.2, rot_temperature=1.0):
    """A needle gas, or a gas of spinning spheres (``model`` ``"spheres"``)."""
    if model == "needles":
        return needle_gas(n, density, seed=seed)
    return sphere_gas(n, packing_fraction, seed=seed, rot_temperature=rot_temperature)


def _assert_momentum_kept(atoms, e0):
    """Total momentum still zero, to round-off of the particles' momenta."""
    speed = math.sqrt(2 * e0 / atoms.get_masses().sum())
    assert np.abs(atoms.get_momenta().sum(0)).max() <= 1e-12 * speed * len(atoms)


def _rough_run(atoms, e, beta):
    return atoms, _energy(atoms), EventDrivenDynamics(
        atoms, 1.0, restitution=e, tangential_restitution=beta, progress=False)


@pytest.mark.slow
@pytest.mark.parametrize("model", ["needles", "spheres"])
def test_perfectly_rough_elastic_run_conserves_energy(model):
    """``e = 1, beta = +1`` over 10^5 collisions: energy to 1e-12, momentum to round-off."""
    atoms, e0, dyn = _rough_run(_scene(model, 400, 7, rot_temperature=0.3), 1.0, 1.0)
    dyn.run_until(collisions=100_000)
    assert dyn.collisions == 100_000
    assert abs(_energy(atoms) - e0) <= 1e-12 * e0
    _assert_momentum_kept(atoms, e0)
    t_tr, t_rot = temperatures(atoms)
    assert 0.5 < t_tr / t_rot < 2.0  # the energy goes round both ways


@pytest.mark.parametrize("model", ["needles", "spheres"])
def test_inelastic_rough_run_keeps_momentum_and_loses_energy(model):
    atoms, e0, dyn = _rough_run(_scene(model, 300, 3, density=0.5), 0.8, 0.3)
    tracked = []
    dyn.attach(lambda: tracked.append(_energy(atoms)))
    dyn.run_until(collisions=6000)
    assert _energy(atoms) < 0.5 * e0
    assert all(b <= a * (1 + 1e-12) for a, b in zip(tracked, tracked[1:], strict=False))
    _assert_momentum_kept(atoms, e0)
    # the engine's tracked energy (initial energy minus every collision's loss) is exact
    assert dyn.engine.settings["energy"] == pytest.approx(_energy(atoms), rel=1e-10)


def _engine_run(atoms, law, collisions):
    model = detect(atoms)
    engine = eng.EventEngine(model, atoms.positions, atoms.get_velocities(),
                             atoms.get_masses(), {k: atoms.arrays[k] for k in model.arrays},
                             np.diag(atoms.cell), law=law, collision_time=0.0, graze=1e-9)
    engine.advance(collisions=collisions, max_events=10**7)
    return engine


@pytest.mark.parametrize("model", ["needles", "spheres"])
def test_rough_law_at_beta_minus_one_reproduces_the_smooth_run(model):
    """The rough kernels at ``beta = -1`` (``laws.Rough(e, -1)``, which ``make_law`` never
    builds) follow the smooth kernels' trajectory collision for collision: the same
    events, the states equal to round-off (for spheres the two rules round differently,
    and the gas's chaos amplifies that about tenfold every 300 collisions here: 1e-13
    after 1000)."""
    atoms = _scene(model, 300, 11, packing_fraction=0.3)
    a = _engine_run(atoms, laws.Smooth(0.8), 1000)
    b = _engine_run(atoms, laws.Rough(0.8, -1.0), 1000)
    assert a.counters() == b.counters()
    for name in ("pos", "vel", "angular_velocity"):
        np.testing.assert_allclose(getattr(b.particles, name), getattr(a.particles, name),
                                   rtol=0, atol=1e-11)


def test_spin_of_smooth_spheres_is_inert():
    """Spinning spheres under the smooth law follow the smooth spheres' trajectory exactly
    and keep their spins: smooth collisions act along the line of centres only."""
    atoms = sphere_gas(300, 0.3, seed=4, rot_temperature=1.0)
    plain = atoms.copy()
    del plain.arrays["angular_velocity"]
    del plain.arrays["inertia"]
    a = _engine_run(plain, laws.Smooth(0.9), 4000)
    b = _engine_run(atoms, laws.Smooth(0.9), 4000)
    assert type(a.particles).__name__ == "Spheres"
    assert type(b.particles).__name__ == "SpinningSpheres"
    np.testing.assert_array_equal(a.particles.pos, b.particles.pos)
    np.testing.assert_array_equal(a.particles.vel, b.particles.vel)
    np.testing.assert_array_equal(b.in_caller_order(b.particles.angular_velocity),
                                  atoms.arrays["angular_velocity"])


# ---------------------------------------------------------------------------------------
# scenes, input, files


def test_sphere_gas_with_spin():
    atoms = sphere_gas(200, 0.2, seed=1, temperature=1.5, rot_temperature=0.5, mass=2.0,
                       diameter=0.5)
    np.testing.assert_allclose(atoms.arrays["inertia"], 2.0 * 0.25 / 10)
    t_tr, t_rot = temperatures(atoms)
    assert t_tr == pytest.approx(1.5, rel=1e-12)
    assert t_rot == pytest.approx(0.5, rel=1e-12)
    assert detect(atoms).name == "spinning spheres"
    assert detect(sphere_gas(32, 0.2, seed=1)).name == "spheres"


@pytest.mark.parametrize("beta", [-1.5, 1.0000001, math.nan, math.inf, "0.5", None])
def test_tangential_restitution_out_of_range(beta):
    atoms = needle_gas(20, 0.5, seed=0)
    with pytest.raises(ValueError, match="tangential_restitution"):
        EventDrivenDynamics(atoms, 0.1, restitution=0.8, tangential_restitution=beta)


def test_rough_spheres_need_spin(smooth_spheres_32):
    atoms = smooth_spheres_32
    with pytest.raises(ValueError, match="angular_velocity"):
        EventDrivenDynamics(atoms, 0.1, restitution=0.8, tangential_restitution=0.0)


@pytest.mark.parametrize("change, field", [
    (lambda a: a.arrays["inertia"].__setitem__(2, 0.2), "inertia"),   # beyond a shell
    (lambda a: a.arrays["inertia"].__setitem__(1, -1.0), "inertia"),
    (lambda a: a.arrays["angular_velocity"].__setitem__((0, 1), math.nan), "angular_velocity"),
    (lambda a: a.arrays.pop("inertia"), "inertia"),
])
def test_bad_spinning_sphere_input(change, field, spinning_spheres_32):
    atoms = spinning_spheres_32
    change(atoms)
    with pytest.raises(ValueError, match=field):
        EventDrivenDynamics(atoms, 0.1, restitution=0.8, tangential_restitution=0.0)


@pytest.mark.parametrize("model", ["needles", "spheres"])
def test_rough_run_writes_spin_and_resumes(tmp_path, model):
    """A rough run's frames carry the spin (and the law), the MDAnalysis reader and
    ``Temperatures`` report ``T_rot``, and a run resumed from the file continues the
    uninterrupted one to round-off."""
    def make():
        return _scene(model, 200, 2, density=0.5, rot_temperature=0.2)

    kw = dict(restitution=0.9, tangential_restitution=0.4, progress=False)
    full = make()
    EventDrivenDynamics(full, 0.25, **kw).run(8)
    path = tmp_path / "rough.extxyz"
    first = make()
    EventDrivenDynamics(first, 0.25, trajectory=path, **kw).run(4)
    frame = io.last_frame(path)
    assert frame.info["tangential_restitution"] == 0.4
    np.testing.assert_array_equal(frame.arrays["angular_velocity"],
                                  first.arrays["angular_velocity"])
    EventDrivenDynamics(frame, 0.25, trajectory=path, append_trajectory=True, **kw).run(4)
    np.testing.assert_allclose(frame.positions, full.positions, rtol=0, atol=1e-9)
    np.testing.assert_allclose(frame.arrays["angular_velocity"],
                               full.arrays["angular_velocity"], rtol=0, atol=1e-9)
    frames = io.read_trajectory(path)
    assert len(frames) == 9
    res = Temperatures(str(path)).run().results
    want = np.array([temperatures(f) for f in frames])
    np.testing.assert_allclose(res.T_tr, want[:, 0], rtol=1e-12)
    np.testing.assert_allclose(res.T_rot, want[:, 1], rtol=1e-12)
    assert np.all(np.isfinite(res.T_rot))


def test_frame_records_only_the_law_that_ran():
    """A frame of a rough viscoelastic run carried on under a smooth constant law keeps no
    entry of the old law (``laws.info_keys``)."""
    atoms = needle_gas(30, 0.5, seed=1)
    law = laws.Viscoelastic(0.05)
    EventDrivenDynamics(atoms, 0.1, restitution=law, tangential_restitution=0.5,
                        progress=False).run(1)
    assert atoms.info["restitution"] == "viscoelastic"
    assert atoms.info["tangential_restitution"] == 0.5
    assert "viscoelastic_delta" in atoms.info
    EventDrivenDynamics(atoms, 0.1, restitution=0.9, progress=False).run(1)
    assert atoms.info["restitution"] == 0.9
    assert "tangential_restitution" not in atoms.info
    assert "viscoelastic_delta" not in atoms.info

"""Observables of sheared gases (``ase_needles.rheology``, ``docs/shear.md``) on states
whose answer is known without the code: isotropic axes (the finite-N mean of ``S`` from
the eigenvalue density of the traceless Gaussian ensemble, by quadrature), axes along one
line, a cone of axes about a set director, the Maxwellian's kinetic stress ``n T 1`` with
and without a shear profile, and hand-worked collisional and block sums.

Statistical tolerances are 4 standard errors: of the sample itself where it is a mean of
independent terms, or the analysis's own error where that is what is checked.
"""

import math

import numpy as np
import pytest
from scipy.integrate import dblquad

from ase_needles import needle_gas, sphere_gas
from ase_needles import rheology as rh
from ase_needles.mda import universe_from_atoms


def _unit(v):
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _isotropic(rng, n):
    return _unit(rng.standard_normal((n, 3)))


def _cone(rng, n, director, half_angle):
    """Axes uniform on the cap of half-angle ``half_angle`` about ``director``, each with a
    random sign (a director has none)."""
    c = np.cos(half_angle)
    z = rng.uniform(c, 1.0, n)
    phi = rng.uniform(0, 2 * np.pi, n)
    rxy = np.sqrt(1 - z * z)
    local = np.stack([rxy * np.cos(phi), rxy * np.sin(phi), z], 1)
    d = _unit(director)
    e1 = _unit(np.cross(d, [0.0, 0.0, 1.0]) if abs(d[2]) < 0.9 else np.cross(d, [1.0, 0, 0]))
    e2 = np.cross(d, e1)
    axes = local[:, :1] * e1 + local[:, 1:2] * e2 + local[:, 2:] * d
    return axes * rng.choice([-1.0, 1.0], n)[:, None]


def test_isotropic_order_mean_against_the_eigenvalue_density_and_random_axes():
    """The closed form ``9/(2 sqrt(10 pi N))`` against (i) the mean largest eigenvalue of
    the traceless Gaussian ensemble (off-diagonal variance ``3/20``) integrated by
    ``dblquad`` over the ordered sector ``l1 >= l2 >= l3 = -l1 - l2``, and (ii) 300 sets
    of 2000 random axes."""
    s2 = 3 / 20

    def weight(y, x):
        z = -x - y
        return (x - y) * (y - z) * (x - z) * math.exp(-(x * x + y * y + z * z) / (4 * s2))

    top = 12 * math.sqrt(s2)
    norm = dblquad(weight, 0, top, lambda x: -x / 2, lambda x: x)[0]
    first = dblquad(lambda y, x: x * weight(y, x), 0, top, lambda x: -x / 2, lambda x: x)[0]
    assert rh.isotropic_order_mean(1) == pytest.approx(first / norm, rel=1e-9)

    rng = np.random.default_rng(5)
    n = 2000
    S = np.array([rh.nematic_order(rh.nematic_tensor(_isotropic(rng, n)))[0]
                  for _ in range(300)])
    assert abs(S.mean() - rh.isotropic_order_mean(n)) < 4 * S.std(ddof=1) / math.sqrt(len(S))


def test_axes_along_one_line_give_S_one_and_that_director():
    rng = np.random.default_rng(1)
    for angle, expected in ((30.0, 30.0), (120.0, -60.0), (90.0, 90.0)):
        d = np.array([math.cos(math.radians(angle)), math.sin(math.radians(angle)), 0.0])
        axes = d * rng.choice([-1.0, 1.0], 50)[:, None]
        S, director = rh.nematic_order(rh.nematic_tensor(axes))
        assert S == pytest.approx(1.0, abs=1e-13)
        assert abs(abs(director @ d) - 1) < 1e-13
        assert rh.alignment_angle(director) == pytest.approx(expected, abs=1e-9)
        assert rh.alignment_angle(-director) == pytest.approx(expected, abs=1e-9)
    # flow along x, gradient along z: the angle is taken in the x-z plane
    d = _unit([1.0, 5.0, 1.0])
    assert rh.alignment_angle(d, "x", "z") == pytest.approx(45.0, abs=1e-12)
    assert math.isnan(rh.alignment_angle([0.0, 0.0, 1.0]))


def test_cone_about_a_set_director_gives_its_angle_and_order():
    """Axes uniform in a cone of half-angle 40 degrees about a director at 25 degrees to
    the flow (tilted out of the plane too): ``S = c (1 + c)/2`` with ``c = cos 40``
    (``<P2>`` over the cap), the director's angle in the flow-gradient plane from its
    components; within 4 of ``order_statistics``' errors over 12 independent frames."""
    rng = np.random.default_rng(2)
    d = _unit([math.cos(math.radians(25)), math.sin(math.radians(25)), 0.3])
    c = math.cos(math.radians(40))
    Qs = [rh.nematic_tensor(_cone(rng, 5000, d, math.radians(40))) for _ in range(12)]
    stats = rh.order_statistics(Qs)
    assert abs(stats["S"] - c * (1 + c) / 2) < 4 * stats["S_error"]
    assert abs(stats["angle"] - 25.0) < 4 * stats["angle_error"]
    assert 0 < stats["angle_error"] < 0.5 and 0 < stats["S_error"] < 0.005
    assert abs(abs(stats["director"] @ d) - 1) < 1e-3
    # the +-90 seam: a director along the gradient, estimates on both sides of it
    g = rh.order_statistics([rh.nematic_tensor(_cone(rng, 5000, [0.0, 1.0, 0.0], 0.5))
                             for _ in range(8)])
    assert abs(abs(g["angle"]) - 90.0) < 4 * g["angle_error"] and g["angle_error"] < 1


@pytest.mark.filterwarnings("ignore:Reader has no dt")  # the one-frame sphere scene
def test_nematic_order_analysis_of_frames():
    """``NematicOrder`` over ASE frames gives the array functions' numbers per frame, the
    mean over blocks and the isotropic reference."""
    rng = np.random.default_rng(3)
    scene = needle_gas(400, 0.5, seed=0)
    frames = []
    for k in range(6):
        atoms = scene.copy()
        atoms.arrays["axis"] = _cone(rng, 400, [1.0, 1.0, 0.0], 0.6)
        atoms.info["time"] = float(k)
        frames.append(atoms)
    res = rh.NematicOrder(frames, blocks=3).run().results
    for k, atoms in enumerate(frames):
        Q = rh.nematic_tensor(atoms.arrays["axis"])
        assert res.Q[k] == pytest.approx(Q, abs=1e-15)
        assert res.S[k] == pytest.approx(rh.nematic_order(Q)[0], abs=1e-15)
    stats = rh.order_statistics([res.Q[2 * b:2 * b + 2].mean(0) for b in range(3)])
    assert res.S_mean == pytest.approx(stats["S"], abs=1e-15)
    assert res.angle_mean == pytest.approx(stats["angle"], abs=1e-12)
    assert res.angle_error == pytest.approx(stats["angle_error"], rel=1e-12)
    assert abs(res.angle_mean - 45.0) < 4 * res.angle_error
    assert res.isotropic_S == rh.isotropic_order_mean(400)
    with pytest.raises(ValueError, match="axis"):
        rh.NematicOrder(sphere_gas(20, 0.1, seed=0)).run()


def test_kinetic_stress_of_a_maxwellian_is_n_T():
    """``n T 1`` within 4 standard errors of the sample (``sqrt(2) n T/sqrt(N)`` on the
    diagonal, ``n T / sqrt(N)`` off it), at ``T = 1.3``, ``m = 2``; with a shear profile
    ``a (y - L_y/2)`` added to the velocities, ``shear_rate`` removes it again, from
    wrapped or unwrapped positions."""
    rng = np.random.default_rng(4)
    N, T, m, L = 200_000, 1.3, 2.0, np.array([3.0, 5.0, 4.0])
    v = rng.standard_normal((N, 3)) * math.sqrt(T / m)
    masses = np.full(N, m)
    volume = float(np.prod(L))
    n = N / volume
    se = n * T / math.sqrt(N) * np.where(np.eye(3) > 0, math.sqrt(2), 1.0)
    P = rh.kinetic_stress(masses, v, volume)
    assert np.all(np.abs(P - n * T * np.eye(3)) < 4 * se)
    positions = rng.uniform(0, 1, (N, 3)) * L
    a = 0.8
    sheared = v.copy()
    sheared[:, 0] += a * (positions[:, 1] - L[1] / 2)
    lattice = np.diag(L)
    unwrapped = positions + rng.integers(-3, 4, (N, 3)) * L
    for pos in (positions, unwrapped):
        Ps = rh.kinetic_stress(masses, sheared, volume, positions=pos, lattice=lattice,
                               shear_rate=a)
        assert Ps == pytest.approx(P, rel=1e-12, abs=1e-12)
    # left in, the profile adds n m a^2 <(y - L/2)^2> = n m a^2 L_y^2 / 12 to P_xx
    raw = rh.kinetic_stress(masses, sheared, volume)
    assert abs(raw[0, 0] - P[0, 0] - n * m * a * a * L[1] ** 2 / 12) < 4 * (
        n * m * a * a * L[1] ** 2 / 12 * math.sqrt(0.8 / N) + 2 * se[0, 1])


def test_collisional_stress_and_viscosity_by_hand():
    """One head-on collision along x: ``r_ij = (1, 0, 0)``, impulse on ``i`` ``(2, 0, 0)``
    (repulsive): ``P^c_xx = 2 / (V t)`` > 0, nothing else. A shear stress ``P_xy = P_yx =
    -0.3`` at ``a = 0.5`` is ``eta = 0.6``; at ``a = -0.5`` the same tensor is ``-0.6``."""
    W = np.outer([1.0, 0, 0], [2.0, 0, 0])
    P = rh.collisional_stress(W.ravel(), volume=4.0, duration=0.5)
    assert P == pytest.approx(np.diag([1.0, 0, 0]), abs=0)
    S = np.zeros((3, 3))
    S[0, 1] = S[1, 0] = -0.3
    assert rh.shear_viscosity(S, 0.5) == pytest.approx(0.6, rel=1e-15)
    assert rh.shear_viscosity(S, -0.5) == pytest.approx(-0.6, rel=1e-15)
    assert rh.shear_viscosity(np.stack([S, 2 * S]), 0.5) == pytest.approx([0.6, 1.2])
    mean, error, means = rh.block_average(np.arange(1.0, 11.0), 2)
    assert (mean, error) == pytest.approx((5.5, 2.5), rel=1e-15)  # blocks 3 and 8
    assert means == pytest.approx([3.0, 8.0])
    assert rh.block_average(np.arange(11.0), 2)[2] == pytest.approx([3.0, 8.0])  # drops 0


def test_stress_tensor_analysis_with_shear_and_a_virial():
    """``StressTensor`` on frames that carry ``shear_rate`` and a running
    ``collision_virial`` growing by ``W`` per unit time: the collisional part is ``W/V``
    from the second frame on, the kinetic part ``kinetic_stress`` of the peculiar
    velocities, and the viscosity ``-(P_xy + P_yx)/(2 a)`` of the block means."""
    a = 0.25
    W = np.array([[3.0, -1.5, 0], [-0.5, 2.0, 0], [0, 0, 1.0]])
    scene = sphere_gas(300, 0.1, seed=0)
    rng = np.random.default_rng(6)
    frames = []
    for k in range(7):
        atoms = scene.copy()
        atoms.set_velocities(rng.standard_normal((300, 3)))
        y = atoms.positions[:, 1]
        v = atoms.get_velocities()
        v[:, 0] += a * (y - atoms.cell[1, 1] / 2)
        atoms.set_velocities(v)
        atoms.info.update(time=0.5 * k, shear_rate=a, collision_virial=W.ravel() * 0.5 * k)
        frames.append(atoms)
    res = rh.StressTensor(frames, blocks=3).run().results
    V = frames[0].get_volume()
    assert np.all(np.isnan(res.collisional[0]))
    assert res.collisional[1:] == pytest.approx(np.broadcast_to(W / V, (6, 3, 3)), rel=1e-12)
    for k, atoms in enumerate(frames):
        expect = rh.kinetic_stress(atoms.get_masses(), atoms.get_velocities(), V,
                                   positions=atoms.positions, lattice=atoms.cell[:],
                                   shear_rate=a)
        assert res.kinetic[k] == pytest.approx(expect, rel=1e-5, abs=1e-7)  # float32 r
    means = res.total[1:].reshape(3, 2, 3, 3).mean(1)
    etas = -(means[:, 0, 1] + means[:, 1, 0]) / (2 * a)
    assert res.viscosity == pytest.approx(etas.mean(), rel=1e-12)
    assert res.viscosity_error == pytest.approx(etas.std(ddof=1) / math.sqrt(3), rel=1e-9)
    assert res.shear_rate == a
    with pytest.raises(ValueError, match="whole scene"):
        rh.StressTensor(universe_from_atoms(frames).atoms[:10])


@pytest.mark.parametrize("call, field", [
    (lambda: rh.nematic_tensor(np.zeros((0, 3))), "axes"),
    (lambda: rh.alignment_angle([1, 0, 0], "x", "x"), "different"),
    (lambda: rh.alignment_angle([1, 0, 0], "w"), "flow"),
    (lambda: rh.kinetic_stress([1.0], [[0, 0, 0]], 1.0, shear_rate=1.0), "positions"),
    (lambda: rh.kinetic_stress([1.0], [[0, 0, 0]], 0.0), "volume"),
    (lambda: rh.collisional_stress(np.zeros(9), 1.0, 0.0), "duration"),
    (lambda: rh.shear_viscosity(np.eye(3), 0.0), "shear_rate"),
    (lambda: rh.block_average([1.0], 2), "blocks"),
    (lambda: rh.order_statistics(np.zeros((0, 3, 3))), "Qs"),
    (lambda: rh.isotropic_order_mean(0), "n_axes"),
])
def test_bad_input_names_the_field(call, field):
    with pytest.raises(ValueError, match=field):
        call()


# ---------------------------------------------------------------------------------------
# ShearThermostat


def _peculiar(atoms, a):
    u = rh.flow_velocity(atoms.positions, atoms.cell, a)
    return atoms.get_velocities() - u


def test_shear_thermostat_rescales_only_the_peculiar_motion():
    # one call on sheared, spinning needles far from T = 2: the peculiar velocities (about
    # the flow) become lambda (c - <c>) exactly; the spins W_i + lambda_r (w - W_i), W_i
    # a vector W projected off each axis, W solving sum I W_i = sum I w (computed here by
    # least squares on I P_i W = I w_i, whose normal equations are that condition for
    # equal inertia, P_i being symmetric and idempotent and w_i = P_i w_i), so that the
    # total spin is kept; the temperatures are then the targets, the spins stay
    # perpendicular to the axes, and positions and axes are untouched (all to
    # round-off: 1e-12)
    from ase_needles import EventDrivenDynamics, add_shear_profile

    atoms = needle_gas(100, 2.0, seed=5, temperature=0.7, rot_temperature=1.3)
    a = 0.8
    add_shear_profile(atoms, a)
    atoms.set_velocities(atoms.get_velocities() + [0.05, -0.02, 0.01])  # a drift
    dyn = EventDrivenDynamics(atoms, 0.1, restitution=1.0, shear_rate=a, progress=False)
    c = _peculiar(atoms, a)
    w = atoms.arrays["angular_velocity"].copy()
    axis = atoms.arrays["axis"].copy()
    pos = atoms.positions.copy()
    m, inertia = atoms.get_masses(), atoms.arrays["inertia"]
    e_before = 0.5 * np.sum(m[:, None] * c * c) + 0.5 * np.sum(inertia[:, None] * w * w)
    thermostat = rh.ShearThermostat(dyn, 2.0, rot_temperature=1.5)
    thermostat()
    lam, lam_rot = thermostat.last_factors
    c_new = _peculiar(atoms, a)
    assert np.allclose(c_new, lam * (c - c.mean(axis=0)), rtol=0, atol=1e-12)
    assert np.sum(c_new * c_new) / (3 * len(atoms)) == pytest.approx(2.0, rel=1e-12)
    inertia_ = inertia[:, None, None]
    projector = np.eye(3)[None] - axis[:, :, None] * axis[:, None, :]
    W = np.linalg.lstsq((inertia_ * projector).reshape(-1, 3),
                        (inertia[:, None] * w).ravel(), rcond=None)[0]
    # the fit's W gives the spins' total exactly
    omega = np.einsum("nij,j->ni", projector, W)
    assert np.allclose((inertia[:, None] * omega).sum(0), (inertia[:, None] * w).sum(0),
                       rtol=0, atol=1e-12)
    w_new = atoms.arrays["angular_velocity"]
    assert np.allclose(w_new, omega + lam_rot * (w - omega), rtol=0, atol=1e-12)
    d = w_new - omega
    assert np.sum(inertia[:, None] * d * d) / (2 * len(atoms)) == pytest.approx(1.5,
                                                                               rel=1e-12)
    assert np.max(np.abs(np.sum(w_new * axis, axis=1))) < 1e-12
    assert np.allclose((inertia[:, None] * w_new).sum(0), (inertia[:, None] * w).sum(0),
                       rtol=0, atol=1e-12)
    assert np.array_equal(atoms.positions, pos) and np.array_equal(atoms.arrays["axis"], axis)
    e_after = (0.5 * np.sum(m[:, None] * c_new * c_new)
               + 0.5 * np.sum(inertia[:, None] * w_new * w_new))
    assert thermostat.heat == pytest.approx(e_before - e_after, rel=1e-12)


def test_shear_thermostat_holds_temperature_and_keeps_the_energy_balance():
    # elastic spheres sheared at a = 1 (they heat by about 4 % per time unit at phi = 0.1)
    # with the thermostat attached every 0.05. Across the engine rebuilds it causes the
    # box offset goes on as a L_y t (1e-9) and the energy balance of docs/lees_edwards.md
    # holds with the heat taken out: E_pec(t) - E_pec(0) + heat = -a (int K_xy dt +
    # W_yx), to the trapezoid rule's error (below |jump of K_xy| dt/2 per collision,
    # bounded by 2 T dt/2 as in test_lees_edwards). T is 1 after every call; before it,
    # T has risen by the heating of one interval on average (100 spheres fluctuate about
    # it, either way); without the thermostat the run heats.
    from ase_needles import EventDrivenDynamics, add_shear_profile

    def run(thermostatted):
        atoms = sphere_gas(100, 0.1, seed=11)
        a = 1.0
        add_shear_profile(atoms, a)
        dt = 0.002
        dyn = EventDrivenDynamics(atoms, dt, restitution=1.0, shear_rate=a,
                                  progress=False)
        state = {"integral": 0.0, "t": 0.0, "T_before": []}

        def kxy():
            c = _peculiar(atoms, a)
            return float(np.sum(c[:, 0] * c[:, 1])), float(np.sum(c * c)) / (3 * len(c))

        state["k"] = kxy()[0]
        e0 = 0.5 * np.sum(_peculiar(atoms, a) ** 2)

        def before():
            k, T = kxy()
            t = dyn.get_time()
            state["integral"] += 0.5 * (t - state["t"]) * (state["k"] + k)
            state["k"], state["t"] = k, t
            if dyn.nsteps % 25 == 0 and dyn.nsteps > 0:
                state["T_before"].append(T)

        def after():
            state["k"], T = kxy()
            assert T == pytest.approx(1.0, rel=1e-12)

        dyn.attach(before, interval=1)
        thermostat = rh.ShearThermostat(dyn, 1.0)
        if thermostatted:
            dyn.attach(thermostat, interval=25)
            dyn.attach(after, interval=25)
        dyn.run(1250)
        e1 = 0.5 * np.sum(_peculiar(atoms, a) ** 2)
        ly = atoms.cell[1, 1]
        assert dyn.box_offset == pytest.approx(a * ly * dyn.get_time(), rel=1e-9)
        viscous = -a * (state["integral"] + dyn.collision_virial[1, 0])
        bound = dyn.collisions * 2.0 * 1.1 * dt / 2.0
        gain = e1 - e0 + thermostat.heat
        assert abs(gain - viscous) < bound, (gain, viscous, bound)
        assert bound < 0.1 * viscous
        return e1, thermostat, state["T_before"]

    e1, thermostat, before = run(True)
    assert thermostat.calls == 51 and thermostat.heat > 0
    # heating over one interval: dT/dt = (2/3) a^2 eta / n, eta below 0.4 here (Enskog's
    # 0.22 at phi = 0.1 with room for the fluctuations of 100 spheres)
    rise = 2.0 / 3.0 * 0.4 / (100 / sphere_gas(100, 0.1, seed=11).get_volume()) * 0.05
    before = np.array(before)
    assert 1.0 < before.mean() < 1.0 + rise and before.max() < 1.0 + 2 * rise, (
        before.mean(), before.min(), before.max(), rise)
    e_free, _, _ = run(False)
    assert 2.0 * e_free / 300 > 1.0 + 10 * rise


@pytest.mark.parametrize("kwargs, field", [
    ({"temperature": -1.0}, "temperature must be positive"),
    ({"temperature": math.nan}, "temperature must be positive"),
    ({"temperature": "hot"}, "temperature must be a positive finite number"),
    ({"temperature": 1.0, "rot_temperature": 0.0}, "rot_temperature must be positive"),
])
def test_shear_thermostat_bad_input_names_the_field(kwargs, field):
    from ase_needles import EventDrivenDynamics

    dyn = EventDrivenDynamics(sphere_gas(20, 0.05, seed=1), 0.1, restitution=1.0,
                              shear_rate=0.1, progress=False)
    with pytest.raises(ValueError, match=field):
        rh.ShearThermostat(dyn, **kwargs)
    with pytest.raises(ValueError, match="dyn must be an EventDrivenDynamics"):
        rh.ShearThermostat(object(), 1.0)

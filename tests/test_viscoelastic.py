"""The viscoelastic collision law (``laws.Viscoelastic``): ``e`` of the impact speed.

The series against values worked out by hand and against the viscoelastic contact itself
(``theory.viscoelastic_contact_restitution``), single collisions of spheres and needles
through the engine, the input checks, frames and resumed runs, and the cooling of a gas
of viscoelastic spheres: ``T ~ t^(-5/3)`` at late times and ``T(t)`` against
``theory.viscoelastic_cooling_curve`` (``docs/viscoelastic.md``).
"""

import math
from collections import namedtuple

import numpy as np
import pytest

from ase_needles import EventDrivenDynamics, io, laws, sphere_gas, theory
from ase_needles.analysis import Temperatures, temperatures
from ase_needles.testing.twobody import needle_pair, sphere_pair

V = laws.Viscoelastic
RTOL = 1e-13

# ---------------------------------------------------------------------------------------
# the law


def test_coefficients_are_the_published_ones():
    # Schwager & Poeschel (1998): C1 = 1.15344, C2 = 0.79826, and C2 = 3/5 C1^2
    assert laws.VISCOELASTIC_C1 == pytest.approx(1.15344, abs=1e-5)
    assert laws.VISCOELASTIC_C2 == pytest.approx(0.79826, abs=1e-5)
    assert laws.VISCOELASTIC_E_MIN == pytest.approx(7.0 / 12.0, rel=1e-15)
    assert laws.VISCOELASTIC_X_MAX == pytest.approx(1.0 / (1.2 * 1.1534489), rel=1e-7)


# (delta, g, e): e = 1 - C1 x + C2 x^2, x = delta g^(1/5), with C1 = 1.15344886 and
# C2 = 0.6 C1^2 = 0.79826656, worked out by hand; the last two lie beyond the series'
# minimum at x = 0.7225, where the law holds e = 7/12
HAND = [(0.3, 2.0, 0.6973092717), (0.1, 1.0, 0.8926377796), (0.05, 1e-6, 0.9963690597),
        (1.0, 1e-3, 0.7606339610), (0.5, 7.5, 7.0 / 12.0), (2.0, 1.0, 7.0 / 12.0)]


@pytest.mark.parametrize("delta,g,e", HAND)
def test_series_against_hand_values(delta, g, e):
    assert laws.viscoelastic_restitution(delta, g) == pytest.approx(e, abs=2e-9)
    assert laws.viscoelastic_restitution(delta, -g) == pytest.approx(e, abs=2e-9)
    # the plain function the kernels inline gives the same, for vn < 0 (approach)
    assert laws._viscoelastic_e(V(delta), -g) == laws.viscoelastic_restitution(delta, g)


def test_monotonic_bounded_and_elastic_at_rest():
    g = np.concatenate([[0.0], np.logspace(-12, 8, 4001)])
    for delta in (0.0, 0.05, 0.3, 1.0, 5.0):
        e = laws.viscoelastic_restitution(delta, g)
        assert e[0] == 1.0
        assert np.all(np.diff(e) <= 0.0)
        assert np.all((e >= laws.VISCOELASTIC_E_MIN) & (e <= 1.0))
    # e -> 1 as g -> 0, as 1 - C1 delta g^(1/5)
    assert 1.0 - laws.viscoelastic_restitution(0.3, 1e-10) == pytest.approx(
        laws.VISCOELASTIC_C1 * 0.3 * 1e-2, rel=1e-2)
    # continuous where it is clamped
    x = laws.VISCOELASTIC_X_MAX
    below, above = laws.viscoelastic_restitution(1.0, [(x * (1 - 1e-9)) ** 5,
                                                       (x * (1 + 1e-9)) ** 5])
    assert below == pytest.approx(above, abs=1e-12)


def test_series_is_the_expansion_of_the_viscoelastic_contact():
    """The law's two coefficients from the contact equation itself (integrated), and the
    accuracy the docs state: within 2% up to x = 0.4."""
    for delayed in (True, False):
        e = theory.viscoelastic_contact_restitution(1e-4, delayed_recovery=delayed)
        assert (1.0 - e) / 1e-4 == pytest.approx(laws.VISCOELASTIC_C1, rel=2e-4)
        # the second coefficient, up to the x^(5/2) term of delayed recovery (1% here)
        e = theory.viscoelastic_contact_restitution(1e-3, delayed_recovery=delayed)
        second = (e - 1.0 + laws.VISCOELASTIC_C1 * 1e-3) / 1e-6
        assert second == pytest.approx(laws.VISCOELASTIC_C2, rel=0.02)
    for x in np.linspace(0.02, 0.4, 20):
        exact = theory.viscoelastic_contact_restitution(x)
        assert laws.viscoelastic_restitution(1.0, x**5) == pytest.approx(exact, rel=0.02)


@pytest.mark.parametrize("e,g", [(0.9, 2.0), (0.6, 1e-3), (1.0, 1.0), (7 / 12, 3.0)])
def test_law_from_a_restitution_at_a_speed(e, g):
    law = laws.viscoelastic_law(e, g)
    assert type(law) is V
    assert laws.viscoelastic_restitution(law.delta, g) == pytest.approx(e, abs=1e-7)


@pytest.mark.parametrize("e,g", [(0.5, 1.0), (1.1, 1.0), (0.9, 0.0), (0.9, -1.0),
                                 (0.9, math.inf), ("0.9", 1.0)])
def test_law_from_a_restitution_rejects_what_it_cannot_reach(e, g):
    with pytest.raises(ValueError, match="restitution|speed"):
        laws.viscoelastic_law(e, g)


def test_make_law_and_what_it_reports():
    law = laws.make_law(V(1))
    assert type(law) is V and type(law.delta) is float
    rough = laws.make_law(V(0.2), 0.5)
    assert type(rough) is laws.RoughViscoelastic and rough == (0.2, 0.5)
    assert laws.is_rough(rough) and not laws.is_rough(law)
    assert math.isnan(laws.restitution_of(law)) and math.isnan(laws.restitution_of(rough))
    assert laws.tangential_of(law) == -1.0 and laws.tangential_of(rough) == 0.5
    assert laws.describe(law) == {"restitution": "viscoelastic", "viscoelastic_delta": 1.0}
    assert laws.describe(rough) == {"restitution": "viscoelastic", "viscoelastic_delta": 0.2,
                                    "tangential_restitution": 0.5}
    # numbers keep the constant laws
    assert type(laws.make_law(0.9)) is laws.Smooth
    assert type(laws.make_law(0.9, 0.1)) is laws.Rough
    assert laws.describe(laws.make_law(0.9)) == {"restitution": 0.9}


Other = namedtuple("Other", ["delta"])
BAD = {
    "array": np.array([0.9, 0.8]), "0-d array": np.array(0.9), "list": [0.9],
    "callable": lambda g: 0.9, "string": "0.9", "None": None, "bool": True,
    "tuple": (0.3,), "unknown law": Other(0.3), "Smooth": laws.Smooth(0.9),
    "Rough": laws.Rough(0.9, 0.5), "RoughViscoelastic": laws.RoughViscoelastic(0.3, 0.5),
    "negative delta": V(-0.1), "nan delta": V(math.nan), "inf delta": V(math.inf),
    "string delta": V("0.3"), "array delta": V(np.array([0.3])), "None delta": V(None),
}


@pytest.mark.parametrize("what", list(BAD))
def test_bad_restitution_is_named_before_anything_runs(what):
    atoms = sphere_pair((-0.75, 0, 0), (0.75, 0, 0), v1=(1.0, 0, 0))
    with pytest.raises(ValueError, match="restitution") as info:
        EventDrivenDynamics(atoms, 1.0, restitution=BAD[what])
    message = str(info.value)
    assert "Viscoelastic" in message or "delta" in message, message
    with pytest.raises(ValueError, match="restitution"):
        laws.make_law(BAD[what])


def test_rough_viscoelastic_spheres_need_spin():
    atoms = sphere_pair((-0.75, 0, 0), (0.75, 0, 0), v1=(1.0, 0, 0))
    with pytest.raises(ValueError, match="tangential_restitution"):
        EventDrivenDynamics(atoms, 1.0, restitution=V(0.3), tangential_restitution=0.5)


# ---------------------------------------------------------------------------------------
# single collisions through the engine


@pytest.mark.parametrize("g", [1e-4, 0.7, 2.0, 50.0, 4000.0])
@pytest.mark.parametrize("m1,m2", [(1.0, 1.0), (1.0, 3.0)])
def test_sphere_head_on_collision_gives_e_of_the_impact_speed(g, m1, m2):
    """Head-on pair approaching at ``g``: afterwards ``v1' - v2' = -e(g) (v1 - v2)`` and
    the 1D velocities; at 4000 the law is clamped (``x = 0.3 * 4000**0.2 = 1.58``)."""
    delta = 0.3
    atoms = sphere_pair((-0.75, 0, 0), (0.75, 0, 0), v1=(0.5 * g, 0, 0),
                        v2=(-0.5 * g, 0, 0), mass=(m1, m2))
    dyn = EventDrivenDynamics(atoms, 1.0, restitution=V(delta), collision_time=0.0)
    dyn.run_until(collisions=1)
    assert dyn.get_time() == pytest.approx(0.5 / g, rel=1e-12)
    v = dyn.engine.particles.vel
    e = laws.viscoelastic_restitution(delta, g)
    assert -(v[0, 0] - v[1, 0]) / g == pytest.approx(e, rel=RTOL)
    u1, u2 = 0.5 * g, -0.5 * g
    want1 = ((m1 - e * m2) * u1 + (1 + e) * m2 * u2) / (m1 + m2)
    want2 = ((m2 - e * m1) * u2 + (1 + e) * m1 * u1) / (m1 + m2)
    np.testing.assert_allclose(v, [[want1, 0, 0], [want2, 0, 0]], rtol=0, atol=RTOL * g)
    assert np.all(v[:, 1:] == 0.0)
    lost = 0.5 * (1 - e * e) * g * g / (1 / m1 + 1 / m2)
    assert dyn.initial_energy - atoms.get_kinetic_energy() == pytest.approx(lost, rel=1e-11)


@pytest.mark.parametrize("beta", [-1.0, 0.4])
def test_oblique_spinning_spheres_give_e_and_beta_at_the_contact_point(beta):
    """An off-centre impact of spinning spheres (rough law when ``beta > -1``): the normal
    relative speed of the contact points is reversed with ``e(|V . n|)``, the tangential
    part with ``-beta``."""
    delta, b = 0.4, 0.6
    atoms = sphere_pair((-1.0, 0, 0), (1.0, -b, 0), v1=(0.8, 0, 0), v2=(-0.8, 0, 0))
    atoms.set_array("angular_velocity", np.array([[0, 0, 0.5], [0.2, 0, -1.0]], float))
    atoms.set_array("inertia", np.full(2, 0.1))
    dyn = EventDrivenDynamics(atoms, 1.0, restitution=V(delta), tangential_restitution=beta,
                              collision_time=0.0)
    assert type(dyn.law) is (V if beta == -1.0 else laws.RoughViscoelastic)

    def contact_velocity(v, w, n):
        # unit diameters: the contact point is half a diameter from each centre
        return v[0] - v[1] - 0.5 * np.cross(w[0], n) - 0.5 * np.cross(w[1], n)

    v_before = atoms.get_velocities()
    w_before = atoms.arrays["angular_velocity"].copy()
    dyn.run_until(collisions=1)
    r12 = atoms.positions[0] - atoms.positions[1]
    r12 -= 4.0 * np.round(r12 / 4.0)
    assert np.linalg.norm(r12) == pytest.approx(1.0, rel=1e-12)
    n = r12 / np.linalg.norm(r12)
    after = contact_velocity(atoms.get_velocities(), atoms.arrays["angular_velocity"], n)
    rel = contact_velocity(v_before, w_before, n)
    vn = rel @ n
    assert vn < 0
    e = laws.viscoelastic_restitution(delta, vn)
    assert after @ n == pytest.approx(-e * vn, rel=1e-12)
    np.testing.assert_allclose(after - (after @ n) * n, -beta * (rel - vn * n), rtol=0,
                               atol=1e-12)


@pytest.mark.parametrize("beta", [-1.0, 0.5])
@pytest.mark.parametrize("s1,v", [(0.0, 0.5), (0.4, 0.5), (0.25, 30.0)])
def test_needle_collision_gives_e_of_the_contact_point_speed(s1, v, beta):
    """Crossed needles (as ``test_collision_rule``'s hand-worked case): needle 2 comes up
    at ``v`` under needle 1 and hits it at ``s1`` along needle 1; the contact points'
    normal velocity ``-v`` comes back as ``e(v) v``."""
    delta, inertia = 0.3, 1.0 / 12.0
    atoms = needle_pair((0, 0, 0), (s1, 0, -0.25), (1, 0, 0), (0, 1, 0), v2=(0, 0, v),
                        inertia=inertia)
    dyn = EventDrivenDynamics(atoms, 1.0, restitution=V(delta), tangential_restitution=beta,
                              collision_time=0.0)
    dyn.run_until(collisions=1)
    assert dyn.get_time() == pytest.approx(0.25 / v, rel=1e-12)
    p = dyn.engine.particles
    u1, u2 = p.axis
    w1, w2 = p.angular_velocity
    after = p.vel[0] - p.vel[1] + s1 * np.cross(w1, u1)  # s2 = 0
    e = laws.viscoelastic_restitution(delta, v)
    assert after[2] == pytest.approx(e * v, rel=1e-12)
    np.testing.assert_allclose(after[:2], [0.0, 0.0], rtol=0, atol=1e-12 * v)


# ---------------------------------------------------------------------------------------
# frames and resumed runs


def test_frames_record_the_law_and_a_resumed_run_continues(tmp_path):
    law = V(0.3)
    kw = dict(restitution=law, progress=False)
    full = sphere_gas(200, 0.1, seed=5)
    EventDrivenDynamics(full, 0.5, **kw).run(8)
    path = tmp_path / "visco.extxyz"
    first = sphere_gas(200, 0.1, seed=5)
    with EventDrivenDynamics(first, 0.5, trajectory=path, **kw) as dyn:
        assert math.isnan(dyn.restitution) and math.isnan(dyn.todict()["restitution"])
        dyn.run(4)
    frame = io.last_frame(path)
    assert frame.info["restitution"] == "viscoelastic"
    assert frame.info["viscoelastic_delta"] == 0.3
    # the law comes from the argument, not from the frame
    with EventDrivenDynamics(frame, 0.5, trajectory=path, append_trajectory=True,
                             **kw) as again:
        assert again.law == law and again.get_time() == pytest.approx(2.0)
        again.run(4)
    np.testing.assert_allclose(frame.positions, full.positions, rtol=0, atol=1e-9)
    np.testing.assert_allclose(frame.get_momenta(), full.get_momenta(), rtol=0, atol=1e-9)
    frames = io.read_trajectory(path)
    assert len(frames) == 9
    assert all(f.info["restitution"] == "viscoelastic" for f in frames)
    assert [f.info["time"] for f in frames] == pytest.approx([0.5 * k for k in range(9)])
    # the MDAnalysis reader takes the string in its stride
    res = Temperatures(str(path)).run().results
    np.testing.assert_allclose(res.T_tr, [temperatures(f)[0] for f in frames], rtol=1e-12)
    assert temperatures(frames[-1])[0] < temperatures(frames[0])[0]


# ---------------------------------------------------------------------------------------
# the cooling theory


@pytest.mark.parametrize("T", [1e-12, 1e-3, 1.0, 1e4])
@pytest.mark.parametrize("delta", [0.05, 0.5])
def test_inelasticity_is_the_flux_average_of_one_minus_e_squared(T, delta):
    """The closed form against a quadrature over impact speeds: a Maxwellian gas's
    collisions have normal speeds ``g`` with density ``g exp(-g^2/(2 s^2)) / s^2``,
    ``s^2 = 2T/m``, and each loses ``(1 - e^2) g^2`` in units of ``m_eff / 2``."""
    from scipy.integrate import quad

    mass = 2.0
    s2 = 2.0 * T / mass

    def weight(g):
        return g * math.exp(-g * g / (2 * s2)) / s2

    def loss(g):
        return (1 - laws.viscoelastic_restitution(delta, g) ** 2) * g * g * weight(g)

    top = 40.0 * math.sqrt(s2)
    kink = (laws.VISCOELASTIC_X_MAX / delta) ** 5
    points = [kink] if kink < top else None
    num = quad(loss, 0, top, points=points, limit=400, epsabs=0, epsrel=1e-11)[0]
    den = quad(lambda g: g * g * weight(g), 0, top, epsabs=0, epsrel=1e-12)[0]
    got = theory.viscoelastic_inelasticity(T, delta=delta, mass=mass)
    assert got == pytest.approx(num / den, rel=1e-8)


def test_cooling_curve_solves_its_equation_and_forgets_its_start():
    kw = dict(delta=0.05, packing_fraction=0.05)
    t = np.logspace(-2, 12, 57)
    T = theory.viscoelastic_cooling_curve(t, **kw, T0=2.0)
    assert T[0] == pytest.approx(2.0 + 0.01 * theory.viscoelastic_cooling_rate(2.0, **kw),
                                 rel=1e-4)
    # dT/dt along the curve is the rate (centred differences on the log grid)
    h = 1e-4
    for tk in t[::8]:
        up, down = theory.viscoelastic_cooling_curve([tk * (1 + h), tk * (1 - h)], **kw,
                                                     T0=2.0)
        mid = theory.viscoelastic_cooling_curve(tk, **kw, T0=2.0)
        assert (up - down) / (2 * h * tk) == pytest.approx(
            theory.viscoelastic_cooling_rate(float(mid), **kw), rel=1e-5)
    # late: every start approaches one curve, T ~ t^(-5/3)
    late = theory.viscoelastic_late_temperature(t[-1], **kw)
    other = theory.viscoelastic_cooling_curve(t[-1], **kw, T0=0.1)
    assert T[-1] == pytest.approx(late, rel=0.005)
    assert other == pytest.approx(late, rel=0.005)
    slope = np.log(T[-1] / T[-2]) / np.log(t[-1] / t[-2])
    assert slope == pytest.approx(-5.0 / 3.0, rel=1e-3)


# ---------------------------------------------------------------------------------------
# the cooling of viscoelastic spheres

#: the cooling run: a dilute gas (phi = 0.05, box of 31.5 diameters, far below the size
#: where the homogeneous state clusters) with delta = 0.1 (e = 0.88 at the r.m.s. impact
#: speed of T = 1). A weak law reaches the asymptotic stage sooner than a strong one: the
#: correction to T^(8/5) in dT/dt falls only as T^(1/10), and at delta = 0.1 the theory's
#: local exponent is within 1% of -5/3 from t = 1e3 on (0.3: 3% at t = 1e3-1e4)
COOLING = dict(n=3000, packing_fraction=0.05, delta=0.1, t_end=1e7, window=(1e4, 1e7))
SEEDS = (11, 12, 13)


def cooling_run(seed):
    c = COOLING
    atoms = sphere_gas(c["n"], c["packing_fraction"], seed=seed)
    dyn = EventDrivenDynamics(atoms, 0.1, restitution=V(c["delta"]), progress=False)
    times, temps = [], []

    def sample():
        times.append(dyn.get_time())
        temps.append(temperatures(atoms)[0])

    dyn.attach(sample, 1)
    dyn.run_log(c["t_end"], samples_per_decade=5)
    return np.array(times), np.array(temps), dyn


@pytest.mark.slow
def test_viscoelastic_cooling_exponent_and_curve():
    """``T ~ t^(-5/3)`` at late times, within 5%, and ``T(t)`` along the theory's curve.

    The exponent is the slope of ``log T`` against ``log t`` over the late window, for each
    of three seeds; its error bar is their standard error. The theory's curve is
    integrated from the same ``T0`` and compared sample by sample (seed mean)."""
    c = COOLING
    lo, hi = c["window"]
    slopes, ratios = [], []
    for seed in SEEDS:
        t, temp, dyn = cooling_run(seed)
        assert dyn.statistics()["tc_elastic"] == 0  # no collapse: e -> 1 at low speeds
        late = (t >= lo) & (t <= hi)
        slopes.append(np.polyfit(np.log(t[late]), np.log(temp[late]), 1)[0])
        curve = theory.viscoelastic_cooling_curve(
            t, delta=c["delta"], packing_fraction=c["packing_fraction"], T0=temp[0])
        ratios.append(temp / curve)
    t_late = t[late]
    curve = theory.viscoelastic_cooling_curve(
        t_late, delta=c["delta"], packing_fraction=c["packing_fraction"], T0=temp[0])
    theory_slope = np.polyfit(np.log(t_late), np.log(curve), 1)[0]
    slope, sem = np.mean(slopes), np.std(slopes, ddof=1) / math.sqrt(len(slopes))
    ratio = np.mean(ratios, axis=0)
    print(f"\nlate-time exponent over t = {lo:g}..{hi:g}: {slope:.4f} +- {sem:.4f} "
          f"(seeds {np.round(slopes, 4).tolist()}; theory over the window "
          f"{theory_slope:.4f}, asymptote {-5 / 3:.4f}); T/T_theory from "
          f"{ratio.min():.4f} to {ratio.max():.4f}; {dyn.collisions_per_particle:.0f} "
          "collisions per sphere")
    assert abs(slope / (-5.0 / 3.0) - 1.0) < 0.05
    # and the measured exponent is the theory's over the same window
    assert slope == pytest.approx(theory_slope, abs=max(4 * sem, 0.01))
    assert np.all(np.abs(ratio - 1.0) < 0.04)

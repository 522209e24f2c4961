"""The holes of issue 18 (and issue 15, item 9), each kept closed by a test.

Found by hand (the issue) or by the fuzz suite (``tests/test_fuzz.py``); each test
feeds the input that got through and checks the clear refusal or warning that replaced
it.
"""

import math
import warnings

import numpy as np
import pytest

from ase_needles import EventDrivenDynamics, laws, needle_gas, scene_kind, sphere_gas
from ase_needles.dynamics import LONG_SAMPLE, LongSampleWarning
from ase_needles.errors import InputTypeError


def _refused(atoms, match, **kw):
    kw.setdefault("restitution", 0.8)
    with pytest.raises(ValueError, match=match) as info:
        EventDrivenDynamics(atoms, kw.pop("timestep", 0.5), progress=False, **kw)
    return str(info.value)


def test_overflowing_energy_is_refused():
    """Momenta times 1e300: the kinetic energy is inf (it ran before)."""
    atoms = needle_gas(50, 0.5, seed=1)
    atoms.set_momenta(atoms.get_momenta() * 1e300)
    assert "overflows" in _refused(atoms, "momenta")


def test_velocity_beyond_floating_point_is_refused():
    atoms = sphere_gas(20, 0.1, seed=1)
    m = atoms.get_masses()
    m[3] = 1e-310
    atoms.set_masses(m)
    assert "p/m" in _refused(atoms, "momenta")


def test_long_sample_warns_before_it_starts():
    """Momenta times 1e150 and a timestep of 0.5: 1e150 mean free times in one sample
    (it ran on for ever before). The warning comes before any event (made an error
    here, nothing has moved)."""
    atoms = needle_gas(50, 0.5, seed=1)
    atoms.set_momenta(atoms.get_momenta() * 1e150)
    dyn = EventDrivenDynamics(atoms, 0.5, restitution=0.8, progress=False)
    before = atoms.positions.copy()
    with warnings.catch_warnings():
        warnings.simplefilter("error", LongSampleWarning)
        with pytest.raises(LongSampleWarning, match="events per particle"):
            dyn.run(1)
    assert dyn.collisions == 0 and dyn.get_time() == 0.0
    np.testing.assert_array_equal(atoms.positions, before)


def test_ordinary_samples_do_not_warn():
    """A sample of a few mean free times does not warn (the threshold, LONG_SAMPLE =
    1e6 events per particle, is far from it)."""
    atoms = needle_gas(200, 0.5, seed=1)
    dyn = EventDrivenDynamics(atoms, 2.0, restitution=0.8, progress=False)
    with warnings.catch_warnings():
        warnings.simplefilter("error", LongSampleWarning)
        dyn.run(2)
    assert dyn.collisions > 0 and LONG_SAMPLE == 1e6


def test_long_sample_of_one_particle_warns():
    """One needle never collides, so a cap on collisions does not bound its sample:
    the cell crossings of run_until(time far ahead) are expected instead."""
    atoms = needle_gas(1, 1 / 27, seed=3)
    dyn = EventDrivenDynamics(atoms, 1.0, restitution=0.8, progress=False)
    with warnings.catch_warnings():
        warnings.simplefilter("error", LongSampleWarning)
        with pytest.raises(LongSampleWarning):
            dyn.run_until(1e12, collisions=10)


def test_progress_bar_moves_inside_a_sample(monkeypatch):
    """A single sample (run_until) of many event budgets: the bar advances by fractions
    of the sample as the engine hands back, not only at its end."""
    import ase_needles.dynamics as dynamics

    monkeypatch.setattr(dynamics, "EVENT_BUDGET", 200)
    seen = []

    class Bar(dynamics.tqdm):
        def update(self, n=1):
            seen.append(n)
            return super().update(n)

    monkeypatch.setattr(dynamics, "tqdm", Bar)
    atoms = needle_gas(100, 0.5, seed=2)
    dyn = EventDrivenDynamics(atoms, 1.0, restitution=0.9, progress=True)
    dyn.run_until(collisions=2000)
    inside = [x for x in seen if 0 < x < 1]
    assert len(inside) >= 5
    assert sum(seen) == pytest.approx(1.0)


@pytest.mark.parametrize("value", ["0.8", None, [0.8], np.array([0.8, 0.9]), 1j, True])
def test_restitution_of_the_wrong_type_is_a_type_error(value):
    """"0.8" is in range; its type is wrong: an InputTypeError (a TypeError, and a
    ValueError for old callers) that names the type and what is accepted, not "out of
    range". An array (one e per particle?) says one e holds for every collision."""
    atoms = needle_gas(20, 0.5, seed=0)
    with pytest.raises(TypeError) as info:
        EventDrivenDynamics(atoms, 0.5, restitution=value)
    err = info.value
    assert isinstance(err, InputTypeError) and isinstance(err, ValueError)
    message = str(err)
    assert "restitution" in message and type(value).__name__ in message
    assert "Viscoelastic" in message and "one number in [0, 1]" in message
    assert "got" not in message  # not the out-of-range wording
    if isinstance(value, (list, np.ndarray)):
        assert "one e holds for every collision" in message


@pytest.mark.parametrize("name,value", [("timestep", "0.5"), ("timestep", None),
                                        ("graze", "1e-9"), ("search_horizon", [2.0]),
                                        ("loginterval", 1.5), ("collision_time", b"0"),
                                        ("tangential_restitution", "0.5")])
def test_parameters_of_the_wrong_type(name, value):
    kw = {"timestep": 0.5, "restitution": 0.8, name: value}
    with pytest.raises(InputTypeError, match=name):
        EventDrivenDynamics(needle_gas(20, 0.5, seed=0), progress=False, **kw)


def test_position_far_outside_the_box_is_reported_as_such():
    """A sphere at 1e9 in a box of 5.6: refused as far outside the box (before, it was
    wrapped and reported as an overlap with a neighbour, without a word on why)."""
    atoms = sphere_gas(100, 0.3, seed=1)
    atoms.positions[3] = [1e9, 2.0, 2.0]
    message = _refused(atoms, "positions")
    assert "particle 3" in message and "outside the cell" in message


def test_an_overlap_after_wrapping_says_so():
    """A sphere a whole number of boxes away from a neighbour's place: the overlap
    message says where it was and where it was wrapped to."""
    atoms = sphere_gas(32, 0.2, seed=0)
    side = atoms.cell[0, 0]
    atoms.positions[1] = atoms.positions[0] + [3 * side + 0.5, 0.0, 0.0]
    message = _refused(atoms, "overlap")
    assert "sphere 1 was at" in message and "wrapped to" in message


def test_frame_info_is_checked():
    for key, value, match in [("time", "abc", "time"), ("time", math.nan, "time"),
                              ("collisions", "0.8", "collisions"),
                              ("collisions", -1, "collisions"),
                              ("initial_energy", -1.0, "initial_energy")]:
        atoms = needle_gas(20, 0.5, seed=0)
        atoms.info[key] = value
        _refused(atoms, match)


@pytest.mark.parametrize("name", ["positions", "momenta"])
@pytest.mark.parametrize("dtype", [np.float32, np.int64])
def test_state_arrays_must_be_double(name, dtype):
    """ASE writes a sample back into the existing array: float32 or integers would
    truncate the state at every sample, silently."""
    atoms = needle_gas(20, 0.5, seed=0)
    if name == "momenta":
        atoms.arrays["momenta"] = atoms.get_momenta()
    atoms.arrays[name] = atoms.arrays[name].astype(dtype)
    with pytest.raises(InputTypeError, match=name):
        EventDrivenDynamics(atoms, 0.5, restitution=0.8)


def test_tiny_inertia_of_spinning_spheres_is_refused():
    """Found by the fuzz suite: masses times 1e39 (inertia 1e-40 m sigma^2) made a rough
    collision multiply the energy by 1e42."""
    atoms = sphere_gas(30, 0.01, rot_temperature=1.0, seed=0)
    atoms.set_masses(atoms.get_masses() * 1e39)
    _refused(atoms, "inertia", tangential_restitution=0.5)


def test_huge_box_is_refused():
    """Found by the fuzz suite: spheres in a box 5e30 diameters wide lost their
    positions near the far side (an ulp of the box is 1e15 diameters)."""
    atoms = sphere_gas(30, 0.01, seed=0)
    atoms.set_cell(np.diag(atoms.cell) * 1e6)
    _refused(atoms, "at most")


def test_dilute_scene_cells_are_capped():
    """Found by the fuzz suite: cells one diameter wide in a dilute box numbered V / d^3
    (memory for the volume, not the particles)."""
    from ase_needles.engine import MAX_CELLS_PER_PARTICLE, MIN_CELL_CAP

    atoms = sphere_gas(40, 1e-9, seed=0)  # box 3700 diameters: 5e10 cells of one diameter
    dyn = EventDrivenDynamics(atoms, 1.0, restitution=0.9, progress=False)
    cells = np.prod(dyn.engine.book.ncell)
    assert cells <= max(MAX_CELLS_PER_PARTICLE * 40, MIN_CELL_CAP)
    assert np.all(dyn.engine.book.cell_size >= 1.0)
    dyn.run_until(collisions=1)  # runs (a collision in a box this dilute takes long)


def test_builders_refuse_what_the_engine_cannot_run():
    with pytest.raises(ValueError, match="density"):
        needle_gas(20, 1.5)  # box 2.4 L
    with pytest.raises(ValueError, match="density"):
        needle_gas(20, 1e-300, length=1e300)  # box inf
    with pytest.raises(InputTypeError, match="n must be a positive integer"):
        needle_gas("10", 0.5)
    atoms = sphere_gas(20, 1e-12, seed=0)  # the Monte Carlo's cells capped too
    assert scene_kind(atoms) == "spheres"


# issue 15, item 9


def test_axis_rounded_to_8_digits_gets_a_hint():
    atoms = needle_gas(50, 0.5, seed=1)
    atoms.arrays["axis"] = np.round(atoms.arrays["axis"], 8)
    message = _refused(atoms, "axis")
    assert "renormalise" in message and "ase_needles.io" in message


def test_axis_far_from_unit_gets_no_rounding_hint():
    atoms = needle_gas(50, 0.5, seed=1)
    atoms.arrays["axis"][4] *= 1.001
    assert "renormalise" not in _refused(atoms, "axis")


def test_orientational_order_on_spheres_says_it_needs_needles():
    from ase_needles.analysis import OrientationalOrder

    frames = [sphere_gas(32, 0.2, seed=0)]
    with pytest.raises(ValueError, match="needs needles"):
        OrientationalOrder(frames).run()


def test_viscoelastic_delta_of_the_wrong_type():
    with pytest.raises(InputTypeError, match="delta"):
        EventDrivenDynamics(sphere_gas(20, 0.1, seed=0), 0.5,
                            restitution=laws.Viscoelastic("0.1"))


def test_spin_over_a_huge_timestep_keeps_unit_axes():
    """Needles of L = 1e-100 that do not translate, spinning at |w| ~ 1e100, over one
    sample of 1e300: the phase |w| dt overflows (found by the fuzz suite outside its CI
    trials; the axes ended NaN). Each axis must stay a unit vector turned about its
    angular velocity, and the state a valid scene that runs on."""
    atoms = needle_gas(8, 0.1, length=1e-100, temperature=0.0, rot_temperature=1.0, seed=1)
    omega = atoms.arrays["angular_velocity"].copy()
    assert np.linalg.norm(omega, axis=1).min() > np.finfo(float).max / 1e300
    positions = atoms.positions.copy()
    dyn = EventDrivenDynamics(atoms, 1e300, restitution=0.8, progress=False)
    dyn.run(2)
    axis = atoms.arrays["axis"]
    assert np.all(np.isfinite(axis))
    np.testing.assert_allclose(np.linalg.norm(axis, axis=1), 1.0, rtol=0, atol=1e-15)
    turned = np.abs(np.sum(axis * omega, axis=1)) / np.linalg.norm(omega, axis=1)
    assert turned.max() < 1e-15
    np.testing.assert_array_equal(atoms.arrays["angular_velocity"], omega)
    np.testing.assert_array_equal(atoms.positions, positions)
    assert dyn.collisions == 0
    assert scene_kind(atoms) == "needles"


# the one hole left open (test_fuzz.py draws around it)


@pytest.mark.xfail(strict=True, reason="one sample over which rough spheres heat a "
                   "millionfold (spin into translation) outruns the clock: positions "
                   "drift by ulp(t) * v, 1e-8 of a diameter here (docs/reliability.md)")
def test_rough_spheres_heating_within_one_sample_keep_contact():
    atoms = sphere_gas(35, 1e-4, diameter=1e4, temperature=1e-10, rot_temperature=1e4,
                       seed=3)
    dyn = EventDrivenDynamics(atoms, 1e200, restitution=0.9, tangential_restitution=0.9,
                              progress=False)
    dyn.run_until(1e200, collisions=300)
    scene_kind(atoms)


def test_trajectory_of_the_wrong_type_is_a_type_error():
    atoms = needle_gas(50, 0.5, seed=1)
    with pytest.raises(InputTypeError, match="trajectory must be a file name"):
        EventDrivenDynamics(atoms, 0.5, restitution=0.8, trajectory=5, progress=False)


def test_needle_gas_far_too_dilute_is_refused_by_name():
    # found by the fuzz suite at three times its trials: the cell key of the spatial
    # order overflowed an int64 (OverflowError) before the box was checked
    with pytest.raises(ValueError, match="density 1e-156"):
        needle_gas(20, 1e-156)


@pytest.mark.parametrize("build,kwargs,names", [
    (needle_gas, dict(n=20, density=0.5, temperature=1e308), ("temperature",)),
    (needle_gas, dict(n=20, density=0.5, rot_temperature=5e-324), ("rot_temperature",)),
    (sphere_gas, dict(n=20, packing_fraction=0.1, inertia=0.05, rot_temperature=1e308),
     ("rot_temperature", "inertia")),
])
def test_builders_name_the_temperature_that_overflows(build, kwargs, names):
    # found by the fuzz suite at twice its trials: the refusal named only the array
    with pytest.raises(ValueError, match="beyond floating point") as info:
        build(**kwargs)
    assert all(name in str(info.value) for name in names)

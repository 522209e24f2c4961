"""Periodic re-sorting: a running engine relabelled along the Morton curve is the same run.

``EventEngine.relabel`` permutes every per-particle array of the engine in place at a
sample (``engine.relabel``), mapping the labels stored as values and keeping each cell's
list in its order, and composes ``EventEngine.order`` with the permutation. Each test
runs a scene twice, relabelled at every sample (``resort_every`` tiny, the threshold
``SORT_MIN_PARTICLES`` lowered so that small scenes are in spatial order) and never
(``resort_every=None``), and compares what the caller sees.

Spheres are bit-identical: a sphere pair's contact time and collision are the same bits
from either side, so the one thing a relabelling changes, which of two events at exactly
the same time comes first (the lower label wins in the tree), changes nothing. A needle
pair predicted from both sides often holds the same time in both slots, and which needle
the collision is computed from changes its last bits: needle runs agree to round-off,
which then grows chaotically (measured, 600 needles at ``n L^3 = 0.72``, relabelled at
every sample of ``dt = 0.1``: 3e-15 after 300 collisions, 3e-13 after 900).
"""

import numpy as np
import pytest

from ase_needles import EventDrivenDynamics, io, needle_gas, sphere_gas
from ase_needles import engine as eng
from ase_needles.engine import relabel
from ase_needles.engine.state import Book
from ase_needles.errors import InputTypeError

#: relabel at every sample that follows a collision
EVERY_SAMPLE = 1e-12


def spheres(**kwargs):
    return sphere_gas(1500, 0.3, seed=4, **kwargs)


def needles():
    return needle_gas(600, 0.72, seed=4)


def dynamics(atoms, resort_every, monkeypatch, restitution=0.9, timestep=0.05, **kwargs):
    monkeypatch.setattr(eng, "SORT_MIN_PARTICLES", 1)
    dyn = EventDrivenDynamics(atoms, timestep, restitution=restitution, progress=False,
                              resort_every=resort_every, **kwargs)
    assert dyn.engine.order is not None
    return dyn


def caller_state(dyn):
    """What the caller sees of the engine's state, in the caller's labels: the atoms'
    arrays, and the engine's per-particle bookkeeping read back (partners as the
    caller's labels)."""
    a, e = dyn.atoms, dyn.engine
    out = {"positions": a.positions.copy(), "momenta": a.get_momenta().copy(),
           "image": a.arrays["image"].copy()}
    for name in ("axis", "angular_velocity"):
        if name in a.arrays:
            out[name] = a.arrays[name].copy()
    bk = e.book
    for name in ("coll_count", "tlast", "cross_time", "coll_time"):
        out[name] = e.in_caller_order(getattr(bk, name))
    for name in ("last_partner", "coll_partner"):
        j = getattr(bk, name)
        out[name] = e.in_caller_order(np.where(j >= 0, e.order[np.maximum(j, 0)], j))
    return out


def relabelled_pair(make, monkeypatch, samples, restitution=0.9, timestep=0.05, **kwargs):
    """The same scene relabelled at every sample and never: per sample, both states and
    collision counts; and how often the first was relabelled."""
    plain = dynamics(make(), None, monkeypatch, restitution, timestep, **kwargs)
    moved = dynamics(make(), EVERY_SAMPLE, monkeypatch, restitution, timestep, **kwargs)
    rows, relabellings, orders = [], 0, set()
    for _ in range(samples):
        before = moved.engine.ordered_at
        plain.run(1)
        moved.run(1)
        relabellings += moved.engine.ordered_at != before
        orders.add(moved.engine.order.tobytes())
        rows.append((caller_state(plain), caller_state(moved), plain.collisions,
                     moved.collisions))
    assert relabellings == samples  # every sample had collisions, and relabelled
    assert len(orders) > samples // 2  # and the labels changed
    return plain, moved, rows


@pytest.mark.parametrize("scene", ["periodic", "walls", "sheared", "spinning"])
def test_relabelled_sphere_run_is_bit_identical(scene, monkeypatch):
    """Spheres under every boundary, relabelled at every sample: every state the caller
    sees, the pending events and the last partners (in the caller's labels), the
    collision count and the event statistics are the same bits at every sample."""
    kwargs, make = {}, spheres
    if scene == "walls":
        make = lambda: spheres(pbc=(True, True, False))  # noqa: E731
    elif scene == "sheared":
        kwargs = {"shear_rate": 0.5}
    elif scene == "spinning":
        make = lambda: spheres(rot_temperature=1.0)  # noqa: E731
        kwargs = {"tangential_restitution": 0.4}
    plain, moved, rows = relabelled_pair(make, monkeypatch, 12, **kwargs)
    for a, b, ca, cb in rows:
        assert ca == cb
        for name in a:
            assert np.array_equal(a[name], b[name]), name
    assert plain.collisions > 3000
    assert plain.statistics() == moved.statistics()
    if scene == "walls":
        assert plain.statistics()["wall_collisions"] > 0
    assert plain.atoms.info.keys() == moved.atoms.info.keys()
    for key, value in plain.atoms.info.items():
        assert np.array_equal(value, moved.atoms.info[key]), key


def test_relabelled_needle_run_agrees_to_round_off(monkeypatch):
    """Needles relabelled at every sample: the same collisions at every sample, the
    energies and momentum to round-off, every needle's state to 1e-12 over two
    collisions per needle (the last bits differ from the first relabelling on, as the
    module docstring says)."""
    plain, moved, rows = relabelled_pair(needles, monkeypatch, 20, 0.8, 0.1)
    model = plain.model
    for a, b, ca, cb in rows:
        assert ca == cb
        for name in ("positions", "momenta", "axis", "angular_velocity"):
            np.testing.assert_allclose(b[name], a[name], rtol=0, atol=1e-12, err_msg=name)
        for name in ("image", "coll_count", "last_partner"):
            assert np.array_equal(a[name], b[name]), name
        np.testing.assert_allclose(b["momenta"].sum(axis=0), a["momenta"].sum(axis=0),
                                   rtol=0, atol=1e-12)
    assert plain.collisions > 600
    e_plain = plain._energy_of_engine()
    e_moved = moved._energy_of_engine()
    assert e_moved == pytest.approx(e_plain, rel=1e-13)
    assert model.kind == "needles"


@pytest.mark.parametrize("make", [spheres, needles])
def test_relabelled_elastic_run_conserves_energy_and_momentum(make, monkeypatch):
    """Elastic and relabelled at every sample: the kinetic energy (translational and
    rotational) and the momentum of the start, to round-off."""
    atoms = make()
    p0 = atoms.get_momenta().sum(axis=0)
    dyn = dynamics(atoms, EVERY_SAMPLE, monkeypatch, restitution=1.0, timestep=0.1)
    e0 = sum(dyn.model.energies(atoms.get_masses(), atoms.get_velocities(),
                                {k: atoms.arrays[k] for k in dyn.model.arrays}))
    relabellings = 0
    for _ in range(10):
        before = dyn.engine.ordered_at
        dyn.run(1)
        relabellings += dyn.engine.ordered_at != before
        e = sum(dyn.model.energies(atoms.get_masses(), atoms.get_velocities(),
                                   {k: atoms.arrays[k] for k in dyn.model.arrays}))
        assert e == pytest.approx(e0, rel=1e-12)
        np.testing.assert_allclose(atoms.get_momenta().sum(axis=0), p0, rtol=0,
                                   atol=1e-11)
    assert relabellings == 10 and dyn.collisions > 200


def test_a_tagged_particle_keeps_its_place_in_atoms(monkeypatch):
    """One heavy sphere among light ones, relabelled at every sample: it stays at its
    index of ``atoms`` (and is the engine's particle ``order`` says), and every sphere's
    unwrapped path is continuous from sample to sample (no sphere takes another's
    place)."""
    atoms = spheres()
    tag = 321
    masses = atoms.get_masses()
    masses[tag] = 7.0
    atoms.set_masses(masses)
    dyn = dynamics(atoms, EVERY_SAMPLE, monkeypatch, restitution=1.0, timestep=0.05)
    side = np.diag(np.asarray(atoms.cell))
    before = atoms.positions + atoms.arrays["image"] * side
    for _ in range(10):
        dyn.run(1)
        e = dyn.engine
        assert atoms.get_masses()[tag] == 7.0
        assert np.count_nonzero(atoms.get_masses() == 7.0) == 1
        assert e.particles.mass[np.flatnonzero(e.order == tag)[0]] == 7.0
        np.testing.assert_array_equal(e.in_caller_order(e.particles.mass), masses)
        now = atoms.positions + atoms.arrays["image"] * side
        speed = np.linalg.norm(atoms.get_velocities(), axis=1).max()
        # free flight and collisions: no sphere moves faster than the fastest can
        assert np.linalg.norm(now - before, axis=1).max() < 4 * speed * 0.05
        before = now
    assert len(np.unique(dyn.engine.order)) == len(atoms)


def test_callbacks_and_resume_see_the_callers_order(tmp_path, monkeypatch):
    """A callback that changes one sphere by its index of ``atoms``, and a trajectory
    resumed from a frame: the run relabelled at every sample writes the same frames as
    the run that is never relabelled, and the resumed runs go on the same."""
    def kick(atoms):
        v = atoms.get_velocities()
        v[17] *= 0.5
        atoms.set_velocities(v)

    paths = {}
    for name, every in (("plain", None), ("moved", EVERY_SAMPLE)):
        atoms = spheres()
        paths[name] = tmp_path / f"{name}.extxyz"
        dyn = dynamics(atoms, every, monkeypatch, trajectory=paths[name])
        dyn.attach(kick, interval=3, atoms=atoms)
        dyn.run(9)
        dyn.close()
    plain, moved = io.read_trajectory(paths["plain"]), io.read_trajectory(paths["moved"])
    assert len(plain) == len(moved) == 10
    for a, b in zip(plain, moved, strict=True):
        assert np.array_equal(a.positions, b.positions)
        assert np.array_equal(a.get_momenta(), b.get_momenta())
        assert np.array_equal(a.arrays["image"], b.arrays["image"])
        assert a.info["collisions"] == b.info["collisions"]
    ends = []
    for name in ("plain", "moved"):
        atoms = io.read_trajectory(paths[name])[5]
        dyn = dynamics(atoms, EVERY_SAMPLE if name == "moved" else None, monkeypatch)
        dyn.run(6)
        ends.append((atoms.positions.copy(), atoms.get_momenta().copy(), dyn.collisions))
    assert np.array_equal(ends[0][0], ends[1][0])
    assert np.array_equal(ends[0][1], ends[1][1])
    assert ends[0][2] == ends[1][2]


def test_small_scenes_are_never_relabelled():
    """Below ``SORT_MIN_PARTICLES`` the engine keeps the caller's labels for good: the
    re-sorting does nothing (the digests of ``trajectory_digest.py`` stay)."""
    dyn = EventDrivenDynamics(spheres(), 0.05, restitution=0.9, progress=False,
                              resort_every=EVERY_SAMPLE)
    dyn.run(3)
    assert dyn.engine.order is None and dyn.engine.ordered_at == 0
    assert not dyn.engine.relabel_if_due()


def test_large_scene_relabels_after_the_set_collisions():
    """At ``SORT_MIN_PARTICLES`` ``resort_every`` relabels at the first
    sample after that many collisions per particle, and the run is the run that never
    relabels."""
    def make():
        return sphere_gas(eng.SORT_MIN_PARTICLES, 0.3, seed=2)

    every = eng.RESORT_COLLISIONS_PER_PARTICLE
    plain = EventDrivenDynamics(make(), 0.2, restitution=1.0, progress=False,
                                resort_every=None)
    moved = EventDrivenDynamics(make(), 0.2, restitution=1.0, progress=False,
                                resort_every=every)
    assert moved.resort_every == every
    assert EventDrivenDynamics(make(), 0.2, restitution=1.0,
                               progress=False).resort_every == 0  # off by default
    first = None
    while moved.collisions_per_particle < every + 1:
        plain.run(1)
        moved.run(1)
        if first is None and moved.engine.ordered_at > 0:
            first = moved.collisions_per_particle
    assert plain.engine.ordered_at == 0
    assert every <= first < every + 1
    assert np.array_equal(plain.atoms.positions, moved.atoms.positions)
    assert np.array_equal(plain.atoms.get_momenta(), moved.atoms.get_momenta())


def test_every_field_of_the_book_is_classified():
    """A field added to the bookkeeping must say how it is relabelled."""
    assert set(relabel.BOOK_FIELDS) == set(Book._fields)


def test_relabel_refuses_what_is_not_a_permutation(monkeypatch):
    dyn = dynamics(spheres(), None, monkeypatch)
    p, bk = dyn.engine.particles, dyn.engine.book
    with pytest.raises(ValueError, match="permutation"):
        relabel.permute(p, bk, np.zeros(len(dyn.atoms), int))
    with pytest.raises(ValueError, match="permutation"):
        relabel.permute(p, bk, np.arange(3))


@pytest.mark.parametrize("value, error", [(-1.0, ValueError), ("often", InputTypeError)])
def test_resort_every_is_validated(value, error):
    with pytest.raises(error, match="resort_every"):
        EventDrivenDynamics(spheres(), 0.05, restitution=0.9, resort_every=value)

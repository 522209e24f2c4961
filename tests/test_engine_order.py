"""The engine's own labelling of the particles (spatial order) is invisible from outside.

Scenes of at least ``engine.SORT_MIN_PARTICLES`` are relabelled along a Morton curve of
the cells when the engine is built; ``atoms``, trajectories and every public result stay
in the caller's order. Relabelling changes no prediction, so a sphere run is the same
run (the order of candidates only breaks exact ties); a needle search's horizon is the
earliest contact found so far, so needle runs agree to round-off.
"""

import numpy as np
import pytest

from ase_needles import EventDrivenDynamics, needle_gas, sphere_gas
from ase_needles import engine as eng


def test_spatial_order_lists_cells_along_a_morton_curve():
    rng = np.random.default_rng(3)
    ncell = np.array([5, 7, 4])
    cell_size = np.array([1.0, 1.5, 2.0])
    pos = rng.uniform(0.0, 1.0, (2000, 3)) * ncell * cell_size
    order = eng.spatial_order(pos, cell_size, ncell)
    assert np.array_equal(np.sort(order), np.arange(len(pos)))
    c = np.floor(pos[order] / cell_size).astype(int)
    flat = c[:, 0] + ncell[0] * (c[:, 1] + ncell[1] * c[:, 2])
    # every cell's particles are consecutive, in their original relative order
    starts = np.flatnonzero(np.diff(flat)) + 1
    assert len(np.unique(flat)) == len(starts) + 1
    for run in np.split(order, starts):
        assert np.all(np.diff(run) > 0)
    # the curve's first two levels: every aligned block of 2x2x2 and of 4x4x4 cells is
    # one run of labels (a raster order splits them into slices)
    for size in (2, 4):
        block = (c // size) @ np.array([1, 100, 10_000])
        runs = 1 + np.count_nonzero(np.diff(block))
        assert runs == len(np.unique(block))


def run(atoms, restitution, timestep, samples, monkeypatch, sort_min):
    monkeypatch.setattr(eng, "SORT_MIN_PARTICLES", sort_min)
    dyn = EventDrivenDynamics(atoms, timestep, restitution=restitution, progress=False)
    dyn.run(samples)
    return dyn


@pytest.mark.parametrize("kind", ["spheres", "needles"])
def test_relabelled_run_is_the_callers_run(kind, monkeypatch):
    """A scene given in random order, run with and without relabelling: the same states
    at every sample, in the caller's order."""
    if kind == "spheres":
        make, e, dt, tol, least = (lambda: sphere_gas(1500, 0.3, seed=4)), 1.0, 0.05, 1e-12, 1000
    else:
        # a short run: the round-off differences of needle runs grow chaotically
        make, e, dt, tol, least = (lambda: needle_gas(600, 0.72, seed=4)), 0.8, 0.1, 1e-9, 150
    shuffle = np.random.default_rng(1).permutation(len(make()))
    plain = make()[shuffle]
    sorted_ = make()[shuffle]
    a = run(plain, e, dt, 8, monkeypatch, 10**9)
    b = run(sorted_, e, dt, 8, monkeypatch, 1)
    assert a.engine.order is None
    assert b.engine.order is not None and not np.array_equal(b.engine.order,
                                                             np.arange(len(plain)))
    assert a.collisions == b.collisions > least
    assert a.statistics() == b.statistics() or kind == "needles"
    np.testing.assert_allclose(sorted_.positions, plain.positions, atol=tol, rtol=0)
    np.testing.assert_allclose(sorted_.get_momenta(), plain.get_momenta(), atol=tol, rtol=0)
    if kind == "needles":
        for name in ("axis", "angular_velocity"):
            np.testing.assert_allclose(sorted_.arrays[name], plain.arrays[name], atol=tol,
                                       rtol=0)
    # the engine's arrays are the same states, relabelled
    np.testing.assert_array_equal(b.engine.in_caller_order(b.engine.particles.pos),
                                  sorted_.positions)


def test_large_scene_is_relabelled_and_atoms_keep_their_order():
    """Above the threshold the engine relabels by default; a short run moves every sphere
    of ``atoms`` a little (free flight, collisions), while any other sphere's place is at
    least a diameter away."""
    atoms = sphere_gas(eng.SORT_MIN_PARTICLES + 100, 0.3, seed=2)
    start = atoms.positions.copy()
    dyn = EventDrivenDynamics(atoms, 0.01, restitution=1.0, progress=False)
    assert dyn.engine.order is not None
    dyn.run(1)
    assert dyn.collisions > 0
    side = atoms.cell[0, 0]
    moved = atoms.positions - start
    moved -= side * np.round(moved / side)
    assert np.linalg.norm(moved, axis=1).max() < 0.2
    np.testing.assert_array_equal(atoms.arrays["diameter"], 1.0)

"""Hydrodynamic analysis on synthetic frames with answers worked out by hand, plus the
MDAnalysis plumbing (Universe and ASE-frame inputs, run slicing) and the plot helpers."""

import itertools

import ase.io
import matplotlib
import numpy as np
import pytest
from ase import Atoms
from scipy import stats

from ase_needles import EventDrivenDynamics, needle_gas, plots
from ase_needles.analysis import (
    DensityFluctuations,
    HydrodynamicFields,
    OrientationalOrder,
    Temperatures,
    grid_shape,
    random_orientation_probability,
)

matplotlib.use("Agg")

SIDE = 4.0  # box of the synthetic frames: 2 x 2 x 2 cells of side 2
CELL_CENTRES = np.array(list(itertools.product([1.0, 3.0], repeat=3)))
# thermal velocities of magnitude 1/2 along the six axis directions: they sum to zero
# in every cell, so the cell's flow velocity is exactly the imposed one
THERMAL = 0.5 * np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1],
                          [0, 0, -1]], dtype=float)


def frame(positions, velocities, *, mass=2.0, axis=None, side=SIDE, time=0.0, **info):
    """A frame as plain ASE Atoms (no engine), with needle arrays when ``axis`` is given."""
    n = len(positions)
    atoms = Atoms("X" * n, positions=positions, cell=[side] * 3, pbc=True)
    atoms.set_masses(np.full(n, mass))
    atoms.set_velocities(velocities)
    if axis is not None:
        atoms.set_array("axis", np.asarray(axis, dtype=float))
        atoms.set_array("angular_velocity", np.zeros((n, 3)))
        atoms.set_array("length", np.ones(n))
        atoms.set_array("inertia", np.full(n, mass / 12.0))
    atoms.info.update(info, time=time)
    return atoms


def cells_with_thermal_pairs(flow):
    """Six particles per cell with velocity ``flow(cell centre) + THERMAL``."""
    pos, vel = [], []
    for c in CELL_CENTRES:
        for k, t in enumerate(THERMAL):
            pos.append(c + 0.1 * (k - 2.5) * np.array([1.0, 0.7, 0.3]))  # inside the cell
            vel.append(flow(c) + t)
    return np.array(pos), np.array(vel)


# ---------------------------------------------------------------------------- S and fields


def test_uniform_flow_gives_S_from_its_definition():
    u0 = np.array([1.0, -0.5, 0.25])
    pos, vel = cells_with_thermal_pairs(lambda c: u0)
    h = HydrodynamicFields([frame(pos, vel)], cells=2).run()
    r = h.results
    # by hand, m = 2, six particles per cell of volume 8: U_c = u0,
    # E^T = m/2 (|u0|^2 + 1/4) = 1.5625, T^H = E^T - m |u0|^2 / 2 = m/2 * 1/4 = 0.25,
    # S = sum (m/2) n U^2 / sum n T^H = |u0|^2 / (1/4) = 1.3125 * 4 = 5.25
    assert r.S[0] == pytest.approx(5.25, rel=1e-14)
    np.testing.assert_allclose(r.flow_velocity[0].reshape(-1, 3), np.tile(u0, (8, 1)),
                               rtol=0, atol=1e-15)
    np.testing.assert_allclose(r.density[0], 6 / 8.0, rtol=1e-15)
    np.testing.assert_allclose(r.energy[0], 1.5625, rtol=1e-15)
    np.testing.assert_allclose(r.temperature[0], 0.25, rtol=1e-14)
    np.testing.assert_allclose(r.cell_size, 2.0)


def test_counter_moving_shear_bands_and_the_gas_at_rest():
    # two bands, x < 2 moving along +y, x > 2 along -y, at speed 2: S = 4 / (1/4) = 16
    pos, vel = cells_with_thermal_pairs(lambda c: np.array([0.0, 2.0 if c[0] < 2 else -2.0,
                                                            0.0]))
    rest_pos, rest_vel = cells_with_thermal_pairs(lambda c: np.zeros(3))
    r = HydrodynamicFields([frame(pos, vel), frame(rest_pos, rest_vel)], cells=(2, 2, 2)
                           ).run().results
    assert r.S[0] == pytest.approx(16.0, rel=1e-14)
    assert r.S[1] == 0.0
    np.testing.assert_allclose(r.flow_velocity[0][0, ..., 1], 2.0, rtol=1e-15)
    np.testing.assert_allclose(r.flow_velocity[0][1, ..., 1], -2.0, rtol=1e-15)


def test_empty_cells_and_single_particles():
    # one particle in the first cell, three in the last, the rest empty
    pos = np.array([[0.5, 0.5, 0.5], [3.5, 3.5, 3.5], [3.2, 3.2, 3.9], [3.9, 3.1, 3.3]])
    vel = np.array([[1.0, 0, 0], [0, 1.0, 0], [0, -1.0, 0], [0, 0, 3.0]])
    r = HydrodynamicFields([frame(pos, vel, mass=1.0)], cells=2).run().results
    # cell 1: all flow (1/2); cell 2: U = (0, 0, 1), flow 3 * 1/2, kinetic (1 + 1 + 9)/2
    assert r.S[0] == pytest.approx((0.5 + 1.5) / (5.5 - 1.5), rel=1e-14)
    assert np.isnan(r.flow_velocity[0][0, 1, 0]).all()
    assert r.temperature[0][0, 0, 0] == 0.0


def test_grid_shape_of_the_paper_scene():
    # 20000 needles in (12 L)^3 at 20 per cell: 1000 cells of side 1.2 L
    assert grid_shape(np.eye(3) * 12.0, 20000) == (10, 10, 10)
    assert grid_shape(np.eye(3) * 6.0, 2500) == (5, 5, 5)
    # V = 432, h = (432 * 20 / 5000)^(1/3) = 1.2
    assert grid_shape(np.diag([12.0, 6.0, 6.0]), 5000) == (10, 5, 5)


# ---------------------------------------------------------------------------- density


def test_density_second_moment_by_hand():
    def scene(counts):
        pos = np.concatenate([np.tile(c, (k, 1)) + 0.01 * np.arange(k)[:, None]
                              for c, k in zip(CELL_CENTRES, counts, strict=True)])
        return frame(pos, np.zeros((len(pos), 3)))

    # mean 2; squared deviations (1 + 1) / 8 and (4 + 4) / 8, over mean^2 = 4
    d = DensityFluctuations([scene([3, 1, 2, 2, 2, 2, 2, 2]), scene([4, 0, 2, 2, 2, 2, 2, 2])],
                            cells=2).run().results
    np.testing.assert_allclose(d.second_moment, [1 / 16, 1 / 4], rtol=1e-15)
    np.testing.assert_allclose(d.ratio, [1.0, 4.0], rtol=1e-15)
    assert d.ideal == pytest.approx(7 / 16)


def test_density_second_moment_of_an_uncorrelated_gas():
    # N uniform particles in K cells: multinomial counts, E[M2] = (K - 1) / N; a single
    # frame's M2 has relative spread ~ sqrt(2 / (K - 1)) = 0.18, so the mean of 40 frames
    # is within 4 sigma = 11 % of it
    rng = np.random.default_rng(4)
    n, side = 4000, 8.0
    frames = [frame(rng.uniform(0, side, (n, 3)), np.zeros((n, 3)), side=side)
              for _ in range(40)]
    d = DensityFluctuations(frames, cells=4).run().results
    assert d.ideal == pytest.approx(63 / 4000)
    assert np.mean(d.second_moment) == pytest.approx(63 / 4000, rel=0.11)


# ---------------------------------------------------------------------------- Q


def test_needles_along_z_have_Q_one_for_the_z_axis():
    rng = np.random.default_rng(2)
    n = 50
    axis = np.zeros((n, 3))
    axis[:, 2] = np.where(rng.random(n) < 0.5, 1.0, -1.0)  # the sign of u does not matter
    atoms = frame(rng.uniform(0, SIDE, (n, 3)), rng.normal(size=(n, 3)), axis=axis)
    r = OrientationalOrder(atoms, direction="z", bins=10).run().results
    assert r.counts[0, -1] == n and r.counts[0, :-1].sum() == 0
    assert r.mean_Q[0] == 1.0
    # against the x axis every needle is perpendicular: Q = -1/2, the first bin
    r = OrientationalOrder(atoms, direction=[2.0, 0, 0], bins=10).run().results
    assert r.counts[0, 0] == n and r.mean_Q[0] == -0.5


def test_needles_moving_along_their_axes_have_Q_one_for_the_velocity():
    rng = np.random.default_rng(3)
    axis = rng.normal(size=(40, 3))
    axis /= np.linalg.norm(axis, axis=1)[:, None]
    speed = rng.uniform(-2, 2, size=(40, 1))
    r = OrientationalOrder(frame(rng.uniform(0, SIDE, (40, 3)), speed * axis, axis=axis),
                           bins=15).run().results
    assert r.counts[0, -1] == 40
    assert r.mean_Q[0] == pytest.approx(1.0, abs=1e-15)


def test_random_orientation_probability_by_hand():
    # |c| = sqrt((2Q + 1)/3): Q in [-1/2, 0] <=> |c| < 1/sqrt(3); Q in [1/2, 1] <=> |c| >
    # sqrt(2/3)
    p = random_orientation_probability([-0.5, 0.0, 0.5, 1.0])
    np.testing.assert_allclose(p, [np.sqrt(1 / 3), np.sqrt(2 / 3) - np.sqrt(1 / 3),
                                   1 - np.sqrt(2 / 3)], rtol=1e-15)


def test_random_isotropic_axes_match_the_predicted_histogram():
    rng = np.random.default_rng(7)
    n, bins = 20000, 20
    axis = rng.normal(size=(n, 3))
    axis /= np.linalg.norm(axis, axis=1)[:, None]
    atoms = frame(rng.uniform(0, SIDE, (n, 3)), rng.normal(size=(n, 3)), axis=axis)
    for direction in ("velocity", "y"):
        r = OrientationalOrder(atoms, direction=direction, bins=bins).run().results
        np.testing.assert_allclose(r.predicted[0].sum(), n)
        # Pearson chi-square against the prediction: below its 99.9 % quantile
        chi2 = np.sum((r.counts[0] - r.predicted[0]) ** 2 / r.predicted[0])
        assert chi2 < stats.chi2.ppf(0.999, bins - 1), direction
        # <Q> = 0 and <Q^2> = 1/5 for random axes: |<Q>| < 5 sqrt(0.2 / n)
        assert abs(r.mean_Q[0]) < 5 * np.sqrt(0.2 / n)


# ---------------------------------------------------------------------------- temperatures


def test_temperatures_by_hand():
    n = 12
    v = np.tile([[1.0, 1.0, -1.0]], (n, 1))  # |v|^2 = 3: T_tr = m |v|^2 / 3 = m
    atoms = frame(np.random.default_rng(0).uniform(0, SIDE, (n, 3)), v, mass=2.0,
                  axis=np.tile([0.0, 0.0, 1.0], (n, 1)))
    atoms.arrays["angular_velocity"][:] = [3.0, 0.0, 0.0]  # T_rot = I |w|^2 / 2 = 9 I / 2
    r = Temperatures([atoms, atoms]).run().results
    np.testing.assert_allclose(r.T_tr, 2.0, rtol=1e-15)
    np.testing.assert_allclose(r.T_rot, 4.5 * 2.0 / 12.0, rtol=1e-15)


# ---------------------------------------------------------------------------- plumbing


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    path = tmp_path_factory.mktemp("run") / "run.extxyz"
    with EventDrivenDynamics(needle_gas(200, 1.0, seed=3), 0.2, restitution=0.8,
                             trajectory=path) as dyn:
        dyn.run(6)
    return path


def test_universe_file_name_and_ase_frames_give_the_same_results(short_run):
    import MDAnalysis as mda

    import ase_needles.mda  # noqa: F401

    frames = ase.io.read(short_run, index=":")
    u = mda.Universe(short_run)
    for cls in (Temperatures, HydrodynamicFields, DensityFluctuations, OrientationalOrder):
        a = cls(u).run(start=1, stop=7, step=2).results
        b = cls(frames).run(start=1, stop=7, step=2).results
        c = cls(str(short_run)).run(start=1, stop=7, step=2).results
        assert len(a.time) == 3
        np.testing.assert_array_equal(a.time, [frames[k].info["time"] for k in (1, 3, 5)])
        np.testing.assert_array_equal(a.collisions_per_particle,
                                      [2 * frames[k].info["collisions"] / 200
                                       for k in (1, 3, 5)])
        for key in a:
            np.testing.assert_array_equal(np.asarray(a[key]), np.asarray(b[key]), err_msg=key)
            np.testing.assert_array_equal(np.asarray(a[key]), np.asarray(c[key]), err_msg=key)


def test_an_atom_group_restricts_the_analysis(short_run):
    import MDAnalysis as mda

    import ase_needles.mda  # noqa: F401

    u = mda.Universe(short_run)
    half = Temperatures(u.atoms[:100]).run().results
    frames = ase.io.read(short_run, index=":")
    expected = [np.sum(f.get_masses()[:100, None] * f.get_velocities()[:100] ** 2) / 300
                for f in frames]
    np.testing.assert_allclose(half.T_tr, expected, rtol=1e-14)


def test_plot_helpers_draw_labelled_axes(short_run):
    import matplotlib.pyplot as plt

    h = HydrodynamicFields(short_run, cells=3).run()
    d = DensityFluctuations(short_run, cells=3).run()
    q = OrientationalOrder(short_run, bins=10).run()
    t = Temperatures(short_run).run()
    for draw in (lambda ax: plots.plot_flow_field(h, ax=ax),
                 lambda ax: plots.plot_flow_field(h, normal="x", layer="mean", ax=ax),
                 lambda ax: plots.plot_density_map(h, frame=0, ax=ax),
                 lambda ax: plots.plot_flow_ratio(h, ax=ax),
                 lambda ax: plots.plot_density_moment(d, ax=ax),
                 lambda ax: plots.plot_order_histogram(q, ax=ax),
                 lambda ax: plots.plot_temperatures(t, ax=ax)):
        fig, ax = plt.subplots()
        assert draw(ax) is ax
        assert ax.get_xlabel() and ax.get_ylabel()
        plt.close(fig)


def test_S_of_a_homogeneous_maxwell_gas_is_one_flow_degree_per_cell():
    # iid velocities: in a cell of N_c particles the flow holds on average one particle's
    # kinetic energy and the internal motion N_c - 1 of them, so S = K / (N - K) for K
    # occupied cells (0.0526 at the paper's 20 per cell, its initial 0.05). The flow
    # energies are a sum of 3K squared Gaussians: relative spread sqrt(2 / 3K) = 2.6 %,
    # tolerance 4 sigma
    rng = np.random.default_rng(9)
    n, side = 20000, 12.0
    atoms = frame(rng.uniform(0, side, (n, 3)), rng.normal(size=(n, 3)), side=side)
    r = HydrodynamicFields(atoms, store_fields=False).run().results
    assert r.cells == (10, 10, 10)
    assert r.S[0] == pytest.approx(1000 / 19000, rel=0.105)

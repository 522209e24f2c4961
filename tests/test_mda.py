"""Trajectories for viewers and MDAnalysis: extxyz viewer columns, the EXTXYZ reader and
topology parser, the in-memory reader over ASE Atoms, OVITO (when installed)."""

import pickle
import shutil
import warnings

import ase.io
import MDAnalysis as mda
import numpy as np
import pytest

import ase_needles.mda as nmda
from ase_needles import EventDrivenDynamics, io, needle_gas, sphere_gas

FRAMES = 5  # initial state and four samples


def rotate_z(q):
    """Image of the unit z vector under unit quaternions ``q`` in (x, y, z, w) order:
    the third column of the rotation matrix of a unit quaternion (standard formula)."""
    x, y, z, w = np.asarray(q, dtype=np.float64).T
    return np.stack([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)],
                    axis=1)


def _run(tmp_path_factory, atoms, name):
    path = tmp_path_factory.mktemp("traj") / name
    frames = []
    dyn = EventDrivenDynamics(atoms, 0.3, restitution=0.8, trajectory=path)
    dyn.attach(lambda: frames.append(atoms.copy()))
    dyn.run(FRAMES - 1)
    dyn.close()
    return path


@pytest.fixture(scope="module")
def needle_run(tmp_path_factory):
    return _run(tmp_path_factory, needle_gas(120, 0.5, seed=11), "needles.extxyz")


@pytest.fixture(scope="module")
def sphere_run(tmp_path_factory):
    return _run(tmp_path_factory, sphere_gas(120, 0.2, seed=11), "spheres.extxyz")


# ---------------------------------------------------------------------------- viewer columns


def test_orientation_rotates_z_onto_the_axis_including_antiparallel_cases():
    rng = np.random.default_rng(0)
    u = rng.normal(size=(500, 3))
    tilt = 1e-9
    special = np.array([[0, 0, 1], [0, 0, -1], [1, 0, 0], [0, -1, 0],
                        [tilt, 0, -np.sqrt(1 - tilt**2)], [0, tilt, np.sqrt(1 - tilt**2)]])
    u = np.vstack([u / np.linalg.norm(u, axis=1)[:, None], special])
    q = io.needle_orientation(u)
    assert q.shape == (len(u), 4)
    # unit quaternions with no component along z (the shortest rotation from z)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, rtol=0, atol=4e-16)
    np.testing.assert_array_equal(q[:, 2], 0.0)
    # a few ulps of double precision for every axis, also next to -z
    np.testing.assert_allclose(rotate_z(q), u, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(q[len(u) - 5], [1.0, 0.0, 0.0, 0.0])  # u = -z: half turn


def test_extxyz_has_viewer_columns_and_state_still_round_trips(needle_run, sphere_run):
    back = ase.io.read(needle_run, index=":")
    assert len(back) == FRAMES
    for atoms in back:
        u = atoms.arrays["axis"]
        # the file keeps 9 significant digits of the viewer columns
        np.testing.assert_allclose(rotate_z(atoms.arrays["orientation"]), u, atol=5e-9)
        length = atoms.arrays["length"]
        np.testing.assert_array_equal(atoms.arrays["aspherical_shape"],
                                      np.stack([0.02 * length, 0.02 * length, length], 1))
    spheres = ase.io.read(sphere_run, index=":")
    for atoms in spheres:
        np.testing.assert_array_equal(atoms.arrays["radius"], 0.5 * atoms.arrays["diameter"])
    # read_trajectory gives the state only
    frame = io.last_frame(needle_run)
    assert not set(io.VIEWER_ARRAYS) & set(frame.arrays)
    assert not set(io.VIEWER_ARRAYS) & set(io.read_trajectory(sphere_run)[0].arrays)


def test_ase_gui_reads_the_trajectory(needle_run):
    from ase.gui.images import Images  # what `ase gui run.extxyz` loads with

    images = Images()
    images.read([str(needle_run)])
    assert len(images) == FRAMES
    np.testing.assert_array_equal(images[0].arrays["axis"],
                                  ase.io.read(needle_run, index=0).arrays["axis"])


# ---------------------------------------------------------------------------- the reader


def test_universe_picks_the_reader_by_extension_and_format_forces_it(needle_run, tmp_path):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no guessing of masses or types, no dt warning
        u = mda.Universe(needle_run)
        assert isinstance(u.trajectory, nmda.ExtxyzReader)
        assert u.trajectory.n_frames == FRAMES and u.atoms.n_atoms == 120
        renamed = tmp_path / "run.xyz"
        shutil.copy(needle_run, renamed)
        forced = mda.Universe(renamed, format="EXTXYZ")
        assert isinstance(forced.trajectory, nmda.ExtxyzReader)
        assert forced.dimensions is not None
        assert u.trajectory.dt == pytest.approx(0.3)
    assert list(u.atoms.names) == ["X"] * 120
    np.testing.assert_array_equal(u.atoms.masses, 1.0)


@pytest.mark.parametrize("which", ["needle_run", "sphere_run"])
def test_every_frame_equals_ase_io_read(which, request):
    path = request.getfixturevalue(which)
    u = mda.Universe(path)
    back = ase.io.read(path, index=":")
    assert len(u.trajectory) == len(back) == FRAMES
    assert np.any(back[-1].arrays["image"] != 0)
    for ts, atoms in zip(u.trajectory, back, strict=True):
        # MDAnalysis keeps positions, velocities and the box in single precision; the
        # positions are unwrapped by the periodic images the frames carry
        unwrapped = atoms.positions + atoms.arrays["image"] @ np.asarray(atoms.cell)
        np.testing.assert_array_equal(ts.positions, unwrapped.astype(np.float32))
        np.testing.assert_array_equal(ts.data["image"], atoms.arrays["image"])
        np.testing.assert_array_equal(ts.velocities,
                                      atoms.get_velocities().astype(np.float32))
        np.testing.assert_array_equal(ts.dimensions,
                                      np.float32(atoms.cell.cellpar()))
        np.testing.assert_array_equal(ts.data["lattice"], np.asarray(atoms.cell))
        assert ts.time == atoms.info["time"]
        assert ts.data["collisions"] == atoms.info["collisions"]
        names = ["momenta", "masses"] + (
            ["axis", "angular_velocity", "length", "inertia"] if which == "needle_run"
            else ["diameter"])
        for name in names:  # double precision, exactly
            np.testing.assert_array_equal(ts.data[name], atoms.arrays[name], err_msg=name)
        if which == "needle_run":
            np.testing.assert_array_equal(nmda.needle_axes(u.atoms[10:20]),
                                          atoms.arrays["axis"][10:20])
            np.testing.assert_array_equal(nmda.angular_velocities(u.atoms[:3]),
                                          atoms.arrays["angular_velocity"][:3])
        else:
            assert "axis" not in ts.data


def test_random_access_slices_and_pickling(needle_run):
    u = mda.Universe(needle_run)
    back = ase.io.read(needle_run, index=":")
    for k in (3, 0, 4, 1, -1):
        ts = u.trajectory[k]
        assert ts.frame == k % FRAMES
        np.testing.assert_array_equal(ts.data["axis"], back[k].arrays["axis"])
    assert [ts.frame for ts in u.trajectory[1::2]] == [1, 3]
    assert [ts.time for ts in u.trajectory[::2]] == [back[k].info["time"] for k in (0, 2, 4)]
    copy = pickle.loads(pickle.dumps(u))
    np.testing.assert_array_equal(copy.trajectory[2].data["angular_velocity"],
                                  back[2].arrays["angular_velocity"])


def test_index_is_independent_of_the_block_size(needle_run):
    n, offsets = nmda.index_frames(needle_run)
    # frame starts found by a plain line count
    lines = needle_run.read_bytes().splitlines(keepends=True)
    starts = np.cumsum([0] + [len(x) for x in lines])[:: n + 2]
    np.testing.assert_array_equal(offsets, starts)
    for block in (7, 64, 1000):  # blocks that end inside lines and inside frames
        np.testing.assert_array_equal(nmda.index_frames(needle_run, block=block)[1], offsets)


def test_truncated_last_frame_is_left_out_and_unequal_frames_are_refused(needle_run,
                                                                         tmp_path):
    data = needle_run.read_bytes()
    cut = tmp_path / "cut.extxyz"
    cut.write_bytes(data[: len(data) - 1000])
    assert mda.Universe(cut).trajectory.n_frames == FRAMES - 1
    # a missing final newline still completes the frame
    cut.write_bytes(data[:-1])
    assert mda.Universe(cut).trajectory.n_frames == FRAMES
    mixed = tmp_path / "mixed.extxyz"
    with io.ExtxyzWriter(mixed) as w:
        w.write(needle_gas(30, 0.3, seed=1))
        w.write(needle_gas(31, 0.3, seed=1))
    with pytest.raises(ValueError, match="frame 1 does not hold 30"):
        mda.Universe(mixed)


def test_universe_from_atoms_gives_the_frames_of_the_file(needle_run):
    back = ase.io.read(needle_run, index=":")
    from_file = mda.Universe(needle_run)
    in_memory = nmda.universe_from_atoms(back)
    assert in_memory.trajectory.n_frames == FRAMES
    for a, b in zip(from_file.trajectory, in_memory.trajectory, strict=True):
        np.testing.assert_array_equal(a.positions, b.positions)
        np.testing.assert_array_equal(a.velocities, b.velocities)
        np.testing.assert_array_equal(a.dimensions, b.dimensions)
        assert a.time == b.time
        for name in ("axis", "angular_velocity", "momenta", "masses", "collisions"):
            np.testing.assert_array_equal(a.data[name], b.data[name])


# ---------------------------------------------------------------------------- OVITO
# Reading needs only ``pip install ovito``. Rendering needs more: every OVITO renderer
# (Tachyon, OpenGL, OSPRay) runs on OVITO's Vulkan backend, so it needs a Vulkan loader and
# driver (Debian: libvulkan1 mesa-vulkan-drivers); without them the render tests skip.


def _render_or_skip(render, *args, **kwargs):
    """``render(*args, **kwargs)``, or a skip when OVITO finds no Vulkan to render with."""
    try:
        return render(*args, **kwargs)
    except RuntimeError as err:
        if "Vulkan graphics backend" not in str(err):
            raise
        reason = " ".join(str(err).split("\n\n")[0].split()).split(" Install")[0]
        pytest.skip(f"OVITO cannot render on this machine: {reason} "
                    "(Debian: apt-get install libvulkan1 mesa-vulkan-drivers)")


def test_ovito_reads_needles_as_oriented_cylinders(needle_run):
    ovito_io = pytest.importorskip("ovito.io")
    pipeline = ovito_io.import_file(str(needle_run))
    assert pipeline.source.num_frames == FRAMES
    back = ase.io.read(needle_run, index=":")
    for k in range(FRAMES):
        data = pipeline.compute(k)
        assert data.attributes["time"] == back[k].info["time"]
        np.testing.assert_allclose(np.asarray(data.cell[:, :3]), back[k].cell[:], rtol=1e-15)
        np.testing.assert_allclose(np.asarray(data.particles.positions),
                                   back[k].positions, rtol=0, atol=1e-12)
        # OVITO keeps both viewer properties in single precision
        q = np.asarray(data.particles["Orientation"], dtype=np.float64)
        shape = np.asarray(data.particles["Aspherical Shape"], dtype=np.float64)
        u = back[k].arrays["axis"]
        length = back[k].arrays["length"]
        # OVITO turns a cylinder's local z axis by the (x, y, z, w) quaternion: the rod
        # direction is the needle axis, for every needle of every frame
        np.testing.assert_allclose(rotate_z(q), u, rtol=0, atol=1e-6)
        np.testing.assert_allclose(shape[:, 2], length, rtol=1e-7)
        np.testing.assert_allclose(shape[:, 0], io.NEEDLE_DISPLAY_RADIUS * length, rtol=1e-7)
        np.testing.assert_allclose(shape[:, 1], shape[:, 0])


def test_ovito_reads_spheres_with_their_radius(sphere_run):
    ovito_io = pytest.importorskip("ovito.io")
    pipeline = ovito_io.import_file(str(sphere_run))
    back = ase.io.read(sphere_run, index=":")
    for k in (0, FRAMES - 1):
        data = pipeline.compute(k)
        assert "Orientation" not in data.particles and "Aspherical Shape" not in data.particles
        np.testing.assert_allclose(np.asarray(data.particles["Radius"]),
                                   0.5 * back[k].arrays["diameter"], rtol=1e-7)


def test_ovito_draws_each_needle_along_its_axis_with_its_length(tmp_path):
    """What OVITO draws, not only what it reads: four black needles rendered from the top
    (along -z) and the front (along +y) with an orthographic camera; each needle's pixels
    lie centred on its position, along the projection of its axis, as long as its
    projected length. A conjugated or reordered quaternion would tilt the front view."""
    ovito_io = pytest.importorskip("ovito.io")
    from matplotlib.image import imread
    from ovito.modifiers import ComputePropertyModifier
    from ovito.vis import ParticlesVis, TachyonRenderer, Viewport

    box, length, radius, px = 10.0, 3.0, 0.15, 240
    centres = np.array([[2.5, 2.5, 2.5], [7.5, 2.5, 7.5], [2.5, 7.5, 7.5], [7.5, 7.5, 2.5]])
    axes = np.array([[1, 2, 3], [-2, 1, 1.5], [1, -1.5, -1], [2, 1, -1.5]], dtype=float)
    axes /= np.linalg.norm(axes, axis=1)[:, None]
    n = len(axes)
    atoms = ase.Atoms(f"X{n}", positions=centres, cell=[box] * 3, pbc=True,
                      masses=np.ones(n), momenta=np.zeros((n, 3)))
    atoms.arrays.update(axis=axes, angular_velocity=np.zeros((n, 3)),
                        length=np.full(n, length), inertia=np.ones(n))
    path = tmp_path / "four.extxyz"
    path.write_text(io.format_frame(atoms))

    pipeline = ovito_io.import_file(str(path))
    pipeline.modifiers.append(ComputePropertyModifier(output_property="Color",
                                                      expressions=["0", "0", "0"]))
    pipeline.modifiers.append(ComputePropertyModifier(  # thicker, same length
        output_property="Aspherical Shape",
        expressions=[str(radius), str(radius), "AsphericalShape.Z"]))
    pipeline.source.data.particles.vis.shape = ParticlesVis.Shape.Cylinder
    pipeline.source.data.cell.vis.enabled = False
    pipeline.compute()  # evaluated before it enters the scene, as in the example
    pipeline.add_to_scene()
    try:
        # (camera direction, world axes along the image's right and up)
        for view, (right, up) in (((0, 0, -1), (0, 1)), ((0, 1, 0), (0, 2))):
            depth = 3 - right - up
            camera = np.full(3, box / 2)
            camera[depth] -= 20.0 * sum(view)
            # orthographic fov: half the visible height in world units
            viewport = Viewport(type=Viewport.Type.Ortho, camera_pos=tuple(camera),
                                camera_dir=view, fov=box / 2)
            out = tmp_path / f"view{depth}.png"
            renderer = TachyonRenderer(ambient_occlusion=False, shadows=False,
                                       antialiasing=False)
            _render_or_skip(viewport.render_image, size=(px, px), filename=str(out),
                            background=(1.0, 1.0, 1.0), renderer=renderer)
            rows, cols = np.nonzero(np.all(imread(out)[..., :3] < 0.5, axis=-1))
            world = np.stack([(cols + 0.5) * box / px, box - (rows + 0.5) * box / px], axis=1)
            pixel = box / px
            for centre, u in zip(centres, axes, strict=True):
                mine = world[np.all(np.abs(world - centre[[right, up]]) < box / 4, axis=1)]
                assert len(mine) > 100, (view, centre)
                mid = mine.mean(axis=0)
                np.testing.assert_allclose(mid, centre[[right, up]], rtol=0, atol=pixel)
                _, vectors = np.linalg.eigh((mine - mid).T @ (mine - mid))
                drawn = vectors[:, -1]  # the long direction of the drawn rod
                projected = u[[right, up]]
                p = np.linalg.norm(projected)
                assert abs(drawn @ projected) / p > 0.999, (view, centre, drawn, projected)
                # a tilted cylinder's outline: L |p| along its projection plus the caps
                extent = np.ptp((mine - mid) @ drawn)
                expected = length * p + 2 * radius * np.sqrt(1 - p * p)
                np.testing.assert_allclose(extent, expected, rtol=0, atol=2 * pixel)
    finally:
        pipeline.remove_from_scene()


def test_ovito_render_example_draws_the_needles(needle_run, tmp_path):
    pytest.importorskip("ovito")
    import importlib.util
    from pathlib import Path

    from matplotlib.image import imread

    script = Path(__file__).parent.parent / "examples" / "render_ovito.py"
    spec = importlib.util.spec_from_file_location("render_ovito", script)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    for color in ("axis", "speed"):
        out = _render_or_skip(module.render, needle_run, frame=-1,
                              out=tmp_path / f"needles_{color}.png", size=(200, 200),
                              radius=0.05, color=color)
        image = imread(out)[..., :3]
        assert image.shape[:2] == (200, 200)
        # white background with coloured cylinders, the grey cell and a label on it
        drawn = np.any(image < 0.9, axis=-1)
        assert 0.02 < drawn.mean() < 0.9
        # not blank and not one flat colour: the needles take many colours
        colours = np.unique(np.round(image[drawn] * 8), axis=0)
        assert len(colours) > 20, color

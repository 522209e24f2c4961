"""Render a frame of a needle trajectory with OVITO: needles as cylinders of their true
length and direction.

Needs the optional extra ``viz`` (``pip install ".[viz]"``, i.e. the ``ovito`` package).
Headless machines render with OVITO's CPU ray tracer (Tachyon); on Debian, OVITO's
offscreen start-up also wants ``libvulkan1`` and ``mesa-vulkan-drivers``.

OVITO reads the extxyz columns written by ``ase_needles.io``: ``orientation`` as its
``Orientation`` quaternion (x, y, z, w) and ``aspherical_shape`` as ``Aspherical Shape``
(cylinder radius 0.02 L in x, length L in z). The script switches the particle shape to
*Cylinder* (in OVITO's GUI: Particles visual element, Standard shape: Cylinder) and
colours each needle by its direction, RGB = ``(|u_x|, |u_y|, |u_z|)``.

Without a trajectory it makes one: ``needle_gas(400, density=2)`` (box 5.8 L) run for 20
collisions per needle at ``e = 0.9``. Wall time: 16 s in all at 1000 x 1000 pixels (a
first run adds about 15 s of numba compilation).

Run:  python examples/render_ovito.py [trajectory.extxyz] [--frame -1] [--out needles.png]
      [--radius 0.02]
"""

import argparse
import os
import tempfile


def make_trajectory(path):
    from ase_needles import EventDrivenDynamics, needle_gas

    atoms = needle_gas(400, 2.0, seed=2)
    with EventDrivenDynamics(atoms, 1.0, restitution=0.9, trajectory=path) as dyn:
        dyn.run_until(collisions_per_particle=20)
    return path


def render(path, frame=-1, out="needles.png", size=(1000, 1000), radius=None):
    """Render one frame of an extended-XYZ needle trajectory to ``out`` (PNG)."""
    from ovito.io import import_file
    from ovito.modifiers import ComputePropertyModifier
    from ovito.vis import ParticlesVis, TachyonRenderer, Viewport

    pipeline = import_file(os.fspath(path))
    n_frames = pipeline.source.num_frames
    frame = frame % n_frames
    pipeline.modifiers.append(ComputePropertyModifier(
        output_property="Color", expressions=["abs(axis.1)", "abs(axis.2)", "abs(axis.3)"]))
    if radius is not None:  # thicker or thinner cylinders than the file's 0.02 L
        pipeline.modifiers.append(ComputePropertyModifier(
            output_property="Aspherical Shape",
            expressions=[f"{radius} * length", f"{radius} * length", "length"]))
    vis = pipeline.source.data.particles.vis
    vis.shape = ParticlesVis.Shape.Cylinder
    cell_vis = pipeline.source.data.cell.vis
    cell_vis.line_width = 0.03
    cell_vis.rendering_color = (0.3, 0.3, 0.3)
    pipeline.add_to_scene()
    viewport = Viewport(type=Viewport.Type.Perspective, camera_dir=(-1.0, -0.6, -0.5))
    viewport.zoom_all(size=size)
    viewport.render_image(size=size, frame=frame, filename=os.fspath(out),
                          background=(1.0, 1.0, 1.0),
                          renderer=TachyonRenderer(ambient_occlusion=True, shadows=False))
    pipeline.remove_from_scene()
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("trajectory", nargs="?", help="extxyz file (default: make one)")
    parser.add_argument("--frame", type=int, default=-1)
    parser.add_argument("--out", default="needles.png")
    parser.add_argument("--radius", type=float, default=None,
                        help="cylinder radius over needle length (default: the file's)")
    parser.add_argument("--size", type=int, default=1000, help="image side in pixels")
    args = parser.parse_args(argv)
    path = args.trajectory
    if path is None:
        path = make_trajectory(os.path.join(tempfile.mkdtemp(), "needles.extxyz"))
    render(path, args.frame, args.out, (args.size, args.size), args.radius)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()

"""Render a frame of a needle trajectory with OVITO: needles as cylinders of their true
length and direction.

Needs the optional extra ``viz`` (``pip install ".[viz]"``, i.e. the ``ovito`` package,
3.17 tested). OVITO reads the trajectory without any system package, but every one of its
renderers (Tachyon, used here, OpenGL, OSPRay) runs on its Vulkan backend, so rendering
needs a Vulkan loader and driver; without a GPU, Mesa's software one does. On Debian:
``apt-get install libvulkan1 mesa-vulkan-drivers``. Without them ``render`` raises OVITO's
``RuntimeError("Could not initialize the Vulkan graphics backend. ...")``.

OVITO reads the extxyz columns written by ``ase_needles.io``: ``orientation`` as its
``Orientation`` quaternion (x, y, z, w) and ``aspherical_shape`` as ``Aspherical Shape``
(for the cylinder shape: radius ``0.02 L`` in x, the full length ``L`` in z, centred on the
particle). The script switches the particle shape to *Cylinder* (in OVITO's GUI:
Particles visual element, Standard shape: Cylinder), draws the periodic box and colours
each needle by its direction, RGB = ``(|u_x|, |u_y|, |u_z|)``, or (``--color speed``) by
the speed of its centre. Mind OVITO's default shape (Sphere): with the same columns it
draws ellipsoids of semi-axes ``(r, r, L)``, twice the needle's length (seen in a render).

Without a trajectory it makes one: ``needle_gas(400, density=2)`` (box 5.85 L) run for 20
collisions per needle at ``e = 0.9``. Needle centres lie in the box, so needles near a face
reach out of it (the box is periodic).

Wall time, measured on this project's 2-core machine while other jobs shared it (load 1.7
to 3.5): the trajectory 1.5 to 4 s (19 s on a first run, with numba compiling the
engine); the render (Tachyon, CPU ray tracing with ambient occlusion) 7 to 19 s at
1000 x 1000 pixels (10 to 13 s of CPU time) and 4.4 to 6.4 s at 600 x 600 (4 to 5.6 s of
CPU time), the size of ``docs/needles_ovito.png``, made by
``python examples/render_ovito.py --size 600``.

Run:  python examples/render_ovito.py [trajectory.extxyz] [--frame -1] [--out needles.png]
      [--size 1000] [--color axis|speed] [--radius 0.02]
"""

import argparse
import os
import tempfile
import time


def make_trajectory(path):
    from ase_needles import EventDrivenDynamics, needle_gas

    atoms = needle_gas(400, 2.0, seed=2)
    with EventDrivenDynamics(atoms, 1.0, restitution=0.9, trajectory=path) as dyn:
        dyn.run_until(collisions_per_particle=20)
    return path


def render(path, frame=-1, out="needles.png", size=(1000, 1000), radius=None,
           color="axis", label=True):
    """Render one frame of an extended-XYZ needle trajectory to ``out`` (PNG).

    Parameters
    ----------
    path : str or path
        Trajectory written by ``EventDrivenDynamics(..., trajectory=path)``.
    frame : int
        Frame to draw (negative counts from the end).
    size : (int, int)
        Image width and height in pixels.
    radius : float, optional
        Cylinder radius over needle length; default the file's ``0.02``.
    color : {"axis", "speed"}
        RGB from the needle direction, or a colour map of the centre's speed.
    label : bool
        Write the frame's time and collisions per needle in a corner.
    """
    from ovito.io import import_file
    from ovito.modifiers import ColorCodingModifier, ComputePropertyModifier
    from ovito.vis import (
        ColorLegendOverlay,
        ParticlesVis,
        TachyonRenderer,
        TextLabelOverlay,
        Viewport,
    )

    pipeline = import_file(os.fspath(path))
    frame = frame % pipeline.source.num_frames
    if color == "axis":
        pipeline.modifiers.append(ComputePropertyModifier(
            output_property="Color",
            expressions=["abs(axis.1)", "abs(axis.2)", "abs(axis.3)"]))
    elif color == "speed":
        pipeline.modifiers.append(ComputePropertyModifier(
            output_property="speed",
            expressions=["sqrt(momenta.1^2 + momenta.2^2 + momenta.3^2) / masses"]))
        coding = ColorCodingModifier(property="speed", gradient=ColorCodingModifier.Viridis())
        pipeline.modifiers.append(coding)
    else:
        raise ValueError(f"color must be 'axis' or 'speed', not {color!r}")
    if radius is not None:  # thicker or thinner cylinders than the file's 0.02 L
        pipeline.modifiers.append(ComputePropertyModifier(
            output_property="Aspherical Shape",
            expressions=[f"{radius} * length", f"{radius} * length", "length"]))
    pipeline.source.data.particles.vis.shape = ParticlesVis.Shape.Cylinder
    cell_vis = pipeline.source.data.cell.vis
    cell_vis.line_width = 0.006 * pipeline.source.data.cell[0, 0]
    cell_vis.rendering_color = (0.25, 0.25, 0.25)

    # evaluate the pipeline once before it enters the scene: without this, zoom_all at
    # times raised OVITO's KeyboardInterrupt("Operation has been canceled by the user")
    # when render was called repeatedly in one process (9 of 30 calls; 0 of 80 with it)
    data = pipeline.compute(frame)
    pipeline.add_to_scene()
    try:
        viewport = Viewport(type=Viewport.Type.Perspective, camera_dir=(-1.0, -0.55, -0.45))
        viewport.zoom_all(size=size)
        viewport.fov *= 0.8  # zoom_all leaves a wide margin round the box
        if label:
            n = data.particles.count
            per_needle = 2.0 * data.attributes["collisions"] / n
            lines = [f"{n} needles, t = {data.attributes['time']:.3g}, "
                     f"{per_needle:.3g} collisions per needle"]
            if color == "axis":
                # no "|" here: OVITO's text label drops a "|" and what follows the last one
                lines.append("colour: R, G, B = abs(u_x), abs(u_y), abs(u_z)")
            for k, text in enumerate(lines):  # one overlay a line: no line breaks in one
                viewport.overlays.append(TextLabelOverlay(
                    text=text, offset_x=0.015, offset_y=-0.015 - 0.03 * k, font_size=0.022,
                    text_color=(0.1, 0.1, 0.1)))
        if color == "speed":
            from PySide6.QtCore import Qt  # PySide6 comes with ovito

            viewport.overlays.append(ColorLegendOverlay(
                modifier=coding, title="speed", text_color=(0.1, 0.1, 0.1),
                format_string="%.2f", legend_size=0.25, offset_x=-0.03, offset_y=0.03,
                alignment=Qt.AlignmentFlag.AlignRight | Qt.AlignmentFlag.AlignBottom))
        viewport.render_image(size=size, frame=frame, filename=os.fspath(out),
                              background=(1.0, 1.0, 1.0),
                              renderer=TachyonRenderer(ambient_occlusion=True, shadows=False))
    finally:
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
    parser.add_argument("--color", choices=("axis", "speed"), default="axis")
    args = parser.parse_args(argv)
    path = args.trajectory
    if path is None:
        start = time.perf_counter()
        path = make_trajectory(os.path.join(tempfile.mkdtemp(), "needles.extxyz"))
        print(f"trajectory {path}: {time.perf_counter() - start:.1f} s")
    start = time.perf_counter()
    render(path, args.frame, args.out, (args.size, args.size), args.radius, args.color)
    print(f"wrote {args.out}: render {time.perf_counter() - start:.1f} s")


if __name__ == "__main__":
    main()

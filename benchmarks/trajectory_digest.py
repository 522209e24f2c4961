"""SHA-1 digests of trajectories, to check that a change leaves the dynamics bit-identical.

Each scene is built from a fixed seed and run for a few thousand collisions; the digest
covers the final positions, momenta, axes and angular velocities (whichever the scene
carries) and the collision count. Run the script under two versions of the package and
compare the lines: ``PYTHONPATH=<other tree> python benchmarks/trajectory_digest.py``.
A change that only moves code around (what is inlined, how it is compiled) must print the
same digests; a change of arithmetic in general does not.

``--driven`` adds driven scenes (``ase_needles.driving``), periodic and under
Lees-Edwards boundaries at ``shear_rate=0`` (at rest) and, for white noise with a fixed
kick rate, at a finite shear rate.

``--large`` adds scenes of 8,000 needles and spheres, run for four times as many
collisions: large enough for the relabelling and the prefetching of the event loop.

Run:  python benchmarks/trajectory_digest.py [--collisions 4000] [--driven] [--large]
"""

import argparse
import hashlib

import numpy as np

import ase_needles
from ase_needles import EventDrivenDynamics, add_shear_profile, needle_gas, sphere_gas
from ase_needles.driving import Andersen, WhiteNoise

#: name: (builder, its arguments, dynamics keywords)
SCENES = {
    "needles smooth": (needle_gas, dict(n=1000, density=0.72, seed=3),
                       dict(restitution=0.8)),
    "needles rough beta=0.3": (needle_gas, dict(n=1000, density=0.72, seed=3),
                               dict(restitution=0.8, tangential_restitution=0.3)),
    "spheres": (sphere_gas, dict(n=2000, packing_fraction=0.3, seed=3),
                dict(restitution=0.9)),
    "spinning spheres beta=0.5": (sphere_gas, dict(n=2000, packing_fraction=0.3, seed=3,
                                                   rot_temperature=1.0),
                                  dict(restitution=0.9, tangential_restitution=0.5)),
}
#: the driven scenes of ``--driven`` (the sheared one starts in the flow)
DRIVEN = {
    "spheres andersen": (sphere_gas, dict(n=2000, packing_fraction=0.3, seed=3),
                         dict(restitution=1.0, driving=Andersen(1.0, 0.5, seed=5))),
    "spheres andersen shear=0": (sphere_gas, dict(n=2000, packing_fraction=0.3, seed=3),
                                 dict(restitution=1.0, shear_rate=0.0,
                                      driving=Andersen(1.0, 0.5, seed=5))),
    "needles andersen shear=0": (needle_gas, dict(n=1000, density=0.72, seed=3),
                                 dict(restitution=1.0, shear_rate=0.0,
                                      driving=Andersen(1.0, 0.5, seed=5))),
    "needles white noise": (needle_gas, dict(n=1000, density=0.72, seed=3),
                            dict(restitution=0.8, driving=WhiteNoise(
                                1.0, rot_heating_rate=0.5, seed=5))),
    "spheres white noise shear=0.1": (sphere_gas, dict(n=2000, packing_fraction=0.3,
                                                       seed=3),
                                      dict(restitution=0.9, shear_rate=0.1,
                                           driving=WhiteNoise(1.0, kick_rate=20.0,
                                                              seed=5))),
}
#: the large scenes of ``--large``: from ``engine.loop.PREFETCH_MIN_PARTICLES`` (4096) on
#: the engine relabels the particles and prefetches, paths the small scenes never take
LARGE = {
    "needles 8000": (needle_gas, dict(n=8000, density=0.72, seed=3),
                     dict(restitution=0.8)),
    "spheres 8000": (sphere_gas, dict(n=8000, packing_fraction=0.3, seed=3),
                     dict(restitution=0.9)),
}
ARRAYS = ("axis", "angular_velocity")


def digest(name, collisions):
    """The scene's digest after ``collisions`` collisions (hex SHA-1)."""
    build, kwargs, dyn_kwargs = {**SCENES, **DRIVEN, **LARGE}[name]
    atoms = build(**kwargs)
    if dyn_kwargs.get("shear_rate"):
        atoms = add_shear_profile(atoms, dyn_kwargs["shear_rate"])
    dyn = EventDrivenDynamics(atoms, 1.0, progress=False, **dyn_kwargs)
    dyn.run_until(collisions=collisions)
    h = hashlib.sha1()
    h.update(np.ascontiguousarray(atoms.get_positions()).tobytes())
    h.update(np.ascontiguousarray(atoms.get_momenta()).tobytes())
    for key in ARRAYS:
        if key in atoms.arrays:
            h.update(np.ascontiguousarray(atoms.arrays[key]).tobytes())
    h.update(str(dyn.engine.collisions).encode())
    return h.hexdigest()


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--collisions", type=int, default=4000)
    parser.add_argument("--driven", action="store_true",
                        help="add the driven scenes (DRIVEN)")
    parser.add_argument("--large", action="store_true",
                        help="add the large scenes (LARGE), at 4 times --collisions")
    args = parser.parse_args(argv)
    print(f"# {ase_needles.__file__}")
    for name in [*SCENES, *(DRIVEN if args.driven else ())]:
        print(f"{name:28s} {digest(name, args.collisions)}")
    for name in LARGE if args.large else ():
        print(f"{name:28s} {digest(name, 4 * args.collisions)}")


if __name__ == "__main__":
    main()

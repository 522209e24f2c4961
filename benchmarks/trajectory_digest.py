"""SHA-1 digests of trajectories, to check that a change leaves the dynamics bit-identical.

Each scene is built from a fixed seed and run for a few thousand collisions; the digest
covers the final positions, momenta, axes and angular velocities (whichever the scene
carries) and the collision count. Run the script under two versions of the package and
compare the lines: ``PYTHONPATH=<other tree> python benchmarks/trajectory_digest.py``.
A change that only moves code around (what is inlined, how it is compiled) must print the
same digests; a change of arithmetic in general does not.

Run:  python benchmarks/trajectory_digest.py [--collisions 4000]
"""

import argparse
import hashlib

import numpy as np

import ase_needles
from ase_needles import EventDrivenDynamics, needle_gas, sphere_gas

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
ARRAYS = ("axis", "angular_velocity")


def digest(name, collisions):
    """The scene's digest after ``collisions`` collisions (hex SHA-1)."""
    build, kwargs, dyn_kwargs = SCENES[name]
    atoms = build(**kwargs)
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
    args = parser.parse_args(argv)
    print(f"# {ase_needles.__file__}")
    for name in SCENES:
        print(f"{name:28s} {digest(name, args.collisions)}")


if __name__ == "__main__":
    main()

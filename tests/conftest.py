"""What the test files share: the markers, and the scenes several of them run.

The independent references the tests check the engine against (the pass-through
checker, the brute-force integrator, the 3x3 rough-collision solve, two-body scenes)
are modules of ``ase_needles.testing``, so that the benchmarks import them too; they are
plain NumPy and call none of the package's kernels.

Markers
-------
slow
    Physics validations that take tens of seconds each; CI runs them all, and
    ``python -m pytest -m "not slow"`` leaves them out while developing.
"""

import pytest

from ase_needles import needle_gas, sphere_gas


def pytest_configure(config):
    config.addinivalue_line(
        "markers", "slow: physics validations that take tens of seconds (CI runs them)")


@pytest.fixture
def smallest_box_needles():
    """A function returning, at each call, a fresh copy of the smallest needle scene the
    engine accepts: 60 needles in a box of three needle lengths (``n L^3 = 60/27``),
    seed 3. Dense enough in pairs that pathological contacts come quickly."""
    return lambda: needle_gas(60, 60 / 27, seed=3)


@pytest.fixture
def smooth_spheres_32():
    """32 smooth spheres (no spin arrays) at packing fraction 0.2, seed 0."""
    return sphere_gas(32, 0.2, seed=0)


@pytest.fixture
def spinning_spheres_32():
    """The same 32 spheres carrying spin (``rot_temperature=1``)."""
    return sphere_gas(32, 0.2, seed=0, rot_temperature=1.0)

"""``sphere_gas`` builds a homogeneous fluid: its pair structure is that of the same gas
after 20 elastic collisions per sphere (``models.sphere_packing``). At packing fraction
0.45 the dynamics itself needs that many to forget a builder's artefacts (measured: the
first bin of g(r) from 6.6 as built without Monte Carlo to 5.6 after 5 collisions, 4.4
after 20, 4.3 after 40 and 80); at 0.3, five are enough."""

import math

import numpy as np
import pytest
from scipy.spatial import cKDTree

from ase_needles import EventDrivenDynamics, sphere_gas

#: bins of g(r): [1, 1.6) diameters, where a builder's artefacts (pairs left at contact
#: or at a push's margin, holes) would show
EDGES = np.linspace(1.0, 1.6, 25)


def pair_counts(atoms):
    """Pairs per bin of ``EDGES`` (in diameters), periodic."""
    side = np.diag(np.asarray(atoms.cell))
    x = np.mod(atoms.positions, side)
    x = np.where(x >= side, x - side, x)
    sigma = atoms.arrays["diameter"][0]
    tree = cKDTree(x, boxsize=side)
    cumulative = tree.count_neighbors(tree, EDGES * sigma) - len(atoms)  # no self pairs
    return np.diff(cumulative) / 2.0


def g_of_r(counts, n, volume):
    """g(r) per bin from the pair counts, and its counting error."""
    shell = 4.0 * math.pi / 3.0 * (EDGES[1:] ** 3 - EDGES[:-1] ** 3)
    ideal = 0.5 * n * (n - 1) / volume * shell
    return counts / ideal, np.sqrt(counts) / ideal


@pytest.mark.parametrize("phi", [0.3, 0.45])
def test_sphere_gas_has_the_pair_structure_of_an_equilibrated_gas(phi):
    """g(r) as built against g(r) after 20 elastic collisions per sphere, bin by bin,
    within 4 combined counting errors (the largest of 24 such deviations of independent
    samples exceeds 4 in one run in a thousand). The reference averages three samples
    two collisions per sphere apart, counted as one sample's error since they are
    correlated. Measured at 0.3, the largest deviation: 21.6 without Monte Carlo, 4.1
    after 10 sweeps, 2.7 after the default 20."""
    n = 20_000
    atoms = sphere_gas(n, phi, seed=3)
    volume = atoms.get_volume()
    built, built_err = g_of_r(pair_counts(atoms), n, volume)
    dyn = EventDrivenDynamics(atoms, 0.2, restitution=1.0, progress=False)
    dyn.run_until(collisions_per_particle=20)
    samples = []
    for _ in range(3):
        dyn.run_until(collisions_per_particle=dyn.collisions / n + 2)
        samples.append(pair_counts(atoms))
    ref, ref_err = g_of_r(np.mean(samples, axis=0), n, volume)
    z = (built - ref) / np.hypot(built_err, ref_err)
    assert np.max(np.abs(z)) < 4.0, np.round(z, 1)

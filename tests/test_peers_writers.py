"""The scene files of ``benchmarks/peers.py``: what DynamO and EDMD are given is our scene.

The side-by-side ratios are meaningless if a peer reads a different scene, so the
writers are checked here: written and read back, and, where the peers are installed
(``benchmarks/peers.py`` finds them: ``DYNAMO_DYNARUN``, ``EDMD_SINGLE`` or the peers
directory), read by the peer itself and written back by it. The tests that need a peer
skip without it. Tolerances: the files hold 17 significant digits, so positions,
velocities and angular velocities come back to round-off of their size (``1e-15``
relative, ``1e-13`` absolute for the box-sized positions); DynamO stores an axis as a
quaternion, which turns it back to within a few ulps.
"""

import argparse
import importlib.util
import os
import subprocess

import numpy as np
import pytest

from ase_needles import needle_gas, sphere_gas
from ase_needles.analysis import rotational_energy

HERE = os.path.dirname(os.path.abspath(__file__))
_spec = importlib.util.spec_from_file_location(
    "peers", os.path.join(HERE, "..", "benchmarks", "peers.py"))
peers = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(peers)


def _found():
    args = argparse.Namespace(dynarun=None, edmd_single=None, edmd_cell=None, build=False,
                              peers_dir=peers.DEFAULT_PEERS_DIR, dynamo_src=None,
                              edmd_src=None)
    return peers.find_peers(args)


def _centred(atoms):
    box = atoms.cell.lengths()
    return atoms.positions % box - 0.5 * box


def test_quaternion_turns_dynamo_director_onto_axis():
    """DynamO's rotation rule (``Quaternion::operator*(Vector)``, transcribed in
    ``rotate_director``) applied to the written quaternions gives back our axes, also
    for the two axes along the director, where the construction switches."""
    atoms = needle_gas(300, 0.72, seed=4)
    axes = np.vstack([atoms.arrays["axis"], [[0.0, 0.0, 1.0], [0.0, 0.0, -1.0]]])
    q = peers._quaternion(axes)
    assert np.allclose(np.linalg.norm(q, axis=1), 1.0, rtol=0, atol=1e-15)
    assert np.abs(peers.rotate_director(q) - axes).max() < 1e-15 * 8


def test_dynamo_xml_round_trip(tmp_path):
    atoms = needle_gas(200, 0.72, seed=2)
    path = str(tmp_path / "config.xml")
    peers.write_dynamo(path, atoms, 0.8)
    back = peers.read_dynamo_config(path)
    assert np.abs(back["P"] - _centred(atoms)).max() < 1e-13
    assert np.abs(back["V"] - peers.velocities(atoms)).max() < 1e-15
    assert np.abs(back["O"] - atoms.arrays["angular_velocity"]).max() < 1e-14
    assert np.abs(back["axis"] - atoms.arrays["axis"]).max() < 1e-14


def test_dynamo_reads_our_needles(tmp_path):
    """DynamO loads the file and writes it back unchanged (stopped at time 0), and its
    ensemble energy is ours (translational plus rotational)."""
    found = _found()
    if "dynamo" not in found:
        pytest.skip("DynamO not installed (benchmarks/peers.py --build)")
    atoms = needle_gas(200, 0.72, seed=2)
    cfg, out = str(tmp_path / "config.xml"), str(tmp_path / "back.xml")
    peers.write_dynamo(cfg, atoms, 0.8)
    log = subprocess.run([found["dynamo"], cfg, "-f", "0", "--out-data-file",
                          str(tmp_path / "output.xml"), "--out-config-file", out],
                         capture_output=True, text=True, check=True, cwd=tmp_path).stdout
    back = peers.read_dynamo_config(out)
    assert np.abs(back["P"] - _centred(atoms)).max() < 1e-13
    assert np.abs(back["V"] - peers.velocities(atoms)).max() < 1e-15
    assert np.abs(back["O"] - atoms.arrays["angular_velocity"]).max() < 1e-14
    assert np.abs(back["axis"] - atoms.arrays["axis"]).max() < 1e-14
    energy = float(log.split("E=")[1].split()[0])   # printed to 6 digits
    ours = atoms.get_kinetic_energy() + rotational_energy(atoms)
    assert abs(energy - ours) < 1e-5 * ours


def test_edmd_start_file_round_trip(tmp_path):
    atoms = sphere_gas(200, 0.3, seed=2)
    path = str(tmp_path / "start.sph")
    peers.write_edmd(path, atoms)
    with open(path) as f:
        n = int(f.readline())
        box = np.array(f.readline().split(), float)
        rows = np.array([line.split()[1:] for line in f], float)
    assert n == len(atoms) and np.array_equal(box, atoms.cell.lengths())
    assert np.abs(rows[:, :3] - atoms.positions % box).max() < 1e-13
    assert np.array_equal(rows[:, 3], 0.5 * atoms.arrays["diameter"])
    assert np.abs(rows[:, 4:] - peers.velocities(atoms)).max() < 1e-15


def test_edmd_reads_our_spheres(tmp_path):
    """EDMD (patched) reads our velocities instead of drawing its own: its kinetic
    energy and packing fraction are ours (printed to 6 digits)."""
    found = _found()
    if "edmd-single" not in found:
        pytest.skip("EDMD not installed (benchmarks/peers.py --build)")
    atoms = sphere_gas(500, 0.3, seed=2)
    path = str(tmp_path / "start.sph")
    peers.write_edmd(path, atoms)
    out = subprocess.run([found["edmd-single"], "0", "0", path], capture_output=True,
                         text=True, check=True, cwd=tmp_path).stdout
    assert "Velocities read from file" in out
    kinetic = float(out.split("Average kinetic energy:")[1].split()[0])
    packing = float(out.split("Packing fraction      :")[1].split()[0])
    assert abs(kinetic - atoms.get_kinetic_energy() / len(atoms)) < 1e-6
    assert abs(packing - 0.3) < 1e-6


def test_provenance_of_a_build_says_what_is_known(tmp_path):
    """A peer built from a snapshot without a git directory: the commit comes from the
    build's log (the line ``build_dynamo`` prints), the version from the CMake build;
    with nothing recorded the line says so instead of a bare ``?``."""
    build = tmp_path / "dynamo" / "build"
    build.mkdir(parents=True)
    binary = build / "dynarun"
    binary.write_text("")
    assert peers.commit_of(str(binary)) == (None, None)
    assert "commit not recorded" in peers.provenance(str(binary))
    assert "?" not in peers._short(str(binary)) and str(binary) in peers._short(str(binary))
    (tmp_path / "dynamo.log").write_text(
        "apt output\nDynamO 78d4ee1ff621cf40fae0632ae39d5fc48eca6bcc, stator 412aef6a: "
        "building into x\nmake took 313 s\n")
    (build / "CPackConfig.cmake").write_text('set(CPACK_PACKAGE_VERSION "1.7.1")\n')
    assert peers.commit_of(str(binary)) == ("78d4ee1", str(tmp_path / "dynamo.log"))
    assert peers.provenance(str(binary)) == (
        f"commit 78d4ee1 (from {tmp_path / 'dynamo.log'}), version 1.7.1")
    assert peers._short(str(binary)) == "78d4ee1"
    # a COMMIT file, as build_dynamo writes it, comes first
    (tmp_path / "dynamo" / "COMMIT").write_text("2d0c86293f7f stator 412aef6a\n")
    assert peers.commit_of(str(binary))[0] == "2d0c862"

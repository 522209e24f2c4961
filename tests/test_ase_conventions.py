"""What works with ASE's own dynamics works with ours: callbacks that change ``atoms``,
``ase.md.MDLogger``, the calculator ASE's tools ask, trajectory names; and MSDs from
MDAnalysis on our files without unwrapping by hand."""

import math

import ase.io
import MDAnalysis as mda
import numpy as np
import pytest
from ase import units
from ase.io.trajectory import Trajectory
from ase.md import MDLogger
from MDAnalysis.analysis.msd import EinsteinMSD

from ase_needles import EventDrivenDynamics, io, needle_gas, sphere_gas
from ase_needles.analysis import rotational_energy, temperatures, translational_energy


def energy(atoms):
    return translational_energy(atoms) + rotational_energy(atoms)


# ------------------------------------------------------------------ callbacks


def test_a_callback_that_rescales_the_momenta_changes_the_run_from_then_on():
    atoms = needle_gas(300, 0.5, seed=21)
    dyn = EventDrivenDynamics(atoms, 0.25, restitution=1.0, progress=False)
    seen = {}

    def heat():  # a thermostat's kick: translational temperature times 4
        atoms.set_momenta(2.0 * atoms.get_momenta())
        seen["energy"] = energy(atoms)
        seen["T_tr"] = temperatures(atoms)[0]

    energies = []
    dyn.attach(heat, interval=-2)  # ASE: only at sample 2
    dyn.attach(lambda: energies.append(energy(atoms)))
    e0 = energy(atoms)
    dyn.run(5)
    assert seen["energy"] > 2.5 * e0
    # elastic: the kicked energy is conserved from sample 2 on, the old one before
    np.testing.assert_allclose(energies[:2], e0, rtol=1e-12)
    np.testing.assert_allclose(energies[2:], seen["energy"], rtol=1e-12)
    assert dyn.collisions > 0 and dyn.get_time() == pytest.approx(1.25)
    # the next samples' translational temperature relaxes from the kicked one, not
    # from the old one (4 times lower)
    assert temperatures(atoms)[0] > 0.5 * seen["T_tr"]


def test_a_callback_that_makes_an_overlap_is_refused_by_name():
    atoms = sphere_gas(200, 0.2, seed=3)
    dyn = EventDrivenDynamics(atoms, 0.5, restitution=0.9, progress=False)

    def push():
        atoms.positions[1] = atoms.positions[0] + 0.1 * atoms.arrays["diameter"][0]

    dyn.attach(push, interval=-1)
    with pytest.raises(ValueError, match=r"after the callback .*push.* at sample 1"):
        dyn.run(2)


def test_a_velocity_rescaling_callback_skips_the_placement_checks_but_not_the_rest(
        monkeypatch):
    # a thermostat changes momenta only: the overlap search (O(N), most of a rebuild's
    # Python time) is not repeated, but bad velocities are still refused by name
    from ase_needles.models import spheres

    calls = []
    real_check = spheres.check_overlaps
    monkeypatch.setattr(spheres, "check_overlaps",
                        lambda atoms: calls.append(1) or real_check(atoms))
    atoms = sphere_gas(200, 0.2, seed=3)
    dyn = EventDrivenDynamics(atoms, 0.5, restitution=0.9, progress=False)
    built = len(calls)
    e0 = atoms.get_kinetic_energy()

    def rescale():
        atoms.set_momenta(1.5 * atoms.get_momenta())

    dyn.attach(rescale, interval=1)
    dyn.run(3)
    assert len(calls) == built
    # the engine ran the rescaled velocities: x2.25 in energy at each of 4 calls (the
    # first sample's included), less a few per cent of collisional loss at e = 0.9
    assert atoms.get_kinetic_energy() > 10.0 * e0

    def spoil():
        atoms.arrays["momenta"][4, 1] = np.nan

    dyn.attach(spoil, interval=-5)
    with pytest.raises(ValueError, match=r"after the callback .*spoil.*momenta"):
        dyn.run(3)

    def push():
        atoms.positions[1] = atoms.positions[0] + 0.1 * atoms.arrays["diameter"][0]

    atoms2 = sphere_gas(200, 0.2, seed=3)
    dyn2 = EventDrivenDynamics(atoms2, 0.5, restitution=0.9, progress=False)
    atoms = atoms2
    dyn2.attach(push, interval=-1)
    with pytest.raises(ValueError, match="overlap"):
        dyn2.run(2)


def test_a_moved_particle_is_wrapped_and_its_image_counted():
    atoms = needle_gas(100, 0.3, seed=4)
    box = atoms.cell.lengths()
    dyn = EventDrivenDynamics(atoms, 0.5, restitution=0.9, progress=False)
    seen = {}

    def move():
        seen["before"] = atoms.positions[7] + atoms.arrays["image"][7] * box
        atoms.positions[7, 0] += 2.5 * box[0]

    def look():
        seen["after"] = atoms.positions[7] + atoms.arrays["image"][7] * box
        seen["wrapped"] = atoms.positions[7].copy()

    dyn.attach(move, interval=-2)
    dyn.attach(look, interval=-2)
    dyn.run(3)
    assert 0 <= seen["wrapped"][0] < box[0]
    np.testing.assert_allclose(seen["after"] - seen["before"], [2.5 * box[0], 0, 0],
                               atol=1e-9)


# ------------------------------------------------------------------ logging


def test_ase_mdlogger_attaches_and_atoms_answer_ase_energies(tmp_path):
    atoms = needle_gas(300, 0.5, seed=22)
    log = tmp_path / "md.log"
    with EventDrivenDynamics(atoms, 0.5, restitution=0.8, progress=False) as dyn:
        logger = MDLogger(dyn, atoms, str(log))
        dyn.attach(logger, interval=2)
        dyn.run(4)
        logger.close()
    assert atoms.get_potential_energy() == 0.0
    assert np.array_equal(atoms.get_forces(), np.zeros((300, 3)))
    e_tr = 0.5 * np.sum(atoms.get_masses()[:, None] * atoms.get_velocities() ** 2)
    assert atoms.get_total_energy() == pytest.approx(e_tr, rel=1e-12)
    lines = log.read_text().splitlines()
    assert lines[0].split() == ["Time[ps]", "Etot[eV]", "Epot[eV]", "Ekin[eV]", "T[K]"]
    rows = np.array([[float(x) for x in ln.split()] for ln in lines[1:]])
    assert rows.shape == (3, 5)
    t_ps, etot, epot, ekin, kelvin = rows[-1]
    assert t_ps == pytest.approx(2.0 / (1000 * units.fs), abs=1e-4)
    assert epot == 0.0
    assert ekin == pytest.approx(e_tr, abs=1e-3) and etot == ekin
    assert kelvin == pytest.approx(2 * e_tr / (3 * 300 * units.kB), abs=0.1)


@pytest.mark.parametrize("make, rotating", [(lambda: needle_gas(200, 0.5, seed=7), True),
                                            (lambda: sphere_gas(200, 0.2, seed=7), False)])
def test_logfile_has_mdloggers_columns_then_ours(tmp_path, make, rotating):
    atoms = make()
    log = tmp_path / "run.log"
    with EventDrivenDynamics(atoms, 0.5, restitution=0.8, logfile=str(log),
                             progress=False) as dyn:
        dyn.run(3)
    lines = log.read_text().splitlines()
    head = ["Time[ps]", "Etot[eV]", "Epot[eV]", "Ekin[eV]", "T[K]", "t", "Coll/N"]
    if rotating:
        head += ["Erot[eV]", "T_tr", "T_rot"]
    assert lines[0].split() == head
    rows = np.array([[float(x) for x in ln.split()] for ln in lines[1:]])
    assert rows.shape == (4, len(head))
    last = dict(zip(head, rows[-1], strict=True))
    n = len(atoms)
    e_tr = 0.5 * np.sum(atoms.get_masses()[:, None] * atoms.get_velocities() ** 2)
    t_tr, t_rot = temperatures(atoms)
    assert last["t"] == pytest.approx(1.5, rel=1e-7)
    assert last["Time[ps]"] == pytest.approx(1.5 / (1000 * units.fs), rel=1e-6)
    assert last["Epot[eV]"] == 0.0
    assert last["Ekin[eV]"] == pytest.approx(e_tr, rel=1e-6)
    assert last["Etot[eV]"] == pytest.approx(e_tr, rel=1e-6)
    # ASE's kelvin are the reduced T_tr over k_B
    assert last["T[K]"] == pytest.approx(t_tr / units.kB, rel=1e-6)
    assert last["Coll/N"] == pytest.approx(dyn.collisions_per_particle, rel=1e-6)
    if rotating:
        assert last["Erot[eV]"] == pytest.approx(rotational_energy(atoms), rel=1e-6)
        assert last["T_tr"] == pytest.approx(t_tr, rel=1e-6)
        assert last["T_rot"] == pytest.approx(t_rot, rel=1e-6)
    assert n == 200


def test_logfile_of_a_sheared_run_adds_the_temperature_relative_to_the_flow(tmp_path):
    from ase_needles import add_shear_profile

    a = 0.4
    atoms = add_shear_profile(sphere_gas(300, 0.05, seed=2), a)
    log = tmp_path / "sheared.log"
    with EventDrivenDynamics(atoms, 0.5, restitution=1.0, shear_rate=a, logfile=str(log),
                             progress=False) as dyn:
        dyn.run(2)
    lines = log.read_text().splitlines()
    assert lines[0].split()[-1] == "T_pec"
    last = [float(x) for x in lines[-1].split()]
    ly = atoms.cell[1, 1]
    c = atoms.get_velocities()
    c[:, 0] -= a * (np.mod(atoms.positions[:, 1], ly) - 0.5 * ly)
    t_pec = np.sum(atoms.get_masses()[:, None] * c**2) / (3 * len(atoms))
    assert last[-1] == pytest.approx(t_pec, rel=1e-6)
    # the lab frame's T[K] counts the flow too: a^2 L_y^2 / 12 per unit mass along x for
    # particles spread evenly over the height, a third of it per degree of freedom
    t_lab = last[4] * units.kB
    assert t_lab - t_pec == pytest.approx(a**2 * ly**2 / 36, rel=0.25)


# ------------------------------------------------------------------ trajectory names


def test_traj_is_refused_before_the_run_with_the_alternative(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    atoms = needle_gas(100, 0.3, seed=1)
    with pytest.raises(ValueError, match=r"md\.traj.*per-particle arrays.*md\.extxyz"):
        EventDrivenDynamics(atoms, 0.5, restitution=0.8, trajectory="md.traj",
                            logfile="md.log")
    assert list(tmp_path.iterdir()) == []  # refused before anything was written
    with pytest.raises(ValueError, match=r"'\.pdb'.*run\.extxyz"):
        EventDrivenDynamics(atoms, 0.5, restitution=0.8, trajectory="run.pdb")
    with Trajectory("open.traj", "w") as traj, pytest.raises(
            ValueError, match="ase.io.Trajectory.*per-particle arrays"):
        EventDrivenDynamics(atoms, 0.5, restitution=0.8, trajectory=traj)


@pytest.mark.parametrize("name", ["md.extxyz", "md.xyz", "MD.EXTXYZ"])
def test_extxyz_names_are_read_back_by_ase(tmp_path, name):
    atoms = needle_gas(100, 0.3, seed=2)
    path = tmp_path / name
    with EventDrivenDynamics(atoms, 0.5, restitution=0.8, trajectory=str(path),
                             progress=False) as dyn:
        dyn.run(2)
    back = ase.io.read(path, ":")
    assert len(back) == 3
    assert np.array_equal(back[-1].positions, atoms.positions)
    assert np.array_equal(back[-1].arrays["axis"], atoms.arrays["axis"])
    assert np.array_equal(back[-1].arrays["image"], atoms.arrays["image"])
    assert back[-1].info["time"] == atoms.info["time"]


# ------------------------------------------------------------------ MSD from MDAnalysis


def test_einstein_msd_on_our_trajectory_is_the_msd_of_the_unwrapped_motion(tmp_path):
    """No NoJump, no unwrap: MDAnalysis's EinsteinMSD on the file is the true MSD.

    The reference unwraps independently of the image counts: samples 0.05 apart, when a
    needle moves far less than half the box, accumulating minimum-image steps."""
    atoms = needle_gas(60, 0.2, seed=11, temperature=4.0)
    box = atoms.cell.lengths()
    path = tmp_path / "run.extxyz"
    steps = []
    dyn = EventDrivenDynamics(atoms, 0.05, restitution=0.9, trajectory=path,
                              loginterval=10, progress=False)
    dyn.attach(lambda: steps.append(atoms.positions.copy()))
    dyn.run(400)
    dyn.close()
    wrapped = np.array(steps)
    jumps = np.diff(wrapped, axis=0)
    assert np.max(np.abs(jumps - box * np.round(jumps / box))) < 0.2 * box.min()
    unwrapped = wrapped[0] + np.concatenate(
        [np.zeros((1, *wrapped.shape[1:])),
         np.cumsum(jumps - box * np.round(jumps / box), axis=0)])
    frames = unwrapped[::10]
    assert len(frames) == 41
    assert np.abs(frames[-1] - frames[0]).max() > 2 * box.max()  # they left the box
    lags = len(frames)
    want = np.array([np.mean(np.sum((frames[lag:] - frames[:lags - lag]) ** 2, axis=-1))
                     for lag in range(lags)])

    u = mda.Universe(str(path))
    got = EinsteinMSD(u, select="all", msd_type="xyz", fft=False).run().results.timeseries
    np.testing.assert_allclose(got, want, rtol=2e-5, atol=1e-9)
    # the wrapped positions alone would give another answer
    plain = mda.Universe(str(path), unwrap=False)
    wrong = EinsteinMSD(plain, select="all", msd_type="xyz", fft=False).run()
    assert not np.allclose(wrong.results.timeseries[-1], want[-1], rtol=0.1)
    assert math.isfinite(got[-1])


def test_unwrapped_positions_in_memory_and_old_files_stay_wrapped(tmp_path):
    from ase_needles.mda import universe_from_atoms

    atoms = needle_gas(50, 0.2, seed=12, temperature=4.0)
    path = tmp_path / "run.extxyz"
    with EventDrivenDynamics(atoms, 2.0, restitution=0.9, trajectory=path,
                             progress=False) as dyn:
        dyn.run(3)
    frames = io.read_trajectory(path)
    assert np.any(frames[-1].arrays["image"] != 0)
    box = atoms.cell.lengths()
    for source in (mda.Universe(str(path)), universe_from_atoms(frames)):
        for ts, frame in zip(source.trajectory, frames, strict=True):
            np.testing.assert_allclose(
                ts.positions, frame.positions + frame.arrays["image"] * box, rtol=1e-6)
    old = tmp_path / "old.extxyz"
    del frames[-1].arrays["image"]
    old.write_text(io.format_frame(frames[-1]))
    np.testing.assert_allclose(mda.Universe(str(old)).atoms.positions, frames[-1].positions,
                               rtol=1e-6)


def test_a_resumed_run_carries_the_images_on(tmp_path):
    path = tmp_path / "run.extxyz"
    whole = needle_gas(60, 0.2, seed=13, temperature=4.0)
    EventDrivenDynamics(whole, 1.0, restitution=0.9, progress=False).run(4)
    first = needle_gas(60, 0.2, seed=13, temperature=4.0)
    with EventDrivenDynamics(first, 1.0, restitution=0.9, trajectory=path,
                             progress=False) as dyn:
        dyn.run(2)
    frame = io.last_frame(path)
    assert np.any(frame.arrays["image"] != 0)
    with EventDrivenDynamics(frame, 1.0, restitution=0.9, trajectory=path,
                             append_trajectory=True, progress=False) as dyn:
        dyn.run(2)
    assert np.array_equal(frame.arrays["image"], whole.arrays["image"])
    np.testing.assert_allclose(frame.positions, whole.positions, atol=1e-8)

"""Injected faults (issue 18): runs killed at random moments, trajectories that cannot be
written, Ctrl-C in the middle of a long sample.

The promise kept here: a long run never loses what it computed. A run killed with
SIGKILL leaves every frame it completed, whole, and resumes from the last of them to the
state of the run never interrupted, to the round-off the README states (5e-13 of the
box after a collision per needle); a trajectory that cannot be opened fails before the
run with an ``OSError``, and one that fills up mid-run leaves ``atoms`` at the sample
reached and the file resumable.

The writing processes are forked from the test process (the event loop compiled
already), so twenty kills take seconds.
"""

import errno
import os
import random
import resource
import signal
import time

import numpy as np
import pytest
from test_extremes import assert_same_state

from ase_needles import EventDrivenDynamics, io, needle_gas

DT = 0.02


def _scene():
    return needle_gas(400, 0.5, seed=11)


@pytest.fixture(scope="module")
def reference():
    """The run never interrupted, every sample kept (extended as trials need)."""
    atoms = _scene()
    dyn = EventDrivenDynamics(atoms, DT, restitution=0.9, progress=False)
    frames = []  # the first run writes the initial state too, as a trajectory does
    dyn.attach(lambda: frames.append(atoms.copy()))

    def upto(k):
        while len(frames) <= k:
            dyn.run(1)
        return frames[k]

    return upto


def _child(body):
    """Fork a process that runs ``body()`` and exits 0 (1 on an exception); its pid."""
    pid = os.fork()
    if pid == 0:
        code = 1
        try:
            body()
            code = 0
        except BaseException as err:  # noqa: BLE001 - reported through the exit code
            os.write(2, f"child: {type(err).__name__}: {err}\n".encode())
        finally:
            os._exit(code)
    return pid


def _write_forever(path):
    atoms = _scene()
    dyn = EventDrivenDynamics(atoms, DT, restitution=0.9, trajectory=path, progress=False)
    dyn.run(10**6)


def _uninterrupted(samples, collisions):
    """The run never interrupted, sampled as the killed one was (``samples`` samples of
    DT, since sampling moves every particle to the sample's time, which changes the
    round-off), then run to its ``collisions``-th collision."""
    atoms = _scene()
    dyn = EventDrivenDynamics(atoms, DT, restitution=0.9, progress=False)
    dyn.run(samples)
    # a resumed run starts a new engine from the frame: the event bookkeeping that the
    # file does not hold (last partners and sides, predictions) is rebuilt, which
    # changes the round-off; the uninterrupted run rebuilds its engine there too, so
    # that the two runs must agree exactly
    dyn.resync()
    dyn.run_until(collisions=collisions)
    return atoms


def _resume_and_compare(path):
    """Resume the run from ``path`` for one collision per needle (the README's measure)
    and compare with the uninterrupted run at the same collision; returns the largest
    position difference in box lengths."""
    from ase.io import read

    start = io.last_frame(path)
    k = io.complete_frames(path)[0] - 1
    target = start.info["collisions"] + len(start) // 2
    dyn = EventDrivenDynamics(start, DT, restitution=0.9, trajectory=path,
                              append_trajectory=True, progress=False)
    dyn.run_until(collisions=target)
    dyn.close()
    ref = _uninterrupted(k, target)
    box = np.diag(ref.cell)
    d = start.positions - ref.positions
    d -= box * np.round(d / box)
    err = float(np.abs(d).max() / box.max())
    dv = np.abs(start.get_velocities() - ref.get_velocities()).max()
    print(f"resumed from frame {k}: positions off by {err:.3g} of the box, velocities by "
          f"{dv / np.abs(ref.get_velocities()).max():.3g} of the largest")
    assert start.info["collisions"] == ref.info["collisions"] == target
    assert start.info["time"] == pytest.approx(ref.info["time"], rel=1e-12)
    assert err == 0.0 and dv == 0.0, f"resumed run off by {err:.3g} of the box"
    whole = read(path, index=":")  # the cut-off tail, if there was one, is gone
    assert len(whole) == k + 2
    assert [f.info["time"] for f in whole[:-1]] == pytest.approx(
        [DT * j for j in range(k + 1)], abs=1e-12)
    assert whole[-1].info["collisions"] == target
    return err


def test_killed_at_20_random_moments_resumes_every_time(tmp_path, reference):
    """SIGKILL at 20 random moments of a run writing its trajectory (uniform over the
    first ~0.4 s of writing: between frames and inside them): every complete frame is
    the uninterrupted run's, bit for bit; the run resumes from the file (appending,
    the truncated frame cut off) and after one collision per needle is bit for bit the
    uninterrupted run with its engine rebuilt at the same frame."""
    rng = random.Random(18)
    worst, frames, cut = 0.0, [], 0
    for trial in range(20):
        path = tmp_path / f"killed{trial}.extxyz"
        pid = _child(lambda path=path: _write_forever(path))
        try:
            deadline = time.monotonic() + 60
            while not path.exists() or path.stat().st_size == 0:
                assert time.monotonic() < deadline, "no frame written"
                time.sleep(0.0005)
            time.sleep(rng.uniform(0.0, 0.4))
        finally:
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
        count, end = io.complete_frames(path)
        cut += path.stat().st_size > end
        frames.append(count)
        back = io.read_trajectory(path)
        assert len(back) == count
        for k, frame in enumerate(back):
            assert_same_state(frame, reference(k))
        worst = max(worst, _resume_and_compare(path))
    print(f"\nkilled after {frames} frames ({cut} of 20 inside a frame); largest "
          f"difference after resuming: {worst:.3g} of the box")


def test_unopenable_trajectory_fails_before_the_run(tmp_path):
    """A trajectory in a directory that does not exist, or naming a directory: an
    OSError from the constructor, nothing run."""
    folder = tmp_path / "folder.extxyz"
    folder.mkdir()
    for path in (tmp_path / "missing" / "run.extxyz", folder):
        atoms = _scene()
        before = atoms.positions.copy()
        with pytest.raises(OSError):
            EventDrivenDynamics(atoms, DT, restitution=0.9, trajectory=path, progress=False)
        np.testing.assert_array_equal(atoms.positions, before)


def test_full_device_fails_at_the_first_frame(tmp_path):
    """/dev/full takes no byte: the first frame (the initial state, written before any
    event) fails with ENOSPC, and atoms still hold the initial state."""
    if not os.path.exists("/dev/full"):
        pytest.skip("no /dev/full here")
    # a name the dynamics accepts (an extended-XYZ suffix) for the full device
    full = tmp_path / "full.extxyz"
    full.symlink_to("/dev/full")
    atoms = _scene()
    before = atoms.positions.copy()
    dyn = EventDrivenDynamics(atoms, DT, restitution=0.9, trajectory=full, progress=False)
    with pytest.raises(OSError) as info:
        dyn.run(5)
    assert info.value.errno == errno.ENOSPC
    assert dyn.get_time() == 0.0 and dyn.collisions == 0
    np.testing.assert_array_equal(atoms.positions, before)
    dyn.close()


def test_file_size_limit_mid_run_leaves_state_and_a_resumable_file(tmp_path):
    """The file system fills up in the middle of a frame (a file-size limit, as a
    full quota would): the run stops with an OSError (EFBIG), atoms hold the sample
    reached, and the file resumes to the uninterrupted run."""
    path = tmp_path / "limited.extxyz"
    probe = tmp_path / "one.extxyz"
    with io.ExtxyzWriter(probe) as w:
        w.write(_scene())
    limit = int(3.5 * probe.stat().st_size)  # three frames and half of the fourth
    report = tmp_path / "report.txt"

    def body():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # EFBIG instead of a kill
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
        atoms = _scene()
        dyn = EventDrivenDynamics(atoms, DT, restitution=0.9, trajectory=path,
                                  progress=False)
        try:
            dyn.run(20)
        except OSError as err:
            assert err.errno == errno.EFBIG, err
            # atoms at the sample whose frame failed: in sync with the engine
            assert atoms.info["time"] == dyn.get_time() == pytest.approx(3 * DT)
            np.testing.assert_array_equal(atoms.positions,
                                          dyn.engine.in_caller_order(dyn.engine.particles.pos))
            report.write_text("stopped")
            return
        raise AssertionError("the run went on past the limit")

    pid = _child(body)
    _, status = os.waitpid(pid, 0)
    assert os.waitstatus_to_exitcode(status) == 0 and report.read_text() == "stopped"
    count, end = io.complete_frames(path)
    assert count == 3 and path.stat().st_size == limit > end
    _resume_and_compare(path)


def test_ctrl_c_inside_a_long_sample_keeps_the_state(tmp_path):
    """A real SIGINT in the middle of one long sample (run_until a time far ahead):
    KeyboardInterrupt as the engine hands back to Python, atoms at the last processed
    event (between samples), and that state runs on: written as a frame, it resumes."""
    out = tmp_path / "interrupted.extxyz"
    ready = tmp_path / "ready"

    def body():
        import ase_needles.dynamics

        # hand back to Python often, so that the signal lands well inside the sample
        ase_needles.dynamics.EVENT_BUDGET = 20_000
        atoms = _scene()
        # elastic, so that it keeps its pace (a cooling gas slows down and could finish)
        dyn = EventDrivenDynamics(atoms, DT, restitution=1.0, progress=False)
        ready.write_text("go")
        try:
            dyn.run_until(1e6, collisions=10**9)
        except KeyboardInterrupt:
            assert 0 < dyn.get_time() < 1e6 and atoms.info["time"] == dyn.get_time()
            assert dyn.collisions > 0
            with io.ExtxyzWriter(out) as w:
                w.write(atoms)
            dyn.run_until(dyn.get_time() + DT)  # and it goes on
            return
        raise AssertionError("not interrupted")

    pid = _child(body)
    deadline = time.monotonic() + 60
    while not ready.exists():
        assert time.monotonic() < deadline
        time.sleep(0.001)
    time.sleep(2.0)
    os.kill(pid, signal.SIGINT)
    _, status = os.waitpid(pid, 0)
    assert os.waitstatus_to_exitcode(status) == 0
    frame = io.last_frame(out)
    assert frame.info["collisions"] > 0
    EventDrivenDynamics(frame, DT, restitution=0.9, progress=False).run(2)

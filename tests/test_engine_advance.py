"""``EventEngine.advance``: a call without ``max_events`` reaches its stop, however many
events it takes; a call with ``max_events`` is one budget and says when it stopped early.

Chunking is only a sequence of calls of the compiled loop, each taking up the event tree
where the last one left it, so the trajectory must be the same run to the last bit as one
call with a budget large enough.
"""

import signal

import numpy as np
import pytest

from ase_needles import EventDrivenDynamics, sphere_gas
from ase_needles import engine as eng

#: elastic spheres at phi = 0.2 do about 2600 events per unit time at N = 500 (measured),
#: so this time takes more than one default chunk (``ADVANCE_CHUNK``, 200 000)
FAR = 100.0


def engine():
    atoms = sphere_gas(500, 0.2, seed=1)
    return EventDrivenDynamics(atoms, 1.0, restitution=1.0).engine


def state(e):
    p = e.particles
    return e.time, e.collisions, e.counters(), p.pos.copy(), p.vel.copy()


def same(a, b):
    assert a[:3] == b[:3]
    for x, y in zip(a[3:], b[3:], strict=True):
        assert np.array_equal(x, y)


def test_advance_to_a_time_reaches_it_however_many_events_it_takes():
    e = engine()
    status = e.advance(time=FAR)
    assert status == eng.Status.REACHED_TIME
    assert e.time == FAR
    assert e.counters()["events"] > eng.ADVANCE_CHUNK


@pytest.mark.parametrize("stop", [dict(time=3.0), dict(collisions=2000)],
                         ids=["time", "collisions"])
def test_chunked_advance_is_the_one_budget_run(stop, monkeypatch):
    whole = engine()
    status = whole.advance(max_events=10**9, **stop)
    assert status != eng.Status.EVENT_BUDGET
    monkeypatch.setattr(eng, "ADVANCE_CHUNK", 97)
    chunked = engine()
    assert chunked.advance(**stop) == status
    assert chunked.counters()["events"] > 10 * 97
    same(state(chunked), state(whole))


def test_advance_with_a_budget_stops_early_and_says_so():
    e = engine()
    assert e.advance(time=FAR, max_events=1000) == eng.Status.EVENT_BUDGET
    assert e.counters()["events"] == 1000
    assert e.time == 0.0  # the clock stays behind until a stop is reached
    assert e.advance(time=FAR) == eng.Status.REACHED_TIME
    assert e.time == FAR


def test_advance_without_any_stop_is_refused():
    e = engine()
    with pytest.raises(ValueError, match="finite time, a collision count or max_events"):
        e.advance()
    assert e.counters()["events"] == 0


@pytest.mark.parametrize("time", [-1.0, np.nan], ids=["past", "nan"])
def test_advance_to_a_time_before_the_clock_is_refused(time):
    e = engine()
    assert e.advance(time=1.0) == eng.Status.REACHED_TIME
    moved = state(e)
    with pytest.raises(ValueError, match="time must not be before the engine's clock"):
        e.advance(time=1.0 + time)
    same(state(e), moved)
    assert e.advance(time=1.0) == eng.Status.REACHED_TIME  # now is not the past


def test_ctrl_c_as_the_loop_returns_leaves_the_clock_with_the_particles(monkeypatch):
    # the signal lands right after the compiled loop has synchronised the particles to
    # the stop, before the engine's clock has followed: it must not part the two
    reference = engine()
    reference.advance(time=1.0)
    real = eng.advance

    def interrupted(*args):
        status = real(*args)
        signal.raise_signal(signal.SIGINT)
        return status

    monkeypatch.setattr(eng, "advance", interrupted)
    e = engine()
    with pytest.raises(KeyboardInterrupt):
        e.advance(time=1.0)
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    same(state(e), state(reference))

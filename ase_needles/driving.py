"""Random driving of the event loop: white-noise kicks and an Andersen thermostat.

A driving is a small named tuple handed to ``EventDrivenDynamics(..., driving=...)``;
what the compiled loop receives is its compiled form (``compile_driving``), another
named tuple of numbers and NumPy arrays (the state: next event time, counters, the
generator's four ``uint64``; no jitclass, so ``cache=True`` holds), whose type decides,
when numba compiles ``engine.loop.advance``, which drive runs. ``NoDriving`` compiles to
``None``, and the loop's drive branch (``if driving is not None``) is pruned by numba
before typing: an undriven scene runs the loop it ran before this module existed
(``benchmarks/trajectory_digest.py`` bit for bit, ``docs/performance.md``).

- ``WhiteNoise(heating_rate, rot_heating_rate=0, kick_rate=None, seed=None)``: Gaussian
  kicks at Poisson times. Each kick picks a random pair and gives the two particles
  opposite impulses ``+-dp`` (``dp`` Gaussian, isotropic), so the total momentum is kept
  exactly (to round-off); with ``rot_heating_rate`` each of the two also gets an
  independent Gaussian angular impulse (perpendicular to the axis for needles). The
  parameter is the heating power per particle, ``heating_rate = d(E_tr/N)/dt`` of the
  driving alone (``E_tr = 3/2 N T_tr``): ``dT_tr/dt = 2/3 heating_rate``. For equal
  masses this is the velocity diffusion ``D = heating_rate / (3 m)`` per component
  (``<dv_x^2> = 2 D dt``), van Noije & Ernst's ``xi_0^2 = 2 D``. ``kick_rate`` is the
  kicks per particle per unit time (a pair kick counts for both), by default
  ``KICKS_PER_MEAN_FREE_TIME`` per mean free time of the scene at the start.
- ``Andersen(temperature, rate, rot_temperature=None, seed=None)``: at Poisson times
  (``rate`` per particle) one particle's velocity (and angular velocity) is drawn anew
  from the Maxwellian at ``temperature`` (``rot_temperature``). Momentum is not kept:
  it is a heat bath, for elastic equilibrium runs. Under Lees-Edwards boundaries the
  velocity is drawn about the local flow ``u_x = shear_rate (y - L_y/2)`` at the
  particle's ``y`` in the primary box (the thermostatted uniform shear flow); angular
  velocities are drawn about zero, as without shear (``docs/driven.md``, "Under shear").

Each drive event moves only the particles it changes to its time, changes them, counts
them as having changed course (their collision counters, so that every prediction with
them is invalidated) and predicts them again; nothing else in the loop changes. The
tracked energy (``settings["energy"]``) follows every kick. Theory: ``docs/driven.md``,
``ase_needles.theory_driven``.
"""

import math
from collections import namedtuple

import numpy as np
from numba import types
from numba.extending import overload

from .errors import InputTypeError, is_real, type_name
from .rng import normal_pair, pick_pair, seed_state, state_from_text, state_to_text, uniform
from .vec import JIT, axpy, dot, row, store, sub

NoDriving = namedtuple("NoDriving", [])
NoDriving.__doc__ = "No driving: the free (cooling or elastic) gas. The default."

WhiteNoise = namedtuple("WhiteNoise", ["heating_rate", "rot_heating_rate", "kick_rate",
                                       "seed"], defaults=(0.0, None, None))
WhiteNoise.__doc__ = """White-noise driving: Gaussian kicks at Poisson times, momentum kept.

Parameters
----------
heating_rate : float
    Heating power of the kicks per particle, ``d(E_tr/N)/dt`` (energy per unit time),
    ``>= 0``: ``dT_tr/dt = 2/3 heating_rate`` without collisions. For particles of mass
    ``m`` the velocity diffusion constant per component is ``heating_rate / (3 m)``.
rot_heating_rate : float
    The same for the rotation, ``d(E_rot/N)/dt`` (default 0: no angular kicks). Needles
    and spinning spheres only.
kick_rate : float, optional
    Kicks per particle per unit time (each pair kick counts for both particles); the
    kicks must come much faster than collisions for the noise to be white. Default:
    ``KICKS_PER_MEAN_FREE_TIME`` per mean free time of the scene at the start, or the
    rate a resumed white-noise frame records (``atoms.info["kick_rate"]``).
seed : int, optional
    Seed of the kicks' generator. ``None`` continues the generator a resumed frame
    carries (``atoms.info["driving_rng"]``), or seeds afresh.
"""

Andersen = namedtuple("Andersen", ["temperature", "rate", "rot_temperature", "seed"],
                      defaults=(None, None))
Andersen.__doc__ = """Andersen thermostat: single particles' velocities drawn anew from the
Maxwellian at ``temperature``, at Poisson times.

Parameters
----------
temperature : float
    ``T = m <v^2>/3`` of the bath (an energy), positive.
rate : float
    Resamplings per particle per unit time, positive.
    Under Lees-Edwards boundaries (``shear_rate``) the new velocity is drawn about the
    local flow ``shear_rate (y - L_y/2) e_x``: ``temperature`` is that of the peculiar
    velocities.
rot_temperature : float, optional
    Temperature of the angular velocities drawn (``I <w^2>/2`` for needles, ``I <w^2>/3``
    for spheres); default ``temperature``. Ignored for spheres that carry no spin.
seed : int, optional
    As for ``WhiteNoise``.
"""

#: default kicks per particle per mean free time of the scene at the start (``WhiteNoise``)
KICKS_PER_MEAN_FREE_TIME = 20.0

#: the state of a drive, one record: the time of its next event on the engine's clock,
#: the events and the particles changed so far, and the energy it has put in
DRIVE_STATE = np.dtype([("next_time", np.float64), ("events", np.int64),
                        ("changed", np.int64), ("energy_in", np.float64)], align=True)

#: compiled forms. ``rate``: drive events per unit time in the whole scene;
#: ``impulse``: standard deviation of one component of a kick's impulse ``dp``;
#: ``spin_impulse``: the same for the angular impulse ``d(I w)``
WhiteNoiseKicks = namedtuple("WhiteNoiseKicks", ["rate", "impulse", "spin_impulse",
                                                 "state", "rng"])
AndersenResample = namedtuple("AndersenResample", ["rate", "temperature", "rot_temperature",
                                                   "state", "rng"])

#: name of each public driving, as a frame records it (``atoms.info["driving"]``)
NAMES = {NoDriving: "none", WhiteNoise: "white noise", Andersen: "andersen"}


# ---------------------------------------------------------------------------------------
# validation and the compiled form

def _number(name, value, positive, allow_none=False):
    if value is None and allow_none:
        return None
    kind = "a positive finite number" if positive else "a non-negative finite number"
    if not is_real(value):
        raise InputTypeError(f"{name} must be {kind}, not {type_name(value)}")
    value = float(value)
    if not (math.isfinite(value) and (value > 0.0 if positive else value >= 0.0)):
        raise ValueError(f"{name} must be {kind}, got {value!r}")
    return value


def _seed(name, seed):
    if seed is None:
        return None
    try:
        np.random.SeedSequence(seed)
    except (TypeError, ValueError):
        raise InputTypeError(f"{name}.seed must be None or a non-negative integer, not "
                             f"{type_name(seed)}") from None
    return seed


def check_driving(driving, model):
    """``driving`` checked for the scene's particle ``model``, as a clean tuple of its kind.

    Raises
    ------
    ValueError
        Naming the field (``driving``, ``heating_rate``, ...), for another object, a value
        out of range, or angular driving of particles that carry no spin.
    """
    if driving is None or type(driving) is NoDriving:
        return NoDriving()
    if type(driving) is WhiteNoise:
        heat = _number("WhiteNoise.heating_rate", driving.heating_rate, False)
        rot = _number("WhiteNoise.rot_heating_rate", driving.rot_heating_rate, False)
        if heat == 0.0 and rot == 0.0:
            raise ValueError("WhiteNoise.heating_rate and rot_heating_rate are both 0: "
                             "that is NoDriving()")
        if rot > 0.0 and model.rotational_dof == 0:
            raise ValueError(f"WhiteNoise.rot_heating_rate: {model.name} carry no spin "
                             "to kick (spheres that spin: sphere_gas(..., "
                             "rot_temperature=...))")
        rate = _number("WhiteNoise.kick_rate", driving.kick_rate, True, allow_none=True)
        return WhiteNoise(heat, rot, rate, _seed("WhiteNoise", driving.seed))
    if type(driving) is Andersen:
        t = _number("Andersen.temperature", driving.temperature, True)
        rate = _number("Andersen.rate", driving.rate, True)
        rot = _number("Andersen.rot_temperature", driving.rot_temperature, False,
                      allow_none=True)
        return Andersen(t, rate, t if rot is None else rot, _seed("Andersen", driving.seed))
    raise InputTypeError(f"driving must be NoDriving(), WhiteNoise(...) or Andersen(...) "
                         f"(ase_needles.driving), not {type_name(driving)}")


def compile_driving(driving, mass, inertia, rotational_dof, mean_free_time, info=None):
    """The compiled form of a checked ``driving`` for the engine (``None`` for
    ``NoDriving``).

    Parameters
    ----------
    driving : NoDriving, WhiteNoise or Andersen
        Checked (``check_driving``).
    mass, inertia : ndarray (n,)
        Masses and inertias of the particles (``inertia`` ``None`` without spin).
    rotational_dof : int
        Rotational degrees of freedom per particle (2 needles, 3 spinning spheres).
    mean_free_time : float
        Of the scene now: the default kick rate is ``KICKS_PER_MEAN_FREE_TIME`` per it.
    info : dict, optional
        A resumed frame's ``atoms.info``: a driving of the same kind without a seed
        continues the generator it records (``driving_rng``).
    """
    if type(driving) is NoDriving:
        return None
    n = len(mass)
    state = np.zeros(1, DRIVE_STATE)
    rng = _resumed_rng(driving, info)
    if rng is None:
        rng = seed_state(driving.seed)
    if type(driving) is WhiteNoise:
        if n < 2:
            raise ValueError(f"driving=WhiteNoise(...): a kick is given to a pair, and the "
                             f"scene has {n} particle(s)")
        rate = driving.kick_rate
        if rate is None and info is not None and info.get("driving") == "white noise":
            rate = float(info.get("kick_rate", 0.0)) or None  # a resumed run's rate
        if rate is None:
            if not (0.0 < mean_free_time < math.inf):
                raise ValueError("WhiteNoise.kick_rate: the scene is at rest (no mean free "
                                 "time to set it by); give kick_rate")
            rate = KICKS_PER_MEAN_FREE_TIME / mean_free_time
        # a pair kick counts for both: pair kicks come at N rate / 2; each gives
        # 3/2 s^2 (1/m_i + 1/m_j) on average, 3 s^2 <1/m> over random pairs
        pair_rate = 0.5 * n * rate
        inv_m = float(np.mean(1.0 / np.asarray(mass, dtype=float)))
        impulse = math.sqrt(driving.heating_rate * n / (3.0 * pair_rate * inv_m))
        spin = 0.0
        if driving.rot_heating_rate > 0.0:
            inv_i = float(np.mean(1.0 / np.asarray(inertia, dtype=float)))
            # each of the two gets dof s_w^2 / (2 I)
            spin = math.sqrt(driving.rot_heating_rate * n
                             / (pair_rate * rotational_dof * inv_i))
        compiled = WhiteNoiseKicks(pair_rate, impulse, spin, state, rng)
    else:
        compiled = AndersenResample(n * driving.rate, driving.temperature,
                                    driving.rot_temperature, state, rng)
    # the first event, from now on the engine's clock (0 at a build)
    _first_time(compiled)
    return compiled


def _first_time(compiled):
    state = compiled.state[0]
    state["next_time"] = -math.log(1.0 - float(uniform(compiled.rng))) / compiled.rate


def _resumed_rng(driving, info):
    if info is None or driving.seed is not None:
        return None
    if info.get("driving") != NAMES[type(driving)] or "driving_rng" not in info:
        return None
    return state_from_text(info["driving_rng"])


def describe(driving, compiled, n):
    """``atoms.info`` entries that record the driving of ``n`` particles in a frame: its
    kind, parameters and the generator's state now (``driving_rng``, 64 hexadecimal
    digits), so that a resumed run goes on with the same stream."""
    if compiled is None:
        return {}
    out = {"driving": NAMES[type(driving)]}
    if type(driving) is WhiteNoise:
        out["heating_rate"] = float(driving.heating_rate)
        out["rot_heating_rate"] = float(driving.rot_heating_rate)
        out["kick_rate"] = 2.0 * float(compiled.rate) / n
    else:
        out["bath_temperature"] = float(driving.temperature)
        out["bath_rate"] = float(compiled.rate) / n
    out["driving_rng"] = state_to_text(compiled.rng)
    return out


#: every ``atoms.info`` entry ``describe`` may write
INFO_KEYS = ("driving", "heating_rate", "rot_heating_rate", "kick_rate", "bath_temperature",
             "bath_rate", "driving_rng")


# ---------------------------------------------------------------------------------------
# compiled: what the loop calls on a drive (``engine.loop.advance``)

def pick(driving, n):
    """The particles of ``n`` the next drive event changes: ``(i, j)``, ``j = -1`` for one."""


def kick(p, driving, i, j, flow):
    """Change ``i`` (and ``j``), both moved to the event's time; return the energy put in.

    ``flow`` is the streaming velocity along x at ``i``'s position (Lees-Edwards
    boundaries, ``engine.boundaries.flow_velocity``; 0 elsewhere): the centre of an
    Andersen draw. White-noise kicks change velocities by impulses, the same in every
    frame, and do not read it."""


def schedule(driving, t):
    """Draw the time of the next drive event after the one at ``t``."""


def spin_kick(p, i, amplitude, s):
    """An angular impulse of ``amplitude`` per component to ``i``, perpendicular to the
    axis of a needle; the energy put in (0 for particles without spin)."""


def spin_resample(p, i, temperature, s):
    """``i``'s angular velocity drawn at ``temperature``; the energy put in."""


def _fields(p):
    return p.instance_class._fields if isinstance(p, types.BaseNamedTuple) else ()


@overload(spin_kick, jit_options=JIT, inline="always")
def _ov_spin_kick(p, i, amplitude, s):
    names = _fields(p)
    if "angular_velocity" not in names:
        def none(p, i, amplitude, s):
            return 0.0
        return none
    needle = "axis" in names

    def impl(p, i, amplitude, s):
        a, b = normal_pair(s)
        c, _ = normal_pair(s)
        dl = (amplitude * a, amplitude * b, amplitude * c)
        if needle:
            u = row(p.axis, i)
            dl = axpy(-dot(dl, u), u, dl)  # a thin rod takes no spin about its axis
        w = row(p.angular_velocity, i)
        w2 = axpy(1.0 / p.inertia[i], dl, w)
        store(p.angular_velocity, i, w2)
        return dot(dl, w) + 0.5 * dot(dl, dl) / p.inertia[i]
    return impl


@overload(spin_resample, jit_options=JIT, inline="always")
def _ov_spin_resample(p, i, temperature, s):
    names = _fields(p)
    if "angular_velocity" not in names:
        def none(p, i, temperature, s):
            return 0.0
        return none
    needle = "axis" in names

    def impl(p, i, temperature, s):
        sd = math.sqrt(temperature / p.inertia[i])
        a, b = normal_pair(s)
        c, _ = normal_pair(s)
        w2 = (sd * a, sd * b, sd * c)
        if needle:
            u = row(p.axis, i)
            w2 = axpy(-dot(w2, u), u, w2)
        w = row(p.angular_velocity, i)
        store(p.angular_velocity, i, w2)
        return 0.5 * p.inertia[i] * (dot(w2, w2) - dot(w, w))
    return impl


def _is(driving, cls):
    return isinstance(driving, types.BaseNamedTuple) and driving.instance_class is cls


def _pick_white(driving, n):
    return pick_pair(driving.rng, n)


def _pick_andersen(driving, n):
    return int(uniform(driving.rng) * n), -1


def _kick_white(p, driving, i, j, flow):
    s = driving.rng
    a, b = normal_pair(s)
    c, _ = normal_pair(s)
    k = driving.impulse
    dp = (k * a, k * b, k * c)
    vi, vj = row(p.vel, i), row(p.vel, j)
    mi, mj = p.mass[i], p.mass[j]
    store(p.vel, i, axpy(1.0 / mi, dp, vi))
    store(p.vel, j, axpy(-1.0 / mj, dp, vj))
    # exact for the kick: dp . (v_i - v_j) + |dp|^2 (1/m_i + 1/m_j) / 2
    de = dot(dp, sub(vi, vj)) + 0.5 * dot(dp, dp) * (1.0 / mi + 1.0 / mj)
    if driving.spin_impulse > 0.0:
        de += spin_kick(p, i, driving.spin_impulse, s)
        de += spin_kick(p, j, driving.spin_impulse, s)
    return de


def _kick_andersen(p, driving, i, j, flow):
    s = driving.rng
    sd = math.sqrt(driving.temperature / p.mass[i])
    a, b = normal_pair(s)
    c, _ = normal_pair(s)
    v2 = (sd * a, sd * b, sd * c)
    if flow != 0.0:
        # thermostatted uniform shear flow: the bath moves with the local flow (the
        # test keeps the unsheared draw, and its digest, bit for bit)
        v2 = (v2[0] + flow, v2[1], v2[2])
    v = row(p.vel, i)
    store(p.vel, i, v2)
    de = 0.5 * p.mass[i] * (dot(v2, v2) - dot(v, v))
    return de + spin_resample(p, i, driving.rot_temperature, s)


def _schedule(driving, t):
    st = driving.state[0]
    st.next_time = t - math.log(1.0 - uniform(driving.rng)) / driving.rate


#: compiled form: (pick, kick, schedule)
_DRIVES = {WhiteNoiseKicks: (_pick_white, _kick_white, _schedule),
           AndersenResample: (_pick_andersen, _kick_andersen, _schedule)}


def _drive_of(driving):
    if isinstance(driving, types.BaseNamedTuple) and driving.instance_class in _DRIVES:
        return _DRIVES[driving.instance_class]
    raise TypeError(f"not a compiled driving: {driving}")


@overload(pick, jit_options=JIT, inline="always")
def _ov_pick(driving, n):
    return _drive_of(driving)[0]


@overload(kick, jit_options=JIT, inline="always")
def _ov_kick(p, driving, i, j, flow):
    return _drive_of(driving)[1]


@overload(schedule, jit_options=JIT, inline="always")
def _ov_schedule(driving, t):
    return _drive_of(driving)[2]


__all__ = ["NoDriving", "WhiteNoise", "Andersen", "KICKS_PER_MEAN_FREE_TIME",
           "check_driving", "compile_driving", "describe"]

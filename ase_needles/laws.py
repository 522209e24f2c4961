"""Collision laws: how much of the contact-point velocity a collision gives back.

A law is a small named tuple of numbers handed to the compiled loop; its type decides,
when numba compiles the loop, which of a particle model's collision kernels runs
(``rule``: ``"smooth"``, the impulse along the normal only, or ``"rough"``, the full
impulse ``M J = V' - V``; ``docs/collision_rules.md``), so a smooth scene compiles no
tangential arithmetic. Inside a kernel, ``normal_restitution(law, vn)`` gives ``e`` for
the normal impact speed and ``tangential_restitution(law)`` gives ``beta``.

- ``Smooth(restitution)``: constant ``e``, ``beta = -1`` (the paper's smooth particles);
- ``Rough(restitution, tangential_restitution)``: constant ``e`` and ``beta``;
- ``Viscoelastic(delta)``: ``e`` of viscoelastic spheres, a function of the normal impact
  speed (``viscoelastic_restitution``; ``docs/viscoelastic.md``), ``beta = -1``;
- ``RoughViscoelastic(delta, tangential_restitution)``: the same ``e`` with a constant
  ``beta``.

A new law is a named tuple, its two functions, and ``register``.
"""

import math
from collections import namedtuple
from dataclasses import dataclass

import numpy as np
from numba import types
from numba.extending import overload

from .errors import InputTypeError, is_real, type_name
from .vec import JIT

Smooth = namedtuple("Smooth", ["restitution"])
Rough = namedtuple("Rough", ["restitution", "tangential_restitution"])
Viscoelastic = namedtuple("Viscoelastic", ["delta"])
Viscoelastic.__doc__ = """Restitution of viscoelastic spheres: ``e`` falls with the impact speed.

``e(g) = 1 - C1 x + C2 x^2`` with ``x = delta * g**(1/5)``, ``g = |V . n|`` the normal
speed of the contact points before the collision, and the coefficients of Schwager &
Poeschel, PRE 57, 650 (1998) and Ramirez et al., PRE 60, 4465 (1999):
``C1 = Gamma(3/5) sqrt(pi) / (2**(1/5) 5**(2/5) Gamma(21/10)) = 1.15345`` and
``C2 = 3/5 C1**2 = 0.79827`` (``VISCOELASTIC_C1``, ``VISCOELASTIC_C2``). ``e -> 1`` as
``g -> 0``. The two-term series has its minimum ``e = 7/12`` at
``x = C1 / (2 C2) = 0.7225`` (``VISCOELASTIC_X_MAX``) and rises again beyond it, which no
viscoelastic contact does: there ``e`` is held at ``7/12`` (clamped), so ``e`` never
increases with ``g`` and stays in ``[7/12, 1]``. The series is within 2% of the
viscoelastic contact itself up to ``x = 0.4`` (``e = 0.66``; ``docs/viscoelastic.md``).

Parameters
----------
delta : float
    ``A alpha**(2/5)``, non-negative, in units of speed**(-1/5): the dissipative
    constant ``A`` of the contact force ``F = rho (xi**(3/2) + (3/2) A xi**(1/2) dxi/dt)``
    (Brilliantov, Spahn, Hertzsch & Poeschel, PRE 53, 5382 (1996)) and
    ``alpha = (3/2)**(3/2) Y sqrt(R_eff) / (m_eff (1 - nu**2))``. 0 is elastic.
    ``viscoelastic_law(restitution, speed)`` gives the ``delta`` with a chosen ``e`` at a
    chosen speed.
"""
RoughViscoelastic = namedtuple("RoughViscoelastic", ["delta", "tangential_restitution"])
RoughViscoelastic.__doc__ = """``Viscoelastic``'s ``e(g)`` with a constant tangential
restitution ``beta`` in ``[-1, 1]`` (``make_law(Viscoelastic(delta), beta)``)."""

#: first coefficient of the viscoelastic series (Schwager & Poeschel 1998: 1.15344), in a
#: closed form that tests/test_viscoelastic.py checks against the contact equation
VISCOELASTIC_C1 = (math.gamma(0.6) * math.sqrt(math.pi)
                   / (2.0**0.2 * 5.0**0.4 * math.gamma(2.1)))
#: second coefficient, ``3/5 C1**2`` (0.79826 in Ramirez, Poeschel, Brilliantov & Schwager
#: 1999)
VISCOELASTIC_C2 = 0.6 * VISCOELASTIC_C1**2
#: ``x = delta g**(1/5)`` where the two-term series turns; ``e`` is held beyond it
VISCOELASTIC_X_MAX = VISCOELASTIC_C1 / (2.0 * VISCOELASTIC_C2)
#: the smallest ``e`` of the law, the series at ``VISCOELASTIC_X_MAX`` (7/12)
VISCOELASTIC_E_MIN = 1.0 - VISCOELASTIC_C1**2 / (4.0 * VISCOELASTIC_C2)


@dataclass(frozen=True)
class LawSpec:
    """A registered law: its tuple class, the collision kernel it needs, its compiled
    ``e(vn)`` and ``beta``, and the ``atoms.info`` entries of its normal part."""

    cls: type
    rule: str
    normal: object
    tangential: object
    info: object = None


_LAWS = {}
#: every ``atoms.info`` entry a registered law may write (``describe``)
_INFO_KEYS = {"restitution", "tangential_restitution"}


def register(cls, rule, normal, tangential, info=None, keys=()):
    """Register a law tuple ``cls`` with ``rule`` (``"smooth"`` or ``"rough"``) and the
    plain functions ``normal(law, vn) -> e`` and ``tangential(law) -> beta`` (compiled
    inline into the collision kernels).

    ``info(law) -> dict`` gives the frame entries of the law's normal part
    (``describe``); by default ``{"restitution": law.restitution}``. ``keys`` names the
    entries it writes besides ``restitution``, so that a frame carried on under another
    law loses them (``info_keys``).
    """
    _LAWS[cls] = LawSpec(cls, rule, normal, tangential, info)
    _INFO_KEYS.update(keys)


def info_keys():
    """Every ``atoms.info`` entry any registered law writes: what a dynamics clears
    before it writes its own law's (``describe``)."""
    return frozenset(_INFO_KEYS)


def law_of_type(numba_type):
    """The ``LawSpec`` of a law's numba type (at compile time)."""
    if isinstance(numba_type, types.BaseNamedTuple) and numba_type.instance_class in _LAWS:
        return _LAWS[numba_type.instance_class]
    raise TypeError(f"not a registered collision law: {numba_type}")


def normal_restitution(law, vn):
    """``e`` of a collision with normal relative velocity ``vn`` (compiled only)."""


def tangential_restitution(law):
    """``beta`` of a collision (compiled only)."""


@overload(normal_restitution, jit_options=JIT, inline="always")
def _ov_normal(law, vn):
    return law_of_type(law).normal


@overload(tangential_restitution, jit_options=JIT, inline="always")
def _ov_tangential(law):
    return law_of_type(law).tangential


def _constant_e(law, vn):
    return law.restitution


def _smooth_beta(law):
    return -1.0


def _rough_beta(law):
    return law.tangential_restitution


def _viscoelastic_e(law, vn):
    # plain arithmetic, inlined into the collision kernels (no arrays: _nrt=False)
    x = law.delta * abs(vn) ** 0.2
    if x >= VISCOELASTIC_X_MAX:
        return VISCOELASTIC_E_MIN
    return 1.0 - x * (VISCOELASTIC_C1 - VISCOELASTIC_C2 * x)


def _viscoelastic_info(law):
    # a frame's "restitution" is a number only for a constant e
    return {"restitution": "viscoelastic", "viscoelastic_delta": float(law.delta)}


register(Smooth, "smooth", _constant_e, _smooth_beta)
register(Rough, "rough", _constant_e, _rough_beta)
register(Viscoelastic, "smooth", _viscoelastic_e, _smooth_beta, _viscoelastic_info,
         keys=("viscoelastic_delta",))
register(RoughViscoelastic, "rough", _viscoelastic_e, _rough_beta, _viscoelastic_info,
         keys=("viscoelastic_delta",))


def viscoelastic_restitution(delta, speed):
    """``e`` of ``Viscoelastic(delta)`` at normal impact speeds ``speed`` (NumPy).

    The same arithmetic as the compiled law, for arrays: ``1 - C1 x + C2 x**2`` with
    ``x = delta |speed|**(1/5)``, held at ``VISCOELASTIC_E_MIN`` beyond
    ``x = VISCOELASTIC_X_MAX``.

    Parameters
    ----------
    delta : float
        The law's ``delta`` (speed**(-1/5)).
    speed : array_like
        Normal impact speeds ``|V . n|`` (the sign is ignored).

    Returns
    -------
    ndarray or float
        ``e``, in ``[VISCOELASTIC_E_MIN, 1]``.
    """
    x = delta * np.abs(np.asarray(speed, dtype=float)) ** 0.2
    e = np.where(x >= VISCOELASTIC_X_MAX, VISCOELASTIC_E_MIN,
                 1.0 - x * (VISCOELASTIC_C1 - VISCOELASTIC_C2 * x))
    return e[()] if e.ndim == 0 else e


def viscoelastic_law(restitution, speed):
    """The ``Viscoelastic`` law whose ``e`` at the normal impact speed ``speed`` is
    ``restitution``.

    Parameters
    ----------
    restitution : float
        ``e`` at ``speed``, in ``[VISCOELASTIC_E_MIN, 1]`` (7/12 to 1: the range of the law).
    speed : float
        A positive normal impact speed, e.g. ``2 sqrt(T/m)``, the r.m.s. normal speed of
        the collisions in a gas at temperature ``T`` (Maxwellian).

    Returns
    -------
    Viscoelastic
        With ``delta = x / speed**(1/5)``, ``x`` the smaller root of
        ``1 - C1 x + C2 x**2 = restitution``.

    Raises
    ------
    ValueError
        Naming the parameter, for a value out of range (``InputTypeError``, also a
        ``TypeError``, for one that is not a number).
    """
    e = _number("restitution", restitution, VISCOELASTIC_E_MIN, 1.0)
    if not is_real(speed):
        raise InputTypeError(f"speed must be a positive finite number, not {type_name(speed)}")
    if not 0.0 < float(speed) < math.inf:
        raise ValueError(f"speed must be a positive finite number, got {speed!r}")
    c1, c2 = VISCOELASTIC_C1, VISCOELASTIC_C2
    # the smaller root, written without cancellation as e -> 1
    x = 2.0 * (1.0 - e) / (c1 + math.sqrt(max(c1 * c1 - 4.0 * c2 * (1.0 - e), 0.0)))
    return Viscoelastic(x / float(speed) ** 0.2)


def _number(name, value, lo, hi):
    if not is_real(value):
        raise InputTypeError(f"{name} must be a number in [{lo:g}, {hi:g}], not "
                             f"{type_name(value)}")
    if not (lo <= float(value) <= hi):
        raise ValueError(f"{name} must be in [{lo:g}, {hi:g}], got {value!r}")
    return float(value)


_ACCEPTED = ("one number in [0, 1] (a constant e) or a collision law such as "
             "laws.Viscoelastic(delta) (e depending on the impact speed)")


def _normal_part(restitution):
    """``restitution`` checked: a float ``e`` or a ``Viscoelastic`` with a float delta."""
    # the exact class: another tuple with a field "delta" is not this law
    if type(restitution) is Viscoelastic:
        delta = restitution.delta
        if not is_real(delta):
            raise InputTypeError(f"restitution={restitution!r}: delta must be a finite "
                                 f"number >= 0 (speed**(-1/5)), not {type_name(delta)}")
        if not 0.0 <= float(delta) < math.inf:
            raise ValueError(f"restitution={restitution!r}: delta must be a finite number "
                             f">= 0 (speed**(-1/5)), got {delta!r}")
        return Viscoelastic(float(delta))
    if not is_real(restitution):
        # an array or a list is most likely one e per particle or per pair, which no
        # law here has: say so rather than call it out of range
        per = (" (one e holds for every collision)"
               if type(restitution) in (list, tuple) or isinstance(restitution, np.ndarray)
               else "")
        raise InputTypeError(f"restitution must be {_ACCEPTED}, not "
                             f"{type_name(restitution)}{per}")
    return _number("restitution", restitution, 0.0, 1.0)


def make_law(restitution, tangential_restitution=-1.0):
    """The law tuple for the dynamics' ``restitution`` and ``tangential_restitution``.

    Parameters
    ----------
    restitution : float or Viscoelastic
        Normal restitution: a constant ``e`` in ``[0, 1]``, or ``Viscoelastic(delta)``
        for ``e`` depending on the normal impact speed.
    tangential_restitution : float
        ``beta`` in ``[-1, 1]``: -1 smooth (the default), +1 perfectly rough.

    Returns
    -------
    Smooth, Rough, Viscoelastic or RoughViscoelastic
        The smooth law for ``beta = -1`` exactly, so that smooth scenes run the smooth
        kernels.

    Raises
    ------
    ValueError
        Naming the parameter, for a value out of range or NaN.
    ase_needles.errors.InputTypeError
        Naming the parameter, for a type not accepted (arrays, lists, callables, strings,
        None, other laws); a ``TypeError`` and a ``ValueError``.
    """
    normal = _normal_part(restitution)
    beta = _number("tangential_restitution", tangential_restitution, -1.0, 1.0)
    if isinstance(normal, Viscoelastic):
        return normal if beta == -1.0 else RoughViscoelastic(normal.delta, beta)
    if beta == -1.0:
        return Smooth(normal)
    return Rough(normal, beta)


def is_rough(law):
    """Whether ``law`` needs the rough kernels (a tangential impulse)."""
    return _LAWS[type(law)].rule == "rough"


def restitution_of(law):
    """The constant ``e`` of a law, ``nan`` for a law whose ``e`` depends on the impact."""
    return float(law.restitution) if _LAWS[type(law)].normal is _constant_e else float("nan")


def tangential_of(law):
    """``beta`` of a law with a constant one (-1 for smooth laws)."""
    return float(law.tangential_restitution) if is_rough(law) else -1.0


def describe(law):
    """``atoms.info`` entries that record the law in a frame.

    ``restitution`` is the number ``e`` of a constant law; for a viscoelastic one it is
    the string ``"viscoelastic"`` and ``viscoelastic_delta`` gives ``delta``. Rough laws
    add ``tangential_restitution``.
    """
    info = _LAWS[type(law)].info
    out = {"restitution": float(law.restitution)} if info is None else info(law)
    if is_rough(law):
        out["tangential_restitution"] = float(law.tangential_restitution)
    return out


__all__ = ["Smooth", "Rough", "make_law", "register", "normal_restitution",
           "tangential_restitution", "restitution_of", "tangential_of", "is_rough",
           "describe", "info_keys", "law_of_type"]

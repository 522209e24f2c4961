"""The package's input errors, and the type check of a single number.

Every bad input is refused before any work with an exception that names the field. A
value out of range is a ``ValueError``; a value of the wrong type (a string where a
number belongs, an array where one number belongs, ``None``) is an ``InputTypeError``,
which is both a ``TypeError`` (what it is) and a ``ValueError`` (so that code written
``except ValueError`` around its input keeps catching every refusal).
"""

import math
import numbers

import numpy as np


class InputTypeError(TypeError, ValueError):
    """An input of the wrong type; the message names the field, the type given and the
    types accepted."""


def type_name(value):
    """How a message describes the type of ``value``: ``"str ('0.8')"``,
    ``"ndarray of shape (2,)"``."""
    if isinstance(value, np.ndarray):
        return f"{type(value).__name__} of shape {value.shape} and dtype {value.dtype}"
    text = repr(value)
    if len(text) > 60:
        text = text[:57] + "..."
    return f"{type(value).__name__} ({text})"


def is_real(value):
    """Whether ``value`` is one real number: Python or NumPy integers and floats; not
    ``bool``, complex, strings or arrays (a 0-d array too: where one number belongs,
    an array is most likely a mistake)."""
    if isinstance(value, (bool, np.bool_, np.ndarray)):
        return False
    return isinstance(value, (numbers.Real, np.integer, np.floating))


def real(name, value, accepted="a number"):
    """``value`` as a float, or an ``InputTypeError`` saying that ``name`` must be
    ``accepted`` and what it got instead.

    Parameters
    ----------
    name : str
        The field, as the user spells it (``"timestep"``).
    value : object
        What the user gave.
    accepted : str
        What the field accepts, for the message (``"a positive number"``).

    Returns
    -------
    float
    """
    if not is_real(value):
        raise InputTypeError(f"{name} must be {accepted}, not {type_name(value)}")
    return float(value)


def integer(name, value, accepted="an integer"):
    """``value`` as an int (an integral float such as ``10.0`` too), or an
    ``InputTypeError`` naming ``name``."""
    if isinstance(value, (bool, np.bool_)) or not (
            isinstance(value, (numbers.Integral, np.integer))
            or (is_real(value) and float(value).is_integer())):
        raise InputTypeError(f"{name} must be {accepted}, not {type_name(value)}")
    return int(value)


def require_positive(name, value):
    """``value``, a positive finite number, as a float (else an error naming ``name``:
    an ``InputTypeError`` for what is not one real number, strings and bools included,
    a ``ValueError`` for a number out of range)."""
    x = real(name, value, "a positive finite number")
    if not (x > 0 and math.isfinite(x)):
        raise ValueError(f"{name} must be positive and finite, got {value!r}")
    return x


def require_nonnegative(name, value):
    """``value``, a non-negative finite number, as a float."""
    x = real(name, value, "a non-negative finite number")
    if not (x >= 0 and math.isfinite(x)):
        raise ValueError(f"{name} must be non-negative and finite, got {value!r}")
    return x


def require_count(name, value):
    """``value``, a positive whole number (a count: of particles, of points), as an int."""
    n = integer(name, value, "a positive integer")
    if n < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return n


__all__ = ["InputTypeError", "type_name", "is_real", "real", "integer", "require_positive",
           "require_nonnegative", "require_count"]

"""The flow of uniform shear: ``u_f = a (r_g - r_g0)`` along the flow axis ``f``, varying
along the gradient axis ``g`` (``docs/shear.md``, ``docs/lees_edwards.md``).

Plain NumPy and nothing of the package, so that the dynamics (``add_shear_profile``, the
logger's peculiar temperature), the observables (``rheology``) and the thermostat share
one convention without importing each other: ``r_g`` is brought into the primary box
``[0, L_g)``, where the engine keeps its positions, and the flow is at rest at
``r_g0 = L_g / 2`` unless told otherwise.
"""

import numpy as np

_AXIS = {"x": 0, "y": 1, "z": 2}


def _axis(name, value):
    if isinstance(value, str) and value in _AXIS:
        return _AXIS[value]
    if isinstance(value, (int, np.integer)) and 0 <= int(value) < 3:
        return int(value)
    raise ValueError(f"{name} must be 'x', 'y', 'z' or 0, 1, 2, got {value!r}")


def _plane(flow, gradient):
    f, g = _axis("flow", flow), _axis("gradient", gradient)
    if f == g:
        raise ValueError(f"flow and gradient must be different axes, got {flow!r} twice")
    return f, g


def flow_velocity(positions, lattice, shear_rate, flow="x", gradient="y", origin=None):
    """The streaming velocity ``u_f = a (r_g - r_g0)`` at each position, ``(N, 3)``.

    ``r_g`` is the position's gradient coordinate brought into the primary box
    ``[0, L_g)`` (the box's height along the gradient axis, ``lattice[g, g]`` of a cell
    whose tilt, if any, is along the flow); ``origin`` is ``r_g0``, by default the middle
    of the box ``L_g / 2``, where the flow is at rest.
    """
    f, g = _plane(flow, gradient)
    lattice = np.asarray(lattice, dtype=np.float64)
    height = lattice[g, g]
    r = np.asarray(positions, dtype=np.float64)[:, g]
    r = r - height * np.floor(r / height)
    r0 = 0.5 * height if origin is None else float(origin)
    u = np.zeros((len(r), 3))
    u[:, f] = float(shear_rate) * (r - r0)
    return u


def peculiar_temperature(masses, velocities, positions, lattice, shear_rate):
    """The translational temperature ``sum m c^2 / (3 N)`` of the velocities ``c = v - u(r)``
    relative to the flow of ``shear_rate`` (flow along x, gradient along y, at rest in the
    middle of the box), with nothing else subtracted, as ``rheology.kinetic_stress``."""
    c = np.asarray(velocities, dtype=np.float64) - flow_velocity(positions, lattice,
                                                                 shear_rate)
    m = np.asarray(masses, dtype=np.float64)
    return float(np.sum(m[:, None] * c * c)) / (3.0 * len(m))


__all__ = ["flow_velocity", "peculiar_temperature"]

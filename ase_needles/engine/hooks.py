"""What the event loop asks of a particle model and of a collision law.

The loop (``engine.loop``) is written once; each call below is resolved when numba
compiles the loop for a scene, by the type of the particle state (a model's named tuple)
and of the collision law, through the registry of kernels here (filled by
``ase_needles.models.register``) and the laws' registry (``ase_needles.laws``). So a
scene compiles only its own model's kernels, a sphere scene carries no rotation state,
and a smooth scene runs no tangential arithmetic, without a branch on the kind of
particle or law inside the loop. A new model registers its kernels and needs nothing
here.

The stubs' bodies are never run: numba replaces each call by the registered kernel
(``numba.extending.overload``).
"""

import numpy as np
from numba import types
from numba.extending import overload

from ..laws import law_of_type
from ..vec import JIT
from .boundaries import boundary_of_type

#: LLVM inlines these hooks into the loop (its ``alwaysinline``), numba compiles them once:
#: numba's own inlining (``inline="always"``) typed and lowered the model's code again
#: inside every caller, a third of a cold start, for the same machine code
FORCE_INLINE = {**JIT, "forceinline": True}

#: the compiled hooks of every registered particle model, by its engine state's class
_KERNELS = {}


def register_kernels(state_class, kernels):
    """Make ``kernels`` (a namespace with ``move_to``, ``pair_time``, ``finish_scan``
    (``None``: nothing deferred), ``kinetic_energy`` and ``collide``, a dict from a law's
    rule to a kernel) the hooks of the engine state ``state_class`` (``models.register``
    calls this)."""
    _KERNELS[state_class] = kernels


def _kernels(state_type):
    """The hooks of the model whose engine state has the numba type ``state_type``."""
    if isinstance(state_type, types.BaseNamedTuple) and state_type.instance_class in _KERNELS:
        return _KERNELS[state_type.instance_class]
    raise TypeError(f"no particle model has the engine state {state_type}")


def move_to(p, i, t):
    """Advance particle ``i``'s reference state to time ``t`` (free flight)."""


def pair_time(p, bk, i, j, shift, now, horizon):
    """Contact time of ``i`` (at ``now``) with ``j``'s image ``+shift`` before
    ``horizon``, or ``inf``; and a ``PairStatus``.

    Nothing here writes to memory: a store in the loop over candidates (a counter) made
    every candidate reload the particle's own state (measured: +50% per sphere prediction).
    """


def finish_scan(p, bk, boundary, i, now, best, partner, kind, tally):
    """Complete a scan of cells for ``i``: search the pairs that ``pair_time`` deferred
    (with the relative position and velocity of the partner's image kept at defer time)
    and return the updated ``(best, partner, kind, tally)``."""


def collide(p, bk, law, i, j, elastic):
    """Apply the collision law to ``i`` and ``j`` (both at the contact time; elastic and
    smooth if ``elastic``, the TC model); return the energy lost and the normal relative
    velocity ``V . n`` before the collision."""


def kinetic_energy(p):
    """Total kinetic energy of the particles (translation and rotation)."""


def wall_time(p, bk, boundary, i, now, best):
    """Earliest contact of ``i`` (at ``now``) with a wall of ``boundary`` before
    ``best``: ``(time, face, undecided)``; ``(inf, -1, False)`` for none, and always for a
    boundary without walls (``engine.boundaries``). ``undecided``: the search stopped at
    ``time`` without a contact before it (search again from there)."""


def wall_collide(p, bk, boundary, i, face, elastic):
    """Apply the wall of ``face`` to ``i`` (at the contact time; elastic if ``elastic``,
    the TC model); return the energy lost (negative: gained from a thermal wall)."""


def prefetch_second(p):
    """Whether the model's predictions also prefetch the second particle of each cell
    (``cells.prefetch_cells``): a constant of the model's kernels (``prefetch_second``,
    default ``False``), so the other models compile none of it (the spheres lost 5% to
    a pass skipped at run time, 11% to one taken, in paired A/B runs)."""


@overload(prefetch_second, jit_options=FORCE_INLINE)
def _ov_prefetch_second(p):
    if getattr(_kernels(p), "prefetch_second", False):
        return _yes
    return _no


def _yes(p):
    return True


def _no(p):
    return False


@overload(move_to, jit_options=FORCE_INLINE)
def _ov_move_to(p, i, t):
    return _kernels(p).move_to


@overload(pair_time, jit_options=FORCE_INLINE)
def _ov_pair_time(p, bk, i, j, shift, now, horizon):
    return _kernels(p).pair_time


def defers_pairs(p):
    """Whether the model's ``pair_time`` leaves pairs to ``finish_scan``: a constant of the
    model's kernels, ``False`` when its ``finish_scan`` is ``None`` (spheres). A
    prediction calls ``finish_scan`` only if so: a call that does nothing still passed
    the prediction's whole state, 470 instructions of arguments, 5-9% of the sphere
    loop's samples (``docs/performance.md``, "Spheres: where a collision's time
    goes")."""


@overload(defers_pairs, jit_options=FORCE_INLINE)
def _ov_defers_pairs(p):
    return _no if _kernels(p).finish_scan is None else _yes


def _nothing_deferred(p, bk, boundary, i, now, best, partner, kind, tally):
    return best, partner, kind, tally


# not inlined: numba's IR inlining of the needles' version (it reassigns its arguments)
# into the prediction lost the update of ``partner`` before it was stored, measured
@overload(finish_scan, jit_options=JIT)
def _ov_finish_scan(p, bk, boundary, i, now, best, partner, kind, tally):
    return _kernels(p).finish_scan or _nothing_deferred


@overload(collide, jit_options=FORCE_INLINE)
def _ov_collide(p, bk, law, i, j, elastic):
    return _kernels(p).collide[law_of_type(law).rule]


@overload(kinetic_energy, jit_options=JIT)
def _ov_kinetic_energy(p):
    return _kernels(p).kinetic_energy


def _no_wall_time(p, bk, boundary, i, now, best):
    return np.inf, -1, False


def _no_wall_collide(p, bk, boundary, i, face, elastic):
    return 0.0


@overload(wall_time, jit_options=FORCE_INLINE)
def _ov_wall_time(p, bk, boundary, i, now, best):
    if not boundary_of_type(boundary).walls:
        return _no_wall_time
    return _wall_kernel(p, "wall_time")


@overload(wall_collide, jit_options=FORCE_INLINE)
def _ov_wall_collide(p, bk, boundary, i, face, elastic):
    if not boundary_of_type(boundary).walls:
        return _no_wall_collide
    return _wall_kernel(p, "wall_collide")


def _wall_kernel(p, name):
    kernel = getattr(_kernels(p), name, None)
    if kernel is None:
        raise TypeError(f"the particle model of {p} has no wall kernels ({name})")
    return kernel

"""Particle models and their registry.

A particle model is one module here that owns everything particular to a kind of
particle: its per-particle arrays (their public names, validation, the trajectory
columns and the viewer columns), its scene builder, its engine state and compiled
kernels (free flight, pair prediction, the collision rules), its observables
(energies, temperatures, the mean free time) and the theory that belongs to it. The
engine (``engine.hooks``), the dynamics class, the file I/O and the analyses find a
model through the functions below and never ask which kind of particle they hold.

Registered: ``needles`` (``models.needles``), ``spheres`` and ``spinning spheres``
(``models.spheres``; spheres that carry ``angular_velocity`` and ``inertia``, which rough
collisions need). A new model is a new module defining a ``ParticleModel`` and calling
``register``, plus its import at the end of this file.
"""


class ParticleModel:
    """What a particle model tells the rest of the package (one instance per model).

    Attributes
    ----------
    name : str
        The model's name (``"needles"``, ``"spheres"``, ``"spinning spheres"``).
    particle : str
        What one particle is called in messages (``"needle"``, ``"sphere"``).
    kind : str
        The answer of ``scene_kind``: models of one family share it (``"spheres"``).
    markers : tuple of str
        Arrays whose presence says a scene is of this family.
    arrays : tuple of str
        The model's per-particle arrays besides ASE's positions, momenta and masses, in
        file order: all of them are state and all are required.
    moving : tuple of str
        Those of ``arrays`` that the dynamics changes (written back at every sample).
    rotational_dof : int
        Rotational degrees of freedom per particle (0: none kept).
    uses_horizon : bool
        Whether full predictions are cut at a search horizon (``EventDrivenDynamics``'s
        ``search_horizon``).
    deferred_search : bool
        Whether a prediction keeps pairs for ``finish_scan`` (the engine's scratch space).
    state_type : type
        The engine's named tuple of this model's particle arrays.
    kernels : object
        The compiled loop's hooks (``engine.hooks``): ``move_to``, ``pair_time``,
        ``finish_scan``, ``kinetic_energy`` and ``collide``, a dict from a law's rule
        (``"smooth"``, ``"rough"``) to the collision kernel.
    settings : dict
        Values of the engine's settings (``engine.state.SETTINGS``) this model's kernels
        read, e.g. the needle search's ``ca_steps``.
    """

    name = ""
    particle = "particle"
    kind = ""
    markers = ()
    arrays = ()
    moving = ()
    rotational_dof = 0
    uses_horizon = False
    deferred_search = False
    state_type = None
    kernels = None
    settings = {}

    def matches(self, names):
        """Whether a scene of this family carrying the arrays ``names`` is this model."""
        return True

    def validate(self, atoms, geometry=True):
        """Raise ``ValueError`` naming the field for anything the engine cannot run
        (the cell, positions, momenta and masses are checked before). With
        ``geometry=False`` the checks of the particles' placement against each other
        (spheres' overlaps) are left out: the caller vouches that positions and shapes
        are those of a state the engine ran."""
        raise NotImplementedError

    def reach(self, arrays):
        """The interaction range: the largest distance of two centres in contact."""
        raise NotImplementedError

    def pack(self, pos, vel, arrays):
        """The engine's particle state from positions, velocities and the model's arrays
        (``arrays``: name to array, in the engine's order of particles)."""
        raise NotImplementedError

    def energies(self, mass, vel, arrays):
        """Total translational and rotational kinetic energy."""
        raise NotImplementedError

    def temperatures(self, mass, vel, arrays):
        """``(T_tr, T_rot)`` per particle (``T_rot`` is ``nan`` without rotation)."""
        raise NotImplementedError

    def mean_free_time(self, volume, mass, vel, arrays):
        """Theory's mean free time at the current temperatures (``inf`` at rest)."""
        raise NotImplementedError

    def extent(self, arrays):
        """``(N, 3)``: how far each particle reaches from its centre along each axis (what
        a wall must leave room for)."""
        raise NotImplementedError

    def viewer_columns(self, arrays):
        """``[(name, (N, k) array)]`` derived for viewers (``io.VIEWER_ARRAYS``)."""
        return []

    def can_collide(self, law):
        """``None`` if this model's scenes can run ``law``, else the reason."""
        return None

    def __repr__(self):
        return f"<particle model {self.name!r}>"


_MODELS = []


def register(model):
    """Add ``model`` (a ``ParticleModel``) to the registry, and its compiled hooks to the
    engine's (``engine.hooks``); earlier models are asked first within a family."""
    from ..engine.hooks import register_kernels

    _MODELS.append(model)
    register_kernels(model.state_type, model.kernels)
    return model


def models():
    """The registered models, in the order they are asked."""
    return tuple(_MODELS)


def model_for(names):
    """The model of a scene carrying the arrays ``names``, without validating it;
    ``None`` if the arrays name no single family."""
    names = set(names)
    found = [m for m in _MODELS if names & set(m.markers)]
    if len({m.kind for m in found}) != 1:
        return None
    return next(m for m in found if m.matches(names))


def detect(atoms, geometry=True):
    """The model of ``atoms``, after validating everything the engine relies on.

    ``geometry=False`` leaves out what depends on the particles' placement only (the
    spheres' overlaps, the walls' insides): for a state whose positions, cell and shapes
    are those the engine last wrote, where only velocities changed (a thermostat's
    rescaling), and which the engine's own motion keeps valid.

    Raises
    ------
    ValueError
        Naming the field: arrays of two families, of none, or missing; anything the
        model's ``validate`` refuses.
    """
    from .common import check_common, check_double, check_energy, check_walled

    names = set(atoms.arrays)
    found = [m for m in _MODELS if names & set(m.markers)]
    kinds = {m.kind: m for m in found}
    if len(kinds) > 1:
        which = "; ".join(f"{k}: {sorted(names & set(m.markers))}" for k, m in kinds.items())
        raise ValueError(f"atoms carry the arrays of more than one kind of particle ({which}):"
                         " a scene holds one kind")
    if not kinds:
        need = "; ".join(f"{m.name} need {list(m.arrays)}" for m in _MODELS)
        raise ValueError(f"atoms carry the arrays of no particle model ({need}): use "
                         "needle_gas() or sphere_gas(), or set them")
    model = next(m for m in found if m.matches(names))
    missing = [name for name in model.arrays if name not in names]
    if missing:
        raise ValueError(f"{model.name} scene is missing the array(s) {missing}")
    check_common(atoms)
    model.validate(atoms, geometry=geometry)
    if geometry:
        check_walled(atoms, model.extent({name: atoms.arrays[name] for name in model.arrays}),
                     model.particle)
    check_double(atoms, model.moving)
    check_energy(model, atoms)
    return model


# the models, registered in the order they are asked within a family
from . import needles as _needles  # noqa: E402, F401
from . import spheres as _spheres  # noqa: E402, F401
from .needles import needle_gas  # noqa: E402
from .spheres import sphere_gas  # noqa: E402

__all__ = ["ParticleModel", "register", "models", "model_for", "detect",
           "needle_gas", "sphere_gas"]

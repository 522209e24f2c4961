"""Observables of sheared gases: nematic order of needles, the stress tensor, the viscosity.

Definitions, sign conventions and what the engine must accumulate: ``docs/shear.md``.
The shear flow is ``u_f = a (r_g - r_g0)`` along the flow axis ``f`` (default x), varying
along the gradient axis ``g`` (default y); stresses are pressure tensors (momentum flux;
``P_xy < 0`` when ``a > 0``) and the viscosity is ``eta = -(P_fg + P_gf) / (2 a)``.

Array functions (plain NumPy):

- ``nematic_tensor(axes)``: ``Q = (3 <u u> - 1) / 2``; ``nematic_order(Q)`` its largest
  eigenvalue ``S`` and the director; ``alignment_angle(director)`` the angle of the
  director to the flow in the flow-gradient plane; ``order_statistics(Qs)`` all three with
  standard errors from independent estimates (blocks of frames, or seeds);
  ``isotropic_order_mean(N)`` the mean ``S`` of ``N`` isotropic axes (large ``N``);
- ``kinetic_stress(masses, velocities, volume, ...)``: ``(1/V) sum m V V`` with the
  peculiar velocity ``V = v - u(r)``; ``collisional_stress(virial, volume, duration)``:
  ``(1/(V t)) sum r_ij (x) Delta p_i`` from the sum the engine accumulates at collisions;
- ``shear_viscosity(P, shear_rate)``; ``block_average(values, blocks)``.

MDAnalysis analyses (``AnalysisBase``, as ``ase_needles.analysis``): ``NematicOrder``
and ``StressTensor`` (with the viscosity).

A thermostat for sheared runs: ``ShearThermostat(dyn, temperature)``, an observer for
``dyn.attach(..., interval=...)`` that rescales the velocities in the frame of the flow
(``docs/shear.md``, "Holding the temperature of a sheared gas"). It lives here, not in
``ase_needles.driving``, because it is plain NumPy on the flow convention of
``flow_velocity``, and ``driving`` is compiled source that may import nothing of the
package (``_cache.COMPILED``).
"""

import math

import numpy as np

from ._scene_analysis import _SceneAnalysis
from .flow import _plane, flow_velocity
from .models.common import require_positive

#: default number of blocks of frames for the error bars
BLOCKS = 5
#: the key of ``atoms.info`` (and of a frame's comment line) under which the engine keeps
#: the running sum ``sum r_ij (x) Delta p_i`` over collisions, 9 numbers row by row
COLLISION_VIRIAL = "collision_virial"


# ---------------------------------------------------------------------------------------
# nematic order


def nematic_tensor(axes):
    """The nematic order tensor ``Q = (3 <u u> - 1) / 2`` of unit axes ``u``.

    Symmetric and traceless; ``u`` and ``-u`` count alike.

    Parameters
    ----------
    axes : (N, 3) array_like

    Returns
    -------
    (3, 3) ndarray
    """
    u = np.asarray(axes, dtype=np.float64)
    if u.ndim != 2 or u.shape[1] != 3 or len(u) == 0:
        raise ValueError(f"axes must be a non-empty (N, 3) array, got shape {u.shape}")
    return 1.5 * (u.T @ u) / len(u) - 0.5 * np.eye(3)


def nematic_order(Q):
    """``(S, director)``: the largest eigenvalue of ``Q`` and its unit eigenvector.

    ``S = 1`` for axes all along one line; for ``N`` isotropic axes ``S`` is positive, of
    order ``N^(-1/2)`` (``isotropic_order_mean``). The director's sign is chosen so
    that its largest component is positive.
    """
    Q = np.asarray(Q, dtype=np.float64)
    values, vectors = np.linalg.eigh(0.5 * (Q + Q.T))
    d = vectors[:, -1]
    k = int(np.argmax(np.abs(d)))
    return float(values[-1]), d if d[k] > 0 else -d


def alignment_angle(director, flow="x", gradient="y"):
    """Angle of the director to the flow direction in the flow-gradient plane, degrees.

    ``atan2(d_g, d_f)`` of the director projected on the plane, in ``(-90, 90]`` (a
    director has no sign): positive toward the gradient axis, so ``+45`` is the
    extensional axis of ``u_f = a r_g`` with ``a > 0``. ``nan`` for a director along the
    vorticity axis.
    """
    f, g = _plane(flow, gradient)
    d = np.asarray(director, dtype=np.float64)
    if math.hypot(d[f], d[g]) < 1e-12 * np.linalg.norm(d):
        return math.nan
    return _half_turn(math.degrees(math.atan2(d[g], d[f])))


def _half_turn(angle):
    """An angle in degrees brought into ``(-90, 90]``."""
    angle = (angle + 90.0) % 180.0 - 90.0
    return 90.0 if angle == -90.0 else angle


def order_statistics(Qs, flow="x", gradient="y"):
    """``S``, director and alignment angle of the mean of independent ``Q`` estimates,
    with standard errors from their spread.

    Parameters
    ----------
    Qs : (n, 3, 3) array_like
        Independent estimates of ``Q``: block averages of one run, or one per seed.
    flow, gradient : "x", "y", "z" or 0, 1, 2

    Returns
    -------
    dict
        ``S``, ``S_error``, ``director``, ``angle``, ``angle_error`` (degrees; the
        angles of the estimates taken relative to the mean's, so a spread across the
        ``+-90`` seam is not mistaken for 180 degrees), ``n``. Errors are ``nan`` for
        ``n < 2``.
    """
    Qs = np.asarray(Qs, dtype=np.float64)
    if Qs.ndim != 3 or Qs.shape[1:] != (3, 3) or len(Qs) == 0:
        raise ValueError(f"Qs must be an (n, 3, 3) array with n >= 1, got {Qs.shape}")
    S, director = nematic_order(Qs.mean(axis=0))
    angle = alignment_angle(director, flow, gradient)
    n = len(Qs)
    S_each = np.array([nematic_order(Q)[0] for Q in Qs])
    angles = np.array([alignment_angle(nematic_order(Q)[1], flow, gradient) for Q in Qs])
    deviation = np.array([_half_turn(x - angle) for x in angles])
    root = math.sqrt(n) if n > 1 else math.nan
    return {"S": S, "S_error": float(np.std(S_each, ddof=1)) / root if n > 1 else math.nan,
            "director": director, "angle": angle,
            "angle_error": float(np.std(deviation, ddof=1)) / root if n > 1 else math.nan,
            "n": n}


def isotropic_order_mean(n_axes):
    """Mean ``S`` of ``N`` independent isotropic axes, to leading order in ``1/sqrt(N)``:
    ``9 / (2 sqrt(10 pi N))`` (``0.8029 / sqrt(N)``).

    For isotropic axes ``sqrt(N) Q`` tends to a traceless Gaussian symmetric matrix with
    off-diagonal variance ``s^2 = 9 <u_x^2 u_y^2> / 4 = 3/20`` (diagonal ``1/5``), the
    traceless Gaussian orthogonal ensemble, whose eigenvalue density on the plane
    ``sum l_i = 0`` is ``prod |l_i - l_j| exp(-sum l_i^2 / (4 s^2))``. In polar
    coordinates on that plane (``l_k = r sqrt(2/3) cos(phi - 2 pi k/3)``, the product
    ``r^3 |sin 3 phi|`` up to a constant) the mean of the largest eigenvalue separates:
    ``(16 s / (3 sqrt(pi))) sqrt(2/3) (27/32)``. The next order in ``1/sqrt(N)`` is not
    included (about +1 % at ``N = 100``). Derivation: ``docs/shear.md``.
    """
    n = int(n_axes)
    if n < 1:
        raise ValueError(f"n_axes must be a positive integer, got {n_axes!r}")
    return 9.0 / (2.0 * math.sqrt(10.0 * math.pi * n))


# ---------------------------------------------------------------------------------------
# stress and viscosity


def kinetic_stress(masses, velocities, volume, *, positions=None, lattice=None,
                   shear_rate=0.0, flow="x", gradient="y", origin=None):
    """Kinetic part of the pressure tensor, ``P^k = (1/V) sum_i m_i V_i V_i``.

    ``V_i = v_i - u(r_i)`` is the peculiar velocity, ``u`` the imposed shear flow
    (``flow_velocity``; none when ``shear_rate`` is 0). Nothing else is subtracted: a
    drift of the whole gas counts as stress. For a Maxwellian at ``T``, ``P^k = n T 1``.

    Parameters
    ----------
    masses : (N,) array_like
    velocities : (N, 3) array_like
    volume : float
    positions, lattice : array_like, optional
        Needed when ``shear_rate`` is not 0.
    shear_rate : float
    flow, gradient, origin
        As for ``flow_velocity``.

    Returns
    -------
    (3, 3) ndarray
    """
    m = np.asarray(masses, dtype=np.float64)
    v = np.asarray(velocities, dtype=np.float64)
    if shear_rate:
        if positions is None or lattice is None:
            raise ValueError("a shear_rate needs the positions and the lattice")
        v = v - flow_velocity(positions, lattice, shear_rate, flow, gradient, origin)
    if not volume > 0:
        raise ValueError(f"volume must be positive, got {volume!r}")
    return (v * m[:, None]).T @ v / float(volume)


def collisional_stress(virial, volume, duration):
    """Collisional part of the pressure tensor over an interval,
    ``P^c = (1/(V t)) sum_collisions r_ij (x) Delta p_i``.

    ``virial`` is that sum over the collisions of the interval (the difference of the
    engine's running sum ``COLLISION_VIRIAL`` at its ends): ``r_ij = r_i - r_j`` the
    vector between the centres at contact (the minimum image, across a Lees-Edwards
    boundary with its offset), ``Delta p_i`` the impulse on ``i`` (``-Delta p_j``), the
    outer product taken as it is (row ``r``, column ``Delta p``; not symmetrised: for
    needles the antisymmetric part is the torque density). Repulsive contacts give a
    positive pressure. ``docs/shear.md``.
    """
    W = np.asarray(virial, dtype=np.float64).reshape(3, 3)
    if not (volume > 0 and duration > 0):
        raise ValueError(f"volume and duration must be positive, got {volume!r}, "
                         f"{duration!r}")
    return W / (float(volume) * float(duration))


def shear_viscosity(pressure, shear_rate, flow="x", gradient="y"):
    """``eta = -(P_fg + P_gf) / (2 a)`` of a pressure tensor (or an array of them)."""
    f, g = _plane(flow, gradient)
    a = float(shear_rate)
    if a == 0.0 or not math.isfinite(a):
        raise ValueError(f"shear_rate must be non-zero and finite, got {shear_rate!r}")
    P = np.asarray(pressure, dtype=np.float64)
    return -(P[..., f, g] + P[..., g, f]) / (2.0 * a)


def block_average(values, blocks=BLOCKS):
    """Mean of a time series and its standard error from ``blocks`` consecutive blocks.

    The blocks must be longer than the correlation time for the error to hold; the
    series is cut into ``blocks`` equal parts (a remainder at the start is dropped, the
    transient end). Returns ``(mean, error, block_means)``; the error is ``nan`` with
    fewer than 2 blocks.
    """
    x = np.asarray(values, dtype=np.float64)
    blocks = int(blocks)
    if blocks < 1:
        raise ValueError(f"blocks must be a positive integer, got {blocks!r}")
    size = len(x) // blocks
    if size == 0:
        raise ValueError(f"{len(x)} values cannot fill {blocks} blocks")
    means = x[len(x) - size * blocks:].reshape((blocks, size) + x.shape[1:]).mean(axis=1)
    error = means.std(axis=0, ddof=1) / math.sqrt(blocks) if blocks > 1 else np.nan
    return means.mean(axis=0), error, means


# ---------------------------------------------------------------------------------------
# MDAnalysis analyses


class NematicOrder(_SceneAnalysis):
    """Nematic order of needles per frame, and over the run with error bars.

    Per frame ``Q = (3 <u u> - 1)/2`` (``nematic_tensor``), its ``S`` and director and
    the director's angle to the flow in the flow-gradient plane (``alignment_angle``).
    Over the analysed frames, the mean ``Q`` gives ``S``, the director and the angle,
    and ``blocks`` consecutive blocks of frames their standard errors
    (``order_statistics``): blocks must be longer than the orientational correlation
    time. For error bars from seeds, pass the runs' ``results.Q_mean`` to
    ``order_statistics``.

    Parameters
    ----------
    atoms : Universe, AtomGroup, str or ase.Atoms frames
        Needles (frames must carry ``axis``).
    flow, gradient : "x", "y", "z" or 0, 1, 2
        Default: flow along x, gradient along y (``docs/shear.md``).
    blocks : int

    Attributes
    ----------
    results.Q : (n_frames, 3, 3) ndarray
    results.S, results.angle : (n_frames,) ndarray
    results.director : (n_frames, 3) ndarray
    results.Q_mean : (3, 3) ndarray
    results.S_mean, results.S_error, results.angle_mean, results.angle_error : float
    results.director_mean : (3,) ndarray
    results.isotropic_S : float
        ``isotropic_order_mean(N)``: the ``S`` of a frame of isotropic axes.
    results.time, results.collisions_per_particle : (n_frames,) ndarray
    """

    def __init__(self, atoms, flow="x", gradient="y", blocks=BLOCKS, **kwargs):
        super().__init__(atoms, **kwargs)
        self.flow, self.gradient = _plane(flow, gradient)
        self.blocks = int(blocks)
        if self.blocks < 1:
            raise ValueError(f"blocks must be a positive integer, got {blocks!r}")

    def _prepare(self):
        super()._prepare()
        r, n = self.results, self.n_frames
        r.Q = np.full((n, 3, 3), np.nan)
        r.S = np.full(n, np.nan)
        r.angle = np.full(n, np.nan)
        r.director = np.full((n, 3), np.nan)

    def _single_frame(self):
        super()._single_frame()
        i, r = self._frame_index, self.results
        axes = self._data("axis", required=False)
        if axes is None:
            raise ValueError(f"NematicOrder needs needles: frame {self._ts.frame} carries "
                             "no 'axis' array")
        r.Q[i] = nematic_tensor(axes)
        r.S[i], r.director[i] = nematic_order(r.Q[i])
        r.angle[i] = alignment_angle(r.director[i], self.flow, self.gradient)

    def _conclude(self):
        r = self.results
        blocks = min(self.blocks, len(r.Q))
        _, _, Qs = block_average(r.Q, blocks)
        stats = order_statistics(Qs, self.flow, self.gradient)
        r.Q_mean = r.Q.mean(axis=0)
        r.S_mean, r.S_error = stats["S"], stats["S_error"]
        r.director_mean = stats["director"]
        r.angle_mean, r.angle_error = stats["angle"], stats["angle_error"]
        r.isotropic_S = isotropic_order_mean(self.atomgroup.n_atoms)


def _frame_shear(data, info_name, default):
    value = data.get(info_name)
    return default if value is None else value


class StressTensor(_SceneAnalysis):
    """Pressure tensor per frame (kinetic part; collisional part between frames when the
    frames carry the engine's running sum), and the shear viscosity.

    The kinetic part of each frame is ``kinetic_stress`` with the peculiar velocity
    relative to the shear flow ``u_f = a (r_g - L_g/2)``; ``a`` is the frame's
    ``shear_rate`` (as a sheared run writes it, ``docs/shear.md``) unless given. When
    frames carry ``COLLISION_VIRIAL`` (the running sum ``sum r_ij (x) Delta p_i``), the
    collisional part between consecutive analysed frames is ``collisional_stress`` of
    its difference over their time difference, assigned to the later frame (the first
    analysed frame has ``nan``).

    Parameters
    ----------
    atoms : Universe, AtomGroup, str or ase.Atoms frames
        The whole scene (the stress is a property of the volume; an atom group's share
        would need its own volume).
    shear_rate : float, optional
        Overrides the frames' ``shear_rate`` (0 if they carry none).
    flow, gradient : "x", "y", "z" or 0, 1, 2
    blocks : int
        Blocks of frames for the errors of the means.

    Attributes
    ----------
    results.kinetic : (n_frames, 3, 3) ndarray
    results.collisional : (n_frames, 3, 3) ndarray
        ``nan`` without ``COLLISION_VIRIAL``.
    results.total : (n_frames, 3, 3) ndarray
        ``kinetic + collisional`` (the kinetic part alone without a virial).
    results.mean, results.error : (3, 3) ndarray
        Block mean of ``total`` over the frames where it is finite, and its error.
    results.viscosity, results.viscosity_error : float
        ``shear_viscosity`` of the block means (``nan`` without shear).
    results.shear_rate : float
    results.time, results.collisions_per_particle : (n_frames,) ndarray
    """

    def __init__(self, atoms, shear_rate=None, flow="x", gradient="y", blocks=BLOCKS,
                 **kwargs):
        super().__init__(atoms, **kwargs)
        if self.atomgroup.n_atoms != self._n_system:
            raise ValueError("StressTensor needs the whole scene, not an atom group of "
                             f"{self.atomgroup.n_atoms} of {self._n_system} particles")
        self.flow, self.gradient = _plane(flow, gradient)
        self.shear_rate = None if shear_rate is None else float(shear_rate)
        self.blocks = int(blocks)
        if self.blocks < 1:
            raise ValueError(f"blocks must be a positive integer, got {blocks!r}")

    def _prepare(self):
        super()._prepare()
        n = self.n_frames
        self.results.kinetic = np.full((n, 3, 3), np.nan)
        self.results.collisional = np.full((n, 3, 3), np.nan)
        self._rates = np.full(n, np.nan)
        self._previous = None

    def _single_frame(self):
        super()._single_frame()
        i = self._frame_index
        data = self._ts.data
        a = self.shear_rate
        if a is None:
            a = float(_frame_shear(data, "shear_rate", 0.0))
        self._rates[i] = a
        lattice = self._lattice()
        volume = abs(float(np.linalg.det(lattice)))
        # the reader's positions may be unwrapped: flow_velocity brings the gradient
        # coordinate back into the box (single precision is ample for u)
        positions = self.atomgroup.positions.astype(np.float64) if a else None
        self.results.kinetic[i] = kinetic_stress(
            self._masses(), self._velocities(), volume, positions=positions,
            lattice=lattice, shear_rate=a, flow=self.flow, gradient=self.gradient)
        virial = data.get(COLLISION_VIRIAL)
        time = self._ts.time
        if virial is not None:
            virial = np.asarray(virial, dtype=np.float64).reshape(3, 3)
            if self._previous is not None and time > self._previous[0]:
                self.results.collisional[i] = collisional_stress(
                    virial - self._previous[1], volume, time - self._previous[0])
            self._previous = (time, virial)

    def _conclude(self):
        r = self.results
        has_virial = bool(np.any(np.isfinite(r.collisional[:, 0, 0])))
        r.total = r.kinetic + r.collisional if has_virial else r.kinetic.copy()
        good = np.isfinite(r.total[:, 0, 0])
        rates = self._rates[good]
        r.shear_rate = float(rates[0]) if len(rates) else math.nan
        blocks = max(1, min(self.blocks, int(good.sum())))
        if not good.any():
            r.mean = r.error = np.full((3, 3), np.nan)
            r.viscosity = r.viscosity_error = math.nan
            return
        r.mean, r.error, means = block_average(r.total[good], blocks)
        if r.shear_rate and np.allclose(rates, r.shear_rate):
            etas = shear_viscosity(means, r.shear_rate, self.flow, self.gradient)
            r.viscosity = float(etas.mean())
            r.viscosity_error = (float(etas.std(ddof=1)) / math.sqrt(len(etas))
                                 if len(etas) > 1 else math.nan)
        else:
            r.viscosity = r.viscosity_error = math.nan


# ---------------------------------------------------------------------------------------
# a thermostat for sheared runs


class ShearThermostat:
    """Velocity rescaling in the frame of the shear flow, attached to a sheared run.

    Hard bodies have no energy scale: a sheared gas heats by viscous work at a rate
    ``-a P_xy V`` without bound if elastic, or settles where that heating balances the
    collisional loss if inelastic, which fixes the reduced shear rate ``a / nu`` by the
    restitution alone. To vary the reduced shear rate at a fixed temperature the heat
    must be taken out. Each call rescales

    - the peculiar velocities ``c_i = v_i - u(r_i)``, ``u_x = a (y - L_y/2)`` (the flow of
      ``add_shear_profile`` and ``kinetic_stress``; ``y`` in the primary box ``[0, L_y)``,
      where the engine keeps the positions), after removing their mass-weighted mean,
      to ``m <c^2>/3 = temperature``: ``v_i -> u(r_i) + lambda (c_i - <c>)``;
    - for scenes that rotate, the angular velocities about a reference that keeps their
      total, to ``rot_temperature``: ``w_i -> W_i + lambda_r (w_i - W_i)``, with
      ``W_i = W`` for spheres and, for needles, ``W`` projected perpendicular to the
      needle's axis (a thin needle has no spin about its axis: ``w_i`` stays
      perpendicular to it), ``W`` solving ``sum I_i W_i = sum I_i w_i``; then
      ``I <|w - W_i|^2> / d = rot_temperature`` with ``d`` the rotational degrees of
      freedom (2 for needles, 3 for spheres). The thermostat exerts no torque: the total
      spin ``sum I w`` is kept to round-off, and the mean spin is left to the collisions.

    The flow profile is not touched, nor are positions, axes, the total spin or the box
    offset. The dynamics notices the changed ``atoms`` after the call and
    rebuilds its engine from them (``EventDrivenDynamics.resync``: one prediction per
    particle), continuing the time, the box offset and ``collision_virial``. Without a
    ``shear_rate`` (a periodic run) the flow is zero and this is plain isokinetic
    rescaling.

    The energy taken out is kept in ``heat``: the change of the peculiar translational
    energy ``sum m c^2/2`` plus that of the rotational energy ``sum I w^2/2`` at each
    call, summed. For an elastic gas in a steady state it balances the viscous heating,
    ``heat / t -> -a V (P^k_xy + P^c_yx)`` (``docs/lees_edwards.md``, "Thermal
    energy"), a check of the stress independent of the pressure tensor's estimate.

    Parameters
    ----------
    dyn : EventDrivenDynamics
        The run (its ``atoms`` and ``shear_rate`` are read at every call).
    temperature : float
        Translational temperature ``m <c^2>/3`` to hold, positive.
    rot_temperature : float, optional
        Rotational temperature to hold (scenes that rotate); default ``temperature``.
        Ignored for smooth spheres, which carry no spin.

    Attributes
    ----------
    heat : float
        Energy removed so far (negative if the thermostat heated the gas).
    calls : int
        Rescalings so far.
    last_factors : tuple of float
        ``(lambda, lambda_r)`` of the last call (``lambda_r`` is ``nan`` without spin).

    Examples
    --------
    >>> dyn = EventDrivenDynamics(atoms, 0.1, restitution=1.0, shear_rate=0.2)
    >>> thermostat = ShearThermostat(dyn, temperature=1.0)
    >>> dyn.attach(thermostat, interval=5)      # every 5 samples: every 0.5 time units
    >>> dyn.run(1000)

    Between calls the gas heats by ``a^2 eta / n`` per particle and unit time, shared
    among its degrees of freedom: per mean free time ``1 / omega`` the temperature rises
    by ``(2/3) eta* (a / omega)^2 T`` for spheres and ``(2/5) eta* (a / omega)^2 T`` for
    needles, with ``eta* = eta omega / (n T)`` between 1.1 and 2.6 in
    ``examples/sheared_needles.py``; at ``a / omega = 0.3`` a call every quarter of a mean
    free time keeps a dilute gas within about 2 %.
    """

    def __init__(self, dyn, temperature, rot_temperature=None):
        for name in ("atoms", "shear_rate", "model"):
            if not hasattr(dyn, name):
                raise ValueError(f"dyn must be an EventDrivenDynamics (it has no {name!r})")
        self.temperature = require_positive("temperature", temperature)
        self.rot_temperature = (self.temperature if rot_temperature is None else
                                require_positive("rot_temperature", rot_temperature))
        self.dyn = dyn
        self.heat = 0.0
        self.calls = 0
        self.last_factors = (math.nan, math.nan)

    def __call__(self):
        atoms = self.dyn.atoms
        a = float(self.dyn.shear_rate or 0.0)
        cell = np.asarray(atoms.cell)
        m = atoms.get_masses()
        v = atoms.get_velocities()
        u = flow_velocity(atoms.positions, cell, a)
        c = v - u
        e_before = 0.5 * float(np.sum(m[:, None] * c * c))
        c -= (m[:, None] * c).sum(axis=0) / m.sum()
        t_now = float(np.sum(m[:, None] * c * c)) / (3.0 * len(m))
        if not t_now > 0:
            raise ValueError("ShearThermostat: the peculiar velocities are all zero; "
                             "there is no temperature to rescale")
        scale = math.sqrt(self.temperature / t_now)
        c *= scale
        e_after = 0.5 * float(np.sum(m[:, None] * c * c))
        atoms.set_velocities(u + c)
        scale_rot = math.nan
        dof = self.dyn.model.rotational_dof
        if dof > 0 and "angular_velocity" in atoms.arrays:
            w = np.array(atoms.arrays["angular_velocity"], dtype=np.float64)
            inertia = np.asarray(atoms.arrays["inertia"], dtype=np.float64)
            if "axis" in atoms.arrays:
                axis = np.asarray(atoms.arrays["axis"], dtype=np.float64)
                # sum I_i (1 - u_i u_i) W = sum I_i w_i; the matrix is singular only for
                # axes all along one line, and then the least-squares W is the one
                # perpendicular to it (the spins' total has no part along it)
                weight = inertia.sum() * np.eye(3) - (axis * inertia[:, None]).T @ axis
                total = (inertia[:, None] * w).sum(axis=0)
                W = np.linalg.lstsq(weight, total, rcond=None)[0]
                omega = W - np.sum(axis * W, axis=1)[:, None] * axis
            else:
                omega = np.broadcast_to((inertia[:, None] * w).sum(axis=0) / inertia.sum(),
                                        w.shape)
            d = w - omega
            t_rot = float(np.sum(inertia[:, None] * d * d)) / (dof * len(m))
            if t_rot > 0:
                scale_rot = math.sqrt(self.rot_temperature / t_rot)
                w_new = omega + scale_rot * d
                e_before += 0.5 * float(np.sum(inertia[:, None] * w * w))
                e_after += 0.5 * float(np.sum(inertia[:, None] * w_new * w_new))
                atoms.set_array("angular_velocity", w_new)
        self.heat += e_before - e_after
        self.calls += 1
        self.last_factors = (scale, scale_rot)


__all__ = ["BLOCKS", "COLLISION_VIRIAL", "nematic_tensor", "nematic_order",
           "alignment_angle", "order_statistics", "isotropic_order_mean", "flow_velocity",
           "kinetic_stress", "collisional_stress", "shear_viscosity", "block_average",
           "NematicOrder", "StressTensor", "ShearThermostat"]

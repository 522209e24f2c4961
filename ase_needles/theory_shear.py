"""Kinetic theory of sheared hard-sphere gases: viscosities and uniform shear flow.

Equations, their sources and how each was checked: ``docs/shear.md``. Units as in
``ase_needles.theory``: reduced lengths (``diameter``), masses, temperatures as energies,
simulation time. The shear flow is ``u_x = a y`` (flow along x, gradient along y, vorticity
along z), ``a`` the shear rate; stresses are pressure tensors ``P_ij`` (momentum flux, the
negative of the Cauchy stress), so ``P_xy < 0`` for ``a > 0`` and ``eta = -P_xy / a``.

Elastic hard spheres
--------------------
- ``chapman_enskog_viscosity``: the dilute gas, ``eta_0 = 5/(16 sigma^2) sqrt(m T/pi)`` in
  the first Sonine approximation, times ``SONINE_VISCOSITY_FACTOR = 1.016034`` for the
  converged Sonine series (Chapman & Cowling, chs. 10 and 16);
- ``enskog_viscosity``: Enskog's dense gas with the Carnahan-Starling contact value
  ``chi`` (``theory.contact_value``), ``eta = f eta_1 (1 + 8/5 phi chi)^2 / chi
  + (768 / (25 pi)) eta_1 phi^2 chi`` (``eta_1`` first Sonine, ``f`` the factor).

Inelastic smooth spheres in uniform shear flow (dilute, Boltzmann)
-----------------------------------------------------------------
Grad's 13-moment solution of the Boltzmann equation of inelastic hard spheres in steady
uniform shear flow (Santos, Garzo & Dufty, PRE 69, 061303 (2004); the state Brey,
Ruiz-Montero & Moreno, PRE 55, 2846 (1997) simulated by DSMC). With
``nu_0 = p / eta_1 = (16/5) n sigma^2 sqrt(pi T/m)``:

    beta(e)  = (1 + e)(3 - e) / 4          relaxation of the traceless pressure tensor
    zeta*(e) = (5/12)(1 - e^2)            cooling rate zeta / nu_0
    a*^2     = 3 zeta* beta^2 / (2 (beta - zeta*))     the steady reduced shear rate a/nu_0
    P_yy/p = P_zz/p = 1 - zeta*/beta,  P_xx/p = 1 + 2 zeta*/beta,
    P_xy/p = -(a*/beta) (1 - zeta*/beta),  eta / eta_1 = (beta - zeta*) / beta^2

``usf_reduced_shear_rate(e)`` gives ``a*``, ``usf_temperature(a, ...)`` the steady
temperature at a shear rate and ``usf_pressure_tensor`` the steady ``P_ij``.

Gaussian closure (dilute, Boltzmann)
------------------------------------
The distribution taken as the anisotropic Maxwellian whose second moment is the pressure
tensor, ``f = n N(0, P/(n m))``; its collision moments are exact for it (all orders in
the anisotropy, not only Grad's linear one) and reduce to a quadrature over the directions
of the relative velocity (``gaussian_collision_moments``). ``usf_gaussian_closure(e)``
solves the steady moment equations with them. It reproduces Grad's solution as
``e -> 1`` and most of the cooling rate Grad's linear theory misses at strong
inelasticity (``docs/shear.md``, "Which is right").

Enskog, Gaussian closure
------------------------
``enskog_gaussian_moments`` evaluates the same moments at Enskog's contacts, the partner
at ``r + sigma k`` carrying ``a sigma k_y`` more flow, with the pair correlation ``chi``,
and the collisional-transfer pressure tensor (what the engine's ``collision_virial``
accumulates); ``usf_enskog_gaussian(e, phi)`` solves the steady state at a packing
fraction (``docs/shear.md``, "Enskog: the Gaussian closure with collisional transfer").
"""

import math

import numpy as np

from .errors import InputTypeError, is_real, real, require_count, require_positive, type_name
from .theory import contact_value

#: eta_converged / eta_first_Sonine of elastic hard spheres (Chapman & Cowling, "The
#: Mathematical Theory of Non-uniform Gases", 3rd ed., ch. 10: the Sonine series of
#: the viscosity converges to 1.016034 times its first term)
SONINE_VISCOSITY_FACTOR = 1.016034


def _restitution(e):
    x = real("restitution", e, "a number in (0, 1]")
    if not 0.0 < x <= 1.0:
        raise ValueError(f"restitution must be in (0, 1], got {e!r}")
    return x


def _packing(phi):
    x = real("packing_fraction", phi, "a number in [0, 0.74)")
    if not 0.0 <= x < 0.74:
        raise ValueError(f"packing_fraction must be in [0, 0.74), got {phi!r}")
    return x


def _second_moment(C):
    """``C`` as a symmetric positive definite 3x3 float matrix, else an error naming
    ``second_moment``."""
    M = np.asarray(C)
    if M.dtype.kind not in "iuf":
        raise InputTypeError(f"second_moment must be a 3x3 matrix of real numbers, not "
                             f"{type_name(C)}")
    M = M.astype(np.float64)
    if (M.shape != (3, 3) or not np.all(np.isfinite(M)) or not np.allclose(M, M.T)
            or np.any(np.linalg.eigvalsh(M) <= 0)):
        raise ValueError("second_moment must be a symmetric positive definite 3x3 matrix, "
                         f"got {M.tolist()!r}")
    return M


def _shear_rate(a):
    x = real("shear_rate", a, "a finite number")
    if not math.isfinite(x):
        raise ValueError(f"shear_rate must be finite, got {a!r}")
    return x


def _sonine_factor(sonine):
    if isinstance(sonine, str) and sonine == "converged":
        return SONINE_VISCOSITY_FACTOR
    if (isinstance(sonine, str) and sonine == "first") or (is_real(sonine) and sonine == 1):
        return 1.0
    raise ValueError(f"sonine must be 'converged' or 'first' (or 1), got {sonine!r}")


def number_density(packing_fraction, diameter=1.0):
    """``n = 6 phi / (pi sigma^3)``."""
    phi = _packing(packing_fraction)
    return 6.0 * phi / (math.pi * require_positive("diameter", diameter) ** 3)


def chapman_enskog_viscosity(T, *, diameter=1.0, mass=1.0, sonine="converged"):
    """Shear viscosity of the dilute elastic hard-sphere gas (Chapman-Enskog).

    ``eta = f 5/(16 sigma^2) sqrt(m T / pi)``, independent of density; ``f = 1`` in the
    first Sonine approximation, ``SONINE_VISCOSITY_FACTOR`` for the converged series.

    Parameters
    ----------
    T : float
        Temperature (an energy).
    diameter, mass : float
    sonine : "converged" or "first"

    Returns
    -------
    float
    """
    T = require_positive("T", T)
    sigma = require_positive("diameter", diameter)
    m = require_positive("mass", mass)
    return _sonine_factor(sonine) * 5.0 / (16.0 * sigma**2) * math.sqrt(m * T / math.pi)


def enskog_viscosity(T, *, packing_fraction, diameter=1.0, mass=1.0, sonine="converged"):
    """Enskog's shear viscosity of elastic hard spheres at packing fraction ``phi``.

    ``eta = f eta_1 (1 + 8/5 phi chi)^2 / chi + (768/(25 pi)) eta_1 phi^2 chi`` with
    ``eta_1`` the first-Sonine dilute viscosity, ``chi`` the Carnahan-Starling contact
    value and ``f`` the Sonine factor, which multiplies the kinetic part and the
    collisional transfer of its perturbation but not the local-equilibrium collisional
    transfer (the last term); in Chapman & Cowling's form (ch. 16, ``b rho = 4 phi``)
    ``eta / eta_0 = 1/chi + 0.8 b rho + 0.7614 (b rho)^2 chi``. ``phi = 0`` is the dilute
    gas.

    Returns
    -------
    float
    """
    phi = _packing(packing_fraction)
    f = _sonine_factor(sonine)
    eta1 = chapman_enskog_viscosity(T, diameter=diameter, mass=mass, sonine="first")
    chi = contact_value(phi)
    return eta1 * (f * (1.0 + 1.6 * phi * chi) ** 2 / chi
                   + 768.0 / (25.0 * math.pi) * phi**2 * chi)


def viscosity_collision_frequency(T, *, number_density, diameter=1.0, mass=1.0):
    """``nu_0 = p / eta_1 = (16/5) n sigma^2 sqrt(pi T/m)``, the unit of shear rates here
    (``a* = a / nu_0``); ``4/5`` of the dilute collision frequency ``4 n sigma^2
    sqrt(pi T/m)``."""
    n = require_positive("number_density", number_density)
    T = require_positive("T", T)
    sigma = require_positive("diameter", diameter)
    m = require_positive("mass", mass)
    return (16.0 / 5.0) * n * sigma**2 * math.sqrt(math.pi * T / m)


# ---------------------------------------------------------------------------------------
# uniform shear flow of inelastic smooth spheres (Grad, Boltzmann)


def usf_beta(restitution):
    """``beta = (1 + e)(3 - e) / 4``: the collisional relaxation rate of the traceless
    pressure tensor over ``nu_0`` (Grad's distribution; 1 for elastic spheres)."""
    e = _restitution(restitution)
    return (1.0 + e) * (3.0 - e) / 4.0


def usf_cooling_rate(restitution):
    """``zeta* = zeta / nu_0 = (5/12)(1 - e^2)`` (local equilibrium, Sonine ``a2``
    neglected); ``zeta`` is ``-d ln T / dt`` from collisions."""
    e = _restitution(restitution)
    return 5.0 / 12.0 * (1.0 - e * e)


def usf_reduced_shear_rate(restitution):
    """The steady reduced shear rate ``a* = a / nu_0(T)`` of inelastic spheres in uniform
    shear flow: ``a*^2 = 3 zeta* beta^2 / (2 (beta - zeta*))``.

    In the steady state viscous heating balances collisional cooling, which fixes
    ``a / sqrt(T)`` for a given ``e``: a sheared gas heats or cools until its temperature
    makes ``a / nu_0(T)`` this value. 0 at ``e = 1`` (no steady state without a
    thermostat).
    """
    beta = usf_beta(restitution)
    zeta = usf_cooling_rate(restitution)
    return math.sqrt(1.5 * zeta * beta**2 / (beta - zeta))


def usf_viscosity_ratio(restitution):
    """``eta / eta_1 = (beta - zeta*) / beta^2`` of the steady state (``eta_1`` the
    first-Sonine viscosity at the steady temperature)."""
    beta = usf_beta(restitution)
    return (beta - usf_cooling_rate(restitution)) / beta**2


def usf_temperature(shear_rate, *, restitution, packing_fraction=None, number_density=None,
                    diameter=1.0, mass=1.0):
    """Steady temperature of a dilute gas of inelastic spheres sheared at ``shear_rate``.

    ``T = (m / pi) (a / ((16/5) a* n sigma^2))^2`` from ``a / nu_0(T) = a*(e)``.

    Parameters
    ----------
    shear_rate : float
        ``a`` in ``u_x = a y``.
    restitution : float
        ``e`` in ``(0, 1)``.
    packing_fraction, number_density : float
        One of the two (``n = 6 phi / (pi sigma^3)``).
    diameter, mass : float

    Returns
    -------
    float
    """
    a = require_positive("shear_rate", shear_rate)
    e = _restitution(restitution)
    n = _density(packing_fraction, number_density, diameter)
    sigma = require_positive("diameter", diameter)
    m = require_positive("mass", mass)
    if e == 1.0:
        raise ValueError("restitution=1: elastic spheres have no steady shear flow "
                         "without a thermostat")
    a_star = usf_reduced_shear_rate(e)
    return m / math.pi * (a / (3.2 * a_star * n * sigma**2)) ** 2


def _density(packing_fraction, number_density_, diameter):
    if (packing_fraction is None) == (number_density_ is None):
        raise ValueError("give exactly one of packing_fraction and number_density")
    if number_density_ is not None:
        return require_positive("number_density", number_density_)
    n = number_density(packing_fraction, diameter)
    if n == 0.0:
        raise ValueError("packing_fraction must be positive")
    return n


def usf_pressure_tensor(restitution, *, T=1.0, packing_fraction=None, number_density=None,
                        diameter=1.0, mass=1.0):
    """Steady pressure tensor ``P_ij`` of uniform shear flow (flow x, gradient y).

    ``P_yy = P_zz = p (1 - zeta*/beta)``, ``P_xx = p (1 + 2 zeta*/beta)``,
    ``P_xy = P_yx = -p (a*/beta)(1 - zeta*/beta)``, the others 0, with ``p = n T``
    (Grad's solution of the Boltzmann equation: dilute gas, kinetic stress only).

    Parameters
    ----------
    restitution : float
    T : float
        The steady temperature (``usf_temperature``); ``p = n T``.
    packing_fraction, number_density, diameter, mass : float
        Density as for ``usf_temperature``; without either, ``n = 1`` (``P / p``).

    Returns
    -------
    (3, 3) ndarray
    """
    e = _restitution(restitution)
    if packing_fraction is None and number_density is None:
        n = 1.0
    else:
        n = _density(packing_fraction, number_density, diameter)
    p = n * require_positive("T", T)
    # P / p depends on neither, but a bad one is a mistake all the same
    require_positive("diameter", diameter)
    require_positive("mass", mass)
    beta = usf_beta(e)
    z = usf_cooling_rate(e) / beta
    a_star = usf_reduced_shear_rate(e)
    P = np.diag([1.0 + 2.0 * z, 1.0 - z, 1.0 - z]) * p
    P[0, 1] = P[1, 0] = -p * a_star / beta * (1.0 - z)
    return P


# ---------------------------------------------------------------------------------------
# uniform shear flow of inelastic smooth spheres (Gaussian closure, Boltzmann)


def _sphere_rule(order):
    """Directions and weights integrating smooth functions on the unit sphere: Gauss-
    Legendre in ``cos theta`` times the trapezoid rule in ``phi`` (weights sum to 4 pi)."""
    x, w = np.polynomial.legendre.leggauss(order)
    ph = np.arange(2 * order) * (math.pi / order)
    st = np.sqrt(1.0 - x * x)
    u = np.stack([np.outer(st, np.cos(ph)), np.outer(st, np.sin(ph)),
                  np.outer(x, np.ones_like(ph))], axis=-1).reshape(-1, 3)
    return u, np.repeat(w, len(ph)) * (math.pi / order)


def gaussian_collision_moments(second_moment, restitution, *, number_density=1.0,
                               diameter=1.0, order=48):
    """Collisional rate of change of ``<c_i c_j>`` per particle in a dilute gas of smooth
    inelastic spheres whose velocities are Gaussian with mean 0 and second moment ``C``.

    With ``v1' = v1 - (1 + e)/2 (g . n) n`` and the centre-of-mass velocity averaged out
    (independent of the relative velocity ``g ~ N(0, 2C)`` for equal masses), the hemisphere
    integrals over the contact normal are done in closed form and

        (d<c_i c_j>/dt)_coll = n sigma^2 < A g g_i g_j + B g^3 delta_ij >,
        A = pi (1 + e)(e - 3) / 16,  B = pi (1 + e)^2 / 48;

    the Gaussian average is ``8 / ((2 pi)^(3/2) sqrt(det 2C)) int dOmega u_i u_j /
    (u . (2C)^-1 u)^3`` over unit vectors ``u`` (the radial integral done exactly), by
    quadrature (``docs/shear.md``, "Gaussian closure").

    Parameters
    ----------
    second_moment : (3, 3) array_like
        ``C = <c c>`` (``P / (n m)``), symmetric positive definite.
    restitution : float
    number_density, diameter : float
    order : int
        Gauss-Legendre points in ``cos theta`` (exponential convergence: at the
        anisotropy of ``e = 0.5``, 32 give ``1e-11`` and 48 ``1e-14`` of the largest
        entry).

    Returns
    -------
    (3, 3) ndarray
        The collisional ``d<c_i c_j>/dt``; minus half its trace is the energy lost per
        particle per unit time (mass 1).
    """
    e = _restitution(restitution)
    C = _second_moment(second_moment)
    sigma = require_positive("diameter", diameter)
    n = require_positive("number_density", number_density)
    u, w = _sphere_rule(require_count("order", order))
    S = 2.0 * C
    s = np.einsum("ki,ij,kj->k", u, np.linalg.inv(S), u)
    M = np.einsum("k,ki,kj->ij", w / s**3, u, u) * 8.0 / (
        (2.0 * math.pi) ** 1.5 * math.sqrt(np.linalg.det(S)))
    A = math.pi * (1.0 + e) * (e - 3.0) / 16.0
    B = math.pi * (1.0 + e) ** 2 / 48.0
    return n * sigma**2 * (A * M + B * np.trace(M) * np.eye(3))


def usf_gaussian_closure(restitution, *, order=48):
    """Steady uniform shear flow of dilute inelastic spheres in the Gaussian closure.

    Solves ``-a (d_ix C_jy + d_jx C_iy) + J_ij(C) = 0`` (``J`` from
    ``gaussian_collision_moments``) at ``T = 1`` (``trace C = 3``) for ``a``,
    ``C_xx``, ``C_yy``, ``C_xy``; ``C_zz = 3 - C_xx - C_yy`` need not equal ``C_yy``.
    Dimensionless results depend on ``e`` only.

    Returns
    -------
    dict
        ``reduced_shear_rate`` (``a* = a / nu_0(T)``), ``pressure_tensor`` (``P / p``,
        3x3), ``cooling_rate`` (``zeta* = zeta / nu_0``) and ``viscosity_ratio``
        (``eta / eta_1 = -P_xy / (p a*)``).
    """
    from scipy.optimize import fsolve

    e = _restitution(restitution)
    order = require_count("order", order)
    if e == 1.0:
        raise ValueError("restitution=1: elastic spheres have no steady shear flow "
                         "without a thermostat")
    nu0 = viscosity_collision_frequency(1.0, number_density=1.0)

    def tensor(x):
        cxx, cyy, cxy = x[1:]
        return np.array([[cxx, cxy, 0.0], [cxy, cyy, 0.0], [0.0, 0.0, 3.0 - cxx - cyy]])

    def residual(x):
        a = x[0] * nu0
        C = tensor(x)
        if np.any(np.linalg.eigvalsh(C) <= 0):
            return np.full(4, 1e3)
        J = gaussian_collision_moments(C, e, order=order)
        return np.array([J[0, 0] - 2.0 * a * C[0, 1], J[1, 1], J[2, 2],
                         J[0, 1] - a * C[1, 1]]) / nu0

    G = usf_pressure_tensor(e)
    x0 = [usf_reduced_shear_rate(e), G[0, 0], G[1, 1], G[0, 1]]
    x, info, ok, msg = fsolve(residual, x0, full_output=True, xtol=1e-13)
    if ok != 1 or np.max(np.abs(residual(x))) > 1e-10:
        raise RuntimeError(f"Gaussian closure did not converge at e = {e}: {msg}")
    C = tensor(x)
    J = gaussian_collision_moments(C, e, order=order)
    return {"reduced_shear_rate": float(x[0]), "pressure_tensor": C,
            "cooling_rate": float(-np.trace(J) / 3.0 / nu0),
            "viscosity_ratio": float(-C[0, 1] / x[0])}


def _truncated_moments(mean, sd):
    """``E[Theta(Y) Y^p]``, ``p = 0..3``, of ``Y ~ N(mean, sd^2)`` (elementwise)."""
    from scipy.special import ndtr

    z = mean / sd
    Phi = ndtr(z)
    phi = np.exp(-0.5 * z * z) / math.sqrt(2.0 * math.pi)
    m, s = mean, sd
    return (Phi, m * Phi + s * phi, (m * m + s * s) * Phi + m * s * phi,
            (m**3 + 3.0 * m * s * s) * Phi + (m * m + 2.0 * s * s) * s * phi)


def enskog_gaussian_moments(second_moment, restitution, *, shear_rate, number_density,
                            contact_value=1.0, diameter=1.0, order=48):
    """Collision moments of Enskog's equation in uniform shear flow, Gaussian velocities.

    Particle 1 at ``r``, its partner at contact at ``r + sigma k`` (``k`` a unit vector),
    both peculiar velocities drawn from ``N(0, C)`` (mass 1): the partner's lab velocity
    carries the flow ``a sigma k_y`` more, so the relative velocity at contact is ``g =
    w - a sigma k_y e_x`` with ``w = c_1 - c_2 ~ N(0, 2C)``. With ``X = w . k`` (variance
    ``s_k^2 = k . 2C . k``), ``Y = g . k = X - mu``, ``mu = a sigma k_x k_y``, and
    ``E[w | X] = 2C k X / s_k^2``, the per-particle collisional change of ``<c_i c_j>``
    and the collisional-transfer pressure tensor are sphere integrals of truncated
    Gaussian moments ``M_p = E[Theta(Y) Y^p]`` (closed forms):

        J_ij = chi n sigma^2 int dk [-(1 + e)/4 (k_i q_j + q_i k_j)(M_3 + mu M_2)/s_k^2
                                     + (1 + e)^2/4 M_3 k_i k_j],      q = 2C k,
        P^c_ij = chi n^2 sigma^3 (1 + e)/4 int dk k_i k_j M_2

    (``P^c`` is the mean of ``r_ij (x) Delta p_i`` per unit volume and time, the
    engine's ``collision_virial``). At ``a = 0`` and ``chi = 1`` ``J`` is
    ``gaussian_collision_moments``; at equilibrium ``P^c = 4 phi chi n T 1``
    (``docs/shear.md``, "Enskog: the Gaussian closure with collisional transfer").

    Parameters
    ----------
    second_moment : (3, 3) array_like
        ``C = <c c>`` of the peculiar velocities.
    restitution : float
    shear_rate : float
        ``a`` of ``u_x = a y``.
    number_density, contact_value, diameter : float
        ``n``, ``chi`` (the pair correlation at contact) and ``sigma``.
    order : int
        Gauss-Legendre points in ``cos theta``.

    Returns
    -------
    J : (3, 3) ndarray
        Collisional ``d<c_i c_j>/dt`` per particle.
    Pc : (3, 3) ndarray
        Collisional-transfer pressure tensor.
    """
    e = _restitution(restitution)
    C = _second_moment(second_moment)
    a = _shear_rate(shear_rate)
    n = require_positive("number_density", number_density)
    chi = require_positive("contact_value", contact_value)
    sigma = require_positive("diameter", diameter)
    k, w = _sphere_rule(require_count("order", order))
    q = k @ (2.0 * C)
    s2 = np.einsum("ki,ki->k", k, q)
    mu = a * sigma * k[:, 0] * k[:, 1]
    _, _, M2, M3 = _truncated_moments(-mu, np.sqrt(s2))
    first = w * (M3 + mu * M2) / s2
    J = -(1.0 + e) / 4.0 * (np.einsum("k,ki,kj->ij", first, k, q)
                            + np.einsum("k,ki,kj->ij", first, q, k))
    J += (1.0 + e) ** 2 / 4.0 * np.einsum("k,ki,kj->ij", w * M3, k, k)
    Pc = n * n * sigma**3 * chi * (1.0 + e) / 4.0 * np.einsum("k,ki,kj->ij", w * M2, k, k)
    return chi * n * sigma**2 * J, Pc


def usf_enskog_gaussian(restitution, packing_fraction, *, order=48):
    """Steady uniform shear flow of inelastic spheres in Enskog's theory, Gaussian closure.

    Solves ``-a (d_ix C_jy + d_jx C_iy) + J_ij(C, a) = 0`` with
    ``enskog_gaussian_moments`` (the Carnahan-Starling ``chi``, ``sigma = m = 1``) at
    ``T = 1`` for ``a``, ``C_xx``, ``C_yy``, ``C_xy``: the kinetic moments' balance,
    whose trace is the energy balance ``-a (P^k_xy + P^c_xy) = (3/2) n T zeta`` (the
    work on the collisional stress enters through the shifted contacts). At
    ``packing_fraction -> 0`` it is ``usf_gaussian_closure``.

    Returns
    -------
    dict
        ``reduced_shear_rate`` (``a* = a / nu_0(T)``, ``T`` the kinetic temperature),
        ``reduced_shear_rate_chi`` (``a* / chi``, the number to compare with the dilute
        closures), ``kinetic_pressure_tensor`` (``P^k / (n T)``),
        ``pressure_tensor`` (``(P^k + P^c) / (n T)``), ``contact_value``.
    """
    from scipy.optimize import fsolve

    e = _restitution(restitution)
    phi = _packing(packing_fraction)
    order = require_count("order", order)
    if e == 1.0:
        raise ValueError("restitution=1: elastic spheres have no steady shear flow "
                         "without a thermostat")
    if phi == 0.0:
        g = usf_gaussian_closure(e, order=order)
        return {"reduced_shear_rate": g["reduced_shear_rate"],
                "reduced_shear_rate_chi": g["reduced_shear_rate"],
                "kinetic_pressure_tensor": g["pressure_tensor"],
                "pressure_tensor": g["pressure_tensor"], "contact_value": 1.0}
    n = number_density(phi)
    chi = contact_value(phi)
    nu0 = viscosity_collision_frequency(1.0, number_density=n)

    def tensor(x):
        cxx, cyy, cxy = x[1:]
        return np.array([[cxx, cxy, 0.0], [cxy, cyy, 0.0], [0.0, 0.0, 3.0 - cxx - cyy]])

    def residual(x):
        a = x[0] * chi * nu0
        C = tensor(x)
        if np.any(np.linalg.eigvalsh(C) <= 0):
            return np.full(4, 1e3)
        J, _ = enskog_gaussian_moments(C, e, shear_rate=a, number_density=n,
                                       contact_value=chi, order=order)
        return np.array([J[0, 0] - 2.0 * a * C[0, 1], J[1, 1], J[2, 2],
                         J[0, 1] - a * C[1, 1]]) / (chi * nu0)

    g = usf_gaussian_closure(e, order=order)
    G = g["pressure_tensor"]
    x0 = [g["reduced_shear_rate"], G[0, 0], G[1, 1], G[0, 1]]
    x, info, ok, msg = fsolve(residual, x0, full_output=True, xtol=1e-13)
    if ok != 1 or np.max(np.abs(residual(x))) > 1e-10:
        raise RuntimeError(f"Enskog Gaussian closure did not converge at e = {e}, "
                           f"phi = {phi}: {msg}")
    C = tensor(x)
    a = x[0] * chi * nu0
    _, Pc = enskog_gaussian_moments(C, e, shear_rate=a, number_density=n,
                                    contact_value=chi, order=order)
    return {"reduced_shear_rate": float(x[0] * chi), "reduced_shear_rate_chi": float(x[0]),
            "kinetic_pressure_tensor": C, "pressure_tensor": C + Pc / n,
            "contact_value": chi}


__all__ = ["SONINE_VISCOSITY_FACTOR", "number_density", "chapman_enskog_viscosity",
           "enskog_viscosity", "viscosity_collision_frequency", "usf_beta",
           "usf_cooling_rate", "usf_reduced_shear_rate", "usf_viscosity_ratio",
           "usf_temperature", "usf_pressure_tensor", "gaussian_collision_moments",
           "usf_gaussian_closure", "enskog_gaussian_moments", "usf_enskog_gaussian"]

"""The shear theory (``ase_needles.theory_shear``, ``docs/shear.md``) against independent
computations: the Chapman-Enskog collision integral of hard spheres by quadrature of the
deflection angle, the Grad collisional moments and the Sonine series of the viscosity by
Monte Carlo over the collision rule itself (plain NumPy, no kernel of the package),
Enskog's collisional transfer by the same Monte Carlo, and the uniform-shear steady state
by integrating the moment equations in time.

Monte Carlo tolerances are 4 standard errors estimated from the samples themselves
(batch means); the seeds are fixed, so the tests are deterministic.
"""

import inspect
import math

import numpy as np
import pytest
from scipy.integrate import quad, solve_ivp
from scipy.special import eval_genlaguerre

from ase_needles import theory_shear as ts
from ase_needles.errors import InputTypeError, require_positive
from ase_needles.theory import contact_value

BATCHES = 8


def _pairs(rng, size):
    """Maxwellian velocities at ``T = m = 1`` of two particles and a uniform unit
    normal ``n``."""
    v1 = rng.standard_normal((size, 3))
    v2 = rng.standard_normal((size, 3))
    n = rng.standard_normal((size, 3))
    n /= np.linalg.norm(n, axis=1)[:, None]
    return v1, v2, n


def _collide(v1, v2, n, e):
    """The smooth hard-sphere rule: ``v1' = v1 - (1 + e)/2 (g . n) n``; the impulse on 1."""
    gn = np.einsum("ij,ij->i", v1 - v2, n)
    dp1 = -(1.0 + e) / 2.0 * gn[:, None] * n
    return v1 + dp1, v2 - dp1, dp1, gn


def _sonine_psi(v, orders):
    """``V_x V_y S_l(m V^2 / 2T)``, ``S_l`` the Sonine polynomials of order 5/2."""
    x = 0.5 * np.einsum("ij,ij->i", v, v)
    return np.stack([v[:, 0] * v[:, 1] * eval_genlaguerre(k, 2.5, x) for k in orders], 1)


def _batch_mean(values):
    """Mean and standard error over ``BATCHES`` batch means (axis 0 of ``values``)."""
    values = np.asarray(values)
    return values.mean(0), values.std(0, ddof=1) / math.sqrt(len(values))


def collision_moments(e, samples, orders, seed):
    """Linearised collision integrals of ``n = sigma = m = T = 1`` spheres, by Monte Carlo.

    ``A_kl = int psi_k J[f_M (1 + psi_l), f_M]`` (linear part) with ``psi_l`` of
    ``_sonine_psi``, from the weak form ``int psi J[f, f] = (sigma^2/2) int f1 f2 dn
    Theta(g.n) (g.n) (psi_1' + psi_2' - psi_1 - psi_2)``: the normal drawn uniformly
    (``4 pi``) and both of its orientations used (the rule depends on ``(g.n) n`` only,
    hence the weight ``pi |g . n|``); and ``int m V^2 J[f_M, f_M]``. Per batch.
    """
    rng = np.random.default_rng(seed)
    A, E = [], []
    for _ in range(BATCHES):
        v1, v2, n = _pairs(rng, samples // BATCHES)
        w1, w2, _, gn = _collide(v1, v2, n, e)
        weight = math.pi * np.abs(gn)
        p1, p2 = _sonine_psi(v1, orders), _sonine_psi(v2, orders)
        dpsi = _sonine_psi(w1, orders) + _sonine_psi(w2, orders) - p1 - p2
        A.append(np.einsum("s,sk,sl->kl", weight, dpsi, p1 + p2) / len(gn))
        de = (np.sum(w1 * w1, 1) + np.sum(w2 * w2, 1) - np.sum(v1 * v1, 1)
              - np.sum(v2 * v2, 1))
        E.append(np.mean(weight * de))
    return np.array(A), np.array(E)


def test_first_sonine_viscosity_from_the_omega_integral():
    """``eta_1 = 5 T / (8 Omega^(2,2))`` (Chapman & Cowling eq. 10.1) with
    ``Omega^(2,2) = sqrt(T/(2 pi mu)) int exp(-g^2) g^7 Q^(2) dg`` and
    ``Q^(2) = 2 pi int (1 - cos^2 chi) b db``, the hard-sphere deflection
    ``chi = 2 arccos(b/sigma)`` integrated numerically; at two diameters, masses, T."""
    for sigma, m, T in ((1.0, 1.0, 1.0), (0.7, 2.5, 0.3)):
        q2 = 2 * math.pi * quad(lambda b, s=sigma: (1 - math.cos(2 * math.acos(b / s)) ** 2)
                                * b, 0, sigma)[0]
        mu = m / 2
        gamma7 = q2 * quad(lambda g: math.exp(-g * g) * g**7, 0, np.inf)[0]
        omega22 = math.sqrt(T / (2 * math.pi * mu)) * gamma7
        assert ts.chapman_enskog_viscosity(T, diameter=sigma, mass=m, sonine="first") == (
            pytest.approx(5 * T / (8 * omega22), rel=1e-12))


def test_grad_moments_from_the_collision_rule():
    """``beta(e)`` and ``zeta*(e)`` of the uniform-shear theory, and ``nu_0 = p/eta_1``,
    by Monte Carlo of the collision rule (``collision_moments``): for ``f = f_M (1 + c
    V_x V_y)`` (``P_xy = n T c``) the collisional ``dP_xy/dt`` is ``-beta nu_0 P_xy``, and
    ``int m V^2 J = -3 n T zeta``."""
    nu0 = ts.viscosity_collision_frequency(1.0, number_density=1.0)
    for e, seed in ((1.0, 1), (0.8, 2), (0.5, 3)):
        A, E = collision_moments(e, 1_600_000, [0], seed)
        beta, d_beta = _batch_mean(-A[:, 0, 0] / nu0)
        zeta, d_zeta = _batch_mean(-E / (3 * nu0))
        assert abs(beta - ts.usf_beta(e)) < 4 * d_beta, (e, beta, d_beta)
        assert d_beta < 0.01
        if e < 1:
            assert abs(zeta - ts.usf_cooling_rate(e)) < 4 * d_zeta, (e, zeta, d_zeta)
            assert d_zeta < 0.003
        else:
            assert abs(zeta) < 1e-12  # elastic: energy kept by every collision


def test_sonine_series_of_the_viscosity_converges_to_the_factor():
    """Galerkin solution of the Chapman-Enskog viscosity equation on ``V_x V_y S_l``,
    ``l < 4``, with the matrix ``A_kl`` of ``collision_moments`` (elastic): only ``b_0``
    of the source is non-zero (Sonine orthogonality), so ``eta_K / eta_1 =
    A_00 (A^-1)_00``. Four terms converge to within ``1e-4`` of the series' limit
    (Chapman & Cowling's sequence 1, 1 + 3/202, 1.01588, 1.01600), below the Monte Carlo
    error here; the error is from the spread of the batch estimates."""
    A, _ = collision_moments(1.0, 2_400_000, range(4), 7)
    A = 0.5 * (A + np.swapaxes(A, 1, 2))  # elastic: the linearised operator is symmetric
    factors = [a[0, 0] * np.linalg.inv(a)[0, 0] for a in A]
    factor, error = _batch_mean(factors)
    assert abs(factor - ts.SONINE_VISCOSITY_FACTOR) < 4 * error + 1e-4, (factor, error)
    assert error < 0.002  # the check resolves the 1.6 % of the factor
    assert ts.chapman_enskog_viscosity(1.0) / ts.chapman_enskog_viscosity(
        1.0, sonine="first") == pytest.approx(ts.SONINE_VISCOSITY_FACTOR, rel=1e-15)


def collisional_transfer(e, shear_rate, c, samples, seed, phi=0.1):
    """Collisional part of the pressure tensor ``P^c = (1/V) sum r_ij (x) Delta p_i``
    per unit time, by Monte Carlo over contacts of an Enskog gas at packing ``phi``
    (``n = 6 phi/pi``, ``sigma = m = T = 1``, contact pair density ``n^2 chi / 2``):
    sphere 1 at ``r_2 + n`` moves with the flow ``u_x = a y`` faster by ``a n_y``, and
    both velocities are drawn from ``f_M (1 + c V_x V_y)`` (weights). Per batch."""
    rng = np.random.default_rng(seed)
    density = 6 * phi / math.pi
    chi = contact_value(phi)
    out = []
    for _ in range(BATCHES):
        v1, v2, n = _pairs(rng, samples // BATCHES)
        v1[:, 0] += shear_rate * n[:, 1]
        weight = 1 + c * (v1[:, 0] - shear_rate * n[:, 1]) * v1[:, 1] + c * v2[:, 0] * v2[:, 1]
        _, _, dp1, gn = _collide(v1, v2, n, e)
        approaching = gn < 0
        # rate per volume of contacts in dn: (n^2 chi / 2) sigma^2 |g.n| dn, times 2 for
        # the ordered pairs (r_21 (x) dp_2 = r_12 (x) dp_1): 4 pi n^2 chi |g.n| on average
        rate = 4 * math.pi * density**2 * chi * np.abs(gn) * approaching * weight
        out.append(np.einsum("s,si,sj->ij", rate, n, dp1) / len(gn) / 2)
    return np.array(out)


def test_enskog_viscosity_collisional_transfer_from_contacts():
    """The parts of Enskog's viscosity that are collisional transfer, by Monte Carlo over
    contacts (``collisional_transfer``): at equilibrium ``P^c = 4 phi chi n T`` (the
    Carnahan-Starling-Enskog pressure's excess); in a shear flow of local Maxwellians,
    ``-P^c_xy / a = (768/(25 pi)) eta_1 phi^2 chi`` (the last term of
    ``enskog_viscosity``); and from the kinetic stress ``P^k_xy = n T c`` of a Grad
    distribution, ``P^c_xy = (8/5) phi chi P^k_xy`` (the ``8/5 phi chi`` in
    ``(1 + 8/5 phi chi)^2``)."""
    phi = 0.1
    n = 6 * phi / math.pi
    chi = contact_value(phi)
    eta1 = ts.chapman_enskog_viscosity(1.0, sonine="first")
    rest = collisional_transfer(1.0, 0.0, 0.0, 800_000, 11, phi)
    p_c, dp_c = _batch_mean(np.trace(rest, axis1=1, axis2=2) / 3)
    assert abs(p_c - 4 * phi * chi * n) < 4 * dp_c
    # antithetic pairs: the same draws at +a and -a (+c and -c); half their difference
    # is the odd part, free of the large even fluctuation of P_xy at a = 0
    a = 0.05  # linear response: the collisional P_xy is odd in a, its a^3 term ~ 1e-3
    odd = (collisional_transfer(1.0, a, 0.0, 800_000, 12, phi)
           - collisional_transfer(1.0, -a, 0.0, 800_000, 12, phi)) / 2
    eta_c, d_eta = _batch_mean(-odd[:, 0, 1] / a)
    expect = 768 / (25 * math.pi) * eta1 * phi**2 * chi
    assert abs(eta_c - expect) < 4 * d_eta + 2e-3 * expect
    assert d_eta < 0.005 * expect
    c = 0.2  # exact: linear in c
    odd = (collisional_transfer(1.0, 0.0, c, 800_000, 13, phi)
           - collisional_transfer(1.0, 0.0, -c, 800_000, 13, phi)) / 2
    ratio, d_ratio = _batch_mean(odd[:, 0, 1] / (n * c))
    assert abs(ratio - 1.6 * phi * chi) < 4 * d_ratio
    assert d_ratio < 0.03 * 1.6 * phi * chi


def test_enskog_viscosity_limits_and_chapman_cowling_form():
    """``phi = 0`` is the dilute gas; Chapman & Cowling's form ``1/chi + 0.8 b rho +
    0.7615 (b rho)^2 chi`` (``b rho = 4 phi``; ``0.7615 = 4/25 + 48/(25 pi f)`` to the
    four digits quoted here) agrees to that precision."""
    assert ts.enskog_viscosity(2.0, packing_fraction=0.0, diameter=0.5, mass=3.0) == (
        pytest.approx(ts.chapman_enskog_viscosity(2.0, diameter=0.5, mass=3.0), rel=1e-15))
    for phi in (0.05, 0.1, 0.3):
        chi = contact_value(phi)
        b_rho = 4 * phi
        cc = 1 / chi + 0.8 * b_rho + 0.7615 * b_rho**2 * chi
        assert ts.enskog_viscosity(1.0, packing_fraction=phi) / ts.chapman_enskog_viscosity(
            1.0) == pytest.approx(cc, abs=1e-4 * b_rho**2 * chi)


def _moment_rhs(a, e, n=1.0):
    """Grad's moment equations of the pressure tensor in uniform shear flow (Lagrangian
    frame): ``dP/dt = -a (e_x P_y. + P_.y e_x) - nu_0(T) beta (P - p 1) - zeta(T) p 1``
    with ``T = tr P / (3 n)``, written out from the Boltzmann equation's moments."""
    beta = (1 + e) * (3 - e) / 4
    zeta_star = 5 / 12 * (1 - e * e)

    def rhs(_, flat):
        P = flat.reshape(3, 3)
        p = np.trace(P) / 3
        nu0 = 3.2 * n * math.sqrt(math.pi * p / n)
        flow = np.zeros((3, 3))
        flow[0, :] += a * P[1, :]
        flow[:, 0] += a * P[:, 1]
        return (-flow - nu0 * beta * (P - p * np.eye(3)) - nu0 * zeta_star * p
                * np.eye(3)).ravel()

    return rhs


def test_usf_steady_state_from_integrating_the_moment_equations():
    """Start at ``P = n T 1`` with ``T = 1``, shear at ``a = 0.7`` and let Grad's moment
    equations run: the temperature and pressure tensor they reach are
    ``usf_temperature`` and ``usf_pressure_tensor`` (to the integrator's tolerance)."""
    for e, n in ((0.5, 1.0), (0.9, 0.3)):
        a = 0.7
        sol = solve_ivp(_moment_rhs(a, e, n), (0, 400), (n * np.eye(3)).ravel(),
                        method="LSODA", rtol=1e-10, atol=1e-12)
        P = sol.y[:, -1].reshape(3, 3)
        T = np.trace(P) / (3 * n)
        assert T == pytest.approx(ts.usf_temperature(a, restitution=e, number_density=n),
                                  rel=1e-6)
        assert P == pytest.approx(ts.usf_pressure_tensor(e, T=T, number_density=n),
                                  rel=1e-6, abs=1e-9)


def test_usf_energy_balance_and_viscosity():
    """Viscous heating balances cooling, ``-a P_xy = (3/2) n zeta T``, at the steady
    temperature; ``eta = -P_xy / a`` is ``usf_viscosity_ratio`` times ``eta_1(T)``; the
    trace of ``P`` is ``3 n T``; the reduced shear rate vanishes at ``e = 1``."""
    for e in (0.3, 0.6, 0.9, 0.99):
        a, n, sigma, m = 0.4, 0.02, 1.3, 2.0
        T = ts.usf_temperature(a, restitution=e, number_density=n, diameter=sigma, mass=m)
        P = ts.usf_pressure_tensor(e, T=T, number_density=n, diameter=sigma, mass=m)
        nu0 = ts.viscosity_collision_frequency(T, number_density=n, diameter=sigma, mass=m)
        assert a / nu0 == pytest.approx(ts.usf_reduced_shear_rate(e), rel=1e-13)
        zeta = ts.usf_cooling_rate(e) * nu0
        assert -a * P[0, 1] == pytest.approx(1.5 * n * zeta * T, rel=1e-13)
        assert np.trace(P) == pytest.approx(3 * n * T, rel=1e-14)
        eta1 = ts.chapman_enskog_viscosity(T, diameter=sigma, mass=m, sonine="first")
        assert -P[0, 1] / a == pytest.approx(ts.usf_viscosity_ratio(e) * eta1, rel=1e-13)
    assert ts.usf_reduced_shear_rate(1.0) == 0.0


# the pressure tensor over p of the DSMC steady state at e = 0.5 (docs/shear.md): an
# anisotropy far from Grad's linear regime
_SHEARED = np.array([[1.6694, -0.5740, 0.0], [-0.5740, 0.6353, 0.0], [0.0, 0.0, 0.6953]])


def test_gaussian_collision_moments_from_the_collision_rule():
    """The quadrature of ``gaussian_collision_moments`` against Monte Carlo over the
    collision rule itself: pairs drawn from the anisotropic Gaussian of the sheared state
    above (``n = sigma = 1``), the normal uniform (``4 pi``, both orientations, weight
    ``|g . n| / 2``), ``d<c_i c_j>/dt`` from particle 1's change; all six components within
    4 batch errors, and so the energy loss (the trace)."""
    rng = np.random.default_rng(12)
    e = 0.5
    L = np.linalg.cholesky(_SHEARED)
    batches = []
    for _ in range(BATCHES):
        v1, v2, n = _pairs(rng, 150_000)
        v1, v2 = v1 @ L.T, v2 @ L.T
        u1, _, _, gn = _collide(v1, v2, n, e)
        w = 4 * math.pi * np.abs(gn) / 2
        batches.append(np.einsum("k,ki,kj->ij", w, u1, u1) / len(w)
                       - np.einsum("k,ki,kj->ij", w, v1, v1) / len(w))
    mc, err = _batch_mean(batches)
    J = ts.gaussian_collision_moments(_SHEARED, e)
    assert np.all(np.abs(J - mc) < 4 * err + 1e-12), (J, mc, err)
    # the energy loss (the trace) within 4 errors of its own batches, each under 1.5 %
    tr, d_tr = _batch_mean([np.trace(b) for b in batches])
    assert abs(np.trace(J) - tr) < 4 * d_tr, (np.trace(J), tr, d_tr)
    assert d_tr < 0.015 * abs(tr)
    # the quadrature has converged: a coarser rule agrees to 1e-10 of the largest entry
    coarse = ts.gaussian_collision_moments(_SHEARED, e, order=32)
    assert np.abs(coarse - J).max() < 1e-10 * np.abs(J).max()


def test_gaussian_closure_reduces_to_grad_near_the_isotropic_state():
    """At ``C = 1`` the cooling rate is ``(5/12)(1 - e^2) nu_0`` and the traceless part
    vanishes (to quadrature round-off); the response of ``J`` to a small traceless
    ``Pi_xy`` is Grad's ``-beta nu_0 Pi_xy`` (the Gaussian and Grad's distribution agree
    to first order in ``Pi``: central difference, error ``O(eps^2)``)."""
    nu0 = ts.viscosity_collision_frequency(1.0, number_density=1.0)
    for e in (0.9, 0.5):
        J = ts.gaussian_collision_moments(np.eye(3), e)
        assert -np.trace(J) / 3 / nu0 == pytest.approx(ts.usf_cooling_rate(e), rel=1e-12)
        assert J - np.trace(J) / 3 * np.eye(3) == pytest.approx(np.zeros((3, 3)), abs=1e-12)
        eps = 1e-4
        C = np.eye(3)
        C[0, 1] = C[1, 0] = eps
        Jp = ts.gaussian_collision_moments(C, e)
        C[0, 1] = C[1, 0] = -eps
        Jm = ts.gaussian_collision_moments(C, e)
        assert -(Jp - Jm)[0, 1] / (2 * eps) / nu0 == pytest.approx(ts.usf_beta(e),
                                                                   rel=1e-7)


def test_gaussian_closure_steady_state():
    """The closure's steady state: its own moment equations hold (energy balance
    ``-a* P_xy/p = (3/2) zeta*``); as ``e -> 1`` it tends to Grad's solution (relative
    gap in ``a*`` falling like ``1 - e``: 1.3 % at ``e = 0.9``, 0.13 % at 0.99); at ``e = 0.5`` it
    cools faster than the Maxwellian (``zeta*`` 6.6 % above) and gives ``P_zz > P_yy``
    (the normal-stress difference Grad's linear theory has not)."""
    for e in (0.99, 0.9, 0.5):
        g = ts.usf_gaussian_closure(e)
        a, P = g["reduced_shear_rate"], g["pressure_tensor"]
        assert -a * P[0, 1] == pytest.approx(1.5 * g["cooling_rate"], rel=1e-9)
        assert np.trace(P) == pytest.approx(3.0, rel=1e-14)
        assert g["viscosity_ratio"] == pytest.approx(-P[0, 1] / a, rel=1e-14)
    gap = [ts.usf_gaussian_closure(e)["reduced_shear_rate"] / ts.usf_reduced_shear_rate(e)
           - 1 for e in (0.9, 0.99)]
    assert 0.08 < gap[1] / gap[0] < 0.12, gap
    g = ts.usf_gaussian_closure(0.5)
    assert 1.05 < g["cooling_rate"] / ts.usf_cooling_rate(0.5) < 1.08
    assert g["pressure_tensor"][2, 2] - g["pressure_tensor"][1, 1] > 0.03


def test_enskog_gaussian_moments_from_shifted_contacts():
    """``enskog_gaussian_moments`` against Monte Carlo over the collision rule at shifted
    contacts: peculiar velocities from the sheared Gaussian above, ``k`` uniform (``4 pi``,
    one orientation: the partner sits at ``+sigma k``), the relative velocity ``g = c_1 -
    c_2 - a sigma k_y e_x`` with a large shift (``a sigma = 0.8`` thermal speeds, far
    beyond first order), weight ``Theta(g . k)(g . k)``; ``J`` from particle 1's change
    and ``P^c`` from ``sigma k (x) Delta p``. Within 4 batch errors; at ``a = 0``
    ``J`` is ``gaussian_collision_moments`` times ``chi``."""
    rng = np.random.default_rng(13)
    e, shift, n, chi = 0.7, 0.8, 0.3, 1.4
    L = np.linalg.cholesky(_SHEARED)
    J_b, P_b = [], []
    for _ in range(BATCHES):
        v1, v2, k = _pairs(rng, 150_000)
        v1, v2 = v1 @ L.T, v2 @ L.T
        g = v1 - v2
        g[:, 0] -= shift * k[:, 1]
        gk = np.einsum("ij,ij->i", g, k)
        w = 4 * math.pi * np.where(gk > 0, gk, 0.0)
        dp1 = -(1 + e) / 2 * gk[:, None] * k
        u1 = v1 + dp1
        J_b.append(chi * n * (np.einsum("k,ki,kj->ij", w, u1, u1)
                              - np.einsum("k,ki,kj->ij", w, v1, v1)) / len(w))
        # r_12 = -sigma k, impulse dp1; per unit volume: n^2 chi sigma^2 / 2 pairs' rate
        P_b.append(0.5 * n * n * chi * np.einsum("k,ki,kj->ij", w, -k, dp1) / len(w))
    J, Pc = ts.enskog_gaussian_moments(_SHEARED, e, shear_rate=shift, number_density=n,
                                       contact_value=chi)
    for exact, batches in ((J, J_b), (Pc, P_b)):
        mc, err = _batch_mean(batches)
        assert np.all(np.abs(exact - mc) < 4 * err + 1e-12), (exact, mc, err)
    J0, _ = ts.enskog_gaussian_moments(_SHEARED, e, shear_rate=0.0, number_density=n,
                                       contact_value=chi)
    assert np.abs(J0 - chi * n * ts.gaussian_collision_moments(_SHEARED, e)).max() < 1e-12


def test_enskog_gaussian_closure_limits():
    """At equilibrium the collisional transfer is Enskog's pressure ``4 phi chi n T``; the
    sheared steady state tends to the dilute closure as ``phi -> 0`` (the gap in
    ``a*/chi`` linear in ``phi``: 0.36 % at 0.0025, about four times that at 0.01) and
    its total stress contains the collisional part (``|P_xy|`` grows with ``phi``)."""
    phi = 0.1
    n = ts.number_density(phi)
    chi = contact_value(phi)
    _, Pc = ts.enskog_gaussian_moments(np.eye(3), 1.0, shear_rate=0.0, number_density=n,
                                       contact_value=chi)
    assert Pc == pytest.approx(4 * phi * chi * n * np.eye(3), rel=1e-12, abs=1e-14)
    dilute = ts.usf_gaussian_closure(0.9)["reduced_shear_rate"]
    gaps = [ts.usf_enskog_gaussian(0.9, p)["reduced_shear_rate_chi"] / dilute - 1
            for p in (0.0025, 0.01)]
    assert -0.005 < gaps[0] < 0 and 3.6 < gaps[1] / gaps[0] < 4.2, gaps
    r = ts.usf_enskog_gaussian(0.9, 0.05)
    assert r["pressure_tensor"][0, 1] < r["kinetic_pressure_tensor"][0, 1] < 0
    assert ts.usf_enskog_gaussian(0.9, 0.0)["reduced_shear_rate"] == dilute


@pytest.mark.parametrize("call, field", [
    (lambda: ts.chapman_enskog_viscosity(-1.0), "T"),
    (lambda: ts.chapman_enskog_viscosity(1.0, diameter=0.0), "diameter"),
    (lambda: ts.chapman_enskog_viscosity(1.0, sonine=2), "sonine"),
    (lambda: ts.enskog_viscosity(1.0, packing_fraction=0.8), "packing_fraction"),
    (lambda: ts.usf_beta(1.5), "restitution"),
    (lambda: ts.usf_temperature(1.0, restitution=0.5), "packing_fraction"),
    (lambda: ts.usf_temperature(1.0, restitution=1.0, number_density=1.0), "restitution"),
    (lambda: ts.usf_temperature(-1.0, restitution=0.5, number_density=1.0), "shear_rate"),
    (lambda: ts.gaussian_collision_moments(-np.eye(3), 0.5), "second_moment"),
    (lambda: ts.usf_gaussian_closure(1.0), "restitution"),
    (lambda: ts.enskog_gaussian_moments(np.eye(3), 0.5, shear_rate=1.0,
                                        number_density=-1.0), "number_density"),
    (lambda: ts.usf_enskog_gaussian(0.5, 0.8), "packing_fraction"),
])
def test_bad_input_names_the_field(call, field):
    with pytest.raises(ValueError, match=field):
        call()


#: (function, its good arguments, the field to spoil): every number of the public
#: functions, by position or keyword
_FIELDS = [
    (ts.number_density, (0.1,), {}, "packing_fraction"),
    (ts.number_density, (0.1,), {}, "diameter"),
    (ts.chapman_enskog_viscosity, (1.0,), {}, "T"),
    (ts.chapman_enskog_viscosity, (1.0,), {}, "mass"),
    (ts.enskog_viscosity, (1.0,), {"packing_fraction": 0.1}, "packing_fraction"),
    (ts.viscosity_collision_frequency, (1.0,), {"number_density": 1.0}, "number_density"),
    (ts.usf_beta, (0.5,), {}, "restitution"),
    (ts.usf_reduced_shear_rate, (0.5,), {}, "restitution"),
    (ts.usf_temperature, (1.0,), {"restitution": 0.5, "number_density": 1.0}, "shear_rate"),
    (ts.usf_temperature, (1.0,), {"restitution": 0.5, "number_density": 1.0}, "restitution"),
    (ts.usf_temperature, (1.0,), {"restitution": 0.5, "number_density": 1.0}, "mass"),
    (ts.usf_pressure_tensor, (0.5,), {}, "T"),
    (ts.usf_pressure_tensor, (0.5,), {}, "mass"),
    (ts.gaussian_collision_moments, (np.eye(3), 0.5), {}, "restitution"),
    (ts.gaussian_collision_moments, (np.eye(3), 0.5), {}, "order"),
    (ts.usf_gaussian_closure, (0.5,), {}, "order"),
    (ts.enskog_gaussian_moments, (np.eye(3), 0.5),
     {"shear_rate": 1.0, "number_density": 1.0}, "shear_rate"),
    (ts.enskog_gaussian_moments, (np.eye(3), 0.5),
     {"shear_rate": 1.0, "number_density": 1.0}, "contact_value"),
    (ts.usf_enskog_gaussian, (0.5, 0.05), {}, "packing_fraction"),
    (ts.usf_enskog_gaussian, (0.5, 0.05), {}, "order"),
]
def _spoil(function, args, kwargs, field, bad):
    args, kwargs = list(args), dict(kwargs)
    names = list(inspect.signature(function).parameters)
    k = names.index(field)
    if k < len(args):
        args[k] = bad
    else:
        kwargs[field] = bad
    return lambda: function(*args, **kwargs)


@pytest.mark.parametrize("bad", ["0.5", True, None, np.array([0.5]), 0.5 + 0j],
                         ids=["str", "bool", "None", "array", "complex"])
@pytest.mark.parametrize("function, args, kwargs, field", _FIELDS,
                         ids=[f"{f.__name__}-{field}" for f, _, _, field in _FIELDS])
def test_a_number_of_the_wrong_type_is_refused_before_any_work(function, args, kwargs,
                                                               field, bad, monkeypatch):
    """Strings and bools are not numbers here (``float("0.5")`` and ``float(True)`` would
    take them): the same ``InputTypeError`` as ``errors.require_positive``'s, naming the
    field and what it got, raised before a quadrature or a solve starts."""
    call = _spoil(function, args, kwargs, field, bad)

    def work(*a, **k):
        raise AssertionError("the work started before the inputs were checked")

    monkeypatch.setattr(ts, "_sphere_rule", work)
    with pytest.raises(InputTypeError, match=rf"^{field} must be .*, not {type(bad).__name__}"):
        call()


@pytest.mark.parametrize("function, args, kwargs, field",
                         [f for f in _FIELDS if f[3] not in ("restitution", "packing_fraction",
                                                              "order", "shear_rate")],
                         ids=lambda x: getattr(x, "__name__", None))
@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan, math.inf])
def test_positive_fields_say_what_require_positive_says(function, args, kwargs, field, bad):
    call = _spoil(function, args, kwargs, field, bad)
    with pytest.raises(ValueError) as got:
        call()
    with pytest.raises(ValueError) as expected:
        require_positive(field, bad)
    assert str(got.value) == str(expected.value)


def test_one_sonine_order_is_the_integer_one_not_true():
    assert ts.chapman_enskog_viscosity(1.0, sonine=1) == ts.chapman_enskog_viscosity(
        1.0, sonine="first")
    with pytest.raises(ValueError, match="sonine"):
        ts.chapman_enskog_viscosity(1.0, sonine=True)


def test_second_moment_of_strings_is_refused():
    with pytest.raises(InputTypeError, match="second_moment must be a 3x3 matrix of real"):
        ts.gaussian_collision_moments(np.eye(3).astype(str), 0.5)
    with pytest.raises(ValueError, match="second_moment must be a symmetric positive"):
        ts.gaussian_collision_moments(np.full((3, 3), np.nan), 0.5)

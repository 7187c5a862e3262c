"""Tests of the continuum (Bessel) theory against anchors, limits and a direct ODE solution."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.special import gamma, jv

from beadcol.reference_solver import params, theory


def paper_formula(Omega):
    """The paper's real undamped R^{-1}, eq. (response), written out independently."""
    Omega = np.asarray(Omega, dtype=float)
    return (6.0 / 25.0) ** 0.2 * gamma(0.6) * Omega**0.4 * jv(-0.4, 0.4 * math.sqrt(6.0) * Omega)


# Direct solution of the damped linear continuum equation, independent of any Bessel function.
#
# Derivation. In x = 1 - z/L, tau = t/T (u in metres) the paper's eq. (motion) becomes
#   u_tautau = -gamma^2 + (1/gamma) d/dx [u_x^{3/2} + b u_{tau x} sqrt(u_x)],  b = beta/(kappa T),
# (kappa T^2 L^{-5/2} = 1/gamma and beta T L^{-5/2} = b/gamma). Put u = U + w with the static
# U = (3/5) gamma^2 (x^{5/3} - 1), U_x = gamma^2 x^{2/3}, sqrt(U_x) = gamma x^{1/3}, and keep
# terms linear in w:  u_x^{3/2} -> U_x^{3/2} + (3/2) gamma x^{1/3} w_x,
# b u_{tau x} sqrt(u_x) -> b gamma x^{1/3} w_{tau x}.  The static part cancels -gamma^2, so
#   w_tautau = (3/2) d/dx [x^{1/3} (w + (2/3) b w_tau)_x],
# and for w = X(x) exp(i Omega tau):
#   (3/2) (1 + i (2/3) b Omega) (x^{1/3} X')' + Omega^2 X = 0,
# with zero stress at the top (x^{1/3} X' = 0 at x = 0) and the driver at x = 1.
# With S = x^{1/3} X' and x = s^3 the system is regular at the top:
#   dX/ds = 3 s S,  dS/ds = -3 s^2 Omega^2 X / ((3/2) (1 + i (2/3) b Omega)),
# started from X = 1, S = 0 at s = 0; then R^{-1} = X(1)/X(0) = X(1).
def ode_reciprocal_response(Omega, b):
    """R^{-1} from integrating the damped linear continuum ODE from the free top to the driver."""
    coeff = Omega**2 / (1.5 * (1.0 + 1j * (2.0 / 3.0) * b * Omega))

    def rhs(s, y):
        return np.array([3.0 * s * y[1], -3.0 * s * s * coeff * y[0]])

    sol = solve_ivp(
        rhs, (0.0, 1.0), np.array([1.0 + 0j, 0j]), method="DOP853", rtol=1e-13, atol=1e-15
    )
    assert sol.success
    return sol.y[0, -1] / sol.y[0, 0]


def test_anchor_values():
    assert abs(theory.reciprocal_response(0.1) - 0.9960029991) < 1e-9
    assert abs(theory.reciprocal_response(1.0) - 0.6290921483) < 1e-9
    assert abs(theory.resonances(1)[0] - 1.7870817497) < 1e-9


def test_scales_of_the_paper_figure():
    kappa, length, g = 2000.0, 50.0, 9.81
    assert abs(params.time_scale(length, kappa, g) - 1.413145) < 5e-7
    assert abs(params.gamma_squared(length, kappa, g) - 19.5904) < 5e-5


def test_zero_frequency_and_scalar_types():
    r0 = theory.reciprocal_response(0.0)
    assert isinstance(r0, complex)
    assert r0 == 1.0
    assert theory.reciprocal_response(np.array([0.0, 1e-9, 0.5])).shape == (3,)
    assert theory.response_phase(0.5) == pytest.approx(0.0, abs=1e-15)


def test_undamped_equals_paper_formula():
    # Across the switch from the power series (|z| < 2) to scipy's complex jv.
    Omega = np.linspace(0.01, 30.0, 3001)
    r = theory.reciprocal_response(Omega)
    p = paper_formula(Omega)
    assert np.max(np.abs(r.imag)) < 1e-14
    away = np.abs(p) > 1e-2
    assert np.max(np.abs(r.real - p)[away] / np.abs(p[away])) < 1e-12
    assert np.max(np.abs(r.real - p)) < 1e-13


def test_small_omega_series_error_is_order_six():
    # Exact next term: -(6/25)^3 Omega^6 / (3! (3/5)(8/5)(13/5)).
    c6 = -(0.24**3) / (6.0 * 0.6 * 1.6 * 2.6)
    errors = []
    for Omega in (0.1, 0.2):
        err = theory.reciprocal_response(Omega).real - theory.small_omega_series(Omega)
        errors.append(err)
        assert err / (c6 * Omega**6) == pytest.approx(1.0, abs=2e-3)
    slope = math.log(errors[1] / errors[0]) / math.log(2.0)
    assert abs(slope - 6.0) < 0.01


def test_b_to_zero_limit():
    Omega = np.array([0.3, 1.0, 2.5, 4.0, 7.0, 12.0])
    r0 = theory.reciprocal_response(Omega)
    for b in (1e-6, 1e-8, 1e-10):
        assert np.max(np.abs(theory.reciprocal_response(Omega, b) - r0)) < 50.0 * b
    # The change is linear in b (first-order perturbation).
    d1 = (theory.reciprocal_response(Omega, 1e-6) - r0) / 1e-6
    d2 = (theory.reciprocal_response(Omega, 1e-7) - r0) / 1e-7
    assert np.max(np.abs(d1 - d2) / np.abs(d2)) < 1e-4


def test_damped_modulus_exceeds_one_at_high_frequency():
    # Undamped: |R^{-1}| <= 1 at every frequency (the paper's claim).
    Omega = np.linspace(0.0, 40.0, 40001)
    assert np.all(theory.critical_Gamma(Omega) <= 1.0 + 1e-14)
    # b = 0.03: still below one at Omega = 6, above one for every Omega >= 9.62 (crossing 9.6144).
    assert theory.critical_Gamma(6.0, 0.03) < 1.0
    high = np.linspace(9.62, 40.0, 30001)
    assert np.all(theory.critical_Gamma(high, 0.03) > 1.0)
    assert theory.critical_Gamma(20.0, 0.03) > 10.0
    # b = 0.3 crosses earlier (3.1914).
    assert np.all(theory.critical_Gamma(np.linspace(3.2, 40.0, 3001), 0.3) > 1.0)


def test_phase_lags_with_damping():
    # exp(+i Omega tau): below the first resonance the top bead lags the drive slightly,
    # just above it it is nearly in antiphase.
    assert -0.05 < theory.response_phase(1.0, 0.03) < 0.0
    assert abs(abs(theory.response_phase(3.0, 0.03)) - math.pi) < 0.05


@pytest.mark.parametrize("b", [0.0, 0.01, 0.03, 0.3])
def test_damped_formula_matches_direct_ode(b):
    Omegas = [0.2, 0.7, 1.3, 1.787, 2.5, 3.4, 4.2, 5.0]
    closed = theory.reciprocal_response(np.array(Omegas), b)
    for Omega, c in zip(Omegas, closed, strict=True):
        direct = ode_reciprocal_response(Omega, b)
        # Near the undamped zero the modulus is ~b; compare relative to max(|R^{-1}|, 1e-2).
        assert abs(c - direct) / max(abs(direct), 1e-2) < 1e-9, (Omega, b, c, direct)


def test_linearised_flux_gives_two_thirds_b():
    # Finite-difference linearisation of the paper's flux u_x^{3/2} + b u_{tau x} sqrt(u_x)
    # about U_x = gamma^2 x^{2/3}: the ratio of the rate to the strain coefficient is (2/3) b.
    b, gam2 = 0.03, 19.5904
    for x in (0.1, 0.5, 1.0):
        ux = gam2 * x ** (2.0 / 3.0)

        def flux(strain, rate, ux=ux):
            return (ux + strain) ** 1.5 + b * rate * math.sqrt(ux + strain)

        h = 1e-6 * ux
        d_strain = (flux(h, 0.0) - flux(-h, 0.0)) / (2 * h)
        d_rate = (flux(0.0, h) - flux(0.0, -h)) / (2 * h)
        assert d_rate / d_strain == pytest.approx(2.0 / 3.0 * b, rel=1e-8)


def test_resonances_are_sign_changing_zeros():
    Om = theory.resonances(6)
    assert np.all(np.diff(Om) > 3.0)
    assert np.all(np.diff(Om) < 3.3)
    assert np.max(np.abs(theory.reciprocal_response(Om).real)) < 1e-13
    below = theory.reciprocal_response(Om - 1e-6).real
    above = theory.reciprocal_response(Om + 1e-6).real
    assert np.all(below * above < 0.0)
    # Also zeros of the direct ODE solution (to its accuracy).
    assert abs(ode_reciprocal_response(Om[0], 0.0)) < 1e-10


def test_extrema_have_zero_derivative():
    Om_res = theory.resonances(6)
    Om, val = theory.extrema(5)
    assert np.all((Om > Om_res[:-1]) & (Om < Om_res[1:]))
    np.testing.assert_allclose(theory.reciprocal_response(Om).real, val, rtol=1e-14)
    h = 1e-5
    deriv = (theory.reciprocal_response(Om + h).real - theory.reciprocal_response(Om - h).real) / (
        2 * h
    )
    assert np.max(np.abs(deriv)) < 1e-8
    # Alternating minima (negative) and maxima (positive), true local extrema.
    assert np.all(val[::2] < 0.0)
    assert np.all(val[1::2] > 0.0)
    side = theory.reciprocal_response(np.concatenate([Om - 1e-3, Om + 1e-3])).real
    assert np.all(np.abs(side) < np.abs(np.concatenate([val, val])))
    assert val[0] == pytest.approx(-0.79773615, abs=1e-8)


def test_critical_amplitude_and_Gamma():
    kappa, length, g = 2000.0, 50.0, 9.81
    T = params.time_scale(length, kappa, g)
    omega = np.array([0.1, 0.5, 1.0])
    A = theory.critical_amplitude(omega, length, kappa, g)
    np.testing.assert_allclose(A, g / omega**2 - 0.4 * 19.5904, rtol=0, atol=3e-5)
    # A0_c omega^2 / g is the two-term series 1 - (2/5) Omega^2.
    np.testing.assert_allclose(A * omega**2 / g, 1.0 - 0.4 * (omega * T) ** 2, rtol=1e-12)
    assert theory.critical_Gamma(1.0) == pytest.approx(0.6290921483, abs=1e-9)
    assert theory.critical_Gamma(3.0, 0.3) == pytest.approx(
        abs(theory.reciprocal_response(3.0, 0.3)), rel=1e-15
    )

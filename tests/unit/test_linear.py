"""Tests of the exact discrete linear response (beadcol.reference_solver.linear)."""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest
from scipy.special import gamma as gamma_fn
from scipy.special import jv

from beadcol.reference_solver import params
from beadcol.reference_solver.linear import (
    bead_amplitudes,
    eigenfrequencies,
    highest_eigenfrequency,
    top_response,
)

OMEGA_1 = 1.7870817497  # first zero of the continuum R^{-1} (Poeschel and Schwager 1998)
RINV_AT_1 = 0.6290921483  # continuum R^{-1}(Omega = 1), undamped


def _rinv_local(Omega, b=0.0):
    """Continuum R^{-1}(Omega; b) = Gamma(3/5) (z/2)^(2/5) J_(-2/5)(z), z = (6/5) k."""
    k2 = (2.0 / 3.0) * Omega**2 / (1.0 + 1j * (2.0 / 3.0) * b * Omega)
    z = 1.2 * np.sqrt(complex(k2))
    return complex(gamma_fn(0.6) * (z / 2.0) ** 0.4 * jv(-0.4, z))


try:  # the project's continuum theory, if present
    from beadcol.reference_solver.theory import reciprocal_response as _rinv_theory
except ImportError:  # pragma: no cover - depends on the tree
    _rinv_theory = None


def _rinv(Omega, b=0.0):
    """Continuum R^{-1}: beadcol.reference_solver.theory if available, else the local helper."""
    if _rinv_theory is not None:
        return complex(_rinv_theory(Omega, b))
    return _rinv_local(Omega, b)


def _random_column(rng, n, damped):
    """A column with random-ish material parameters (SI)."""
    return params.Column(
        n_beads=n,
        radius=10 ** rng.uniform(-3.5, -1.0),
        density=rng.uniform(1000.0, 8000.0),
        mu=10 ** rng.uniform(6.0, 10.0),
        alpha=10 ** rng.uniform(-1.0, 1.0) if damped else 0.0,
        gravity=rng.uniform(5.0, 15.0),
    )


def _banded_top(column, kind, omega):
    return np.array([bead_amplitudes(column, kind, w)[-1] for w in omega])


def _test_frequencies(column, kind):
    """Frequencies below, between and above the resonances (away from them)."""
    w = eigenfrequencies(column, kind)
    between = 0.5 * (w[:-1] + w[1:])
    return np.concatenate(
        (
            [1e-3 * w[0], 0.5 * w[0]],
            between[:: max(1, len(between) // 10)],
            [1.2 * w[-1], 3 * w[-1]],
        )
    )


def _continuum_column(n, convention, b=0.0, kappa=2000.0, length=50.0, density=2500.0, g=9.81):
    """Column representing the continuum scene (kappa m^2/s^2, L m); returns (column, T)."""
    t_scale = params.time_scale(length, kappa, g)
    column = params.Column(
        n_beads=n,
        radius=params.radius_from_length(n, length, convention),
        density=density,
        mu=params.mu_from_kappa(kappa, density),
        alpha=params.alpha_from_beta(b * kappa * t_scale, density),
        gravity=g,
        length_convention=convention,
    )
    return column, t_scale


def _order(ns, err):
    """Convergence order p of err ~ C N^-p from a log-log least-squares fit."""
    return -np.polyfit(np.log(ns), np.log(np.abs(err)), 1)[0]


# --- exactness -------------------------------------------------------------------------


@pytest.mark.parametrize("kind", params.DRIVE_KINDS)
@pytest.mark.parametrize("damped", [False, True])
@pytest.mark.parametrize("n", [1, 2, 7, 100])
def test_top_response_matches_banded_solve(n, kind, damped):
    rng = np.random.default_rng(1000 * n + 10 * damped + (kind == "wall"))
    column = _random_column(rng, n, damped)
    omega = _test_frequencies(column, kind)
    h = top_response(column, kind, omega)
    ref = _banded_top(column, kind, omega)
    assert h.shape == omega.shape
    np.testing.assert_allclose(h, ref, rtol=1e-10, atol=0)


@pytest.mark.parametrize("kind", params.DRIVE_KINDS)
def test_bead_amplitudes_match_dense_solve(kind):
    column = _random_column(np.random.default_rng(7), 7, damped=True)
    w = 1.3 * eigenfrequencies(column, kind, 2)[1]
    s, d = column.rest_stiffness(kind)
    k = np.append(s + 1j * w * d, 0.0)
    a = np.diag(k[:-1] + k[1:] - column.mass * w**2) - np.diag(k[1:-1], 1) - np.diag(k[1:-1], -1)
    rhs = np.zeros(7, dtype=complex)
    rhs[0] = k[0]
    u = bead_amplitudes(column, kind, w)
    assert u[0] == 1.0
    np.testing.assert_allclose(u[1:], np.linalg.solve(a, rhs), rtol=1e-12)


@pytest.mark.parametrize("kind", params.DRIVE_KINDS)
@pytest.mark.parametrize("damped", [False, True])
def test_single_bead_closed_form(kind, damped):
    column = _random_column(np.random.default_rng(3), 1, damped)
    s, d = column.rest_stiffness(kind)
    w0 = math.sqrt(s[0] / column.mass)
    # (within 1 % of resonance so that cancellation in K - m w^2 stays below 1e-14)
    omega = w0 * np.array([0.0, 0.1, 0.7, 0.99, 1.01, 1.5, 10.0])
    k = s[0] + 1j * omega * d[0]
    np.testing.assert_allclose(
        top_response(column, kind, omega), k / (k - column.mass * omega**2), rtol=1e-13
    )


@pytest.mark.parametrize("kind", params.DRIVE_KINDS)
def test_zero_frequency_limit(kind):
    column = _random_column(np.random.default_rng(5), 100, damped=True)
    w1 = eigenfrequencies(column, kind, 1)[0]
    h = top_response(column, kind, np.array([0.0, 1e-8 * w1, 1e-5 * w1]))
    np.testing.assert_allclose(h, 1.0, rtol=0, atol=1e-9)
    assert top_response(column, kind, 0.0) == 1.0  # scalar in, scalar out, exact


def _exact_top(column, kind, omega):
    """H in exact rational arithmetic for the given float inputs (undamped)."""
    s, _ = column.rest_stiffness(kind)
    mw2 = Fraction(column.mass) * Fraction(omega) ** 2
    r, k_above, h = Fraction(0), Fraction(0), Fraction(1)
    for k_below in map(Fraction, s[::-1]):
        r = k_below / (k_below - mw2 + k_above * (1 - r))
        h *= r
        k_above = k_below
    return float(h)


def test_near_resonance_undamped_is_finite_and_accurate():
    column = _random_column(np.random.default_rng(11), 100, damped=False)
    w = eigenfrequencies(column, "bead")
    modes = [0, 5, 50, 99]
    detune = np.repeat([1e-9, -1e-7], len(modes))
    omega = np.tile(w[modes], 2) * (1 + detune)
    h = top_response(column, "bead", omega)
    assert np.all(np.isfinite(h))
    # Resonances of the top bead, except the highest mode: it is localised at the stiff
    # bottom and the top bead hardly moves (|H| ~ 1e-36 there).
    assert np.all(np.abs(h[[0, 1, 2, 4, 5, 6]]) > 1e2)
    assert np.all(np.abs(h[[3, 7]]) < 1e-20)
    # Conditioning ~ 1/detuning; observed relative error <= 2e-14/|detuning| (the banded
    # LU solve is ~5x worse here).
    exact = np.array([_exact_top(column, "bead", x) for x in omega])
    np.testing.assert_array_less(np.abs(h / exact - 1), 1e-13 / np.abs(detune))


def test_dense_undamped_sweep_has_no_nan():
    column = _random_column(np.random.default_rng(13), 300, damped=False)
    omega = np.linspace(0.0, 2.5 * highest_eigenfrequency(column, "bead"), 200001)
    h = top_response(column, "bead", omega)
    assert np.all(np.isfinite(h))
    assert np.all(np.isfinite(np.angle(h)))


@pytest.mark.parametrize("damped", [False, True])
def test_high_frequency_underflow_in_log_form(damped):
    column = _random_column(np.random.default_rng(17), 10000, damped)
    w = 1e3 * highest_eigenfrequency(column, "bead")
    s, d = column.rest_stiffness("bead")
    # Far above the band every bead is mass-dominated: H ~ prod_j K_{j-1} / (-m w^2).
    approx = np.sum(np.log(np.abs(s + 1j * w * d) / (column.mass * w**2)))
    log_h = top_response(column, "bead", np.array([w]), log=True)[0]
    assert approx < -1e5  # |H| underflows any float
    assert math.isclose(log_h.real, approx, rel_tol=1e-6)
    assert top_response(column, "bead", w) == 0.0


def test_eigenfrequencies_are_poles_and_match_dense():
    column = _random_column(np.random.default_rng(19), 7, damped=False)
    for kind in params.DRIVE_KINDS:
        s, _ = column.rest_stiffness(kind)
        k = np.diag(np.append(s, 0.0)[:-1] + np.append(s, 0.0)[1:]) - np.diag(s[1:], 1)
        k -= np.diag(s[1:], -1)
        dense = np.sqrt(np.sort(np.linalg.eigvalsh(k / column.mass)))
        w = eigenfrequencies(column, kind)
        np.testing.assert_allclose(w, dense, rtol=1e-12)
        np.testing.assert_allclose(eigenfrequencies(column, kind, 3), dense[:3], rtol=1e-12)
        assert highest_eigenfrequency(column, kind) == pytest.approx(dense[-1], rel=1e-12)
        # 1/H vanishes at an eigenfrequency (the top bead moves in every mode).
        assert np.all(np.abs(1.0 / top_response(column, kind, w)) < 1e-8)
    single = _random_column(np.random.default_rng(23), 1, damped=False)
    s, _ = single.rest_stiffness("bead")
    assert eigenfrequencies(single, "bead")[0] == pytest.approx(math.sqrt(s[0] / single.mass))


# --- continuum limit ---------------------------------------------------------------------

NS = np.array([25, 50, 100, 200, 400])


def test_continuum_reference_anchors():
    assert _rinv(1.0).real == pytest.approx(RINV_AT_1, abs=1e-9)
    assert abs(_rinv(OMEGA_1)) < 1e-9
    for b in (0.0, 0.03):
        for om in (0.3, 1.0, 1.5, 2.5):
            assert _rinv(om, b) == pytest.approx(_rinv_local(om, b), rel=1e-12, abs=1e-14)


def _eig_errors(convention, kind):
    """Relative error of the discrete first eigenfrequency Omega_1 against the continuum."""
    out = []
    for n in NS:
        column, t_scale = _continuum_column(n, convention)
        out.append(eigenfrequencies(column, kind, 1)[0] * t_scale / OMEGA_1 - 1.0)
    return np.array(out)


def _response_errors(convention, kind, b, Omega=1.0):
    """Error of the discrete 1/|H| at Omega against the continuum |R^{-1}(Omega; b)|."""
    ref = abs(_rinv(Omega, b))
    out = []
    for n in NS:
        column, t_scale = _continuum_column(n, convention, b)
        out.append(1.0 / abs(top_response(column, kind, Omega / t_scale)) - ref)
    return np.array(out)


def test_continuum_eigenfrequency_bead_paper():
    # Observed: order 0.998, relative error -0.4165/N (expected: about 0.42/N), from below.
    err = _eig_errors("paper", "bead")
    assert np.all(err < 0)
    assert 0.95 <= _order(NS, err) <= 1.05
    assert -0.43 <= err[-1] * NS[-1] <= -0.40


def test_continuum_eigenfrequency_bead_surface():
    # Observed: order 1.98 (consecutive slopes 1.95 -> 1.99), error ~ -0.12/N^2 (relative).
    err = _eig_errors("surface", "bead")
    assert 1.9 <= _order(NS, err) <= 2.1
    assert np.all(np.abs(err) < 0.2 / NS**2)


@pytest.mark.parametrize("b", [0.0, 0.03])
def test_continuum_response_bead(b):
    # Observed at Omega = 1, b = 0 and 0.03 alike: paper order 0.994 (error -0.284/N);
    # surface order 1.64 (slopes rise towards ~1.66, i.e. ~N^-5/3, not N^-2).
    paper = _response_errors("paper", "bead", b)
    surface = _response_errors("surface", "bead", b)
    assert 0.95 <= _order(NS, paper) <= 1.05
    assert -0.30 <= paper[-1] * NS[-1] <= -0.27
    assert 1.55 <= _order(NS, surface) <= 1.75
    assert np.all(np.abs(surface) < 0.1 * np.abs(paper))


def test_continuum_complex_response_damped():
    # The phase converges too: complex 1/H against complex R^{-1}(Omega; b), paper convention.
    b, Omega = 0.03, 1.5
    ref = _rinv(Omega, b)
    err = []
    for n in NS:
        column, t_scale = _continuum_column(n, "paper", b)
        err.append(abs(1.0 / top_response(column, "bead", Omega / t_scale) - ref))
    # Observed: order 0.998, |error| = 0.52/N.
    assert 0.95 <= _order(NS, np.array(err)) <= 1.05
    assert 0.4 <= err[-1] * NS[-1] <= 0.6


def test_continuum_wall_drive_first_order_both_conventions():
    # The stiffer wall contact (sqrt(2) prefactor) spoils the surface convention's
    # second order: both conventions converge at first order, from opposite sides.
    # Observed eigenfrequency: paper order 1.001 (-0.245/N), surface 0.989 (+0.172/N);
    # response at Omega = 1: paper 0.990 (-0.167/N), surface 1.008 (+0.119/N).
    e_paper, e_surf = _eig_errors("paper", "wall"), _eig_errors("surface", "wall")
    r_paper = _response_errors("paper", "wall", 0.0)
    r_surf = _response_errors("surface", "wall", 0.0)
    for err in (e_paper, e_surf, r_paper, r_surf):
        assert 0.95 <= _order(NS, err) <= 1.05
    assert np.all(e_paper < 0)
    assert np.all(e_surf > 0)
    assert np.all(r_paper < 0)
    assert np.all(r_surf > 0)
    assert -0.26 <= e_paper[-1] * NS[-1] <= -0.23
    assert 0.16 <= e_surf[-1] * NS[-1] <= 0.19


def test_exact_node_of_top_subcolumn_gives_finite_response():
    # If K_1 = m w^2 exactly (N = 2), bead 1 is a node: U_1 = 0, H = -K_0/K_1. The plain
    # continued fraction would divide by zero there.
    for seed in range(1000):  # find a column and float w with m w^2 == K_1 exactly
        column = _random_column(np.random.default_rng(seed), 2, damped=False)
        s, _ = column.rest_stiffness("bead")
        m = column.mass
        w0 = math.sqrt(s[1] / m)
        hits = [w for w in w0 * (1 + 2.2e-16 * np.arange(-4, 5)) if m * w * w == s[1]]
        if hits:
            break
    assert hits
    assert top_response(column, "bead", hits[0]) == pytest.approx(-s[0] / s[1], rel=1e-12)

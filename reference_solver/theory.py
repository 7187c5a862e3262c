"""Continuum (Bessel) linear response of the shaken bead column, undamped and damped."""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq
from scipy.special import gamma as gamma_fn
from scipy.special import jv

from beadcol.reference_solver.params import gamma_squared

_NU = -0.4  # Bessel order -2/5
_G35 = gamma_fn(0.6)
_Z_PER_OMEGA = 0.4 * math.sqrt(6.0)  # undamped Bessel argument z = (2/5) sqrt(6) Omega
_SERIES_RADIUS = 1.0  # |q| below which the power series is used
_SERIES_TERMS = 30


def _q(Omega, b):
    """Q = z^2/4 = (6/25) Omega^2 / (1 + i (2/3) b Omega) (dimensionless, complex)."""
    Omega = np.asarray(Omega, dtype=complex)
    return 0.24 * Omega**2 / (1.0 + 1j * (2.0 / 3.0) * b * Omega)


def _entire(q):
    """Gamma(3/5) (z/2)^(2/5) J_(-2/5)(z) as a function of q = z^2/4 (entire in q)."""
    q = np.asarray(q, dtype=complex)
    out = np.empty_like(q)
    small = np.abs(q) < _SERIES_RADIUS
    # Power series: sum_m (-q)^m Gamma(3/5) / (m! Gamma(m + 3/5)).
    qs = q[small]
    term = np.ones_like(qs)
    total = np.ones_like(qs)
    for m in range(1, _SERIES_TERMS):
        term = term * (-qs) / (m * (m - 0.4))
        total = total + term
    out[small] = total
    # Bessel function: principal sqrt gives Re(z/2) >= 0, and scipy's principal branch of
    # J_nu(z) = (z/2)^nu * entire(z^2), so (z/2)^(2/5) (principal) cancels it exactly.
    half_z = np.sqrt(q[~small])
    out[~small] = _G35 * half_z**0.4 * jv(_NU, 2.0 * half_z)
    return out


def reciprocal_response(Omega, b=0.0):
    """Reciprocal linear response R^{-1} = Z_0 / Z_N of the continuum column.

    R^{-1}(Omega; b) = Gamma(3/5) (z/2)^(2/5) J_(-2/5)(z), z = (6/5) k,
    k^2 = (2/3) Omega^2 / (1 + i (2/3) b Omega); time dependence exp(+i Omega tau).

    Parameters
    ----------
    Omega : float or array_like
        Dimensionless drive frequency omega T.
    b : float or array_like, optional
        Dimensionless damping beta / (kappa T); 0 is the paper's undamped case.

    Returns
    -------
    complex or ndarray of complex
        R^{-1}; the top bead's complex amplitude is Z_N = Z_0 / R^{-1}.
        Real (to round-off) for b = 0.
    """
    out = _entire(_q(Omega, b))
    return out[()] if out.ndim == 0 else out


def response_phase(Omega, b=0.0):
    """Phase (rad) of the top bead relative to the drive, -arg R^{-1}(Omega; b).

    Parameters
    ----------
    Omega : float or array_like
        Dimensionless drive frequency.
    b : float or array_like, optional
        Dimensionless damping.

    Returns
    -------
    float or ndarray
        Phase in (-pi, pi]; negative means the top lags the drive.
    """
    return -np.angle(reciprocal_response(Omega, b))


def _undamped_of_z(z):
    """Real undamped R^{-1} as a function of the Bessel argument z > 0."""
    return _G35 * (0.5 * z) ** 0.4 * jv(_NU, z)


def _bessel_zeros(order, n, lower=0.0):
    """First n positive zeros of J_order above `lower`, by grid scan and brentq."""
    zeros = []
    step = 0.05
    a = max(lower, 0.0) + 1e-9
    fa = jv(order, a)
    while len(zeros) < n:
        c = a + step
        fc = jv(order, c)
        if fa == 0.0:
            zeros.append(a)
        elif fa * fc < 0.0:
            zeros.append(brentq(lambda s: jv(order, s), a, c, xtol=1e-15, rtol=1e-15))
        a, fa = c, fc
    return np.array(zeros[:n])


def resonances(n):
    """First n resonances Omega_k (zeros of the undamped R^{-1}), Omega_1 = 1.7870817497.

    Parameters
    ----------
    n : int
        Number of resonances.

    Returns
    -------
    ndarray
        Omega_k, k = 1..n (dimensionless), to about 1e-15 relative.
    """
    return _bessel_zeros(_NU, n) / _Z_PER_OMEGA


def extrema(n):
    """First n local extrema of the undamped R^{-1}, extremum k between resonances k and k+1.

    d/dz [z^(2/5) J_(-2/5)(z)] = -z^(2/5) J_(3/5)(z), so the extrema are the zeros of
    J_(3/5), which interlace those of J_(-2/5) (none below the first resonance).

    Parameters
    ----------
    n : int
        Number of extrema.

    Returns
    -------
    Omega : ndarray
        Positions (dimensionless), k = 1..n.
    value : ndarray
        R^{-1} there: a negative minimum for k = 1 (-0.7977), then alternately positive
        maxima and negative minima of decreasing modulus.
    """
    z_res = _bessel_zeros(_NU, n + 1)
    z_ext = np.array(
        [
            brentq(lambda s: jv(_NU + 1.0, s), z_res[k], z_res[k + 1], xtol=1e-15, rtol=1e-15)
            for k in range(n)
        ]
    )
    return z_ext / _Z_PER_OMEGA, _undamped_of_z(z_ext)


def small_omega_series(Omega):
    """Small-frequency expansion 1 - (2/5) Omega^2 + (3/100) Omega^4 of the undamped R^{-1}.

    Parameters
    ----------
    Omega : float or array_like
        Dimensionless frequency.

    Returns
    -------
    float or ndarray
        The series; its error is O(Omega^6).
    """
    Omega = np.asarray(Omega, dtype=float)
    out = 1.0 - 0.4 * Omega**2 + 0.03 * Omega**4
    return out[()] if out.ndim == 0 else out


def critical_amplitude(omega, length, kappa, gravity=9.81):
    """Corrected critical drive amplitude A0_c = g/omega^2 - (2/5) gamma^2 (m).

    The paper's small-frequency result with its missing factor g restored.

    Parameters
    ----------
    omega : float or array_like
        Drive angular frequency (rad/s).
    length : float
        Column length L (m).
    kappa : float
        Continuum elastic constant (m^2/s^2).
    gravity : float, optional
        g (m/s^2).

    Returns
    -------
    float or ndarray
        A0_c (m).
    """
    omega = np.asarray(omega, dtype=float)
    out = gravity / omega**2 - 0.4 * gamma_squared(length, kappa, gravity)
    return out[()] if out.ndim == 0 else out


def critical_Gamma(Omega, b=0.0):
    """Return the paper's critical drive Gamma_c = A0_c omega^2 / g = |R^{-1}(Omega; b)|.

    Parameters
    ----------
    Omega : float or array_like
        Dimensionless drive frequency.
    b : float or array_like, optional
        Dimensionless damping.

    Returns
    -------
    float or ndarray
        Gamma_c (dimensionless).
    """
    return np.abs(reciprocal_response(Omega, b))


def hooke_reciprocal_response(Omega, b=0.0):
    """Return R^{-1} of the continuum Hooke column: cos(Omega / sqrt(1 + i b Omega)).

    Hooke contacts make the column uniform (its stiffness does not depend on the load), so
    the continuum is the wave equation with speed c = 2R sqrt(k/m) between a driven bottom
    and a free top. Omega = omega L / c; b = c_d / (k T), T = L / c, for a constant dashpot
    c_d beside each spring (complex stiffness k + i omega c_d).
    """
    Omega = np.asarray(Omega, dtype=float)
    out = np.cos(Omega / np.sqrt(1.0 + 1j * b * Omega))
    return out[()] if out.ndim == 0 else out


def numerical_reciprocal_response(column, omega: float) -> complex:
    """Return R^{-1} = U(bottom) / U(top) of the continuum column of any law, solved numerically.

    The linearised column as a continuum along the depth s from the free top: line density
    rho = m / (2R), load P(s) = rho g s, axial stiffness EA = 2R s(P) and viscosity
    DA = 2R d(P) from the contact law's stiffness s = p k xi^(p-1) and damping d = c xi^q at
    the overlap xi = (P/k)^(1/p); -omega^2 rho U = (EA + i omega DA) U')'. Integrated from the
    top (U = 1, force Q = 0; the series U = 1 - omega^2 rho / (EA/s)... started just below
    it) to s = L as the first-order system U' = Q / (EA + i omega DA), Q' = -omega^2 rho U.
    """
    from scipy.integrate import solve_ivp

    law = column.contact_law
    p, q = law.exponent, law.damping_exponent
    k, c = law.k_pair, law.c_pair
    two_r = 2.0 * column.radius
    rho = column.mass / two_r
    g = column.gravity
    length = column.length

    def modulus(s):
        xi = (rho * g * s / k) ** (1.0 / p)
        stiffness = p * k * xi ** (p - 1.0)
        damping = 0.0 if q is None else c * xi**q
        return two_r * (stiffness + 1j * omega * damping)

    def rhs(s, y):
        u = y[0] + 1j * y[1]
        force = y[2] + 1j * y[3]
        du = force / modulus(s)
        dq = -(omega**2) * rho * u
        return [du.real, du.imag, dq.real, dq.imag]

    s0 = 1e-9 * length  # near the top U = 1 - omega^2 rho int_0^s s' / EA(s') ds'
    u0 = 1.0 - omega**2 * rho * s0 * s0 / (2.0 * modulus(s0)) * (1.0 + (p - 1.0) / p)
    y0 = [u0.real, u0.imag, -(omega**2) * rho * s0, 0.0]
    sol = solve_ivp(rhs, (s0, length), y0, method="DOP853", rtol=1e-11, atol=1e-14)
    if not sol.success:
        raise RuntimeError(f"the continuum equation did not integrate: {sol.message}")
    return complex(sol.y[0, -1], sol.y[1, -1])


def closed_form(column) -> bool:
    """Whether the continuum theory of the column's law has a closed form.

    Viscoelastic or undamped Hertz (Bessel), Hooke with a constant dashpot or none (cosine).
    """
    law = column.contact_law
    if law.elastic == "hertz":
        return law.damping in ("none", "viscoelastic")
    return law.damping_exponent in (None, 0.0)


def continuum_reciprocal_response(column, Omega):
    """Return the complex continuum R^{-1} of a column's law at Omega.

    Closed forms where they exist: the Bessel solution for viscoelastic or undamped Hertz, the
    trigonometric one for Hooke with a constant dashpot or none; else the numerical solution
    of the continuum equation (``numerical_reciprocal_response``).
    """
    law = column.contact_law
    if closed_form(column) and law.elastic == "hertz":
        return reciprocal_response(Omega, column.b)
    if closed_form(column):
        return hooke_reciprocal_response(Omega, law.c_pair / (law.k_pair * column.time_scale))
    omegas = np.atleast_1d(np.asarray(Omega, dtype=float)) / column.time_scale
    out = np.array([numerical_reciprocal_response(column, w) for w in omegas])
    return out[0] if np.ndim(Omega) == 0 else out

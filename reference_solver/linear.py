"""Exact discrete linear response of a finite bead column about its rest state (SI units)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from scipy.linalg import eigvalsh_tridiagonal, solve_banded

from .params import Column

# Rescale the running product when its magnitude leaves [_TINY, _HUGE].
_HUGE = 1e200
_TINY = 1e-200
# Relative size given to an exactly vanishing continued-fraction denominator.
_DEN_EPS = 1e-30


@njit(cache=True)
def _top_response_kernel(s, d, m, omega, mant, log_scale):  # pragma: no cover - compiled
    """Backward continued fraction r_j = U_j / U_{j-1}; H = prod r_j = mant * exp(log_scale).

    Beads in the outer loop, frequencies in the inner one: the frequencies are independent,
    so their divisions pipeline (about 3x faster than one frequency at a time).
    """
    n = s.size
    nf = omega.size
    mw2 = np.empty(nf)
    for i in range(nf):
        mw2[i] = m * omega[i] * omega[i]
    r = np.zeros(nf, dtype=np.complex128)  # r_{j+1}
    k_above = np.zeros(nf, dtype=np.complex128)  # K_j, K_N = 0
    p = np.ones(nf, dtype=np.complex128)
    lg = np.zeros(nf)
    for j in range(n, 0, -1):
        for i in range(nf):
            km = complex(s[j - 1], omega[i] * d[j - 1])  # K_{j-1}
            den = km - mw2[i] + k_above[i] * (1.0 - r[i])
            if den == 0.0:
                # Exact node of the top sub-column: perturb so that r_j r_{j-1} stays finite.
                den = complex(_DEN_EPS * (abs(km) + mw2[i]), 0.0)
            rj = km / den
            pj = p[i] * rj
            a = abs(pj.real) + abs(pj.imag)
            if (a > _HUGE or a < _TINY) and a > 0.0 and a < math.inf:
                pj /= a
                lg[i] += math.log(a)
            p[i] = pj
            r[i] = rj
            k_above[i] = km
    mant[:] = p
    log_scale[:] = lg


def _complex_stiffness(column: Column, drive_kind: str, omega: float) -> np.ndarray:
    """Complex contact stiffness K_k = s_k + i omega d_k (N/m), k = 0..N-1."""
    s, d = column.rest_stiffness(drive_kind)
    return s + 1j * omega * d


def top_response(column: Column, drive_kind: str, omega, log: bool = False):
    """Linear transfer function of the top bead, H(omega) = U_N / U_0.

    Parameters
    ----------
    column : Column
        The bead column (N free beads).
    drive_kind : {"bead", "wall"}
        Driver type; sets the prefactor of contact 0.
    omega : float or array_like
        Angular drive frequencies (rad/s), any shape.
    log : bool, optional
        Return log H = ln|H| + i arg(H) instead of H (robust to over/underflow of |H|).

    Returns
    -------
    complex or ndarray of complex
        H (dimensionless) for time dependence exp(+i omega t), same shape as ``omega``.
        The reciprocal response is ``1/abs(H)``, the top bead's phase ``angle(H)``.

    Notes
    -----
    O(N) per frequency via the backward continued fraction
    ``r_j = K_{j-1} / (K_{j-1} - m omega^2 + K_j (1 - r_{j+1}))`` with ``K_N = 0``,
    the product accumulated with rescaling; an exactly vanishing denominator (a node of a
    sub-column) is perturbed by 1e-30 relative, which leaves H exact to rounding. Undamped,
    H is huge near an eigenfrequency and inf/nan only if the floating-point pole is hit.
    """
    s, d = column.rest_stiffness(drive_kind)
    w = np.asarray(omega, dtype=float)
    flat = np.ascontiguousarray(w.ravel())
    mant = np.empty(flat.size, dtype=complex)
    lg = np.empty(flat.size, dtype=float)
    _top_response_kernel(
        np.ascontiguousarray(s, dtype=float),
        np.ascontiguousarray(d, dtype=float),
        float(column.mass),
        flat,
        mant,
        lg,
    )
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        if log:
            out = np.log(mant) + lg
        else:
            out = np.where(lg == 0.0, mant, np.exp(np.log(mant) + lg))
    out = out.reshape(w.shape)
    return complex(out) if out.ndim == 0 else out


def bead_amplitudes(column: Column, drive_kind: str, omega: float) -> np.ndarray:
    """Complex amplitudes U_0..U_N (U_0 = 1) of all beads at one angular frequency (rad/s).

    Solves the tridiagonal system ``(K_{j-1} + K_j - m omega^2) U_j - K_{j-1} U_{j-1}
    - K_j U_{j+1} = 0`` (j = 1..N, ``K_N = 0``) with ``scipy.linalg.solve_banded``.

    Returns
    -------
    ndarray of complex, shape (N + 1,)
        Displacement amplitudes relative to the driver's, for time dependence exp(+i omega t).
    """
    n = column.n_beads
    k = _complex_stiffness(column, drive_kind, float(omega))
    k_above = np.append(k[1:], 0.0)  # K_j for j = 1..N
    ab = np.zeros((3, n), dtype=complex)
    ab[0, 1:] = -k[1:]
    ab[1] = k + k_above - column.mass * float(omega) ** 2
    ab[2, :-1] = -k[1:]
    rhs = np.zeros(n, dtype=complex)
    rhs[0] = k[0]
    u = solve_banded((1, 1), ab, rhs)
    return np.concatenate(([1.0 + 0.0j], u))


def _dynamical_matrix(column: Column, drive_kind: str) -> tuple[np.ndarray, np.ndarray]:
    """Diagonal and off-diagonal (1/s^2) of M^{-1} K with the driver held fixed."""
    s, _ = column.rest_stiffness(drive_kind)
    m = column.mass
    diag = (s + np.append(s[1:], 0.0)) / m
    off = -s[1:] / m
    return diag, off


def eigenfrequencies(column: Column, drive_kind: str, n: int | None = None) -> np.ndarray:
    """Undamped angular eigenfrequencies (rad/s) of the column with the driver fixed.

    Parameters
    ----------
    column : Column
        The bead column.
    drive_kind : {"bead", "wall"}
        Driver type; sets the prefactor of contact 0.
    n : int, optional
        Return only the lowest ``n`` (all N if None).

    Returns
    -------
    ndarray, ascending.
    """
    diag, off = _dynamical_matrix(column, drive_kind)
    if n is None:
        lam = eigvalsh_tridiagonal(diag, off)
    else:
        n = min(int(n), column.n_beads)
        if n <= 0:
            return np.empty(0)
        lam = eigvalsh_tridiagonal(diag, off, select="i", select_range=(0, n - 1))
    return np.sqrt(np.clip(lam, 0.0, None))


def highest_eigenfrequency(column: Column, drive_kind: str) -> float:
    """Largest undamped angular eigenfrequency (rad/s), for the time-step bound."""
    diag, off = _dynamical_matrix(column, drive_kind)
    top = column.n_beads - 1
    lam = eigvalsh_tridiagonal(diag, off, select="i", select_range=(top, top))
    return math.sqrt(max(float(lam[0]), 0.0))


def regime(column: Column, drive_kind: str, omega: float, amplitude: float) -> dict[str, float]:
    """How far a drive takes the column from its linearisation, from the linear solution.

    ``linear_strain``: the largest |dynamic overlap amplitude| / rest overlap over the
    contacts; ``linear_force_ratio``: the largest |dynamic contact force| / static load
    (above 1 a clipped contact would pull); ``linear_reciprocal_response``: |U_0 / U_N|.
    """
    u = bead_amplitudes(column, drive_kind, omega)
    du = np.abs(u[:-1] - u[1:]) * amplitude
    xi = column.rest_overlaps(drive_kind)
    s, d = column.rest_stiffness(drive_kind)
    load = (column.n_beads - np.arange(column.n_beads)) * column.mass * column.gravity
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        strain = float(np.max(du / xi))
        force_ratio = float(np.max(np.abs(s + 1j * omega * d) * du / load))
        value = float(1.0 / abs(u[-1]))
    return {"linear_strain": strain, "linear_force_ratio": force_ratio,
            "linear_reciprocal_response": value}  # fmt: skip

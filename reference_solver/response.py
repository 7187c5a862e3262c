"""The top bead's response at the drive frequency, accumulated sample by sample.

One implementation for every engine: the native kernel calls :func:`accumulate` at each step,
other engines feed recorded samples through :func:`response_from_samples`.

The complex amplitude over a window of ``n_win`` steps is
``Z = (2 / sum w) sum w (z - zbar) exp(-i theta)``, ``theta = omega t + phase`` the drive's phase,
so ``H = Z / A0`` is the top bead's complex response (R = |H|, phase arg H). The window is
either Hann (``sin^2``, default: suppresses the leakage of undamped transients) or rectangular
(trapezoid weights). The two half windows give two more estimates; their difference is the
reported spread.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .config import NJIT

WINDOWS = ("hann", "rectangular")
# accumulator columns: sum w, sum w z, sum w z cos, sum w z sin, sum w cos, sum w sin
N_SUMS = 6


def new_accumulator() -> np.ndarray:
    """Zeroed accumulator: rows full window, first half, second half."""
    return np.zeros((3, N_SUMS))


@njit(**NJIT)
def window_start(win, i, n_win):
    """Set the Hann rotation state ``win = (cos, sin)(pi i / n_win)`` at window sample i."""
    x = math.pi * i / n_win
    win[0] = math.cos(x)
    win[1] = math.sin(x)
    win[2] = math.cos(math.pi / n_win)
    win[3] = math.sin(math.pi / n_win)


@njit(**NJIT)
def _add(acc, row, w, z, c, s):
    wz = w * z
    acc[row, 0] += w
    acc[row, 1] += wz
    acc[row, 2] += wz * c
    acc[row, 3] += wz * s
    acc[row, 4] += w * c
    acc[row, 5] += w * s


@njit(**NJIT)
def accumulate(acc, win, i, n_win, hann, z, c, s):
    """Add window sample i (0..n_win) of displacement z (m) at drive phase (cos, sin) = (c, s)."""
    if hann:
        cx = win[0]
        sx = win[1]
        w = sx * sx
        s2 = 2.0 * sx * cx
        wh = s2 * s2
        win[0] = cx * win[2] - sx * win[3]
        win[1] = sx * win[2] + cx * win[3]
    else:
        end = i == 0 or i == n_win
        w = 0.5 if end else 1.0
        wh = 0.5 if (end or 2 * i == n_win) else 1.0
    if 2 * i <= n_win:
        _add(acc, 1, wh, z, c, s)
    if 2 * i >= n_win:
        _add(acc, 2, wh, z, c, s)
    _add(acc, 0, w, z, c, s)


def complex_response(acc: np.ndarray, amplitude: float) -> np.ndarray:
    """Complex response H = Z_N / A0 of each accumulator row (full, first half, second half)."""
    w = acc[:, 0]
    mean = acc[:, 1] / w
    re = acc[:, 2] - mean * acc[:, 4]
    im = acc[:, 3] - mean * acc[:, 5]
    return 2.0 * (re - 1j * im) / (amplitude * w)


def summarize(acc: np.ndarray, amplitude: float) -> tuple[float, float, float]:
    """(reciprocal_response A0/A_N, response_phase (rad), response_spread) from an accumulator.

    The spread is the difference of the reciprocal response between the two half windows.
    """
    h = complex_response(acc, amplitude)
    rr = 1.0 / np.abs(h)
    return float(rr[0]), float(np.angle(h[0])), float(abs(rr[1] - rr[2]))


@njit(**NJIT)
def _accumulate_samples(acc, win, z, n0, dt, omega, phase, hann):
    n_win = z.size - 1
    window_start(win, 0, n_win)
    for i in range(z.size):
        theta = omega * ((n0 + i) * dt) + phase
        accumulate(acc, win, i, n_win, hann, z[i], math.cos(theta), math.sin(theta))


def response_from_samples(
    z: np.ndarray,
    first_step: int,
    dt: float,
    omega: float,
    phase: float,
    amplitude: float,
    window: str = "hann",
) -> tuple[float, float, float]:
    """Response of samples z (m) taken at steps first_step, first_step + 1, ... of length dt (s).

    Returns (reciprocal_response, response_phase, response_spread) as :func:`summarize`.
    """
    acc = new_accumulator()
    z = np.ascontiguousarray(z, dtype=np.float64)
    _accumulate_samples(acc, np.zeros(4), z, first_step, dt, omega, phase, window == "hann")
    return summarize(acc, amplitude)

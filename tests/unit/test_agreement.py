"""Native solver against the discrete linear response (paper scene) and the N = 1 onset."""

import math

import numpy as np
import pytest
from conftest import paper_column, paper_drive

from beadcol.harness.campaigns.onset import bisect_onset
from beadcol.reference_solver.linear import top_response
from beadcol.reference_solver.params import Column, Drive
from beadcol.reference_solver.solver import Run, simulate


def _native_vs_linear(b, Omega, run):
    col, drive = paper_column(100, b), paper_drive(Omega)
    res = simulate(col, drive, run)
    assert res.status == "ok", res.message
    lin = 1.0 / abs(top_response(col, "bead", np.array([drive.omega]))[0])
    return res, lin


@pytest.mark.parametrize("Omega", [0.5, 1.0, 1.5])
def test_damped_paper_scene_matches_linear_to_1e_4(Omega):
    res, lin = _native_vs_linear(0.03, Omega, Run(transient_periods=40, periods=40))
    assert abs(res.reciprocal_response / lin - 1) < 1e-4
    assert res.response_spread < 1e-4 * lin


@pytest.mark.parametrize("Omega", [0.5, 1.0, 1.5])
def test_undamped_paper_scene_matches_linear_and_spread_covers_error(Omega):
    """No damping: the start-up transient never dies; the Hann window and its spread."""
    res, lin = _native_vs_linear(0.0, Omega, Run(transient_periods=10, periods=40))
    error = abs(res.reciprocal_response - lin)
    assert error < 1e-3 * lin
    assert error <= res.response_spread


def test_ramped_drive_removes_the_undamped_transient():
    """With a smooth ramp the undamped error drops by orders of magnitude at Omega = 1.5."""
    plain, lin = _native_vs_linear(0.0, 1.5, Run(transient_periods=10, periods=40))
    col, drive = paper_column(100), paper_drive(1.5, ramp_periods=10)
    ramped = simulate(col, drive, Run(transient_periods=10, periods=40))
    assert abs(ramped.reciprocal_response - lin) < 1e-2 * abs(plain.reciprocal_response - lin)
    assert abs(ramped.reciprocal_response / lin - 1) < 2e-5


def test_single_bead_separates_at_its_linear_prediction():
    """N = 1 at omega = 0.003 omega_n: Gamma_c = |R^-1| = 1 - (omega/omega_n)^2 to 1e-3.

    The Hertz law shifts the onset by about (omega/omega_n)^1.5 (the stiffness vanishes at
    zero load), here 2e-4.
    """
    col = Column(1, 0.005, 2500.0, 1e9, 0.0)
    s, _ = col.rest_stiffness("bead")
    omega = 0.003 * math.sqrt(s[0] / col.mass)
    linear_gamma = 1.0 / abs(top_response(col, "bead", np.array([omega]))[0])
    assert linear_gamma == pytest.approx(1 - 0.003**2, rel=1e-12)

    def separates(Gamma):
        drive = Drive("bead", Gamma * col.gravity / omega**2, omega, ramp_periods=4)
        res = simulate(col, drive, Run(transient_periods=5, periods=3, response=False))
        assert res.status == "ok", res.message
        return res.separated

    lo, hi = bisect_onset(separates, 0.9 * linear_gamma, 1.1 * linear_gamma, tol=1e-4)
    assert abs(0.5 * (lo + hi) - linear_gamma) < 1e-3
    assert not separates(linear_gamma * (1 - 1e-3))
    assert separates(linear_gamma * (1 + 1e-3))

"""The run-time health check: numerical trouble is a failed result with its reason."""

import math

import numpy as np
import pytest

from beadcol.reference_solver import kernels
from beadcol.reference_solver.params import Column, Drive
from beadcol.reference_solver.solver import Run, simulate


def _state(n=9):
    xi_rest = np.full(n, 1e-3)
    return np.zeros(n + 1), np.zeros(n + 1), xi_rest


@pytest.mark.parametrize("bead", [1, 4, 9])
@pytest.mark.parametrize(
    ("field", "value", "status"),
    [("u", math.nan, kernels.NON_FINITE), ("v", math.inf, kernels.NON_FINITE),
     ("u", -math.inf, kernels.NON_FINITE), ("v", 50.0, kernels.RUNAWAY),
     ("u", -0.5, kernels.OVERLAP)],
)  # fmt: skip
def test_health_finds_each_kind_of_trouble_at_any_bead(field, value, status, bead):
    u, v, xi_rest = _state()
    assert kernels.health(u, v, xi_rest, 0.0, 0.1, 10.0) == kernels.OK
    (u if field == "u" else v)[bead] = value  # u = -0.5: contact bead-1 overlaps by 0.5 m
    assert kernels.health(u, v, xi_rest, 0.0, 0.1, 10.0) == status


def test_overlap_beyond_the_radius_fails_the_run_with_its_reason():
    """A soft column (bottom rest overlap 0.8 R) shaken at 0.5 R: the contact law breaks."""
    col = Column(3, 0.01, 2500.0, 1.0, 0.0)
    col = Column(3, 0.01, 2500.0, col.mu * (col.rest_overlaps("bead")[0] / (0.8 * 0.01)) ** 1.5)
    assert col.rest_overlaps("bead")[0] == pytest.approx(0.008)
    s, _ = col.rest_stiffness("bead")
    drive = Drive("bead", 0.005, 2.0 * math.sqrt(s[0] / col.mass))
    res = simulate(col, drive, Run(transient_periods=1, periods=5))
    assert res.status == "failed"
    assert "overlap exceeded the bead radius" in res.message
    assert "t = " in res.message
    assert math.isnan(res.reciprocal_response)

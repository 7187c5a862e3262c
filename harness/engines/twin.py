"""A row's error columns from the native twin's plan (``reference_solver.accuracy``)."""

from __future__ import annotations

import math

from beadcol.harness.engines.tolerance import ROUNDOFF_FLOOR, ROUNDOFF_SAFETY, per_sample
from beadcol.reference_solver.accuracy import SAFETY, Plan


def error_columns(row: dict, plan: Plan) -> None:
    """Fill a measured row's error columns (and an unsteady row's status) from its plan.

    ``error_step`` = ``error_estimate`` = SAFETY |step delta|, at least the round-off of the
    row's heights per sample, eps H / A_N (``tolerance.per_sample``, not in flight);
    ``error_phase`` (rad) the phase's by the same rule;
    ``error_transient`` = SAFETY |R^-1's change to the run twice as long|;
    ``error_window`` the half-window spread over R^-1 (reported: the gate of the
    references reads it). A row whose length did not get steady has status ``unsteady``.
    """
    r, spread = row.get("reciprocal_response"), row.get("response_spread")
    floor = max(ROUNDOFF_FLOOR / ROUNDOFF_SAFETY, per_sample(row))  # what doubles carry
    step = max(SAFETY * abs(plan.delta), floor)
    tol = plan.scene.run.tolerance
    row["tolerance"] = tol if tol else math.nan
    row["error_step"] = row["error_estimate"] = step
    row["error_window"] = abs(spread / r) if r and math.isfinite(r) else math.nan
    row["error_phase"] = max(SAFETY * abs(plan.phase), floor)
    transient = SAFETY * abs(plan.steady)
    row["error_transient"] = transient
    row["error_method"] = f"{plan.method}; {plan.length}"
    run = plan.scene.run
    row["transient_periods"], row["periods"] = run.transient_periods, run.periods
    row["ramp_periods"] = plan.scene.drive.ramp_periods
    if plan.unsteady:
        row["status"] = "unsteady"
        row["message"] = (f"not steady after {run.transient_periods:g} transient periods "
                          f"(the longest tried): error_transient {transient:.2g} > "
                          f"{plan.target:g}")  # fmt: skip
    elif tol and not step <= tol:
        row["message"] = f"run.tolerance = {tol:g} not met: error_estimate {step:.2g}"

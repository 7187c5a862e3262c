"""How accurate a time-domain row is, and the step that makes it as accurate as asked.

Every time-domain row carries ``error_estimate``, the relative error of its R^-1 against the
converged value of its model at its window (dt -> 0), as ``error_step`` plus
``error_window``, and ``error_method``, how they were estimated:

- ``error_step``: Richardson's estimate from the native twin of the row's scheme (the same
  truncation error to round-off, ``native.TWINS``) run at dt and 2 dt,
  SAFETY |R(dt) - R(2 dt)| / ((2^p - 1) R(dt)), p the scheme's known order (``order``);
- ``error_window``: the spread of R^-1 between the two halves of the measured window over
  R^-1, which a transient that has not died out makes large.

With ``run.tolerance`` (relative, on R^-1) the step is chosen instead of given: from
``START_FRACTION`` of the stability bound, shrunk to what the order predicts (times
``MARGIN``) until ``error_step`` is at most the tolerance, and the transient is doubled (at
most ``MAX_DOUBLINGS`` times) while ``error_window`` exceeds it. ``plan`` does both for any
engine.
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

from beadcol.model.solver import Result, UnstableStep, simulate, stability_bound, time_step
from beadcol.scene import Scene

SAFETY = 1.5  # the reported step error over Richardson's asymptotic estimate
START_FRACTION = 0.4  # a tolerance run's first step, of the stability bound (2 dt at 0.8)
MAX_STEPS = 12  # step changes at most
MARGIN = 0.9  # the predicted step's margin below the step that would just meet the tolerance
MAX_DOUBLINGS = 3
COLUMNS = ("tolerance", "error_estimate", "error_step", "error_window", "error_method")


class Plan(NamedTuple):
    """A scene's run settings and the native twin's runs that estimate its error."""

    scene: Scene  # with run.dt (and, under a tolerance, run.transient_periods) set
    twin: Result  # the twin at scene.run.dt: a native row's own result
    error_step: float  # relative
    order: int
    method: str


def order(scene: Scene, motion: str) -> int:
    """Return a scheme's known order on a scene: 2 undamped or predicted, else 1.

    (LAMMPS' order and the other codes' take the damping from half-step velocities.)
    """
    return 2 if motion == "predictor" or not scene.column.contact_law.damped else 1


def _with_run(scene: Scene, **changes) -> Scene:
    return dataclasses.replace(scene, run=dataclasses.replace(scene.run, **changes))


def _step_error(fine: Result, coarse: Result, p: int) -> float:
    """SAFETY |R(dt) - R(2 dt)| / ((2^p - 1) R(dt)); inf when either run failed."""
    if fine.status != "ok" or coarse.status != "ok":
        return math.inf
    r, r2 = fine.reciprocal_response, coarse.reciprocal_response
    return SAFETY * abs(r - r2) / ((2**p - 1) * abs(r))


def _even_step(period: float, dt: float) -> float:
    """Return the largest step <= dt dividing the period into a multiple of 4 steps."""
    return period / (4 * math.ceil(period / (4 * dt)))


def plan(scene: Scene, motion: str, progress: bool = False) -> Plan:
    """Settle a scene's step (and transient) and estimate the step error with its twin.

    Without ``run.tolerance``: the scene's step (given or automatic), twin runs at dt and
    2 dt (at dt / 2 and dt when 2 dt is above the stability bound). With it: see the module.
    """
    col, drv, run = scene.column, scene.drive, scene.run
    p = order(scene, motion)
    what = f"step: Richardson p = {p}, native {motion} at dt, 2 dt"
    if run.tolerance is None:
        dt = time_step(col, drv, run)[0]
        bound = stability_bound(col, drv)
        fixed = _with_run(scene, dt=dt)
        fine = simulate(col, drv, fixed.run, progress, motion)
        if 2 * dt <= bound:
            coarse = simulate(col, drv, dataclasses.replace(fixed.run, dt=2 * dt), False, motion)
            return Plan(fixed, fine, _step_error(fine, coarse, p), p, what)
        half = simulate(col, drv, dataclasses.replace(fixed.run, dt=dt / 2), False, motion)
        error = _step_error(half, fine, p) * 2**p  # the error at dt, from dt / 2 and dt
        return Plan(fixed, fine, error, p, f"step: Richardson p = {p}, native {motion} at dt/2, dt")
    tol = run.tolerance
    dt = _even_step(drv.period, START_FRACTION * stability_bound(col, drv))
    runs: dict[float, Result] = {}

    def at(step: float, transient: float) -> Result:
        key = (step, transient)
        if key not in runs:
            r = dataclasses.replace(run, dt=step, transient_periods=transient, tolerance=None)
            try:
                runs[key] = simulate(col, drv, r, progress, motion)
            except UnstableStep as err:
                runs[key] = Result(status="failed", message=str(err))
        return runs[key]

    transient = run.transient_periods
    for _ in range(MAX_DOUBLINGS + 1):
        for _ in range(MAX_STEPS):
            what = f"step: Richardson p = {p}, native {motion} at dt, 2 dt"
            fine, coarse = at(dt, transient), at(2 * dt, transient)
            error = _step_error(fine, coarse, p)
            if error <= tol:
                break
            if fine.status == "ok" and coarse.status != "ok":  # 2 dt unstable: dt / 2 and dt
                error = _step_error(at(dt / 2, transient), fine, p) * 2**p
                if error <= tol:
                    what = f"step: Richardson p = {p}, native {motion} at dt/2, dt"
                    break
            if fine.status != "ok" or coarse.status != "ok" or not math.isfinite(error):
                dt /= 2
            else:  # the step the order predicts, with a margin
                dt = _even_step(drv.period, dt * MARGIN * (tol / error) ** (1 / p))
        window = fine.response_spread / abs(fine.reciprocal_response)
        if not window > tol or not run.response:
            break
        transient *= 2
    fixed = _with_run(scene, dt=dt, transient_periods=transient, tolerance=tol)
    return Plan(fixed, fine, error, p, what)


def error_columns(row: dict, plan: Plan) -> None:
    """Fill a measured row's error columns from its plan and its own window spread."""
    r, spread = row.get("reciprocal_response"), row.get("response_spread")
    window = abs(spread / r) if r and math.isfinite(r) else math.nan
    row["tolerance"] = plan.scene.run.tolerance if plan.scene.run.tolerance else math.nan
    row["error_step"] = plan.error_step
    row["error_window"] = window
    row["error_estimate"] = plan.error_step + window
    row["error_method"] = f"{plan.method}; window: half-window spread"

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

``plan(..., extrapolate=True)`` (engine ``native-richardson``) reports Richardson's
extrapolation E(h) = R(h) + (R(h) - R(2 h)) / (2^p - 1) instead of R(h), of order q = p + 1
(p + 2 undamped, where velocity Verlet's error is even in dt; q = p + 1 is then the cautious
choice), with its error from the same rule one level up, SAFETY |E(h) - E(2 h)| /
((2^q - 1) E(h)), E(2 h) from 2 h and 4 h.
Its step keeps 4 h within the stability bound: a quarter of it at most under a tolerance.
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
    value: tuple[float, float] | None = None  # extrapolated (R^-1, phase rad), if asked
    seconds: float = 0.0  # wall time of the runs the value takes (s): dt, and 2 dt if extrapolated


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


def _even_step(period: float, dt: float, multiple: int = 4) -> float:
    """Return the largest step <= dt dividing the period into a multiple of ``multiple`` steps."""
    return period / (multiple * math.ceil(period / (multiple * dt)))


def _extrapolated(fine: Result, coarse: Result, p: int) -> tuple[float, float]:
    """Richardson's (R^-1, phase) from steps h and 2 h of an order-p scheme."""
    r, r2 = fine.reciprocal_response, coarse.reciprocal_response
    phase, phase2 = fine.response_phase, coarse.response_phase
    return r + (r - r2) / (2**p - 1), phase + (phase - phase2) / (2**p - 1)


def _extrapolation_error(runs: tuple[Result, Result, Result], p: int, q: int) -> float:
    """SAFETY |E(h) - E(2 h)| / ((2^q - 1) E(h)) from runs at h, 2 h, 4 h; inf if one failed."""
    if any(r.status != "ok" for r in runs):
        return math.inf
    e, e2 = _extrapolated(runs[0], runs[1], p)[0], _extrapolated(runs[1], runs[2], p)[0]
    return SAFETY * abs(e - e2) / ((2**q - 1) * abs(e))


def plan(scene: Scene, motion: str, progress: bool = False, extrapolate: bool = False) -> Plan:
    """Settle a scene's step (and transient) and estimate the step error with its twin.

    Without ``run.tolerance``: the scene's step (given or automatic), twin runs at dt and
    2 dt (at dt / 2 and dt when 2 dt is above the stability bound); extrapolated, at dt, 2 dt
    and 4 dt, the step halved until 4 dt is stable. With it: see the module.
    """
    col, drv, run = scene.column, scene.drive, scene.run
    p = order(scene, motion)
    q = p + 1 if extrapolate else p  # the value's order
    bound = stability_bound(col, drv)
    runs: dict[tuple[float, float], Result] = {}

    def at(step: float, transient: float) -> Result:
        key = (step, transient)
        if key not in runs:
            r = dataclasses.replace(run, dt=step, transient_periods=transient, tolerance=None)
            try:
                runs[key] = simulate(col, drv, r, progress, motion)
            except UnstableStep as err:
                runs[key] = Result(status="failed", message=str(err))
        return runs[key]

    def estimate(dt: float, transient: float) -> tuple[float, str]:
        fine, coarse = at(dt, transient), at(2 * dt, transient)
        if extrapolate:
            error = _extrapolation_error((fine, coarse, at(4 * dt, transient)), p, q)
            return error, (
                f"step: Richardson extrapolation p = {p} of native {motion} at dt, 2 dt "
                f"(order {q}), its error from 4 dt"
            )
        if fine.status == "ok" and coarse.status != "ok":  # 2 dt unstable: dt / 2 and dt
            error = _step_error(at(dt / 2, transient), fine, p) * 2**p
            return error, f"step: Richardson p = {p}, native {motion} at dt/2, dt"
        what = f"step: Richardson p = {p}, native {motion} at dt, 2 dt"
        return _step_error(fine, coarse, p), what

    transient = run.transient_periods
    if run.tolerance is None:
        dt = time_step(col, drv, run)[0]  # UnstableStep for a given dt above the bound
        if extrapolate and run.dt is None:
            dt = _even_step(drv.period, dt, 8)  # 4 dt divides the period evenly too
        while extrapolate and 4 * dt > bound:
            dt /= 2
        error, what = estimate(dt, transient)
    else:
        tol = run.tolerance
        multiple = 8 if extrapolate else 4  # steps per period: 2 dt (4 dt) divides it too
        start = bound / 4 if extrapolate else START_FRACTION * bound
        dt = _even_step(drv.period, start, multiple)
        for _ in range(MAX_DOUBLINGS + 1):
            for i in range(MAX_STEPS):
                error, what = estimate(dt, transient)
                if error <= tol or i == MAX_STEPS - 1:
                    break
                if not math.isfinite(error):
                    dt /= 2
                else:  # the step the order predicts, with a margin
                    dt = _even_step(drv.period, dt * MARGIN * (tol / error) ** (1 / q), multiple)
            fine = at(dt, transient)
            window = fine.response_spread / abs(fine.reciprocal_response)
            if not window > tol or not run.response:
                break
            transient *= 2
    fixed = _with_run(scene, dt=dt, transient_periods=transient)
    fine = at(dt, transient)
    if not extrapolate:
        return Plan(fixed, fine, error, p, what, seconds=fine.wall_time_s)
    coarse = at(2 * dt, transient)
    if coarse.status != "ok":  # the value needs it: the row fails with its reason
        return Plan(fixed, coarse, error, q, what)
    value = _extrapolated(fine, coarse, p)
    return Plan(fixed, fine, error, q, what, value, fine.wall_time_s + coarse.wall_time_s)


def error_columns(row: dict, plan: Plan) -> None:
    """Fill a measured row's error columns from its plan and its own window spread."""
    r, spread = row.get("reciprocal_response"), row.get("response_spread")
    window = abs(spread / r) if r and math.isfinite(r) else math.nan
    row["tolerance"] = plan.scene.run.tolerance if plan.scene.run.tolerance else math.nan
    row["error_step"] = plan.error_step
    row["error_window"] = window
    row["error_estimate"] = plan.error_step + window
    row["error_method"] = f"{plan.method}; window: half-window spread"

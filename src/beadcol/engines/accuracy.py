"""How accurate a time-domain row is, and the step that makes it as accurate as asked.

Every time-domain row carries ``error_estimate``, the relative error of its R^-1 against the
converged value of its model at its window (dt -> 0), as ``error_step`` plus
``error_window``, and ``error_method``, how they were estimated:

- ``error_step``: Richardson's estimate from the native twin of the row's scheme (the same
  truncation error to round-off, ``native.TWINS``) run at dt and 2 dt,
  SAFETY |R(dt) - R(2 dt)| / ((2^p - 1) R(dt)), p the scheme's known order (``order``);
- ``error_window``: the spread of R^-1 between the two halves of the measured window over
  R^-1, which a transient that has not died out makes large; for a run a tolerance
  shortened, SAFETY |d_length| from the twin's run twice as long, d_length =
  (R(s) - R(2 s)) / R(s) at the row's dt less the step error of the one plus the other's.

``error_estimate`` is their sum; for a shortened run, whose two estimates are signed and
add as the errors do, SAFETY max(|d_step + d_length|, GUARD (|d_step| + |d_length|)): at
most the sum, and not below a tenth of it where the two cancel.

With ``run.tolerance`` (relative, on R^-1) the step and the run's length are chosen
instead of given. The step: from ``START_FRACTION`` of the stability bound, shrunk to what
the order predicts (times ``MARGIN``) until ``error_step`` is at most the tolerance. The
length: the scene's ramp, transient and window are tried at ``SCALES`` of theirs, from an
eighth on (the window ``MIN_WINDOW`` periods at least); a shortened run is taken when it
differs from the twin's run twice as long by at most the tolerance (``error_window``); at
the scene's length and beyond, when its half-window spread is within the tolerance, the
transient doubled (at most 3 times) while it is not.
``plan`` does both for any engine.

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
MAX_RUN_STEPS = 1e11  # the steps of one run at most (as scene.MAX_STEPS): refused, not run
REFUSED = "run.tolerance = "  # the message of a refused run starts so
MARGIN = 0.9  # the predicted step's margin below the step that would just meet the tolerance
# a tolerance run's lengths, of the scene's: shortened (ramp, transient, window), then the
# transient doubled
SCALES = (1 / 8, 1 / 4, 1 / 2, 1, 2, 4, 8)
MIN_WINDOW = 4  # periods: the shortest window of a shortened run
SPREAD = "window: half-window spread"
GUARD = 0.1  # of the two signed errors' magnitudes: the least estimate where they cancel
COLUMNS = ("tolerance", "error_estimate", "error_step", "error_window", "error_method",
           "error_phase", "error_transient")  # fmt: skip


class Plan(NamedTuple):
    """A scene's run settings and the native twin's runs that estimate its error."""

    scene: Scene  # with run.dt set (and under a tolerance its length: ``_scaled``)
    twin: Result  # the twin at scene.run.dt: a native row's own result
    delta: float  # the step's signed relative error of R^-1 (``_step_delta``)
    method: str
    value: tuple[float, float] | None = None  # extrapolated (R^-1, phase rad), if asked
    seconds: float = 0.0  # wall time of the runs the value takes (s): dt, and 2 dt if extrapolated
    window: float | None = None  # a shortened run's signed relative error; None: the spread
    length: str = SPREAD  # how the run length's error was estimated
    phase: float = math.nan  # the step's signed error of the phase (rad), as ``delta``
    steady: float = math.nan  # R^-1's relative change when the transient is doubled


def order(scene: Scene, motion: str) -> int:
    """Return a scheme's known order on a scene: 2 undamped or predicted, else 1.

    (LAMMPS' order and the other codes' take the damping from half-step velocities.)
    """
    return 2 if motion == "predictor" or not scene.column.contact_law.damped else 1


def _with_run(scene: Scene, **changes) -> Scene:
    return dataclasses.replace(scene, run=dataclasses.replace(scene.run, **changes))


def _step_delta(fine: Result, coarse: Result, p: int) -> float:
    """(R(2 dt) - R(dt)) / ((2^p - 1) R(dt)): R(dt)'s signed relative error; inf on failure."""
    if fine.status != "ok" or coarse.status != "ok":
        return math.inf
    r, r2 = fine.reciprocal_response, coarse.reciprocal_response
    return (r2 - r) / ((2**p - 1) * r)


def _even_step(period: float, dt: float, multiple: int = 4) -> float:
    """Return the largest step <= dt dividing the period into a multiple of ``multiple`` steps.

    (dt itself when the period holds more steps than a run may take: ``at`` refuses it.)
    """
    per = period / (multiple * dt)
    return period / (multiple * math.ceil(per)) if per < MAX_RUN_STEPS else dt


def _extrapolated(fine: Result, coarse: Result, p: int) -> tuple[float, float]:
    """Richardson's (R^-1, phase) from steps h and 2 h of an order-p scheme."""
    r, r2 = fine.reciprocal_response, coarse.reciprocal_response
    phase, phase2 = fine.response_phase, coarse.response_phase
    return r + (r - r2) / (2**p - 1), phase + (phase - phase2) / (2**p - 1)


def _phase_step(fine: Result, coarse: Result, p: int) -> float:
    """(phi(2 dt) - phi(dt)) / (2^p - 1), wrapped: phi(dt)'s signed error (rad); inf on failure."""
    if fine.status != "ok" or coarse.status != "ok":
        return math.inf
    return math.remainder(coarse.response_phase - fine.response_phase, 2 * math.pi) / (2**p - 1)


def _extrapolation_delta(runs: tuple[Result, Result, Result], p: int, q: int) -> float:
    """(E(2 h) - E(h)) / ((2^q - 1) E(h)) from runs at h, 2 h, 4 h: E(h)'s signed error."""
    if any(r.status != "ok" for r in runs):
        return math.inf
    e, e2 = _extrapolated(runs[0], runs[1], p)[0], _extrapolated(runs[1], runs[2], p)[0]
    return (e2 - e) / ((2**q - 1) * e)


def _refused(result: Result) -> bool:
    """Whether a run was refused before it started (``plan``'s step bound)."""
    return result.status != "ok" and result.message.startswith(REFUSED)


def _steadiness(at, dt: float, factor: int) -> float:
    """(R(2 T) - R(T)) / R(T) of the twin at factor dt (else dt): T the scene's transient.

    The change of R^-1 when the transient is doubled: a transient still in the window that
    the half-window spread misses (a slowly decaying mode beating with the drive).
    """
    for step in (factor * dt, dt):
        base, longer = at(step, 1.0), at(step, 2.0)
        if base.status == "ok" and longer.status == "ok":
            r = base.reciprocal_response
            return (longer.reciprocal_response - r) / r
    return math.nan


def _scaled(scene: Scene, s: float) -> Scene:
    """Return the scene at s times its run's length.

    Below 1 the ramp, transient and window shrink (the window to ``MIN_WINDOW`` periods at
    least); from 1 on the transient alone grows.
    """
    drv, run = scene.drive, scene.run
    if s >= 1:
        return _with_run(scene, transient_periods=run.transient_periods * s)
    window = min(run.periods, max(run.periods * s, MIN_WINDOW))
    drive = dataclasses.replace(drv, ramp_periods=drv.ramp_periods * s)
    run = dataclasses.replace(run, transient_periods=run.transient_periods * s, periods=window)
    return dataclasses.replace(scene, drive=drive, run=run)


def plan(scene: Scene, motion: str, progress: bool = False, extrapolate: bool = False) -> Plan:
    """Settle a scene's step and run length and estimate their errors with its twin.

    Without ``run.tolerance``: the scene's step (given or automatic) and length, twin runs
    at dt and 2 dt (at dt / 2 and dt when 2 dt is above the stability bound); extrapolated,
    at dt, 2 dt and 4 dt, the step halved until 4 dt is stable. With it: see the module.
    """
    col, drv = scene.column, scene.drive
    p = order(scene, motion)
    q = p + 1 if extrapolate else p  # the value's order
    bound = stability_bound(col, drv)
    runs: dict[tuple[float, float], Result] = {}

    def at(step: float, s: float) -> Result:
        if (step, s) not in runs:
            sc = _scaled(scene, s)
            r = dataclasses.replace(sc.run, dt=step, tolerance=None)
            steps = (r.transient_periods + r.periods) * drv.period / step
            if not steps < MAX_RUN_STEPS:  # bounded before it starts
                runs[step, s] = Result(status="failed", message=(
                    f"{REFUSED}{scene.run.tolerance:g}: a step of {step:.3g} s would "
                    f"take about {steps:.3g} steps, above {MAX_RUN_STEPS:.0e} (give a "
                    "larger run.tolerance)"))  # fmt: skip
                return runs[step, s]
            try:
                runs[step, s] = simulate(col, sc.drive, r, progress, motion)
            except UnstableStep as err:
                runs[step, s] = Result(status="failed", message=str(err))
        return runs[step, s]

    def reported(dt: float, s: float) -> float:  # the row's R^-1: R(dt), or extrapolated
        fine, coarse = at(dt, s), at(2 * dt, s)
        if not extrapolate or fine.status != "ok" or coarse.status != "ok":
            return fine.reciprocal_response if fine.status == "ok" else math.inf
        return _extrapolated(fine, coarse, p)[0]

    def estimate(dt: float, s: float) -> tuple[float, str]:  # R(dt)'s signed error, how
        fine, coarse = at(dt, s), at(2 * dt, s)
        if extrapolate:
            delta = _extrapolation_delta((fine, coarse, at(4 * dt, s)), p, q)
            return delta, (
                f"step: Richardson extrapolation p = {p} of native {motion} at dt, 2 dt "
                f"(order {q}), its error from 4 dt"
            )
        if fine.status == "ok" and coarse.status != "ok":  # 2 dt unstable: dt / 2 and dt
            delta = _step_delta(at(dt / 2, s), fine, p) * 2**p
            return delta, f"step: Richardson p = {p}, native {motion} at dt/2, dt"
        what = f"step: Richardson p = {p}, native {motion} at dt, 2 dt"
        return _step_delta(fine, coarse, p), what

    def phase_estimate(dt: float, s: float) -> float:  # the phase's signed error (rad)
        fine, coarse = at(dt, s), at(2 * dt, s)
        if extrapolate:
            if at(4 * dt, s).status != "ok":
                return math.inf
            e = _extrapolated(fine, coarse, p)[1]
            e2 = _extrapolated(coarse, at(4 * dt, s), p)[1]
            return math.remainder(e2 - e, 2 * math.pi) / (2**q - 1)
        if fine.status == "ok" and coarse.status != "ok":
            return _phase_step(at(dt / 2, s), fine, p) * 2**p
        return _phase_step(fine, coarse, p)

    s, window, length = 1.0, None, SPREAD  # window: R(s)'s signed error, None: the spread
    if scene.run.tolerance is None:
        dt = time_step(col, drv, scene.run)[0]  # UnstableStep for a given dt above the bound
        if extrapolate and scene.run.dt is None:
            dt = _even_step(drv.period, dt, 8)  # 4 dt divides the period evenly too
        while extrapolate and 4 * dt > bound:
            dt /= 2
        delta, what = estimate(dt, s)
        steady = _steadiness(at, dt, 4 if extrapolate else 2)
    else:
        tol = scene.run.tolerance
        multiple = 8 if extrapolate else 4  # steps per period: 2 dt (4 dt) divides it too
        start = bound / 4 if extrapolate else START_FRACTION * bound
        dt = _even_step(drv.period, start, multiple)
        for k, s in enumerate(SCALES):
            for i in range(MAX_STEPS):
                delta, what = estimate(dt, s)
                error = SAFETY * abs(delta)
                if error <= tol or i == MAX_STEPS - 1 or _refused(at(dt, s)):
                    break
                if not math.isfinite(error):
                    dt /= 2
                else:  # the step the order predicts, with a margin
                    dt = _even_step(drv.period, dt * MARGIN * (tol / error) ** (1 / q), multiple)
            fine = at(dt, s)
            if _refused(fine):  # the tolerance asks for a run above the limit: the reason
                return Plan(_with_run(_scaled(scene, s), dt=dt), fine, math.inf, what)
            if s < 1:  # against the run twice as long, both at dt -> 0 (their step errors
                # differ: a short run's transient has its own)
                longer = SCALES[k + 1]
                short, full = reported(dt, s), reported(dt, longer)
                window = (short - full) / short - delta + estimate(dt, longer)[0]
                length = (f"run: {s:g} x the scene's ramp, transient and window, against "
                          f"{SCALES[k + 1]:g} x")  # fmt: skip
                if SAFETY * abs(window) <= tol:
                    break
                continue
            window, length = None, SPREAD
            if not fine.response_spread / abs(fine.reciprocal_response) > tol:
                break
        if s > 1:
            length = f"{SPREAD}, the scene's transient x {s:g}"
    fixed = _with_run(_scaled(scene, s), dt=dt)
    fine = at(dt, s)
    parts = dict(window=window, length=length, phase=phase_estimate(dt, s))
    if scene.run.tolerance is None and scene.run.transient_periods > 0:
        parts.update(steady=steady)
    if not extrapolate:
        return Plan(fixed, fine, delta, what, seconds=fine.wall_time_s, **parts)
    coarse = at(2 * dt, s)
    if coarse.status != "ok":  # the value needs it: the row fails with its reason
        return Plan(fixed, coarse, delta, what)
    extrapolated = _extrapolated(fine, coarse, p)
    seconds = fine.wall_time_s + coarse.wall_time_s
    return Plan(fixed, fine, delta, what, extrapolated, seconds, **parts)


def error_columns(row: dict, plan: Plan) -> None:
    """Fill a measured row's error columns from its plan (and its own window spread).

    ``error_step`` = SAFETY |step delta|; ``error_window`` = SAFETY |length delta| for a
    shortened run, else the row's half-window spread over R^-1. ``error_estimate``: their
    sum, or for a shortened run, whose two errors are signed and add,
    SAFETY max(|step + length|, GUARD (|step| + |length|)). ``error_phase`` (rad): the
    phase's step error by the same rule, plus ``error_window`` (a relative error of the
    complex amplitude moves its phase by as many radians). ``error_transient``: SAFETY times
    R^-1's relative change when the scene's transient is doubled (``_steadiness``), how far
    the window is from the steady state (NaN under a tolerance, which checks the length
    itself, and without a transient).
    """
    r, spread = row.get("reciprocal_response"), row.get("response_spread")
    step = SAFETY * abs(plan.delta)
    row["tolerance"] = plan.scene.run.tolerance if plan.scene.run.tolerance else math.nan
    row["error_step"] = step
    if plan.window is None:
        window = abs(spread / r) if r and math.isfinite(r) else math.nan
        estimate = step + window
    else:
        window = SAFETY * abs(plan.window)
        both = abs(plan.delta) + abs(plan.window)
        estimate = SAFETY * max(abs(plan.delta + plan.window), GUARD * both)
    row["error_window"] = window
    row["error_estimate"] = estimate
    row["error_phase"] = SAFETY * abs(plan.phase) + window
    row["error_transient"] = SAFETY * abs(plan.steady)
    row["error_method"] = f"{plan.method}; {plan.length}"
    tol = plan.scene.run.tolerance
    if tol and not estimate <= tol:
        row["message"] = (f"run.tolerance = {tol:g} not met: error_estimate {estimate:.2g} "
                          f"(step {step:.2g}, window {window:.2g})")  # fmt: skip

"""How accurate a time-domain row is, the step that makes it so, and the length that is steady.

Every time-domain row carries, from the native twin of its scheme (the same truncation
error to round-off), filled in by the harness (``harness.engines.twin``):

- ``error_step`` = ``error_estimate``: the relative error of R^-1 against dt -> 0 on the
  row's own run, Richardson's SAFETY |R(dt) - R(2 dt)| / ((2^p - 1) R(dt)), p the scheme's
  known order (``order``), at least the row's round-off; ``error_phase`` the same of the
  phase (rad);
- ``error_transient``: SAFETY |R^-1's relative change to the run twice as long| (the
  transient doubled), how far the window is from the steady state;
- ``error_window``: the half-window spread over R^-1, reported (the references' gate
  reads it). It is not the steadiness test: a slowly decaying mode beating with the drive
  leaves the halves alike and still moves R^-1.
- ``error_method``: how they were estimated, and how the length was chosen.

Steady before measured. A run's transient is doubled (up to ``MAX_TRANSIENT`` times the
scene's) while SAFETY times R^-1's change with the transient doubled again, at the twin's
coarsest step, is above ``steadiness`` (``run.steady``, else ``run.tolerance``, else
``STEADY``); a run still above it at the longest has status ``unsteady``. ``run.steady =
false``: the scene's transient, its change reported only.

With ``run.tolerance`` (relative, on R^-1) the step is chosen instead of given: from
``START_FRACTION`` of the stability bound, shrunk to what the order predicts (times
``MARGIN``) until ``error_step`` is at most the tolerance. The length starts shortened: the
ramp, transient and window at ``SCALES`` of the scene's from an eighth on (the window
``MIN_WINDOW`` periods at least), each against the run twice as long at dt (less their step
errors), then the transient doubled as above.

``plan(..., extrapolate=True)`` (engine ``native-richardson``) reports Richardson's
extrapolation E(h) = R(h) + (R(h) - R(2 h)) / (2^p - 1) instead of R(h), of order q = p + 1
(p + 2 undamped, where velocity Verlet's error is even in dt; q = p + 1 is then the cautious
choice), with its error from the same rule one level up, SAFETY |E(h) - E(2 h)| /
((2^q - 1) E(h)), E(2 h) from 2 h and 4 h.
Its step keeps 4 h within the stability bound: an eighth of it at most under a tolerance (4 h
at a half: Richardson's estimate needs all three steps in the asymptotic range).
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple, Protocol, TypeVar

from .params import Column, Drive
from .solver import Progress, Result, Run, UnstableStep, simulate, stability_bound, time_step

SAFETY = 1.5  # the reported step error over Richardson's asymptotic estimate
START_FRACTION = 0.4  # a tolerance run's first step, of the stability bound (2 dt at 0.8)
MAX_STEPS = 12  # step changes at most
MAX_RUN_STEPS = 1e11  # the steps of one run at most (as scene.MAX_STEPS): refused, not run
REFUSED = "run.tolerance = "  # the message of a refused run starts so
MARGIN = 0.9  # the predicted step's margin below the step that would just meet the tolerance
# the lengths tried, of the scene's: shortened (ramp, transient, window; under a tolerance
# only), then the transient doubled
SCALES = (1 / 8, 1 / 4, 1 / 2, 1, 2, 4, 8)
MAX_TRANSIENT = SCALES[-1]  # the longest transient, of the scene's
MIN_WINDOW = 4  # periods: the shortest window of a shortened run
STEADY = 1e-4  # R^-1's relative change with the transient doubled, at most (no tolerance)
EPS = 2.0**-52  # the spacing of doubles at 1


class Setup(Protocol):
    """What a run needs: a column, its drive and the run (a harness scene is one)."""

    column: Column
    drive: Drive
    run: Run


Scene = TypeVar("Scene", bound=Setup)  # any dataclass with column, drive and run


class Plan(NamedTuple):
    """A scene's run settings and the native twin's runs that estimate its error."""

    scene: Setup  # with run.dt set and the length measured (``_scaled``)
    twin: Result  # the twin at scene.run.dt: a native row's own result
    delta: float  # the step's signed relative error of R^-1 (``_step_delta``)
    method: str
    value: tuple[float, float] | None = None  # extrapolated (R^-1, phase rad), if asked
    seconds: float = 0.0  # wall time of the runs the value takes (s): dt, and 2 dt if extrapolated
    length: str = "transient: the scene's"  # how the run's length was chosen
    phase: float = math.nan  # the step's signed error of the phase (rad), as ``delta``
    steady: float = math.nan  # R^-1's relative change from the run to the run twice as long
    target: float = math.inf  # the change the length was chosen for (``steadiness``)
    unsteady: bool = False  # the longest length tried did not reach it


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


# the native schemes a reference may choose under a tolerance: (motion, extrapolated), and
# the runs of its plan in steps of dt (dt and 2 dt; Richardson's dt, 2 dt and 4 dt)
CANDIDATES = {("exact", False): 1.5, ("predictor", False): 1.5, ("predictor", True): 1.75}
PROBE = 1 / 8  # the probe runs' length, of the scene's (``_scaled``)


def cheapest(scene: Scene) -> tuple[tuple[str, bool], str, dict]:
    """Return the native scheme predicted to meet run.tolerance in the fewest steps, why, runs.

    Each candidate's step error is probed at an eighth of the stability bound on a run
    ``PROBE`` of the scene's long; the step that meets the tolerance follows from its order
    (at most its plan's first step), its cost from the runs its plan takes. runs: the probe
    runs by (motion, step), each run once, for ``plan(known=...)`` to reuse.
    """
    col, drv, tol = scene.column, scene.drive, scene.run.tolerance
    bound = stability_bound(col, drv)
    probe = _scaled(scene, PROBE)
    h = _even_step(drv.period, bound / 8, 8)  # 4 h within the bound
    cost, done = {}, {}
    for (motion, extrapolate), runs in CANDIDATES.items():
        p = order(scene, motion)
        q = p + 1 if extrapolate else p
        res = []
        for k in (1, 2, 4)[: 3 if extrapolate else 2]:
            if (motion, k * h) not in done:
                done[motion, k * h] = _probe(probe, k * h, motion)
            res.append(done[motion, k * h])
        if extrapolate:
            delta = _extrapolation_delta(tuple(res), p, q)
        else:
            delta = _step_delta(res[0], res[1], p)
        largest = bound / 8 if extrapolate else START_FRACTION * bound
        error = SAFETY * abs(delta)
        step = largest if error == 0 else min(largest, h * (tol / error) ** (1 / q))
        cost[motion, extrapolate] = runs / step if math.isfinite(step) and step > 0 else math.inf
    best = min(cost, key=cost.get)
    why = ", ".join(f"{_label(c)} {v * _length(scene):.2g}" for c, v in cost.items())
    return best, f"the cheapest native scheme for run.tolerance (predicted steps: {why})", done


def _label(candidate: tuple[str, bool]) -> str:
    motion, extrapolate = candidate
    return "richardson" if extrapolate else motion


def _length(scene: Scene) -> float:
    """Return the scene's run time (s)."""
    run = scene.run
    return (run.transient_periods + run.periods) * scene.drive.period


def _probe(scene: Scene, step: float, motion: str, progress: Progress = None) -> Result:
    """Run a scene's twin at a given step (no tolerance); an unstable step is a failed run."""
    run = dataclasses.replace(scene.run, dt=step, tolerance=None)
    try:
        return simulate(scene.column, scene.drive, run, progress, motion)
    except UnstableStep as err:
        return Result(status="failed", message=str(err))


def own_step(scene: Scene) -> Scene:
    """Return an external code's scene: its automatic (or given) step, whatever the tolerance.

    A code runs at the step its own scheme needs, judged against its twin at round-off; its
    length is steady to the tolerance (``steadiness``), as the reference's.
    """
    run = scene.run
    if run.tolerance is None:
        return scene
    return _with_run(scene, tolerance=None, steady=steadiness(scene))


def steadiness(scene: Scene) -> float:
    """Return the relative change of R^-1 (transient doubled) a scene's run must reach.

    ``run.steady`` if given (inf: no test), else ``run.tolerance``, else ``STEADY``; inf
    without a transient (there is none to double).
    """
    run = scene.run
    if run.transient_periods == 0:
        return math.inf
    if run.steady is not None:
        return run.steady
    return run.tolerance if run.tolerance is not None else STEADY


def plan(scene: Scene, motion: str, progress: Progress = None, extrapolate: bool = False,
         known: dict | None = None) -> Plan:  # fmt: skip
    """Settle a scene's step and run length and estimate their errors with its twin.

    Without ``run.tolerance``: the scene's step (given or automatic), twin runs at dt and
    2 dt (at dt / 2 and dt when 2 dt is above the stability bound); extrapolated, at dt,
    2 dt and 4 dt, the step halved until 4 dt is stable. The length: the scene's transient,
    doubled while R^-1 at the coarsest of those steps moves by more than ``steadiness``
    when it is doubled again (up to ``MAX_TRANSIENT`` times the scene's). With a tolerance:
    see the module.
    """
    col, drv = scene.column, scene.drive
    p = order(scene, motion)
    q = p + 1 if extrapolate else p  # the value's order
    bound = stability_bound(col, drv)
    # the twin's runs by (step, length); known: runs of ``cheapest`` by (motion, step)
    runs = {(step, PROBE): r for (m, step), r in (known or {}).items() if m == motion}

    def at(step: float, s: float) -> Result:
        if (step, s) not in runs:
            sc = _scaled(scene, s)
            # bounded before it starts, on the scene's own length at least (a trial length
            # below it would be measured against it, at the same step)
            steps = max(_length(sc), _length(scene)) / step
            if not steps < MAX_RUN_STEPS:
                runs[step, s] = Result(status="failed", message=(
                    f"{REFUSED}{scene.run.tolerance:g}: a step of {step:.3g} s would "
                    f"take about {steps:.3g} steps, above {MAX_RUN_STEPS:.0e} (give a "
                    "larger run.tolerance)"))  # fmt: skip
                return runs[step, s]
            runs[step, s] = _probe(sc, step, motion, progress)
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

    def doubled(dt: float, s: float, longer: float) -> float:  # R^-1's change to 2 s
        if s < 1:  # the whole run scaled, at dt: less the step errors (a short run's
            # transient has its own)
            short, full = reported(dt, s), reported(dt, longer)
            return (full - short) / short + delta - estimate(dt, longer)[0]
        for step in (coarse * dt, dt):  # the transient: at the coarsest step that runs
            base, more = at(step, s), at(step, longer)
            if base.status == "ok" and more.status == "ok":
                r = base.reciprocal_response
                return (more.reciprocal_response - r) / r
        return math.inf

    target = steadiness(scene)
    tol = scene.run.tolerance
    coarse = 4 if extrapolate else 2  # the twin's coarsest step, of dt
    lengths = SCALES if tol is not None else tuple(s for s in SCALES if s >= 1)
    if tol is None:
        dt = time_step(col, drv, scene.run)[0]  # UnstableStep for a given dt above the bound
        if extrapolate and scene.run.dt is None:
            dt = _even_step(drv.period, dt, 8)  # 4 dt divides the period evenly too
        while extrapolate and 4 * dt > bound:
            dt /= 2
    else:
        multiple = 8 if extrapolate else 4  # steps per period: 2 dt (4 dt) divides it too
        start = bound / 8 if extrapolate else START_FRACTION * bound  # 4 h at half the bound
        dt = _even_step(drv.period, start, multiple)
    if not math.isfinite(target):
        lengths = (1.0,)
    floor = EPS * col.length / drv.amplitude  # eps H / A0: the least error doubles carry
    if tol is not None and tol < floor:  # no step meets it: refused before a run
        return Plan(scene, Result(status="failed", message=(
            f"{REFUSED}{tol:g} is below what the heights carry in doubles, eps H / A0 = "
            f"{floor:.2g} (give a larger run.tolerance)")), math.inf, "")  # fmt: skip
    change, steady = math.nan, True
    for s in lengths:  # each measured against the run twice as long
        if tol is not None:  # the step for this length
            before = math.inf
            for i in range(MAX_STEPS):
                delta, what = estimate(dt, s)
                error = SAFETY * abs(delta)
                if error <= tol or i == MAX_STEPS - 1 or _refused(at(dt, s)):
                    break
                if not error < before:  # a smaller step did not help: round-off
                    break
                before = error
                if not math.isfinite(error):
                    dt /= 2
                else:  # the step the order predicts, with a margin
                    dt = _even_step(drv.period, dt * MARGIN * (tol / error) ** (1 / q), multiple)
            if _refused(at(dt, s)):  # the tolerance asks for a run above the limit: the reason
                return Plan(_with_run(_scaled(scene, s), dt=dt), at(dt, s), math.inf, what)
        else:
            delta, what = estimate(dt, s)
        if scene.run.transient_periods == 0:  # nothing to double
            break
        change = doubled(dt, s, 2 * s)
        if not math.isfinite(target) or SAFETY * abs(change) <= target:
            break
    else:
        steady = False
    if s > 1:
        length = f"transient: the scene's x {s:g}"
    elif s < 1:
        length = f"run: {s:g} x the scene's ramp, transient and window"
    else:
        length = "transient: the scene's"
    fixed = _with_run(_scaled(scene, s), dt=dt)
    fine = at(dt, s)
    parts = dict(length=length, phase=phase_estimate(dt, s), steady=change, target=target,
                 unsteady=not steady)  # fmt: skip
    if not extrapolate:
        return Plan(fixed, fine, delta, what, seconds=fine.wall_time_s, **parts)
    coarse_run = at(2 * dt, s)
    if coarse_run.status != "ok":  # the value needs it: the row fails with its reason
        return Plan(fixed, coarse_run, delta, what)
    extrapolated = _extrapolated(fine, coarse_run, p)
    seconds = fine.wall_time_s + coarse_run.wall_time_s
    return Plan(fixed, fine, delta, what, extrapolated, seconds, **parts)

"""The stability suite's accuracy check: the checked engine rerun at halved steps.

Errors are relative on R^-1, or fractions of a drive period for the separation time; the
check passes within ``TOLERANCE``. ``estimate`` compares a run with its rerun at dt/2,
``run_checked`` halves the step until the check passes (or cannot, within bounds).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

from beadcol.harness.engines import run_engine, scene_from_dict
from beadcol.harness.engines.tolerance import TOLERANCES
from beadcol.harness.scene import Scene
from beadcol.harness.studies.stability.scenes import SuiteScene, _variant
from beadcol.reference_solver import linear
from beadcol.reference_solver.solver import (
    STEP_FRACTION,
    STEPS_PER_CONTACT,
    Run,
    contact_time,
    impact_speed,
    schedule,
    stability_bound,
    time_step,
)

TOLERANCE = 1e-3  # relative on R^-1; of a drive period on the separation time
# an external engine against the checked one at the same step: the round-off tolerance
ROUNDOFF = TOLERANCES["round-off"][0]
LINEAR_STRAIN = 1e-2  # largest |dynamic overlap| / rest overlap for the linear reference
MAX_REFINEMENTS = 5  # halvings of the step beyond the first rerun
MAX_CHECKED_BEAD_STEPS = 5e10  # no refinement run longer than this (about 20 s natively)


def _finite(x) -> bool:
    try:
        return math.isfinite(float(x))
    except (TypeError, ValueError):
        return False


def _relative(a: float, b: float) -> float:
    """Return |a - b| / |b| (inf when b is zero or either is not finite)."""
    if not (_finite(a) and _finite(b)) or b == 0:
        return math.inf
    return abs(a - b) / abs(b)


def linear_reference(scene: Scene) -> dict:
    """Return the discrete linear response of the scene and whether the linear regime applies.

    ``linear.regime``: the largest strain and force ratio of the linear solution.
    """
    col, drv = scene.column, scene.drive
    reg = linear.regime(col, drv.kind, drv.omega, drv.amplitude)
    strain, force_ratio = reg["linear_strain"], reg["linear_force_ratio"]
    applies = bool(strain <= LINEAR_STRAIN and (force_ratio < 1.0 or not col.clip_attractive))
    return {
        "reference": "discrete linear response",
        "reference_value": reg["linear_reciprocal_response"],
        "linear_strain": strain,
        "linear_force_ratio": force_ratio,
        "linear_applies": applies,
    }


def step_limits(scene: Scene) -> dict:
    """Return what sets the automatic step: the stability bound and the Hertz contact time."""
    col, drv = scene.column, scene.drive
    bound = stability_bound(col, drv)
    v = impact_speed(drv, col.gravity)
    dt_contact = contact_time(col, drv.kind, v) / STEPS_PER_CONTACT if v > 0 else math.inf
    rest = time_step(col, replace(drv, amplitude=0.0), Run())[0]  # no drive: no impacts
    binding = "stability bound" if STEP_FRACTION * bound <= dt_contact else "contact time"
    return {
        "dt_auto": time_step(col, drv, Run())[0],
        "dt_bound": bound,
        "dt_contact": dt_contact,
        "dt_rest": rest,
        "impact_speed": v,
        "step_set_by": binding,
    }


def estimate(quantity: str, coarse: dict, fine: dict, period: float) -> dict:
    """Error estimate of the coarse run from its rerun at half the step (relative)."""
    r = float(coarse["reciprocal_response"])
    err_step = 2.0 * _relative(float(fine["reciprocal_response"]), r)
    err_window = float(coarse["response_spread"]) / abs(r) if _finite(r) and r else math.inf
    ta, tb = float(coarse["separation_time"]), float(fine["separation_time"])
    if _finite(ta) and _finite(tb):
        err_sep = (abs(ta - tb) + float(coarse["dt"])) / period
    elif _finite(ta) or _finite(tb):
        err_sep = math.inf  # one run separates, the other does not
    else:
        err_sep = math.nan
    if quantity == "steady":
        total = err_step + err_window
    elif quantity == "transient":
        total = err_step
    else:
        total = err_step + (err_sep if not math.isnan(err_sep) else math.inf)
    return {
        "err_step": err_step,
        "err_window": err_window,
        "err_separation": err_sep,
        "estimated_error": total,
    }


def _passes(est: dict, ref: dict | None, r: float) -> bool:
    ok = _finite(est["estimated_error"]) and est["estimated_error"] <= TOLERANCE
    if ref is not None and ref["linear_applies"]:
        ok = ok and _relative(r, ref["reference_value"]) <= TOLERANCE
    return bool(ok)


def _at_step(data: dict, dt: float, source: str) -> Scene:
    return scene_from_dict(_variant(data, {"run.dt": dt}), source)


@dataclass
class CheckedOutcome:
    """The checked engine's runs of a scene: runs[i] at dt_auto / 2^i, estimates[i] of runs[i]."""

    runs: list[dict]
    estimates: list[dict]
    reference: dict | None
    seconds: float
    error: str = ""  # a rerun that failed


def run_checked(
    engine: str, data: dict, scene: Scene, quantity: str, ref: dict | None
) -> CheckedOutcome:
    """Run the engine at the automatic step and at halved steps until the check passes."""
    start = time.perf_counter()
    first, _ = run_engine(engine, scene)
    out = CheckedOutcome([first], [], ref, 0.0)
    if first["status"] != "ok":
        out.seconds = time.perf_counter() - start
        return out
    period = scene.drive.period
    while True:
        dt = float(out.runs[-1]["dt"]) / 2
        finer, _ = run_engine(engine, _at_step(data, dt, scene.source))
        if finer["status"] != "ok":
            out.error = f"the rerun at dt = {dt:.6g} s failed: {finer['message']}"
            break
        out.runs.append(finer)
        est = estimate(quantity, out.runs[-2], finer, period)
        out.estimates.append(est)
        r = float(out.runs[-2]["reciprocal_response"])
        next_cost = 2 * float(finer["steps"]) * (scene.column.n_beads + 1)
        if (
            _passes(est, ref if quantity == "steady" else None, r)
            or len(out.estimates) > MAX_REFINEMENTS
            or not est["err_step"] > TOLERANCE / 2
            or next_cost > MAX_CHECKED_BEAD_STEPS
        ):
            break
    out.seconds = time.perf_counter() - start
    return out


def _checked_passed(sc: SuiteScene, out: CheckedOutcome) -> bool:
    k = len(out.estimates) - 1
    r = float(out.runs[k]["reciprocal_response"])
    ref = out.reference if sc.quantity == "steady" and not out.runs[k]["separated"] else None
    return _passes(out.estimates[k], ref, r)


def _checked_task(engine: str, data: dict, scene: Scene, quantity: str) -> CheckedOutcome:
    ref = linear_reference(scene) if quantity == "steady" else None
    return run_checked(engine, data, scene, quantity, ref)


def _bead_steps(scene: Scene) -> float:
    return schedule(scene.column, scene.drive, scene.run)[4] * (scene.column.n_beads + 1)

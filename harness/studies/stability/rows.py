"""The stability suite's rows: the measured numbers and the verdict of each scene and engine.

``checked_row``: the checked engine's runs and its accuracy check; ``compared_row``: an
external engine judged against the checked one at the same step. ``COLUMN_ORDER``: the
columns of ``stability.csv``.
"""

from __future__ import annotations

import math

import numpy as np

from beadcol.harness.scene import Scene
from beadcol.harness.studies.stability.judge import (
    ROUNDOFF,
    TOLERANCE,
    CheckedOutcome,
    _checked_passed,
    _finite,
    _passes,
    _relative,
)
from beadcol.harness.studies.stability.scenes import Suite, SuiteScene


def _scene_columns(sc: SuiteScene, scene: Scene | None, engine: str) -> dict:
    row = {
        "scene": sc.name,
        "engine": engine,
        "tests": sc.tests,
        "quantity": sc.quantity,
        "tolerance": TOLERANCE,
    }
    if scene is not None:
        col = scene.column
        row.update(
            {
                "scene_id": scene.scene_id,
                "n_beads": col.n_beads,
                "kappa": col.kappa,
                "b": col.b,
                "clip_attractive": col.clip_attractive,
                "amplitude": scene.drive.amplitude,
                "Omega": scene.Omega,
                "Gamma": scene.Gamma,
                "time_scale_s": col.time_scale,
                "A0_over_gamma2": scene.drive.amplitude / col.gamma_squared,
                "period_s": scene.drive.period,
            }
        )
    return row


RUN_KEYS = ("dt", "steps", "reciprocal_response", "response_phase", "response_spread",
            "separated", "separation_time", "wall_time_s")  # fmt: skip


def _run_columns(run: dict, columns: tuple[str, ...]) -> dict:
    out = {k: run.get(k) for k in RUN_KEYS + columns}
    out["engine_status"] = run.get("status")
    return out


def _fmt(x: float) -> str:
    return f"{x:.2g}" if _finite(x) else str(x)


def _error_text(est: dict, quantity: str) -> str:
    parts = [f"time step {_fmt(est['err_step'])}"]
    if quantity == "steady":
        parts.append(f"window spread {_fmt(est['err_window'])}")
    if quantity == "separation":
        parts.append(f"separation time {_fmt(est['err_separation'])} of a period")
    return f"estimated error {_fmt(est['estimated_error'])} ({', '.join(parts)})"


def _reference_columns(row: dict, sc, out, run: dict, r: float) -> dict | None:
    """Add the discrete linear reference of a steady, unseparated run to its row."""
    ref = out.reference if sc.quantity == "steady" and not run["separated"] else None
    if ref is not None:
        row.update(ref)
        row["reference_error"] = _relative(r, ref["reference_value"])
        if not ref["linear_applies"]:
            row["reference"] = "discrete linear response (not applicable)"
    return ref


def checked_row(
    suite: Suite, sc: SuiteScene, scene: Scene, out: CheckedOutcome, limits: dict
) -> dict:
    """Build the checked engine's row of a scene from its runs: status, message, verdict."""
    row = _scene_columns(sc, scene, sc.checked) | limits
    first = out.runs[0]
    row.update(_run_columns(first, suite.columns))
    row["check_time_s"] = out.seconds
    row["refinements"] = 0
    if first["status"] != "ok":
        row.update(
            status="failed",
            message=first["message"],
            verdict=f"failed: {first['message']}",
            passes=False,
        )
        return row
    if not out.estimates:
        row.update(status="failed", message=out.error, verdict=f"failed: {out.error}", passes=False)
        return row
    k = len(out.estimates) - 1
    reported, est = out.runs[k], out.estimates[k]
    row.update(_run_columns(reported, suite.columns))
    row.update(est)
    row["refinements"] = k
    r = float(reported["reciprocal_response"])
    ref = _reference_columns(row, sc, out, reported, r)
    passes = _passes(est, ref, r)
    row["passes"] = passes
    auto = out.estimates[0]
    where = (
        ""
        if k == 0
        else (f" at dt_auto/{2**k} (at the automatic step: {_error_text(auto, sc.quantity)})")
    )
    text = _error_text(est, sc.quantity)
    if ref is not None and ref["linear_applies"]:
        text += f"; linear reference {_fmt(row['reference_error'])}"
    if passes:
        row.update(
            status="ok",
            message=f"{text} <= {TOLERANCE:g}{where}",
            verdict=f"passes its accuracy check{where}: {text}",
        )
        return row
    reason = f"accuracy check not passed: {text} above {TOLERANCE:g}"
    if k > 0:
        reason += f" after {k} halvings of the step"
    if out.error:
        reason += f"; {out.error}"
    if sc.note:
        reason += f" ({sc.note})"
    row.update(status="failed", message=reason, verdict=f"failed: {reason}")
    return row


def drift_per_spacing(scene: Scene, rr: float, dt: float) -> tuple[float, float, float]:
    """(top bead's motion per step (m), spacing of doubles at its height (m), ratio)."""
    col, drv = scene.column, scene.drive
    z_top = float(col.rest_heights(drv.kind)[-1])
    spacing = float(np.spacing(z_top))
    drift = drv.amplitude / rr * drv.omega * dt if _finite(rr) and rr > 0 else math.nan
    return drift, spacing, drift / spacing


def compared_row(
    suite: Suite, sc: SuiteScene, scene: Scene, engine: str, erow: dict,
    out: CheckedOutcome | None, limits: dict,
) -> dict:  # fmt: skip
    """Build an external engine's row: its numbers judged against the checked one's, same step."""
    label, ref_label = suite.label(engine), suite.label(sc.checked)
    row = _scene_columns(sc, scene, engine) | limits
    row.update(_run_columns(erow, suite.columns))
    if erow["status"] != "ok":
        msg = f"{label} failed: {erow['message']}"
        row.update(status="failed", message=msg, verdict=f"failed: {msg}", passes=False)
        return row
    r = float(erow["reciprocal_response"])
    checked = out.runs[0] if out is not None else None
    if checked is None or checked["status"] != "ok" or not out.estimates:
        why = checked["message"] if checked is not None else f"{ref_label} did not run"
        msg = (
            f"no accuracy check: {ref_label} stopped at the same step ({why}); {label}, the "
            f"same model without {ref_label}'s health checks, returned R^-1 = {r:.6g} "
            "from that state"
        )
        if sc.note:
            msg += f" ({sc.note})"
        row.update(
            status="failed",
            message=msg,
            passes=False,
            verdict=f"less accurate than {ref_label}: {msg}",
        )
        return row
    rn = float(checked["reciprocal_response"])
    diff = _relative(r, rn)
    row["native_difference"] = diff
    auto = out.estimates[0]
    period = scene.drive.period
    err_window = float(erow["response_spread"]) / abs(r) if _finite(r) and r else math.inf
    est = {
        "err_step": auto["err_step"],
        "err_window": err_window,
        "err_separation": auto["err_separation"],
    }
    if sc.quantity == "steady":
        total = auto["err_step"] + err_window + diff
    elif sc.quantity == "transient":
        total = auto["err_step"] + diff
    else:
        ta, tb = float(erow["separation_time"]), float(checked["separation_time"])
        if _finite(ta) and _finite(tb):
            sep_diff = abs(ta - tb) / period
        else:
            sep_diff = 0.0 if not (_finite(ta) or _finite(tb)) else math.inf
        total = auto["err_step"] + auto["err_separation"] + diff + sep_diff
    est["estimated_error"] = total
    row.update(est)
    ref = _reference_columns(row, sc, out, erow, r)
    drift, spacing, ratio = drift_per_spacing(scene, rn, float(erow["dt"]))
    row["top_drift_per_step"], row["height_spacing"] = drift, spacing
    row["drift_over_spacing"] = ratio
    passes = _passes(est, ref, r)
    row["passes"] = passes
    text = f"{_error_text(est, sc.quantity)} plus {_fmt(diff)} from {ref_label} at the same step"
    if ref is not None and ref["linear_applies"]:
        text += f"; linear reference {_fmt(row['reference_error'])}"
    why = f"R^-1 = {r:.6g} against {ref_label}'s {rn:.6g} at the same step ({_fmt(diff)})"
    if _finite(ratio) and ratio < 1e3 and suite.positions(engine) == "absolute":
        z_top = float(scene.column.rest_heights(scene.drive.kind)[-1])
        why += (
            f": the top bead moves about {drift:.2g} m per step, {ratio:.2g} times the "
            f"spacing {spacing:.2g} m of doubles at its height {z_top:.3g} m; {label} "
            "integrates absolute positions, so x + v dt is rounded to that spacing"
        )
        if suite.positions(sc.checked) == "displacements":
            why += f" ({ref_label} integrates displacements from the rest state)"
    elif sc.note:
        why += f" ({sc.note})"
    if passes:
        verdict = (
            f"passes its accuracy check: agrees with {ref_label} at the same step to {_fmt(diff)}"
        )
        if diff > ROUNDOFF:
            verdict = f"passes its accuracy check, but less accurate than {ref_label}: {why}"
        row.update(status="ok", message=text, verdict=verdict)
        return row
    if diff > ROUNDOFF:
        verdict = f"less accurate than {ref_label}: {why}"
    elif len(out.estimates) > 1 and _checked_passed(sc, out):
        k = len(out.estimates) - 1
        verdict = (
            f"less accurate than {ref_label}: {label} runs the automatic step, where the "
            f"{_error_text(auto, sc.quantity)} is above {TOLERANCE:g}; {ref_label} "
            f"passes at dt_auto/{2**k}"
        )
    else:
        verdict = f"as {ref_label} at the same step (to round-off), which does not pass either"
        if sc.note:
            verdict += f" ({sc.note})"
    row.update(status="failed", message=f"accuracy check not passed: {text}", verdict=verdict)
    return row


def _simple_row(sc, scene, engine, status, message, verdict) -> dict:
    row = _scene_columns(sc, scene, engine)
    row.update(status=status, message=message, verdict=verdict, passes=False)
    return row


# the table's columns, in this order; the engines' own columns (Suite.columns) follow
# ``engine_status``, anything else comes last


COLUMN_ORDER = [
    "scene", "engine", "status", "verdict", "message", "passes", "quantity", "n_beads",
    "kappa", "b", "clip_attractive", "amplitude", "A0_over_gamma2", "Omega", "Gamma", "dt",
    "dt_auto", "refinements", "dt_bound", "dt_contact", "dt_rest", "step_set_by",
    "impact_speed", "steps", "reciprocal_response", "response_phase", "response_spread",
    "estimated_error", "err_step", "err_window", "err_separation", "tolerance", "reference",
    "reference_value", "reference_error", "linear_applies", "linear_strain",
    "linear_force_ratio", "native_difference", "top_drift_per_step", "height_spacing",
    "drift_over_spacing", "separated", "separation_time", "period_s", "time_scale_s",
    "wall_time_s", "check_time_s", "engine_status",
]  # fmt: skip


LAST_COLUMNS = ["scene_id", "tests"]

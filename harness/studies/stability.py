"""Stability suite: scenes that break naive solvers, and what the project does with each.

``run_suite(out_dir, quick)`` reads the suite (package data: one scene per file in
``data/studies/stability/``, settings in ``data/studies/stability.toml``), runs every scene
on its engine of beadcol's own with an accuracy check of its own (reruns at dt/2) and on its
external engines where their estimated run time fits the mode's budget, and writes
``out_dir/stability.csv``: one row per scene and engine, with a status (ok, failed, refused,
skipped), a verdict and the measured numbers. Errors are relative on R^-1, or fractions of
a drive period for the separation time; times in seconds. README, "Stability", describes
the check.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pandas as pd

from beadcol.harness.engines import get, run_engine, scene_from_dict
from beadcol.harness.engines.tolerance import TOLERANCES, relation
from beadcol.harness.output import write_table
from beadcol.harness.scene import Scene, SceneError, read_toml
from beadcol.harness.studies import files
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
QUANTITIES = ("steady", "transient", "separation")
SCENE_KEYS = ("name", "tests", "base", "engines", "quantity", "derive", "note", "full_only",
              "set", "quick")  # fmt: skip
ENGINE_KEYS = ("label", "positions", "columns", "step_s", "bead_step_s")
POSITIONS = ("absolute", "displacements")
MODES = ("quick", "full")


def _variant(base: dict, settings: dict | None = None) -> dict:
    """Copy a scene dict and apply dotted-key settings (a form replaces its alternatives)."""
    return files.with_settings(base, settings, "stability suite")


def first_eigen_Omega(data: dict) -> float:
    """Dimensionless first eigenfrequency Omega_1 = omega_1 T of the scene's column."""
    scene = scene_from_dict(data, "stability suite")
    col = scene.column
    return float(linear.eigenfrequencies(col, scene.drive.kind, 1)[0] * col.time_scale)


def _at_resonance(data: dict) -> dict:
    """Drive the scene at the first eigenfrequency of its column."""
    return _variant(data, {"drive.Omega": first_eigen_Omega(data)})


def _undamped_step(data: dict) -> dict:
    """Fix run.dt to the automatic step of the same column without damping.

    That is the step a solver that ignores the damping in its step rule would take.
    """
    undamped = scene_from_dict(_variant(data, {"column.b": 0.0}), "stability suite")
    dt = time_step(undamped.column, undamped.drive, undamped.run)[0]
    return _variant(data, {"run.dt": dt})


# a scene file's ``derive``: applied to the scene dict after the mode's settings
DERIVATIONS: dict[str, Callable[[dict], dict]] = {
    "first eigenfrequency": _at_resonance,
    "undamped step": _undamped_step,
}


@dataclass(frozen=True)
class SuiteScene:
    """One scene of the suite, as its data file gives it (format: data/studies/stability.toml).

    ``scene`` is the full-run scene dict (the base scene with the file's ``[set]``);
    ``quick`` the quick mode's settings, None when the scene runs only in the full mode
    (``full_only`` says why); ``engines`` the engines in the file's order, of which
    ``checked`` is beadcol's own and ``compared`` the external ones.
    """

    name: str
    tests: str
    scene: dict
    engines: tuple[str, ...]
    checked: str
    quick: dict | None = field(default_factory=dict)
    quantity: str = "steady"
    derive: str = ""
    note: str = ""
    full_only: str = ""
    source: str = ""

    @property
    def compared(self) -> tuple[str, ...]:
        """The external engines, judged against ``checked`` at the same step."""
        return tuple(e for e in self.engines if e != self.checked)

    def data(self, quick: bool) -> dict | None:
        """Return the scene dict of a mode; None when the scene does not run in it.

        The suite judges a run's steadiness itself (its window's halves, ``estimate``): the
        scene's transient is run as given (``run.steady = false`` unless the scene sets it).
        """
        if quick and self.quick is None:
            return None
        data = _variant(self.scene, self.quick if quick else None)
        if "steady" not in data.get("run", {}):
            data = _variant(data, {"run.steady": False})
        return DERIVATIONS[self.derive](data) if self.derive else data


@dataclass(frozen=True)
class Suite:
    """The scenes, and per engine its label, positions, own columns and run-time estimate."""

    scenes: list[SuiteScene]
    engines: dict[str, dict]
    budget: dict[str, float]

    def label(self, engine: str) -> str:
        """Return the engine's name in messages."""
        return self.engines.get(engine, {}).get("label", engine)

    def positions(self, engine: str) -> str:
        """Return what the engine integrates: "absolute" heights, "displacements", or ''."""
        return self.engines.get(engine, {}).get("positions", "")

    @property
    def columns(self) -> tuple[str, ...]:
        """The engines' own result columns copied into every row."""
        out = [c for e in self.engines.values() for c in e.get("columns", ())]
        return tuple(dict.fromkeys(out))

    def estimate(self, engine: str, scene: Scene) -> tuple[float, int]:
        """Estimated run time (s; NaN without an estimate) and steps at the automatic step."""
        steps = schedule(scene.column, scene.drive, scene.run)[4]
        cost = self.engines.get(engine, {})
        if "step_s" not in cost:
            return math.nan, steps
        return steps * (cost["step_s"] + cost["bead_step_s"] * (scene.column.n_beads + 1)), steps


def _string(table: dict, key: str, source: str, default: str | None = None) -> str:
    value = table.get(key, default)
    if not isinstance(value, str) or (default is None and not value):
        raise SceneError(f"{source}: {key}: must be a non-empty string")
    return value


def _declared(cls) -> dict:
    return {"model": cls.model, "scheme": cls.scheme}


def read_scene(path: Path) -> SuiteScene:
    """One scene file of the suite, checked (SceneError naming the file and the key)."""
    source = files.label(path)
    table = read_toml(path, source)
    for key in table:
        if key not in SCENE_KEYS:
            raise SceneError(f"{source}: {key}: unknown key (allowed: {', '.join(SCENE_KEYS)})")
    name, tests = _string(table, "name", source), _string(table, "tests", source)
    classes = files.engine_classes(table.get("engines"), source)
    checked = files.reference_engine(classes, source)
    for engine, cls in classes.items():
        if relation(_declared(cls), _declared(classes[checked])) != "round-off":
            raise SceneError(
                f"{source}: engines: {engine} is judged against {checked} at the same step, so "
                "it must declare the same model and scheme"
            )
    quantity = _string(table, "quantity", source, "steady")
    if quantity not in QUANTITIES:
        raise SceneError(f"{source}: quantity: must be one of {', '.join(QUANTITIES)}")
    derive = _string(table, "derive", source, "")
    if derive and derive not in DERIVATIONS:
        raise SceneError(f"{source}: derive: must be one of {', '.join(DERIVATIONS)}")
    full_only = _string(table, "full_only", source, "")
    if full_only and "quick" in table:
        raise SceneError(f"{source}: quick: a full_only scene has no quick settings")
    base = files.base_scene(table.get("base"), source)
    scene = files.with_settings(base, files.settings(table.get("set", {}), f"{source}: set"),
                                f"{source}: set")  # fmt: skip
    quick = None if full_only else files.settings(table.get("quick", {}), f"{source}: quick")
    files.with_settings(scene, quick, f"{source}: quick")  # its keys are scene keys
    return SuiteScene(
        name, tests, scene, tuple(classes), checked, quick, quantity, derive,
        _string(table, "note", source, ""), full_only, source,
    )  # fmt: skip


def scene_files() -> list[Path]:
    """List the suite's scene files, in the order the suite runs them (their names)."""
    return sorted((files.folder() / "stability").glob("*.toml"))


def load_suite() -> Suite:
    """Read the suite's settings and every scene file (at each call: package data)."""
    settings = files.read("stability")
    source = "studies/stability.toml"
    engines = settings.get("engine", {})
    for engine, table in engines.items():
        for key in table:
            if key not in ENGINE_KEYS:
                raise SceneError(f"{source}: engine.{engine}.{key}: unknown key")
        if table.get("positions", "") not in ("", *POSITIONS):
            raise SceneError(f"{source}: engine.{engine}.positions: one of {POSITIONS}")
        if ("step_s" in table) != ("bead_step_s" in table):
            raise SceneError(f"{source}: engine.{engine}: give both step_s and bead_step_s")
    budget = settings.get("budget", {})
    if set(budget) != set(MODES):
        raise SceneError(f"{source}: budget: give the seconds of each mode ({', '.join(MODES)})")
    paths = scene_files()
    if not paths:
        raise SceneError("studies/stability: no scene files")
    scenes = [read_scene(path) for path in paths]
    seen: dict[str, str] = {}
    for sc in scenes:
        if sc.name in seen:
            raise SceneError(f"{sc.source}: name: {sc.name!r} is also the name in {seen[sc.name]}")
        seen[sc.name] = sc.source
    return Suite(scenes, engines, {mode: float(budget[mode]) for mode in MODES})


# ---------------------------------------------------------------------------------------
# the checked engine with its accuracy check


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


# ---------------------------------------------------------------------------------------
# rows and verdicts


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


def unavailable(engine: str, label: str) -> str:
    """'' when the engine can run here, else the reason (from its ``unavailable``)."""
    try:
        return get(engine).unavailable()
    except Exception as err:  # noqa: BLE001 - any start-up failure: skip the engine
        return f"{label} does not start: {type(err).__name__}: {err}"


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


def run_suite(out_dir, quick: bool, progress: bool = True, suite: Suite | None = None):
    """Run every scene of the suite; write ``out_dir/stability.csv`` and return the table.

    ``suite``: the scenes to run (default: ``load_suite()``, the shipped files). The checked
    engine's runs (with their accuracy checks) go to one worker thread (the numba kernels
    release the GIL) while the external engines run one at a time in the calling thread.
    """
    suite = load_suite() if suite is None else suite
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    mode = "quick" if quick else "full"
    budget = suite.budget[mode]

    def say(text: str) -> None:
        if progress:
            print(f"[stability {mode}] {text}", file=sys.stderr, flush=True)

    externals = dict.fromkeys(e for sc in suite.scenes for e in sc.compared)
    missing = {e: unavailable(e, suite.label(e)) for e in externals}
    plans = []  # (suite scene, data, scene or None, refusal message or skip reason)
    for sc in suite.scenes:
        data = sc.data(quick)
        if data is None:
            plans.append((sc, None, None, f"full run only: {sc.full_only}"))
            continue
        try:
            scene = scene_from_dict(data, f"stability:{sc.name}")
        except SceneError as err:
            plans.append((sc, data, None, str(err)))
            continue
        plans.append((sc, data, scene, ""))

    rows: dict[tuple[str, str], dict] = {}
    checked = {}
    # longest checked work first, so that it overlaps the external runs
    order = sorted((p for p in plans if p[2] is not None), key=lambda p: -_bead_steps(p[2]))
    with ThreadPoolExecutor(max_workers=1) as pool:
        for sc, data, scene, _ in order:
            checked[sc.name] = pool.submit(_checked_task, sc.checked, data, scene, sc.quantity)
        external_rows: dict[tuple[str, str], dict | tuple[str, str]] = {}
        for sc, _, scene, _ in plans:
            if scene is None:
                continue
            for engine in sc.compared:
                label = suite.label(engine)
                seconds, steps = suite.estimate(engine, scene)
                if missing[engine]:
                    external_rows[sc.name, engine] = ("skipped", f"skipped: {missing[engine]}")
                elif seconds > budget:
                    external_rows[sc.name, engine] = (
                        "skipped",
                        f"skipped: the {label} run would take about {seconds:.3g} s ({steps} "
                        f"steps of {scene.column.n_beads + 1} atoms), above the {mode} mode's "
                        f"budget of {budget:g} s per run",
                    )
                else:
                    say(f"{sc.name}: {label}, {steps} steps (about {seconds:.2g} s)")
                    erow, _ = run_engine(engine, scene, out_dir / engine)
                    external_rows[sc.name, engine] = erow
                    say(f"{sc.name}: {label} {erow['status']} in {erow['wall_time_s']:.3g} s")
        for sc, _, scene, _ in plans:
            if scene is None:
                continue
            try:
                out = checked[sc.name].result()
                say(
                    f"{sc.name}: {suite.label(sc.checked)} done ({len(out.runs)} runs, "
                    f"{out.seconds:.3g} s)"
                )
                limits = step_limits(scene)
                rows[sc.name, sc.checked] = checked_row(suite, sc, scene, out, limits)
                for engine in sc.compared:
                    got = external_rows.get((sc.name, engine))
                    if isinstance(got, tuple):
                        rows[sc.name, engine] = (
                            _simple_row(sc, scene, engine, got[0], got[1], got[1]) | limits
                        )
                    elif got is not None:
                        rows[sc.name, engine] = compared_row(
                            suite, sc, scene, engine, got, out, limits
                        )
            except Exception as err:  # noqa: BLE001 - every scene and engine must have a row
                msg = f"internal error of the suite: {type(err).__name__}: {err}"
                for engine in sc.engines:
                    rows.setdefault(
                        (sc.name, engine),
                        _simple_row(sc, scene, engine, "failed", msg, f"failed: {msg}"),
                    )

    table = []
    for sc, data, _, reason in plans:
        for engine in sc.engines:
            if (sc.name, engine) in rows:
                table.append(rows[sc.name, engine])
            elif data is None:
                table.append(
                    _simple_row(
                        sc, None, engine, "skipped", f"skipped: {reason}", f"skipped: {reason}"
                    )
                )
            else:
                table.append(_simple_row(sc, None, engine, "refused", reason, f"refused: {reason}"))
    frame = pd.DataFrame(table)
    order_ = COLUMN_ORDER + list(suite.columns) + LAST_COLUMNS
    columns = [c for c in order_ if c in frame.columns]
    frame = frame[columns + [c for c in frame.columns if c not in columns]]
    write_table(out_dir / "stability.csv", frame)
    say(f"wrote {out_dir / 'stability.csv'}")
    return frame

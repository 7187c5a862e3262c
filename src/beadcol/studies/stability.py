"""Stability suite: scenes that break naive solvers, and what the project does with each (issue 5).

``SUITE`` lists the scenes (a scene dict in the scene-file form, built on ``scenes/paper.toml``
or ``scenes/stiff_column.toml``; what each tests; which engines run it; overrides for the
quick mode). ``run_suite(out_dir, quick)`` runs every scene on the native solver with an
accuracy check and on LAMMPS where the run is affordable, and writes ``out_dir/stability.csv``
(one row per scene and engine; every listed engine has a row, also when it was refused,
failed or skipped).

The accuracy check needs no external reference:

- time-step error: the native run is repeated at dt/2 (same scene, same window in time).
  Velocity Verlet is second order for conservative forces, but the damping force is taken
  from half-step velocities (LAMMPS' order), which makes the scheme first order when b > 0
  (measured: orders 1.0 to 1.4 for N = 1 and 2 with b = 0.03, 2.0 undamped). The estimate
  is therefore the first-order Richardson one, ``err_step = 2 |R(dt) - R(dt/2)| / R(dt)``,
  an upper estimate for any order >= 1;
- window error: the spread of R^-1 between the two halves of the window (response_spread);
- steady scenes: estimated error = err_step + err_window (relative, on R^-1); where the linear
  regime applies (not separated, linear strain amplitude below LINEAR_STRAIN everywhere and,
  when the contacts are clipped, no contact force of the linear solution below zero), the
  discrete linear response (beadcol.model.linear.top_response) is a reference as well and
  the result must also agree with it within the tolerance;
- transient scenes (no steady state in the window: impacts from rest, N = 1e5 before its
  steady state): err_step alone on the windowed response, which is then a well-defined
  number (the Fourier amplitude of the top bead's motion over that window);
- separation scenes: err_step plus the first separation time's error,
  ``err_separation = (|t_s(dt) - t_s(dt/2)| + dt) / period`` (dt: detection resolution).

A scene passes when its estimated error is at most TOLERANCE (1e-3, relative on R^-1; of a
drive period for the separation time). When it does not and the step error is a large part
of it, the native procedure halves the step again (up to MAX_REFINEMENTS times) and reports
the coarser run of the last pair, with that pair's estimate: the row's dt is then below the
automatic one, which stays in ``dt_auto`` (``refinements`` counts the halvings).

LAMMPS runs the scene as given (the automatic step) when its estimated run time is within
the mode's budget. It is the same model and integrator as native, so its error is estimated
as native's at the same step plus its difference from native there.

A row's status is ``ok`` only when its number passes its accuracy check; ``failed`` when the
run stopped or when the check did not pass (the measured numbers stay in the row, the message
says why); ``refused`` when the scene was rejected before running; ``skipped`` with the reason.
"""

from __future__ import annotations

import copy
import math
import sys
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pandas as pd

from beadcol.engines import option_sections, run_engine, scene_from_dict
from beadcol.model import linear
from beadcol.model.solver import (
    STEP_FRACTION,
    STEPS_PER_CONTACT,
    Run,
    contact_time,
    impact_speed,
    schedule,
    stability_bound,
    time_step,
)
from beadcol.scene import Scene, SceneError, apply_setting, read_toml
from beadcol.shipped import shipped_path
from beadcol.tables import write_table

PAPER = read_toml(shipped_path("scene", "paper"), "paper")
STIFF_COLUMN = read_toml(shipped_path("scene", "stiff_column"), "stiff_column")

TOLERANCE = 1e-3  # relative on R^-1; of a drive period on the separation time
ROUNDOFF = 1e-6  # LAMMPS vs native at the same step: round-off (README: 1e-6 / 1e-9)
LINEAR_STRAIN = 1e-2  # largest |dynamic overlap| / rest overlap for the linear reference
MAX_REFINEMENTS = 5  # halvings of the step beyond the first rerun
MAX_NATIVE_BEAD_STEPS = 5e10  # no refinement run longer than this (about 20 s)
# LAMMPS run time model (measured on this machine, one rank, z recorded every step):
# about 4.5 us per step plus 50 ns per bead-step
LAMMPS_STEP_S, LAMMPS_BEAD_STEP_S = 4.5e-6, 5e-8
LAMMPS_BUDGET_S = {True: 5.0, False: 200.0}  # per LAMMPS run: quick, full
QUANTITIES = ("steady", "transient", "separation")


def _variant(base: dict, settings: dict | None = None) -> dict:
    """A copy of a scene dict with dotted-key settings (a form replaces its alternatives)."""
    data = copy.deepcopy(base)
    for key, value in (settings or {}).items():
        apply_setting(
            data, key, value, "stability suite", replace_forms=True, sections=option_sections()
        )
    return data


def first_eigen_Omega(data: dict) -> float:
    """Dimensionless first eigenfrequency Omega_1 = omega_1 T of the scene's column."""
    scene = scene_from_dict(data, "stability suite")
    col = scene.column
    return float(linear.eigenfrequencies(col, scene.drive.kind, 1)[0] * col.time_scale)


def _at_resonance(data: dict) -> dict:
    return _variant(data, {"drive.Omega": first_eigen_Omega(data)})


def _undamped_step(data: dict) -> dict:
    """The scene with run.dt fixed to the automatic step of the same column without damping:
    the step a solver that ignores the damping in its step rule would take."""
    undamped = scene_from_dict(_variant(data, {"column.b": 0.0}), "stability suite")
    dt = time_step(undamped.column, undamped.drive, undamped.run)[0]
    return _variant(data, {"run.dt": dt})


@dataclass(frozen=True)
class SuiteScene:
    """One stability scene.

    name: short label; tests: what it tests and what the project does about it;
    scene: the full-run scene dict (scene-file form); quick: dotted overrides for the quick
    mode, or None when the scene runs only in the full mode (then full_only says why);
    engines: the engines that run it; quantity: what the accuracy check measures
    ("steady", "transient" or "separation"); derive: applied to the dict after the overrides
    (a frequency or a step computed from the column); note: the physical reason to quote
    when the check does not pass or LAMMPS departs from native.
    """

    name: str
    tests: str
    scene: dict
    quick: dict | None = field(default_factory=dict)
    engines: tuple[str, ...] = ("native", "lammps")
    quantity: str = "steady"
    derive: Callable[[dict], dict] | None = None
    note: str = ""
    full_only: str = ""

    def __post_init__(self):
        if self.quantity not in QUANTITIES:
            raise ValueError(f"quantity must be one of {QUANTITIES}")
        if not set(self.engines) <= {"native", "lammps"}:
            raise ValueError("the suite runs the engines 'native' and 'lammps'")

    def data(self, quick: bool) -> dict | None:
        """The scene dict of a mode; None when the scene does not run in it."""
        if quick and self.quick is None:
            return None
        data = _variant(self.scene, self.quick if quick else None)
        return self.derive(data) if self.derive else data


_SMALL = {"column.n_beads": 10, "column.length": 5.0}  # the paper's bead size, 10 beads
_STRONG = {"drive.ramp_periods": 0, "run.transient_periods": 0, "run.periods": 5}
_OVERDAMPED = {"column.n_beads": 10, "column.length": 5.0, "column.b": 30.0,
               "run.transient_periods": 10, "run.periods": 10}  # fmt: skip
_ATTRACTIVE = {"column.n_beads": 2, "column.b": 30.0, "drive.Gamma": 2.0,
               "drive.ramp_periods": 0, "run.transient_periods": 10, "run.periods": 10}  # fmt: skip
_LARGE = {"column.n_beads": 100_000, "column.b": 0.0, "drive.Omega": 20.0,
          "run.transient_periods": 3.2, "run.periods": 1}  # fmt: skip

SUITE: list[SuiteScene] = [
    SuiteScene(
        "paper",
        "baseline: the paper's scene (scenes/paper.toml: N = 100, b = 0.03, Omega = 1, "
        "A0 = 0.1 mm); the stiff scene is compared with it",
        _variant(PAPER),
        quick=_SMALL | {"run.transient_periods": 10, "run.periods": 10},
    ),
    SuiteScene(
        "stiff contacts",
        "kappa = 2e9 m^2/s^2, 1e6 times the paper's, same Omega and A0/gamma^2 (A0 = 1e-8 m): "
        "the automatic step follows the stiffest mode, omega_max ~ sqrt(s) with the "
        "linearised Hertz stiffness s ~ mu^(2/3), so dt ~ kappa^(-1/3); in continuum units "
        "the scene is the paper's and must give its R^-1",
        _variant(PAPER, {"column.kappa": 2.0e9, "drive.amplitude": 1.0e-8}),
        quick=_SMALL | {"run.transient_periods": 10, "run.periods": 10},
    ),
    SuiteScene(
        "single bead",
        "N = 1 (the paper's column, R = 25 m): the driven mode is the stiffest mode, so the "
        "automatic step (a tenth of the stability bound) samples it at omega dt = 0.2; "
        "the suite refines the step until the check passes",
        _variant(PAPER, {"column.n_beads": 1}),
        note="at the automatic step the driven mode is sampled at omega dt = 0.2",
    ),
    SuiteScene(
        "two beads",
        "N = 2: as N = 1, the drive is near the stiffest mode",
        _variant(PAPER, {"column.n_beads": 2}),
        note="at the automatic step the driven modes are sampled coarsely",
    ),
    SuiteScene(
        "large column, damped",
        "N = 100000 with b = 0.03: the damping ratio of the highest mode grows as N b, so the "
        "stable step shrinks as 1/N^2; the scene validation refuses the run (too many steps)",
        _variant(PAPER, {"column.n_beads": 100_000}),
    ),
    SuiteScene(
        "large column, undamped",
        "N = 100000, b = 0 (R = 0.25 mm), Omega = 20: 1e5 beads over 2e6 steps at the "
        "automatic step; the window (1.005 to 1.319 T) covers the arrival of the drive's "
        "front at the top (continuum travel time 0.98 T), so the check is on that windowed "
        "(transient) response; a steady response would need several T (minutes per run)",
        _variant(PAPER, _LARGE),
        quick=None,
        quantity="transient",
        full_only="N = 100000: 2.1e6 steps of 1e5 beads take about 100 s per run",
    ),
    SuiteScene(
        "strong drive on the paper column",
        "Gamma = 3 at Omega = 1 on the paper's column: A0 = 59 m, above the bead radius "
        "(0.25 m); the scene validation refuses it",
        _variant(PAPER, {"drive.Gamma": 3.0}),
    ),
    SuiteScene(
        "overlap beyond the radius",
        "Gamma = 3, Omega = 9 on a 10-bead column of the paper's soft material (50 m, "
        "R = 2.5 m, static strain 0.39): the driver pushes the bottom overlap beyond the "
        "bead radius, where the Hertz law has no meaning; native stops with that reason",
        _variant(PAPER, {"column.n_beads": 10, "drive.Gamma": 3.0, "drive.Omega": 9.0} | _STRONG),
        quantity="separation",
        note="LAMMPS has no overlap check",
    ),
    SuiteScene(
        "strong drive, Gamma = 3",
        "flight and hard re-impacts on the stiff column (scenes/stiff_column.toml, no ramp), "
        "from rest: the automatic step is cut for the impacts (stability bound raised for "
        "the drive's overlap, Hertz contact time at the impact speed); checked on the first "
        "separation time and on the response over the first periods",
        _variant(STIFF_COLUMN, {"drive.Gamma": 3.0} | _STRONG),
        quick={"column.n_beads": 10, "run.periods": 3},
        quantity="separation",
    ),
    SuiteScene(
        "strong drive, Gamma = 10",
        "as Gamma = 3, harder impacts",
        _variant(STIFF_COLUMN, {"drive.Gamma": 10.0} | _STRONG),
        quick={"column.n_beads": 10, "run.periods": 3},
        quantity="separation",
    ),
    SuiteScene(
        "overdamped contacts",
        "b = 30 (10 beads of the paper's size): damping ratio b Omega_n / 3 = 17 (first mode) "
        "to 227 (highest); the step bound 2 (sqrt(1 + zeta^2) - zeta) / omega_max is about "
        "1 / (zeta omega_max), far below the undamped one",
        _variant(PAPER, _OVERDAMPED),
        quick={"run.transient_periods": 2, "run.periods": 2},
    ),
    SuiteScene(
        "overdamped, undamped step rule",
        "the same overdamped column with the step a rule that ignores damping gives "
        "(the automatic step without damping, fixed): the explicit dashpot is unstable "
        "there, and the scene validation refuses the step",
        _variant(PAPER, _OVERDAMPED),
        quick={"run.transient_periods": 2, "run.periods": 2},
        derive=_undamped_step,
    ),
    SuiteScene(
        "attractive forces, clipped",
        "b = 30, Gamma = 2 on two beads of the stiff column: the damping force would pull "
        "while a contact unloads; clipped (F = max(F, 0), LAMMPS' limit_damping)",
        _variant(STIFF_COLUMN, _ATTRACTIVE | {"column.clip_attractive": True}),
        quick={"run.transient_periods": 6, "run.periods": 6},
    ),
    SuiteScene(
        "attractive forces, unclipped",
        "the same scene with the unclipped law (the paper's): the attractive damping force "
        "holds the column together, the result differs from the clipped one",
        _variant(STIFF_COLUMN, _ATTRACTIVE | {"column.clip_attractive": False}),
        quick={"run.transient_periods": 6, "run.periods": 6},
    ),
    SuiteScene(
        "vanishing amplitude",
        "A0 = 1e-12 m on the 50 m paper column: native integrates displacements from the "
        "rest state; LAMMPS integrates absolute heights (the top bead at 38 m, where doubles "
        "are 7e-15 m apart) and loses the signal to round-off",
        _variant(PAPER, {"drive.amplitude": 1e-12}),
        quick={"run.transient_periods": 5, "run.periods": 5},
        note="LAMMPS integrates absolute heights",
    ),
    SuiteScene(
        "small amplitude",
        "A0 = 1e-10 m on the paper column: where LAMMPS' round-off of absolute heights "
        "starts to show",
        _variant(PAPER, {"drive.amplitude": 1e-10, "run.transient_periods": 10, "run.periods": 10}),
        quick=None,
        full_only="a second amplitude for LAMMPS' round-off (7 s of LAMMPS)",
        note="LAMMPS integrates absolute heights",
    ),
    SuiteScene(
        "resonance, undamped",
        "drive at the first eigenfrequency of the discrete column (linear.eigenfrequencies), "
        "b = 0: the linear response is infinite, the amplitude grows as t, and no steady "
        "response exists; the window spread says so",
        _variant(PAPER, {"column.b": 0.0}),
        quick={"run.transient_periods": 10, "run.periods": 10},
        derive=_at_resonance,
        note="undamped resonance: the amplitude grows without bound (R^-1 falls as 1/t), "
        "there is no steady response to measure",
    ),
    SuiteScene(
        "resonance, damped",
        "drive at the first eigenfrequency with b = 0.03: damping ratio 0.018, so the "
        "transient dies over about 100 periods (11 e-folds)",
        _variant(PAPER, {"run.transient_periods": 100, "run.periods": 40}),
        quick=_SMALL,
        derive=_at_resonance,
    ),
    SuiteScene(
        "low frequency",
        "Omega = 0.1: 3.8e5 steps per period, 1.1e6 steps: a transient of one period (two "
        "e-folds of the first mode, which the slow drive barely excites) and two periods",
        _variant(PAPER, {"drive.Omega": 0.1, "run.transient_periods": 1, "run.periods": 2}),
    ),
    SuiteScene(
        "very low frequency",
        "Omega = 0.01: 3.8e6 steps per period, 1.1e7 steps; R^-1 = 1 - 4e-5 must be resolved "
        "to 1e-3 of itself",
        _variant(PAPER, {"drive.Omega": 0.01, "run.transient_periods": 1, "run.periods": 2}),
        quick=None,
        full_only="Omega = 0.01: 1.1e7 steps (about 100 s of LAMMPS)",
    ),
]


# ---------------------------------------------------------------------------------------
# native with its accuracy check


def _finite(x) -> bool:
    try:
        return math.isfinite(float(x))
    except (TypeError, ValueError):
        return False


def _relative(a: float, b: float) -> float:
    """|a - b| / |b| (inf when b is zero or either is not finite)."""
    if not (_finite(a) and _finite(b)) or b == 0:
        return math.inf
    return abs(a - b) / abs(b)


def linear_reference(scene: Scene) -> dict:
    """The discrete linear response of the scene and whether the linear regime applies.

    strain: largest |dynamic overlap amplitude| / rest overlap over the contacts, from the
    linear solution; force_ratio: largest |dynamic contact force| / static load.
    """
    col, drv = scene.column, scene.drive
    u = linear.bead_amplitudes(col, drv.kind, drv.omega)
    du = np.abs(u[:-1] - u[1:]) * drv.amplitude
    xi = col.rest_overlaps(drv.kind)
    s, d = col.rest_stiffness(drv.kind)
    load = (col.n_beads - np.arange(col.n_beads)) * col.mass * col.gravity
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        strain = float(np.max(du / xi))
        force_ratio = float(np.max(np.abs(s + 1j * drv.omega * d) * du / load))
        value = float(1.0 / abs(u[-1]))
    applies = bool(strain <= LINEAR_STRAIN and (force_ratio < 1.0 or not col.clip_attractive))
    return {
        "reference": "linear",
        "reference_value": value,
        "linear_strain": strain,
        "linear_force_ratio": force_ratio,
        "linear_applies": applies,
    }


def step_limits(scene: Scene) -> dict:
    """What sets the automatic step: the stability bound and the Hertz contact time."""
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
class NativeOutcome:
    """The native runs of a scene: runs[i] at dt_auto / 2^i, estimates[i] of runs[i]."""

    runs: list[dict]
    estimates: list[dict]
    reference: dict | None
    seconds: float
    error: str = ""  # a rerun that failed


def run_native_checked(data: dict, scene: Scene, quantity: str, ref: dict | None) -> NativeOutcome:
    """Native at the automatic step and at halved steps until the check passes."""
    start = time.perf_counter()
    first, _ = run_engine("native", scene)
    out = NativeOutcome([first], [], ref, 0.0)
    if first["status"] != "ok":
        out.seconds = time.perf_counter() - start
        return out
    period = scene.drive.period
    while True:
        dt = float(out.runs[-1]["dt"]) / 2
        finer, _ = run_engine("native", _at_step(data, dt, scene.source))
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
            or next_cost > MAX_NATIVE_BEAD_STEPS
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


def _run_columns(run: dict) -> dict:
    keys = (
        "dt",
        "steps",
        "reciprocal_response",
        "response_phase",
        "response_spread",
        "separated",
        "separation_time",
        "wall_time_s",
        "lammps_version",
    )
    out = {k: run.get(k) for k in keys}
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


def native_row(sc: SuiteScene, scene: Scene, out: NativeOutcome, limits: dict) -> dict:
    """The native row of a scene from its runs, with status, message and verdict."""
    row = _scene_columns(sc, scene, "native") | limits
    first = out.runs[0]
    row.update(_run_columns(first))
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
    row.update(_run_columns(reported))
    row.update(est)
    row["refinements"] = k
    r = float(reported["reciprocal_response"])
    ref = out.reference if sc.quantity == "steady" and not reported["separated"] else None
    if ref is not None:
        row.update(ref)
        row["reference_error"] = _relative(r, ref["reference_value"])
        if not ref["linear_applies"]:
            row["reference"] = "linear (not applicable)"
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


def lammps_row(
    sc: SuiteScene, scene: Scene, lrow: dict, out: NativeOutcome | None, limits: dict
) -> dict:
    """The LAMMPS row: LAMMPS' numbers judged against native at the same step."""
    row = _scene_columns(sc, scene, "lammps") | limits
    row.update(_run_columns(lrow))
    if lrow["status"] != "ok":
        msg = f"LAMMPS failed: {lrow['message']}"
        row.update(status="failed", message=msg, verdict=f"failed: {msg}", passes=False)
        return row
    r = float(lrow["reciprocal_response"])
    native = out.runs[0] if out is not None else None
    if native is None or native["status"] != "ok" or not out.estimates:
        why = native["message"] if native is not None else "native did not run"
        msg = (
            f"no accuracy check: native stopped at the same step ({why}); LAMMPS, the "
            f"same model without native's health checks, returned R^-1 = {r:.6g} "
            "from that state"
        )
        if sc.note:
            msg += f" ({sc.note})"
        row.update(
            status="failed", message=msg, passes=False, verdict=f"less accurate than native: {msg}"
        )
        return row
    rn = float(native["reciprocal_response"])
    diff = _relative(r, rn)
    row["native_difference"] = diff
    auto = out.estimates[0]
    period = scene.drive.period
    err_window = float(lrow["response_spread"]) / abs(r) if _finite(r) and r else math.inf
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
        ta, tb = float(lrow["separation_time"]), float(native["separation_time"])
        if _finite(ta) and _finite(tb):
            sep_diff = abs(ta - tb) / period
        else:
            sep_diff = 0.0 if not (_finite(ta) or _finite(tb)) else math.inf
        total = auto["err_step"] + auto["err_separation"] + diff + sep_diff
    est["estimated_error"] = total
    row.update(est)
    ref = out.reference if sc.quantity == "steady" and not lrow["separated"] else None
    if ref is not None:
        row.update(ref)
        row["reference_error"] = _relative(r, ref["reference_value"])
        if not ref["linear_applies"]:
            row["reference"] = "linear (not applicable)"
    drift, spacing, ratio = drift_per_spacing(scene, rn, float(lrow["dt"]))
    row["top_drift_per_step"], row["height_spacing"] = drift, spacing
    row["drift_over_spacing"] = ratio
    passes = _passes(est, ref, r)
    row["passes"] = passes
    text = f"{_error_text(est, sc.quantity)} plus {_fmt(diff)} from native at the same step"
    if ref is not None and ref["linear_applies"]:
        text += f"; linear reference {_fmt(row['reference_error'])}"
    why = f"R^-1 = {r:.6g} against native's {rn:.6g} at the same step ({_fmt(diff)})"
    if _finite(ratio) and ratio < 1e3:
        z_top = float(scene.column.rest_heights(scene.drive.kind)[-1])
        why += (
            f": the top bead moves about {drift:.2g} m per step, {ratio:.2g} times the "
            f"spacing {spacing:.2g} m of doubles at its height {z_top:.3g} m; LAMMPS "
            "integrates absolute positions, so x + v dt is rounded to that spacing (native "
            "integrates displacements from the rest state)"
        )
    elif sc.note:
        why += f" ({sc.note})"
    if passes:
        verdict = f"passes its accuracy check: agrees with native at the same step to {_fmt(diff)}"
        if diff > ROUNDOFF:
            verdict = f"passes its accuracy check, but less accurate than native: {why}"
        row.update(status="ok", message=text, verdict=verdict)
        return row
    if diff > ROUNDOFF:
        verdict = f"less accurate than native: {why}"
    elif len(out.estimates) > 1 and _native_passed(sc, out):
        k = len(out.estimates) - 1
        verdict = (
            f"less accurate than native: LAMMPS runs the automatic step, where the "
            f"{_error_text(auto, sc.quantity)} is above {TOLERANCE:g}; native "
            f"passes at dt_auto/{2**k}"
        )
    else:
        verdict = "as native at the same step (to round-off), which does not pass either"
        if sc.note:
            verdict += f" ({sc.note})"
    row.update(status="failed", message=f"accuracy check not passed: {text}", verdict=verdict)
    return row


def _native_passed(sc: SuiteScene, out: NativeOutcome) -> bool:
    k = len(out.estimates) - 1
    r = float(out.runs[k]["reciprocal_response"])
    ref = out.reference if sc.quantity == "steady" and not out.runs[k]["separated"] else None
    return _passes(out.estimates[k], ref, r)


def _native_task(data: dict, scene: Scene, quantity: str) -> NativeOutcome:
    ref = linear_reference(scene) if quantity == "steady" else None
    return run_native_checked(data, scene, quantity, ref)


def lammps_seconds(scene: Scene) -> tuple[float, int]:
    """Estimated LAMMPS run time (s) and steps of a scene at its automatic step."""
    steps = schedule(scene.column, scene.drive, scene.run)[4]
    beads = scene.column.n_beads + 1
    return steps * (LAMMPS_STEP_S + LAMMPS_BEAD_STEP_S * beads), steps


def _lammps_available() -> str:
    """'' when LAMMPS can run, else the reason."""
    from beadcol.engines.lammps import LammpsUnavailable, check_lammps

    try:
        check_lammps()
    except (LammpsUnavailable, OSError) as err:
        return str(err)
    except Exception as err:  # noqa: BLE001 - any LAMMPS start-up failure: skip LAMMPS
        return f"LAMMPS does not start: {type(err).__name__}: {err}"
    return ""


def _simple_row(sc, scene, engine, status, message, verdict) -> dict:
    row = _scene_columns(sc, scene, engine)
    row.update(status=status, message=message, verdict=verdict, passes=False)
    return row


COLUMN_ORDER = [
    "scene", "engine", "status", "verdict", "message", "passes", "quantity", "n_beads",
    "kappa", "b", "clip_attractive", "amplitude", "A0_over_gamma2", "Omega", "Gamma", "dt",
    "dt_auto", "refinements", "dt_bound", "dt_contact", "dt_rest", "step_set_by",
    "impact_speed", "steps", "reciprocal_response", "response_phase", "response_spread",
    "estimated_error", "err_step", "err_window", "err_separation", "tolerance", "reference",
    "reference_value", "reference_error", "linear_applies", "linear_strain",
    "linear_force_ratio", "native_difference", "top_drift_per_step", "height_spacing",
    "drift_over_spacing", "separated", "separation_time", "period_s", "time_scale_s",
    "wall_time_s", "check_time_s", "engine_status", "lammps_version", "scene_id", "tests",
]  # fmt: skip


def run_suite(out_dir, quick: bool, progress: bool = True) -> pd.DataFrame:
    """Run every scene of SUITE; write ``out_dir/stability.csv`` and return the table.

    Native runs (with their accuracy checks) go to one worker thread (the numba kernels
    release the GIL) while LAMMPS runs one at a time in the calling thread.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    mode = "quick" if quick else "full"

    def say(text: str) -> None:
        if progress:
            print(f"[stability {mode}] {text}", file=sys.stderr, flush=True)

    lammps_missing = _lammps_available() if any("lammps" in s.engines for s in SUITE) else ""
    plans = []  # (suite scene, data, scene or None, refusal message or skip reason)
    for sc in SUITE:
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
    natives = {}
    # longest native work first, so that it overlaps the LAMMPS runs
    order = sorted(
        (p for p in plans if p[2] is not None and "native" in p[0].engines),
        key=lambda p: -lammps_seconds(p[2])[1] * (p[2].column.n_beads + 1),
    )
    with ThreadPoolExecutor(max_workers=1) as pool:
        for sc, data, scene, _ in order:
            natives[sc.name] = pool.submit(_native_task, data, scene, sc.quantity)
        lammps_rows = {}
        for sc, _, scene, _ in plans:
            if "lammps" not in sc.engines or scene is None:
                continue
            seconds, steps = lammps_seconds(scene)
            if lammps_missing:
                lammps_rows[sc.name] = ("skipped", f"skipped: {lammps_missing}")
            elif seconds > LAMMPS_BUDGET_S[quick]:
                lammps_rows[sc.name] = (
                    "skipped",
                    f"skipped: the LAMMPS run would take about {seconds:.3g} s ({steps} steps "
                    f"of {scene.column.n_beads + 1} atoms), above the {mode} mode's budget "
                    f"of {LAMMPS_BUDGET_S[quick]:g} s per run",
                )
            else:
                say(f"{sc.name}: LAMMPS, {steps} steps (about {seconds:.2g} s)")
                lrow, _ = run_engine("lammps", scene, out_dir / "lammps")
                lammps_rows[sc.name] = lrow
                say(f"{sc.name}: LAMMPS {lrow['status']} in {lrow['wall_time_s']:.3g} s")
        for sc, _, scene, _ in plans:
            if scene is None:
                continue
            try:
                out = natives[sc.name].result() if sc.name in natives else None
                if out is not None:
                    say(f"{sc.name}: native done ({len(out.runs)} runs, {out.seconds:.3g} s)")
                limits = step_limits(scene)
                if out is not None:
                    rows[sc.name, "native"] = native_row(sc, scene, out, limits)
                got = lammps_rows.get(sc.name)
                if isinstance(got, tuple):
                    rows[sc.name, "lammps"] = (
                        _simple_row(sc, scene, "lammps", got[0], got[1], got[1]) | limits
                    )
                elif got is not None:
                    rows[sc.name, "lammps"] = lammps_row(sc, scene, got, out, limits)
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
    columns = [c for c in COLUMN_ORDER if c in frame.columns]
    frame = frame[columns + [c for c in frame.columns if c not in columns]]
    write_table(out_dir / "stability.csv", frame)
    say(f"wrote {out_dir / 'stability.csv'}")
    return frame

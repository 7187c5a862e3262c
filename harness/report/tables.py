"""The report's tables: reading results.csv, the results, agreement, summary and onset tables."""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import numpy as np
import pandas as pd

from beadcol.harness.campaigns.store import NotRegular, read_regular
from beadcol.harness.engines.tolerance import RELATIONS
from beadcol.harness.reader import InputError
from beadcol.harness.report.agreement import agreement, declared, order, pair_relation, tolerance

MODEL_COLUMNS = ["model", "scheme"]
# report_results.csv: the main columns, then the onset columns when present.
MAIN_COLUMNS = [
    "case", "engine", "status", "n_beads", "drive_kind", "Omega", "b", "Gamma", "amplitude",
    "reciprocal_response", "response_phase", "response_spread", "dt", "steps",
    "transient_periods", "wall_time_s", "engine_version", "message",
]  # fmt: skip
ONSET_COLUMNS = [
    "Gamma_c", "Gamma_c_lo", "Gamma_c_hi", "Gamma_c_linear", "Gamma_c_theory",
    "onset_tolerance", "onset_amplitude", "amplitude_over_gamma_squared", "gamma_squared",
    "separated_below_one",
]  # fmt: skip
SCENE_COLUMNS = ["case", "Omega", "b", "n_beads", "drive_kind", "Gamma", "amplitude"]
AGREEMENT_COLUMNS = SCENE_COLUMNS + [
    "scene_id", "engine_a", "engine_b", "reciprocal_response_a", "reciprocal_response_b",
    "relative_difference", "phase_difference_rad", "scaled_error", "phase_scaled_error",
    "tolerance_rtol", "tolerance_atol", "phase_tolerance_rad", "modulus_passed", "phase_passed",
    "passed", "gates", "gate_reason", "relation", "what_differs", "window_spread",
]  # fmt: skip
SUMMARY_COLUMNS = [
    "engine_a", "engine_b", "relation", "gates", "cases", "compared", "passed", "failed",
    "gating_failed", "not_compared", "worst_scaled_error", "worst_phase_scaled_error",
    "worst_case", "worst_abs_relative_difference", "worst_abs_phase_difference_rad",
    "tolerance_rtol", "tolerance_atol", "what_differs",
]  # fmt: skip
ONSET_TABLE_COLUMNS = [
    "case", "Omega", "b", "n_beads", "drive_kind", "engine", "status", "Gamma_c",
    "Gamma_c_lo", "Gamma_c_hi", "bracket", "Gamma_c_linear", "Gamma_c_theory",
    "relative_difference_to_linear", "relative_difference_to_theory", "onset_amplitude",
    "amplitude_over_gamma_squared", "regime", "separated_below_one", "message",
]  # fmt: skip

# Onset amplitude over gamma^2 (the static compression scale) above which the onset is in
# the finite-amplitude regime, where the linear criterion Gamma_c = |R^-1| need not hold.
FINITE_AMPLITUDE = 0.1


# --- reading ------------------------------------------------------------------------------


def _b_key(b) -> float:
    """B rounded to 10 significant digits, so that one damping value is one group."""
    return float(f"{b:.10g}") if np.isfinite(b) else math.nan


def read_results(path: str | Path) -> pd.DataFrame:
    """results.csv, through ``read_frame``; a missing or unreadable file is a InputError."""
    try:
        text = read_regular(path).decode("utf-8")  # a FIFO in its place: refused, not read
        frame = pd.read_csv(io.StringIO(text))
    except FileNotFoundError:
        raise InputError(f"{path}: missing (run beadcol sweep with --out on this folder)") from None
    except NotRegular as err:
        raise InputError(f"{path}: {err.strerror}, not a regular file") from None
    except OSError as err:
        raise InputError(f"{path}: cannot read: {err.strerror}") from None
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as err:
        raise InputError(f"{path}: not a results table: {err}") from None
    widths = {len(r) for r in csv.reader(io.StringIO(text)) if r}
    if len(widths) > 1:
        raise InputError(f"{path}: rows of unequal length (a truncated or damaged table)")
    if "engine" not in frame.columns or "status" not in frame.columns:
        raise InputError(f"{path}: not a results table (no engine and status columns)")
    if frame.empty:
        raise InputError(f"{path}: no rows (a campaign folder whose sweep has not run?)")
    return read_frame(frame)


def read_frame(frame: pd.DataFrame) -> pd.DataFrame:
    """Return result rows with every column the report uses (missing ones empty), types tidied."""
    frame = frame.copy()
    for col in MAIN_COLUMNS + ["scene_id", "contact_law", *MODEL_COLUMNS]:
        if col not in frame.columns:
            frame[col] = math.nan
    numeric = ["n_beads", "Omega", "b", "Gamma", "amplitude", "reciprocal_response",
               "response_phase", "response_spread", "dt", "steps", "wall_time_s"]  # fmt: skip
    if "Gamma_c" in frame.columns:  # an onset table: its columns all there
        for col in ONSET_COLUMNS:
            if col not in frame.columns:
                frame[col] = math.nan
    numeric += [c for c in ONSET_COLUMNS if c in frame.columns and c != "separated_below_one"]
    for col in numeric:
        frame[col] = pd.to_numeric(frame[col], errors="coerce")
    for col in (
        "case",
        "engine",
        "status",
        "drive_kind",
        "engine_version",
        "message",
        "contact_law",
    ):
        values = frame[col].astype(object)
        frame[col] = values.where(values.notna(), "").astype(str)
    kinds = [declared(r) for r in frame[["engine", *MODEL_COLUMNS]].to_dict("records")]
    for col in MODEL_COLUMNS:
        frame[col] = [d[col] for d in kinds]
    frame.loc[frame.drive_kind == "", "drive_kind"] = "bead"
    if frame.case.eq("").all():
        frame["case"] = [f"row {i}" for i in range(len(frame))]
    ids = frame.scene_id.astype(object)
    frame["scene_id"] = ids.where(ids.notna() & (ids.astype(str) != ""), "case " + frame.case)
    frame["b_key"] = frame.b.map(_b_key)
    return frame


def _ok(frame: pd.DataFrame, column: str | None = None) -> pd.DataFrame:
    """Return the rows that measured (ok or unsteady, and have a finite ``column``)."""
    keep = frame.status.isin(["ok", "unsteady"])
    if column is not None:
        keep &= np.isfinite(frame[column].astype(float))
    return frame[keep]


def engines_of(frame: pd.DataFrame) -> list[str]:
    """List the engines of a frame, in pair order (a reference after what it is compared with)."""
    first = frame.drop_duplicates("engine")
    return [r["engine"] for r in sorted(first.to_dict("records"), key=order)]


def time_domain(frame: pd.DataFrame) -> list[str]:
    """List the engines of a frame that integrate in time (their points are drawn)."""
    first = {e: frame[frame.engine == e].iloc[0].to_dict() for e in engines_of(frame)}
    return [e for e, row in first.items() if declared(row)["time_domain"]]


# --- tables -------------------------------------------------------------------------------


def results_table(frame: pd.DataFrame) -> pd.DataFrame:
    """report_results.csv: the main columns (and the onset ones), one row per case/engine."""
    cols = MAIN_COLUMNS + [c for c in ONSET_COLUMNS if c in frame.columns]
    return frame[cols].reset_index(drop=True)


def agreement_table(frame: pd.DataFrame, gating=RELATIONS) -> pd.DataFrame:
    """agreement.csv: ``agreement`` of every scene, with the scene's coordinates.

    ``gating``: the classes that may gate (a campaign's ``[verdict] gating``).
    """
    parts = []
    for _, scene in frame.groupby("scene_id", sort=False):
        rows = scene.to_dict("records")
        table = agreement(rows, gating=gating)
        if len(table):
            first = rows[0]
            for col in SCENE_COLUMNS:
                table[col] = first[col]
            parts.append(table[AGREEMENT_COLUMNS])
    if not parts:
        return pd.DataFrame(columns=AGREEMENT_COLUMNS)
    return pd.concat(parts, ignore_index=True)


def _nanmax_abs(values) -> float:
    values = np.abs(np.asarray(values, dtype=float))
    values = values[~np.isnan(values)]
    return float(values.max()) if values.size else math.nan


def summary_table(frame: pd.DataFrame, table: pd.DataFrame) -> pd.DataFrame:
    """agreement_summary.csv: per pair of engines present, how many scenes, passed, worst."""
    engines = engines_of(frame)
    by_scene = {sid: set(s.engine) for sid, s in frame.groupby("scene_id", sort=False)}
    out = []
    for i, a in enumerate(engines):
        for b in engines[i + 1 :]:
            cases = sum(a in e and b in e for e in by_scene.values())
            if not cases:
                continue
            pair = table[(table.engine_a == a) & (table.engine_b == b)]
            scaled = pair[["scaled_error", "phase_scaled_error"]].astype(float).max(axis=1)
            worst = pair.loc[scaled.idxmax()] if scaled.notna().any() else None
            rtol, atol, what = tolerance(_first(frame, a), _first(frame, b))
            ok, gates = pair.passed.astype(bool), pair.gates.astype(bool)
            out.append({
                "engine_a": a, "engine_b": b,
                "relation": pair_relation(_first(frame, a), _first(frame, b)),
                "gates": bool(gates.any()), "cases": cases, "compared": len(pair),
                "passed": int(ok.sum()), "failed": int((~ok).sum()),
                "gating_failed": int((gates & ~ok).sum()), "not_compared": cases - len(pair),
                "worst_scaled_error": math.nan if worst is None else float(worst.scaled_error),
                "worst_phase_scaled_error": (math.nan if worst is None
                                             else float(worst.phase_scaled_error)),
                "worst_case": "" if worst is None else worst.case,
                "worst_abs_relative_difference": _nanmax_abs(pair.relative_difference),
                "worst_abs_phase_difference_rad": _nanmax_abs(pair.phase_difference_rad),
                "tolerance_rtol": rtol, "tolerance_atol": atol, "what_differs": what,
            })  # fmt: skip
    return pd.DataFrame(out, columns=SUMMARY_COLUMNS)


def regime(amplitude_over_gamma_squared: float, threshold: float = FINITE_AMPLITUDE) -> str:
    """'small amplitude', 'finite amplitude' (A0_c / gamma^2 > threshold), or '' if unknown."""
    x = float(amplitude_over_gamma_squared)
    if not np.isfinite(x):
        return ""
    return "finite amplitude" if x > threshold else "small amplitude"


def _relative(a: pd.Series, b: pd.Series) -> pd.Series:
    with np.errstate(divide="ignore", invalid="ignore"):
        return (a - b) / b


def onset_table(frame: pd.DataFrame, threshold: float = FINITE_AMPLITUDE) -> pd.DataFrame:
    """onset.csv: the critical Gamma of every case and engine against both predictions."""
    out = frame.copy()
    for col in ONSET_COLUMNS:
        if col not in out.columns:
            out[col] = math.nan
    out["bracket"] = out.Gamma_c_hi - out.Gamma_c_lo
    out["relative_difference_to_linear"] = _relative(out.Gamma_c, out.Gamma_c_linear)
    out["relative_difference_to_theory"] = _relative(out.Gamma_c, out.Gamma_c_theory)
    out["regime"] = [regime(x, threshold) for x in out.amplitude_over_gamma_squared]
    return out[ONSET_TABLE_COLUMNS].reset_index(drop=True)


def _first(frame: pd.DataFrame, engine: str) -> dict:
    return frame[frame.engine == engine].iloc[0].to_dict()

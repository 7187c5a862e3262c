"""The verdict of a campaign or a regression: one line, summary.json and junit.xml.

A verdict counts the gating comparisons (``agreement.gate``): ``pass`` when every one is
within its tolerance, ``fail`` otherwise; informative comparisons are counted apart and
never fail it. ``summary.json`` (schema ``beadcol-summary/1``, docs/results.md) holds the
verdict, the counts per class and per pair with each pair's worst comparison, the gating
failures and the versions; ``junit.xml`` is standard JUnit XML: one ``testsuite`` per
engine pair, one ``testcase`` per case, a ``failure`` with the numbers for each gating
comparison that fails, informative comparisons ``skipped`` with the reason.
"""

from __future__ import annotations

import json
import math
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from pathlib import Path

import pandas as pd

from beadcol.harness.engines.tolerance import RELATIONS, flag
from beadcol.harness.output import atomic_write_text

SCHEMA = "beadcol-summary/1"
WORST_KEYS = ("case", "Omega", "scaled_error", "phase_scaled_error", "relative_difference",
              "phase_difference_rad", "tolerance_rtol", "tolerance_atol",
              "phase_tolerance_rad", "gate_reason")  # fmt: skip
FAILURE_KEYS = ("case", "scene_id", "Omega", "engine_a", "engine_b", "relation",
                "reciprocal_response_a", "reciprocal_response_b", *WORST_KEYS[2:])  # fmt: skip


def _plain(x):
    """Return a JSON value: NaN and infinities as null, numpy scalars as Python's."""
    if hasattr(x, "item"):
        x = x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def worst(pair: pd.DataFrame) -> pd.Series | None:
    """Return the comparison of largest max(scaled error, phase scaled error) (None: none)."""
    scaled = pair[["scaled_error", "phase_scaled_error"]].astype(float).max(axis=1)
    return None if scaled.isna().all() else pair.loc[scaled.idxmax()]


def _flag(column: pd.Series) -> pd.Series:
    return column.astype(str).str.lower().eq("true")


def line(failed: int, gating: int, worst: Mapping | None = None) -> str:
    """Return the verdict line: PASS or FAIL, how many gating comparisons, the worst failure."""
    if not gating:
        return "PASS: no gating comparison (nothing to decide)"
    if not failed:
        return f"PASS: {gating} of {gating} gating comparisons within tolerance"
    text = f"FAIL: {failed} of {gating} gating comparisons outside tolerance"
    if worst is not None:
        scaled = max(float(worst["scaled_error"]), float(worst["phase_scaled_error"]))
        text += (f"; worst {worst['engine_a']} vs {worst['engine_b']} ({worst['relation']}) "
                 f"at {worst['case']}: {scaled:.3g} times its tolerance")  # fmt: skip
    return text


def summary(frame: pd.DataFrame, table: pd.DataFrame, versions: dict | None = None,
            campaign: str | None = None, folder: str = "") -> dict:  # fmt: skip
    """Return the summary of a report: verdict, counts, pairs, gating failures, versions."""
    gates, passed = _flag(table.gates), _flag(table.passed)
    failing = table[gates & ~passed]
    first = worst(failing) if len(failing) else None
    classes = {}
    for rel in RELATIONS:
        sub = table[table.relation == rel]
        if len(sub):
            ok = _flag(sub.passed)
            classes[rel] = {"gating": int(_flag(sub.gates).sum()), "compared": len(sub),
                            "passed": int(ok.sum()), "failed": int((~ok).sum()),
                            "gating_failed": int((_flag(sub.gates) & ~ok).sum())}  # fmt: skip
    pairs = []
    for (a, b), pair in table.groupby(["engine_a", "engine_b"], sort=False):
        ok, gate = _flag(pair.passed), _flag(pair.gates)
        w = worst(pair)
        pairs.append({
            "engine_a": a, "engine_b": b, "relation": pair.relation.iloc[0],
            "gates": bool(gate.any()), "compared": len(pair), "gating": int(gate.sum()),
            "passed": int(ok.sum()), "failed": int((~ok).sum()),
            "gating_failed": int((gate & ~ok).sum()),
            "worst": None if w is None else {k: _plain(w.get(k)) for k in WORST_KEYS},
        })  # fmt: skip
    status = frame.status.astype(str)
    tolerance = pd.to_numeric(frame.get("tolerance", pd.Series(dtype=float)), errors="coerce")
    estimate = pd.to_numeric(frame.get("error_estimate", pd.Series(dtype=float)),
                             errors="coerce")  # fmt: skip
    unmet = int(((status == "ok") & (tolerance > 0) & (estimate > tolerance)).sum())
    counts = {
        "comparisons": len(table), "gating": int(gates.sum()),
        "gating_passed": int((gates & passed).sum()), "gating_failed": len(failing),
        "informative": int((~gates).sum()), "informative_failed": int((~gates & ~passed).sum()),
        "rows": len(frame), "rows_ok": int((status == "ok").sum()),
        "rows_unsteady": int((status == "unsteady").sum()),
        "rows_failed": int((status == "failed").sum()), "rows_tolerance_unmet": unmet,
    }  # fmt: skip
    text = line(len(failing), counts["gating"], first)
    if unmet:
        text += f" ({unmet} rows did not meet their run.tolerance)"
    return {
        "schema": SCHEMA, "kind": "report", "verdict": "fail" if len(failing) else "pass",
        "line": text, "campaign": campaign,
        "folder": folder, "counts": counts, "classes": classes, "pairs": pairs,
        "failures": [{k: _plain(r.get(k)) for k in FAILURE_KEYS}
                     for _, r in failing.iterrows()],
        "versions": versions or {},
    }  # fmt: skip


def junit(table: pd.DataFrame, name: str) -> str:
    """JUnit XML of an agreement table: a testsuite per pair, a testcase per case."""
    root = ET.Element("testsuites", name=f"beadcol {name}")
    total = failures = skipped = 0
    for (a, b), pair in table.groupby(["engine_a", "engine_b"], sort=False):
        suite = ET.SubElement(root, "testsuite", name=f"{a} vs {b} ({pair.relation.iloc[0]})")
        n_fail = n_skip = 0
        for _, r in pair.iterrows():
            case = ET.SubElement(suite, "testcase", classname=f"{name}.{a}-vs-{b}",
                                 name=str(r.case), time="0")  # fmt: skip
            numbers = (f"R^-1 {r.reciprocal_response_a!r} vs {r.reciprocal_response_b!r}: "
                       f"relative difference {r.relative_difference:.3g}, scaled error "
                       f"{r.scaled_error:.3g} (rtol {r.tolerance_rtol:.3g}, atol "
                       f"{r.tolerance_atol:.3g}); phase difference {r.phase_difference_rad:.3g}"
                       f" rad, scaled error {r.phase_scaled_error:.3g} (tolerance "
                       f"{r.phase_tolerance_rad:.3g} rad)")  # fmt: skip
            if not flag(r.gates):
                ET.SubElement(case, "skipped", message=f"{r.gate_reason}; {numbers}")
                n_skip += 1
            elif not flag(r.passed):
                what = "modulus" if not flag(r.modulus_passed) else "phase"
                ET.SubElement(case, "failure", message=f"{what} outside tolerance: {numbers}",
                              type="outside tolerance").text = numbers  # fmt: skip
                n_fail += 1
        suite.set("tests", str(len(pair)))
        suite.set("failures", str(n_fail))
        suite.set("errors", "0")
        suite.set("skipped", str(n_skip))
        total, failures, skipped = total + len(pair), failures + n_fail, skipped + n_skip
    root.set("tests", str(total))
    root.set("failures", str(failures))
    root.set("errors", "0")
    root.set("skipped", str(skipped))
    ET.indent(root)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, "unicode") + "\n"


def regression_summary(table: pd.DataFrame, reference: str, versions: dict | None = None,
                       campaign: str | None = None, folder: str = "") -> dict:  # fmt: skip
    """Return the summary of a regression: every check gates."""
    moved = _flag(table.moved)
    n, failed = len(table), int(moved.sum())
    worst = table[moved].iloc[0] if failed else None
    text = f"PASS: {n} of {n} regression checks within tolerance"
    if worst is not None:
        text = (f"FAIL: {failed} of {n} regression checks left their tolerance; first "
                f"{worst.engine} {worst.quantity} at {worst.case}"
                + (f" ({worst.why})" if worst.why else ""))  # fmt: skip
    by_engine = []
    for engine, sub in table.groupby("engine", sort=False):
        m = _flag(sub.moved)
        by_engine.append({"engine": engine, "checks": len(sub), "moved": int(m.sum())})
    return {
        "schema": SCHEMA, "kind": "regress", "verdict": "fail" if failed else "pass",
        "line": text, "campaign": campaign, "folder": folder, "reference": reference,
        "counts": {"checks": n, "gating": n, "gating_passed": n - failed,
                   "gating_failed": failed},
        "engines": by_engine,
        "failures": [{k: _plain(r.get(k)) for k in table.columns}
                     for _, r in table[moved].iterrows()],
        "versions": versions or {},
    }  # fmt: skip


def regression_junit(table: pd.DataFrame, name: str) -> str:
    """JUnit XML of a regression table: a testsuite per engine, a testcase per check."""
    root = ET.Element("testsuites", name=f"beadcol regress {name}")
    for engine, sub in table.groupby("engine", sort=False):
        suite = ET.SubElement(root, "testsuite", name=str(engine), tests=str(len(sub)),
                              errors="0", skipped="0")  # fmt: skip
        failures = 0
        for _, r in sub.iterrows():
            case = ET.SubElement(suite, "testcase", classname=f"{name}.{engine}",
                                 name=f"{r.case} {r.quantity}", time="0")  # fmt: skip
            if flag(r.moved):
                text = (
                    f"baseline {r.baseline!r}, now {r.now!r}, difference {r.difference!r} "
                    f"(rtol {r.rtol!r}, atol {r.atol!r})" + (f": {r.why}" if r.why else "")
                )
                ET.SubElement(case, "failure", message=text, type="moved").text = text
                failures += 1
        suite.set("failures", str(failures))
    ET.indent(root)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, "unicode") + "\n"


def write(folder: Path, data: dict, xml: str) -> list[Path]:
    """Write summary.json and junit.xml into folder (atomically); the paths."""
    out = [folder / "summary.json", folder / "junit.xml"]
    atomic_write_text(out[0], json.dumps(data, indent=2, allow_nan=False) + "\n")
    atomic_write_text(out[1], xml)
    return out

"""Regression against a LAMMPS baseline: rerun a campaign, compare with stored values.

The baseline CSV holds, per case and engine, the LAMMPS values of that case (the
reference), the LAMMPS version that made them, and per-column tolerances for that engine:
``|now - baseline| <= atol + rtol |baseline|``. So LAMMPS is held to its own earlier
values and the native solver to LAMMPS'.
"""

from __future__ import annotations

import math

import pandas as pd

REFERENCE = "lammps"
CHECKED = ("reciprocal_response", "response_phase")
# default tolerances (rtol, atol) per engine for a new baseline
DEFAULT_TOLERANCES = {
    "lammps": {"reciprocal_response": (1e-12, 0.0), "response_phase": (0.0, 1e-12)},
    "native": {"reciprocal_response": (1e-8, 0.0), "response_phase": (0.0, 1e-8)},
}


def make_baseline(rows: list[dict]) -> pd.DataFrame:
    """A baseline from a campaign run: the LAMMPS values of each case, for each engine."""
    frame = pd.DataFrame(rows)
    ref = frame[frame.engine == REFERENCE].set_index("case")
    out = []
    for _, row in frame.iterrows():
        if row.case not in ref.index or row.engine not in DEFAULT_TOLERANCES:
            continue
        base = ref.loc[row.case]
        if base.status != "ok":
            raise ValueError(f"case {row.case}: LAMMPS failed, no baseline: {base.message}")
        entry = {"case": row.case, "engine": row.engine, "scene_id": row.scene_id,
                 "lammps_version": base.lammps_version,
                 "separated": bool(base.separated)}  # fmt: skip
        for col in CHECKED:
            rtol, atol = DEFAULT_TOLERANCES[row.engine][col]
            entry.update({col: base[col], f"{col}_rtol": rtol, f"{col}_atol": atol})
        out.append(entry)
    return pd.DataFrame(out)


def compare(baseline: pd.DataFrame, rows: list[dict]) -> pd.DataFrame:
    """One line per baseline entry and checked quantity: baseline, now, moved or not."""
    now = {(r["case"], r["engine"]): r for r in rows}
    out = []
    for _, base in baseline.iterrows():
        row = now.get((base.case, base.engine))
        checks = [(col, base[col], base[f"{col}_rtol"], base[f"{col}_atol"]) for col in CHECKED]
        checks.append(("separated", bool(base.separated), 0.0, 0.0))
        for col, ref, rtol, atol in checks:
            entry = {"case": base.case, "engine": base.engine, "quantity": col,
                     "baseline": ref, "rtol": rtol, "atol": atol}  # fmt: skip
            if row is None or row["status"] != "ok":
                reason = "missing" if row is None else f"failed: {row['message']}"
                entry.update(now=math.nan, difference=math.nan, moved=True, why=reason)
            else:
                value = row[col]
                diff = float(value != ref) if col == "separated" else abs(value - ref)
                moved = not diff <= atol + rtol * abs(ref)
                why = "scene changed" if row["scene_id"] != base.scene_id else ""
                entry.update(now=value, difference=diff, moved=moved, why=why)
            out.append(entry)
    return pd.DataFrame(out)

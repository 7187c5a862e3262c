"""Regression against a baseline: rerun a campaign, compare with the stored values.

The baseline CSV holds, per case and engine, the values of the campaign's reference
engine on that case (an external code, say LAMMPS), the reference's name and version, and
per-column tolerances for that engine: ``|now - baseline| <= atol + rtol |baseline|``.
So the reference is held to its own earlier values and its round-off twins (same model and
scheme) to the reference's.
"""

from __future__ import annotations

import math

import pandas as pd

from beadcol.harness import engines
from beadcol.harness.engines.tolerance import REGRESSION_SELF, REGRESSION_TWIN, TOLERANCES, relation
from beadcol.harness.reader import InputError

CHECKED = ("reciprocal_response", "response_phase")
# Columns a baseline must have (beyond the checked values and their tolerances).
REQUIRED = ("case", "engine", "scene_id", "separated")


def reference_of(campaign_engines: list[str], reference: str | None = None) -> str:
    """Return the reference engine: the one named, else the campaign's only external one."""
    if reference is not None:
        if reference not in campaign_engines:
            raise InputError(f"--reference: {reference!r} is not an engine of the campaign")
        return reference
    external = [e for e in campaign_engines if engines.get(e).external]
    if len(external) != 1:
        raise InputError(
            "--reference: name the reference engine (the campaign has "
            f"{len(external)} external engines: {', '.join(external) or 'none'})"
        )
    return external[0]


def tolerances(engine: str, reference: str) -> dict[str, tuple[float, float]]:
    """Return (rtol, atol) per checked column of an engine held to the reference's values."""
    if engine == reference:
        tol = REGRESSION_SELF
    else:
        a, b = (engines.get(e) for e in (engine, reference))
        rel = relation(*({"model": e.model, "scheme": e.scheme} for e in (a, b)))
        tol = REGRESSION_TWIN if rel == "round-off" else TOLERANCES[rel][0]
    return {"reciprocal_response": (tol, 0.0), "response_phase": (0.0, tol)}


def make_baseline(rows: list[dict], reference: str) -> pd.DataFrame:
    """Make a baseline from a campaign run: the reference's values of each case and engine."""
    frame = pd.DataFrame(rows)
    ref = frame[frame.engine == reference].set_index("case")
    out = []
    for _, row in frame.iterrows():
        if row.case not in ref.index:
            continue
        base = ref.loc[row.case]
        if base.status != "ok":
            raise ValueError(f"case {row.case}: {reference} failed, no baseline: {base.message}")
        entry = {"case": row.case, "engine": row.engine, "scene_id": row.scene_id,
                 "reference_engine": reference, "reference_version": base.engine_version,
                 "separated": bool(base.separated)}  # fmt: skip
        for col, (rtol, atol) in tolerances(row.engine, reference).items():
            entry.update({col: base[col], f"{col}_rtol": rtol, f"{col}_atol": atol})
        out.append(entry)
    return pd.DataFrame(out)


def read_baseline(path, source: str) -> pd.DataFrame:
    """Read a baseline CSV and check it before anything runs (InputError naming the file)."""
    try:
        baseline = pd.read_csv(path, dtype={"scene_id": str})  # "1234e567..." is no number
    except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as err:
        raise InputError(f"{source}: cannot read the baseline: {err}") from None
    need = [*REQUIRED, "reference_engine", "reference_version"]
    need += [f"{c}{s}" for c in CHECKED for s in ("", "_rtol", "_atol")]
    missing = [c for c in need if c not in baseline.columns]
    if missing:
        raise InputError(f"{source}: not a baseline (missing columns {', '.join(missing)})")
    if baseline.empty:
        raise InputError(f"{source}: not a baseline (no rows)")
    for col in need[len(REQUIRED) + 2 :]:
        if not pd.api.types.is_numeric_dtype(baseline[col]):
            raise InputError(f"{source}: column {col}: not numbers")
    flags = baseline.separated.astype(str).str.lower()
    if not flags.isin(["true", "false"]).all():
        raise InputError(f"{source}: column separated: not True or False everywhere")
    baseline["separated"] = flags == "true"
    return baseline


def compare(baseline: pd.DataFrame, rows: list[dict], against: str | None = None) -> pd.DataFrame:
    """Compare: one line per baseline entry and quantity: baseline, now, moved or not.

    against: an engine whose rows stand for the baseline's reference engine (another build
    of the same code, checked against the reference's values). The lines name the engine
    that ran: ``against`` on the reference's entries, each entry's own engine otherwise.
    """
    reference = str(baseline.reference_engine.iloc[0])
    now = {(r["case"], reference if r["engine"] == against else r["engine"]): r for r in rows}
    out = []
    for _, base in baseline.iterrows():
        row = now.get((base.case, base.engine))
        ran = against if against and base.engine == reference else base.engine
        checks = [(col, base[col], base[f"{col}_rtol"], base[f"{col}_atol"]) for col in CHECKED]
        checks.append(("separated", bool(base.separated), 0.0, 0.0))
        for col, ref, rtol, atol in checks:
            entry = {"case": base.case, "engine": ran, "quantity": col,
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

"""``beadcol check DIR``: verify a campaign folder without changing it.

Every case of the campaign present once and valid (the store's own verification), no
case files of other cases, the rows of one set of versions, ``results.csv`` made from
exactly those case files, and the report's tables (when present) from that results.csv.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pandas as pd

from beadcol.campaigns.campaign import load_campaign
from beadcol.campaigns.store import Store
from beadcol.report.tables import agreement_table, read_results
from beadcol.scene import SceneError

COMPARED = ("status", "reciprocal_response", "response_phase", "separated")


def check_folder(folder: Path, campaign_file: Path | None = None) -> tuple[list[str], str]:
    """Return the problems found (one line each) and a summary line."""
    recorded = campaign_file or folder / "campaign.toml"
    if not recorded.is_file():
        raise SceneError(f"{folder}: not a campaign folder (no campaign.toml)")
    campaign = load_campaign(recorded)
    store = Store(folder)
    problems: list[str] = []
    rows: dict[str, dict] = {}
    expected = {c.key: c for c in campaign.cases}
    for key, case in expected.items():
        path = store.cases / f"{key}.json"
        if not path.exists():
            problems.append(f"case {case.label} ({case.engine}): missing ({path.name})")
            continue
        why = store.verify(path, case)
        if why:
            problems.append(f"case {case.label} ({case.engine}): {path.name}: {why}")
        else:
            rows[key] = json.loads(path.read_bytes().decode("utf-8"))
    for path in sorted(store.cases.glob("*.json")):
        if path.stem not in expected:
            problems.append(f"{path.name}: not a case of this campaign")
    made_with = {(r["engine"], r["versions"], r["engine_version"]) for r in rows.values()}
    by_engine: dict[str, set] = {}
    for engine, packages, version in made_with:
        by_engine.setdefault(engine, set()).add((packages, version))
    for engine, sets in sorted(by_engine.items()):
        if len(sets) > 1:
            problems.append(f"{engine} rows were made with {len(sets)} sets of versions: "
                            + "; ".join(f"{v} {p}" for p, v in sorted(sets)))  # fmt: skip
    problems += _results_problems(folder / "results.csv", rows)
    problems += _report_problems(folder)
    summary = f"{folder}: {len(expected)} cases, {len(rows)} present and valid; " + (
        "no problems" if not problems else f"{len(problems)} problems"
    )
    return problems, summary


def _results_problems(path: Path, rows: dict[str, dict]) -> list[str]:
    if not path.exists():
        return [f"{path.name}: missing (rerun beadcol sweep on this folder to write it)"]
    try:
        table = pd.read_csv(path)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as err:
        return [f"{path.name}: unreadable: {err}"]
    if "case_key" not in table.columns:
        return [f"{path.name}: no case_key column"]
    out = []
    counts = table.case_key.value_counts()
    out += [f"{path.name}: case {k} appears {n} times" for k, n in counts.items() if n > 1]
    out += [f"{path.name}: case {k} is not in cases/" for k in counts.index if k not in rows]
    out += [f"{path.name}: case {k} is missing" for k in rows if k not in counts.index]
    for _, line in table.drop_duplicates("case_key").iterrows():
        row = rows.get(line.case_key)
        if row is None:
            continue
        for column in COMPARED:
            if not _equal(line[column], row[column]):
                out.append(f"{path.name}: case {line.case_key}: {column} is {line[column]!r}, "
                           f"its case file says {row[column]!r}")  # fmt: skip
    return out


def _equal(a, b) -> bool:
    if isinstance(b, bool) or isinstance(a, bool | str) or isinstance(b, str):
        return str(a) == str(b) or (pd.isna(a) and b in ("", None))
    a, b = float(a), float(b)
    return a == b or (math.isnan(a) and math.isnan(b))


def _report_problems(folder: Path) -> list[str]:
    made = folder / "agreement.csv"
    if not made.exists() or not (folder / "results.csv").exists():
        return []
    try:
        fresh = agreement_table(read_results(folder / "results.csv"))
        stored = pd.read_csv(made)
    except (SceneError, pd.errors.ParserError, pd.errors.EmptyDataError) as err:
        return [f"agreement.csv: cannot be compared: {err}"]
    keys = ["scene_id", "engine_a", "engine_b"]
    a = fresh[[*keys, "relative_difference"]].astype(str).sort_values(keys)
    b = stored.reindex(columns=[*keys, "relative_difference"]).astype(str).sort_values(keys)
    same = len(a) == len(b) and (a.to_numpy() == b.to_numpy()).all()
    return [] if same else ["agreement.csv: not made from results.csv (rerun beadcol report)"]

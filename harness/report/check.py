"""``beadcol check DIR``: verify a campaign folder without changing it.

Every case of the campaign present once and valid (the store's own verification), no
case files of other cases, the rows of one set of versions, ``results.csv`` made from
exactly those case files, and the report's tables (when present) from that results.csv.

The digests catch accidents, not a person who edits a number and recomputes its digest:
``--rerun K`` (``rerun``) runs K of the cases again in a temporary folder and compares
the fresh rows with the stored ones, bit for bit for beadcol's own engines, at round-off
for external codes.
"""

from __future__ import annotations

import math
import random
import secrets
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path

import pandas as pd

from beadcol.harness import engines
from beadcol.harness.campaigns.campaign import Campaign, load_campaign
from beadcol.harness.campaigns.store import Store, read_versions, safe
from beadcol.harness.engines.external import ExternalCode
from beadcol.harness.engines.tolerance import phase_tolerance
from beadcol.harness.reader import InputError
from beadcol.harness.report.agreement import tolerance
from beadcol.harness.report.tables import agreement_table, read_results

COMPARED = ("status", "reciprocal_response", "response_phase", "separated")
# What a rerun does not compare: how, where and when a row was made, not what it computed
# (and every column ending in "_s": run times).
CIRCUMSTANCES = frozenset({"digest", "wall_time_s", "versions", "engine_version", "source"})


def check_folder(folder: Path, campaign_file: Path | None = None, rerun: int = 0,
                 seed: int | None = None, named: Sequence[str] = (),
                 say: Callable[[str], None] = print) -> tuple[list[str], str]:  # fmt: skip
    """Return the problems found (one line each) and a summary line.

    rerun, seed, named: rerun that many cases (at least the named ones, by key; the others
    chosen at random with seed, drawn when None) and compare them with their rows; say
    receives a line per rerun case as it ends.
    """
    safe(folder)  # a symbolic link or a FIFO where a file is read: refused before any read
    recorded = campaign_file or folder / "campaign.toml"
    if not recorded.is_file():
        raise InputError(f"{folder}: not a campaign folder (no campaign.toml)")
    campaign = load_campaign(recorded)
    store = Store(folder)
    problems: list[str] = []
    rows: dict[str, dict] = {}
    expected = {c.key: c for c in campaign.cases}
    for key in named:
        if key not in expected:
            raise InputError(f"--case {key}: not a case of this campaign (its keys are the names "
                             f"of {store.cases}/KEY.json)")  # fmt: skip
    for key, case in expected.items():
        path = store.cases / f"{key}.json"
        if not path.exists() and not path.is_symlink():
            problems.append(f"case {case.label} ({case.engine}): missing ({path.name})")
            continue
        why, row = store.verified(path, case)
        if why:
            problems.append(f"case {case.label} ({case.engine}): {path.name}: {why}")
        else:
            rows[key] = row
    for path in sorted(store.cases.glob("*.json")):
        if path.stem not in expected:
            problems.append(f"{path.name}: not a case of this campaign")
    if (folder / "versions.json").exists():
        try:
            problems += _recorded_problems(read_versions(folder / "versions.json"), rows)
        except InputError as err:
            problems.append(str(err))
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
    reran = ""
    if rerun or named:
        chosen, seed = choose([k for k in expected if k in rows], rerun, seed, named)
        say(_chosen_line(folder, chosen, len(rows), named, seed))
        found, differ = rerun_problems(campaign, rows, chosen, say)
        problems += found
        reran = f"{len(chosen)} rerun, {differ} differ; "
    summary = f"{folder}: {len(expected)} cases, {len(rows)} present and valid; {reran}" + (
        "no problems (the folder, not the verdict: beadcol report)" if not problems
        else f"{len(problems)} problems"
    )  # fmt: skip
    return problems, summary


def choose(valid: list[str], count: int, seed: int | None,
           named: Sequence[str] = ()) -> tuple[list[str], int | None]:  # fmt: skip
    """Return the cases to rerun and the seed: the named valid ones, then random others.

    count: how many in all (at least the named); the others are ``random.Random(seed)``'s
    sample of the valid cases in campaign order (a seed drawn when None), so a seed repeats
    the choice on the same folder.
    """
    chosen = [k for k in dict.fromkeys(named) if k in valid]
    rest = [k for k in valid if k not in chosen]
    more = min(max(count - len(chosen), 0), len(rest))
    if not more:
        return chosen, seed
    seed = secrets.randbelow(2**32) if seed is None else seed
    return chosen + random.Random(seed).sample(rest, more), seed


def _chosen_line(folder: Path, chosen: list[str], valid: int, named: Sequence[str],
                 seed: int | None) -> str:  # fmt: skip
    parts = []
    mine = [k for k in dict.fromkeys(named) if k in chosen]
    if mine:
        parts.append(f"{len(mine)} named with --case")
    if len(chosen) > len(mine):
        parts.append(f"{len(chosen) - len(mine)} chosen at random with --seed {seed} (give "
                     "it to choose them again)")  # fmt: skip
    lost = [k for k in dict.fromkeys(named) if k not in chosen]
    if lost:
        parts.append(f"not {', '.join(lost)} (not present and valid)")
    return (f"rerun: {len(chosen)} of the {valid} valid cases of {folder}, in a temporary "
            f"folder: {'; '.join(parts) or 'none'}")  # fmt: skip


def rerun_problems(campaign: Campaign, rows: dict[str, dict], chosen: list[str],
                   say: Callable[[str], None] = print) -> tuple[list[str], int]:  # fmt: skip
    """Rerun the chosen cases in a temporary folder; return the differences, how many differ.

    One line per difference of a fresh row from its stored one. Each case runs as a sweep
    runs it (``sweep.run_case``) and is stored as ``Store.put`` stores it; ``differences``
    says what is compared.
    """
    from beadcol.harness.campaigns.sweep import run_case

    specs = {c.key: c for c in campaign.cases}
    problems, differ = [], 0
    with tempfile.TemporaryDirectory(prefix="beadcol-rerun-") as tmp:
        scratch = Store(tmp)
        for i, key in enumerate(chosen, 1):
            spec, stored = specs[key], rows[key]
            fresh = scratch.put(key, run_case(spec, str(Path(tmp) / "runs")))
            cls = engines.get(spec.engine)
            exact = bitwise(cls)
            found = differences(stored, fresh, exact)
            where = f"case {spec.label} ({cls.name}) {key}.json: rerun"
            how = "bit for bit" if exact else "at round-off"
            other = _other_versions(stored, fresh)
            problems += [f"{where}: {line} ({how} due{other})" for line in found]
            differ += bool(found)
            compared = len([c for c in fresh if _compared(c)])
            verdict = (f"{len(found)} difference{'s' * (len(found) > 1)}" if found
                       else f"the same, {how} ({compared} columns)")  # fmt: skip
            say(f"rerun {i} of {len(chosen)}: case {spec.label} ({cls.name}): {verdict}")
    return problems, differ


def bitwise(cls) -> bool:
    """Whether a rerun must give an engine's row bit for bit: beadcol's own engines do.

    External codes (``ExternalCode``: LAMMPS, LIGGGHTS, Kratos, Yade, executables) and
    plug-in engines are held to the round-off tolerance of the pair instead.
    """
    return cls.__module__.startswith("beadcol.") and not issubclass(cls, ExternalCode)


def _compared(column: str) -> bool:
    return column not in CIRCUMSTANCES and not column.endswith("_s")


def differences(stored: dict, fresh: dict, exact: bool) -> list[str]:
    """Return how a stored row differs from a fresh one of its case, one line each.

    Columns the stored row has and the engine did not make (or lacks), then every column
    but ``CIRCUMSTANCES`` and run times (``*_s``): exact (the same type and, for floats,
    the same bits) when exact, else numbers within the round-off tolerance of the pair
    (``report.agreement.tolerance``: R^-1 relative, the phase by ``phase_tolerance``,
    other numbers relative) and everything else but ``message`` equal.
    """
    out = [f"column {c} is not one the engine makes (stored {stored[c]!r})"
           for c in sorted(stored.keys() - fresh.keys() - {"digest"})]  # fmt: skip
    out += [f"column {c} is missing (rerun {fresh[c]!r})"
            for c in sorted(fresh.keys() - stored.keys())]  # fmt: skip
    rtol, atol, _ = (0.0, 0.0, "") if exact else tolerance(stored, fresh)
    for column in fresh:
        if column not in stored or not _compared(column):
            continue
        a, b = stored[column], fresh[column]
        if _same(a, b) or not exact and (column == "message" or _within(column, a, b, rtol, atol,
                                                                        stored)):  # fmt: skip
            continue
        out.append(f"{column}: stored {a!r}, rerun {b!r}")
    return out


def _same(a, b) -> bool:
    """Equal values of one type; floats bit for bit (-0.0 is not 0.0; NaN is NaN)."""
    if type(a) is not type(b):
        return False
    return repr(a) == repr(b) if isinstance(a, float) else a == b


def _within(column: str, a, b, rtol: float, atol: float, stored: dict) -> bool:
    numbers = all(isinstance(x, int | float) and not isinstance(x, bool) for x in (a, b))
    if not (numbers and math.isfinite(a) and math.isfinite(b)):
        return False
    if column == "response_phase":
        allowed = phase_tolerance(rtol, atol, float(stored.get("reciprocal_response", math.nan)))
    elif column == "reciprocal_response":
        allowed = atol + rtol * abs(a)
    else:
        allowed = atol + rtol * max(abs(a), abs(b))
    return abs(a - b) <= allowed


def _other_versions(stored: dict, fresh: dict) -> str:
    """'' when both rows were made with the same versions, else what differs, to say so."""
    moved = [c for c in ("engine_version", "versions") if stored.get(c) != fresh.get(c)]
    return f"; the stored row was made with another {' and '.join(moved)}" if moved else ""


def _recorded_problems(made: dict, rows: dict[str, dict]) -> list[str]:
    """versions.json against the rows: each engine's recorded version and command.

    The rows are right (each was made by the process that probed its code); versions.json
    is what the main process found, once per set (the first, then each of ``later``).
    """
    sets = [made, *made.get("later", [])]
    out = []
    for engine in sorted({r["engine"] for r in rows.values()}):
        versions = {str(r["engine_version"]) for r in rows.values() if r["engine"] == engine}
        recorded = [s[f"engine {engine}"] for s in sets if f"engine {engine}" in s]
        if recorded and not versions & set(recorded):
            out.append(f"versions.json says engine {engine} is {' / '.join(recorded)!r}, its "
                       f"rows were made with {', '.join(sorted(versions))!r}")  # fmt: skip
        commands = {str(r.get("engine_command", "")) for r in rows.values()
                    if r["engine"] == engine} - {""}  # fmt: skip
        if len(commands) > 1:
            out.append(f"{engine} rows were made by {len(commands)} commands: "
                       + "; ".join(sorted(commands)))  # fmt: skip
        listed = {s[f"engine {engine} command"] for s in sets if f"engine {engine} command" in s}
        if commands and listed and not commands & listed:
            out.append(f"versions.json says engine {engine} runs {' / '.join(sorted(listed))}, "
                       f"its rows were made by {', '.join(sorted(commands))}")  # fmt: skip
    return out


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
    except (InputError, pd.errors.ParserError, pd.errors.EmptyDataError) as err:
        return [f"agreement.csv: cannot be compared: {err}"]
    keys = ["scene_id", "engine_a", "engine_b"]
    a = fresh[[*keys, "relative_difference"]].astype(str).sort_values(keys)
    b = stored.reindex(columns=[*keys, "relative_difference"]).astype(str).sort_values(keys)
    same = len(a) == len(b) and (a.to_numpy() == b.to_numpy()).all()
    return [] if same else ["agreement.csv: not made from results.csv (rerun beadcol report)"]

"""Fuzzing the command line against the rule users rely on.

Every input ends with exit 0 or 1 and well-formed rows, or with exit 2, exactly one line on
stderr, no traceback and nothing written; and within a time limit.

Generated inputs (hypothesis): scene files (the shipped scenes, shrunk to a few beads and
periods, then mutated: keys dropped, unknown keys and sections, wrong types, extreme numbers,
both forms of a quantity), ``--set`` overrides (garbage included), campaign files (axes,
[only], [onset], [set], names with path characters, duplicate axes, both forms of a quantity),
results folders for ``beadcol report``, baselines for ``beadcol regress`` and command-line
options. Known hostile inputs are listed in ``KNOWN`` (one test each).

Every call goes through ``invoke`` (``fuzz_judge.py``; the strategies are in
``fuzz_strategies.py``): the CLI in-process, stdout and stderr captured at the Python and the
file-descriptor level, a temporary working folder, a time limit. Beyond the
rule, a few checks of the results themselves (each says so in its message): an ``ok`` row
has a finite positive R^-1 measured over at least one drive period, ``drive.phase`` is taken
modulo 2 pi, a row agrees with its campaign coordinates, and some campaign inputs that are
silently ignored or merged today must be refused.

Size: 250 scene files, 250 ``--set`` command lines, 36 campaigns, 20 report folders, 20
regress baselines, 25 option sets and 46 known inputs: 647 inputs, about 80 s on two cores
when every example runs (code that keeps the rule, or ``BEADCOL_FUZZ_COLLECT=1``); the
session prints the counts per test. On code that breaks the rule each hypothesis test stops
at its first violation (no shrinking: the message shows the input in full).

Environment (for runs by hand):

- ``BEADCOL_FUZZ_SCALE=k``: every ``max_examples`` times k;
- ``BEADCOL_FUZZ_COLLECT=1``: record every input that breaks the rule instead of stopping at
  the first one; each test then fails at its end with the list (counts in the summary);
- ``BEADCOL_FUZZ_LIMIT=s``: the time limit per input (default 10 s);
- ``BEADCOL_FUZZ_LOG=file``: append each violation to that file as one JSON line.
"""

from __future__ import annotations

import contextlib
import copy
import csv
import io
import math
import shutil
import sys
import tempfile
import time
import tomllib
from pathlib import Path

import pytest
from conftest import CONTRACT_COLUMNS, to_toml, toml_value
from fuzz_judge import (
    BASELINE_COLUMNS,
    BASES,
    COST_KEYS,
    ENGINES,
    FAST_ENGINES,
    FORMS,
    KEYS,
    LIMIT,
    REGRESSION_COLUMNS,
    REPORT_COLUMNS,
    SCALE,
    STATS,
    Input,
    _describe,
    _entry,
    _raise_collected,
    _read_rows,
    invoke,
    row_problems,
    run_input,
    violation,
)
from fuzz_strategies import (
    TEXT,
    any_value,
    costly,
    engines_for,
    must_refuse_scene,
    mutated_scene,
    phase_problem,
    rare,
    shrunk,
    small_scene,
    timing_of,
    value_for,
)
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st


@pytest.fixture(scope="session", autouse=True)
def fuzz_summary(request):
    """Warm the numba caches once (outside any time limit); print the counts at the end.

    Every base, damped and not: each contact law compiles its own kernel (several seconds on
    a cold cache), which must not count against an input's time limit.
    """
    folder = Path(tempfile.mkdtemp(prefix="beadcol_fuzz_warm_"))
    for name in BASES:
        for damped in (True, False):
            scene = shrunk(name, 2, 1, 1)
            column = scene["column"]
            if not damped:  # the material form's damping is alpha, the continuum form's b
                column.pop("beta", None)
                column["alpha" if "alpha" in column else "b"] = 0.0
            (folder / "s.toml").write_text(to_toml(scene))
            argv = ["run", "s.toml", "--engine", "native", "--engine", "linear"]
            code, _, stderr = invoke(argv, folder, limit=600)
            assert code == 0, (name, damped, stderr)
    shutil.rmtree(folder, ignore_errors=True)
    start = time.perf_counter()
    yield STATS
    if _STORE:
        shutil.rmtree(_STORE["folder"], ignore_errors=True)
    lines = [f"beadcol fuzz: {time.perf_counter() - start:.0f} s, time limit {LIMIT:g} s/input"]
    total = bad = 0
    for name, entry in STATS.items():
        total += entry["inputs"]
        bad += len(entry["violations"])
        codes = ", ".join(f"{k}: {v}" for k, v in sorted(entry["codes"].items(), key=str))
        lines.append(
            f"  {name:22} {entry['inputs']:5} inputs ({codes}), "
            f"{len(entry['violations'])} broke the rule"
        )
    lines.append(f"  {'total':22} {total:5} inputs, {bad} broke the rule")
    capture = request.config.pluginmanager.get_plugin("capturemanager")
    with capture.global_and_fixture_disabled() if capture else contextlib.nullcontext():
        print("\n" + "\n".join(lines), file=sys.stderr)


# --- 1. scene files -------------------------------------------------------------------------

SETTINGS = dict(
    deadline=None,
    database=None,
    phases=[Phase.generate],
    derandomize=False,
    suppress_health_check=list(HealthCheck),
)


def examples(n: int) -> int:
    return max(1, int(n * SCALE))


@st.composite
def scene_inputs(draw):
    scene, notes = draw(mutated_scene())
    engines = engines_for(draw, notes)
    command = draw(st.sampled_from(["run"] * 19 + ["compare"])) if not notes["costly"] else "run"
    text = to_toml(scene)
    if command == "compare":
        engines = list(ENGINES)
        argv = ["compare", "s.toml", *sum((["--engine", e] for e in engines), []), "--out", "cmp"]
        results = ["cmp/results.csv"]
    else:
        out = draw(st.sampled_from(["r.csv", None, "sub/dir/r.csv"]))
        argv = ["run", "s.toml", *sum((["--engine", e] for e in engines), [])]
        if rare(draw, 3):
            argv += ["--engine", draw(st.sampled_from(["nativ", "LAMMPS", "", "bessel "]))]
            engines = None
        argv += ["--out", out] if out else []
        results = [out or "s_results.csv"]
    return scene, notes, text, argv, results, engines


@settings(max_examples=examples(250), **SETTINGS)
@given(scene_inputs())
def _scene_files(case):
    scene, notes, text, argv, results, engines = case
    response = scene.get("measure", {}) if isinstance(scene.get("measure"), dict) else {}
    measured = response.get("response", True) is not False
    column = scene.get("column") if isinstance(scene.get("column"), dict) else {}
    n_beads = column.get("n_beads")
    n_beads = n_beads if isinstance(n_beads, int) and not isinstance(n_beads, bool) else None
    inp = Input(
        argv,
        {"s.toml": text},
        results,
        refuse=must_refuse_scene(scene) or ("unknown engine" if engines is None else ""),
    )
    state = {}

    def rows(found, code):
        state["rows"] = found
        return row_problems(
            found,
            code,
            engines=engines,
            response=measured,
            timing=timing_of(scene),
            n_beads=n_beads,
        )

    inp.rows = rows
    code, *_ = run_input(inp, "scene files")
    if state.get("rows") and notes["touched"] <= {"drive.phase"} and argv[0] == "run":
        problem = phase_problem(scene, engines or [], code, state["rows"])
        if problem:
            violation("scene files", problem + "\n" + _describe(inp, Path("?"), code, "", ""))


def test_scene_files():
    _scene_files()
    _raise_collected("scene files")


# --- 2. --set overrides ---------------------------------------------------------------------

SET_KEYS = [f"{s}.{k}" for s in KEYS for k in KEYS[s]]


@st.composite
def override(draw, scene: dict) -> str:
    kind = draw(st.sampled_from(["value"] * 8 + ["garbage_value", "garbage_key", "shape"]))
    present = [f"{s}.{k}" for s, table in scene.items() for k in table]
    key = draw(st.sampled_from(present if draw(st.integers(0, 9)) < 7 else SET_KEYS))
    if kind == "value":
        section, _, name = key.partition(".")
        value = any_value(draw, key, scene.get(section, {}).get(name))
        raw = toml_value(value) if not isinstance(value, str) or draw(st.booleans()) else value
        return f"{key}={raw}"
    if kind == "garbage_value":
        return f"{key}={draw(TEXT)}"
    if kind == "garbage_key":
        key = draw(TEXT | st.sampled_from(["column", "x.y", "run.pe\nriods"]))
        return f"{key}=1"
    return draw(
        st.sampled_from(
            [
                key,
                "=",
                f"{key}==2",
                f" {key} = 2 ",
                f"{key}=[1,2",
                f"{key}=2\nx = 3",
                f".{key}=1",
                f"{key}.x=1",
                f"{key}={{a = 1}}",
                f"{key}=1979-05-27",
                f'{key}=""',
                f"{key}=1_000",
            ]
        )
    )


def parse_set(text: str):
    """(dotted key, value) as the --set promise reads it (a TOML value, else a bare word)."""
    path, sep, raw = text.partition("=")
    section, dot, key = path.strip().partition(".")
    if not sep or not dot or not section or not key:
        return None, None
    try:
        value = tomllib.loads(f"v = {raw.strip()}")
        if list(value) != ["v"]:
            return f"{section}.{key.strip()}", ("not one value", raw)
        value = value["v"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()
    return f"{section}.{key.strip()}", value


@st.composite
def set_inputs(draw):
    _, scene = draw(small_scene())
    sets = [draw(override(scene)) for _ in range(draw(st.sampled_from([1, 1, 2, 3])))]
    effective = copy.deepcopy(scene)
    refuse, costly_run, final, set_keys = "", False, [], set()
    for text in sets:
        key, value = parse_set(text)
        is_int = isinstance(value, int) and not isinstance(value, bool)
        if key == "column.n_beads" and is_int and 6 < value < 10**12:
            text, value = "column.n_beads=3", 3  # an accepted 1e8-bead column is not cheap
        final.append(text)
        if key is None:
            refuse = refuse or f"--set {text!r} is not section.key=value"
            continue
        if isinstance(value, tuple):
            refuse = refuse or f"--set {text!r} holds more than one TOML value"
            continue
        section, _, name = key.partition(".")
        if section not in KEYS or name not in KEYS[section]:
            refuse = refuse or f"unknown key {key!r}"
            continue
        base = effective[section].get(name) if isinstance(effective.get(section), dict) else None
        costly_run |= costly(key, value, base)
        table = effective.setdefault(section, {})
        for forms in FORMS:  # one form replaces the file's others; two --set forms: refused
            if name in forms:
                if any(f"{section}.{other}" in set_keys for other in forms if other != name):
                    refuse = refuse or f"--set gives two forms of one quantity ({key})"
                for other in forms:
                    table.pop(other, None)
        set_keys.add(key)
        table[name] = value
    sets = final
    refuse = refuse or must_refuse_scene(effective)
    engines = (
        draw(st.lists(st.sampled_from(FAST_ENGINES), min_size=1, max_size=2, unique=True))
        if costly_run
        else draw(
            st.lists(
                st.sampled_from(["native", "native", "linear", "bessel"]),
                min_size=1,
                max_size=2,
                unique=True,
            )
        )
    )
    return scene, effective, sets, engines, refuse


@settings(max_examples=examples(250), **SETTINGS)
@given(set_inputs())
def _set_overrides(case):
    scene, effective, sets, engines, refuse = case
    argv = ["run", "s.toml", *sum((["--engine", e] for e in engines), []), "--out", "r.csv"]
    argv += sum((["--set", s] for s in sets), [])
    measure = effective.get("measure", {})
    measured = not (isinstance(measure, dict) and measure.get("response", True) is False)
    inp = Input(argv, {"s.toml": to_toml(scene)}, ["r.csv"], refuse=refuse)
    inp.rows = lambda rows, code: row_problems(
        rows, code, engines=engines, response=measured, timing=timing_of(effective)
    )
    run_input(inp, "--set overrides")


def test_set_overrides():
    _set_overrides()
    _raise_collected("--set overrides")


# --- 3. campaign files ----------------------------------------------------------------------

AXIS_VALUES = {
    "drive.Omega": [0.5, 1.0, 1.5, 2.0],
    "drive.Gamma": [0.1, 0.2, 0.3],
    "drive.amplitude": [1e-6, 2e-6],
    "column.b": [0.0, 0.01, 0.03],
    "column.beta": [0.0, 5.0],
    "drive.kind": ["bead", "wall"],
    "column.n_beads": [1, 2, 3],
    "lammps.pair_style": ["granular", "gran/hertz/history"],
    "column.clip_attractive": [False, True],
    "drive.phase": [0.0, 1.0],
    "run.periods": [1, 2],
}
NAMES = ["c", "paper figure", "a/b", "..", "../x", "x/../../y", "/abs", "", "a\nb", "a\\b",
         "a\x00b", 5, ["c"], "ok-name_1"]  # fmt: skip


def unsafe_name(name) -> str:
    if not isinstance(name, str):
        return f"campaign.name {name!r} is not a string"
    if any(c in name for c in "/\\\n\x00") or name in (".", ".."):
        return f"campaign.name {name!r} is not a plain name (regress writes regress_NAME)"
    return ""


def _form_group(key: str) -> str:
    section, _, name = key.partition(".")
    for forms in FORMS:
        if name in forms:
            return f"{section}.{forms[0]}"
    return key


@st.composite
def axis(draw, notes, hostile: bool):
    keys = st.sampled_from(sorted(AXIS_VALUES))
    key = draw(keys | st.sampled_from(["drive", "x.y", "", 5]) if hostile else keys)
    table = {"key": key}
    grid = AXIS_VALUES.get(key, [1.0])
    forms = (
        ["values"] * 4 + ["range"] + (["hostile", "hostile_range", "garbage"] if hostile else [])
    )
    form = draw(st.sampled_from(forms))
    if form == "range" and not all(isinstance(v, float) and v > 0 for v in grid):
        form = "values"
    if form == "values":
        table["values"] = draw(
            st.lists(st.sampled_from(grid), min_size=1, max_size=3, unique_by=repr)
        )
    elif form == "range":
        table.update(start=min(grid), stop=max(grid), num=draw(st.integers(1, 3)))
        if draw(st.booleans()):
            table["spacing"] = draw(st.sampled_from(["log", "linear"]))
    elif form == "hostile":
        table["values"] = draw(
            st.lists(value_for(key if isinstance(key, str) else ""), min_size=1, max_size=2)
        )
        for value in table["values"]:
            notes["costly"] |= costly(key, value) if isinstance(key, str) else False
    elif form == "hostile_range":
        for name in ("start", "stop"):
            table[name] = draw(st.sampled_from([0, -1, 1e-300, 1e300, 1.0, 2.0, math.nan, "1"]))
        table["num"] = draw(st.sampled_from([0, -1, 1, 2, 1.5, True, "3", 10**15, 2**63 - 1]))
        if draw(st.booleans()):
            table["spacing"] = draw(st.sampled_from(["log", "linear", "geometric", 1]))
        notes["costly"] |= isinstance(key, str) and key in COST_KEYS
    else:
        table = draw(
            st.sampled_from(
                [
                    {"key": key, "values": []},
                    {"key": key},
                    {"key": key, "values": 1.0},
                    {"values": [1.0]},
                    {"key": key, "values": [1.0], "step": 1},
                ]
            )
        )
    return table


def _on_grid(value, values) -> bool:
    for v in values:
        if isinstance(value, bool) or isinstance(v, bool):
            if value is v:
                return True
        elif isinstance(value, int | float) and isinstance(v, int | float):
            if math.isclose(value, v, rel_tol=1e-9):
                return True
        elif value == v:
            return True
    return False


def _axis_grid(table: dict):
    if isinstance(table.get("values"), list):
        return table["values"]
    start, stop, num = table.get("start"), table.get("stop"), table.get("num")
    if all(isinstance(x, int | float) and not isinstance(x, bool) for x in (start, stop)) and (
        isinstance(num, int) and not isinstance(num, bool) and 1 <= num <= 3
    ):
        if num == 1:
            return [float(start)]
        if table.get("spacing") == "log" and start > 0 and stop > 0:
            ratio = (stop / start) ** (1 / (num - 1))
            return [start * ratio**i for i in range(num)]
        return [start + (stop - start) * i / (num - 1) for i in range(num)]
    return None


@st.composite
def campaign_inputs(draw):
    """A campaign on a shrunk scene: clean, with one silently ignored mistake, or hostile."""
    name, scene = draw(small_scene())
    scene["run"]["transient_periods"] = min(scene["run"]["transient_periods"], 1)
    level = draw(st.sampled_from(["clean", "clean", "mistake", "mistake", "hostile"]))
    hostile = level == "hostile"
    mistake = draw(st.sampled_from(MISTAKES)) if level == "mistake" else ""
    notes = {"refuse": [], "costly": False, "base": name}
    names = NAMES if hostile or mistake == "name" else ["c", "paper figure", "ok-name_1"]
    head = {"name": draw(st.sampled_from(names)), "scene": "scene.toml"}
    if hostile and rare(draw, 15):
        head["scene"] = draw(
            st.sampled_from(["missing.toml", "", ".", "scene.toml\n", "a\x00b", 5, ["scene.toml"]])
        )
    kinds = [None, None, "response", "onset"] + (["garbage"] if hostile else [])
    kind = draw(st.sampled_from(kinds))
    if mistake == "onset_key":
        kind = "onset"
    if kind is not None:
        head["kind"] = kind
    if hostile and rare(draw, 10):
        head["colour"] = "red"
    if rare(draw, 25):
        head["description"] = draw(TEXT)
    data = {"campaign": head}
    sets = {}
    for _ in range(draw(st.integers(0, 2))):
        key = draw(st.sampled_from(sorted(AXIS_VALUES) + ["run.transient_periods"]))
        if not hostile or draw(st.booleans()):
            value = draw(st.sampled_from(AXIS_VALUES.get(key, [1])))
        else:
            key = draw(st.sampled_from([key, "x.y", "drive"]))
            value = draw(value_for(key))
            notes["costly"] |= costly(key, value)
        sets[key] = value
    if mistake == "set_forms":  # both forms of one quantity in [set]
        sets["drive.Gamma"], sets["drive.amplitude"] = 0.2, 1e-6
    groups = [_form_group(k) for k in sets]
    if len(groups) != len(set(groups)):
        notes["refuse"].append("[set] gives two forms of one quantity")
    if sets:
        data["set"] = sets
    axes = [draw(axis(notes, hostile)) for _ in range(draw(st.integers(0, 3)))]
    if mistake in ("duplicate_axis", "spacing", "only_nothing") and not axes:
        axes = [draw(axis(notes, False))]
    if mistake == "duplicate_axis":
        other = copy.deepcopy(axes[0])
        if other.get("key") in ("drive.Gamma", "drive.amplitude") and draw(st.booleans()):
            swap = "drive.amplitude" if other["key"] == "drive.Gamma" else "drive.Gamma"
            other = {"key": swap, "values": AXIS_VALUES[swap][:1]}
        axes.append(other)
    if mistake == "spacing":
        axes[0] = {"key": axes[0]["key"], "values": _axis_grid(axes[0]) or [1.0]}
        axes[0]["spacing"] = draw(st.sampled_from(["log", "linear", "garbage"]))
        notes["refuse"].append("spacing given beside values")
    if axes:
        data["axis"] = axes
    keys = [a.get("key") for a in axes if isinstance(a, dict)]
    groups = [_form_group(k) for k in keys if isinstance(k, str)]
    if len(groups) != len(set(groups)):
        notes["refuse"].append("two axes over one quantity")
    engines = ["linear", "bessel"] if notes["costly"] else ["native", "linear", "bessel"]
    engines = draw(st.lists(st.sampled_from(engines), min_size=1, max_size=3, unique=True))
    if hostile and rare(draw, 15):
        head["engines"] = draw(st.sampled_from([[], "native", ["nope"], [1], ["native"] * 2]))
    else:
        head["engines"] = engines
    if axes and (mistake == "only_nothing" or rare(draw, 30)):
        engine = draw(st.sampled_from(engines + (["lammps"] if hostile else [])))
        subset = {}
        for a in axes[:2]:
            grid = _axis_grid(a) if isinstance(a, dict) else None
            if grid is None or not isinstance(a.get("key"), str):
                continue
            if mistake != "only_nothing" or subset:
                subset[a["key"]] = [grid[0]]
            else:
                subset[a["key"]] = [draw(st.sampled_from([7.0, "x", 99]))]
                if not any(_on_grid(v, grid) for v in subset[a["key"]]):
                    notes["refuse"].append(f"[only.{engine}] selects no grid point")
        data["only"] = {engine: subset}
    if kind == "onset" or mistake == "onset_table":
        onset = {}
        if draw(st.booleans()):
            good = [0.3, 0.1, 0.05]
            onset["tolerance"] = draw(st.sampled_from(good + ([0, 0.5, -1, "0.1", True]
                                                              if hostile else [])))  # fmt: skip
        if mistake == "onset_key":
            onset[draw(st.sampled_from(["tolerence", "Tolerance", "bracket"]))] = 0.2
            notes["refuse"].append("a misspelt key in [onset]")
        data["onset"] = onset
        if kind != "onset":
            notes["refuse"].append("[onset] in a campaign that is not an onset campaign")
    if kind == "onset" and any(
        _form_group(k) == "drive.amplitude" for k in keys if isinstance(k, str)
    ):
        notes["refuse"].append("an onset campaign with an axis over the amplitude it bisects")
    if hostile and rare(draw, 10):
        data["extra"] = {"x": 1}
    if unsafe_name(head["name"]):
        notes["refuse"].append(unsafe_name(head["name"]))
    return data, scene, notes


MISTAKES = ["name", "set_forms", "duplicate_axis", "spacing", "only_nothing", "onset_key",
            "onset_table"]  # fmt: skip


@settings(max_examples=examples(36), **SETTINGS)
@given(campaign_inputs())
def _campaign_files(case):
    data, scene, notes = case
    head = data["campaign"]
    onset = head.get("kind") == "onset"
    command = ["sweep", "c.toml", "--out", "out", "--workers", "1"]
    inp = Input(
        command,
        {"c.toml": to_toml(data), "scene.toml": to_toml(scene)},
        ["out/results.csv"],
        refuse="; ".join(notes["refuse"]),
    )
    inp.rows = lambda rows, code: row_problems(rows, code, onset=onset, labels=True)
    run_input(inp, "campaign files")


def test_campaign_files():
    _campaign_files()
    _raise_collected("campaign files")


# --- 4. report folders ----------------------------------------------------------------------

ONSET_COLUMNS = [
    "Gamma_c", "Gamma_c_lo", "Gamma_c_hi", "Gamma_c_linear", "Gamma_c_theory",
    "onset_tolerance", "onset_amplitude", "amplitude_over_gamma_squared", "gamma_squared",
    "separated_below_one",
]  # fmt: skip
CELL = st.sampled_from(["", "nan", "inf", "-inf", "-1", "0", "abc", "1e300", "True"])


@st.composite
def result_rows(draw):
    onset = rare(draw, 25)
    rows = []
    for i in range(draw(st.integers(1, 5))):
        omega = draw(st.sampled_from([0.5, 1.0, 2.0]))
        b = draw(st.sampled_from([0.0, 0.01, 0.03]))
        row = {
            "scene_id": f"{i:016x}",
            "engine": draw(st.sampled_from(ENGINES + ("mystery",))),
            "status": draw(st.sampled_from(["ok", "ok", "failed", "weird"])),
            "message": "",
            "n_beads": draw(st.sampled_from([3, 3, 10, 0, -3, 2.5, "nan", 1e300, 10**15])),
            "drive_kind": draw(st.sampled_from(["bead", "bead", "wall", "mud", ""])),
            "amplitude": 1e-4,
            "omega": omega / 0.17,
            "Omega": omega,
            "b": b,
            "Gamma": 0.01,
            "dt": 1e-3,
            "steps": 1000,
            "reciprocal_response": draw(st.floats(0.1, 2.0)),
            "response_phase": 0.1,
            "response_spread": 1e-3,
            "separated": False,
            "wall_time_s": 0.01,
            "lammps_version": "",
            "case": f"drive.Omega={omega}",
            "length_convention": draw(st.sampled_from(["paper", "surface", "", "weird"])),
        }
        if onset:
            row.update({c: 0.5 for c in ONSET_COLUMNS})
        for _ in range(draw(st.integers(0, 2))):
            row[draw(st.sampled_from(sorted(row)))] = draw(CELL)
        rows.append(row)
    columns = list(rows[0])
    for _ in range(draw(st.integers(0, 2))):
        columns.remove(draw(st.sampled_from(columns)))
    return rows, columns


def _csv_text(rows, columns) -> str:
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=columns, extrasaction="ignore")
    writer.writeheader()
    writer.writerows(rows)
    return buffer.getvalue()


@st.composite
def report_inputs(draw):
    rows, columns = draw(result_rows())
    text = _csv_text(rows, columns)
    damage = draw(
        st.sampled_from(
            ["none"] * 4 + ["header", "truncate", "empty", "bytes", "dir", "missing", "file"]
        )
    )
    files = {}
    if damage == "header":
        text = text.splitlines(keepends=True)[0]
    elif damage == "truncate":
        text = text[: draw(st.integers(1, max(1, len(text) - 1)))]
    elif damage == "empty":
        text = ""
    if damage == "bytes":
        files["res/results.csv"] = b"\xff\xfe\x00garbage\n\x80,\x81\n"
    elif damage == "dir":
        files["res/results.csv/x"] = "1"
    elif damage == "file":
        files["res"] = "not a folder"
    elif damage != "missing":
        files["res/results.csv"] = text
    return files, damage


@settings(max_examples=examples(20), **SETTINGS)
@given(report_inputs())
def _report_folders(case):
    files, damage = case
    refuse = (
        "the results.csv is missing or unreadable"
        if damage in ("empty", "bytes", "dir", "missing", "file")
        else ""
    )
    inp = Input(
        ["report", "res"], files, ["res/report_results.csv"], columns=REPORT_COLUMNS, refuse=refuse
    )
    run_input(inp, "report folders")


def test_report_folders():
    _report_folders()
    _raise_collected("report folders")


# --- 5. regress baselines -------------------------------------------------------------------

REGRESS_CAMPAIGN = {
    "campaign": {"name": "reg", "scene": "scene.toml", "engines": ["native"]},
    "axis": [{"key": "drive.Omega", "values": [0.5, 1.0]}],
}
_STORE: dict = {}


def regress_store() -> dict:
    """A finished sweep of REGRESS_CAMPAIGN (copied into each input: regress runs no case)."""
    if not _STORE:
        folder = Path(tempfile.mkdtemp(prefix="beadcol_fuzz_store_"))
        (folder / "scene.toml").write_text(to_toml(shrunk("paper", 3, 1, 2)))
        (folder / "c.toml").write_text(to_toml(REGRESS_CAMPAIGN))
        invoke(["sweep", "c.toml", "--out", "out", "--workers", "1"], folder, limit=300)
        _, rows = _read_rows(folder / "out" / "results.csv")
        _STORE.update(folder=folder, rows=rows)
    return _STORE


def baseline_text(rows, columns, edits) -> str:
    lines = []
    for r in rows:
        entry = {
            "case": r["case"],
            "engine": "native",
            "scene_id": r["scene_id"],
            "lammps_version": "22Jul2025",
            "separated": r["separated"],
            "reciprocal_response": r["reciprocal_response"],
            "reciprocal_response_rtol": 1e-8,
            "reciprocal_response_atol": 0.0,
            "response_phase": r["response_phase"],
            "response_phase_rtol": 0.0,
            "response_phase_atol": 1e-8,
        }
        lines.append(entry)
    for column, value in edits:
        for entry in lines[:1]:
            entry[column] = value
    return _csv_text(lines, columns)


ALL_BASELINE = [
    "case", "engine", "scene_id", "lammps_version", "separated", "reciprocal_response",
    "reciprocal_response_rtol", "reciprocal_response_atol", "response_phase",
    "response_phase_rtol", "response_phase_atol",
]  # fmt: skip


@st.composite
def regress_inputs(draw):
    columns = list(ALL_BASELINE)
    for _ in range(draw(st.sampled_from([0, 0, 0, 1, 2]))):
        columns.remove(draw(st.sampled_from(columns)))
    edits = draw(
        st.lists(st.tuples(st.sampled_from(ALL_BASELINE), CELL | st.just("2.0")), max_size=2)
    )
    damage = draw(
        st.sampled_from(["none"] * 4 + ["header", "empty", "bytes", "dir", "missing", "update"])
    )
    return columns, edits, damage


@settings(max_examples=examples(20), **SETTINGS)
@given(regress_inputs())
def _regress_baselines(case):
    columns, edits, damage = case
    store = regress_store()
    text = baseline_text(store["rows"], columns, edits)
    files = {"c.toml": to_toml(REGRESS_CAMPAIGN), "scene.toml": to_toml(shrunk("paper", 3, 1, 2))}
    refuse = ""
    if damage == "header":
        text = text.splitlines(keepends=True)[0]
    if damage in ("empty", "bytes", "dir", "missing"):
        refuse = "the baseline is missing or unreadable"
    if damage == "empty":
        files["b.csv"] = ""
    elif damage == "bytes":
        files["b.csv"] = b"\xff\xfe\x00\x80\n"
    elif damage == "dir":
        files["b.csv/x"] = "1"
    elif damage not in ("missing", "update"):
        files["b.csv"] = text
    missing = [c for c in ALL_BASELINE if c not in columns]
    if damage not in ("update",) and not refuse and missing:
        refuse = f"the baseline lacks {', '.join(missing)}"
    argv = ["regress", "c.toml", "--baseline", "b.csv", "--out", "out", "--workers", "1"]
    results, cols = ["out/regression.csv"], REGRESSION_COLUMNS
    if damage == "update":
        argv.append("--update")
        results, cols = ["b.csv"], BASELINE_COLUMNS

    def prepare(folder):
        shutil.copytree(store["folder"] / "out", folder / "out")

    inp = Input(argv, files, results, columns=cols, refuse=refuse, prepare=prepare)
    run_input(inp, "regress baselines")


def test_regress_baselines():
    _regress_baselines()
    _raise_collected("regress baselines")


# --- 6. command-line options ----------------------------------------------------------------

TINY_CAMPAIGN = {"campaign": {"name": "tiny", "scene": "scene.toml", "engines": ["bessel"]}}


@st.composite
def option_inputs(draw):
    command = draw(st.sampled_from(["run", "sweep", "report"]))
    files = {
        "scene.toml": to_toml(shrunk("paper", 2, 1, 1)),
        "c.toml": to_toml(TINY_CAMPAIGN),
        "afile": "x",
    }
    closed = rare(draw, 15)
    prepare = None
    out = draw(st.sampled_from(["res", "res", "afile/res", "afile", "ro/res", "", "."]))
    if out.startswith("ro/"):

        def prepare(folder):
            (folder / "ro").mkdir()
            (folder / "ro").chmod(0o555)  # read-only (not for root, who writes anyway)

    if command == "run":
        target = f"{out}/r.csv" if out not in ("", ".", "afile") else (out or "r.csv")
        argv = ["run", "scene.toml", "--engine", "bessel", "--out", target]
        results = [target] if target not in ("afile", ".") else []
    elif command == "sweep":
        argv = ["sweep", "c.toml", "--out", out]
        workers = draw(st.sampled_from([None, 1, 0, -1, 2]))
        argv += ["--workers", workers] if workers is not None else ["--workers", 1]
        if draw(st.integers(0, 3)) == 0:
            argv += [
                "--scheduler",
                draw(
                    st.sampled_from(["garbage", "tcp://", "inproc://x", "tcp://localhost:abc", ""])
                ),
            ]
        results = [f"{out or '.'}/results.csv"]
    else:
        files["done/results.csv"] = _csv_text(
            [
                {
                    "engine": "bessel",
                    "status": "ok",
                    "Omega": 1.0,
                    "b": 0.03,
                    "n_beads": 2,
                    "reciprocal_response": 0.6,
                    "case": "base",
                }
            ],
            ["engine", "status", "Omega", "b", "n_beads", "reciprocal_response", "case"],
        )
        folder = draw(st.sampled_from(["done", "afile", "nothere", "."]))
        argv, results = ["report", folder], [f"{folder}/report_results.csv"]
    return argv, files, results, closed, prepare, command


@settings(max_examples=examples(25), **SETTINGS)
@given(option_inputs())
def _options(case):
    argv, files, results, closed, prepare, command = case
    columns = REPORT_COLUMNS if command == "report" else CONTRACT_COLUMNS
    inp = Input(argv, files, results, columns=columns, closed_stdout=closed, prepare=prepare)
    run_input(inp, "command-line options")


def test_command_line_options():
    _options()
    _raise_collected("command-line options")


# --- 7. known hostile inputs ----------------------------------------------------------------

TINY = shrunk("paper", 3, 1, 2)
TINY["column"]["length"], TINY["drive"]["amplitude"] = 1.5, 1e-6
GLASS = shrunk("glass", 3, 1, 2)


def _scene_with(base, **changes) -> str:
    scene = copy.deepcopy(base)
    for dotted, value in changes.items():
        section, _, key = dotted.partition("__")
        scene.setdefault(section, {})[key] = value
    return to_toml(scene)


def _campaign(extra: str, head: str = 'name = "c"\nscene = "s.toml"\nengines = ["linear"]\n'):
    return {"c.toml": "[campaign]\n" + head + extra, "s.toml": to_toml(TINY)}


OMEGA_AXIS = '[[axis]]\nkey = "drive.Omega"\nvalues = [0.5, 1.0]\n'
RESULTS_HEAD = ",".join(CONTRACT_COLUMNS + ["case"])
BASELINE_HEAD = ",".join(ALL_BASELINE)


def _run(**changes):
    return dict(
        argv=["run", "s.toml", "--out", "r.csv"],
        files={"s.toml": _scene_with(TINY, **changes)},
        results=["r.csv"],
    )


def _sweep(files, refuse="", workers=1, extra=()):
    argv = ["sweep", "c.toml", "--out", "o", "--workers", workers, *extra]
    return dict(argv=argv, files=files, results=["o/results.csv"], refuse=refuse)


KNOWN = {
    "periods-0.3": dict(_run(run__periods=0.3), rows=dict(timing=(1, 0.3))),
    "periods-1e-12": dict(_run(run__periods=1e-12), rows=dict(timing=(1, 1e-12))),
    "amplitude-subnormal": _run(drive__amplitude=5e-324),
    "phase-1e17": dict(_run(drive__phase=1e17), phase=True),
    "b-1e12": _run(column__b=1e12),
    "density-1e300": _run(column__density=1e300),
    "gravity-1e-300": _run(column__gravity=1e-300),
    "n_beads-2**63-1-material": dict(
        argv=["run", "s.toml", "--engine", "linear"],
        files={"s.toml": _scene_with(GLASS, column__n_beads=2**63 - 1)},
        results=["s_results.csv"],
    ),
    "set-key-with-newline": dict(
        argv=["run", "s.toml", "--set", "run.pe\nriods=3"], files={"s.toml": to_toml(TINY)}
    ),
    "set-value-with-newline": dict(
        argv=["run", "s.toml", "--set", "run.periods=2\nfoo = 3"],
        files={"s.toml": to_toml(TINY)},
        results=["s_results.csv"],
        refuse="the --set value is not one TOML value",
    ),
    "scene-section-with-newline": dict(
        argv=["run", "s.toml"], files={"s.toml": to_toml(TINY) + '["sec\\ntwo"]\nx = 1\n'}
    ),
    "scene-path-with-newline": dict(argv=["run", "no\nsuch.toml"]),
    "campaign-axis-key-with-newline": _sweep(
        _campaign('[[axis]]\nkey = "drive.Om\\nega"\nvalues = [1.0]\n')
    ),
    "campaign-scene-with-NUL": _sweep(_campaign("", 'name = "c"\nscene = "s\\u0000.toml"\n')),
    "two-axes-one-key": _sweep(
        _campaign(OMEGA_AXIS + '[[axis]]\nkey = "drive.Omega"\nvalues = [1.5, 2.0]\n'),
        "two axes over drive.Omega",
    ),
    "axes-Gamma-and-amplitude": _sweep(
        _campaign(
            '[[axis]]\nkey = "drive.Gamma"\nvalues = [0.1'
            ', 0.2]\n[[axis]]\nkey = "drive.amplitude"\n'
            "values = [1e-6]\n"
        ),
        "axes over two forms of the amplitude",
    ),
    "set-Gamma-and-amplitude": _sweep(
        _campaign('[set]\n"drive.Gamma" = 0.2\n"drive.amplitude" = 1e-6\n'),
        "[set] gives two forms of the amplitude",
    ),
    "only-matches-no-point": _sweep(
        _campaign(
            OMEGA_AXIS + '[only.linear]\n"drive.Omega" = [7.0]\n',
            'name = "c"\nscene = "s.toml"\nengines = ["linear", "bessel"]\n',
        ),
        "[only.linear] selects no grid point",
    ),
    "only-filters-every-case": _sweep(
        _campaign(OMEGA_AXIS + '[only.linear]\n"drive.Omega" = [7.0]\n')
    ),
    "onset-misspelt-key": _sweep(
        _campaign(
            "[onset]\ntolerence = 0.2\n",
            'name = "c"\nscene = "s.toml"\nkind = "onset"\nengines = ["linear"]\n',
        ),
        "misspelt [onset] key",
    ),
    "onset-table-in-response-campaign": _sweep(
        _campaign("[onset]\ntolerance = 5\n"), "[onset] in a response campaign"
    ),
    "onset-axis-over-Gamma": _sweep(
        _campaign(
            '[[axis]]\nkey = "drive.Gamma"\nvalues = [0.1, 0.2]\n',
            'name = "c"\nscene = "s.toml"\nkind = "onset"\nengines = ["linear"]\n',
        ),
        "an onset campaign bisects the amplitude it sweeps",
    ),
    "spacing-beside-values": _sweep(
        _campaign(OMEGA_AXIS + 'spacing = "garbage"\n'), "spacing given beside values"
    ),
    "axis-num-huge": _sweep(
        _campaign(
            '[[axis]]\nkey = "drive.Omega"\nstart = 1.0\nstop = 2.0\nnum = 9223372036854775807\n'
        )
    ),
    "axis-num-1e15": _sweep(
        _campaign(
            '[[axis]]\nkey = "drive.Omega"\nstart = 1.0\nstop = 2.0\nnum = 1000000000000000\n'
        )
    ),
    "axis-range-overflows": _sweep(
        _campaign('[[axis]]\nkey = "drive.Omega"\nstart = 1e308\nstop = -1e308\nnum = 3\n')
    ),
    "name-with-slash": _sweep(
        _campaign("", 'name = "a/b"\nscene = "s.toml"\n'), "campaign.name with '/'"
    ),
    "regress-name-escapes": dict(
        argv=["regress", "c.toml", "--baseline", "b.csv", "--workers", 1],
        files={
            **_campaign(
                "",
                'name = "x/../../beadcol_fuzz_escaped"\nscene = "s.toml"\nengines = ["linear"]\n',
            ),
            "b.csv": BASELINE_HEAD + "\nbase,linear,x,1,False,0.5,0,1,0,0,4\n",
        },
        refuse="campaign.name with '..': regress writes regress_NAME, here outside the folder",
    ),
    "workers-0": _sweep(_campaign(""), workers=0),
    "scheduler-garbage": _sweep(_campaign(""), extra=("--scheduler", "garbage")),
    "run-out-under-a-file": dict(
        argv=["run", "s.toml", "--engine", "bessel", "--out", "f/r.csv"],
        files={"s.toml": to_toml(TINY), "f": "x"},
        results=["f/r.csv"],
    ),
    "sweep-out-under-a-file": dict(
        argv=["sweep", "c.toml", "--out", "f/o"],
        files={**_campaign(""), "f": "x"},
        results=["f/o/results.csv"],
    ),
    "regress-empty-baseline": dict(
        argv=["regress", "c.toml", "--baseline", "b.csv"], files={**_campaign(""), "b.csv": ""}
    ),
    "regress-header-only-baseline": dict(
        argv=["regress", "c.toml", "--baseline", "b.csv", "--workers", 1],
        files={**_campaign(""), "b.csv": BASELINE_HEAD + "\n"},
        results=["regress_c/regression.csv"],
        columns=REGRESSION_COLUMNS,
    ),
    "regress-baseline-without-tolerances": dict(
        argv=["regress", "c.toml", "--baseline", "b.csv", "--workers", 1],
        files={
            **_campaign(""),
            "b.csv": "case,engine,scene_id,lammps_version,separated\nbase,linear,x,1,False\n",
        },
        results=["regress_c/regression.csv"],
        columns=REGRESSION_COLUMNS,
    ),
    "regress-baseline-text-value": dict(
        argv=["regress", "c.toml", "--baseline", "b.csv", "--workers", 1],
        files={**_campaign(""), "b.csv": BASELINE_HEAD + "\nbase,linear,x,1,False,abc,0,0,0,0,0\n"},
        results=["regress_c/regression.csv"],
        columns=REGRESSION_COLUMNS,
    ),
    "regress-update-without-lammps": dict(
        argv=["regress", "c.toml", "--baseline", "b.csv", "--update", "--workers", 1],
        files=_campaign(""),
        results=["b.csv"],
        columns=BASELINE_COLUMNS,
    ),
    "regress-update-lammps-failed": dict(
        argv=["regress", "c.toml", "--baseline", "b.csv", "--update", "--workers", 1],
        files=_campaign(
            '[set]\n"drive.amplitude" = 1e-14\n"column.length" = 50.0\n',
            'name = "c"\nscene = "s.toml"\nengines = ["lammps"]\n',
        ),  # exit 1, one line, and no baseline: the reference failed on its only case
    ),
    "report-header-only": dict(
        argv=["report", "o"],
        files={"o/results.csv": RESULTS_HEAD + "\n"},
        results=["o/report_results.csv"],
        columns=REPORT_COLUMNS,
    ),
    "report-negative-n_beads": dict(
        argv=["report", "o"],
        files={
            "o/results.csv": "engine,status,"
            "n_beads,Omega,b,reciprocal_response\nlinear,ok,-3,1,0.03,1\n"
        },
        results=["o/report_results.csv"],
        columns=REPORT_COLUMNS,
        rows={"response": False},  # a hand-written table without phases: reported as given
    ),
    "report-Gamma_c-alone": dict(
        argv=["report", "o"],
        files={"o/results.csv": "engine,status,n_beads,Omega,b,Gamma_c\nnative,ok,3,1,0.03,0.5\n"},
        results=["o/report_results.csv"],
        columns=REPORT_COLUMNS,
        rows={"onset": True},
    ),
    "report-folder-is-a-file": dict(argv=["report", "o"], files={"o": "x"}),
    "report-results-is-a-folder": dict(argv=["report", "o"], files={"o/results.csv/x": "1"}),
    "bessel-Omega-1e5": dict(
        argv=["run", "s.toml", "--engine", "bessel", "--set", "drive.Omega=1e5"],
        files={"s.toml": to_toml(TINY)},
        results=["s_results.csv"],
    ),
    "folder-of-another-campaign": dict(
        argv=["sweep", "c.toml", "--out", "o", "--workers", 1],
        files={**_campaign(""), "o/campaign.toml": '[campaign]\nname = "other"\n'},
    ),
    "run-into-closed-pipe": dict(
        argv=["run", "s.toml", "--engine", "bessel", "--out", "r.csv"],
        files={"s.toml": to_toml(TINY)},
        results=["r.csv"],
        closed_stdout=True,
    ),
}


@pytest.mark.parametrize("name", sorted(KNOWN))
def test_known_input(name):
    spec = dict(KNOWN[name])
    rows = spec.pop("rows", {})
    phase = spec.pop("phase", False)
    inp = Input(**spec)
    state = {}

    def check_rows(found, code):
        state["rows"] = found
        return row_problems(found, code, **rows)

    inp.rows = check_rows
    before = len(_entry("known inputs")["violations"])
    try:
        code, *_ = run_input(inp, "known inputs")
        if phase and state.get("rows"):
            scene = tomllib.loads(spec["files"]["s.toml"])
            problem = phase_problem(scene, ["native"], code, state["rows"])
            if problem:
                violation("known inputs", problem)
        found = _entry("known inputs")["violations"][before:]
        if found:  # collect mode: each known input still fails on its own
            raise AssertionError(found[0])
    finally:
        if name == "regress-name-escapes":  # it writes beside the temporary folder
            for stray in Path(tempfile.gettempdir()).glob("beadcol_fuzz_escaped"):
                shutil.rmtree(stray, ignore_errors=True)

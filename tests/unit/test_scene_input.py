"""Bad scene input through the command line: exit 2, one line naming file and key.

Every case runs ``beadcol run`` on a small valid scene (the paper's scene with 5 beads and
3 drive periods) changed in one way, and checks the promise for bad input (README, exit
codes): exit status 2, exactly one line on stderr that names the file (or the command-line
option) and the offending key, no traceback, and no result file written. The cases of
``REAL`` run ``python -m beadcol`` as subprocesses; the others run the same ``main`` in
this process (``fuzz_judge.invoke``: its stdout, stderr and file descriptors captured, an
uncaught exception a traceback and exit 1), which spares 1.2 s of imports a case.
"""

from __future__ import annotations

import copy
import csv
import math
import os
import re
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import pytest
from conftest import CONTRACT_COLUMNS, to_toml
from fuzz_judge import invoke

REPO = Path(__file__).resolve().parents[2]

# scenes/paper.toml, shrunk to run in a fraction of a second.
BASE = {
    "column": {"n_beads": 5, "length": 50.0, "kappa": 2000.0, "b": 0.03, "density": 2500.0},
    "drive": {"kind": "bead", "amplitude": 1.0e-4, "Omega": 1.0},
    "run": {"transient_periods": 1, "periods": 2, "dt": "auto", "steady": False},
}
# The same column in the material form (radius = L / 2N = 5 m; mu, alpha close to paper's).
MATERIAL = {
    "column": {"n_beads": 5, "radius": 5.0, "density": 2500.0, "mu": 3.7e6, "alpha": 1.5e5},
    "drive": {"kind": "bead", "amplitude": 1.0e-4, "omega": 0.7},
    "run": {"transient_periods": 1, "periods": 2, "dt": "auto", "steady": False},
}


def edited(base: dict, changes: dict) -> dict:
    """base with {"section.key": value} set, "section.key": DELETE or "section": DELETE dropped."""
    scene = copy.deepcopy(base)
    for name, value in changes.items():
        section, _, key = name.partition(".")
        if not key and value is DELETE:
            scene.pop(section)
        elif value is DELETE:
            scene[section].pop(key)
        else:
            scene.setdefault(section, {})[key] = value
    return scene


DELETE = object()
FILE, SET, ENGINE = "file", "--set", "--engine"


def beadcol(*args, cwd=REPO) -> subprocess.CompletedProcess:
    """The real command line, as a subprocess in the repository root."""
    return subprocess.run(
        [sys.executable, "-m", "beadcol", *map(str, args)],
        cwd=cwd, capture_output=True, text=True, timeout=120,
    )  # fmt: skip


FOLDER = "<a folder>"


@dataclass(frozen=True)
class Case:
    """One bad input: the scene file's content (bytes, text, None: no file, FOLDER: a folder),
    extra arguments, where the error must be named and what else the line must contain."""

    content: str | bytes | None
    args: tuple[str, ...] = ()
    where: tuple[str, ...] = (FILE,)
    needles: tuple[str, ...] = ()
    command: str = "run"


def bad(base, changes, where, *needles, args=()) -> Case:
    where = where if isinstance(where, tuple) else (where,)
    return Case(to_toml(edited(base, changes)), tuple(args), where, needles)


# The bad inputs: the offending key (and what is wrong) must be in the line.
CASES = {
    "missing_column": bad(BASE, {"column": DELETE}, FILE, "[column]", "missing"),
    "missing_drive": bad(BASE, {"drive": DELETE}, FILE, "[drive]", "missing"),
    "unknown_section": bad(BASE, {"colum.n_beads": 5}, FILE, "[colum]", "unknown"),
    "unknown_key": bad(BASE, {"column.radious": 5.0}, FILE, "column.radious", "unknown"),
    "missing_n_beads": bad(BASE, {"column.n_beads": DELETE}, FILE, "column.n_beads", "missing"),
    "n_beads_zero": bad(BASE, {"column.n_beads": 0}, FILE, "column.n_beads", "0"),
    "n_beads_negative": bad(BASE, {"column.n_beads": -3}, FILE, "column.n_beads", "-3"),
    "n_beads_float": bad(BASE, {"column.n_beads": 2.5}, FILE, "column.n_beads", "2.5"),
    "n_beads_string": bad(BASE, {"column.n_beads": "five"}, FILE, "column.n_beads", "five"),
    "both_column_forms": bad(BASE, {"column.radius": 5.0}, FILE, "column.length", "radius"),
    "both_column_forms_material": bad(MATERIAL, {"column.kappa": 2000.0}, FILE, "column.kappa",
                                      "radius"),
    "partial_material_form": bad(MATERIAL, {"column.mu": DELETE}, FILE, "column.mu", "missing"),
    "no_column_form": bad(BASE, {"column.length": DELETE, "column.kappa": DELETE,
                                 "column.b": DELETE}, FILE, "column.radius", "missing"),
    "both_b_and_beta": bad(BASE, {"column.beta": 1.0}, FILE, "column.beta", "only one"),
    "neither_b_nor_beta": bad(BASE, {"column.b": DELETE}, FILE, "column.b", "missing"),
    "both_amplitude_and_Gamma": bad(BASE, {"drive.Gamma": 0.5}, FILE, "drive.Gamma", "only one"),
    "neither_amplitude_nor_Gamma": bad(BASE, {"drive.amplitude": DELETE}, FILE,
                                       "drive.amplitude", "missing"),
    "both_omega_and_Omega": bad(BASE, {"drive.omega": 0.7}, FILE, "drive.Omega", "only one"),
    "both_Omega_and_frequency": bad(BASE, {"drive.frequency": 0.1}, FILE, "drive.frequency",
                                    "only one"),
    "no_frequency": bad(BASE, {"drive.Omega": DELETE}, FILE, "drive.omega", "missing"),
    "negative_radius": bad(MATERIAL, {"column.radius": -5.0}, FILE, "column.radius", "-5"),
    "zero_density": bad(BASE, {"column.density": 0.0}, FILE, "column.density", "positive"),
    "negative_alpha": bad(MATERIAL, {"column.alpha": -1.0}, FILE, "column.alpha", "negative"),
    "zero_gravity": bad(BASE, {"column.gravity": 0.0}, FILE, "column.gravity", "positive"),
    "nan_kappa": bad(BASE, {"column.kappa": math.nan}, FILE, "column.kappa", "finite"),
    "inf_amplitude": bad(BASE, {"drive.amplitude": math.inf}, FILE, "drive.amplitude", "finite"),
    "string_for_number": bad(BASE, {"column.kappa": "2000"}, FILE, "column.kappa", "number"),
    "number_for_bool": bad(BASE, {"column.clip_attractive": 1}, FILE, "column.clip_attractive",
                           "true or false"),
    "maybe_for_bool": bad(BASE, {"column.clip_attractive": "maybe"}, FILE,
                          "column.clip_attractive", "maybe"),
    "unknown_drive_kind": bad(BASE, {"drive.kind": "piston"}, FILE, "drive.kind", "piston"),
    "unknown_length_convention": bad(BASE, {"column.length_convention": "middle"}, FILE,
                                     "column.length_convention", "middle"),
    "unknown_pair_style": bad(BASE, {"lammps.pair_style": "hooke"}, FILE, "lammps.pair_style",
                              "hooke"),
    "amplitude_equal_radius": bad(BASE, {"drive.amplitude": 5.0}, FILE, "drive.amplitude",
                                  "radius"),
    "Gamma_amplitude_above_radius": bad(BASE, {"drive.amplitude": DELETE, "drive.Gamma": 1.0e6},
                                        FILE, "drive.Gamma", "radius"),
    "too_soft": bad(BASE, {"column.kappa": 10.0}, FILE, "column.kappa", "soft"),
    # bound 0.235 s, drive period 8.88 s: only the stability check rejects dt = 1 s
    "dt_unstable": bad(BASE, {"run.dt": 1.0}, FILE, "run.dt", "stable bound"),
    "dt_fast": bad(BASE, {"run.dt": "fast"}, FILE, "run.dt", "fast"),
    "dt_negative": bad(BASE, {"run.dt": -0.01}, FILE, "run.dt", "positive"),
    "negative_transient": bad(BASE, {"run.transient_periods": -1}, FILE,
                              "run.transient_periods", "negative"),
    "zero_periods": bad(BASE, {"run.periods": 0}, FILE, "run.periods", "positive"),
    "ramp_above_transient": bad(BASE, {"drive.ramp_periods": 2.0}, FILE, "drive.ramp_periods",
                                "transient_periods"),
    "malformed_toml": Case(to_toml(BASE) + "\n[drive\nkind = 'bead'\n", needles=("TOML", "line")),
    "not_utf8": Case(to_toml(BASE).encode() + b"# \xff\xfe\n"),
    "section_not_a_table": Case("run = 5\n" + to_toml(edited(BASE, {"run": DELETE})),
                                needles=("[run]",)),
    "missing_file": Case(None, needles=("no such file",)),
    "set_without_equals": bad(BASE, {}, SET, "column.n_beads", args=["--set", "column.n_beads"]),
    "set_without_dot": bad(BASE, {}, SET, "n_beads=7", args=["--set", "n_beads=7"]),
    "set_unknown_key": bad(BASE, {}, (FILE, SET), "column.nbeads",
                           args=["--set", "column.nbeads=7"]),
    "set_bare_word_for_number": bad(BASE, {}, (FILE, SET), "drive.Omega", "fast",
                                    args=["--set", "drive.Omega=fast"]),
    "set_two_forms": bad(BASE, {}, SET, "drive.Omega", "given with --set drive.omega=0.7",
                         "two forms", args=["--set", "drive.omega=0.7", "--set", "drive.Omega=1"]),
    "engine_unknown": bad(BASE, {}, ENGINE, "nosuch", args=["--engine", "nosuch"]),
    "compare_bad_value": Case(to_toml(BASE), ("--set", "column.n_beads=-1"), (FILE, SET),
                              ("column.n_beads",), command="compare"),
}  # fmt: skip

# Inputs whose derived quantities overflow or that cannot be read.
CASES |= {
    # tomllib gives ints of any size; float(int) raises OverflowError in _Reader.number
    "huge_integer_length": bad(BASE, {"column.length": 10**400}, FILE, "column.length"),
    # params.time_scale (L^5 / (g kappa^2))^(1/6) overflows (1e-300: divides by zero)
    "huge_kappa": bad(BASE, {"column.kappa": 1e300}, FILE, "column.kappa"),
    # Gamma = A w^2 / g overflows in engines.base_row, again in run_engine's except branch
    "huge_Omega": bad(BASE, {"drive.Omega": 1e300}, FILE, "drive.Omega"),
    # Path.read_text() of a folder raises IsADirectoryError, which load_scene does not catch
    "scene_is_a_folder": Case(FOLDER),
}

# Good runs (all run with the bad ones, concurrently).
GOOD = {
    "plain": Case(to_toml(BASE)),
    "wall_bare": Case(to_toml(BASE), ("--set", "drive.kind=wall")),
    "wall_quoted": Case(to_toml(BASE), ("--set", 'drive.kind="wall"')),
    "n_beads_7": Case(to_toml(BASE), ("--set", "column.n_beads=7")),
    # --set over one form of a quantity replaces the file's other forms (as a campaign's [set])
    "set_Gamma": Case(to_toml(BASE), ("--set", "drive.Gamma=0.0001")),
    "set_omega": Case(to_toml(BASE), ("--set", "drive.omega=0.7")),
    "compare": Case(to_toml(BASE), command="compare"),
}


# The cases run as real processes: a good run, a comparison, one of each kind of content.
REAL = {"plain", "compare", "scene_is_a_folder", "missing_file", "huge_kappa", "not_utf8"}


def _execute(case: Case, folder: Path, real: bool = True):
    """Run one case in its own folder; (result, scene path, output path)."""
    folder.mkdir(parents=True, exist_ok=True)
    scene_path = folder / ("nosuch.toml" if case.content is None else "scene.toml")
    if case.content == FOLDER:
        scene_path.mkdir()
    elif isinstance(case.content, bytes):
        scene_path.write_bytes(case.content)
    elif case.content is not None:
        scene_path.write_text(case.content)
    out = folder / ("cmp" if case.command == "compare" else "out.csv")
    argv = [case.command, scene_path, *case.args, "--out", out]
    if real:
        return beadcol(*argv), scene_path, out
    code, stdout, stderr = invoke(argv, REPO, limit=120)
    return subprocess.CompletedProcess(argv, code, stdout, stderr), scene_path, out


@pytest.fixture(scope="module")
def outcomes(request, tmp_path_factory):
    """The selected cases and the good runs, run concurrently (each is ~1 s of imports)."""
    wanted = (
        {
            item.callspec.params["name"]
            for item in request.session.items
            if getattr(item, "originalname", "") == "test_bad_input" and hasattr(item, "callspec")
        }
        | {"dt_unstable"}
        | set(GOOD)
    )
    cases = {**CASES, **GOOD}
    root = tmp_path_factory.mktemp("beadcol")
    assert REAL <= set(cases), REAL - set(cases)
    with ThreadPoolExecutor(max_workers=(os.cpu_count() or 2) + 1) as pool:
        futures = {n: pool.submit(_execute, cases[n], root / n) for n in sorted(wanted & REAL)}
        done = {n: _execute(cases[n], root / n, real=False) for n in sorted(wanted - REAL)}
        return done | {n: f.result() for n, f in futures.items()}


def _check_bad_input(case: Case, outcome) -> None:
    """The promise for bad input (exit 2, one line naming file and key)."""
    result, scene_path, out = outcome
    assert result.returncode == 2, (result.returncode, result.stdout, result.stderr)
    assert "Traceback" not in result.stderr, result.stderr
    lines = result.stderr.splitlines()
    assert len(lines) == 1, result.stderr
    line = lines[0]
    assert line.startswith("beadcol: "), line
    names = [str(scene_path) if w == FILE else w for w in case.where]
    assert any(name in line for name in names), f"{line!r} names none of {names}"
    for needle in case.needles:
        assert needle in line, f"{needle!r} not in {line!r}"
    assert not out.exists(), "an output was written"
    left = sorted(p.name for p in scene_path.parent.iterdir())
    assert left == ([scene_path.name] if case.content is not None else []), left


@pytest.mark.parametrize("name", list(CASES))
def test_bad_input(outcomes, name):
    _check_bad_input(CASES[name], outcomes[name])


def test_bases_are_valid():
    """Every bad case is one change away from a valid scene (checked in-process, fast)."""
    from beadcol.harness.engines import scene_from_dict

    for base in (BASE, MATERIAL):
        scene_from_dict(copy.deepcopy(base), "base")


def test_unstable_dt_message_gives_the_bound(outcomes):
    """A fixed dt above the stability bound: the message gives the bound in seconds."""
    from beadcol.harness.engines import scene_from_dict
    from beadcol.reference_solver.solver import stability_bound

    good = scene_from_dict(copy.deepcopy(BASE), "base")
    bound = stability_bound(good.column, good.drive)
    assert bound < 1.0 < good.drive.period  # only the stability check rejects dt = 1 s
    stderr = outcomes["dt_unstable"][0].stderr
    seconds = [float(x) for x in re.findall(r"(\d[-+0-9.eE]*) s\b", stderr)]
    assert any(math.isclose(x, bound, rel_tol=1e-5) for x in seconds), (bound, stderr)


# ---------------------------------------------------------------------------- good input


def _rows(path: Path) -> list[dict]:
    with path.open(newline="") as fh:
        return list(csv.DictReader(fh))


def _good(outcomes, name) -> tuple[list[dict], Path]:
    """The rows (CSV of run, results.csv of compare) of a good run that exited 0."""
    result, _, out = outcomes[name]
    assert result.returncode == 0, (result.stdout, result.stderr)
    assert "Traceback" not in result.stderr, result.stderr
    return _rows(out / "results.csv" if out.is_dir() else out), out


def test_good_run_has_contract_columns(outcomes):
    rows, _ = _good(outcomes, "plain")
    assert len(rows) == 1
    row = rows[0]
    missing = [c for c in CONTRACT_COLUMNS if c not in row]
    assert not missing
    assert row["engine"] == "native"
    assert row["status"] == "ok"
    assert row["message"] == ""
    assert int(row["n_beads"]) == 5
    assert row["drive_kind"] == "bead"
    assert re.fullmatch(r"[0-9a-f]{16}", row["scene_id"])
    assert math.isfinite(float(row["reciprocal_response"]))
    assert int(row["steps"]) > 0


def test_set_bare_word_is_a_string(outcomes):
    """--set drive.kind=wall and --set drive.kind="wall" are the same scene."""
    bare, quoted = _good(outcomes, "wall_bare")[0][0], _good(outcomes, "wall_quoted")[0][0]
    assert bare["drive_kind"] == quoted["drive_kind"] == "wall"
    assert bare["scene_id"] == quoted["scene_id"]
    assert bare["scene_id"] != _good(outcomes, "plain")[0][0]["scene_id"]
    assert bare["reciprocal_response"] == quoted["reciprocal_response"]


def test_set_changes_n_beads(outcomes):
    row = _good(outcomes, "n_beads_7")[0][0]
    assert int(row["n_beads"]) == 7
    assert row["status"] == "ok"


@pytest.mark.parametrize(
    ("name", "changes"),
    [("set_Gamma", {"drive.amplitude": DELETE, "drive.Gamma": 0.0001}),
     ("set_omega", {"drive.Omega": DELETE, "drive.omega": 0.7})],
)  # fmt: skip
def test_set_replaces_the_files_other_form(outcomes, name, changes):
    """--set drive.Gamma on a scene that gives amplitude: the scene of a file giving Gamma."""
    from beadcol.harness.engines import scene_from_dict

    row = _good(outcomes, name)[0][0]
    assert row["status"] == "ok", row["message"]
    expected = scene_from_dict(edited(BASE, changes), "expected")
    assert row["scene_id"] == expected.scene_id
    assert row["scene_id"] != _good(outcomes, "plain")[0][0]["scene_id"]
    if name == "set_Gamma":
        assert float(row["Gamma"]) == pytest.approx(0.0001, rel=1e-12)
        assert float(row["amplitude"]) == expected.drive.amplitude != BASE["drive"]["amplitude"]
    else:
        assert float(row["omega"]) == 0.7


def test_compare_writes_its_outputs(outcomes):
    """compare: every engine's row, the agreement table and the figure in --out.

    Exit 0 when every engine ran; a missing LAMMPS may only fail its own row (exit 1).
    """
    result, _, out = outcomes["compare"]
    assert "Traceback" not in result.stderr, result.stderr
    for name in ("results.csv", "agreement.csv", "response.png"):
        assert (out / name).is_file(), name
        assert (out / name).stat().st_size > 0, name
    rows = _rows(out / "results.csv")
    assert {r["engine"] for r in rows} >= {"native", "linear", "bessel"}
    failed = [r for r in rows if r["status"] != "ok"]
    assert all(r["engine"] == "lammps" and r["message"] for r in failed), failed
    assert result.returncode == (1 if failed else 0), (result.stdout, result.stderr)
    assert len(_rows(out / "agreement.csv")) >= 3  # the pairs of native, linear, bessel
    assert (out / "response.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"

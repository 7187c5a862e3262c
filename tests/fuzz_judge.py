"""The fuzz suite's judge: one way in (``invoke``), the rule users rely on, row checks.

See ``test_fuzz.py`` for the rule, the inputs and the environment variables.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import multiprocessing
import os
import re
import shutil
import signal
import sys
import tempfile
import tomllib
import traceback
import warnings
from dataclasses import dataclass, field
from pathlib import Path

from conftest import CONTRACT_COLUMNS

from beadcol.harness.cli import main
from beadcol.harness.shipped import shipped_path

REPO = Path(__file__).resolve().parents[1]
LIMIT = float(os.environ.get("BEADCOL_FUZZ_LIMIT", "10"))
SCALE = float(os.environ.get("BEADCOL_FUZZ_SCALE", "1"))
COLLECT = os.environ.get("BEADCOL_FUZZ_COLLECT", "") not in ("", "0")
LOG = os.environ.get("BEADCOL_FUZZ_LOG", "")
TIMED_OUT = "timed out"

# The result columns every results CSV carries (the engine contract, README).
REPORT_COLUMNS = ["case", "engine", "status", "Omega", "b", "reciprocal_response", "message"]
REGRESSION_COLUMNS = ["case", "engine", "quantity", "baseline", "now", "moved"]
BASELINE_COLUMNS = ["case", "engine", "scene_id", "lammps_version", "separated"]

# Scene keys (README: Scene files), forms of one quantity, and the keys that set a run's cost.
KEYS = {
    "column": ["n_beads", "radius", "density", "mu", "alpha", "length", "kappa", "b", "beta",
               "gravity", "clip_attractive", "length_convention"],
    "drive": ["kind", "amplitude", "Gamma", "omega", "Omega", "frequency", "phase",
              "ramp_periods"],
    "run": ["transient_periods", "periods", "dt"],
    "measure": ["response", "separation", "trajectory", "window"],
    "lammps": ["pair_style"],
}  # fmt: skip
FORMS = (("omega", "Omega", "frequency"), ("amplitude", "Gamma"), ("b", "beta"))
COST_KEYS = {
    "column.n_beads", "column.radius", "column.density", "column.mu", "column.alpha",
    "column.length", "column.kappa", "column.b", "column.beta", "column.gravity",
    "drive.amplitude", "drive.Gamma", "drive.omega", "drive.Omega", "drive.frequency",
    "drive.ramp_periods", "run.transient_periods", "run.periods", "run.dt",
}  # fmt: skip
ENGINES = ("native", "lammps", "linear", "bessel")
FAST_ENGINES = ("linear", "bessel")  # no time stepping: cheap at any accepted setting


def _shipped(name: str) -> dict:
    return tomllib.loads(shipped_path("scene", name).read_text())


BASES = {name: _shipped(name) for name in ("paper", "glass", "stiff_column", "wall")}


# --- the one way in -----------------------------------------------------------------------


class _TimeLimit(BaseException):
    """Raised by the timer (a BaseException: the engines turn an Exception into a row)."""


def _expire(signum, frame):
    for child in multiprocessing.active_children():  # sweep workers started by this process
        child.kill()
    raise _TimeLimit


def _process_warnings() -> None:
    """Warnings as a ``beadcol`` process shows them: Python's default filters, on stderr."""
    warnings.resetwarnings()
    warnings.simplefilter("default")
    for category in (DeprecationWarning, PendingDeprecationWarning, ImportWarning, ResourceWarning):
        warnings.simplefilter("ignore", category)

    def show(message, category, filename, lineno, file=None, line=None):
        sys.stderr.write(warnings.formatwarning(message, category, filename, lineno, line))

    warnings.showwarning = show


def invoke(argv, cwd, *, limit=LIMIT, closed_stdout=False):
    """Run ``beadcol ARGV`` in-process in folder cwd: (exit code, stdout, stderr).

    What a process would show: an uncaught exception is exit 1 with its traceback on stderr;
    output of the C libraries and of worker processes (file descriptors 1 and 2) is included.
    The code is ``TIMED_OUT`` when the call takes longer than ``limit`` seconds.
    ``closed_stdout``: stdout is a pipe whose reader has gone (``beadcol ... | head``).
    """
    out, err = io.StringIO(), io.StringIO()
    pipe_out = None
    if closed_stdout:
        read_end, write_end = os.pipe()
        os.close(read_end)
        pipe_out = open(write_end, "w", buffering=1)  # closed below
    old_cwd = os.getcwd()
    saved, raw = [], []
    sys.stdout.flush()
    sys.stderr.flush()
    for fd in (1, 2):
        tmp = tempfile.TemporaryFile()
        saved.append(os.dup(fd))
        os.dup2(tmp.fileno(), fd)
        raw.append(tmp)
    old_handler = signal.signal(signal.SIGALRM, _expire)
    code = None
    try:
        os.chdir(cwd)
        with (
            contextlib.redirect_stdout(pipe_out or out),
            contextlib.redirect_stderr(err),
            warnings.catch_warnings(),
        ):
            _process_warnings()
            signal.setitimer(signal.ITIMER_REAL, limit)
            try:
                code = main([str(a) for a in argv])
            except SystemExit as exit_:  # argparse, or sys.exit(): what the process returns
                code = 0 if exit_.code is None else exit_.code
                if not isinstance(code, int):
                    print(code, file=sys.stderr)
                    code = 1
            except _TimeLimit:
                code = TIMED_OUT
            except BaseException:  # noqa: BLE001 - what the interpreter would do
                err.write(traceback.format_exc())
                code = 1
            finally:
                signal.setitimer(signal.ITIMER_REAL, 0)
    finally:
        signal.signal(signal.SIGALRM, old_handler)
        os.chdir(old_cwd)
        if pipe_out is not None:
            with contextlib.suppress(OSError):
                pipe_out.close()
        for fd, copy_fd in zip((1, 2), saved, strict=True):
            os.dup2(copy_fd, fd)
            os.close(copy_fd)
    text = []
    for tmp in raw:
        tmp.seek(0)
        text.append(tmp.read().decode("utf-8", "replace"))
        tmp.close()
    return code, out.getvalue() + text[0], err.getvalue() + text[1]


# --- bookkeeping ----------------------------------------------------------------------------

STATS: dict[str, dict] = {}


def _entry(name: str) -> dict:
    return STATS.setdefault(name, {"inputs": 0, "violations": [], "codes": {}})


def _raise_collected(name: str) -> None:
    """Collect mode: the test fails at its end, listing every input that broke the rule."""
    found = _entry(name)["violations"]
    if found:
        listing = "\n\n".join(found[:20])
        more = f"\n\n... and {len(found) - 20} more" if len(found) > 20 else ""
        raise AssertionError(
            f"{len(found)} of {_entry(name)['inputs']} inputs broke the rule:\n\n{listing}{more}"
        )


# --- TOML text ----------------------------------------------------------------------------


# --- one input and its checks ---------------------------------------------------------------


@dataclass
class Input:
    """One command line, the files it needs and what its results must satisfy."""

    argv: list
    files: dict = field(default_factory=dict)  # relative path -> text or bytes
    results: list = field(default_factory=list)  # result CSVs required on exit 0/1
    columns: list = field(default_factory=lambda: list(CONTRACT_COLUMNS))
    refuse: str = ""  # why this input must end with exit 2 ("" = either way)
    rows: object = None  # callable(rows, code) -> problem text or ""
    closed_stdout: bool = False
    prepare: object = None  # callable(folder) run after the files are written


def _snapshot(folder: Path) -> dict:
    out = {}
    for path in folder.rglob("*"):
        with contextlib.suppress(OSError):
            out[str(path.relative_to(folder))] = path.stat().st_mtime_ns
    return out


def _describe(inp: Input, folder: Path, code, stdout: str, stderr: str) -> str:
    parts = [f"beadcol {' '.join(map(_shell, inp.argv))}   (in {folder})"]
    for name, text in inp.files.items():
        body = text.decode("utf-8", "replace") if isinstance(text, bytes) else text
        body = body if len(body) < 1500 else body[:1500] + "\n..."
        parts.append(f"--- {name}:\n{body.rstrip()}")
    parts.append(f"--- exit {code!r}; stdout (end): {stdout[-300:].strip()!r}")
    parts.append(f"--- stderr (end): {stderr[-900:].strip()!r}")
    return "\n".join(parts)


def _shell(arg) -> str:
    text = str(arg)
    return text if re.fullmatch(r"[\w./=:+,@%-]+", text) else repr(text)


def _read_rows(path: Path) -> tuple[list, list]:
    with open(path, newline="", encoding="utf-8") as handle:
        reader = csv.DictReader(handle)
        return list(reader.fieldnames or []), list(reader)


def verdict_failed(stdout: str) -> bool:
    """Whether a command's verdict line says a gating comparison failed (its exit is 1)."""
    return any(line.startswith("FAIL: ") for line in stdout.splitlines())


def judge(inp: Input, folder: Path, code, stdout: str, stderr: str) -> str:
    """The problem with one outcome, or "" when it keeps the rule."""
    if code == TIMED_OUT:
        return f"HANG: no exit within the time limit of {LIMIT:g} s"
    if "Traceback (most recent call last)" in stderr:
        last = [ln for ln in stderr.strip().splitlines() if ln.strip()][-1:]
        return f"TRACEBACK (exit {code}): {last[0] if last else ''}"
    if code not in (0, 1, 2):
        return f"EXIT CODE {code!r} is none of 0, 1, 2"
    if code == 2:
        lines = stderr.rstrip("\n").split("\n")
        if len(lines) != 1 or not lines[0].strip():
            return f"EXIT 2 WITH {len(lines)} LINES on stderr instead of one"
        return ""
    if inp.refuse:
        return f"ACCEPTED (exit {code}) an input that must be refused: {inp.refuse}"
    for name in inp.results:
        path = folder / name
        if not path.is_file():
            return f"EXIT {code} WITHOUT THE RESULT FILE {name}"
        try:
            header, rows = _read_rows(path)
        except (OSError, UnicodeDecodeError, csv.Error) as err:
            return f"EXIT {code} WITH AN UNREADABLE {name}: {err}"
        missing = [c for c in inp.columns if c not in header]
        if missing:
            return f"EXIT {code}: {name} lacks the columns {', '.join(missing[:6])}"
        if inp.rows is not None and name == inp.results[0]:
            if code == 1 and verdict_failed(stdout):  # a gating comparison failed: exit 1 too
                code = 1 if any(r["status"] == "failed" for r in rows) else 0
            problem = inp.rows(rows, code)
            if problem:
                return problem
    return ""


def run_input(inp: Input, test: str) -> tuple:
    """Write the files into a fresh folder, invoke, judge; record or raise a violation."""
    folder = Path(tempfile.mkdtemp(prefix="beadcol_fuzz_"))
    try:
        for name, text in inp.files.items():
            path = folder / name
            path.parent.mkdir(parents=True, exist_ok=True)
            if isinstance(text, bytes):
                path.write_bytes(text)
            else:
                path.write_text(text, encoding="utf-8")
        if inp.prepare is not None:
            inp.prepare(folder)
        before = _snapshot(folder)
        code, stdout, stderr = invoke(inp.argv, folder, closed_stdout=inp.closed_stdout)
        problem = judge(inp, folder, code, stdout, stderr)
        if not problem and code == 2:
            after = _snapshot(folder)
            changed = sorted(k for k, v in after.items() if before.get(k) != v)
            if changed:
                problem = f"EXIT 2 BUT WROTE {', '.join(changed[:5])}"
        entry = _entry(test)
        entry["inputs"] += 1
        label = f"exit {code}" if code in (0, 1, 2) else str(code)
        entry["codes"][label] = entry["codes"].get(label, 0) + 1
        if problem:
            violation(test, problem + "\n" + _describe(inp, folder, code, stdout, stderr))
        return code, stdout, stderr, folder
    finally:
        _chmod_back(folder)
        shutil.rmtree(folder, ignore_errors=True)


def violation(test: str, text: str) -> None:
    _entry(test)["violations"].append(text)
    if LOG:
        with open(LOG, "a") as handle:
            handle.write(json.dumps({"test": test, "violation": text}) + "\n")
    if not COLLECT:
        raise AssertionError(text)


def _chmod_back(folder: Path) -> None:
    for path in [folder, *folder.rglob("*")]:
        with contextlib.suppress(OSError):
            if path.is_dir():
                path.chmod(0o755)


# --- row checks -----------------------------------------------------------------------------


def _float(text) -> float:
    try:
        return float(text)
    except (TypeError, ValueError):
        return math.nan


def row_problems(
    rows, code, *, engines=None, response=True, timing=None, onset=False, n_beads=None, labels=False
) -> str:
    """Well-formed rows: statuses, messages, exit code, finite numbers of the ok rows.

    timing = (transient_periods, periods) of the scene when known: an ok time-domain row
    must have measured at least one drive period.
    """
    if not rows:
        return f"EXIT {code} WITH NO ROWS"
    if engines is not None and sorted(r["engine"] for r in rows) != sorted(engines):
        return f"ROWS FOR {sorted(r['engine'] for r in rows)}, engines asked {sorted(engines)}"
    failed = [r for r in rows if r["status"] == "failed"]
    odd = [r for r in rows if r["status"] not in ("ok", "unsteady", "failed")]
    if odd:
        return f"A ROW WITH STATUS {odd[0]['status']!r}"
    if any(not r["message"].strip() for r in rows if r["status"] != "ok"):
        return "A FAILED OR UNSTEADY ROW WITHOUT A MESSAGE"
    if code != (1 if failed else 0):
        return f"EXIT {code} WITH {len(failed)} FAILED ROWS OF {len(rows)}"
    for r in rows:
        if r["status"] == "failed":
            continue
        where = f"{r['engine']} row {r.get('case', '')!s}".strip()
        if n_beads is not None and _float(r["n_beads"]) != n_beads:
            return f"WRONG ROW: {where} has n_beads {r['n_beads']}, the scene {n_beads}"
        if onset:
            gamma_c = _float(r.get("Gamma_c"))
            if not (math.isfinite(gamma_c) and gamma_c > 0):
                return f"SILENTLY WRONG: ok onset {where} with Gamma_c = {r.get('Gamma_c')}"
            continue
        if not response:
            continue
        rinv = _float(r["reciprocal_response"])
        if not (math.isfinite(rinv) and rinv > 0):
            return f"SILENTLY WRONG: ok {where} with R^-1 = {r['reciprocal_response']!r}"
        if not math.isfinite(_float(r["response_phase"])):
            return f"SILENTLY WRONG: ok {where} with phase {r['response_phase']}"
        if timing is not None and r["engine"] in ("native", "lammps"):
            transient, periods = timing
            dt, steps, omega = _float(r["dt"]), _float(r["steps"]), _float(r["omega"])
            period = 2 * math.pi / omega
            transient = max(transient, _float(r.get("transient_periods", transient)))
            window = steps * dt - transient * period
            if window < period - 2 * dt:
                return (
                    f"SILENTLY WRONG: ok {where}: R^-1 = {rinv:.6g} measured over "
                    f"{window / period:.3g} drive periods (run.periods = {periods!r})"
                )
        if labels:
            problem = _label_problem(r, where)
            if problem:
                return problem
    return ""


LABEL_COLUMNS = {"drive.Omega": "Omega", "drive.Gamma": "Gamma", "drive.amplitude": "amplitude",
                 "column.b": "b", "column.n_beads": "n_beads",
                 "drive.kind": "drive_kind"}  # fmt: skip


def _label_problem(row: dict, where: str) -> str:
    """A campaign row must have the values its case label (the coordinates) says."""
    for item in row.get("case", "").split(" "):
        key, _, value = item.partition("=")
        column = LABEL_COLUMNS.get(key)
        if column is None or column not in row:
            continue
        expected, got = _float(value), _float(row[column])
        if math.isnan(expected):
            same = value == row[column]
        else:
            same = math.isclose(expected, got, rel_tol=1e-6, abs_tol=1e-12)
        if not same:
            return f"SILENTLY WRONG: {where}: its label says {key}={value}, the row has {got!r}"
    return ""

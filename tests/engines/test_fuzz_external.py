"""Fuzzing engines files and external codes against the rule users rely on.

Every input ends with exit 0 or 1 and well-formed rows (a failed row says why, in one line
of printable text), or with exit 2 and exactly one line on stderr naming the engines file
(or the ``--engine`` flag) and nothing written; never a traceback or ``internal error``,
never a hang beyond the time limit, and no process of the code left running after it.

Generated inputs (hypothesis), in the style of ``tests/cli/test_fuzz.py`` (in-process calls of
``beadcol.harness.cli.main``, a fresh folder each, a time limit per input):

- engines files: random names (built-ins' and plug-ins' included), keys, kinds, commands
  and time limits of every TOML type (NaN, infinities, huge and tiny numbers, strings,
  booleans, arrays, tables, dates), broken structure, text that is not TOML or not UTF-8,
  a folder or a missing file; run through ``info`` or ``run``;
- fake codes: shell scripts named in an engines file that answer ``-h`` with LAMMPS'
  banner (or garbage, a bad date, no GRANULAR, a signal, a hang past the probe's limit),
  then print random bytes or megabytes, leave children (some ignoring SIGTERM) behind,
  hang past their ``timeout_s``, exit with any status or die by a signal, and write a
  heights file that is random bytes, ragged, of the wrong shape, enormous, or (with
  ``/usr/bin/lmp``) the real run's record corrupted.

The grace between SIGTERM and SIGKILL and the probe's time limit are shortened for the
fuzz (``GRACE_S`` 0.5 s, ``PROBE_TIMEOUT_S`` 1 s; beadcol's own are 5 s and 60 s).

Size: 45 engines files, 45 fake codes and 8 known inputs, about 50 s on two cores.
Environment: ``BEADCOL_FUZZ_SCALE=k`` (every ``max_examples`` times k),
``BEADCOL_FUZZ_LIMIT=s`` (the time limit per input, default 20 s).
"""

from __future__ import annotations

import contextlib
import csv
import datetime
import json
import math
import os
import re
import shutil
import signal
import sys
import tempfile
import time
from pathlib import Path

import pytest
from conftest import toml_key, toml_value
from fuzz_judge import TIMED_OUT
from fuzz_judge import invoke as fuzz_invoke
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st
from support import alive

from beadcol.harness.engines import process as external
from beadcol.harness.engines.registry import ENGINES_FILE

LIMIT = float(os.environ.get("BEADCOL_FUZZ_LIMIT", "20"))
SCALE = float(os.environ.get("BEADCOL_FUZZ_SCALE", "1"))
LMP = shutil.which("lmp", path="/usr/bin")
SMALL = [
    "--set=column.n_beads=3",
    "--set=run.transient_periods=1",
    "--set=run.periods=1",
    "--set=run.steady=false",
]
SETTINGS = dict(deadline=None, database=None, phases=[Phase.generate], derandomize=False,
                suppress_health_check=list(HealthCheck))  # fmt: skip
STATS: dict[str, dict[str, int]] = {}
BANNER = ("Large-scale Atomic/Molecular Massively Parallel Simulator - 29 Sep 2021 - Update 2\n"
          "* Pair styles: granular gran/hertz/history\n* Fix styles: wall/gran\n")  # fmt: skip


def examples(n: int) -> int:
    return max(1, int(n * SCALE))


def rare(draw, percent: int) -> bool:
    """True in about ``percent`` % of the examples (hypothesis favours small integers)."""
    return draw(st.integers(0, 99)) >= 100 - percent


def invoke(argv: list, cwd: Path, limit: float = LIMIT) -> tuple:
    """fuzz_judge's ``invoke`` (in-process, its time limit), the engines file not outliving it."""
    old_env = os.environ.get(ENGINES_FILE)
    try:
        return fuzz_invoke(argv, cwd, limit=limit)
    finally:
        if old_env is None:
            os.environ.pop(ENGINES_FILE, None)
        else:
            os.environ[ENGINES_FILE] = old_env


@pytest.fixture(scope="module", autouse=True)
def shortened(request):
    """Shorter grace and probe limit; warm numba and the probes outside any time limit;
    print the counts at the end."""
    saved = external.GRACE_S, external.PROBE_TIMEOUT_S
    external.GRACE_S, external.PROBE_TIMEOUT_S = 0.5, 1.0
    folder = Path(tempfile.mkdtemp(prefix="beadcol_fuzzx_warm_"))
    try:
        code = fake_script(folder, "warm", 'echo "$$" >> /dev/null', "exit 1")
        (folder / "e.toml").write_text(
            f'[engine.warm]\nkind = "lammps-executable"\ncommand = ["{code}"]\n'
        )
        argv = ["--engines", "e.toml", "run", "paper", *SMALL, "--engine", "native",
                "--engine", "warm", "--out", "r.csv"]  # fmt: skip
        result = invoke(argv, folder, limit=900)
        assert result[0] == 1, result
        assert invoke(["--engines", "e.toml", "info"], folder, limit=900)[0] in (0, 1)
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    start = time.perf_counter()
    yield
    external.GRACE_S, external.PROBE_TIMEOUT_S = saved
    lines = [f"beadcol external fuzz: {time.perf_counter() - start:.0f} s, limit {LIMIT:g} s"]
    for name, codes in STATS.items():
        text = ", ".join(f"{k}: {v}" for k, v in sorted(codes.items()))
        lines.append(f"  {name:16} {sum(codes.values()):4} inputs ({text})")
    capture = request.config.pluginmanager.get_plugin("capturemanager")
    with capture.global_and_fixture_disabled() if capture else contextlib.nullcontext():
        print("\n" + "\n".join(lines), file=sys.stderr)


# --- the rule ---------------------------------------------------------------------------------


def _left(folder: Path, seconds: float = 3.0) -> list[int]:
    """The processes the fakes recorded (``pids``) that still run after seconds."""
    path = folder / "pids"
    pids = [int(p) for p in path.read_text().split() if p.isdigit()] if path.exists() else []
    deadline = time.monotonic() + seconds
    while alive(pids) and time.monotonic() < deadline:
        time.sleep(0.05)
    left = alive(pids)
    for pid in left:  # the violation is reported; the machine is not left busy
        with contextlib.suppress(OSError):
            os.kill(pid, signal.SIGKILL)
    return left


def judge(argv: list, code, stdout: str, stderr: str, folder: Path, engines: list | None):
    """The problem with one outcome, or '' when it keeps the rule."""
    if code == TIMED_OUT:
        return f"HANG: no exit within {LIMIT:g} s"
    if "Traceback (most recent call last)" in stderr:
        return f"TRACEBACK: {stderr.strip().splitlines()[-1]}"
    if "internal error" in stderr:
        return f"INTERNAL ERROR: {stderr.strip()}"
    if code not in (0, 1, 2):
        return f"EXIT CODE {code!r}"
    left = _left(folder)
    if left:
        return f"PROCESSES LEFT RUNNING: {left}"
    if code == 2:
        lines = stderr.rstrip("\n").split("\n")
        if len(lines) != 1 or not lines[0].startswith("beadcol: "):
            return f"EXIT 2 WITH {len(lines)} LINES: {stderr!r}"
        if "e.toml" not in lines[0] and "--engine" not in lines[0]:
            return f"EXIT 2 NOT NAMING THE ENGINES FILE: {lines[0]!r}"
        if (folder / "r.csv").exists():
            return "EXIT 2 BUT WROTE r.csv"
        return ""
    if "run" not in argv:
        return ""
    if not (folder / "r.csv").is_file():
        return f"EXIT {code} WITHOUT r.csv"
    with open(folder / "r.csv", newline="", encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle))
    if engines is not None and sorted(r["engine"] for r in rows) != sorted(engines):
        return f"ROWS FOR {[r['engine'] for r in rows]}, ASKED {engines}"
    failed = [r for r in rows if r["status"] != "ok"]
    if code != (1 if failed else 0):
        return f"EXIT {code} WITH {len(failed)} FAILED ROWS"
    for row in rows:
        message = row["message"]
        if row["status"] not in ("ok", "failed"):
            return f"STATUS {row['status']!r}"
        if row["status"] == "failed" and not message.strip():
            return "A FAILED ROW WITHOUT A REASON"
        if not message.isprintable() or len(message) > 3000:
            return f"A REASON THAT IS NOT ONE SHORT PRINTABLE LINE: {message[:300]!r}"
        if re.search(r"UnicodeDecodeError|Traceback|TypeError|IndexError|KeyError", message):
            return f"A REASON THAT IS A PYTHON ERROR, NOT THE CODE'S: {message[:300]!r}"
        if row["status"] == "ok":
            r = float(row["reciprocal_response"] or "nan")
            if not (math.isfinite(r) and r > 0):
                return f"AN OK ROW WITH R^-1 = {r!r}"
    return ""


def run_input(test: str, files: dict, argv: list, engines: list | None = None,
              prepare=None):  # fmt: skip
    """Write the files into a fresh folder, invoke, judge; raise on a violation; the code."""
    folder = Path(tempfile.mkdtemp(prefix="beadcol_fuzzx_"))
    try:
        for name, content in files.items():
            path = folder / name
            if isinstance(content, bytes):
                path.write_bytes(content)
            else:
                path.write_text(content, encoding="utf-8")
        if prepare is not None:
            prepare(folder)
        code, stdout, stderr = invoke(argv, folder)
        problem = judge(argv, code, stdout, stderr, folder, engines)
        counts = STATS.setdefault(test, {})
        label = f"exit {code}" if code in (0, 1, 2) else str(code)
        counts[label] = counts.get(label, 0) + 1
        if problem:
            shown = {k: (v[:1500] if isinstance(v, str) else v[:300]) for k, v in files.items()}
            raise AssertionError(
                f"{problem}\nbeadcol {' '.join(map(str, argv))}   (in {folder})\n"
                f"files: {shown}\nexit {code!r}\nstdout (end): {stdout[-800:]!r}\n"
                f"stderr (end): {stderr[-800:]!r}"
            )
        return code
    finally:
        for path in [folder, *folder.rglob("*")]:
            with contextlib.suppress(OSError):
                if path.is_dir():
                    path.chmod(0o755)
        shutil.rmtree(folder, ignore_errors=True)


# --- fake codes --------------------------------------------------------------------------------


def fake_script(folder: Path, name: str, answer: str, body: str) -> Path:
    """A shell script recording its pid in ``pids``; ``-h``: answer, else body."""
    path = folder / name
    path.write_text(
        f'#!/bin/sh\necho $$ >> "{folder}/pids"\nfor a; do\n  if [ "$a" = -h ]; then\n'
        f"{answer}\n    exit 0\n  fi\ndone\n{body}\n"
    )
    path.chmod(0o755)
    return path


def says(text: str) -> str:
    return f"cat <<'END'\n{text}END"


ANSWERS = [says(BANNER)] * 8 + [
    says("Large-scale Atomic/Molecular Massively Parallel Simulator - 29 Sep 2021\n"),  # bare
    says("Large-scale Atomic/Molecular Massively Parallel Simulator - 31 Foo 2021 x\n"),
    "cat answer.bin",
    "exit 7",
    "kill -9 $$",
    "sleep 3",  # past the probe's limit, twice
    says(BANNER) + "\nyes 'and more' | head -c 3000000",
]
CORRUPT = [
    "sed -i '5d' top.txt", "sed -i '7s/.*/nan nan nan/' top.txt",
    "printf '\\377\\376\\n' >> top.txt",
    "awk '{print $1}' top.txt > t && mv t top.txt", "head -c 100 top.txt > t && mv t top.txt",
    "awk '/^#/ {print; next} {printf \"%s\", $1; for (i = 2; i <= NF; i++) "
    "printf \" %.17g\", $i * 0.7; print \"\"}' top.txt > t && mv t top.txt",
    "yes '1 2 3' | head -c 20000000 >> top.txt", "sed -i '9s/.*/1e308 -1e308 1e308/' top.txt",
    "true",
]  # fmt: skip
EXITS = ["exit 0", "exit 1", "exit 2", "exit 139", "exit 255", "kill -9 $$", "kill -SEGV $$", ""]
TEXT = st.text(st.characters(blacklist_categories=("Cs",), blacklist_characters="'\\\x00"),
               max_size=40)  # fmt: skip


@st.composite
def action(draw, folder_files: dict) -> str:
    """One thing a fake code does (files it needs are added to folder_files)."""
    kinds = ["bytes", "bytes", "huge", "urandom", "child", "stubborn", "hang", "error",
             "heights", "heights", "table", "real"]  # fmt: skip
    kind = draw(st.sampled_from(kinds))
    n = len(folder_files)
    if kind == "bytes":
        folder_files[f"out{n}.bin"] = draw(st.binary(max_size=4000))
        return f"cat out{n}.bin" + draw(st.sampled_from(["", " >&2"]))
    if kind == "huge":
        line = draw(TEXT)
        size = draw(st.sampled_from([3_000_000, 8_000_000]))
        return f"yes '{line}' | head -c {size}" + draw(st.sampled_from(["", " >&2"]))
    if kind == "urandom":
        return f"head -c {draw(st.integers(0, 3_000_000))} /dev/urandom"
    if kind == "child":
        return 'sleep 30 &\necho $! >> "$PIDS"'
    if kind == "stubborn":
        return ("sh -c 'trap \"\" TERM; echo $$ >> \"$PIDS\"; while :; do sleep 0.1; done' &\n"
                "sleep 0.2")  # fmt: skip
    if kind == "hang":
        return "sleep 30"
    if kind == "error":
        return f"echo 'ERROR: {draw(TEXT)}'"
    if kind == "heights":
        folder_files[f"h{n}.bin"] = draw(st.binary(max_size=3000))
        return f"cat h{n}.bin > top.txt"
    if kind == "table":
        rows = draw(st.integers(0, 40))
        cols = draw(st.integers(1, 4))
        numbers = st.floats(allow_nan=True, allow_infinity=True)
        lines = [" ".join(repr(draw(numbers)) for _ in range(cols)) for _ in range(rows)]
        folder_files[f"t{n}.txt"] = "# a table\n" + "\n".join(lines) + "\n"
        return f"cat t{n}.txt > top.txt"
    # real: the real lmp on the deck, its record then corrupted (or a bad exit without it)
    if LMP is None:
        return "echo 'no lmp here' >&2"
    return f'{LMP} "$@" > /dev/null\n{draw(st.sampled_from(CORRUPT))}'


@st.composite
def fake_inputs(draw):
    files: dict = {}
    answer = draw(st.sampled_from(ANSWERS))
    if answer == "cat answer.bin":
        files["answer.bin"] = draw(st.binary(max_size=2000))
    if LMP is not None and rare(draw, 8):  # an honest wrapper: the real run, an ok row
        return files, says(BANNER), f'{LMP} "$@" > /dev/null', 10, [], draw(st.booleans())
    actions = draw(st.lists(action(files), min_size=1, max_size=3))
    ending = draw(st.sampled_from(EXITS))
    body = 'PIDS="$(dirname "$0")/pids"\n' + "\n".join(actions) + "\n" + ending
    timeout = draw(st.sampled_from([0.5, 1, 2, 1e-9]))
    extra = draw(st.sampled_from([[], [], ["-sf", "omp"], ["-nocite"]]))
    with_native = draw(st.booleans())
    return files, answer, body, timeout, extra, with_native


@settings(max_examples=examples(45), **SETTINGS)
@given(fake_inputs())
def _fake_codes(case):
    files, answer, body, timeout, extra, with_native = case

    def prepare(folder):
        code = fake_script(folder, "fake", answer, body)
        words = json.dumps([str(code), *extra])
        (folder / "e.toml").write_text(
            f'[engine.fake]\nkind = "lammps-executable"\ncommand = {words}\ntimeout_s = {timeout}\n'
        )

    engines = ["native", "fake"] if with_native else ["fake"]
    argv = ["--engines", "e.toml", "run", "paper", *SMALL,
            *sum((["--engine", e] for e in engines), []), "--out", "r.csv"]  # fmt: skip
    run_input("fake codes", files, argv, engines, prepare)


def test_fake_codes():
    _fake_codes()


# --- engines files -----------------------------------------------------------------------------

NAMES = st.one_of(
    st.sampled_from(["lmp", "fake", "lammps", "native", "linear", "bessel", "liggghts", "yade",
                     "native-secant", "a-b_c", "9x", "x y", "ü", "", "a.b", "-x", "x" * 200]),
    st.text(st.characters(blacklist_categories=("Cs",)), max_size=8),
)  # fmt: skip
KEYS = st.one_of(
    st.sampled_from(["kind", "command", "timeout_s", "Kind", "commands", "timeout", "env", ""]),
    st.text(st.characters(blacklist_categories=("Cs",)), max_size=6),
)
HOSTILE = [0, -1, 1, 1e-9, 0.5, 2, 600, 1e7, 1e7 + 1, 1e300, 5e-324, 2**63 - 1, -(2**63),
           math.nan, math.inf, -math.inf, -0.0, True, False, "600", "", "nan", [], [1.0], {},
           {"x": 1}, datetime.date(2000, 1, 1), datetime.datetime(2000, 1, 1, 12, 0),
           datetime.time(12, 0)]  # fmt: skip
VALUES = st.one_of(st.sampled_from(HOSTILE), st.floats(), st.integers(-(2**63), 2**63 - 1),
                   st.text(max_size=6))  # fmt: skip


def commands(code: str):
    """Command values: the benign fake, missing ones, wrong types; never a random program."""
    return st.sampled_from([
        [code], [code], [code, "-sf", "omp"], [code, ""], "lmp", [], [""], [1], [code, 2],
        ["no-such-code-x"], ["./missing"], ["/"], ["."], ["notexec.txt"], ["a\x00b"],
        [code, "a\x00b"], [{"x": 1}], [[code]], code,
    ])  # fmt: skip


@st.composite
def engine_spec(draw, code: str):
    """Mostly a fair spec (one hostile value at most), else anything."""
    if not rare(draw, 40):
        spec = {
            "kind": "lammps-executable",
            "command": draw(st.sampled_from([[code], [code, "-nocite"]])),
        }
        if draw(st.booleans()):
            spec["timeout_s"] = draw(st.sampled_from([0.5, 2, 600, 1e-9, 1e7]))
        if rare(draw, 25):
            key = draw(st.sampled_from(["kind", "command", "timeout_s", "env"]))
            spec[key] = draw(VALUES)
        return spec
    spec = {}
    if not rare(draw, 20):
        spec["kind"] = draw(st.sampled_from(["lammps-executable"] * 6 + ["lammps", "", 1, []]))
    if not rare(draw, 20):
        spec["command"] = draw(commands(code))
    if draw(st.booleans()):
        spec["timeout_s"] = draw(VALUES)
    if rare(draw, 10):
        spec[draw(KEYS)] = draw(VALUES)
    return spec


def engines_toml(data: dict) -> str:
    """Nested dicts as TOML: [engine.NAME] tables, other values inline."""
    lines = []
    for key, value in data.items():
        if key == "engine" and isinstance(value, dict):
            for name, spec in value.items():
                if isinstance(spec, dict):
                    lines += ["", f"[engine.{toml_key(name)}]"]
                    lines += [f"{toml_key(k)} = {toml_value(v)}" for k, v in spec.items()]
                else:
                    lines += ["", "[engine]", f"{toml_key(name)} = {toml_value(spec)}"]
        else:
            lines.insert(0, f"{toml_key(key)} = {toml_value(value)}")
    return "\n".join(lines) + "\n"


@st.composite
def engines_inputs(draw):
    code = "fake"  # replaced by the fake's absolute path when written
    kind = draw(st.sampled_from(["tables"] * 8 + ["structure", "text"]))
    names: list[str] = []
    if kind == "tables":
        table = {}
        for _ in range(draw(st.sampled_from([1, 1, 1, 2, 2, 3, 0]))):
            fair = st.sampled_from(["lmp", "fake", "mine", "a-b_c", "L2"])
            name = draw(NAMES if rare(draw, 30) else fair)
            table[name] = draw(engine_spec(code))
        names = list(table)
        data = {"engine": table}
        if rare(draw, 10):
            data[draw(st.sampled_from(["engines", "x", "campaign"]))] = draw(VALUES)
        text = engines_toml(data)
    elif kind == "structure":
        text = draw(st.sampled_from([
            "engine = 1\n", "[engine]\nlmp = 3\n", "[engine]\n", "", "[engine.a.b]\nkind = 1\n",
            "[[engine]]\nkind = 1\n", "[engine.x]\n", 'x = "y"\n',
            '[engine.x]\nkind = "lammps-executable"\ncommand = ["fake"]\n[engine.x]\n',
        ]))  # fmt: skip
    else:
        text = draw(st.one_of(st.binary(max_size=200), st.sampled_from([
            b"\xff\xfe[engine.x]\n", b"[engine.x\n", b"[engine.x]\nkind = \"lammps-executable\n",
            b"\x00" * 10,
            '[engine.ü]\nkind = "lammps-executable"\ncommand = ["fake"]\n'.encode(),
        ])))  # fmt: skip
    command = draw(st.sampled_from(["info"] + ["run"] * 3))
    engine = draw(st.sampled_from(names)) if names and not rare(draw, 20) else "native"
    where = draw(st.sampled_from(["e.toml"] * 18 + ["missing.toml", "folder"]))
    return text, command, engine, where


@settings(max_examples=examples(45), **SETTINGS)
@given(engines_inputs())
def _engines_files(case):
    text, command, engine, where = case

    def prepare(folder):
        code = fake_script(folder, "fake", says(BANNER), "echo 'ERROR: benign fake'; exit 1")
        (folder / "notexec.txt").write_text("not a program\n")
        (folder / "folder").mkdir()
        body = text.replace('"fake"', json.dumps(str(code))) if isinstance(text, str) else text
        if isinstance(body, bytes):
            (folder / "e.toml").write_bytes(body)
        else:
            (folder / "e.toml").write_text(body, encoding="utf-8")

    argv = ["--engines", where, "info"]
    if command == "run":
        argv = ["--engines", where, "run", "paper", *SMALL, "--engine", engine, "--out", "r.csv"]
    run_input("engines files", {}, argv, None, prepare)


def test_engines_files():
    _engines_files()


# --- known hostile inputs ----------------------------------------------------------------------

KNOWN = {
    "builtin name": ('[engine.lammps]\nkind = "lammps-executable"\ncommand = ["FAKE"]\n', 2),
    "nan time limit": ('[engine.x]\nkind = "lammps-executable"\ncommand = ["FAKE"]\n'
                       "timeout_s = nan\n", 2),
    "inf time limit": ('[engine.x]\nkind = "lammps-executable"\ncommand = ["FAKE"]\n'
                       "timeout_s = inf\n", 2),
    "nul in command": ('[engine.x]\nkind = "lammps-executable"\ncommand = ["FA\\u0000KE"]\n', 2),
    "tiny time limit": ('[engine.x]\nkind = "lammps-executable"\ncommand = ["FAKE"]\n'
                        "timeout_s = 5e-324\n", 1),
    "folder as command": ('[engine.x]\nkind = "lammps-executable"\ncommand = ["/"]\n', 1),
    "not executable": ('[engine.x]\nkind = "lammps-executable"\ncommand = ["NOTEXEC"]\n', 1),
    "missing command": ('[engine.x]\nkind = "lammps-executable"\ncommand = ["no-such-code-q"]\n',
                        1),
}  # fmt: skip


@pytest.mark.parametrize("name", list(KNOWN))
def test_known_input(name):
    text, expected = KNOWN[name]

    def prepare(folder):
        code = fake_script(folder, "fake", says(BANNER), "echo 'ERROR: benign fake'; exit 1")
        (folder / "notexec.txt").write_text("not a program\n")
        body = text.replace("FAKE", str(code)).replace("NOTEXEC", str(folder / "notexec.txt"))
        (folder / "e.toml").write_text(body)

    argv = ["--engines", "e.toml", "run", "paper", *SMALL, "--engine",
            "lammps" if name == "builtin name" else "x", "--out", "r.csv"]  # fmt: skip
    assert run_input("known", {}, argv, None, prepare) == expected

"""Small things a user hits on the command line: --version, progress bars, --debug, the
bench's time estimate, and CSV numbers in their shortest exact form."""

from __future__ import annotations

import os
import re
import struct
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pandas as pd
import pytest

import beadcol
from beadcol.harness import cli
from beadcol.harness.cli import about
from beadcol.harness.progress import ENV, bars_allowed
from beadcol.harness.studies.study import Outcome

REPO = Path(__file__).resolve().parents[2]


def beadcol_cmd(*args, env=None, timeout=120) -> subprocess.CompletedProcess:
    """``beadcol ARGS`` as a subprocess (standard error a pipe, not a terminal)."""
    return subprocess.run([sys.executable, "-m", "beadcol", *map(str, args)], cwd=REPO,
                          capture_output=True, text=True, timeout=timeout, env=env)  # fmt: skip


@pytest.fixture
def clean_env(monkeypatch):
    """main() writes BEADCOL_PROGRESS into the environment: put it back afterwards."""
    monkeypatch.delenv(ENV, raising=False)
    return monkeypatch


# --------------------------------------------------------------------------- --version


def test_version_prints_the_package_version():
    done = beadcol_cmd("--version")
    assert done.returncode == 0, done.stderr
    assert done.stdout == f"beadcol {beadcol.__version__}\n"
    assert done.stderr == ""


# ----------------------------------------------------------------------- progress bars

TINY = """\
[campaign]
name = "tiny"
scene = "scene.toml"
engines = ["linear"]

[[axis]]
key = "drive.Omega"
values = [0.5, 1.0]
"""
SCENE = """\
[column]
n_beads = 5
length = 50.0
kappa = 2000.0
b = 0.03
density = 2500.0

[drive]
kind = "bead"
amplitude = 1.0e-4
Omega = 1.0
"""


def test_no_progress_decides_for_the_process_and_its_workers(clean_env):
    """--no-progress writes BEADCOL_PROGRESS=0, which a process started afterwards reads."""
    assert cli.main(["--no-progress", "list"]) == 0
    assert os.environ[ENV] == "0"
    assert not bars_allowed()
    code = "from beadcol.harness.progress import bars_allowed; print(bars_allowed())"
    child = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert child.stdout.strip() == "False", child.stderr


def test_progress_follows_whether_stderr_is_a_terminal(clean_env):
    clean_env.setattr("beadcol.harness.progress.stderr_is_terminal", lambda: True)
    assert cli.main(["list"]) == 0
    assert os.environ[ENV] == "1"
    assert bars_allowed()
    assert cli.main(["--no-progress", "list"]) == 0  # the flag wins over a terminal
    assert os.environ[ENV] == "0"
    clean_env.delenv(ENV)
    clean_env.setattr("beadcol.harness.progress.stderr_is_terminal", lambda: False)
    assert cli.main(["list"]) == 0
    assert os.environ[ENV] == "0"
    assert not bars_allowed()


def test_an_explicit_variable_is_kept_unless_no_progress(clean_env):
    clean_env.setenv(ENV, "1")
    assert cli.main(["list"]) == 0
    assert os.environ[ENV] == "1"
    assert cli.main(["--no-progress", "list"]) == 0
    assert os.environ[ENV] == "0"


def test_the_bars_ask_the_one_decision(clean_env):
    """The sweep's and the work-precision study's bars are disabled when bars are off."""
    from beadcol.harness.campaigns.sweep import _bar as sweep_bar
    from beadcol.harness.studies.workprecision import _bar as study_bar

    for value, disabled in (("0", True), ("1", False)):
        clean_env.setenv(ENV, value)
        for bar in (sweep_bar(3, 0, True), study_bar(3, True)):
            assert bar.disable is disabled
            bar.close()
    assert sweep_bar(3, 0, False).disable  # a caller that asks for none gets none


def test_a_sweep_into_a_pipe_draws_no_bar(tmp_path):
    """Standard error a pipe: no bar (BEADCOL_PROGRESS=1 forces it: the control), and none
    with --no-progress even then."""
    (tmp_path / "scene.toml").write_text(SCENE)
    (tmp_path / "tiny.toml").write_text(TINY)
    unset = {k: v for k, v in os.environ.items() if k != ENV}
    forced = {**unset, ENV: "1"}
    runs = {"pipe": ([], unset), "forced": ([], forced), "flag": (["--no-progress"], forced)}
    with ThreadPoolExecutor(3) as pool:
        futures = {name: pool.submit(beadcol_cmd, *flags, "sweep", tmp_path / "tiny.toml",
                                     "--out", tmp_path / name, "--workers", 1, env=env)
                   for name, (flags, env) in runs.items()}  # fmt: skip
        done = {name: f.result() for name, f in futures.items()}
    for name, result in done.items():
        assert result.returncode == 0, (name, result.stderr)
    assert "cases: 100%" in done["forced"].stderr
    assert done["pipe"].stderr == "", done["pipe"].stderr
    assert done["flag"].stderr == "", done["flag"].stderr


# ----------------------------------------------------------------------------- --debug


def _boom(args):
    raise RuntimeError("planted")


def test_internal_error_is_one_line_without_debug(clean_env, capsys):
    clean_env.setattr(cli, "cmd_list", _boom)
    assert cli.main(["list"]) == cli.EXIT_CHECK
    err = capsys.readouterr().err
    assert err == "beadcol: internal error: RuntimeError: planted\n"


def test_debug_prints_the_traceback_then_the_line(clean_env, capsys):
    clean_env.setattr(cli, "cmd_list", _boom)
    assert cli.main(["--debug", "list"]) == cli.EXIT_CHECK
    err = capsys.readouterr().err
    assert err.startswith("Traceback (most recent call last):\n"), err
    assert 'raise RuntimeError("planted")' in err
    assert "in _boom" in err
    assert err.splitlines()[-1] == "beadcol: internal error: RuntimeError: planted"


def test_debug_leaves_input_errors_one_line(clean_env, capsys):
    assert cli.main(["--debug", "run", "no-such-scene"]) == cli.EXIT_INPUT
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "Traceback" not in err


# ---------------------------------------------------------------------- bench estimate


def fake_run(calls: list, name: str, passed: bool = True):
    """A study's run that records its call in calls and finds what it checks, or not."""

    def run(settings, out, quick):
        calls.append((name, quick))
        return Outcome({}, [], f"{name}: what it found", passed)

    return run


@pytest.fixture
def fake_studies(clean_env):
    """Every study's run (``run`` of its module) replaced by one that records its call."""
    calls = []
    for name, study in cli.STUDIES.items():
        clean_env.setattr(f"{study.module}.run", fake_run(calls, name))
    return calls


def test_every_study_has_an_estimate():
    assert set(about.STUDY_SECONDS) == set(cli.STUDIES)
    for full, quick in about.STUDY_SECONDS.values():
        assert 0 < quick <= full


def _seconds(text: str) -> float:
    number, unit = re.fullmatch(r"about (\d+) (s|minutes)", text).groups()
    return float(number) * (60 if unit == "minutes" else 1)


@pytest.mark.parametrize("quick", [False, True])
def test_bench_says_how_long_before_it_starts(fake_studies, capsys, tmp_path, quick):
    """One line first: the studies, this run's time, the other mode's, and --only."""
    args = ["bench", "--out", str(tmp_path / "b")] + (["--quick"] if quick else [])
    assert cli.main(args) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[1] == "--- precision ---"  # before the first study
    found = re.fullmatch(r"running (\d+) studies( \(--quick\))?: (.*); (about \d+ \w+) on 2 "
                         r"cores \((in full|--quick): (about \d+ \w+)\); --only NAME runs one",
                         lines[0])  # fmt: skip
    assert found, lines[0]
    count, flag, names, this, other_mode, other = found.groups()
    assert int(count) == len(cli.STUDIES)
    assert names == ", ".join(cli.STUDIES)
    assert bool(flag) is quick
    assert other_mode == ("in full" if quick else "--quick")
    full = sum(f for f, _ in about.STUDY_SECONDS.values())
    brief = sum(q for _, q in about.STUDY_SECONDS.values())
    mine, theirs = (brief, full) if quick else (full, brief)
    assert abs(_seconds(this) - mine) <= 30
    assert abs(_seconds(other) - theirs) <= 30
    assert [s for s, _ in fake_studies] == list(cli.STUDIES)
    assert all(q is quick for _, q in fake_studies)


def test_bench_with_only_runs_without_the_estimate(fake_studies, capsys, tmp_path):
    assert cli.main(["bench", "--only", "speed", "--out", str(tmp_path / "b")]) == 0
    out = capsys.readouterr().out
    assert out.startswith("--- speed ---\nPASS: speed: what it found\n")
    assert fake_studies == [("speed", False)]


def test_bench_exits_1_when_a_study_fails(fake_studies, clean_env, capsys, tmp_path):
    """A laws study that does not find what it checks: its verdict line, and exit 1."""
    clean_env.setattr(f"{cli.STUDIES['laws'].module}.run", fake_run(fake_studies, "laws", False))
    assert cli.main(["bench", "--only", "speed", "--only", "laws",
                     "--out", str(tmp_path / "b")]) == 1  # fmt: skip
    lines = capsys.readouterr().out.splitlines()
    assert "FAIL: laws: what it found" in lines
    assert lines[-1] == "FAIL: 1 of 2 studies did not find what they check: laws"


# ---------------------------------------------------------------------- CSV numbers

AWKWARD = [1e-6, 0.1, 1 / 3, 5e-324, 1.7976931348623157e308, -0.0, 2.2250738585072014e-308,
           0.6004071203688052, 1e-12, 123456789.0, float("inf"), -float("inf")]  # fmt: skip


def _bits(x: float) -> bytes:
    return struct.pack("<d", x)


def test_csv_floats_read_back_bit_for_bit(tmp_path):
    from beadcol.harness.output import write_table

    frame = pd.DataFrame({"x": AWKWARD + [float("nan")], "label": ["a"] * (len(AWKWARD) + 1)})
    path = tmp_path / "t.csv"
    write_table(path, frame)
    back = pd.read_csv(path)
    assert [_bits(v) for v in back.x[:-1]] == [_bits(v) for v in AWKWARD]
    assert pd.isna(back.x.iloc[-1])
    lines = path.read_text().splitlines()
    assert lines[1] == "1e-06,a"  # not 9.9999999999999995e-07
    assert lines[2] == "0.1,a"
    assert lines[3] == "0.3333333333333333,a"
    assert lines[6] == "-0.0,a"
    assert lines[-1] == ",a"  # NaN: an empty field


def test_csv_numbers_of_numpy_columns_are_plain(tmp_path):
    """Columns of numpy floats are written as numbers, never as ``np.float64(...)``."""
    import numpy as np

    from beadcol.harness.output import write_table

    path = tmp_path / "t.csv"
    write_table(path, pd.DataFrame({"x": np.array([1e-6, 2.5]), "n": [1, 2]}))
    assert path.read_text() == "x,n\n1e-06,1\n2.5,2\n"


# ------------------------------------------------------------------ info: programs' paths


def test_info_prints_the_resolved_path_of_each_command(tmp_path):
    """``beadcol info``: an engines-file command as configured, its program's absolute path
    (``shutil.which``), and ``not found`` for a program that is not on PATH."""
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    program = bin_dir / "fake-lmp"
    program.write_text("#!/bin/sh\nexit 0\n")  # on PATH, but not LAMMPS: unavailable
    program.chmod(0o755)
    engines = tmp_path / "engines.toml"
    engines.write_text('[engine.mine]\nkind = "lammps-executable"\ncommand = ["fake-lmp"]\n\n'
                       '[engine.gone]\nkind = "lammps-executable"\n'
                       'command = ["beadcol-no-such-program"]\n')  # fmt: skip
    env = {**os.environ, "PATH": f"{bin_dir}{os.pathsep}{os.environ.get('PATH', '')}"}
    done = beadcol_cmd("--engines", engines, "info", env=env)
    assert done.returncode == 1, done.stderr  # both engines are unavailable
    lines = [line.strip() for line in done.stdout.splitlines()]
    assert "command: fake-lmp" in lines
    found = [line for line in lines if line.startswith("path of fake-lmp: ")]
    assert len(found) == 1, done.stdout
    path = Path(found[0].removeprefix("path of fake-lmp: "))
    assert path.is_absolute()
    assert path.samefile(program)
    assert "path of beadcol-no-such-program: not found" in lines


@pytest.mark.parametrize("kind", ["[]", "{}", "3", '"lammps"'])
def test_an_engines_file_kind_of_any_type_is_refused_on_one_line(tmp_path, kind):
    """``kind = []`` in an engines file was an internal error (unhashable list); any kind
    that is not one of registry.KINDS is exit 2 with one line naming the file and key."""
    engines = tmp_path / "e.toml"
    engines.write_text(f'[engine.mine]\nkind = {kind}\ncommand = ["x"]\n')
    done = subprocess.run([sys.executable, "-m", "beadcol", "--engines", str(engines), "info"],
                          capture_output=True, text=True, timeout=120)  # fmt: skip
    assert done.returncode == 2, done.stderr
    assert done.stderr.count("\n") == 1
    assert f"{engines}: engine.mine.kind: must be 'lammps-executable' or 'command'" in done.stderr

"""A hostile but fair user: inputs that once gave wrong results, tracebacks or hangs.

Each gives exit 2 with one line on standard error naming the file (or flag) and the key,
writes nothing, and is refused quickly; or, for faults of the run, one line and a clean
state from which a rerun completes.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from support import REPO, beadcol
from test_sweep import by_key, campaign_keys, campaign_text, result_rows

SMALL = {
    "column.n_beads": 5,
    "column.length": 2.5,
    "run.transient_periods": 1,
    "run.periods": 2,
    "run.steady": False,
}
SHRINK = [f"--set={k}={str(v).lower()}" for k, v in SMALL.items()]  # TOML: false
OMEGA = {"key": "drive.Omega", "values": [1.0, 2.0]}


def refused(result: subprocess.CompletedProcess, *words: str) -> str:
    """The one line of a refusal (exit 2), checked to hold each of words."""
    assert result.returncode == 2, result.stdout + result.stderr
    lines = result.stderr.splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("beadcol: ")
    for word in words:
        assert word in lines[0], lines[0]
    return lines[0]


def campaign(tmp_path: Path, text: str, name: str = "c.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def sweep_refused(tmp_path: Path, text: str, *words: str) -> str:
    out = tmp_path / "out"
    line = refused(beadcol("sweep", campaign(tmp_path, text), "--out", out), *words)
    assert not out.exists(), "a refused campaign wrote its folder"
    return line


@pytest.mark.parametrize(
    ("axes", "sets", "words"),
    [
        ([OMEGA, {"key": "drive.Omega", "values": [3.0]}], {}, ("axis drive.Omega", "twice")),
        ([{"key": "drive.Gamma", "values": [0.1]}, {"key": "drive.amplitude", "values": [1e-5]}],
         {}, ("drive.amplitude", "two forms")),
        ([OMEGA], {"drive.Gamma": 0.1, "drive.amplitude": 1e-5}, ("set drive.amplitude",)),
        ([{"key": "drive.Omega", "values": [1.0, 1.0]}], {}, ("given twice",)),
    ],
)  # fmt: skip
def test_one_quantity_one_axis(tmp_path, axes, sets, words):
    sweep_refused(tmp_path, campaign_text("c", sets=SMALL | sets, axes=axes), *words)


def test_only_values_must_be_on_the_grid(tmp_path):
    text = campaign_text("c", sets=SMALL, axes=[OMEGA], engines=("native", "linear"))
    text = text.replace("[set]", '[only.linear]\n"drive.Omega" = [1.5]\n\n[set]')
    sweep_refused(tmp_path, text, "only.linear.drive.Omega", "1.5 is not a value")


@pytest.mark.parametrize(
    ("table", "words"),
    [
        ('[onset]\ntolerence = 1e-3\n', ("onset.tolerence", "unknown key")),
        ('[onset]\ntolerance = 1e-3\n', ("[onset]", "only for")),
    ],
)  # fmt: skip
def test_onset_keys(tmp_path, table, words):
    text = campaign_text("c", sets=SMALL, axes=[OMEGA]) + table
    if words[0].startswith("onset."):
        text = text.replace("[campaign]\n", '[campaign]\nkind = "onset"\n')
    sweep_refused(tmp_path, text, *words)


def test_spacing_beside_values(tmp_path):
    axis = OMEGA | {"spacing": "log"}
    sweep_refused(tmp_path, campaign_text("c", sets=SMALL, axes=[axis]), "axis[0].values")


@pytest.mark.parametrize("name", ["../escape", "a/b", ".hidden", "x" * 101, ""])
def test_campaign_names_are_not_paths(tmp_path, name):
    text = campaign_text(json.dumps(name)[1:-1], sets=SMALL, axes=[OMEGA])
    sweep_refused(tmp_path, text, "campaign.name")


def test_a_huge_grid_is_refused_at_once(tmp_path):
    axes = [{"key": "drive.Omega", "start": 0.5, "stop": 5.0, "num": 1000},
            {"key": "column.b", "start": 0.0, "stop": 0.1, "num": 1000}]  # fmt: skip
    start = time.monotonic()
    sweep_refused(tmp_path, campaign_text("c", sets=SMALL, axes=axes), "1000000 cases")
    assert time.monotonic() - start < 15


@pytest.mark.parametrize(
    ("setting", "key"),
    [
        ("run.periods=0.3", "run.periods"),
        ("run.periods=1e-6", "run.periods"),
        ("drive.phase=1e17", "drive.phase"),
        ("column.n_beads=1000000000", "column.n_beads"),
        ("column.b=1e10", "column.b"),
        ("column.density=1e300", "column."),
    ],
)  # fmt: skip
def test_values_that_gave_wrong_results_or_tracebacks(tmp_path, setting, key):
    out = tmp_path / "r.csv"
    refused(beadcol("run", "paper", f"--set={setting}", "--out", out), key)
    assert not out.exists()


@pytest.mark.parametrize(
    ("args", "word"),
    [
        (("--workers", "0"), "--workers"),
        (("--scheduler", "not an address"), "--scheduler"),
    ],
)  # fmt: skip
def test_bad_command_line_values(tmp_path, args, word):
    path = campaign(tmp_path, campaign_text("c", sets=SMALL, axes=[OMEGA]))
    refused(beadcol("sweep", path, "--out", tmp_path / "out", *args, timeout=120), word)


def test_output_under_a_file(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    path = campaign(tmp_path, campaign_text("c", sets=SMALL, axes=[OMEGA]))
    for args in (("run", "paper", *SHRINK, "--out", blocker / "r.csv"),
                 ("compare", "paper", *SHRINK, "--out", blocker / "cmp"),
                 ("sweep", path, "--out", blocker / "out")):  # fmt: skip
        refused(beadcol(*args), "--out", "cannot write there")


def test_a_fifo_as_scene_is_refused_not_waited_on(tmp_path):
    fifo = tmp_path / "scene.toml"
    os.mkfifo(fifo)
    refused(beadcol("run", fifo, "--out", tmp_path / "r.csv", timeout=30), "not a regular file")


@pytest.mark.parametrize(
    ("text", "word"),
    [
        ("", "cannot read the baseline"),
        ("case,engine,scene_id\n", "missing columns"),
        ("a,b\n1,2\n", "missing columns"),
        (None, "not numbers"),  # the shipped baseline with a mistyped column
        (None, "no rows"),  # the shipped baseline's header alone
    ],
)  # fmt: skip
def test_bad_baselines_are_refused_before_the_campaign_runs(tmp_path, text, word):
    from beadcol.harness.shipped import shipped_path

    shipped = shipped_path("baseline", "lammps_regression").read_text()
    if text is None and word == "not numbers":
        header, *lines = shipped.splitlines()
        text = "\n".join([header] + [ln.replace(",1e-08,", ",tight,") for ln in lines]) + "\n"
    elif text is None:
        text = shipped.splitlines()[0] + "\n"
    baseline = tmp_path / "baseline.csv"
    baseline.write_text(text)
    start = time.monotonic()
    out = tmp_path / "out"
    result = beadcol("regress", "lammps_regression", "--baseline", baseline, "--out", out)
    refused(result, "baseline.csv", word)
    assert time.monotonic() - start < 20
    assert not out.exists()


@pytest.mark.parametrize("text", ["", "scene_id,engine,status\n", "scene_id,engine,st"])
def test_report_of_an_empty_or_truncated_table(tmp_path, text):
    (tmp_path / "results.csv").write_text(text)
    refused(beadcol("report", tmp_path), "results.csv")


def test_ctrl_c_ends_with_one_line_and_no_process_left(tmp_path):
    from support import children, wait_gone, workers

    slow = SMALL | {"column.n_beads": 20, "run.transient_periods": 20, "run.periods": 600}
    axes = [{"key": "drive.Omega", "start": 1.0, "stop": 2.0, "num": 12}]
    path = campaign(tmp_path, campaign_text("slow", sets=slow, axes=axes))
    out = tmp_path / "out"
    command = [sys.executable, "-m", "beadcol", "sweep", str(path), "--out", str(out),
               "--workers", "2"]  # fmt: skip
    proc = subprocess.Popen(command, cwd=REPO, start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True,
                            preexec_fn=_default_sigint)  # fmt: skip
    deadline = time.monotonic() + 60
    while not (workers(proc.pid) and list((out / "cases").glob("*.json"))):
        assert proc.poll() is None
        assert time.monotonic() < deadline
        time.sleep(0.01)
    family = children(proc.pid)
    os.killpg(proc.pid, signal.SIGINT)  # what a terminal's Ctrl-C does: the whole group
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130
    errors = [ln for ln in stderr.splitlines() if ln.startswith("beadcol:")]
    assert errors == ["beadcol: interrupted; finished cases are kept (rerun to resume)"]
    assert "Traceback" not in stderr
    assert not wait_gone(family)
    done = beadcol("sweep", path, "--out", out, "--workers", 2, timeout=300)
    assert done.returncode == 0, done.stderr
    assert sorted(by_key(result_rows(out))) == sorted(campaign_keys(path))


def test_output_piped_into_head(tmp_path):
    command = (f"set -o pipefail; {sys.executable} -m beadcol info | head -c 1 >/dev/null; "
               f"{sys.executable} -m beadcol run paper {' '.join(SHRINK)} --engine native "
               f"--engine linear --out {tmp_path / 'r.csv'} | head -c 1 >/dev/null")  # fmt: skip
    done = subprocess.run(["bash", "-c", command], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "Traceback" not in done.stderr
    assert "BrokenPipe" not in done.stderr
    assert (tmp_path / "r.csv").exists(), "a closed pipe lost the results"


def test_rows_record_their_versions_and_a_resume_under_others_is_refused(tmp_path):
    path = campaign(tmp_path, campaign_text("c", sets=SMALL, axes=[OMEGA]))
    out = tmp_path / "out"
    assert beadcol("sweep", path, "--out", out).returncode == 0
    rows = result_rows(out)
    import numpy

    assert {json.loads(r["versions"])["numpy"] for r in rows} == {numpy.__version__}
    made = json.loads((out / "versions.json").read_text())
    made["numpy"] = "1.0.0"  # as if the folder were made with another numpy
    (out / "versions.json").write_text(json.dumps(made))
    refused(beadcol("sweep", path, "--out", out), "numpy 1.0.0", "--new-versions")
    assert beadcol("sweep", path, "--out", out, "--new-versions").returncode == 0
    assert json.loads((out / "versions.json").read_text())["later"][0]["numpy"] == (
        numpy.__version__
    )


def _default_sigint() -> None:
    """In the child: SIGINT as a terminal's (a shell's background job would ignore it)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)

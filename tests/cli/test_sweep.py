"""Campaign sweeps through the real command line, real worker processes and real files.

- a sweep killed with SIGKILL resumes: the rerun runs only the missing cases and ends with
  every case exactly once and the values of an uninterrupted run;
- temporary (half-written) files in the store are never read as results;
- a Dask LocalCluster (``--scheduler``) gives the rows of local worker processes;
- failed cases are stored with a message, kept by a plain rerun, rerun by --retry-failed;
- the results folder records the versions and the campaign file, and refuses another campaign;
- bad campaign files: exit 2, one stderr line naming the file and the key, nothing written.

The campaigns are the paper's scene shrunk to 20 beads, built in tmp_path.
"""

from __future__ import annotations

import csv
import json
import os
import platform
import signal
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from importlib import metadata
from pathlib import Path

import pytest
from support import REPO, beadcol

from beadcol.harness.shipped import shipped_path

SCENE = shipped_path("scene", "paper")

# The columns that must not depend on how (or in how many goes) a case was run.
COMPARED = ["scene_id", "engine", "status", "message", "n_beads", "Omega", "b", "dt", "steps",
            "reciprocal_response", "response_phase", "response_spread", "separated"]  # fmt: skip


def campaign_text(name: str, *, sets: dict, axes: list[dict], engines=("native",)) -> str:
    """A campaign file on the paper's scene (absolute path) with [set] and [[axis]] tables."""
    lines = ["[campaign]", f'name = "{name}"', f'scene = "{SCENE}"',
             f"engines = {json.dumps(list(engines))}", "", "[set]"]  # fmt: skip
    lines += [f'"{key}" = {json.dumps(value)}' for key, value in sets.items()]
    for axis in axes:
        lines += ["", "[[axis]]"] + [f"{k} = {json.dumps(v)}" for k, v in axis.items()]
    return "\n".join(lines) + "\n"


SMALL = {"column.n_beads": 20, "run.transient_periods": 2, "run.periods": 4, "run.steady": False}
# 24 cases of 0.05-0.15 s each (20 beads, 620 drive periods): a second or two on two
# workers after their start, slow enough to be killed halfway.
SLOW = campaign_text(
    "slow",
    sets={"column.n_beads": 20, "run.transient_periods": 20, "run.periods": 600},
    axes=[
        {"key": "drive.Omega", "start": 1.0, "stop": 2.0, "num": 12},
        {"key": "column.b", "values": [0.05, 0.1]},
    ],
)
# 3 cases of a millisecond each.
FAST = campaign_text("fast", sets=SMALL, axes=[{"key": "drive.Omega", "values": [0.8, 1.6, 2.4]}])
# LAMMPS' wall wiggle cannot ramp the amplitude: the lammps cases fail, the native ones run.
FAILING = campaign_text(
    "failing",
    sets={**SMALL, "drive.kind": "wall", "drive.ramp_periods": 1},
    axes=[{"key": "drive.Omega", "values": [1.0, 2.0]}],
    engines=("native", "lammps"),
)


def write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def sweep_ok(campaign: Path, out: Path, *extra) -> subprocess.CompletedProcess:
    done = beadcol("sweep", campaign, "--out", out, *extra)
    assert done.returncode == 0, done.stderr
    return done


def campaign_keys(campaign: Path) -> list[str]:
    from beadcol.harness.campaigns.campaign import load_campaign

    return [case.key for case in load_campaign(campaign).cases]


def result_rows(out: Path) -> list[dict]:
    """results.csv as strings (floats in their shortest exact form: equal strings = equal)."""
    with open(out / "results.csv", newline="") as handle:
        return list(csv.DictReader(handle))


def by_key(rows: list[dict]) -> dict[str, dict]:
    keys = [row["case_key"] for row in rows]
    assert len(keys) == len(set(keys)), "a case appears more than once in results.csv"
    return {row["case_key"]: row for row in rows}


def case_files(out: Path) -> dict[str, tuple[int, int]]:
    """The finished-case files: name -> (inode, mtime); a rewrite (rename) changes both."""
    return {p.name: (p.stat().st_ino, p.stat().st_mtime_ns) for p in (out / "cases").glob("*.json")}


def assert_same_values(rows: dict[str, dict], reference: dict[str, dict]):
    assert sorted(rows) == sorted(reference)
    for key, row in rows.items():
        assert {c: row[c] for c in COMPARED} == {c: reference[key][c] for c in COMPARED}, key


@pytest.fixture(scope="module")
def slow_campaign(tmp_path_factory) -> Path:
    return write(tmp_path_factory.mktemp("slow") / "slow.toml", SLOW)


@pytest.fixture(scope="module")
def reference(slow_campaign) -> dict[str, dict]:
    """The slow campaign run uninterrupted on two local worker processes."""
    out = slow_campaign.parent / "reference"
    sweep_ok(slow_campaign, out, "--workers", 2)
    rows = by_key(result_rows(out))
    assert sorted(rows) == sorted(campaign_keys(slow_campaign))
    assert {row["status"] for row in rows.values()} == {"ok"}
    return rows


def test_sigkill_then_rerun_completes_with_only_the_missing_cases(tmp_path, slow_campaign,
                                                                  reference):  # fmt: skip
    keys = campaign_keys(slow_campaign)
    out = tmp_path / "out"
    command = [sys.executable, "-m", "beadcol", "sweep", str(slow_campaign), "--out",
               str(out), "--workers", "2"]  # fmt: skip
    proc = subprocess.Popen(command, cwd=REPO, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    try:
        deadline = time.monotonic() + 60
        while len(list((out / "cases").glob("*.json"))) < 3:
            assert proc.poll() is None, "the sweep ended before it was killed: slower cases"
            assert time.monotonic() < deadline, "no case finished within 60 s"
            time.sleep(0.005)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        try:  # the worker processes too (the sweep leads its own process group)
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    before = case_files(out)
    assert 0 < len(before) < len(keys), f"{len(before)} of {len(keys)}: not a partial store"

    sweep_ok(slow_campaign, out, "--workers", 2)
    after = case_files(out)
    assert {name: after.get(name) for name in before} == before, "a finished case was rerun"
    assert sorted(after) == sorted(f"{key}.json" for key in keys)
    rows = by_key(result_rows(out))
    assert sorted(rows) == sorted(keys)  # every case exactly once, temporary files not read
    assert_same_values(rows, reference)


def test_temporary_files_in_the_store_are_never_results(tmp_path):
    campaign = write(tmp_path / "fast.toml", FAST)
    keys = campaign_keys(campaign)
    out = tmp_path / "out"
    cases = out / "cases"
    cases.mkdir(parents=True)
    fake = json.dumps({"case_key": keys[0], "status": "ok", "reciprocal_response": 12345.0})
    strays = {
        f"{keys[0]}.json.tmp": fake,  # complete, under a temporary name
        f"{keys[1]}.json.tmp": fake[:25],  # half-written
        f".{keys[2]}.json.x7k2p9.tmp": fake,  # the pattern of atomic_write_text
        ".something.tmp": "\x00garbage",
    }
    for name, text in strays.items():
        write(cases / name, text)

    sweep_ok(campaign, out, "--workers", 2)
    rows = by_key(result_rows(out))
    assert sorted(rows) == sorted(keys)
    for key in keys:  # every case ran, with its own values
        assert rows[key]["status"] == "ok"
        assert float(rows[key]["reciprocal_response"]) != 12345.0
        assert json.loads((cases / f"{key}.json").read_text())["case_key"] == key
    assert "12345" not in (out / "results.csv").read_text()

    finished = case_files(out)  # the strays left in place do not make cases run again
    sweep_ok(campaign, out, "--workers", 2)
    assert case_files(out) == finished
    assert by_key(result_rows(out)) == rows


def test_dask_cluster_gives_the_rows_of_local_processes(tmp_path, slow_campaign, reference):
    from distributed import LocalCluster

    out = tmp_path / "dask"
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster:  # fmt: skip
        sweep_ok(slow_campaign, out, "--scheduler", cluster.scheduler_address)
    assert_same_values(by_key(result_rows(out)), reference)


def test_failed_cases_are_kept_and_rerun_only_with_retry_failed(tmp_path):
    campaign = write(tmp_path / "failing.toml", FAILING)
    keys = campaign_keys(campaign)
    out = tmp_path / "out"
    first = beadcol("sweep", campaign, "--out", out, "--workers", 2)
    assert first.returncode == 1, first.stderr  # ran, and some cases failed
    rows = by_key(result_rows(out))
    assert sorted(rows) == sorted(keys)
    failed = {key for key, row in rows.items() if row["status"] == "failed"}
    assert failed == {key for key, row in rows.items() if row["engine"] == "lammps"}
    assert len(failed) == 2
    for key in failed:
        assert "ramp" in rows[key]["message"]
    for key in set(keys) - failed:
        assert rows[key]["status"] == "ok"
        assert rows[key]["message"] == ""
    files = case_files(out)
    assert sorted(files) == sorted(f"{key}.json" for key in keys)  # failures are stored

    again = beadcol("sweep", campaign, "--out", out, "--workers", 2)
    assert again.returncode == 1, again.stderr
    assert case_files(out) == files, "a plain rerun reran cases"
    assert by_key(result_rows(out)) == rows

    retried = beadcol("sweep", campaign, "--out", out, "--workers", 2, "--retry-failed")
    assert retried.returncode == 1, retried.stderr
    now = case_files(out)
    assert sorted(now) == sorted(files)
    for key in keys:
        name = f"{key}.json"
        if key in failed:
            assert now[name] != files[name], f"{key} (failed) was not rerun"
        else:
            assert now[name] == files[name], f"{key} (ok) was rerun"
    after = by_key(result_rows(out))
    assert sorted(after) == sorted(keys)
    assert {key for key, row in after.items() if row["status"] == "failed"} == failed
    assert all("ramp" in after[key]["message"] for key in failed)


def test_results_folder_records_versions_and_campaign_and_refuses_another(tmp_path):
    campaign = write(tmp_path / "fast.toml", FAST)
    out = tmp_path / "out"
    sweep_ok(campaign, out, "--workers", 1)
    versions = json.loads((out / "versions.json").read_text())
    import numba
    import numpy

    assert versions["python"] == platform.python_version()
    assert versions["numpy"] == numpy.__version__
    assert versions["numba"] == numba.__version__
    assert versions["engine native"] == metadata.version("beadcol")
    assert (out / "campaign.toml").read_bytes() == campaign.read_bytes()

    recorded = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    files = case_files(out)
    other = write(tmp_path / "other.toml", FAST.replace("[0.8, 1.6, 2.4]", "[0.8, 1.7]"))
    refused = beadcol("sweep", other, "--out", out, "--workers", 1)
    assert refused.returncode == 2
    lines = refused.stderr.strip().splitlines()
    assert len(lines) == 1, refused.stderr
    assert lines[0].startswith("beadcol: "), refused.stderr
    assert str(out) in lines[0]
    assert "campaign" in lines[0]
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == recorded
    assert case_files(out) == files


_HEAD = f'[campaign]\nname = "bad"\nscene = "{SCENE}"\nengines = ["native"]\n'
_AXIS = '\n[[axis]]\nkey = "drive.Omega"\nvalues = [1.0, 2.0]\n'
# id: (campaign file, what its one error line must name besides the file)
BAD = {
    "unknown-section": (_HEAD + "\n[foo]\na = 1\n", ["[foo]"]),
    "unknown-campaign-key": (_HEAD + 'color = "red"\n', ["campaign.color"]),
    "unknown-engine": (_HEAD.replace('["native"]', '["native", "gromacs"]'), ["campaign.engines"]),
    "values-and-start": (_HEAD + _AXIS + "start = 1.0\n", ["axis[0]", "values"]),
    "axis-not-a-scene-key": (_HEAD + _AXIS.replace("drive.Omega", "drive.speed"), ["drive.speed"]),
    "invalid-case": (_HEAD + _AXIS.replace("2.0", "-1.0"), ["drive.Omega=-1.0", "positive"]),
    "set-unknown-key": (_HEAD + '\n[set]\n"column.colour" = 1\n', ["column.colour"]),
    "only-other-engine": (
        _HEAD + _AXIS + '\n[only.lammps]\n"drive.Omega" = [1.0]\n',
        ["only.lammps"],
    ),
    "scene-not-a-string": (_HEAD.replace(f'"{SCENE}"', "3"), ["campaign.scene"]),
    "set-not-a-table": ("set = 5\n" + _HEAD, ["set"]),
    "axis-not-a-table": ("axis = 3\n" + _HEAD, ["axis"]),
}


@pytest.fixture(scope="module")
def bad_runs(tmp_path_factory) -> dict[str, tuple[Path, Path, subprocess.CompletedProcess]]:
    """Every bad campaign through ``beadcol sweep``, two at a time."""
    root = tmp_path_factory.mktemp("bad")

    def run(name):
        campaign = write(root / f"{name}.toml", BAD[name][0])
        out = root / f"{name}_out"
        return campaign, out, beadcol("sweep", campaign, "--out", out, timeout=60)

    with ThreadPoolExecutor(2) as pool:
        return dict(zip(BAD, pool.map(run, BAD), strict=True))


@pytest.mark.parametrize("name", list(BAD))
def test_bad_campaign_is_one_line_exit_2_and_writes_nothing(name, bad_runs):
    campaign, out, done = bad_runs[name]
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr
    assert lines[0].startswith("beadcol: "), done.stderr
    assert str(campaign) in lines[0]
    for part in BAD[name][1]:
        assert part in lines[0]
    assert not out.exists() or not any(out.iterdir())


def test_external_codes_are_submitted_first_in_campaign_order():
    """The longest rows start first: every LAMMPS case before the native ones."""
    from beadcol.harness.campaigns.campaign import load_campaign
    from beadcol.harness.campaigns.sweep import slowest_first

    campaign = load_campaign(shipped_path("campaign", "paper_figure_tolerance"))
    order = slowest_first(campaign.cases)
    engines = [spec.engine for spec in order]
    n_lammps = engines.count("lammps")
    assert n_lammps == 2
    assert engines[:n_lammps] == ["lammps"] * n_lammps
    assert [s.key for s in order[n_lammps:]] == [
        s.key for s in campaign.cases if s.engine != "lammps"
    ]

"""Fault suite: campaigns under kill -9, two writers, a full disk, a read-only folder, tampering.

After each fault: every case exactly once, values equal to an uninterrupted run, no process
of the sweep left running. Real processes, real signals, real (tmpfs) file systems.
"""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from support import REPO, beadcol, children, wait_gone, workers
from test_sweep import (
    assert_same_values,
    by_key,
    campaign_keys,
    campaign_text,
    result_rows,
    sweep_ok,
    write,
)

RANDOM = random.Random(20261216)  # the moments of the faults, reproducible
# 16 native cases of about 0.03 s and 4 LAMMPS cases of 0.4 to 0.9 s (steady: the
# transient doubles to 64 periods at most).
MIXED = campaign_text(
    "mixed",
    sets={
        "column.n_beads": 20,
        "column.length": 10.0,
        "run.transient_periods": 8,
        "run.periods": 30,
    },  # fmt: skip
    axes=[
        {"key": "drive.Omega", "start": 1.0, "stop": 2.0, "num": 8},
        {"key": "column.b", "values": [0.05, 0.1]},
    ],
    engines=("native", "lammps"),
).replace("[set]", '[only.lammps]\n"drive.Omega" = [1.0, 2.0]\n\n[set]')
# 40 cases of a few milliseconds each, small rows: for the disk and tampering faults.
MANY = campaign_text(
    "many",
    sets={
        "column.n_beads": 5,
        "column.length": 2.5,
        "run.transient_periods": 1,
        "run.periods": 2,
    },  # fmt: skip
    axes=[{"key": "drive.Omega", "start": 0.5, "stop": 4.0, "num": 40}],
)


def sweep_command(campaign: Path, out: Path) -> list[str]:
    return [sys.executable, "-m", "beadcol", "sweep", str(campaign), "--out", str(out),
            "--workers", "2"]  # fmt: skip


def wait_for(condition, proc, seconds: float = 90) -> None:
    deadline = time.monotonic() + seconds
    while not condition():
        assert proc.poll() is None, "the sweep ended before the fault"
        assert time.monotonic() < deadline, "the fault's moment did not come"
        time.sleep(0.01)


def stored(out: Path) -> int:
    return len(list((out / "cases").glob("*.json"))) if (out / "cases").exists() else 0


@pytest.fixture(scope="module")
def mixed(tmp_path_factory):
    """The mixed campaign and its uninterrupted rows."""
    campaign = write(tmp_path_factory.mktemp("mixed") / "mixed.toml", MIXED)
    out = campaign.parent / "reference"
    sweep_ok(campaign, out, "--workers", 2)
    rows = by_key(result_rows(out))
    assert sorted(rows) == sorted(campaign_keys(campaign))
    assert {r["engine"] for r in rows.values()} == {"native", "lammps"}
    return campaign, rows


def finish_and_compare(campaign: Path, out: Path, reference: dict) -> None:
    sweep_ok(campaign, out, "--workers", 2)
    rows = by_key(result_rows(out))  # asserts every case at most once
    assert sorted(rows) == sorted(campaign_keys(campaign))
    assert_same_values(rows, reference)
    check = beadcol("check", out)
    assert check.returncode == 0, check.stdout + check.stderr


def test_kill_9_of_the_main_process_leaves_no_process_and_resumes(tmp_path, mixed):
    campaign, reference = mixed
    out = tmp_path / "out"
    faults = 0
    for _ in range(3):  # at random moments: before any case, amid native or LAMMPS cases
        proc = subprocess.Popen(sweep_command(campaign, out), cwd=REPO,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
        already = stored(out)
        target = already + RANDOM.randint(0, 4)
        wait_for(lambda p=proc, t=target: workers(p.pid) and stored(out) >= t, proc)
        time.sleep(RANDOM.uniform(0.0, 0.3))
        family = children(proc.pid)
        if proc.poll() is not None:
            break  # finished before its kill: nothing more to interrupt
        os.kill(proc.pid, signal.SIGKILL)  # the main process only, not its group
        proc.wait(timeout=30)
        faults += 1
        assert family, "no worker processes to check"
        left = wait_gone(family)
        assert not left, f"processes left running after kill -9 of the sweep: {sorted(left)}"
    assert faults >= 2
    finish_and_compare(campaign, out, reference)


def test_kill_9_of_single_workers_the_sweep_goes_on(tmp_path, mixed):
    campaign, reference = mixed
    out = tmp_path / "out"
    proc = subprocess.Popen(sweep_command(campaign, out), cwd=REPO, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)  # fmt: skip
    killed = 0
    for target in (2, 9):
        wait_for(lambda t=target: workers(proc.pid) and stored(out) >= t, proc)
        running = workers(proc.pid)
        if running and proc.poll() is None:
            os.kill(RANDOM.choice(running), signal.SIGKILL)
            killed += 1
    stdout, stderr = proc.communicate(timeout=300)
    assert killed == 2
    assert proc.returncode == 0, stderr
    family_left = children(proc.pid)
    assert not family_left
    rows = by_key(result_rows(out))
    assert_same_values(rows, reference)


def test_two_sweeps_on_one_folder(tmp_path, mixed):
    campaign, reference = mixed
    out = tmp_path / "out"
    first = subprocess.Popen(sweep_command(campaign, out), cwd=REPO, stdout=subprocess.DEVNULL,
                             stderr=subprocess.PIPE, text=True)  # fmt: skip
    wait_for(lambda: (out / ".beadcol.lock").exists()
             and "beadcol sweep" in (out / ".beadcol.lock").read_text(), first)  # fmt: skip
    second = beadcol("sweep", campaign, "--out", out, "--workers", 2)
    assert second.returncode == 2
    assert second.stderr.count("\n") == 1
    assert "in use by beadcol sweep mixed (pid" in second.stderr
    assert first.wait(timeout=300) == 0
    assert_same_values(by_key(result_rows(out)), reference)
    assert beadcol("check", out).returncode == 0


def test_sweep_refuses_folders_of_run_and_compare_and_they_refuse_campaign_folders(tmp_path):
    campaign = write(tmp_path / "many.toml", MANY)
    compared = tmp_path / "compared"
    shrink = ["--set", "column.n_beads=5", "--set", "column.length=2.5",
              "--set", "run.transient_periods=1", "--set", "run.periods=2"]  # fmt: skip
    done = beadcol("compare", "paper", *shrink, "--out", compared, timeout=300)
    assert done.returncode == 0, done.stderr
    before = {p.name: p.stat().st_mtime_ns for p in compared.iterdir() if p.suffix != ".lock"}
    refused = beadcol("sweep", campaign, "--out", compared)
    assert refused.returncode == 2
    assert "not a campaign's" in refused.stderr
    assert refused.stderr.count("\n") == 1
    assert {
        p.name: p.stat().st_mtime_ns for p in compared.iterdir() if p.suffix != ".lock"
    } == before

    out = tmp_path / "campaign"
    sweep_ok(campaign, out)
    results = (out / "results.csv").read_bytes()
    for args in (("compare", "paper", *shrink, "--out", out),
                 ("run", "paper", *shrink, "--out", out / "results.csv")):  # fmt: skip
        refused = beadcol(*args)
        assert refused.returncode == 2, args
        assert "campaign folder" in refused.stderr
    assert (out / "results.csv").read_bytes() == results


@pytest.fixture
def tmpfs(tmp_path):
    """A small tmpfs mounted for the test (needs root; skipped with the reason otherwise)."""
    mount = tmp_path / "disk"
    mount.mkdir()
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(mount)],
                          capture_output=True, text=True)  # fmt: skip
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.strip()}")
    yield mount
    subprocess.run(["umount", "-l", str(mount)], check=False)


def test_full_disk_one_line_nothing_half_written_then_resume(tmp_path, tmpfs):
    campaign = write(tmp_path / "many.toml", MANY)
    reference_out = tmp_path / "reference"
    sweep_ok(campaign, reference_out)
    reference = by_key(result_rows(reference_out))
    out = tmpfs / "out"
    full = beadcol("sweep", campaign, "--out", out, "--workers", 2, timeout=300)
    assert full.returncode == 2, full.stdout + full.stderr
    errors = [ln for ln in full.stderr.splitlines() if ln.startswith("beadcol:")]
    assert errors == [full.stderr.splitlines()[-1]]  # one line, the last (after the progress)
    assert "No space left on device" in errors[0]
    assert "Traceback" not in full.stderr
    files = list((out / "cases").iterdir())
    assert 0 < len(files) < 40
    for path in files:  # only complete case files, no temporary ones
        assert path.suffix == ".json"
        assert json.loads(path.read_text())["case_key"] == path.stem
    subprocess.run(["mount", "-o", "remount,size=20m", str(tmpfs)], check=True)
    sweep_ok(campaign, out, "--workers", 2)
    assert_same_values(by_key(result_rows(out)), reference)


def test_read_only_folder_is_refused_before_any_work(tmp_path, tmpfs):
    campaign = write(tmp_path / "many.toml", MANY)
    subprocess.run(["mount", "-o", "remount,ro", str(tmpfs)], check=True)
    for args in (("sweep", campaign, "--out", tmpfs / "out"),
                 ("run", "paper", "--out", tmpfs / "r.csv"),
                 ("compare", "paper", "--out", tmpfs / "cmp")):  # fmt: skip
        start = time.monotonic()
        refused = beadcol(*args)
        assert refused.returncode == 2, args
        assert refused.stderr.count("\n") == 1
        assert "Read-only file system" in refused.stderr
        assert time.monotonic() - start < 30  # refused before the simulation, not after
    assert list(tmpfs.iterdir()) == []


def test_tampered_case_files_are_set_aside_and_rerun(tmp_path):
    campaign = write(tmp_path / "many.toml", MANY)
    out = tmp_path / "out"
    sweep_ok(campaign, out, "--workers", 2)
    reference = by_key(result_rows(out))
    keys = campaign_keys(campaign)
    cases = out / "cases"

    def path(i):
        return cases / f"{keys[i]}.json"

    row = json.loads(path(0).read_text())
    row["reciprocal_response"] *= 1.0001  # an edited value
    path(0).write_text(json.dumps(row))
    path(2).write_text(path(1).read_text())  # a copy under another case's name
    path(3).write_bytes(b'{"status": "ok", "x": "\xff\xfe"}')  # not UTF-8
    path(4).write_text("{}")  # an empty object
    path(5).write_text('{"status": "ok"}')  # the old store's only test
    path(6).write_text("[1, 2, 3]")  # not an object
    write(cases / "0123456789abcdef-native.json", path(7).read_text())  # not of the campaign
    again = beadcol("sweep", campaign, "--out", out, "--workers", 2)
    assert again.returncode == 0, again.stderr
    lines = [ln for ln in again.stderr.splitlines() if "set aside" in ln]
    assert len(lines) == 7, again.stderr
    assert len(list((out / "rejected").iterdir())) == 7
    rows = by_key(result_rows(out))
    assert sorted(rows) == sorted(keys)
    assert_same_values(rows, reference)
    assert beadcol("check", out).returncode == 0

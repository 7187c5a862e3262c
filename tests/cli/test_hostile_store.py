"""Results folders, Dask and inputs that a hostile but fair user gets wrong: fail safe.

Each test is named after its probe (the red team's finding on 981d7bc):

- store and folder: ``cases``, ``runs``, ``rejected`` or a case file that is a symbolic
  link (six case files were written outside the folder); a case file, ``versions.json`` or
  ``results.csv`` that is a FIFO or a socket (``check`` and ``sweep`` hung); a
  ``versions.json`` of another shape (an internal error); a number forged with its digest
  recomputed, or an extra column, accepted everywhere: ``beadcol check --rerun`` finds it;
- Dask: an engines-file engine unknown to the workers; a lost scheduler reported as
  ``internal error: CancelledError``;
- inputs: a ``[set]`` entry silently overridden by an axis; ``--out`` in ``/proc`` (or onto
  a FIFO) failing only after the run, naming a temporary file; a full disk not naming the
  folder; a large grid built in silence; an onset tolerance of 1e-20 that never ended;
  zero dashpots documented as refused; a too-soft wall named at the bead's key.

Real processes, real FIFOs and sockets, a real tmpfs, real Dask schedulers and workers.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import shutil
import signal
import socket
import stat
import subprocess
import sys
import time
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from support import REPO, beadcol
from test_hostile import SHRINK, SMALL, refused
from test_sweep import by_key, campaign_keys, campaign_text, result_rows, sweep_ok, write

from beadcol.harness.engines.registry import ENGINES_FILE

# 6 cases of a few ms: 3 frequencies on native and the discrete linear response.
FAST = campaign_text("fast", sets=SMALL, axes=[{"key": "drive.Omega", "values": [0.8, 1.6, 2.4]}],
                     engines=("native", "linear"))  # fmt: skip
LMP = shutil.which("lmp")


@pytest.fixture(scope="module")
def swept(tmp_path_factory) -> Path:
    """A finished folder of FAST (copy it before changing it)."""
    root = tmp_path_factory.mktemp("swept")
    campaign = write(root / "fast.toml", FAST)
    sweep_ok(campaign, root / "out", "--workers", 1)
    return root / "out"


@pytest.fixture
def folder(tmp_path, swept) -> Path:
    """A copy of the finished folder, with its campaign file beside it."""
    out = tmp_path / "out"
    shutil.copytree(swept, out)
    write(tmp_path / "fast.toml", FAST)
    return out


def tree(root: Path) -> dict[str, bytes | str]:
    """Every entry under root (links not followed): file contents, link targets, kinds."""
    out = {}
    for path in sorted(root.rglob("*")):
        name = str(path.relative_to(root))
        if path.is_symlink():
            out[name] = f"-> {os.readlink(path)}"
        elif path.is_file():
            out[name] = path.read_bytes()
        else:
            out[name] = stat.S_IFMT(path.lstat().st_mode)
    return out


def forge(path: Path, **changes) -> dict:
    """Edit a case file and recompute its digest the way the store does; return the row."""
    row = json.loads(path.read_text())
    row.update(changes)
    content = {k: v for k, v in row.items() if k != "digest"}
    row["digest"] = hashlib.sha256(json.dumps(content, sort_keys=True).encode()).hexdigest()
    path.write_text(json.dumps(row))
    return row


# --- store and folder ------------------------------------------------------------------


@pytest.mark.parametrize("where", ["cases", "runs", "rejected"])
def test_cases_symlinked_outside_is_refused_before_anything_is_written(tmp_path, where):
    campaign = write(tmp_path / "fast.toml", FAST)
    out, outside = tmp_path / "out", tmp_path / "outside"
    out.mkdir()
    outside.mkdir()
    (out / where).symlink_to(outside)
    line = refused(beadcol("sweep", campaign, "--out", out, "--workers", 1), str(out), where,
                   "symbolic link")  # fmt: skip
    assert str(outside) in line
    assert list(outside.iterdir()) == [], "files were written outside the folder"
    assert [p.name for p in out.iterdir()] == [where]


@pytest.mark.parametrize("target", ["outside", "inside"])
def test_case_file_symlink_is_refused_by_sweep_and_check(tmp_path, folder, target):
    keys = campaign_keys(tmp_path / "fast.toml")
    case = folder / "cases" / f"{keys[0]}.json"
    if target == "outside":
        elsewhere = tmp_path / "elsewhere.json"
        elsewhere.write_bytes(case.read_bytes())
    else:  # one file for two cases
        elsewhere = folder / "cases" / f"{keys[1]}.json"
    case.unlink()
    case.symlink_to(elsewhere)
    before = tree(tmp_path)
    for args in (("sweep", tmp_path / "fast.toml", "--out", folder), ("check", folder)):
        refused(beadcol(*args), f"cases/{keys[0]}.json", "symbolic link")
        assert tree(tmp_path) == before, f"{args[0]} changed the folder"


@pytest.mark.parametrize("kind", ["fifo", "socket"])
def test_fifo_case_file_is_never_opened(tmp_path, folder, kind):
    keys = campaign_keys(tmp_path / "fast.toml")
    case = folder / "cases" / f"{keys[0]}.json"
    case.unlink()
    if kind == "fifo":
        os.mkfifo(case)
    else:
        server = socket.socket(socket.AF_UNIX)
        server.bind(str(case))
    what = {"fifo": "a FIFO", "socket": "a socket"}[kind]
    checked = beadcol("check", folder, timeout=60)  # hung on 981d7bc
    assert checked.returncode == 1, checked.stdout + checked.stderr
    assert f"PROBLEM: case drive.Omega=0.8 (native): {case.name}: not a regular file: {what}" in (
        checked.stdout
    )
    swept = beadcol("sweep", tmp_path / "fast.toml", "--out", folder, timeout=60)
    assert swept.returncode == 0, swept.stderr
    assert f"set aside cases/{case.name} (not a regular file: {what})" in swept.stderr
    assert json.loads(case.read_text())["case_key"] == keys[0]  # its case ran again
    (aside,) = (folder / "rejected").iterdir()
    assert stat.S_IFMT(aside.lstat().st_mode) == (stat.S_IFIFO if kind == "fifo"
                                                  else stat.S_IFSOCK)  # fmt: skip
    assert beadcol("check", folder).returncode == 0


@pytest.mark.parametrize("name", ["versions.json", "results.csv", "campaign.toml",
                                  ".beadcol.lock"])  # fmt: skip
def test_fifo_where_a_file_is_read_refuses_the_folder(tmp_path, folder, name):
    (folder / name).unlink(missing_ok=True)
    os.mkfifo(folder / name)
    for args in (("sweep", tmp_path / "fast.toml", "--out", folder), ("check", folder)):
        refused(beadcol(*args, timeout=60), str(folder), f"{name} is a FIFO")
        assert stat.S_ISFIFO((folder / name).lstat().st_mode)


@pytest.mark.parametrize(
    ("change", "key"),
    [
        (lambda made: [made], "not a versions file"),
        (lambda made: made | {"later": 3}, "later: a list of version sets is due, got int 3"),
        (lambda made: made | {"numpy": 2.4}, "numpy: a version (a string) is due"),
        (lambda made: made | {"later": [[1]]}, "later[0]: a JSON object of versions is due"),
        (lambda made: made | {"later": [{"numpy": None}]}, "later[0].numpy: a version"),
    ],
)  # fmt: skip
def test_versions_json_of_another_shape_is_one_line(tmp_path, folder, cli, change, key):
    path = folder / "versions.json"
    path.write_text(json.dumps(change(json.loads(path.read_text()))))
    code, _, err = cli("sweep", tmp_path / "fast.toml", "--out", folder)
    assert code == 2, err
    assert len(err.splitlines()) == 1, err
    assert err.startswith(f"beadcol: {path}: "), err
    assert key in err
    code, out, _ = cli("check", folder)
    assert code == 1
    assert f"PROBLEM: {path}: " in out
    assert key in out


def test_forged_number_is_found_by_check_rerun(tmp_path, folder, cli):
    keys = campaign_keys(tmp_path / "fast.toml")
    key = keys[0]
    stored = json.loads((folder / "cases" / f"{key}.json").read_text())
    true_value = stored["reciprocal_response"]
    forge(folder / "cases" / f"{key}.json", reciprocal_response=true_value * 1.01)
    # The digest shows accidents, not this: sweep, report's table and plain check accept it.
    code, _, err = cli("sweep", tmp_path / "fast.toml", "--out", folder)
    assert code == 0
    assert "set aside" not in err
    assert float(by_key(result_rows(folder))[key]["reciprocal_response"]) == true_value * 1.01
    assert cli("check", folder)[0] == 0

    code, out, _ = cli("check", folder, "--rerun", 3, "--case", key)
    print(out)  # the console output, for the record
    assert code == 1
    problems = [ln for ln in out.splitlines() if ln.startswith("PROBLEM:")]
    assert problems == [
        f"PROBLEM: case drive.Omega=0.8 (native) {key}.json: rerun: reciprocal_response: "
        f"stored {true_value * 1.01!r}, rerun {true_value!r} (bit for bit due)"
    ]
    assert "3 rerun, 1 differ" in out.splitlines()[-1]
    assert "1 named with --case; 2 chosen at random with --seed" in out


def test_clean_folder_passes_check_rerun_and_a_seed_repeats_the_choice(folder, cli):
    code, first, _ = cli("check", folder, "--rerun", 3, "--seed", 11)
    assert code == 0, first
    assert "3 rerun, 0 differ; no problems" in first.splitlines()[-1]
    assert first.count("the same, bit for bit") == 3
    code, again, _ = cli("check", folder, "--rerun", 3, "--seed", 11)
    assert code == 0
    assert again.splitlines()[:4] == first.splitlines()[:4]  # the same cases, in that order
    code, everything, _ = cli("check", folder, "--rerun", 100)
    assert code == 0
    assert "rerun: 6 of the 6 valid cases" in everything


@pytest.mark.parametrize(
    ("argv", "word"),
    [
        (("--rerun", 0), "--rerun: must be at least 1"),
        (("--case", "nosuch-native"), "--case nosuch-native: not a case of this campaign"),
        (("--seed", 3), "--seed"),
    ],
)  # fmt: skip
def test_check_rerun_bad_options_are_one_line(folder, cli, argv, word):
    code, out, err = cli("check", folder, *argv)
    assert code == 2, out + err
    assert err.splitlines() == [err.strip()]
    assert word in err


def test_extra_column_is_found_by_check_rerun(tmp_path, folder, cli):
    key = campaign_keys(tmp_path / "fast.toml")[1]
    forge(folder / "cases" / f"{key}.json", calibrated=True)
    assert cli("check", folder)[0] == 0  # valid: every column of the contract, its digest
    code, out, _ = cli("check", folder, "--rerun", 1, "--case", key)
    assert code == 1
    assert (f"{key}.json: rerun: column calibrated is not one the engine makes (stored True)"
            in out)  # fmt: skip


def test_rerun_of_an_external_code_allows_round_off_only(folder):
    from beadcol.harness import engines
    from beadcol.harness.report.check import bitwise, differences

    assert bitwise(engines.get("native"))
    assert bitwise(engines.get("linear"))
    assert not bitwise(engines.get("lammps"))
    row = json.loads(next((folder / "cases").glob("*-native.json")).read_text())
    stored = row | {"engine": "lammps", "wall_time_s": 9.0, "engine_version": "other"}
    near = stored | {"reciprocal_response": stored["reciprocal_response"] * (1 + 1e-13)}
    far = stored | {"reciprocal_response": stored["reciprocal_response"] * (1 + 1e-6)}
    assert differences(stored, near | {"wall_time_s": 1.0}, exact=False) == []
    assert differences(stored, near, exact=True) == [
        f"reciprocal_response: stored {stored['reciprocal_response']!r}, rerun "
        f"{near['reciprocal_response']!r}"
    ]
    assert [ln.split(":")[0] for ln in differences(stored, far, exact=False)] == [
        "reciprocal_response"
    ]
    assert differences(stored | {"steps": 3}, stored, exact=False) == [
        f"steps: stored 3, rerun {stored['steps']!r}"
    ]
    assert differences(stored | {"dt": 0.0}, stored | {"dt": -0.0}, exact=True) == [
        "dt: stored 0.0, rerun -0.0"
    ]


# --- Dask --------------------------------------------------------------------------------


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


@pytest.mark.skipif(LMP is None, reason="needs a LAMMPS executable (lmp) on PATH")
def test_engines_file_engine_runs_on_dask_workers(tmp_path, monkeypatch):
    from distributed import LocalCluster

    spec = f'[engine.lmp2021]\nkind = "lammps-executable"\ncommand = ["{LMP}"]\n'
    engines_file = write(tmp_path / "engines.toml", spec)
    text = campaign_text("ext", sets=SMALL, axes=[{"key": "drive.Omega", "values": [0.8, 1.6]}],
                         engines=("lmp2021",))  # fmt: skip
    campaign = write(tmp_path / "ext.toml", text)
    out = tmp_path / "dask"
    env = {k: v for k, v in os.environ.items() if k != ENGINES_FILE}  # the workers lack it
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster:  # fmt: skip
        done = subprocess.run(
            [sys.executable, "-m", "beadcol", "--engines", str(engines_file), "sweep",
             str(campaign), "--out", str(out), "--scheduler", cluster.scheduler_address],
            cwd=REPO, capture_output=True, text=True, timeout=300, env=env,
        )  # fmt: skip
    assert done.returncode == 0, done.stderr
    rows = by_key(result_rows(out))
    monkeypatch.setenv(ENGINES_FILE, str(engines_file))  # here only, after the cluster
    assert sorted(rows) == sorted(campaign_keys(campaign))
    assert {r["status"] for r in rows.values()} == {"ok"}, rows
    assert {r["engine"] for r in rows.values()} == {"lmp2021"}


def test_lost_dask_scheduler_is_one_line_and_keeps_the_finished_cases(tmp_path):
    from test_sweep import SLOW

    campaign = write(tmp_path / "slow.toml", SLOW)
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    dask = str(Path(sys.executable).with_name("dask"))
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, "start_new_session": True}
    scheduler = subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", str(port),
                                  "--dashboard-address", ":0", "--no-show"], **quiet)  # fmt: skip
    worker = subprocess.Popen([dask, "worker", address, "--nworkers", "1", "--nthreads", "1",
                               "--no-dashboard"], **quiet)  # fmt: skip
    out = tmp_path / "out"
    sweep = None
    try:
        sweep = subprocess.Popen(
            [sys.executable, "-m", "beadcol", "sweep", str(campaign), "--out", str(out),
             "--scheduler", address], cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
            text=True,
        )  # fmt: skip
        deadline = time.monotonic() + 180
        while len(list((out / "cases").glob("*.json"))) < 3:
            assert sweep.poll() is None, sweep.communicate()
            assert time.monotonic() < deadline, "no case finished within 180 s"
            time.sleep(0.01)
        os.killpg(scheduler.pid, signal.SIGKILL)
        _, stderr = sweep.communicate(timeout=120)
    finally:
        for proc in (scheduler, worker):
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            proc.wait(timeout=30)
        if sweep is not None and sweep.poll() is None:
            sweep.kill()
    kept = sorted(p.stem for p in (out / "cases").glob("*.json"))
    assert sweep.returncode == 1, stderr
    assert stderr.splitlines() == [
        f"beadcol: the Dask scheduler at {address} was lost; {len(kept)} finished cases are "
        "kept, rerun to resume"
    ]
    assert 3 <= len(kept) < len(campaign_keys(campaign))
    before = {k: (out / "cases" / f"{k}.json").read_bytes() for k in kept}
    sweep_ok(campaign, out, "--workers", 2)  # resumes locally: only the other cases run
    assert {k: (out / "cases" / f"{k}.json").read_bytes() for k in kept} == before
    assert sorted(by_key(result_rows(out))) == sorted(campaign_keys(campaign))


# --- inputs that were silent or late -----------------------------------------------------


@pytest.mark.parametrize(
    ("sets", "axis", "words"),
    [
        ({"drive.Omega": 2.0}, "drive.Omega", ("set drive.Omega", "axis drive.Omega sweeps it")),
        ({"drive.frequency": 2.0}, "drive.Omega",
         ("set drive.frequency", "axis drive.Omega sweeps another form of it")),
        ({"drive.Gamma": 0.1}, "drive.amplitude", ("set drive.Gamma", "axis drive.amplitude")),
    ],
)  # fmt: skip
def test_set_over_a_swept_quantity_is_refused(tmp_path, cli, sets, axis, words):
    values = [1e-5, 2e-5] if axis == "drive.amplitude" else [1.0, 2.0]
    text = campaign_text("c", sets=SMALL | sets, axes=[{"key": axis, "values": values}])
    campaign = write(tmp_path / "c.toml", text)
    code, _, err = cli("sweep", campaign, "--out", tmp_path / "out")
    assert code == 2, err
    assert len(err.splitlines()) == 1
    assert str(campaign) in err
    for word in words:
        assert word in err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("where", ["proc", "fifo"])
def test_out_in_an_unwritable_place_is_refused_before_the_run(tmp_path, cli, where):
    out = Path("/proc/x.csv") if where == "proc" else tmp_path / "r.csv"
    if where == "fifo":
        os.mkfifo(out)
    start = time.monotonic()
    code, stdout, err = cli("run", "paper", *SHRINK, "--out", out)
    assert code == 2, stdout + err
    assert stdout == "", "the simulation ran before the output was probed"
    assert err.splitlines() == [err.strip()]
    assert f"--out: {out}" in err
    assert ".tmp" not in err
    assert ".probe" not in err
    assert time.monotonic() - start < 30
    if where == "fifo":
        assert stat.S_ISFIFO(out.lstat().st_mode), "the FIFO was replaced"


def test_disk_full_mid_sweep_names_the_folder(tmp_path):
    """A 64 kB tmpfs when this runs as root (a real full disk); else /dev/full, a real
    device that answers every write with ENOSPC, behind one atomic write."""
    from test_faults import MANY

    campaign = write(tmp_path / "many.toml", MANY)
    mount = tmp_path / "disk"
    mount.mkdir()
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(mount)],
                             capture_output=True).returncode == 0  # fmt: skip
    if not mounted:
        from unittest import mock

        from beadcol.harness import output as tables

        full = os.open("/dev/full", os.O_WRONLY)
        target = tmp_path / "out" / "cases" / "k.json"
        with mock.patch.object(tables.tempfile, "mkstemp",
                               return_value=(full, str(tmp_path / ".k.json.x.tmp"))):  # fmt: skip
            with pytest.raises(OSError, match="No space left on device") as caught:
                tables.atomic_write_text(target, "x" * 100_000)
        assert caught.value.filename == str(target)
        assert "No space left on device" in caught.value.strerror
        return
    try:
        out = mount / "out"
        done = beadcol("sweep", campaign, "--out", out, "--workers", 1, timeout=300)
    finally:
        subprocess.run(["umount", "-l", str(mount)], check=False)
    assert done.returncode == 2, done.stdout + done.stderr
    (line,) = [ln for ln in done.stderr.splitlines() if ln.startswith("beadcol:")]
    assert line.startswith(f"beadcol: {out}/"), line
    assert line.endswith(": No space left on device")


def test_large_grid_says_it_is_being_built(tmp_path, monkeypatch, capsys):
    from beadcol.harness.campaigns import campaign as campaign_module

    monkeypatch.setenv("BEADCOL_PROGRESS", "0")
    monkeypatch.setattr(campaign_module, "PROGRESS_AFTER_S", 0.0, raising=False)
    axes = [{"key": "drive.Omega", "start": 0.5, "stop": 3.0, "num": 30},
            {"key": "column.b", "start": 0.01, "stop": 0.1, "num": 20}]  # fmt: skip
    path = write(tmp_path / "grid.toml", campaign_text("grid", sets=SMALL, axes=axes))
    loaded = campaign_module.load_campaign(path)
    assert len(loaded.cases) == 600
    err = capsys.readouterr().err
    assert err.startswith(f"beadcol: {path}: building and validating 600 grid points ("), err
    assert len(err.splitlines()) == 1  # said once


def test_onset_tolerance_below_doubles_is_refused(tmp_path):
    text = campaign_text("c", sets=SMALL, axes=[{"key": "drive.Omega", "values": [1.0]}])
    text = text.replace("[campaign]\n", '[campaign]\nkind = "onset"\n')
    campaign = write(tmp_path / "c.toml", text + "\n[onset]\ntolerance = 1e-20\n")
    # a subprocess with a time limit: on 981d7bc the sweep started and never ended
    refused(beadcol("sweep", campaign, "--out", tmp_path / "out", "--workers", 1, timeout=60),
            "onset.tolerance", "1e-15")  # fmt: skip


def test_onset_bisection_ends_when_the_bracket_cannot_shrink():
    from beadcol.harness.campaigns.onset import bisect_onset

    calls = []

    def separates(gamma: float) -> bool:
        calls.append(gamma)
        if len(calls) > 2000:
            raise RuntimeError("the bisection does not end")
        return gamma >= 1.0

    lo, hi = bisect_onset(separates, 0.5, 1.7, tol=1e-20)
    assert math.nextafter(lo, math.inf) == hi == 1.0
    assert len(calls) < 100


def _row(cli, tmp_path, scene: Path, *sets: str) -> dict:
    out = tmp_path / "r.csv"
    code, _, err = cli("run", scene, "--engine", "native", *(f"--set={s}" for s in sets),
                       "--out", out)  # fmt: skip
    assert code == 0, err
    import csv

    with open(out, newline="") as handle:
        return next(csv.DictReader(handle))


HOOKE = """\
[column]
n_beads = 5
radius = 0.001
density = 2500

[contact]
law = "hooke"
k_n = 1e4

[drive]
kind = "bead"
Omega = 1.0
amplitude = 1e-6

[run]
transient_periods = 1
periods = 2
steady = false
"""


@pytest.mark.parametrize(
    "dashpot",
    [("contact.damping=velocity", "contact.eta_n=0"),
     ("contact.damping=mass_velocity", "contact.gamma_n=0"),
     ("contact.damping=restitution", "contact.restitution=1")],
)  # fmt: skip
def test_zero_dashpots_run_as_the_undamped_column_as_documented(tmp_path, cli, dashpot):
    scene = write(tmp_path / "hooke.toml", HOOKE)
    undamped = _row(cli, tmp_path, scene, "contact.damping=none")
    damped = _row(cli, tmp_path, scene, *dashpot)
    for column in ("reciprocal_response", "response_phase", "dt", "steps"):
        assert damped[column] == undamped[column], column
    docs = (REPO / "docs" / "scenes.md").read_text()
    assert "A constant dashpot of zero is refused" not in docs
    assert "A dashpot of zero is accepted and is the undamped column" in docs


@pytest.mark.parametrize(
    ("sets", "key", "what"),
    [
        (("drive.kind=wall", "contact.wall_k_n=1e-3"), "contact.wall_k_n", "the wall's"),
        (("drive.kind=wall", "contact.law=hertz", "contact.young=6.3e10", "contact.poisson=0.24",
          "contact.wall_young=1e-3"), "contact.wall_young", "the wall's"),
        (("drive.kind=wall", "contact.k_n=1e-1", "contact.wall_k_n=1e8"), "contact.k_n",
         "the bottom"),
    ],
)  # fmt: skip
def test_too_soft_wall_is_named_at_its_own_key(tmp_path, cli, sets, key, what):
    scene = write(tmp_path / "hooke.toml", HOOKE)
    if "contact.law=hertz" in sets:
        scene.write_text(HOOKE.replace('law = "hooke"\nk_n = 1e4\n', ""))
        sets = tuple(s for s in sets if not s.startswith("contact.law"))
    out = tmp_path / "r.csv"
    code, stdout, err = cli("run", scene, *(f"--set={s}" for s in sets), "--out", out)
    assert code == 2, stdout + err
    assert f"{key}: too soft: {what}" in err
    assert len(err.splitlines()) == 1
    assert not out.exists()


# --- fuzz-style: the rules hold for any input of these classes ---------------------------


class Hung(BaseException):
    """A call that blocked (raised from SIGALRM)."""


ENTRY_KINDS = ["json", "garbage", "fifo", "socket", "folder", "link-in", "link-out", "empty"]


@settings(max_examples=25, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])  # fmt: skip
@given(kinds=st.lists(st.sampled_from(ENTRY_KINDS), min_size=1, max_size=5))
def test_fuzz_store_entries_never_hang_and_refuse_links(tmp_path_factory, kinds):
    """Any mix of entries in cases/: Store.load sets aside what is not a case file, never
    opens a FIFO or a socket, and the folder is refused when any entry is a link."""
    from beadcol.harness.campaigns.campaign import load_campaign
    from beadcol.harness.campaigns.store import Store
    from beadcol.harness.reader import InputError

    root = tmp_path_factory.mktemp("fuzz")
    campaign = load_campaign(write(root / "fast.toml", FAST))
    cases = root / "out" / "cases"
    cases.mkdir(parents=True)
    sockets = []
    for i, kind in enumerate(kinds):
        path = cases / f"{campaign.cases[i].key if i < 6 else f'x{i}'}.json"
        if kind == "json":
            path.write_text(json.dumps({"case_key": path.stem, "status": "ok"}))
        elif kind == "garbage":
            path.write_bytes(bytes(range(256)))
        elif kind == "empty":
            path.write_bytes(b"")
        elif kind == "fifo":
            os.mkfifo(path)
        elif kind == "socket":
            sockets.append(socket.socket(socket.AF_UNIX))
            sockets[-1].bind(str(path))
        elif kind == "folder":
            path.mkdir()
        else:
            path.symlink_to(root / "fast.toml" if kind == "link-out" else cases)
    links = any(p.is_symlink() for p in cases.iterdir())
    store = Store(root / "out")
    said = []

    def hung(*_):  # not an OSError: no ``except OSError`` of the code swallows it
        raise Hung("Store.load blocked (a FIFO opened to read?)")

    previous = signal.signal(signal.SIGALRM, hung)
    signal.alarm(20)
    try:
        if links:
            with pytest.raises(InputError, match="symbolic link"):
                store.check(campaign)
        else:
            store.check(campaign)
            assert store.load(campaign.cases, said.append) == {}
            assert not [p for p in cases.iterdir() if p.suffix == ".json"]
            assert len(said) == len(list((root / "out" / "rejected").iterdir()))
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)
        for sock in sockets:
            sock.close()


JSON = st.recursive(st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False)
                    | st.text(max_size=5),
                    lambda inner: st.lists(inner, max_size=3)
                    | st.dictionaries(st.sampled_from(["numpy", "later", "python", "x"]), inner,
                                      max_size=3),
                    max_leaves=8)  # fmt: skip


@settings(max_examples=200, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])  # fmt: skip
@given(value=JSON)
def test_fuzz_versions_json_shapes_are_read_or_one_line(tmp_path_factory, value):
    from beadcol.harness.campaigns.store import read_versions
    from beadcol.harness.reader import InputError

    path = tmp_path_factory.mktemp("v") / "versions.json"
    path.write_text(json.dumps(value))
    try:
        made, message = read_versions(path), ""
    except InputError as err:
        made, message = {}, str(err)
    if message:
        assert message.startswith(f"{path}: ")
        assert "\n" not in message
    assert all(isinstance(v, str) for k, v in made.items() if k != "later")
    for later in made.get("later", []):
        assert all(isinstance(v, str) for v in later.values())


QUANTITIES = {"drive.Omega": ("drive.Omega", "drive.omega", "drive.frequency"),
              "drive.amplitude": ("drive.amplitude", "drive.Gamma"),
              "column.b": ("column.b", "column.beta"),
              "run.periods": ("run.periods",)}  # fmt: skip
VALUES = {"drive.Omega": [1.0, 2.0], "drive.omega": [7.0, 9.0], "drive.frequency": [1.0, 1.5],
          "drive.amplitude": [1e-5, 2e-5], "drive.Gamma": [1e-4, 2e-4], "column.b": [0.01, 0.02],
          "column.beta": [0.5, 1.0], "run.periods": [2, 3]}  # fmt: skip


@settings(max_examples=40, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])  # fmt: skip
@given(data=st.data())
def test_fuzz_set_and_axis_over_one_quantity_are_refused(tmp_path_factory, data):
    """[set] and [[axis]] over random forms of four quantities: refused exactly when a set
    entry's quantity is swept, with one line naming both keys."""
    from beadcol.harness.campaigns.campaign import load_campaign
    from beadcol.harness.reader import InputError

    names = sorted(QUANTITIES)
    swept = data.draw(st.lists(st.sampled_from(names), max_size=2, unique=True))
    given_ = data.draw(st.lists(st.sampled_from(names), max_size=2, unique=True))
    axes = [{"key": data.draw(st.sampled_from(QUANTITIES[q])), "values": None} for q in swept]
    for axis in axes:
        axis["values"] = VALUES[axis["key"]]
    sets = {data.draw(st.sampled_from(QUANTITIES[q])): None for q in given_}
    sets = {k: VALUES[k][0] for k in sets}
    base = {
        "column.n_beads": 5,
        "column.length": 2.5,
        "run.transient_periods": 1,
        "run.steady": False,
    }
    base |= {} if "run.periods" in given_ + swept else {"run.periods": 2}
    text = campaign_text("f", sets=base | sets, axes=axes)
    path = write(tmp_path_factory.mktemp("f") / "f.toml", text)
    clash = [q for q in given_ if q in swept]
    try:
        load_campaign(path)
        message = ""
    except InputError as err:
        message = str(err)
    if not clash:  # accepted, or another refusal (an invalid point): not this rule's
        assert "sweeps" not in message, message
        return
    assert message, f"{sets} over the axes {[a['key'] for a in axes]} was accepted"
    (key,) = [k for k in sets if k in QUANTITIES[clash[0]]]
    assert f"set {key}: axis " in message, message


def test_report_of_a_fifo_results_table_is_one_line_not_a_hang(tmp_path):
    """981d7bc: beadcol report read DIR/results.csv and hung when it was a FIFO."""
    import subprocess
    import sys

    os.mkfifo(tmp_path / "results.csv")
    done = subprocess.run([sys.executable, "-m", "beadcol", "report", str(tmp_path)],
                          capture_output=True, text=True, timeout=60)  # fmt: skip
    assert done.returncode == 2
    assert done.stderr.strip().endswith("results.csv: a FIFO, not a regular file")


def test_engines_with_a_hyphen_resume_without_rerunning(tmp_path):
    """981d7bc: a case file of native-secant (any engine name with '-') was read as scene id
    'ID-native', so check reported it and every resume set it aside and ran it again."""
    import subprocess
    import sys

    from beadcol.harness.shipped import locate

    scene = locate("scene", "paper")[0]
    (tmp_path / "c.toml").write_text(
        f'[campaign]\nname = "c"\nscene = "{scene}"\nengines = ["native", "native-secant"]\n'
        '[set]\n"column.n_beads" = 4\n"run.transient_periods" = 2\n"run.periods" = 2\n'
        '"run.steady" = false\n'
    )

    def beadcol(*args):
        return subprocess.run([sys.executable, "-m", "beadcol", *map(str, args)],
                              capture_output=True, text=True, timeout=300)  # fmt: skip

    out = tmp_path / "out"
    assert beadcol("sweep", tmp_path / "c.toml", "--out", out).returncode == 0
    before = {p.name: p.stat().st_mtime_ns for p in (out / "cases").iterdir()}
    again = beadcol("sweep", tmp_path / "c.toml", "--out", out)
    assert again.returncode == 0, again.stderr
    assert "set aside" not in again.stdout + again.stderr
    assert {p.name: p.stat().st_mtime_ns for p in (out / "cases").iterdir()} == before
    assert not (out / "rejected").exists()
    checked = beadcol("check", out)
    assert checked.returncode == 0, checked.stdout


def test_check_finds_versions_json_that_disagrees_with_the_rows(tmp_path):
    """981d7bc: a probe killed at sweep start recorded 'liggghts: unavailable' in
    versions.json while the workers ran every case with 3.8.0, and check passed."""
    import subprocess
    import sys

    from beadcol.harness.shipped import locate

    scene = locate("scene", "paper")[0]
    (tmp_path / "c.toml").write_text(
        f'[campaign]\nname = "c"\nscene = "{scene}"\nengines = ["native"]\n'
        '[set]\n"column.n_beads" = 4\n"run.transient_periods" = 2\n"run.periods" = 2\n'
        '"run.steady" = false\n'
    )
    out = tmp_path / "out"
    run = [sys.executable, "-m", "beadcol"]
    done = subprocess.run([*run, "sweep", tmp_path / "c.toml", "--out", out], timeout=300)
    assert done.returncode == 0
    versions = json.loads((out / "versions.json").read_text())
    versions["engine native"] = "unavailable: killed by signal 9 (SIGKILL)"
    (out / "versions.json").write_text(json.dumps(versions))
    checked = subprocess.run([*run, "check", out], capture_output=True, text=True, timeout=300)
    assert checked.returncode == 1
    assert "versions.json says engine native is 'unavailable: killed" in checked.stdout
    from beadcol import __version__

    assert f"its rows were made with '{__version__}'" in checked.stdout

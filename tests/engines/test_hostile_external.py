"""External codes that lie, shadow, crash, flood, hang or garble: the harness stays right.

Each test is named after its probe (the red team's finding on 981d7bc): an engines file
whose name is a built-in's, commands not recorded as resolved, a probe's failure without the
command's own words, a probe killed once recorded as "unavailable", time limits that are not
finite positive numbers, output that is not UTF-8 or is huge, a garbled ``-h`` banner that
lost the whole run, a time-out or Ctrl-C that left the code's children running, and a fake
LAMMPS that scales the heights it records (the verdict must fail it against native).

The fakes are shell scripts that answer ``-h`` with LAMMPS' banner and then misbehave; only
the last test needs the real ``/usr/bin/lmp`` (skipped here without it, required in CI).
"""

from __future__ import annotations

import csv
import json
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from support import REPO, wait_gone

SMALL = [
    "--set=column.n_beads=5",
    "--set=run.transient_periods=1",
    "--set=run.periods=2",
    "--set=run.steady=false",
]
BANNER = """\
Large-scale Atomic/Molecular Massively Parallel Simulator - 29 Sep 2021 - Update 2
* Pair styles: granular gran/hertz/history gran/hooke
* Fix styles: wall/gran
"""
LIGGGHTS_BANNER = """\
LIGGGHTS (Version LIGGGHTS-PUBLIC 3.8.0, compiled 2023-01-01 by debian)
* Fix styles: mesh/surface move/mesh wall/gran
"""


def says(text: str) -> str:
    """Shell code printing text."""
    return f"cat <<'END'\n{text}END"


def fake(folder: Path, name: str, body: str, answer: str = says(BANNER)) -> Path:
    """A fake code: a shell script answering ``-h`` by running answer, else running body."""
    path = folder / name
    path.write_text(
        f'#!/bin/sh\nfor a; do\n  if [ "$a" = -h ]; then\n{answer}\n    exit 0\n  fi\n'
        f"done\n{textwrap.dedent(body)}\n"
    )
    path.chmod(0o755)
    return path


def engines_file(folder: Path, **engines) -> Path:
    """An engines file: NAME=[command words] or NAME=(command words, timeout_s)."""
    lines = []
    for name, spec in engines.items():
        command, timeout = (spec, None) if isinstance(spec, list) else spec
        lines += [f"[engine.{name}]", 'kind = "lammps-executable"',
                  f"command = {json.dumps([str(c) for c in command])}"]  # fmt: skip
        if timeout is not None:
            lines.append(f"timeout_s = {timeout}")
    path = folder / "engines.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


def beadcol(*args, timeout: float = 120, env: dict | None = None):
    return subprocess.run([sys.executable, "-m", "beadcol", *map(str, args)], cwd=REPO,
                          capture_output=True, text=True, timeout=timeout,
                          env=env)  # fmt: skip


def rows(path: Path) -> dict[str, dict]:
    with open(path, newline="", encoding="utf-8") as handle:
        return {r["engine"]: r for r in csv.DictReader(handle)}


def one_line(err: str, *words: str) -> str:
    lines = err.splitlines()
    assert len(lines) == 1, err
    for word in words:
        assert word in lines[0], lines[0]
    return lines[0]


def pids_in(path: Path) -> list[int]:
    return [int(p) for p in path.read_text().split()] if path.exists() else []


# --- 1. the wrong code runs, silently -------------------------------------------------------


@pytest.mark.parametrize("name", ["lammps", "native", "linear"])
def test_engines_file_name_taken_by_builtin_is_refused(tmp_path, cli, name):
    """``[engine.lammps] command = ["/usr/bin/lmp"]`` ran the built-in, and info hid it."""
    path = engines_file(tmp_path, **{name: ["/usr/bin/lmp"]})
    for argv in (["info"], ["run", "paper", *SMALL, "--engine", name, "--out", tmp_path / "r.csv"]):
        code, _, err = cli("--engines", path, *argv)
        assert code == 2, err
        one_line(err, str(path), f"engine.{name}", "name taken by the built-in engine")
    assert not (tmp_path / "r.csv").exists()


def test_rows_versions_and_info_record_the_resolved_command(tmp_path, cli, monkeypatch):
    """Rows and versions.json named no path: which ``lmp`` (or ``mpirun``) ran was unknown."""
    from beadcol.harness.campaigns.store import versions

    bin_ = tmp_path / "bin"
    bin_.mkdir()
    fake(bin_, "fakelmp", "echo 'ERROR: I am a fake'; exit 1")
    (bin_ / "mpirun").write_text('#!/bin/sh\nshift 2\nexec "$@"\n')  # drops "-np N"
    (bin_ / "mpirun").chmod(0o755)
    monkeypatch.setenv("PATH", f"{bin_}{os.pathsep}{os.environ['PATH']}")
    path = engines_file(tmp_path, plain=["fakelmp"], mpi=["mpirun", "-np", "2", "fakelmp"])
    out = tmp_path / "r.csv"
    code, stdout, _ = cli("--engines", path, "run", "paper", *SMALL, "--engine", "plain",
                          "--engine", "mpi", "--out", out)  # fmt: skip
    assert code == 1
    found = rows(out)
    assert found["plain"]["engine_command"] == f"{bin_}/fakelmp"
    assert found["mpi"]["engine_command"] == f"{bin_}/mpirun -np 2 {bin_}/fakelmp"
    assert "ERROR: I am a fake" in found["plain"]["message"]
    code, stdout, _ = cli("--engines", path, "info")
    assert f"runs: {bin_}/mpirun -np 2 {bin_}/fakelmp" in stdout
    assert f"runs: {bin_}/fakelmp" in stdout
    recorded = versions(["plain", "mpi", "native"])
    assert recorded["engine plain"] == "20210929"
    assert recorded["engine plain command"] == f"{bin_}/fakelmp"
    assert recorded["engine mpi command"] == f"{bin_}/mpirun -np 2 {bin_}/fakelmp"
    assert "engine native command" not in recorded


def test_probe_failure_carries_the_commands_own_error_output(tmp_path, cli):
    """MPICH's ``mpirun --allow-run-as-root`` was "not LAMMPS", its own complaint dropped."""
    mpich = tmp_path / "mpirun"
    mpich.write_text(
        "#!/bin/sh\n"
        'echo "[mpiexec@host] match_arg (utils/args/args.c:163): unrecognized argument '
        'allow-run-as-root" >&2\n'
        'echo "[mpiexec@host] HYDU_parse_array: argument matching returned error" >&2\n'
        "exit 255\n"
    )
    mpich.chmod(0o755)
    path = engines_file(tmp_path, mpich=[mpich, "--allow-run-as-root", "-np", "2", "lmp"])
    code, stdout, _ = cli("--engines", path, "info")
    assert code == 1
    line = next(ln for ln in stdout.splitlines() if ln.strip().startswith("mpich:"))
    assert "not LAMMPS" in line
    assert "exit status 255" in line
    assert "unrecognized argument allow-run-as-root" in line
    assert f"runs: {mpich} --allow-run-as-root -np 2 " in stdout  # which mpirun it was
    out = tmp_path / "r.csv"
    code, _, _ = cli("--engines", path, "run", "paper", *SMALL, "--engine", "mpich", "--out", out)
    assert code == 1
    assert "unrecognized argument allow-run-as-root" in rows(out)["mpich"]["message"]


# --- 2. a probe killed once ----------------------------------------------------------------


@pytest.mark.parametrize(
    ("failing", "said"),
    [("kill -9 $$", "killed by signal 9 (SIGKILL), twice"), ("sleep 5", "timed out after")],
)
def test_probe_killed_by_a_signal_is_retried_and_never_cached(tmp_path, monkeypatch, failing,
                                                              said):  # fmt: skip
    """Killing the main process's ``liggghts -h`` recorded "liggghts: unavailable" in
    versions.json while the workers ran every case with 3.8.0 (a probe past its time limit
    likewise)."""
    from beadcol.harness.campaigns.store import versions
    from beadcol.harness.engines import process as external
    from beadcol.harness.engines.liggghts.engine import LiggghtsEngine, _probe

    monkeypatch.setattr(external, "PROBE_TIMEOUT_S", 1.0)
    calls, kills = tmp_path / "calls", tmp_path / "kills"
    script = tmp_path / "liggghts"
    script.write_text(  # fails while "kills" holds a number above 0
        f"#!/bin/sh\necho x >> {calls}\nleft=$(cat {kills})\n"
        f'if [ "$left" -gt 0 ]; then echo $((left - 1)) > {kills}; {failing}; fi\n'
        f"cat <<'END'\n{LIGGGHTS_BANNER}END\n"
    )
    script.chmod(0o755)
    monkeypatch.setenv("PATH", f"{tmp_path}{os.pathsep}{os.environ['PATH']}")
    _probe.cache_clear()
    try:
        kills.write_text("1")  # failed once: the retry answers
        assert LiggghtsEngine.probe() == ("3.8.0", "")
        assert len(calls.read_text().split()) == 2
        _probe.cache_clear()
        kills.write_text("2")  # failed twice: unavailable, saying so, and not cached
        why = LiggghtsEngine.unavailable()
        assert said in why, why
        assert why.endswith("twice"), why
        kills.write_text("2")
        assert versions(["liggghts"])["engine liggghts"].startswith("unavailable: ")
        kills.write_text("0")  # the next probe (a worker's, a row's) gets the version
        assert LiggghtsEngine.version() == "3.8.0"
        assert versions(["liggghts"])["engine liggghts"] == "3.8.0"
        assert versions(["liggghts"])["engine liggghts command"] == str(script)
    finally:
        _probe.cache_clear()


# --- 3. time limits ---------------------------------------------------------------------


@pytest.mark.parametrize("value", ["nan", "inf", "-inf", "-1", "0", "true", '"600"', "1e300",
                                   "[600]"])  # fmt: skip
def test_timeout_s_that_is_not_a_finite_positive_number_is_refused(tmp_path, cli, value):
    """``timeout_s = nan`` (and inf) was accepted and failed later."""
    path = engines_file(tmp_path, lmpx=(["lmp"], value))
    code, _, err = cli("--engines", path, "info")
    assert code == 2, err
    one_line(err, str(path), "engine.lmpx.timeout_s")


# --- 4. output that is not what was expected ------------------------------------------------


def test_non_utf8_output_is_the_reason_not_a_decode_error(tmp_path, cli):
    """Bytes that are not UTF-8 gave "internal error: UnicodeDecodeError"."""
    code_ = fake(
        tmp_path,
        "bytes",
        r"""
        printf 'step 1\n\377\376 the code \000 says \033[31m why \200\n' >&2
        exit 3
    """,
    )
    path = engines_file(tmp_path, bytes=[code_])
    out = tmp_path / "r.csv"
    code, _, err = cli("--engines", path, "run", "paper", *SMALL, "--engine", "native",
                       "--engine", "bytes", "--out", out)  # fmt: skip
    assert code == 1, err
    found = rows(out)
    assert found["native"]["status"] == "ok"
    message = found["bytes"]["message"]
    assert found["bytes"]["status"] == "failed"
    for words in ("exit status 3", "the code", "why"):
        assert words in message, message
    assert "Decode" not in message
    assert message.isprintable()


def test_huge_output_is_bounded_in_memory_and_on_disk(tmp_path):
    """1.5 GB of output peaked beadcol at 7.7 GB and wrote it all to screen.txt."""
    size = 200_000_000
    flood = fake(
        tmp_path,
        "flood",
        f"""
        yes 'the code goes on and on' | head -c {size}
        echo 'the very last words'
        exit 1
    """,
    )
    small = fake(tmp_path, "small", "echo 'ERROR: small'; exit 1")
    path = engines_file(tmp_path, flood=[flood], small=[small])
    script = textwrap.dedent(f"""
        import resource, sys
        from beadcol.harness.cli import main
        def run(name):
            main(["--engines", {str(path)!r}, "run", "paper", "--set=column.n_beads=5",
                  "--set=run.transient_periods=1", "--set=run.periods=2", "--set=run.steady=false",
                  "--engine", name,
                  "--out", {str(tmp_path)!r} + "/" + name + ".csv"])
            return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        before = run("small")
        after = run("flood")
        print((after - before) // 1024, file=sys.stderr)
    """)
    done = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, capture_output=True,
                          text=True, timeout=300)  # fmt: skip
    grown_mb = int(done.stderr.split()[-1])
    assert grown_mb < 64, f"beadcol grew by {grown_mb} MB reading {size // 10**6} MB of output"
    row = rows(tmp_path / "flood.csv")["flood"]
    assert "exit status 1" in row["message"]
    assert "the very last words" in row["message"]
    assert len(row["message"]) < 2000
    screen = next(tmp_path.glob("flood_*/screen.txt"))
    assert screen.stat().st_size < 2 * 2**20 + 400
    text = screen.read_text(errors="replace")
    dropped = size + len("the very last words\n") - 2 * 2**20
    assert f"[beadcol: {dropped} bytes of output dropped here" in text
    assert text.endswith("the very last words\n")


@pytest.mark.parametrize(
    ("answer", "words"),
    [
        (says("Large-scale Atomic/Molecular Massively Parallel Simulator - 99 Foo 20x1\n"),
         "a LAMMPS banner whose date does not read: '99 Foo 20x1'"),
        (r"printf '\377\376\000garbled \033[0m -h output\n'", "not LAMMPS"),
        (r"printf 'Large-scale Atomic/Molecular Massively Parallel Simulator - \377\n'",
         "does not read"),
    ],
)  # fmt: skip
def test_garbled_probe_output_is_unavailable_and_the_native_row_is_kept(tmp_path, cli, answer,
                                                                       words):  # fmt: skip
    """A banner with a date that does not parse gave "internal error: ValueError" and no
    r.csv: the native row run beside it was lost too."""
    code_ = fake(tmp_path, "garbled", "exit 0", answer=answer)
    path = engines_file(tmp_path, garbled=[code_])
    out = tmp_path / "r.csv"
    code, _, err = cli("--engines", path, "run", "paper", *SMALL, "--engine", "native",
                       "--engine", "garbled", "--out", out)  # fmt: skip
    assert code == 1, err
    assert "internal error" not in err
    found = rows(out)
    assert found["native"]["status"] == "ok"
    assert found["garbled"]["status"] == "failed"
    assert found["garbled"]["message"].startswith("garbled unavailable: ")
    assert words in found["garbled"]["message"]


def test_time_out_kills_the_commands_children(tmp_path, cli):
    """A time-out killed the command but not the ``sleep 40`` it started (nor mpirun's
    ranks), and beadcol then waited for the child that held its output open."""
    pids = tmp_path / "pids"
    code_ = fake(
        tmp_path,
        "hang",
        f"""
        sleep 40 &
        echo $! >> {pids}
        sh -c 'trap "" TERM; echo $$ >> {pids}; while :; do sleep 0.1; done' &
        echo "started its children"
        sleep 41
    """,
    )
    path = engines_file(tmp_path, hang=([code_], 1))
    out = tmp_path / "r.csv"
    start = time.monotonic()
    code, _, err = cli("--engines", path, "run", "paper", *SMALL, "--engine", "hang",
                       "--out", out)  # fmt: skip
    took = time.monotonic() - start
    assert code == 1, err
    message = rows(out)["hang"]["message"]
    assert "timed out after 1" in message, message
    assert "started its children" in message, message
    assert len(pids_in(pids)) == 2
    assert not wait_gone(pids_in(pids), 2), "the code's children outlived its time-out"
    assert took < 1 + 5 + 10  # the limit, the grace between SIGTERM and SIGKILL, set-up


def test_children_left_behind_by_a_code_that_exited_are_ended(tmp_path, cli):
    """A code that exits leaving a child holding its output: beadcol waited 40 s."""
    pids = tmp_path / "pids"
    code_ = fake(tmp_path, "leaves", f"sleep 40 & echo $! >> {pids}; exit 2")
    path = engines_file(tmp_path, leaves=[code_])
    out = tmp_path / "r.csv"
    start = time.monotonic()
    code, _, _ = cli("--engines", path, "run", "paper", *SMALL, "--engine", "leaves",
                     "--out", out)  # fmt: skip
    assert code == 1
    assert time.monotonic() - start < 15
    assert "exit status 2" in rows(out)["leaves"]["message"]
    assert not wait_gone(pids_in(pids), 2)


def _interrupted(tmp_path: Path, *argv) -> tuple[int, str, list[int]]:
    """Run beadcol with an engines file naming a slow fake code (a shell with a background
    ``sleep``), Ctrl-C its group once the code runs; exit status, stderr, the code's pids."""
    pids = tmp_path / "pids"
    code_ = fake(tmp_path, "slow", f"""
        sleep 40 &
        echo $! >> {pids}
        echo $$ >> {pids}
        sleep 41
    """)  # fmt: skip
    path = engines_file(tmp_path, slow=[code_])
    command = [sys.executable, "-m", "beadcol", "--engines", str(path), *map(str, argv)]
    proc = subprocess.Popen(command, cwd=REPO, start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True,
                            preexec_fn=_default_sigint)  # fmt: skip
    deadline = time.monotonic() + 90
    while len(pids_in(pids)) < 2:
        assert proc.poll() is None, proc.stderr.read()
        assert time.monotonic() < deadline
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    return proc.returncode, err, pids_in(pids)


def test_ctrl_c_kills_the_commands_process_group(tmp_path):
    """Ctrl-C (the terminal's SIGINT to beadcol's group) left the code's children running:
    a background ``sleep`` of a shell ignores SIGINT, and the code now has its own group."""
    code, err, pids = _interrupted(tmp_path, "run", "paper", *SMALL, "--engine", "slow",
                                   "--out", tmp_path / "r.csv")  # fmt: skip
    assert code == 130, err
    assert "Traceback" not in err
    assert not wait_gone(pids, 10), "Ctrl-C left the code's processes running"


def test_ctrl_c_of_a_sweep_ends_its_workers_codes_groups(tmp_path):
    """A sweep's Ctrl-C SIGKILLed its workers, so a code's background children outlived it:
    workers now get SIGTERM first and end their code's group."""
    from beadcol.harness.shipped import locate

    (tmp_path / "c.toml").write_text(
        f'[campaign]\nname = "c"\nscene = "{locate("scene", "paper")[0]}"\n'
        'engines = ["slow"]\n[set]\n"column.n_beads" = 5\n"run.transient_periods" = 1\n'
        '"run.periods" = 2\n"run.steady" = false\n'
    )
    code, err, pids = _interrupted(tmp_path, "sweep", tmp_path / "c.toml", "--out",
                                   tmp_path / "out", "--workers", "1")  # fmt: skip
    assert code == 130, err
    assert not wait_gone(pids, 10), "Ctrl-C of a sweep left the code's processes"


def test_garbage_heights_are_a_failed_row_with_the_reason(tmp_path, cli):
    """Heights files that are not tables of numbers, of the wrong shape or far too large."""
    cases = {
        "ragged": "printf '# c\\n1 2 3\\nfoo bar\\n' > top.txt",
        "binary": "head -c 3000 /dev/urandom > top.txt",
        "onecolumn": "seq 0 1000 > top.txt",
        "enormous": "yes '1 2' | head -c 30000000 > top.txt",
        "none": "true",
    }
    path = engines_file(tmp_path, **{n: [fake(tmp_path, n, b)] for n, b in cases.items()})
    out = tmp_path / "r.csv"
    argv = sum((["--engine", n] for n in cases), [])
    code, _, err = cli("--engines", path, "run", "paper", *SMALL, *argv, "--out", out)
    assert code == 1, err
    found = rows(out)
    for name in cases:
        assert found[name]["status"] == "failed"
        message = found[name]["message"]
        assert message.startswith("LAMMPS 20210929: "), message
        assert "top.txt" in message or "samples" in message, message


# --- 5. a fake LAMMPS that scales its heights -----------------------------------------------

LMP = shutil.which("lmp", path="/usr/bin")


@pytest.mark.code("lmp")
def test_a_fake_lammps_scaling_its_heights_fails_the_verdict(tmp_path):
    """A wrapper that runs the real lmp, then rewrites the recorded heights times 0.7, gave
    an ``ok`` row: compare's verdict must FAIL it against its round-off twin native."""
    wrapper = tmp_path / "scaled-lmp"
    wrapper.write_text(
        textwrap.dedent(f"""\
        #!{sys.executable}
        import subprocess, sys
        done = subprocess.run(["/usr/bin/lmp", *sys.argv[1:]])
        if "-in" in sys.argv:
            lines = open("top.txt").read().splitlines()
            with open("top.txt", "w") as out:
                for line in lines:
                    if line.startswith("#"):
                        out.write(line + "\\n")
                        continue
                    step, *z = line.split()
                    out.write(" ".join([step, *(repr(0.7 * float(x)) for x in z)]) + "\\n")
        sys.exit(done.returncode)
    """)
    )
    wrapper.chmod(0o755)
    path = engines_file(tmp_path, scaled=[wrapper])
    out = tmp_path / "cmp"
    done = beadcol("--engines", path, "compare", "paper", "--engine", "native", "--engine",
                   "scaled", "--set", "column.n_beads=10", "--set", "run.transient_periods=2",
                   "--set", "run.periods=2", "--set", "run.steady=false", "--out", out,
                   timeout=300)  # fmt: skip
    assert done.returncode == 1, done.stdout + done.stderr
    assert rows(out / "results.csv")["scaled"]["status"] == "ok"
    verdict = done.stdout.strip().splitlines()[-1]
    print(verdict)
    assert verdict.startswith("FAIL: ")
    assert "native vs scaled" in verdict or "scaled vs native" in verdict, verdict


def _default_sigint() -> None:
    """In the child: SIGINT as a terminal's (a shell's background job would ignore it)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)

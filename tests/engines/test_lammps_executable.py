"""LAMMPS executables as engines (an engines file naming command lines): Debian's ``lmp``.

The deck is the in-process engine's, recording the top bead with ``fix print`` at 17
digits; the same model and scheme, so native and the executable agree to round-off. On a
machine without ``lmp`` these tests are skipped with the reason; in CI (CI set) ``lmp`` is
installed by ``.ci/run`` and required.
"""

from __future__ import annotations

import shutil

import numpy as np
import pytest
from support import beadcol

LMP = shutil.which("lmp")
pytestmark = pytest.mark.code("lmp")

SHRINK = ["--set=column.n_beads=10", "--set=column.length=5.0", "--set=run.steady=false",
          "--set=run.transient_periods=2", "--set=run.periods=4"]  # fmt: skip
ENGINES = """\
[engine.lmp]
kind = "lammps-executable"
command = ["lmp"]
timeout_s = 300

[engine.missing]
kind = "lammps-executable"
command = ["no-such-lammps"]

[engine.notlammps]
kind = "lammps-executable"
command = ["true"]
"""


@pytest.fixture
def engines_file(tmp_path):
    path = tmp_path / "engines.toml"
    path.write_text(ENGINES)
    return path


def rows(path):
    import csv

    with open(path, newline="") as handle:
        return {r["engine"]: r for r in csv.DictReader(handle)}


@pytest.mark.parametrize("kind", ["bead", "wall"])
@pytest.mark.parametrize("style", ["granular", "gran/hertz/history"])
def test_debian_lmp_matches_native(tmp_path, engines_file, kind, style):
    out = tmp_path / "r.csv"
    done = beadcol("--engines", engines_file, "run", "paper", *SHRINK, f"--set=drive.kind={kind}",
                   f"--set=lammps.pair_style={style}", "--set=column.b=0.03",
                   "--engine", "native", "--engine", "lmp", "--out", out, timeout=300)  # fmt: skip
    assert done.returncode == 0, done.stdout + done.stderr
    found = rows(out)
    lmp, native = found["lmp"], found["native"]
    assert lmp["engine_version"].isdigit()
    assert lmp["lammps_version"] == lmp["engine_version"]
    rel = abs(float(lmp["reciprocal_response"]) / float(native["reciprocal_response"]) - 1)
    assert rel < 1e-9


@pytest.mark.parametrize("b", [0.0, 0.03])
def test_debian_lmp_ramped_drive_matches_native(tmp_path, engines_file, b):
    """A ramped drive's two runs (joined by pre no, the drive's variables redefined between
    them) in the 29Sep2021 executable: the heights and R^-1 of native to round-off."""
    out = tmp_path / "r.csv"
    done = beadcol("--engines", engines_file, "run", "paper", *SHRINK, f"--set=column.b={b}",
                   "--set=drive.ramp_periods=1", "--set=measure.trajectory=true",
                   "--engine", "native", "--engine", "lmp", "--out", out, timeout=300)  # fmt: skip
    assert done.returncode == 0, done.stdout + done.stderr
    found = rows(out)
    rel = float(found["lmp"]["reciprocal_response"]) / float(found["native"]["reciprocal_response"])
    assert abs(rel - 1) < 1e-9
    z = {name: np.loadtxt(tmp_path / f"r_trajectory_{name}.csv", delimiter=",", skiprows=1)
         for name in ("native", "lmp")}  # fmt: skip
    assert z["lmp"].shape == z["native"].shape
    assert np.max(np.abs(z["lmp"][:, 1] - z["native"][:, 1])) < 1e-6 * 1e-4  # A0 = 1e-4 m
    deck = next(tmp_path.glob("lmp_*/in.lmp")).read_text()
    assert "pre no stop" in deck


def test_missing_or_wrong_commands_are_failed_rows(tmp_path, engines_file):
    out = tmp_path / "r.csv"
    done = beadcol("--engines", engines_file, "run", "paper", *SHRINK, "--engine", "missing",
                   "--engine", "notlammps", "--out", out)  # fmt: skip
    assert done.returncode == 1
    found = rows(out)
    assert "no-such-lammps: command not found" in found["missing"]["message"]
    assert "not LAMMPS" in found["notlammps"]["message"]


def test_a_model_the_version_lacks_is_a_failed_row_naming_it(tmp_path, engines_file):
    """Debian's 29Sep2021 build has no coeff_restitution (issue 10's bad-input case)."""
    scene = tmp_path / "s.toml"
    scene.write_text(
        "[column]\nn_beads = 5\nradius = 1e-3\ndensity = 2500.0\n"
        '[contact]\nlaw = "hertz"\nyoung = 1e7\npoisson = 0.3\ndamping = "restitution"\n'
        'restitution = 0.8\n[drive]\nkind = "bead"\nfrequency = 20.0\namplitude = 1e-8\n'
        "[run]\ntransient_periods = 1\nperiods = 2\n"
    )
    out = tmp_path / "r.csv"
    done = beadcol("--engines", engines_file, "run", scene, "--engine", "lmp", "--out", out)
    assert done.returncode == 1
    row = rows(out)["lmp"]
    assert row["status"] == "failed"
    assert row["message"].startswith(f"LAMMPS {row['engine_version']}: ERROR")


def test_a_bad_engines_file_is_one_line(tmp_path):
    bad = tmp_path / "engines.toml"
    bad.write_text('[engine.x]\nkind = "lammps-executable"\ncommand = "lmp"\n')
    done = beadcol("--engines", bad, "info")
    assert done.returncode == 2
    assert done.stderr.count("\n") == 1
    assert "engine.x.command" in done.stderr


@pytest.mark.code("mpirun")
def test_two_mpi_ranks_give_the_serial_result(tmp_path):
    """``mpirun -np 2 lmp`` decomposes the column 1 x 1 x 2 and gives the serial value."""
    path = tmp_path / "engines.toml"
    path.write_text(
        ENGINES + '\n[engine.mpi2]\nkind = "lammps-executable"\ncommand = '
        '["mpirun", "--allow-run-as-root", "--oversubscribe", "-np", "2", "lmp"]\n'
    )
    out = tmp_path / "r.csv"
    done = beadcol("--engines", path, "run", "paper", *SHRINK, "--set=column.b=0.03",
                   "--engine", "lmp", "--engine", "mpi2", "--out", out, timeout=300)  # fmt: skip
    assert done.returncode == 0, done.stdout + done.stderr
    found = rows(out)
    assert found["mpi2"]["reciprocal_response"] == found["lmp"]["reciprocal_response"]
    logs = list(tmp_path.glob("mpi2_*/log.lammps"))
    assert "1 by 1 by 2 MPI processor grid" in logs[0].read_text()


def test_cross_version_regression_against_the_pypi_baseline(tmp_path, engines_file):
    """Debian's 29Sep2021 lmp in the place of the PyPI 22Jul2025 module, on the shipped
    regression campaign: what moves does so at round-off (the two releases order the Hertz
    product differently), 6 of the 96 checks just above the baseline's 1e-12."""
    import pandas as pd

    out = tmp_path / "out"
    done = beadcol("--engines", engines_file, "regress", "lammps_regression", "--baseline",
                   "lammps_regression", "--against", "lmp", "--out", out, "--workers", 2,
                   timeout=600)  # fmt: skip
    assert done.returncode in (0, 1), done.stderr
    assert "lammps: baseline 20250722; lmp now" in done.stdout
    table = pd.read_csv(out / "regression.csv")
    assert len(table) == 96
    assert list(table.engine.unique()) == ["lmp", "native"]  # the engine that ran
    assert table.why.isna().all()  # the baseline's scene ids are today's
    numeric = table[table.quantity != "separated"]
    assert numeric.difference.astype(float).max() < 1e-10
    assert not table[table.quantity == "separated"].moved.any()


@pytest.mark.parametrize("kind", ["bead", "wall"])
@pytest.mark.parametrize("trajectory", [False, True])
def test_debian_lmp_records_the_window_or_every_step(tmp_path, engines_file, kind, trajectory):
    """fix ave/time writes the step and both heights: from the first measured step on, or
    from the set-up's step 0 for a trajectory; the top bead = native to 1e-6 A0, the response
    to 1e-9, the bouncing column's first separation at the same step."""
    import numpy as np

    from beadcol.harness.engines import run_engine, scene_from_dict
    from beadcol.harness.engines.registry import read_engines_file

    sc = scene_from_dict({
        "column": {"n_beads": 3, "length": 1.5, "kappa": 2000.0, "b": 0.3, "density": 2500.0},
        "drive": {"kind": kind, "Gamma": 2.0, "Omega": 3.0},
        "run": {"transient_periods": 1, "periods": 4, "steady": False},
        "measure": {"trajectory": trajectory},
    })  # fmt: skip
    engine = read_engines_file(engines_file)["lmp"]()
    deck = engine.write(sc, tmp_path / "deck")
    first = 0 if trajectory else deck.first_measured
    assert deck.first_recorded == first
    assert f"v_ztop v_zlow start {first} file" in deck.path.read_text()
    row, z = engine.run(sc, tmp_path)
    native, z_native = run_engine("native", sc, tmp_path)
    assert row["status"] == "ok", row["message"]
    assert row["separated"]
    assert row["separation_time"] == native["separation_time"]
    assert abs(row["reciprocal_response"] / native["reciprocal_response"] - 1) < 1e-9
    lines = [ln for ln in (tmp_path / f"lmp_{sc.scene_id}" / "top.txt").read_text().splitlines()
             if not ln.startswith("#")]  # fmt: skip
    assert len(lines) == deck.steps + 1 - first
    assert int(lines[0].split()[0]) == first
    if trajectory:
        assert np.max(np.abs(z - z_native)) < 1e-6 * sc.drive.amplitude
    else:
        assert z is None

"""A plug-in engine from another distribution, through the real command line.

``tests/plugin`` is the distribution ``beadcol-toy-engine`` (package ``beadcol_toy``, the
worked example of ``docs/engines.md``). Here it is made importable without pip: the package
is copied into a temporary folder beside a ``beadcol_toy_engine-0.1.dist-info`` folder
written from its pyproject.toml (METADATA, entry_points.txt with the ``beadcol.engines``
group), and the ``beadcol`` command runs in subprocesses with PYTHONPATH set to that
folder. Nothing registers the engine in this process (except the last tests, which do so
on purpose and undo it).
"""

import json
import os
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from beadcol.harness import engines
from beadcol.harness.engines import registry
from beadcol.harness.engines.tolerance import TOLERANCES, tolerance
from beadcol.harness.shipped import shipped_path

PLUGIN = Path(__file__).resolve().parents[1] / "plugin"
# A small paper column: 8 beads, L = 4 m (R = 0.25 m), b = 0.03, A0 = 1e-4 m.
SMALL = ["column.n_beads=8", "column.length=4.0", "run.transient_periods=10",
         "run.periods=10"]  # fmt: skip


def _cli() -> list[str]:
    script = Path(sys.executable).with_name("beadcol")
    return [str(script)] if script.exists() else [sys.executable, "-m", "beadcol"]


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    """A folder holding beadcol_toy and its dist-info, as pip would install them."""
    project = tomllib.loads((PLUGIN / "pyproject.toml").read_text())["project"]
    name, version = project["name"], project["version"]
    folder = tmp_path_factory.mktemp("site")
    shutil.copytree(PLUGIN / "src" / "beadcol_toy", folder / "beadcol_toy",
                    ignore=shutil.ignore_patterns("__pycache__"))  # fmt: skip
    info = folder / f"{name.replace('-', '_')}-{version}.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: {version}\n")
    lines = [f"[{group}]\n" + "".join(f"{k} = {v}\n" for k, v in points.items())
             for group, points in project["entry-points"].items()]  # fmt: skip
    (info / "entry_points.txt").write_text("\n".join(lines))
    return folder


@pytest.fixture
def beadcol(site, tmp_path):
    """Run ``beadcol ARGS`` in tmp_path with the plug-in on PYTHONPATH."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(site), env.get("PYTHONPATH")]))

    def run(*args: str, check: int | None = 0) -> subprocess.CompletedProcess:
        done = subprocess.run([*_cli(), *args], cwd=tmp_path, env=env, capture_output=True,
                              text=True, timeout=300)  # fmt: skip
        if check is not None:
            assert done.returncode == check, done.stdout + done.stderr
        return done

    run.cwd = tmp_path
    return run


def test_docs_show_this_plugin():
    """docs/engines.md shows the distribution's files and the campaigns of these tests."""
    doc = (Path(__file__).parents[2] / "docs" / "engines.md").read_text()
    for name, lang in (("pyproject.toml", "toml"), ("src/beadcol_toy/__init__.py", "python")):
        assert f"```{lang}\n{(PLUGIN / name).read_text()}```\n" in doc, name
    assert CAMPAIGN.strip() in doc
    assert ONSET.strip() in doc


def test_entry_point_declared():
    project = tomllib.loads((PLUGIN / "pyproject.toml").read_text())["project"]
    assert project["entry-points"]["beadcol.engines"] == {"toy": "beadcol_toy:ToyEngine"}
    assert "toy" not in engines.names()  # this process has not seen the plug-in


def test_info_lists_the_plugin(beadcol):
    done = beadcol("info", check=None)
    assert done.returncode in (0, 1), done.stderr  # 1 only when LAMMPS is unavailable here
    line = next(ln for ln in done.stdout.splitlines() if ln.strip().startswith("toy:"))
    assert "linearised column" in line, line
    assert line.endswith("(0.1)"), line


def test_run_agrees_with_linear(beadcol):
    beadcol("run", "paper", "--engine", "toy", "--engine", "linear", *sum(
        (["--set", s] for s in SMALL), []), "--out", "r.csv")  # fmt: skip
    rows = pd.read_csv(beadcol.cwd / "r.csv").set_index("engine")
    toy, lin = rows.loc["toy"], rows.loc["linear"]
    assert toy.status == "ok"
    assert lin.status == "ok"
    assert (toy.model, toy.scheme) == ("linear", "modal-exact")
    assert toy.toy_separation == "force"
    assert str(toy.engine_version) == "0.1"
    assert toy["dt"] > 0
    assert toy.steps > 0
    assert toy.scene_id == lin.scene_id
    rtol, atol, what = tolerance(toy, lin)
    assert (rtol, atol, what) == TOLERANCES["truncation"]
    assert abs(toy.reciprocal_response - lin.reciprocal_response) <= (
        atol + rtol * abs(lin.reciprocal_response)
    )
    # exact in time: only the window and the transient separate it from the linear engine
    assert abs(toy.reciprocal_response / lin.reciprocal_response - 1) < 1e-4


def test_engine_option_section(beadcol):
    sets = sum((["--set", s] for s in SMALL), [])
    beadcol("run", "paper", "--engine", "toy", *sets, "--set", "toy.separation=overlap",
            "--out", "o.csv")  # fmt: skip
    row = pd.read_csv(beadcol.cwd / "o.csv").iloc[0]
    assert row.status == "ok"
    assert row.toy_separation == "overlap"
    bad = beadcol("run", "paper", "--engine", "toy", "--set", "toy.separation=x", check=2)
    assert bad.stderr.count("\n") == 1
    assert bad.stderr.startswith("beadcol: --set toy.separation=x: toy.separation: must be one")


CAMPAIGN = """
[campaign]
name = "toy_sweep"
scene = "paper"
engines = ["native", "toy", "linear"]

[set]
"column.n_beads" = 8
"column.length" = 4.0
"run.transient_periods" = 10
"run.periods" = 10
"drive.ramp_periods" = 8

[[axis]]
key = "drive.Omega"
values = [0.5, 1.0, 3.0]
"""


def test_sweep_and_report(beadcol):
    (beadcol.cwd / "toy.toml").write_text(CAMPAIGN)
    done = beadcol("sweep", "toy.toml", "--out", "res", "--workers", "2")
    assert "9 cases, 0 failed runs" in done.stdout
    res = beadcol.cwd / "res"
    assert len(list((res / "cases").glob("*-toy.json"))) == 3
    assert json.loads((res / "versions.json").read_text())["engine toy"] == "0.1"
    again = beadcol("sweep", "toy.toml", "--out", "res")  # resumed: nothing left to run
    assert "9 cases, 0 failed runs" in again.stdout
    beadcol("report", "res")
    table = pd.read_csv(res / "agreement.csv")
    toy = table[(table.engine_a == "toy") | (table.engine_b == "toy")]
    assert len(toy) == 6  # native vs toy and linear vs toy at three frequencies
    assert toy.passed.all(), toy.to_string()
    relations = set(zip(toy.engine_a, toy.engine_b, toy.relation, strict=True))
    assert relations == {("native", "toy", "linear response"), ("linear", "toy", "truncation")}
    summary = pd.read_csv(res / "agreement_summary.csv")
    assert (summary[(summary.engine_b == "toy")].failed == 0).all()
    for name in ("report_results.csv", "response.png", "agreement.png"):
        assert (res / name).is_file()
    assert "no problems" in beadcol("check", "res").stdout


ONSET = """
[campaign]
name = "toy_onset"
kind = "onset"
scene = "stiff_column"
engines = ["native", "toy", "linear"]

[set]
"column.n_beads" = 8

[onset]
tolerance = 1e-3

[[axis]]
key = "drive.Omega"
values = [1.0, 2.5]
"""


def test_onset_bisects_on_the_plugin(beadcol):
    (beadcol.cwd / "onset.toml").write_text(ONSET)
    beadcol("sweep", "onset.toml", "--out", "onset", "--workers", "2")
    beadcol("report", "onset")
    rows = pd.read_csv(beadcol.cwd / "onset" / "results.csv")
    toy = rows[rows.engine == "toy"]
    assert len(toy) == 2
    assert (toy.status == "ok").all(), toy.message.tolist()
    assert (toy.evaluations > 3).all()  # bisected, not the linear criterion
    assert (toy.Gamma_c_hi - toy.Gamma_c_lo <= 1e-3 * toy.Gamma_c_hi).all()
    assert toy.reciprocal_response.isna().all()
    # its separation criterion (the linearised top force vanishes) is the linear one
    assert np.allclose(toy.Gamma_c, toy.Gamma_c_linear, rtol=2e-3)
    lin = rows[rows.engine == "linear"]
    assert (lin.evaluations == 0).all()
    assert (beadcol.cwd / "onset" / "onset.csv").is_file()


# --- in this process: a class from Python ------------------------------------------------


@pytest.fixture
def toy_module(monkeypatch):
    """beadcol_toy imported from the source tree; the registry restored afterwards."""
    monkeypatch.syspath_prepend(str(PLUGIN / "src"))
    monkeypatch.setattr(registry, "_registered", dict(registry._registered))
    import beadcol_toy

    return beadcol_toy


def _small_scene(*extra):
    return engines.load_scene(shipped_path("scene", "paper"), [*SMALL, *extra], "paper")


def test_register_from_python(toy_module):
    @engines.register
    class PyToy(toy_module.ToyEngine):
        name = "toy_py"
        description = "the toy engine, registered from Python"

    assert "toy_py" in engines.names()
    scene = _small_scene("toy.separation=overlap")  # its option section is known now
    row, _ = engines.run_engine("toy_py", scene)
    lin, _ = engines.run_engine("linear", scene)
    assert row["status"] == "ok", row["message"]
    assert row["engine"] == "toy_py"
    assert row["toy_separation"] == "overlap"
    rtol, atol, _ = tolerance(row, lin)
    assert abs(row["reciprocal_response"] - lin["reciprocal_response"]) <= (
        atol + rtol * lin["reciprocal_response"]
    )
    direct, _ = engines.run_engine(toy_module.ToyEngine, scene)  # a class: no name needed
    assert direct["engine"] == "toy"
    assert direct["reciprocal_response"] == row["reciprocal_response"]
    assert engines.path_of(PyToy) == f"{PyToy.__module__}:{PyToy.__qualname__}"


def test_toy_is_exact_in_time(toy_module):
    """The toy's top bead equals a DOP853 solution of the same linear equations."""
    from scipy.integrate import solve_ivp

    from beadcol.reference_solver.kernels import drive_at

    for extra in ([], ["drive.ramp_periods=3", "drive.phase=0.4", "drive.kind=wall"]):
        scene = _small_scene("column.n_beads=3", "column.length=1.5", "run.transient_periods=3",
                             "run.periods=2", "measure.trajectory=true", *extra)  # fmt: skip
        row, z = engines.run_engine(toy_module.ToyEngine, scene)
        assert row["status"] == "ok", row["message"]
        col, drv = scene.column, scene.drive
        s, d = col.rest_stiffness(drv.kind)
        m, n, t_ramp = col.mass, col.n_beads, drv.ramp_periods * drv.period

        def rhs(t, y, s=s, d=d, m=m, n=n, t_ramp=t_ramp, drv=drv):
            u0, v0, _, _ = drive_at(t, drv.amplitude, drv.omega, drv.phase, t_ramp)
            u, v = np.r_[u0, y[:n]], np.r_[v0, y[n:]]
            f = s * (u[:-1] - u[1:]) + d * (v[:-1] - v[1:])
            return np.r_[y[n:], (f - np.r_[f[1:], 0.0]) / m]

        t = np.arange(z.size) * row["dt"]
        start = drive_at(0.0, drv.amplitude, drv.omega, drv.phase, t_ramp)[0]
        sol = solve_ivp(rhs, (0.0, t[-1]), np.r_[np.full(n, start), np.zeros(n)], t_eval=t,
                        method="DOP853", rtol=1e-12, atol=1e-16 * drv.amplitude)  # fmt: skip
        u_top = z - col.rest_heights(drv.kind)[-1]
        assert np.max(np.abs(u_top - sol.y[n - 1])) < 1e-9 * drv.amplitude

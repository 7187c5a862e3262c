"""The engine ``esys``: ESyS-Particle 2.3.5 (Debian) against its native twin ``native-ahead``.

Goals: R^-1 within 1e-9 (relative) of native-ahead's and the top bead's z(t) within 1e-6 A0,
on a Hertz column (the paper's law, 10 beads, viscoelastic clipped, bead drive), an undamped
Hertz column, Hertz with restitution and Tsuji damping (HertzMindlinVisco, unclipped), and
undamped Hooke columns (a wall drive by moveWallBy; a bead drive; a ramp).
A 1 % larger k, or c, in the written input.json fails both goals by orders of magnitude. A Python
error in the script is a failed row within seconds (``guard.py``; ESyS alone hangs), a time
limit ends every MPI rank, and what ESyS cannot express is a failed row before any run.
Each launch costs about 0.6 s, each step about 90 us (10 beads). ``pytest -rP`` prints the
measured figures.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np
import pytest

from beadcol.harness.engines import load_scene, run_engine, scene_from_dict
from beadcol.harness.engines.esys import engine as esys
from beadcol.harness.engines.schemes import AHEAD
from beadcol.harness.shipped import shipped_path

pytestmark = pytest.mark.code("esys")

RTOL_R, ATOL_Z = 1e-9, 1e-6  # goals: R^-1 relative, the top bead's z(t) in units of A0
SHORT = ["run.transient_periods=4", "run.periods=4", "run.steady=false", "measure.trajectory=true"]


def paper(*sets):
    """The paper's law (viscoelastic Hertz, b = 0.03) on 10 beads, clipped, bead drive."""
    sets = ["column.n_beads=10", "column.clip_attractive=true", *SHORT, *sets]
    return load_scene(shipped_path("scene", "paper"), sets, "paper")


def hooke(kind="wall", **drive):
    """10 undamped Hooke beads (k = 1000 N/m; a wall of 1500 N/m), Omega = 1.3, phase 0.7."""
    contact = {"law": "hooke", "k_n": 1000.0} | ({"wall_k_n": 1500.0} if kind == "wall" else {})
    return scene_from_dict({
        "column": {"n_beads": 10, "radius": 1e-3, "density": 2500.0},
        "contact": contact,
        "drive": {"kind": kind, "amplitude": 2e-7, "Omega": 1.3, "phase": 0.7} | drive,
        "run": {"transient_periods": 3, "periods": 3, "steady": False},
        "measure": {"trajectory": True},
    })  # fmt: skip


def glass(damping="restitution", **contact):
    """10 soft glass beads (E = 10 MPa), Hertz with q = 1/4 damping, unclipped, bead drive."""
    given = [f"contact.{k}={v}" for k, v in contact.items()]
    sets = ["column.n_beads=10", "column.clip_attractive=false", "contact.young=1e7",
            f"contact.damping='{damping}'", "drive.ramp_periods=0", "drive.Omega=1.5",
            "drive.Gamma=0.1", *SHORT, *given]  # fmt: skip
    return load_scene(shipped_path("scene", "glass_restitution"), sets, "glass_restitution")


SCENES = {
    "paper": paper,
    "hertz_elastic": lambda: paper("column.b=0", "drive.phase=0.4"),
    "restitution": glass,
    "tsuji": lambda: glass("tsuji", restitution=0.7),
    "hooke_wall": hooke,
    "hooke_bead": lambda: hooke("bead"),
    "hooke_ramp": lambda: hooke("bead", ramp_periods=2),
}


def gaps(row, z, twin, z_twin, scene):
    """Return (R^-1 relative to the twin's, max |z - z_twin| / A0)."""
    rel = abs(row["reciprocal_response"] / twin["reciprocal_response"] - 1.0)
    return rel, float(np.max(np.abs(z - z_twin))) / scene.drive.amplitude


@pytest.mark.parametrize("which", list(SCENES))
def test_esys_matches_native_ahead(tmp_path, which):
    """Measured (ESyS 2.3.5, 1 worker): R^-1 within 3.1e-11 of native-ahead's, z(t) within
    2e-9 A0 (absolute heights against displacements, ESyS' own order of the forces)."""
    sc = SCENES[which]()
    row, z = run_engine("esys", sc, tmp_path)
    twin, z_twin = run_engine("native-ahead", sc, tmp_path)
    assert row["status"] == "ok", row["message"]
    assert (row["scheme"], row["twin_engine"]) == (AHEAD, "native-ahead")
    assert row["esys_version"]
    assert row["esys_run_s"] > 0
    rel, dz = gaps(row, z, twin, z_twin, sc)
    print(f"{which}: R^-1 {rel:.2g} relative, z {dz:.2g} A0 from native-ahead")
    assert rel <= RTOL_R, rel
    assert dz <= ATOL_Z, dz


class Scaled(esys.EsysEngine):
    """ESyS on an input.json whose every ``coefficient`` (k or c) is 1 % larger, at its rest.

    A planted error: a larger k moves the rest state too, which is recomputed for it.
    """

    name = "esys-scaled"
    coefficient = "k"

    def write(self, scene, folder):
        inputs = super().write(scene, folder)
        data = json.loads(inputs.path.read_text())
        con, n = data["contact"], data["beads"]["n"]
        for contact in ("pair", "driver"):
            con[contact][self.coefficient] *= 1.01
        if self.coefficient == "k":  # the rest state of the scaled law: k xi_k^p = (N - k) m g
            weight, heights, overlaps = data["beads"]["mass"] * data["gravity"], [0.0], []
            for k in range(n):
                law = con["driver" if k == 0 else "pair"]
                overlaps.append(((n - k) * weight / law["k"]) ** (1.0 / law["p"]))
                wall = k == 0 and data["drive"]["kind"] == "wall"
                heights.append(heights[-1] + data["beads"]["radius"] * (1 if wall else 2)
                               - overlaps[-1])  # fmt: skip
            data["rest"] = {"heights": heights, "overlaps": overlaps}
        inputs.path.write_text(json.dumps(data))
        return inputs


@pytest.mark.parametrize(("coefficient", "which"), [
    ("k", "paper"), ("k", "hooke_wall"), ("c", "paper"), ("c", "restitution"),
])  # fmt: skip
def test_one_percent_in_a_coefficient_fails_the_goals(tmp_path, coefficient, which):
    """k x 1.01 (at the scaled law's rest): measured R^-1 4e-3 (paper), 0.2 (hooke_wall)
    off, z(t) 840 A0 (the top's rest height moves too) and 0.9 A0; c x 1.01
    (HertzianViscoElastic's A, HertzMindlinVisco's e): R^-1 5.3e-6 (paper), 5.8e-4
    (restitution) off. ``-rP`` prints the measured figures."""
    sc = SCENES[which]()
    planted = Scaled()
    planted.coefficient = coefficient
    row, z = planted.run(sc, tmp_path)
    twin, z_twin = run_engine("native-ahead", sc, tmp_path)
    assert row["status"] == "ok", row["message"]
    rel, dz = gaps(row, z, twin, z_twin, sc)
    print(f"{coefficient} x 1.01 on {which}: R^-1 {rel:.2g} relative, z {dz:.2g} A0")
    assert rel > 1e3 * RTOL_R, rel
    assert dz > 10 * ATOL_Z, dz


def broken_script(folder: Path, line: str) -> Path:
    """Return a copy of column.py with a line planted after the simulation's step is set."""
    text = Path(esys.script("column.py")).read_text()
    anchor = "    sim.setTimeStepSize(dt)\n"
    assert anchor in text
    path = folder / "broken_column.py"
    path.write_text(text.replace(anchor, anchor + f"    {line}\n"))
    return path


def engine_with(script: Path, timeout_s: float = 3600.0) -> type[esys.EsysEngine]:
    """Return ESyS running another script (under the same guard) within timeout_s (s)."""
    base = esys.EsysEngine.commands()

    class Other(esys.EsysEngine):
        name = "esys-other"

        @classmethod
        def commands(cls):
            return [*base[:-1], str(script)]

    Other.timeout_s = timeout_s
    return Other


def test_python_error_in_the_script_is_a_failed_row_quickly(tmp_path):
    """An error after LsmMpi started (which alone hangs ESyS): failed in under 20 s (~2 s)."""
    engine = engine_with(broken_script(tmp_path, 'raise RuntimeError("planted error")'))
    start = time.perf_counter()
    row, _ = engine().run(paper(), tmp_path)
    assert time.perf_counter() - start < 20.0
    assert row["status"] == "failed"
    assert "RuntimeError: planted error" in row["message"], row["message"]


def processes_in(folder: Path) -> list[int]:
    """Return the ids of processes whose working directory is folder."""
    found = []
    for proc in Path("/proc").iterdir():
        try:
            if proc.name.isdigit() and Path(os.readlink(proc / "cwd")) == folder:
                found.append(int(proc.name))
        except OSError:
            continue
    return found


def test_time_limit_ends_every_rank(tmp_path):
    """A 2 s limit on a run of ~20 s: a failed row saying so, no process left in its folder."""
    engine = engine_with(Path(esys.script("column.py")), timeout_s=2.0)
    start = time.perf_counter()
    row, _ = engine().run(paper("run.transient_periods=100"), tmp_path)
    assert time.perf_counter() - start < 15.0
    assert row["status"] == "failed"
    assert "timed out after 2 s" in row["message"], row["message"]
    (written,) = tmp_path.rglob("input.json")
    assert processes_in(written.parent.resolve()) == []


def test_script_refuses_what_esys_lacks(tmp_path):
    """column.py itself refuses a Hertz wall (exit status 2) with the reason, in a failed row."""

    class Wall(esys.EsysEngine):
        def write(self, scene, folder):
            inputs = super().write(scene, folder)
            data = json.loads(inputs.path.read_text())
            data["drive"]["kind"] = "wall"
            inputs.path.write_text(json.dumps(data))
            return inputs

    row, _ = Wall().run(paper(), tmp_path)
    assert row["status"] == "failed"
    assert "no Hertzian wall" in row["message"], row["message"]


def hooke_damped():
    """3 Hooke beads with a mass-velocity dashpot on a driven bead."""
    return scene_from_dict({
        "column": {"n_beads": 3, "radius": 1e-3, "density": 2500.0},
        "contact": {"law": "hooke", "k_n": 1000.0, "damping": "mass_velocity", "gamma_n": 300.0},
        "drive": {"kind": "bead", "amplitude": 2e-7, "Omega": 1.3},
    })  # fmt: skip


LACKS = {  # scene -> a phrase of the reason
    "hertz_wall": (lambda: paper("drive.kind=wall"), "no Hertzian wall"),
    "unclipped": (lambda: paper("column.clip_attractive=false"), "clips attractive forces"),
    "restitution_clipped": (
        lambda: load_scene(shipped_path("scene", "glass_restitution"), [], "glass_restitution"),
        "HertzMindlinVisco (q = 1/4) does not clip attractive forces",
    ),
    "hooke_damped": (hooke_damped, "no Hooke damping"),
}


@pytest.mark.parametrize("which", list(LACKS))
def test_what_esys_lacks_is_a_failed_row_before_any_run(tmp_path, which):
    scene, phrase = LACKS[which]
    row, _ = run_engine("esys", scene(), tmp_path)
    assert row["status"] == "failed"
    assert phrase in row["message"], row["message"]
    assert not list(tmp_path.rglob("input.json"))

"""LAMMPS (from PyPI) against the native solver: single contacts, trajectories, response."""

import math
import shutil

import numpy as np
import pytest

import beadcol.engines.lammps as lammps_engine
from beadcol.engines import run_engine, scene_from_dict
from beadcol.engines.lammps import deck as decks
from beadcol.model import kernels


def scene(kind="bead", pair_style="granular", n_beads=10, b=0.0, clip=False, periods=(2, 10),
          **drive):  # fmt: skip
    """Paper-like continuum scene (L = N/2 m), short run."""
    column = {"n_beads": n_beads, "length": 50.0 * n_beads / 100, "kappa": 2000.0, "b": b,
              "density": 2500.0, "clip_attractive": clip}  # fmt: skip
    drive = {"kind": kind, "Omega": 1.0} | drive
    if "Gamma" not in drive:
        drive["amplitude"] = 1e-4
    return scene_from_dict({
        "column": column, "drive": drive,
        "run": {"transient_periods": periods[0], "periods": periods[1]},
        "measure": {"trajectory": True}, "lammps": {"pair_style": pair_style},
    })  # fmt: skip


def lammps_contact_force(sc, workdir, overlap, approach_speed):
    """LAMMPS' normal force (N) on the top bead of a one-bead deck at overlap and speed."""
    deck = lammps_engine.render(sc, workdir)
    lmp = lammps_engine.open_deck(deck, workdir / "log.lammps")
    try:
        r = sc.column.radius
        wall = sc.drive.kind == "wall"
        z_below = sc.drive.amplitude  # driver (bead or wall plane) at t = 0
        top = 1 if wall else 2
        z_top = z_below + (r if wall else 2 * r) - overlap
        lmp.command(f"set atom {top} z {z_top!r}")
        lmp.command("velocity all set 0.0 0.0 0.0 units box")
        lmp.command(f"set atom {top} vz {-approach_speed!r}")
        lmp.command("run 0")
        ids = lmp.numpy.extract_atom("id")
        f = lmp.numpy.extract_atom("f")
        fz = {int(i): float(f[k, 2]) for k, i in enumerate(ids[: lmp.get_natoms()])}
        return fz[top] + sc.column.mass * sc.column.gravity  # remove gravity
    finally:
        lmp.close()


@pytest.mark.parametrize("kind", ["bead", "wall"])
@pytest.mark.parametrize("pair_style", ["granular", "gran/hertz/history"])
@pytest.mark.parametrize("clip", [False, True])
@pytest.mark.parametrize("approach_speed", [0.3, -2.0])
def test_single_contact_force_equals_native_law(tmp_path, kind, pair_style, clip, approach_speed):
    sc = scene(kind, pair_style, n_beads=1, b=0.3, clip=clip)
    col = sc.column
    overlap = 0.01 * col.radius
    c = col.contact_prefactors(kind)[0]
    m = col.mass
    native = m * kernels.viscoelastic_force(
        overlap, approach_speed, c * col.mu / m, c * col.alpha / m, 0.0 if clip else -math.inf
    )
    force = lammps_contact_force(sc, tmp_path, overlap, approach_speed)
    elastic = c * col.mu * overlap**1.5
    if native == 0.0:  # clipped: LAMMPS must give exactly no force
        assert clip
        assert abs(force) <= 1e-12 * elastic
    else:
        assert force == pytest.approx(native, rel=1e-12)
    if approach_speed < 0 and not clip:
        assert native < 0  # the case is attractive, so clipping is exercised


CASES = [(k, p, b, c) for k in ("bead", "wall") for p in ("granular", "gran/hertz/history")
         for b, c in ((0.0, False), (0.03, False), (0.03, True))]  # fmt: skip


@pytest.mark.parametrize("b", [0.0, 0.03])
def test_ramped_bead_drive_trajectories_agree(tmp_path, b):
    """The smooth amplitude ramp of the driven bead, written as LAMMPS variables."""
    sc = scene("bead", n_beads=10, b=b, periods=(4, 4), ramp_periods=3)
    native, z_native = run_engine("native", sc, tmp_path)
    lmp, z_lammps = run_engine("lammps", sc, tmp_path)
    assert lmp["status"] == "ok", lmp["message"]
    assert np.max(np.abs(z_native - z_lammps)) < 1e-6 * sc.drive.amplitude


@pytest.mark.parametrize(("kind", "pair_style", "b", "clip"), CASES)
def test_trajectories_agree_to_round_off(tmp_path, kind, pair_style, b, clip):
    """Same scene and dt: native and LAMMPS top bead z(t) within 1e-6 A0 over 12 periods."""
    sc = scene(kind, pair_style, n_beads=10, b=b, clip=clip)
    native, z_native = run_engine("native", sc, tmp_path)
    lmp, z_lammps = run_engine("lammps", sc, tmp_path)
    assert lmp["status"] == "ok", lmp["message"]
    assert native["dt"] == lmp["dt"]
    assert native["steps"] == lmp["steps"]
    assert np.max(np.abs(z_native - z_lammps)) < 1e-6 * sc.drive.amplitude
    assert lmp["reciprocal_response"] == pytest.approx(native["reciprocal_response"], rel=1e-8)
    assert (tmp_path / f"lammps_{sc.scene_id}" / "in.lmp").exists()
    assert (tmp_path / f"lammps_{sc.scene_id}" / "log.lammps").exists()


@pytest.mark.parametrize("kind", ["bead", "wall"])
@pytest.mark.parametrize("clip", [False, True])
def test_bouncing_column_trajectories_agree(tmp_path, kind, clip):
    """Gamma = 2: the top contacts open and close, damping is clipped or not."""
    sc = scene(kind, n_beads=3, b=0.3, clip=clip, periods=(1, 4), Gamma=2.0, Omega=3.0)
    native, z_native = run_engine("native", sc, tmp_path)
    lmp, z_lammps = run_engine("lammps", sc, tmp_path)
    assert native["separated"]
    assert lmp["separated"]
    assert lmp["separation_time"] == native["separation_time"]
    assert np.max(np.abs(z_native - z_lammps)) < 1e-6 * sc.drive.amplitude


def test_paper_scene_response_agrees_to_1e_6(tmp_path):
    """N = 100, A0 = 0.1 mm, b = 0.03, Omega = 1 (a short window: same samples on both)."""
    sc = scene_from_dict({
        "column": {"n_beads": 100, "length": 50.0, "kappa": 2000.0, "b": 0.03, "density": 2500.0},
        "drive": {"kind": "bead", "amplitude": 1e-4, "Omega": 1.0},
        "run": {"transient_periods": 1, "periods": 2},
    })  # fmt: skip
    native, _ = run_engine("native", sc, tmp_path)
    lmp, _ = run_engine("lammps", sc, tmp_path)
    assert lmp["status"] == "ok", lmp["message"]
    assert lmp["lammps_version"] == lmp["engine_version"] == lammps_engine.check_lammps()
    assert abs(lmp["reciprocal_response"] / native["reciprocal_response"] - 1) < 1e-6
    assert abs(lmp["response_phase"] - native["response_phase"]) < 1e-6


def test_lammps_error_is_a_failed_row_and_the_next_case_runs(tmp_path, monkeypatch):
    broken = tmp_path / "templates"
    shutil.copytree(decks.TEMPLATES, broken)
    deck = broken / "bead_column.lmp"
    deck.write_text(deck.read_text().replace("pair_style      granular", "pair_style      nosuch"))
    monkeypatch.setattr(decks, "TEMPLATES", broken)
    bad, _ = run_engine("lammps", scene(n_beads=2), tmp_path / "bad")
    assert bad["status"] == "failed"
    assert "ERROR" in bad["message"]
    assert "nosuch" in bad["message"]
    assert "in.lmp" in bad["message"]
    monkeypatch.undo()
    good, _ = run_engine("lammps", scene(n_beads=2), tmp_path / "good")
    assert good["status"] == "ok", good["message"]


def test_unsafe_work_folder_and_wall_ramp_are_failed_rows(tmp_path):
    row, _ = run_engine("lammps", scene(n_beads=2), tmp_path / "a folder; shell rm")
    assert row["status"] == "failed"
    assert "characters" in row["message"]
    sc = scene("wall", n_beads=2, periods=(2, 2), ramp_periods=1)
    row, _ = run_engine("lammps", sc, tmp_path)
    assert row["status"] == "failed"
    assert "ramp" in row["message"]

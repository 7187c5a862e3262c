"""Yade (the executable ``yade``) as an engine, against its native twin and the linear response.

Yade's scheme is velocity Verlet in LAMMPS' order with the driver's velocity exact at t_n
and its position advanced by forward Euler (``HarmonicMotionEngine``): the twin
``native-euler``.
Goal: 1e-9 relative in R^-1 and 1e-6 A0 in the top bead's z(t), per law (undamped Hertz,
restitution Hertz and mass_velocity Hooke, clipped), both drives; a 1 % change of the damping
(or, undamped, of the stiffness) coefficient must fail it. On a machine without ``yade``
these tests are skipped; in CI (CI set) ``yade`` is required.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from beadcol.harness.engines import run_engine, scene_from_dict
from beadcol.harness.engines.schemes import EULER as SCHEME
from beadcol.harness.engines.yade.engine import YadeEngine, _probe
from beadcol.harness.engines.yade.inputs import Script
from beadcol.reference_solver.response import response_from_samples
from beadcol.reference_solver.solver import schedule

pytestmark = pytest.mark.code("yade")

RTOL_R, ATOL_Z = 1e-9, 1e-6  # twin goals: R^-1 relative, trajectory in units of A0
HERTZ = {"law": "hertz", "young": 1e7, "poisson": 0.3}
HOOKE = {"law": "hooke", "k_n": 1000.0, "wall_k_n": 1500.0}
LAWS = {  # soft beads (R = 1 mm): rest overlaps of about 1e-6 m, A0 = 0.1 to 0.2 of them
    "hertz/none": HERTZ | {"damping": "none"},
    "hertz/restitution": HERTZ | {"damping": "restitution", "restitution": 0.5},
    "hertz/tsuji": HERTZ | {"damping": "tsuji", "restitution": 0.5},
    "hooke/mass_velocity": HOOKE | {"damping": "mass_velocity", "gamma_n": 300.0},
    # a wall contact stiffer than two beads' materials: Yade's wall material has kn < 0
    "hooke/velocity": HOOKE | {"damping": "velocity", "eta_n": 2e-3, "wall_k_n": 3500.0},
}


def scene(contact, kind="wall", n_beads=6, clip=True, amplitude=2e-7, drive=(), measure=(),
          sections=(), **run):  # fmt: skip
    """A short column at 100 Hz, dt = 2e-6 s (5000 steps a period), z(t) recorded."""
    data = {
        "column": {"n_beads": n_beads, "radius": 1e-3, "density": 2500.0,
                   "clip_attractive": clip},
        "contact": contact,
        "drive": {"kind": kind, "amplitude": amplitude, "frequency": 100.0} | dict(drive),
        "run": {"transient_periods": 2, "periods": 2, "dt": 2e-6, "steady": False} | run,
        "measure": {"trajectory": True} | dict(measure),
    } | dict(sections)  # fmt: skip
    return scene_from_dict(data)


def twin(sc):
    """The twin's z(t): the engine native-euler."""
    row, z = run_engine("native-euler", sc)
    assert row["status"] == "ok", row["message"]
    assert row["scheme"] == SCHEME
    return z


def response(sc, z):
    """R^-1 of a recorded z(t), measured as the engines measure it."""
    dt, _, _, n0, _ = schedule(sc.column, sc.drive, sc.run)
    drv = sc.drive
    u = z[n0:] - sc.column.rest_heights(drv.kind)[-1]
    return response_from_samples(u, n0, dt, drv.omega, drv.phase, drv.amplitude, "hann")[0]


def run_yade(sc, tmp_path):
    """Yade's row, z(t) and its folder."""
    row, z = run_engine("yade", sc, tmp_path)
    return row, z, tmp_path / f"yade_{sc.scene_id}"


CASES = [  # law, drive kind, [drive] keys
    ("hertz/none", "wall", {}), ("hertz/restitution", "wall", {}),
    ("hertz/restitution", "bead", {"phase": 0.7}), ("hertz/tsuji", "bead", {}),
    ("hertz/tsuji", "wall", {"ramp_periods": 1.0}),
    ("hooke/mass_velocity", "wall", {}), ("hooke/velocity", "wall", {}),
]  # fmt: skip


@pytest.mark.parametrize(("law", "kind", "drive"), CASES)
def test_yade_matches_its_native_twin(tmp_path, law, kind, drive):
    """phase 0.7 rad: the driver moves at t = 0, so the first (halved) kick matters; a ramp
    moves the driver by a PyRunner instead of HarmonicMotionEngine."""
    amplitude = 1e-7 if law.startswith("hooke") else 2e-7
    sc = scene(LAWS[law], kind, amplitude=amplitude, drive=drive)
    row, z, folder = run_yade(sc, tmp_path)
    assert row["status"] == "ok", row["message"]
    assert row["scheme"] == SCHEME
    assert row["yade_version"] == row["engine_version"] == "2023.02a"
    z_twin = twin(sc)
    a0 = sc.drive.amplitude
    assert np.max(np.abs(z - z_twin)) < ATOL_Z * a0
    r_twin = response(sc, z_twin)
    print(
        f"{law} {kind} {drive}: z {np.max(np.abs(z - z_twin)) / a0:.2g} A0, "
        f"R^-1 {abs(row['reciprocal_response'] / r_twin - 1):.2g}"
    )
    assert abs(row["reciprocal_response"] - r_twin) < RTOL_R * r_twin
    # Yade's own coefficients are the law's: kno (kn) and the damping of each contact type
    col = sc.column
    k, c = col.contact_coefficients(kind)
    found = np.loadtxt(folder / "contacts.txt", ndmin=2)  # id1 id2 kno|kn betan|cn
    driver = found[:, 0] == 0
    assert np.allclose(found[driver, 2], k[0], rtol=1e-14, atol=0)
    assert np.allclose(found[~driver, 2], k[-1], rtol=1e-14, atol=0)
    m = col.mass
    if law in ("hertz/restitution", "hertz/tsuji"):  # c = 2 betan sqrt(3/2 m* k)
        assert np.allclose(2 * found[driver, 3] * np.sqrt(1.5 * m * k[0]), c[0], rtol=1e-14)
        assert np.allclose(2 * found[~driver, 3] * np.sqrt(0.75 * m * k[-1]), c[-1], rtol=1e-14)
    if law.startswith("hooke"):  # ViscElPhys cn: the dashpot itself
        assert np.allclose(found[driver, 3], c[0], rtol=1e-14, atol=0)
        assert np.allclose(found[~driver, 3], c[-1], rtol=1e-14, atol=0)
    # a 1 % change of the damping (undamped: the stiffness) fails the comparison
    changed = sc.column.contact_law
    changed = (replace(changed, c_pair=1.01 * changed.c_pair, c_wall=1.01 * changed.c_wall)
               if changed.damped else replace(changed, k_pair=1.01 * changed.k_pair))  # fmt: skip
    z_changed = twin(replace(sc, column=replace(sc.column, law=changed)))
    assert np.max(np.abs(z - z_changed)) > 100 * ATOL_Z * a0
    assert abs(response(sc, z_changed) / row["reciprocal_response"] - 1) > 10 * RTOL_R


def test_yade_meets_the_linear_response(tmp_path):
    """At A0 = 1e-3 of the rest overlaps and 20 transient periods: within 5e-4."""
    sc = scene(LAWS["hertz/restitution"], amplitude=2e-9, dt=1e-5, transient_periods=20)
    row, _, _ = run_yade(sc, tmp_path)
    lin, _ = run_engine("linear", sc)
    assert row["status"] == lin["status"] == "ok", row["message"]
    assert abs(row["reciprocal_response"] / lin["reciprocal_response"] - 1) < 5e-4
    assert row["response_spread"] < 1e-4


def test_yade_cost_per_bead_step(tmp_path):
    """N = 100: the cost of a bead-step (Yade's O.run) and the fixed cost around it."""
    off = {"response": False, "separation": False, "trajectory": False}
    sc = scene(HERTZ, n_beads=100, transient_periods=0, periods=1.0, measure=off)
    row, _, _ = run_yade(sc, tmp_path)
    assert row["status"] == "ok", row["message"]
    per_bead_step = row["yade_run_s"] / (row["steps"] * 100)
    fixed = row["wall_time_s"] - row["yade_run_s"]
    print(f"yade: {per_bead_step * 1e9:.0f} ns per bead-step at N = 100, fixed {fixed:.2f} s")
    assert 0 < per_bead_step < 1e-5
    assert 0 < fixed < 30


@pytest.mark.parametrize(("contact", "clip", "reason"), [
    (LAWS["hertz/restitution"], False, "Yade always clips attractive normal forces"),
    (HERTZ | {"damping": "viscoelastic", "gamma_n": 1e5}, True, "Yade expresses Hertz with none"),
    (HERTZ | {"damping": "velocity", "eta_n": 5e-5}, True, "not hertz/velocity"),
    (HOOKE | {"damping": "viscoelastic", "gamma_n": 1e5}, True, "not hooke/viscoelastic"),
])  # fmt: skip
def test_laws_yade_lacks_are_failed_rows(tmp_path, contact, clip, reason):
    row, z = run_engine("yade", scene(contact, clip=clip), tmp_path)
    assert row["status"] == "failed"
    assert z is None
    assert reason in row["message"]


def test_timeout_is_a_failed_row(tmp_path):
    class Impatient(YadeEngine):
        name = "yade-impatient"
        timeout_s = 1.0

    row, _ = run_engine(Impatient, scene(HERTZ, periods=200), tmp_path)
    assert row["status"] == "failed"
    assert "timed out after 1" in row["message"]
    assert row["wall_time_s"] < 10


def test_a_yade_error_is_its_last_line(tmp_path):
    path = tmp_path / "column.py"
    path.write_text("O.bodies[12345]\n")
    with pytest.raises(RuntimeError, match=r"IndexError: Body id out of range\."):
        YadeEngine().simulate(Script(path, 10, 0, 1e-6, False, "hertz"))


def test_no_yade_is_unavailable(tmp_path, monkeypatch):
    monkeypatch.setenv("PATH", str(tmp_path))
    _probe.cache_clear()
    try:
        assert YadeEngine.unavailable().startswith("yade: command not found")
        row, _ = run_engine("yade", scene(HERTZ), tmp_path)
    finally:
        _probe.cache_clear()
    assert row["status"] == "failed"
    assert row["message"].startswith("yade unavailable: yade: command not found")

"""KRATOS' DEM application as an engine: its twin, its contact-law mapping, its failed rows.

The twin is the native engine ``native-ahead`` (KRATOS' own scheme): symplectic Euler from
rest (``v += dt a``, then ``x += dt v``), the contact forces on the state at t_n computed
with the wall already at t_{n+1}, position and velocity, the damping clipped so that a
contact never pulls. KRATOS and the twin agree to round-off of the absolute heights;
a 1 % change of the damping or of the stiffness moves the twin by far more. On a machine
without KRATOS these tests are skipped with the reason; in CI (CI set) KRATOS is required.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from conftest import to_toml
from support import beadcol

from beadcol.harness import engines
from beadcol.harness.engines.external import measure_heights
from beadcol.harness.engines.kratos import inputs
from beadcol.harness.engines.kratos.engine import KratosEngine
from beadcol.reference_solver.solver import schedule

pytestmark = pytest.mark.code("kratos")

TWIN_A0 = 1e-9  # trajectory, units of A0 (measured: 2e-12, the round-off of the heights)
TWIN_R = 1e-9  # R^-1, relative (measured: below 1e-12)
LAWS = {"hertz/none": {"damping": "none"},
        "hertz/restitution": {"damping": "restitution", "restitution": 0.9},
        "hertz/tsuji": {"damping": "tsuji", "restitution": 0.8}}  # fmt: skip


def scene_data(law="hertz/restitution", n_beads=6, amplitude=1e-6, periods=3.0, **changes):
    """A soft column of 1 mm beads on a wall at Omega = 1, with a coarse fixed step (a dict).

    changes: ``section__key = value``; None removes the key.
    """
    data = {
        "column": {"n_beads": n_beads, "radius": 1e-3, "density": 2500.0,
                   "clip_attractive": True},
        "contact": {"law": "hertz", "young": 1e7, "poisson": 0.3, **LAWS[law]},
        "drive": {"kind": "wall", "amplitude": amplitude, "Omega": 1.0},
        "run": {"transient_periods": 1.0, "periods": periods, "dt": 2.5e-5, "steady": False},
        "measure": {"trajectory": True},
    }  # fmt: skip
    for key, value in changes.items():
        section, _, name = key.partition("__")
        data.setdefault(section, {})[name] = value
        if value is None:
            del data[section][name]
    return data


def scene(*args, **changes):
    """The scene of ``scene_data``."""
    return engines.scene_from_dict(scene_data(*args, **changes), "test_kratos")


def kratos_twin(sc, damping_factor=1.0, stiffness_factor=1.0, twin="native-ahead"):
    """The top bead's z(t_n) (m), n = 0..steps, of KRATOS' native twin (a coefficient changed)."""
    law = sc.column.contact_law
    law = replace(
        law,
        c_pair=law.c_pair * damping_factor,
        c_wall=law.c_wall * damping_factor,
        k_pair=law.k_pair * stiffness_factor,
        k_wall=law.k_wall * stiffness_factor,
    )
    row, z = engines.run_engine(twin, replace(sc, column=replace(sc.column, law=law)))
    assert row["status"] == "ok", row["message"]
    return z


@pytest.fixture(scope="module")
def kratos_runs(tmp_path_factory):
    """KRATOS' outcome per law, run once for the module."""
    folder = tmp_path_factory.mktemp("kratos")
    return {law: (scene(law), engines.run_engine("kratos", scene(law), folder)) for law in LAWS}


@pytest.mark.parametrize("law", LAWS)
def test_kratos_matches_its_twin(kratos_runs, law):
    sc, (row, z) = kratos_runs[law]
    assert row["status"] == "ok", row["message"]
    assert KratosEngine.lacks(sc) == ""
    assert row["scheme"] == "symplectic-euler+wall-ahead"
    assert row["kratos_version"] == row["engine_version"] == KratosEngine.version() != ""
    twin = kratos_twin(sc)
    assert z.shape == twin.shape
    assert np.max(np.abs(z - twin)) < TWIN_A0 * sc.drive.amplitude
    first = schedule(sc.column, sc.drive, sc.run)[3]
    twin_row = measure_heights(dict(row), sc, row["dt"], first, twin, None).row
    assert abs(row["reciprocal_response"] / twin_row["reciprocal_response"] - 1) < TWIN_R


ONE_PERCENT = [("hertz/restitution", {"damping_factor": 1.01}),
               ("hertz/tsuji", {"damping_factor": 1.01}),
               ("hertz/none", {"stiffness_factor": 1.01})]  # fmt: skip


@pytest.mark.parametrize(("law", "change"), ONE_PERCENT)
def test_a_one_percent_change_fails_the_twin(kratos_runs, law, change):
    sc, (_, z) = kratos_runs[law]
    assert np.max(np.abs(z - kratos_twin(sc, **change))) > 1e3 * TWIN_A0 * sc.drive.amplitude


def test_a_phase_before_minus_pi_over_2_moves_the_wall_from_the_start(tmp_path):
    sc = scene("hertz/restitution", periods=1.0, **{"drive__phase": -2.0})
    row, z = engines.run_engine("kratos", sc, tmp_path)
    assert row["status"] == "ok", row["message"]
    assert np.max(np.abs(z - kratos_twin(sc))) < TWIN_A0 * sc.drive.amplitude


def test_the_wall_ahead_and_the_full_first_kick_are_kratos_own(kratos_runs):
    """The wall at t_n (not t_{n+1}) in the force at t_n, or a first half kick, miss KRATOS."""
    sc, (_, z) = kratos_runs["hertz/restitution"]
    behind = scene("hertz/restitution", **{"drive__phase": -sc.drive.omega * 2.5e-5})
    # the twin of a wall one step behind: the same column, the drive's phase shifted by -omega dt
    assert np.max(np.abs(z - kratos_twin(behind))) > 1e3 * TWIN_A0 * sc.drive.amplitude
    # native: the wall at t_n and a first half kick (velocity Verlet from rest)
    assert np.max(np.abs(z - kratos_twin(sc, twin="native"))) > 1e3 * TWIN_A0 * sc.drive.amplitude


def test_the_restitution_fit_is_inverted_to_round_off():
    for gamma in (4.7e-3, 0.0306, 0.1, 0.5, 1.5, 14.0):
        e = inputs.restitution_for_gamma(gamma)
        assert abs(inputs.thornton_gamma(e) / gamma - 1) < 1e-11
    assert inputs.restitution_for_gamma(0.0) == 1.0
    for out_of_reach in (1e-3, 20.0):  # below gamma(0.999) = 0.00468, above gamma(0.001)
        with pytest.raises(ValueError, match="restitution fit"):
            inputs.restitution_for_gamma(out_of_reach)


def test_kratos_gamma_and_moduli_give_the_scene_law():
    """k = 4/3 E* sqrt(R*) and c = 2 gamma sqrt(1.5 m* k), pairs and wall, from KRATOS' inputs."""
    sc = scene("hertz/restitution", **{"contact__wall_young": 3e7})
    law, col = sc.column.contact_law, sc.column
    mat = inputs.kratos_material(sc)
    pair, wall = mat.young / 2, 1 / (1 / mat.young + 1 / mat.wall_young)
    assert abs(4 / 3 * pair * math.sqrt(col.radius / 2) / law.k_pair - 1) < 1e-14
    assert abs(4 / 3 * wall * math.sqrt(col.radius) / law.k_wall - 1) < 1e-14
    for gamma_e, m_eff, k, c in ((mat.e_pair, col.mass / 2, law.k_pair, law.c_pair),
                                 (mat.e_wall, col.mass, law.k_wall, law.c_wall)):  # fmt: skip
        assert abs(2 * inputs.thornton_gamma(gamma_e) * math.sqrt(1.5 * m_eff * k) / c - 1) < 1e-12


def test_kratos_meets_the_linear_response_at_small_amplitude(tmp_path):
    """Within the truncation of the coarse step (about (omega_max dt)^2) and the window."""
    sc = scene("hertz/restitution", amplitude=1e-9, periods=12.0,
               **{"run__transient_periods": 4.0, "measure__trajectory": False})  # fmt: skip
    kratos, _ = engines.run_engine("kratos", sc, tmp_path)
    linear, _ = engines.run_engine("linear", sc, tmp_path)
    assert kratos["status"] == "ok", kratos["message"]
    relative = abs(kratos["reciprocal_response"] / linear["reciprocal_response"] - 1)
    assert relative < 2e-3, relative


@pytest.mark.parametrize(("changes", "reason"), [
    ({"drive__kind": "bead"}, "cannot prescribe a sphere's motion exactly"),
    ({"column__clip_attractive": False}, "always clips attractive contact forces"),
    ({"contact__damping": "viscoelastic", "contact__restitution": None, "contact__gamma_n": 1e4},
     "expresses only the Hertz law with none or a damping force c xi^(1/4)"),
    ({"contact__law": "hooke", "contact__young": None, "contact__poisson": None,
      "contact__k_n": 1e3}, "expresses only the Hertz law"),
    ({"contact__restitution": 0.995}, "restitution fit gives damping ratios"),
    ({"drive__ramp_periods": 1.0}, "cannot ramp"),
])  # fmt: skip
def test_what_kratos_cannot_run_is_a_failed_row(tmp_path, changes, reason):
    sc = scene("hertz/restitution", **changes)
    assert reason in KratosEngine.lacks(sc)
    row, z = engines.run_engine("kratos", sc, tmp_path)
    assert row["status"] == "failed"
    assert reason in row["message"], row["message"]
    assert z is None


def test_a_kratos_error_is_a_failed_row_with_its_last_line(tmp_path):
    sc = scene("hertz/restitution")
    engine = KratosEngine()
    written = inputs.write_inputs(sc, tmp_path / "broken")
    (written.path.parent / "MaterialsDEM.json").write_text("{ not json")
    with pytest.raises(RuntimeError, match=r"Error|error|Exception|exit status 1: \S"):
        engine.simulate(written)


def test_a_time_out_is_a_failed_row(tmp_path):
    class Impatient(KratosEngine):
        name = "kratos-impatient"
        timeout_s = 0.01

    row, _ = engines.run_engine(Impatient, scene("hertz/restitution"), tmp_path)
    assert row["status"] == "failed"
    assert "timed out after" in row["message"], row["message"]


def test_kratos_absent_is_unavailable_and_a_failed_row(tmp_path, monkeypatch):
    import beadcol.harness.engines.kratos.engine as kratos

    monkeypatch.setattr(kratos, "DISTRIBUTIONS", ("KratosMultiphysics", "NoSuchKratosApp"))
    kratos._probe.cache_clear()
    try:
        assert "NoSuchKratosApp is not installed" in KratosEngine.unavailable()
        row, _ = engines.run_engine("kratos", scene(), tmp_path)
        assert row["status"] == "failed"
        assert row["message"].startswith("kratos unavailable: NoSuchKratosApp is not installed")
    finally:
        kratos._probe.cache_clear()


def test_the_command_line_runs_kratos(tmp_path):
    import csv

    path = tmp_path / "scene.toml"
    path.write_text(to_toml(scene_data("hertz/restitution")))
    done = beadcol("run", path, "--engine", "kratos", "--out", tmp_path / "r.csv")
    assert done.returncode == 0, done.stdout + done.stderr
    with open(tmp_path / "r.csv", newline="") as handle:
        (row,) = list(csv.DictReader(handle))
    assert row["status"] == "ok", row["message"]
    assert row["scheme"] == "symplectic-euler+wall-ahead"
    assert float(row["kratos_e_pair"]) == pytest.approx(0.9021120763163122, rel=1e-15)
    assert list(tmp_path.glob("kratos_*/top.txt"))

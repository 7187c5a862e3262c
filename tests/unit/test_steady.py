"""Steady before measured; the reference's cheapest scheme under a tolerance; twins in rows.

The glass column of the cross-code campaign (15 beads, e = 0.9, no ramp) is not steady
after 60 transient periods near its resonances: its transient is doubled until R^-1 moves
by at most run.steady when it is doubled again, and a row still moving at 8 times the
scene's transient has status "unsteady", which the verdict does not count as agreement or
disagreement with a reference.
"""

from __future__ import annotations

import math

import pytest

from beadcol.harness.engines import run_engine, scene_from_dict
from beadcol.harness.reader import InputError
from beadcol.harness.report.agreement import agreement
from beadcol.reference_solver.accuracy import STEADY

GLASS = {  # crosscode's scene at one frequency
    "column": {"n_beads": 15, "radius": 1e-3, "density": 2500.0, "clip_attractive": True},
    "contact": {"law": "hertz", "damping": "restitution", "young": 1e7, "poisson": 0.24,
                "restitution": 0.9},
    "drive": {"kind": "wall", "Omega": 2.0, "amplitude": 1e-8},
    "run": {"transient_periods": 60, "periods": 10},
}  # fmt: skip
SMALL = {  # the small damped column
    "column": {"n_beads": 8, "length": 0.04, "kappa": 1e7, "b": 0.05, "density": 2500.0},
    "drive": {"kind": "bead", "Omega": 1.0, "Gamma": 0.01},
    "run": {"transient_periods": 40, "periods": 40},
}


def _scene(data, **run):
    return scene_from_dict({**data, "run": {**data["run"], **run}})


def test_an_unsteady_column_gets_a_longer_transient_until_steady():
    """Omega = 2 from 120 periods: steady at 960 (R^-1 within 2e-6 of the linear response,
    at 60 periods it is 12 % off)."""
    row = run_engine("native-richardson", _scene(GLASS, transient_periods=120)).row
    lin = run_engine("linear", _scene(GLASS)).row["reciprocal_response"]
    assert row["status"] == "ok", row["message"]
    assert row["transient_periods"] == 960
    assert row["error_transient"] <= STEADY
    assert "transient: the scene's x 8" in row["error_method"]
    assert abs(row["reciprocal_response"] / lin - 1) < 1e-5


def test_a_column_not_steady_at_the_longest_transient_says_so():
    row = run_engine("native", _scene(GLASS)).row
    assert row["status"] == "unsteady"
    assert row["transient_periods"] == 480
    assert row["error_transient"] > STEADY
    assert "not steady after 480 transient periods" in row["message"]
    assert math.isfinite(row["reciprocal_response"])


def test_steady_false_keeps_the_scenes_transient_and_reports_its_change():
    row = run_engine("native", _scene(GLASS, steady=False)).row
    assert row["status"] == "ok"
    assert row["transient_periods"] == 60
    assert row["error_transient"] > 1e-2  # R^-1 still moves by percents


@pytest.mark.parametrize(("value", "message"), [
    (2.0, "run.steady: must be a relative change below 1"),
    (-1e-3, "run.steady: must be positive"),
    ("yes", "run.steady: must be a number"),
])  # fmt: skip
def test_a_bad_steady_names_the_field(value, message):
    with pytest.raises(InputError, match=message):
        _scene(GLASS, steady=value)


def test_the_scene_id_is_unchanged_without_steady():
    """Scenes that do not state run.steady keep their ids (the shipped baselines')."""
    assert _scene(GLASS).scene_id == _scene(GLASS).scene_id
    assert _scene(GLASS).scene_id != _scene(GLASS, steady=False).scene_id
    assert "run.steady" not in _scene(GLASS).resolved()


def test_unsteady_rows_do_not_gate_against_references_but_twins_do(tmp_path):
    rows = [run_engine(e, _scene(GLASS), tmp_path).row for e in ("native", "lammps", "linear")]
    pytest.importorskip("lammps")
    assert [r["status"] for r in rows] == ["unsteady", "unsteady", "ok"]
    table = agreement(rows).set_index(["engine_a", "engine_b"])
    twin = table.loc[("native", "lammps")]
    assert twin.relation == "round-off"
    assert twin.gates
    assert twin.passed
    for code in ("native", "lammps"):
        ref = table.loc[(code, "linear")]
        assert not ref.gates
        assert ref.gate_reason.startswith(f"not comparable: {code} not steady after 480")


def test_the_reference_meets_1e_6_on_the_small_column_in_under_0_1_s():
    """native under run.tolerance = 1e-6 takes the cheapest native scheme by its probe
    (Richardson's extrapolation of the predictor here): 1.5e-8 from its run's converged
    value, in 0.005 s of run time; native in LAMMPS' order would take 2 s."""
    row = run_engine("native", _scene(SMALL, tolerance=1e-6)).row
    assert row["status"] == "ok", row["message"]
    assert row["scheme"] == "velocity-verlet+predictor+richardson"
    assert row["error_estimate"] <= 1e-6
    assert row["error_transient"] <= 1e-6
    assert row["wall_time_s"] < 0.1
    assert "the cheapest native scheme for run.tolerance" in row["error_method"]


def test_an_external_code_under_a_tolerance_runs_at_its_own_step(tmp_path):
    """LAMMPS at its automatic step, however tight the tolerance; its twin's values at that
    step ride in its row and are compared with it at round-off ("native (twin)")."""
    pytest.importorskip("lammps")
    scene = _scene(SMALL, tolerance=1e-6)
    auto = run_engine("lammps", _scene(SMALL), tmp_path).row
    rows = [run_engine(e, scene, tmp_path).row for e in ("native", "lammps")]
    lammps = rows[1]
    assert lammps["dt"] == auto["dt"]
    assert math.isnan(lammps["tolerance"])
    assert lammps["twin_engine"] == "native"
    table = agreement(rows).set_index(["engine_a", "engine_b"])
    twin = table.loc[("lammps", "native (twin)")]
    assert twin.relation == "round-off"
    assert twin.gates
    assert twin.passed
    reference = table.loc[("native", "lammps")]
    assert reference.relation == "truncation"
    assert reference.passed
    # a planted twin 1 % off fails at round-off
    planted = dict(lammps, twin_reciprocal_response=lammps["twin_reciprocal_response"] * 1.01)
    table = agreement([rows[0], planted]).set_index(["engine_a", "engine_b"])
    assert not table.loc[("lammps", "native (twin)")].passed

"""run.tolerance fails safe: bounded before a run starts, and an unmet one is said."""

import pandas as pd
import pytest

from beadcol.harness.cli import main
from beadcol.harness.engines import load_scene, run_engine
from beadcol.harness.shipped import locate

SMALL = ["column.n_beads=10", "run.transient_periods=3", "run.periods=4"]


def _scene(*settings):
    path, source = locate("scene", "paper")
    return load_scene(path, [*SMALL, *settings], source)


@pytest.mark.parametrize("tolerance", ["1e-12", "1e-300"])
def test_a_tolerance_beyond_reach_is_refused_before_it_runs(tolerance, tmp_path):
    """981d7bc: 1e-12 started an 8e11-step run (19 hours), 1e-300 an OverflowError. Both are
    below the round-off of the heights (eps H / A0 = 1.1e-10 here), which no step meets."""
    row, _ = run_engine("native", _scene(f"run.tolerance={tolerance}"), tmp_path)
    assert row["status"] == "failed"
    assert row["message"].startswith(
        f"run.tolerance = {float(tolerance):g} is below what the "
        "heights carry in doubles, eps H / A0 = 1.1e-10"
    )
    assert row["wall_time_s"] < 5


def test_a_step_beyond_reach_is_refused_before_it_runs(tmp_path):
    """Above round-off but beyond the step bound: LIGGGHTS' scheme (first order with damping,
    no extrapolation) at 1e-9 on a run of 10^4 periods."""
    scene = _scene("run.tolerance=1e-9", "run.transient_periods=1e4", "run.steady=false")
    row, _ = run_engine("native-secant", scene, tmp_path)
    assert row["status"] == "failed"
    assert row["message"].startswith("run.tolerance = 1e-09: a step of")
    assert "above 1e+11" in row["message"]
    assert row["wall_time_s"] < 5


def test_an_unmet_tolerance_is_said_and_counted(tmp_path, capsys, monkeypatch):
    """981d7bc: status ok, error_estimate 5.5e-3 above run.tolerance = 1e-6, no message.

    The step search stops at its first step here (``MAX_STEPS`` = 1), as it stops at its
    last one or where a smaller step no longer helps (round-off)."""
    from beadcol.reference_solver import accuracy

    monkeypatch.setattr(accuracy, "MAX_STEPS", 1)
    out = tmp_path / "r.csv"
    code = main(["run", "paper", "--engine", "native", *sum((["--set", s] for s in SMALL), []),
                 "--set", "run.tolerance=1e-9", "--set", "run.steady=false",
                 "--out", str(out)])  # fmt: skip
    assert code == 0
    row = pd.read_csv(out).iloc[0]
    assert row.status == "ok"
    assert row.error_estimate > 1e-9
    assert row.message.startswith("run.tolerance = 1e-09 not met: error_estimate")
    assert "not met" in capsys.readouterr().out

    from beadcol.harness.report.tables import agreement_table, read_frame
    from beadcol.harness.report.verdict import summary

    frame = read_frame(pd.read_csv(out))
    result = summary(frame, agreement_table(frame))
    assert result["counts"]["rows_tolerance_unmet"] == 1
    assert "1 rows did not meet their run.tolerance" in result["line"]


def test_a_met_tolerance_has_no_message(tmp_path):
    row, _ = run_engine("native", _scene("run.tolerance=1e-2"), tmp_path)
    assert row["status"] == "ok"
    assert row["error_estimate"] <= 1e-2
    assert row["message"] == ""
    assert row["error_transient"] <= 1e-2  # a tolerance run's length is steady to it too

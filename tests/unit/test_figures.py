"""The figures from real runs: colours per engine, response, phase, agreement, matrix,
trajectories, regression, compare's figure and the collisions figure."""

import math

import numpy as np
import pandas as pd
import pytest
from support import assert_image

from beadcol.harness.campaigns.campaign import load_campaign
from beadcol.harness.campaigns.regress import compare, make_baseline
from beadcol.harness.campaigns.sweep import sweep
from beadcol.harness.engines import get, load_scene, run_engine
from beadcol.harness.report.curves import _quantity, discrete_reciprocal_response, onto, unwrap_lag
from beadcol.harness.report.figures import (
    agreement_figure,
    comparisons,
    response_figure,
    scene_response_figure,
    verdict_line,
)
from beadcol.harness.report.styles import (
    ENGINE_STYLE,
    b_styles,
    engine_colours,
    engine_markers,
    engine_order,
)
from beadcol.harness.report.tables import agreement_table, read_results
from beadcol.harness.report.verdict_figures import (
    matrix_figure,
    pair_cells,
    phase_figure,
    regression_figure,
    regression_ratios,
    trajectory_figure,
)
from beadcol.harness.shipped import shipped_path
from beadcol.harness.studies import files, impacts

SCENE = str(shipped_path("scene", "paper"))
SMALL = ["column.n_beads=10", "run.transient_periods=2", "run.periods=4", "run.steady=false"]
CAMPAIGN = f"""
[campaign]
name = "figures-test"
scene = "{SCENE}"
engines = ["native", "native-secant", "linear", "bessel"]

[set]
"column.n_beads" = 10
"run.transient_periods" = 2
"run.periods" = 4
"run.steady" = false

[[axis]]
key = "column.b"
values = [0.01, 0.03]

[[axis]]
key = "drive.Omega"
values = [0.4, 0.7, 1.0]
"""


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    """A real campaign folder: 10 beads, two b, three Omega, native and a twin, references."""
    root = tmp_path_factory.mktemp("figures")
    (root / "small.toml").write_text(CAMPAIGN)
    out = root / "out"
    rows = sweep(load_campaign(root / "small.toml"), out, workers=1, progress=False)
    assert len(rows) == 4 * 2 * 3
    assert all(r["status"] == "ok" for r in rows)
    return out


@pytest.fixture(scope="module")
def frame(folder):
    return read_results(folder / "results.csv")


@pytest.fixture(scope="module")
def table(frame):
    return agreement_table(frame)


# --- colours and styles -------------------------------------------------------------------


def test_engine_colours_are_fixed_and_distinct():
    known = list(ENGINE_STYLE)
    colours = engine_colours(known)
    assert len(set(colours.values())) == len(known)  # one colour per engine
    assert "#d62728" not in colours.values()  # red is left for failures
    # the same engine keeps its colour whatever else is drawn, in any order
    for subset in (["lammps"], ["bessel", "lammps", "native"], known[::-1]):
        assert {e: colours[e] for e in subset} == engine_colours(subset)
    assert engine_colours(["native"])["native"] == ENGINE_STYLE["native"][0]
    assert len(set(engine_markers(known).values())) == len(known)


def test_unknown_engines_are_stable_by_name():
    one = engine_colours(["zeta", "alpha", "native"])
    two = engine_colours(["native", "alpha", "zeta", "lammps"])
    assert one["alpha"] == two["alpha"]
    assert one["zeta"] == two["zeta"]
    assert one["alpha"] != one["zeta"]
    assert set(one) == {"zeta", "alpha", "native"}


def test_engine_order_puts_each_code_beside_its_twin():
    order = engine_order(["bessel", "yade", "native-euler", "kratos", "mine", "native"])
    assert order == ["native", "native-euler", "yade", "kratos", "mine", "bessel"]


def test_b_styles_tell_several_b_apart():
    styles = b_styles([0.03, 0.01, 0.03, math.nan])
    assert list(styles) == [0.01, 0.03]
    assert len(set(styles.values())) == 2


# --- the phase convention -----------------------------------------------------------------


def test_phase_line_has_the_rows_sign_convention(frame):
    """The drawn discrete linear phase is the rows' response_phase (native and linear)."""
    for engine, tolerance in (("linear", 1e-9), ("native", 0.05)):
        rows = frame[frame.engine == engine]
        for _, row in rows.iterrows():
            r = discrete_reciprocal_response([row.Omega], 10, row.b)
            line = _quantity(r, phase=True)[0]
            drawn = onto([row.response_phase], [row.Omega], [row.Omega], [line])[0]
            assert abs(drawn - line) < tolerance, (engine, row.Omega, row.b, drawn, line)
            assert np.sign(row.response_phase) == np.sign(line)  # a lag: both negative


def test_unwrap_lag_follows_resonances():
    phi = np.array([-0.01, -1.0, -3.1, 3.1, 2.0, 0.5, np.nan, -0.2])
    out = unwrap_lag(phi)
    assert np.allclose(out[:6], [-0.01, -1.0, -3.1, 3.1 - 2 * np.pi, 2.0 - 2 * np.pi,
                                 0.5 - 2 * np.pi])  # fmt: skip
    assert np.isnan(out[6])
    assert np.isclose(out[7], -0.2 - 2 * np.pi)
    assert np.all(np.diff(out[np.isfinite(out)]) < np.pi / 4)


# --- report figures -----------------------------------------------------------------------


def test_response_and_phase_figures(frame, tmp_path):
    assert_image(response_figure(frame, tmp_path / "response.png"))
    assert_image(phase_figure(frame, tmp_path / "phase.png"))


def test_agreement_and_matrix_figures(table, tmp_path):
    assert_image(agreement_figure(table, tmp_path / "agreement.png"), min_height=600)
    assert_image(matrix_figure(table, tmp_path / "matrix.png"))
    engines, cells = pair_cells(table)
    assert engines == ["native", "native-secant", "linear", "bessel"]
    assert ("native", "native-secant") in cells  # the twin pair is drawn
    assert sum(c["compared"] for c in cells.values()) == len(table)


def test_verdict_line_counts_the_gating_comparisons(table):
    t = comparisons(table)
    text, failed = verdict_line(t)
    bad = int((t.gating & ~t.ok).sum())
    assert failed == (bad > 0)
    assert text.startswith("FAIL" if bad else "PASS")
    assert f"of {int(t.gating.sum())} " in text
    broken = table.copy()
    broken["passed"] = False
    broken["gates"] = True
    text, failed = verdict_line(broken)
    assert failed
    assert text.startswith(f"FAIL: {len(broken)} of {len(broken)}")


def test_figures_of_a_table_read_back_from_csv(folder, table, tmp_path):
    """agreement.csv read back (booleans as text) draws the same verdict."""
    table.to_csv(tmp_path / "agreement.csv", index=False)
    again = pd.read_csv(tmp_path / "agreement.csv")
    assert verdict_line(comparisons(again)) == verdict_line(comparisons(table))
    assert_image(matrix_figure(again, tmp_path / "matrix.png"))


def test_empty_agreement_draws_a_failed_verdict(tmp_path):
    empty = pd.DataFrame(columns=["engine_a", "engine_b", "relation", "passed", "Omega",
                                  "scaled_error", "relative_difference", "phase_difference_rad",
                                  "tolerance_rtol", "tolerance_atol",
                                  "reciprocal_response_b"])  # fmt: skip
    for draw in (agreement_figure, matrix_figure):
        path = draw(empty, tmp_path / f"{draw.__name__}.png")
        assert path.stat().st_size > 5_000


# --- compare: the scene's figure and trajectories ----------------------------------------


@pytest.fixture(scope="module")
def scene_runs(tmp_path_factory):
    work = tmp_path_factory.mktemp("scene")
    scene = load_scene(SCENE, [*SMALL, "drive.Omega=0.7", "measure.trajectory=true"], "paper")
    rows, trajectories = [], {}
    for name in ("native", "native-secant", "native-predictor", "native-richardson", "linear"):
        row, z = run_engine(name, scene, work, False)
        assert row["status"] == "ok", row["message"]
        rows.append(row)
        if z is not None:
            trajectories[name] = (z, row["dt"])
    return scene, rows, trajectories


def test_scene_response_figure(scene_runs, tmp_path):
    scene, rows, _ = scene_runs
    assert_image(scene_response_figure(scene, rows, tmp_path / "response.png"))


def test_trajectory_figure(scene_runs, tmp_path):
    scene, _, trajectories = scene_runs
    assert {"native", "native-secant"} <= set(trajectories)
    path = trajectory_figure(trajectories, scene.drive.amplitude, tmp_path / "traj.png")
    assert_image(path)
    alone = {"native": trajectories["native"]}
    assert_image(trajectory_figure(alone, scene.drive.amplitude, tmp_path / "alone.png"))


# --- regression ---------------------------------------------------------------------------


def test_regression_figure(folder, tmp_path):
    rows = pd.read_csv(folder / "results.csv")
    rows = rows[rows.engine.isin(["native", "native-secant"])].to_dict("records")
    baseline = make_baseline(rows, "native")
    table = compare(baseline, rows)
    ratios = regression_ratios(table)
    assert (ratios[table.engine == "native"] == 0).all()  # the same rows: exact
    assert ((ratios <= 1) == ~table.moved.astype(bool)).all()  # the twin: within truncation
    assert_image(regression_figure(table, tmp_path / "regression.png"))
    moved = table.copy()
    moved.loc[0, ["difference", "moved"]] = [1.0, True]
    moved.loc[1, ["now", "difference", "moved", "why"]] = [math.nan, math.nan, True, "missing"]
    ratios = regression_ratios(moved)
    assert ratios[0] > 1
    assert math.isnan(ratios[1])
    assert_image(regression_figure(moved, tmp_path / "moved.png"))


# --- collisions ---------------------------------------------------------------------------


def test_collisions_figure_of_native_impacts(tmp_path):
    settings = files.read("collisions")
    rows, impact = [], get("native").impact
    for name in ("hertz", "restitution", "viscoelastic"):
        for clipped in (False, True):
            column = impacts.law_column(settings, settings["law"][name], "wall", clipped, "t")
            for speed in (0.01, 0.1):
                ref = impacts.reference(column, "wall", speed)
                law_e = impacts.law_restitution(settings, column, "wall", speed)
                tolerance = settings["tolerance"]
                rows.append(impacts._row(name, column, "wall", clipped, speed, "native", impact,
                                         ref, tmp_path, 100, law_e, tolerance))  # fmt: skip
    frame = pd.DataFrame(rows)
    assert set(frame.status) == {"ok"}
    error = (frame.restitution - frame.reference_restitution).abs()
    assert error[frame.law == "hertz"].max() < 1e-5  # visible only on a log axis
    assert_image(impacts.figure(frame, tmp_path / "collisions.png"))

"""Error estimates on every time-domain row, runs at a stated tolerance, the predictor scheme.

The converged values here are Richardson limits of native-predictor (second order), checked
against each other at two step pairs.
"""

from __future__ import annotations

import dataclasses
import math

import pytest

from beadcol.harness.engines import run_engine, scene_from_dict
from beadcol.harness.reader import InputError
from beadcol.reference_solver.solver import Run, simulate, time_step

# The small damped column: N = 8, b = 0.05, Omega = 1, Gamma = 0.01, L = 0.04 m,
# kappa = 1e7 m^2/s^2 (continuum form).
SMALL = {
    "column": {"n_beads": 8, "length": 0.04, "kappa": 1e7, "b": 0.05, "density": 2500.0},
    "drive": {"kind": "bead", "Omega": 1.0, "Gamma": 0.01},
    "run": {"transient_periods": 40, "periods": 40},
}
PAPER_30 = {  # the paper's column with 30 beads of its bead size
    "column": {"n_beads": 30, "length": 15.0, "kappa": 2000.0, "b": 0.03, "density": 2500.0},
    "drive": {"kind": "bead", "amplitude": 1e-4, "Omega": 0.7},
    "run": {"transient_periods": 30, "periods": 20},
}


def _scene(data, **run):
    data = {**data, "run": {**data["run"], **run}}
    return scene_from_dict(data)


def _at(scene, factor, motion):
    col, drv = scene.column, scene.drive
    per_period = time_step(col, drv, Run())[2]
    dt = drv.period / (2 * round(per_period / factor / 2))
    run = dataclasses.replace(scene.run, dt=dt, tolerance=None)
    return dt, simulate(col, drv, run, motion=motion).reciprocal_response


def converged(scene) -> float:
    """The Richardson limit (p = 2) of the predictor at dt_auto and dt_auto / 2."""
    (h1, r1), (h2, r2) = (_at(scene, f, "predictor") for f in (1.0, 0.5))
    return r2 + (r2 - r1) / ((h1 / h2) ** 2 - 1)


@pytest.fixture(scope="module")
def small():
    return _scene(SMALL)


@pytest.fixture(scope="module")
def small_converged(small):
    return converged(small)


def test_the_reference_is_converged(small, small_converged):
    """Two Richardson pairs of the predictor agree to 2e-9 (measured 5e-10)."""
    (h1, r1), (h2, r2) = (_at(small, f, "predictor") for f in (0.5, 0.25))
    finer = r2 + (r2 - r1) / ((h1 / h2) ** 2 - 1)
    assert abs(finer / small_converged - 1) < 2e-9


@pytest.mark.parametrize(("motion", "order"), [("exact", 1), ("predictor", 2)])
def test_observed_orders_on_the_small_damped_column(small, small_converged, motion, order):
    """LAMMPS' order is first with damping (1.8e-4 at dt_auto), the predictor second
    (measured orders 1.01 and 2.00)."""
    errors = [abs(_at(small, f, motion)[1] / small_converged - 1) for f in (1.0, 0.5, 0.25)]
    for big, fine in zip(errors, errors[1:], strict=False):
        assert math.log2(big / fine) == pytest.approx(order, abs=0.1)
    if motion == "exact":
        assert 1.5e-4 < errors[0] < 2.2e-4
    else:  # the scheme's own: velocity Verlet's, as without damping (2.3e-6)
        assert errors[0] < 3e-6


def test_the_predictor_at_a_tolerance_of_1e_6(small, small_converged):
    """At run.tolerance = 1e-6 the predictor chooses its step (dt_auto / 2.1) and lands
    within 1e-6 of the converged value (measured 5.3e-7), inside its estimate (8.0e-7)."""
    scene = dataclasses.replace(small, run=dataclasses.replace(small.run, tolerance=1e-6))
    row, _ = run_engine("native-predictor", scene)
    measured = abs(row["reciprocal_response"] / small_converged - 1)
    assert row["error_step"] <= 1e-6
    assert measured <= row["error_estimate"] <= 3 * measured
    assert measured < 1e-6


def _ladder(scene, steps):
    """The predictor's R^-1 at dt_auto's multiple-of-16 step over each of ``steps``."""
    col, drv = scene.column, scene.drive
    per_period = 16 * math.ceil(time_step(col, drv, Run())[2] / 16)
    out = []
    for s in steps:
        run = dataclasses.replace(scene.run, dt=drv.period * s / per_period, tolerance=None)
        out.append((run.dt, simulate(col, drv, run, motion="predictor").reciprocal_response))
    return out


def converged3(scene) -> float:
    """Two Richardson levels (p = 2, then 3) of the predictor at dt_auto / 4, / 8, / 16."""
    (_, r1), (_, r2), (_, r3) = _ladder(scene, (1 / 4, 1 / 8, 1 / 16))
    e1, e2 = r2 + (r2 - r1) / 3, r3 + (r3 - r2) / 3
    return e2 + (e2 - e1) / 7


def test_richardson_meets_1e_6_at_the_automatic_step(small, small_converged):
    """native-richardson at dt_auto (rounded down to 8 steps per period): 5.2e-9 from the
    converged value where the predictor is 2.3e-6 away; estimate 7.9e-9 (1.5 x measured)."""
    row, _ = run_engine("native-richardson", small)
    auto = time_step(small.column, small.drive, small.run)[0]
    assert 0.98 * auto < row["dt"] <= auto
    assert row["scheme"] == "velocity-verlet+predictor+richardson"
    assert "extrapolation" in row["error_method"]
    measured = abs(row["reciprocal_response"] / converged3(small) - 1)
    assert abs(row["reciprocal_response"] / small_converged - 1) < 1e-6
    assert measured < 2e-8
    assert measured <= row["error_estimate"] <= 3 * measured


def test_richardson_is_third_order_with_damping(small):
    """The extrapolated R^-1 at 2 h, h, h / 2 (h about dt_auto): errors 4.0e-8, 5.0e-9,
    6.3e-10, order 3.0 (the reference two levels further, at dt_auto / 16)."""
    ref = converged3(small)
    errors = []
    for dt, _ in _ladder(small, (2, 1, 0.5)):
        row, _ = run_engine("native-richardson", _scene(SMALL, dt=dt))
        assert row["dt"] == dt
        errors.append(abs(row["reciprocal_response"] / ref - 1))
    for big, fine in zip(errors, errors[1:], strict=False):
        assert math.log2(big / fine) == pytest.approx(3, abs=0.15)


def test_richardson_at_a_tolerance_shortens_its_run(small):
    """At run.tolerance = 1e-6 native-richardson takes half the scene's run: 5.7e-8 from the
    full run's converged value; its step's estimate 2.3e-8 and its length's (against the
    run twice as long, from extrapolated values at both lengths) 6.3e-8 add to 1.5 x that."""
    row, _ = run_engine("native-richardson", _scene(SMALL, tolerance=1e-6))
    assert "run: 0.5 x the scene's ramp, transient and window" in row["error_method"]
    measured = abs(row["reciprocal_response"] / converged3(small) - 1)
    assert measured < 1e-6
    both = row["error_estimate"] + row["error_transient"]
    assert row["error_estimate"] < measured <= both <= 3 * measured


@pytest.mark.parametrize("engine", ["native", "native-predictor", "lammps"])
def test_every_time_domain_row_carries_an_honest_estimate(engine, tmp_path):
    """At the automatic step: the estimate bounds the measured error and is within a factor
    3 of it (measured 1.5: native and LAMMPS 1.3e-5 against 8.8e-6, the predictor 3.0e-8
    against 2.0e-8)."""
    pytest.importorskip("lammps") if engine == "lammps" else None
    scene = _scene(PAPER_30)
    row, _ = run_engine(engine, scene, tmp_path)
    assert row["status"] == "ok", row["message"]
    measured = abs(row["reciprocal_response"] / converged(scene) - 1)
    assert math.isnan(row["tolerance"])
    assert row["error_estimate"] == row["error_step"]
    assert row["error_transient"] < 1e-2 * measured  # steady: the step's error alone
    assert "Richardson" in row["error_method"]
    assert measured <= row["error_estimate"] <= 3 * measured


@pytest.mark.parametrize("engine", ["native", "native-predictor"])
def test_a_tolerance_run_chooses_its_step_and_length_and_meets_it(engine):
    """run.tolerance = 1e-4 on a damped column: a step above dt_auto and an eighth of the
    scene's run (3.75 periods of transient, a window of 4); against the scene's full run at
    dt -> 0 the error is within the step's and the length's estimates together. native, the
    reference, takes the cheapest native scheme by the probe's prediction (at 1e-4 here its
    own, LAMMPS' order)."""
    auto = _scene(PAPER_30)
    scene = _scene(PAPER_30, tolerance=1e-4)
    row, _ = run_engine(engine, scene)
    assert row["tolerance"] == 1e-4
    assert row["dt"] > time_step(auto.column, auto.drive, auto.run)[0]
    assert row["error_step"] == row["error_estimate"] <= 1e-4
    assert row["error_transient"] <= 1e-4
    assert "run: 0.125 x the scene's ramp, transient and window" in row["error_method"]
    assert row["steps"] * row["dt"] < 8 * auto.drive.period  # the scene's: 50 periods
    measured = abs(row["reciprocal_response"] / converged(auto) - 1)
    assert measured <= row["error_estimate"] + row["error_transient"] <= 1e-4 + 1e-4
    if engine == "native":
        assert row["scheme"] == "velocity-verlet-lammps"
        assert "the cheapest native scheme for run.tolerance" in row["error_method"]


def test_frequency_domain_rows_carry_no_step_estimate():
    row, _ = run_engine("linear", _scene(PAPER_30))
    assert math.isnan(row["error_estimate"])
    assert row["error_method"] == ""


@pytest.mark.parametrize(
    ("run", "message"),
    [
        ({"tolerance": 1e-4, "dt": 1e-5}, 'run.tolerance: chooses the step: give dt = "auto"'),
        ({"tolerance": 1.5}, "run.tolerance: must be a relative error below 1"),
        ({"tolerance": -1e-3}, "run.tolerance: must be positive"),
        ({"tolerance": "tight"}, "run.tolerance: must be a number"),
    ],
)
def test_a_bad_tolerance_names_the_field(run, message):
    with pytest.raises(InputError, match=message):
        _scene(PAPER_30, **run)


def test_agreement_of_two_schemes_uses_their_estimates():
    """native against native-predictor: held to the sum of the rows' estimates plus
    round-off; without estimates (older rows) to the stated truncation tolerance."""
    from beadcol.harness.report.agreement import ESTIMATED, pair_agreement, tolerance

    base = {"scene_id": "s", "status": "ok", "response_phase": 0.0, "model": "discrete"}
    a = {**base, "engine": "native", "scheme": "velocity-verlet-lammps",
         "reciprocal_response": 1.0 + 3e-5, "error_estimate": 2e-5}  # fmt: skip
    b = {**base, "engine": "native-predictor", "scheme": "velocity-verlet+predictor",
         "reciprocal_response": 1.0, "error_estimate": 2e-8}  # fmt: skip
    rtol, atol, what = tolerance(a, b)
    assert (rtol, atol, what) == (pytest.approx(2e-5 + 2e-8 + 1e-6), 1e-9, ESTIMATED)
    assert not pair_agreement(a, b)["passed"]  # 3e-5 apart, 2e-5 + 2e-8 known
    a["error_estimate"] = 4e-5
    assert pair_agreement(a, b)["passed"]
    assert tolerance({**a, "error_estimate": math.nan}, b)[:2] == (1e-3, 1e-3)


def test_the_lengths_a_tolerance_run_tries():
    """Shortened: ramp, transient and window together, the window 4 periods at least (or
    the scene's if shorter); lengthened: the transient alone."""
    from beadcol.reference_solver.accuracy import _scaled

    base = {**PAPER_30, "drive": {**PAPER_30["drive"], "ramp_periods": 16}}
    scene = _scene(base, transient_periods=40, periods=20)
    eighth = _scaled(scene, 1 / 8)
    assert (eighth.drive.ramp_periods, eighth.run.transient_periods) == (2, 5)
    assert eighth.run.periods == 4  # 20 / 8 = 2.5, at least 4
    assert _scaled(_scene(base, periods=3), 1 / 8).run.periods == 3
    twice = _scaled(scene, 2)
    assert (twice.drive.ramp_periods, twice.run.transient_periods, twice.run.periods) == (
        16, 80, 20)  # fmt: skip

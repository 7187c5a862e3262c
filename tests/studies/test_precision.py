"""The work-precision study (quick form): orders of convergence on both engines."""

import pytest

from beadcol.harness.studies import STUDIES
from beadcol.harness.studies.precision import TARGET, finite_n


@pytest.fixture(scope="module")
def tables(tmp_path_factory):
    return STUDIES["precision"].run(tmp_path_factory.mktemp("precision"), quick=True).tables


def test_velocity_verlet_is_second_order_undamped_on_both_engines(tables):
    orders = tables["precision_orders"]
    undamped = orders[orders.scene.str.contains("undamped")]
    assert set(undamped.method) == {"native", "lammps", "native-predictor", "native-richardson"}
    undamped = undamped[undamped.method != "native-richardson"]
    assert undamped.order.between(1.9, 2.4).all(), undamped


def test_damping_from_half_step_velocities_is_first_order(tables):
    """LAMMPS' order of operations lags the damping velocity by half a step: the error of a
    damped scene falls towards first order (1.6, 1.25, 1.16 as dt doubles), on both engines."""
    orders = tables["precision_orders"]
    lammps_order = ~orders.method.isin(["native-predictor", "native-richardson"])
    damped = orders[orders.scene.str.contains("b = 0.03") & lammps_order]
    assert damped.order.between(1.0, 1.7).all(), damped
    largest = damped[damped.method == "native"].sort_values("dt_large").order.iloc[-1]
    assert largest < 1.3


def test_the_predictor_is_second_order_with_damping(tables):
    """native-predictor takes the damping velocities at the force's time: order 2.07 and
    2.32 on the damped scene (against its own step of dt_auto / 4), 5 to 20 times below
    LAMMPS' order's error at the same step."""
    orders = tables["precision_orders"]
    damped = orders[orders.scene.str.contains("b = 0.03")]
    predictor = damped[damped.method == "native-predictor"]
    assert len(predictor) == 2
    assert predictor.order.between(1.9, 2.5).all(), predictor
    native = damped[damped.method == "native"].set_index("dt_small").error_small
    for row in predictor.itertuples():
        assert row.error_small < native[row.dt_small] / 5


def test_richardson_is_third_order_damped_and_fourth_undamped(tables):
    """native-richardson, the predictor extrapolated from dt and 2 dt: orders 3.17 and 3.01
    on the damped scene, 4.09 and 4.01 undamped (velocity Verlet's error is even in dt)."""
    orders = tables["precision_orders"]
    richardson = orders[orders.method == "native-richardson"]
    damped = richardson[richardson.scene.str.contains("b = 0.03")]
    undamped = richardson[richardson.scene.str.contains("undamped")]
    assert len(damped) == len(undamped) == 2
    assert damped.order.between(2.8, 3.4).all(), damped
    assert undamped.order.between(3.7, 4.4).all(), undamped


def test_lammps_has_the_native_error_at_the_same_setting(tables):
    steps = tables["precision_time_step"]
    pivot = steps.pivot_table(index=["scene", "factor"], columns="method",
                              values="relative_error").dropna()  # fmt: skip
    assert ((pivot.lammps - pivot.native).abs() <= 1e-9 + 1e-6 * pivot.native).all()
    cheapest = tables["precision_cheapest"]
    assert cheapest.reached.all()
    assert (cheapest.native_relative_error < TARGET).all()
    assert (abs(cheapest.lammps_relative_error - cheapest.native_relative_error) < 1e-9).all()


def test_window_error_falls_with_the_window(tables):
    windows = tables["precision_window"]
    for _, group in windows.groupby(["scene", "method"]):
        errors = group.sort_values("periods").relative_error.to_numpy()
        assert errors[-1] < errors[0]


def test_finite_n_orders():
    frame = finite_n(STUDIES["precision"].settings())
    last = frame.groupby("convention").order.last()
    assert last["paper"] == pytest.approx(1.0, abs=0.1)
    assert last["surface"] == pytest.approx(5 / 3, abs=0.15)

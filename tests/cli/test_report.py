"""The campaign report: tables and figures from a real (tiny) sweep and from hand-made rows."""

import math

import numpy as np
import pandas as pd
import pytest
from support import assert_image

from beadcol.harness.campaigns.campaign import load_campaign
from beadcol.harness.campaigns.sweep import sweep
from beadcol.harness.engines.tolerance import TOLERANCES
from beadcol.harness.reader import InputError
from beadcol.harness.report import report
from beadcol.harness.report.agreement import agreement, wrap_phase
from beadcol.harness.report.figures import discrete_reciprocal_response
from beadcol.harness.report.tables import FINITE_AMPLITUDE, regime
from beadcol.harness.shipped import shipped_path
from beadcol.reference_solver import theory

SCENE = str(shipped_path("scene", "paper"))
OMEGAS = [0.4, 0.7, 1.0]  # below the first resonance: a 4-period window resolves them
CAMPAIGN = f"""
[campaign]
name = "report-test"
scene = "{SCENE}"
engines = ["native", "linear", "bessel"]

[set]
"column.n_beads" = 10
"run.transient_periods" = 2
"run.periods" = 4

[[axis]]
key = "drive.Omega"
values = {OMEGAS}
"""
RESPONSE_FILES = {"report_results.csv", "agreement.csv", "agreement_summary.csv",
                  "response.png", "agreement.png", "summary.json", "junit.xml",
                  "index.html", "matrix.png", "phase.png"}  # fmt: skip


@pytest.fixture(scope="module")
def campaign_folder(tmp_path_factory):
    """A real campaign folder: the sweep of a 10-bead paper scene at three Omega."""
    root = tmp_path_factory.mktemp("campaign")
    (root / "tiny.toml").write_text(CAMPAIGN)
    out = root / "out"
    rows = sweep(load_campaign(root / "tiny.toml"), out, workers=1, progress=False)
    assert len(rows) == 3 * len(OMEGAS)
    assert all(r["status"] == "ok" for r in rows)
    return out


def test_report_of_a_real_sweep(campaign_folder):
    written, _ = report(campaign_folder)
    assert {p.name for p in written} == RESPONSE_FILES
    assert all(p.parent == campaign_folder and p.stat().st_size > 0 for p in written)
    assert (campaign_folder / "results.csv").is_file()
    for name in ("response.png", "agreement.png"):
        assert_image(campaign_folder / name)

    tidy = pd.read_csv(campaign_folder / "report_results.csv")
    assert len(tidy) == 3 * len(OMEGAS)
    assert {"case", "engine", "status", "reciprocal_response", "message"} <= set(tidy.columns)

    table = pd.read_csv(campaign_folder / "agreement.csv")
    pairs = table.groupby(["engine_a", "engine_b"]).size().to_dict()
    assert pairs == {("native", "linear"): 3, ("native", "bessel"): 3, ("linear", "bessel"): 3}
    assert (table.phase_difference_rad.abs() <= math.pi).all()
    nl = table[(table.engine_a == "native") & (table.engine_b == "linear")]
    rtol, atol, _ = TOLERANCES["linear response"]
    # the reference's rtol plus the native row's own error estimates (its step and length)
    results = pd.read_csv(campaign_folder / "results.csv")
    native = results[results.engine == "native"].set_index("scene_id")
    own = (native.error_estimate + native.error_transient)[nl.scene_id].to_numpy()
    assert np.allclose(nl.tolerance_rtol, rtol + own, rtol=1e-12)
    assert (nl.tolerance_atol == atol).all()
    assert nl.passed.all(), nl
    a, b = nl.reciprocal_response_a, nl.reciprocal_response_b
    allowed = atol + nl.tolerance_rtol * b.abs()
    assert np.allclose(nl.scaled_error, (a - b).abs() / allowed, rtol=1e-12)

    summary = pd.read_csv(campaign_folder / "agreement_summary.csv").set_index(
        ["engine_a", "engine_b"]
    )
    assert summary.loc[("native", "linear"), "cases"] == 3
    assert summary.loc[("native", "linear"), "passed"] == 3

    # The discrete linear line of the figures is the linear engine's response.
    lin = tidy[tidy.engine == "linear"]
    line = np.abs(discrete_reciprocal_response(lin.Omega.to_numpy(), 10, lin.b.iloc[0]))
    assert np.allclose(line, lin.reciprocal_response, rtol=1e-9)


def test_perturbed_native_fails_its_tolerance(campaign_folder, tmp_path):
    results = pd.read_csv(campaign_folder / "results.csv")
    target = results.index[(results.engine == "native") & np.isclose(results.Omega, 0.4)][0]
    results.loc[target, "reciprocal_response"] *= 1.01  # steady there: the pair gates
    results.to_csv(tmp_path / "results.csv", index=False)
    report(tmp_path)
    table = pd.read_csv(tmp_path / "agreement.csv")
    nl = table[(table.engine_a == "native") & (table.engine_b == "linear")]
    failed = nl[~nl.passed]
    assert len(failed) == 1
    assert np.isclose(failed.Omega.iloc[0], 0.4)
    assert failed.scaled_error.iloc[0] > 1
    assert failed.gates.iloc[0]
    summary = pd.read_csv(tmp_path / "agreement_summary.csv").set_index(["engine_a", "engine_b"])
    assert summary.loc[("native", "linear"), "passed"] == 2
    assert summary.loc[("native", "linear"), "failed"] == 1
    assert summary.loc[("native", "linear"), "worst_case"] == results.case[target]


def _onset_rows():
    """Hand-made onset rows: two Omega, four engines, one failed LAMMPS row."""
    rows = []
    for Omega, b in ((0.5, 0.03), (3.0, 0.03), (3.0, 0.01)):
        theory_gamma = float(abs(theory.reciprocal_response(Omega, b)))
        linear_gamma = theory_gamma * 0.98
        case = f"drive.Omega={Omega} column.b={b}"
        for engine, gamma_c in (("native", 0.95 * linear_gamma), ("lammps", 0.95 * linear_gamma),
                                ("linear", linear_gamma), ("bessel", theory_gamma)):  # fmt: skip
            timed = engine in ("native", "lammps")
            lo, hi = (0.999 * gamma_c, 1.001 * gamma_c) if timed else (gamma_c, gamma_c)
            rows.append({
                "scene_id": f"s{Omega}-{b}", "case": case, "engine": engine, "status": "ok",
                "message": "", "n_beads": 10, "drive_kind": "bead", "Omega": Omega, "b": b,
                "Gamma": gamma_c, "amplitude": 1.0, "reciprocal_response":
                math.nan if timed else gamma_c, "response_phase": 0.0,
                "response_spread": math.nan, "wall_time_s": 0.1, "Gamma_c": gamma_c,
                "Gamma_c_lo": lo, "Gamma_c_hi": hi, "Gamma_c_linear": linear_gamma,
                "Gamma_c_theory": theory_gamma, "onset_tolerance": 1e-3,
                "onset_amplitude": 1.0, "amplitude_over_gamma_squared": gamma_c / Omega**2,
                "gamma_squared": 1.0, "separated_below_one": hi < 1.0,
            })  # fmt: skip
    failed = rows[-3]  # the last lammps row
    assert failed["engine"] == "lammps"
    for key in ("Gamma_c", "Gamma_c_lo", "Gamma_c_hi", "amplitude_over_gamma_squared"):
        failed[key] = math.nan
    failed.update(status="failed", message="RuntimeError: made up", separated_below_one="")
    return rows


def test_onset_report_from_hand_made_rows(tmp_path):
    pd.DataFrame(_onset_rows()).to_csv(tmp_path / "results.csv", index=False)
    written = {p.name for p in report(tmp_path)[0]}
    assert written == (RESPONSE_FILES - {"phase.png"}) | {"onset.csv", "onset.png"}
    for name in ("onset.png", "response.png", "agreement.png"):
        assert_image(tmp_path / name)

    onset = pd.read_csv(tmp_path / "onset.csv", keep_default_na=False, na_values=[""])
    assert len(onset) == 12
    native = onset[onset.engine == "native"].set_index(["Omega", "b"])
    # Gamma_c / Omega^2: 0.5 -> about 3.4 (finite amplitude), 3.0 -> about 0.09 (small).
    assert native.loc[(0.5, 0.03), "regime"] == "finite amplitude"
    assert native.loc[(3.0, 0.03), "regime"] == "small amplitude"
    assert np.allclose(native.relative_difference_to_linear, -0.05)
    assert np.allclose(native.bracket, 0.002 * native.Gamma_c)
    failed = onset[onset.status == "failed"]
    assert len(failed) == 1
    assert failed.regime.isna().all()

    # Time-domain onset rows carry no R^-1: only linear vs bessel is compared, the rest
    # counted as not compared.
    summary = pd.read_csv(tmp_path / "agreement_summary.csv").set_index(["engine_a", "engine_b"])
    assert summary.loc[("linear", "bessel"), "compared"] == 3
    assert summary.loc[("native", "linear"), "not_compared"] == 3


def test_regime_threshold():
    assert regime(FINITE_AMPLITUDE * 1.01) == "finite amplitude"
    assert regime(FINITE_AMPLITUDE) == "small amplitude"
    assert regime(math.nan) == ""


def test_single_omega_absent_engines_and_failures(tmp_path):
    """One Omega, no LAMMPS, a failed native row with NaNs: tables count, figures skip."""
    base = {"scene_id": "x", "case": "base", "n_beads": 10, "drive_kind": "wall",
            "Omega": 1.0, "b": 0.0, "Gamma": 1e-6, "amplitude": 1e-4, "response_phase": 0.1,
            "response_spread": 0.0, "wall_time_s": 0.0, "message": ""}  # fmt: skip
    rows = [
        {**base, "engine": "native", "status": "failed", "reciprocal_response": math.nan,
         "response_phase": math.nan, "message": "RuntimeError: made up"},
        {**base, "engine": "linear", "status": "ok", "reciprocal_response": 0.6},
        {**base, "engine": "bessel", "status": "ok", "reciprocal_response": 0.66},
    ]  # fmt: skip
    pd.DataFrame(rows).to_csv(tmp_path / "results.csv", index=False)
    before = (tmp_path / "results.csv").read_text()
    assert {p.name for p in report(tmp_path)[0]} == RESPONSE_FILES
    assert (tmp_path / "results.csv").read_text() == before
    assert_image(tmp_path / "response.png")
    summary = pd.read_csv(tmp_path / "agreement_summary.csv").set_index(["engine_a", "engine_b"])
    assert summary.loc[("native", "linear"), "not_compared"] == 1
    assert summary.loc[("linear", "bessel"), "passed"] == 0  # 0.06 apart, 0.033 allowed


def test_folder_without_results_is_bad_input(tmp_path):
    with pytest.raises(InputError, match="results.csv: missing"):
        report(tmp_path)
    (tmp_path / "results.csv").write_text("")
    with pytest.raises(InputError, match="not a results table"):
        report(tmp_path)


def test_compare_agreement_keeps_its_signature():
    rows = [
        {"scene_id": "x", "engine": e, "status": "ok", "reciprocal_response": r,
         "response_phase": p, "response_spread": 0.0, "wall_time_s": 0.0}
        for e, r, p in (("lammps", 0.5, math.pi - 0.1), ("native", 0.5, -math.pi + 0.1))
    ]  # fmt: skip
    z = np.linspace(0, 1, 5)
    table = agreement(rows, {"native": z, "lammps": z + 1e-3}, 1e-3)
    assert list(zip(table.engine_a, table.engine_b, strict=True)) == [("native", "lammps")]
    assert table.modulus_passed.iloc[0]  # equal R^-1
    assert not table.phase_passed.iloc[0]  # 0.2 rad apart (wrapped), judged too
    assert not table.passed.iloc[0]
    assert table.gates.iloc[0]
    assert table.what_differs.iloc[0]
    assert np.isclose(table.phase_difference_rad.iloc[0], 0.2)
    assert np.isclose(table.trajectory_max_difference_over_A0.iloc[0], 1.0)
    assert wrap_phase(-math.pi) == math.pi
    assert wrap_phase(3 * math.pi) == math.pi

"""beadcol regress against the shipped LAMMPS baseline (real LAMMPS, real processes)."""

import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from beadcol.shipped import shipped_path

ROOT = Path(__file__).resolve().parent.parent
CAMPAIGN = shipped_path("campaign", "lammps_regression")
BASELINE = shipped_path("baseline", "lammps_regression")


def regress(campaign, baseline, out):
    cmd = [sys.executable, "-m", "beadcol.cli", "regress", str(campaign), "--baseline",
           str(baseline), "--out", str(out), "--workers", "2"]  # fmt: skip
    return subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)


@pytest.fixture(scope="module")
def shipped(tmp_path_factory):
    out = tmp_path_factory.mktemp("regress") / "run"
    return regress(CAMPAIGN, BASELINE, out), out


def test_passes_on_the_shipped_baseline(shipped):
    result, out = shipped
    assert result.returncode == 0, result.stdout + result.stderr
    assert "within tolerance" in result.stdout
    table = pd.read_csv(out / "regression.csv")
    baseline = pd.read_csv(BASELINE)
    assert len(table) == 3 * len(baseline)
    assert not table.moved.any()
    assert set(baseline.engine) == {"lammps", "native"}
    assert baseline.reference_version.notna().all()
    assert set(baseline.reference_engine) == {"lammps"}


def test_fails_when_a_tolerance_is_tightened_past_the_observed_difference(shipped, tmp_path):
    _, out = shipped  # rerun on the same folder: the cases are already there
    observed = pd.read_csv(out / "regression.csv")
    worst = observed[(observed.engine == "native") & (observed.quantity == "reciprocal_response")]
    assert worst.difference.max() > 0  # native and LAMMPS differ at round-off
    baseline = pd.read_csv(BASELINE)
    native = baseline.engine == "native"
    baseline.loc[native, "reciprocal_response_rtol"] = 1e-3 * worst.difference.max()
    tight = tmp_path / "tight.csv"
    baseline.to_csv(tight, index=False)
    result = regress(CAMPAIGN, tight, out)
    assert result.returncode == 1, result.stdout + result.stderr
    assert "REGRESSION" in result.stdout
    assert "reciprocal_response" in result.stdout


def test_fails_when_a_model_parameter_changes(tmp_path):
    text = CAMPAIGN.read_text()
    changed = tmp_path / "changed.toml"
    changed.write_text(text.replace('"column.length" = 5.0', '"column.length" = 5.01'))
    result = regress(changed, BASELINE, tmp_path / "out")
    assert result.returncode == 1, result.stdout + result.stderr
    assert "scene changed" in result.stdout


def test_unreadable_baseline_is_bad_input(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("a,b\n1,2\n")
    result = regress(CAMPAIGN, bad, tmp_path / "out")
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1
    assert "not a baseline" in result.stderr
    assert not (tmp_path / "out").exists()

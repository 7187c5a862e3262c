"""beadcol regress against the shipped LAMMPS baseline (real LAMMPS, real processes)."""

import json
import subprocess
import sys
from pathlib import Path

import jsonschema
import pandas as pd
import pytest
from junitparser import JUnitXml

from beadcol.harness.shipped import shipped_path

ROOT = Path(__file__).resolve().parents[2]
CAMPAIGN = shipped_path("campaign", "lammps_regression")
BASELINE = shipped_path("baseline", "lammps_regression")
SCHEMA = json.loads((ROOT / "harness/data/schemas/summary.schema.json").read_text())


def regress(campaign, baseline, out):
    cmd = [sys.executable, "-m", "beadcol", "regress", str(campaign), "--baseline",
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
    assert not table.why.astype(str).str.contains("scene changed").any()
    summary = json.loads((out / "summary.json").read_text())
    jsonschema.validate(summary, SCHEMA)
    assert summary["verdict"] == "pass"
    assert summary["counts"]["checks"] == len(table)
    xml = JUnitXml.fromfile(str(out / "junit.xml"))
    assert xml.tests == len(table)
    assert xml.failures == 0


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
    summary = json.loads((out / "summary.json").read_text())
    jsonschema.validate(summary, SCHEMA)
    assert summary["verdict"] == "fail"
    assert summary["line"].startswith("FAIL: ")
    xml = JUnitXml.fromfile(str(out / "junit.xml"))
    assert xml.failures == summary["counts"]["gating_failed"] > 0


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


def test_the_shipped_baseline_has_todays_scene_ids():
    """Every entry of the shipped baseline has its case's scene id now (nothing is run): a
    stale baseline says `scene changed` on every check. Remake it with `beadcol regress
    lammps_regression --update --baseline harness/data/baselines/lammps_regression.csv`."""
    from beadcol.harness.campaigns.campaign import load_campaign
    from beadcol.harness.shipped import locate

    campaign = load_campaign(locate("campaign", "lammps_regression")[0])
    now = {}
    for case in campaign.cases:
        assert case.key.endswith(f"-{case.engine}"), case.key
        now[(case.label, case.engine)] = case.key.removesuffix(f"-{case.engine}")
    baseline = pd.read_csv(locate("baseline", "lammps_regression")[0], dtype={"scene_id": str})
    stored = {(r.case, r.engine): r.scene_id for r in baseline.itertuples()}
    assert len(stored) == len(baseline) == len(now)
    stale = {k: (v, now.get(k)) for k, v in stored.items() if now.get(k) != v}
    example = next(iter(stale.items()), None)
    assert not stale, f"{len(stale)} of {len(stored)} entries stale, e.g. {example}"


def _entry(case, engine, scene_id, rr, phase, tol):
    return {"case": case, "engine": engine, "scene_id": scene_id, "reference_engine": "lammps",
            "reference_version": "20250722", "separated": False, "reciprocal_response": rr,
            "reciprocal_response_rtol": tol, "reciprocal_response_atol": 0.0,
            "response_phase": phase, "response_phase_rtol": 0.0,
            "response_phase_atol": tol}  # fmt: skip


def _row(case, engine, scene_id, rr, phase):
    return {"case": case, "engine": engine, "scene_id": scene_id, "status": "ok", "message": "",
            "reciprocal_response": rr, "response_phase": phase, "separated": False}  # fmt: skip


def _baseline(tmp_path):
    """A two-case baseline through read_baseline, its scene ids digits (and an 'e')."""
    from beadcol.harness.campaigns.regress import read_baseline

    entries = [_entry(c, e, sid, 0.6, -0.01, 1e-12 if e == "lammps" else 1e-8)
               for c, sid in (("a", "1234567890123456"), ("b", "12345e6789012345"))
               for e in ("lammps", "native")]  # fmt: skip
    path = tmp_path / "baseline.csv"
    pd.DataFrame(entries).to_csv(path, index=False)
    return read_baseline(path, "baseline.csv")


def test_against_the_lines_name_the_engine_that_ran(tmp_path):
    """--against lmp2021: the reference's entries are checked on lmp2021's rows and their
    lines say lmp2021; the other engines' lines keep their names."""
    from beadcol.harness.campaigns.regress import compare

    baseline = _baseline(tmp_path)
    rows = [_row("a", "lmp2021", "1234567890123456", 0.6 + 3e-13, -0.01),
            _row("a", "native", "1234567890123456", 0.6 + 1e-9, -0.01),
            _row("b", "lmp2021", "12345e6789012345", 0.6 * (1 + 1e-9), -0.01),
            _row("b", "native", "12345e6789012345", 0.6, -0.01)]  # fmt: skip
    table = compare(baseline, rows, against="lmp2021")
    assert len(table) == 3 * len(baseline)
    assert list(table.engine.unique()) == ["lmp2021", "native"]
    assert (table.why == "").all()  # the ids read as text: no `scene changed`
    r = table[table.quantity == "reciprocal_response"].set_index(["case", "engine"])
    assert r.loc[("a", "lmp2021"), "now"] == 0.6 + 3e-13
    assert not r.loc[("a", "lmp2021"), "moved"]
    assert r.loc[("b", "lmp2021"), "moved"]  # 1e-9 against the reference's 1e-12
    assert r.loc[("b", "lmp2021"), "rtol"] == 1e-12
    assert not r.loc[("a", "native"), "moved"]


def test_without_against_the_lines_name_the_baselines_engines(tmp_path):
    from beadcol.harness.campaigns.regress import compare

    baseline = _baseline(tmp_path)
    rows = [_row(c, e, sid, 0.6, -0.01) for c, sid in (("a", "1234567890123456"),
            ("b", "12345e6789012345")) for e in ("lammps", "native")]  # fmt: skip
    table = compare(baseline, rows)
    assert list(table.engine.unique()) == ["lammps", "native"]
    assert not table.moved.any()

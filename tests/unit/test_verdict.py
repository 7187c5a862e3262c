"""Verdicts: a planted disagreement fails report, make validate and JUnit; twins pass."""

import json
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import jsonschema
import pytest
from junitparser import Failure, JUnitXml, Skipped

from beadcol.harness import shipped
from beadcol.harness.campaigns.campaign import load_campaign
from beadcol.harness.engines.tolerance import EPS, ROUNDOFF_SAFETY
from beadcol.harness.reader import InputError
from beadcol.harness.report.agreement import pair_agreement

TESTS = Path(__file__).resolve().parents[1]
REPO = TESTS.parent
SCHEMA = json.loads((REPO / "harness/data/schemas/summary.schema.json").read_text())
PLANTED = ["native", "planted:ScaledModulus", "planted:ShiftedPhase", "linear"]


def campaign_text(name: str, engines: list[str], verdict: str = "") -> str:
    scene = shipped.locate("scene", "paper")[0]
    return (f'[campaign]\nname = "{name}"\nscene = "{scene}"\nengines = {json.dumps(engines)}\n'
            '\n[set]\n"column.n_beads" = 10\n"run.transient_periods" = 5\n"run.periods" = 5\n'
            '"run.steady" = false\n'
            '\n[[axis]]\nkey = "drive.Omega"\nvalues = [0.5, 1.0]\n' + verdict)  # fmt: skip


def beadcol(*args, cwd=REPO) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(TESTS), env.get("PYTHONPATH")]))
    return subprocess.run([sys.executable, "-m", "beadcol", *map(str, args)], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=600)  # fmt: skip


@pytest.fixture(scope="module")
def planted_folder(tmp_path_factory) -> Path:
    """The planted campaign swept once (module:Class engines named in the campaign file)."""
    root = tmp_path_factory.mktemp("planted")
    (root / "planted.toml").write_text(campaign_text("planted", PLANTED))
    done = beadcol("sweep", root / "planted.toml", "--out", root / "out", "--workers", "1")
    assert done.returncode == 0, done.stderr
    return root


def test_planted_disagreements_fail_the_report(planted_folder):
    out = planted_folder / "out"
    done = beadcol("report", out)
    assert done.returncode == 1, done.stdout + done.stderr
    last = done.stdout.strip().splitlines()[-1]
    assert last.startswith("FAIL: 6 of 9 gating comparisons outside tolerance"), last
    summary = json.loads((out / "summary.json").read_text())
    jsonschema.validate(summary, SCHEMA)
    assert summary["verdict"] == "fail"
    assert summary["counts"]["gating_failed"] == 6  # three round-off pairs, two cases
    assert summary["classes"]["round-off"]["gating_failed"] == 6
    # against the linear response: steady at Omega = 0.5 (gates, passes), not at 1.0
    assert summary["classes"]["linear response"]["gating"] == 3
    assert summary["classes"]["linear response"]["gating_failed"] == 0
    pairs = {(p["engine_a"], p["engine_b"]): p for p in summary["pairs"]}
    modulus = pairs["native", "planted-modulus"]["worst"]
    assert math.isclose(modulus["relative_difference"], -1e-7, rel_tol=1e-6)
    assert modulus["scaled_error"] > 10  # the round-off tolerance is about 1e-9 here
    phase = pairs["native", "planted-phase"]["worst"]
    assert math.isclose(phase["phase_difference_rad"], -1e-5, rel_tol=1e-6)
    assert phase["scaled_error"] < 1 < phase["phase_scaled_error"]

    xml = JUnitXml.fromfile(str(out / "junit.xml"))
    failed, skipped = set(), set()
    for suite in xml:
        for case in suite:
            kinds = {type(r) for r in case.result}
            if Failure in kinds:
                failed.add(suite.name)
            if Skipped in kinds:
                skipped.add(suite.name)
    assert failed == {"native vs planted-modulus (round-off)",
                      "native vs planted-phase (round-off)",
                      "planted-modulus vs planted-phase (round-off)"}  # fmt: skip
    assert all("linear" in name for name in skipped)
    assert len(skipped) == 3
    assert xml.tests == 12
    assert xml.failures == 6
    assert xml.skipped == 3


def test_a_verdict_section_changes_what_gates(planted_folder, tmp_path):
    out = tmp_path / "out"
    shutil.copytree(planted_folder / "out", out)
    text = campaign_text("planted", PLANTED, '\n[verdict]\ngating = ["truncation"]\n')
    (out / "campaign.toml").write_text(text)
    done = beadcol("report", out)
    assert done.returncode == 0, done.stderr
    assert "PASS: no gating comparison" in done.stdout
    table = (out / "agreement.csv").read_text()
    assert "informs: the campaign gates truncation" in table


def test_native_and_its_predictor_pass(tmp_path):
    (tmp_path / "twins.toml").write_text(campaign_text("twins", ["native", "native-predictor"]))
    done = beadcol("sweep", tmp_path / "twins.toml", "--out", tmp_path / "out")
    assert done.returncode == 0, done.stderr
    done = beadcol("report", tmp_path / "out")
    assert done.returncode == 0, done.stdout + done.stderr
    assert "PASS: 2 of 2 gating comparisons within tolerance" in done.stdout
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    jsonschema.validate(summary, SCHEMA)
    assert summary["verdict"] == "pass"
    xml = JUnitXml.fromfile(str(tmp_path / "out" / "junit.xml"))
    assert xml.tests == 2
    assert xml.failures == 0


@pytest.mark.skipif(not (REPO / ".venv/bin/beadcol").exists() or not shutil.which("make"),
                    reason="make validate needs the project's .venv (make setup)")  # fmt: skip
def test_make_validate_fails_on_a_gating_failure(planted_folder, tmp_path):
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(TESTS), env.get("PYTHONPATH")]))
    out = tmp_path / "out"
    shutil.copytree(planted_folder / "out", out)  # resumed: nothing to run again
    done = subprocess.run(
        ["make", "-C", str(REPO), "-o", ".venv/bin/beadcol", "validate",
         f"CAMPAIGN={planted_folder / 'planted.toml'}", f"OUT={out}"],
        env=env, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert done.returncode != 0
    assert "FAIL: 6 of 9 gating comparisons" in done.stdout


def _row(engine, r, phase, **kw):
    return {"scene_id": "x", "engine": engine, "status": "ok", "reciprocal_response": r,
            "response_phase": phase, "response_spread": 0.0, "amplitude": 1e-4,
            "top_height": 50.0, "model": "discrete", "scheme": "velocity-verlet-lammps",
            **kw}  # fmt: skip


def test_roundoff_tolerance_follows_height_and_amplitude():
    a, b = _row("native", 0.6, -0.1), _row("lammps", 0.6 * (1 + 1e-9), -0.1)
    entry = pair_agreement(a, b)
    assert entry["relation"] == "round-off"
    assert entry["gates"]
    assert math.isclose(entry["tolerance_rtol"], ROUNDOFF_SAFETY * EPS * 50 / 1e-4)
    assert 1e-9 < entry["tolerance_rtol"] < 2e-9
    assert entry["passed"]
    far = pair_agreement(_row("native", 0.6, -0.1), _row("lammps", 0.6 * (1 + 1e-8), -0.1))
    assert not far["passed"]
    assert far["modulus_passed"] is False
    # a low amplitude: the same heights carry a larger relative round-off
    low = pair_agreement(_row("native", 0.6, 0, amplitude=1e-8), _row("lammps", 0.6, 1e-7,
                                                                    amplitude=1e-8))  # fmt: skip
    assert low["tolerance_rtol"] == pytest.approx(1e4 * entry["tolerance_rtol"])
    assert low["phase_passed"]


def test_references_gate_only_in_their_regime():
    td = dict(linear_strain=1e-5, linear_force_ratio=1e-5, separated=False)
    lin = _row("linear", 0.6, -0.1, model="linear", scheme="")
    inside = pair_agreement(_row("native", 0.6, -0.1, **td), lin)
    assert inside["gates"], inside["gate_reason"]
    strained = pair_agreement(_row("native", 0.6, -0.1, **(td | {"linear_strain": 0.05})), lin)
    assert not strained["gates"]
    assert "strain 0.05 > 0.01" in strained["gate_reason"]
    unsteady = pair_agreement(_row("native", 0.6, -0.1, **td, response_spread=0.01), lin)
    assert not unsteady["gates"]
    assert "not steady" in unsteady["gate_reason"]
    separated = pair_agreement(_row("native", 0.6, -0.1, **(td | {"separated": True})), lin)
    assert "separated" in separated["gate_reason"]


def test_verdict_gating_is_validated(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text(campaign_text("c", ["native"], '\n[verdict]\ngating = ["roundoff"]\n'))
    with pytest.raises(InputError, match=r"c.toml: verdict.gating: must be a list of classes"):
        load_campaign(path)
    path.write_text(campaign_text("c", ["native"], "\n[verdict]\ngate = []\n"))
    with pytest.raises(InputError, match=r"verdict.gate: unknown key"):
        load_campaign(path)

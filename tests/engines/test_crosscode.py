"""The shipped cross-code campaigns: every code on scenes every code of the campaign expresses.

``crosscode`` (a wall drive: every code but ESyS) and ``crosscode_bead`` (a driven bead:
every code but KRATOS and Yade, with ESyS). The full campaigns (60 and 48 cases; crosscode 20
minutes on two cores) are in the README; here: that every case is a scene each engine can
express (none would be a failed row of a law it lacks), and that at one frequency, shortened,
each external code meets its native twin to round-off (a pair the report gates as such).
"""

from __future__ import annotations

import dataclasses

import pytest
from conftest import CODES

from beadcol.harness.campaigns.campaign import load_campaign, verdict_gating
from beadcol.harness.engines import get, run_engine, scene_from_dict
from beadcol.harness.report.agreement import gate, pair_relation
from beadcol.harness.shipped import locate

NAMES = ("crosscode", "crosscode_bead")
CAMPAIGNS = {name: load_campaign(locate("campaign", name)[0]) for name in NAMES}
TWINS = {"lammps": "native", "liggghts": "native-secant", "yade": "native-euler",
         "kratos": "native-ahead", "esys": "native-ahead"}  # fmt: skip


def _case(code: str) -> tuple[str, object]:
    """Return (campaign name, the first case of the code) from the first campaign running it."""
    name = next(n for n in NAMES if code in CAMPAIGNS[n].engines)
    return name, next(c for c in CAMPAIGNS[name].cases if c.engine == code)


@pytest.mark.parametrize("name", NAMES)
def test_every_engine_expresses_every_case(name):
    campaign = CAMPAIGNS[name]
    assert "round-off" in verdict_gating(locate("campaign", name)[0])
    for case in campaign.cases:
        scene = scene_from_dict(case.scene, name)
        assert get(case.engine).lacks(scene) == "", (case.label, case.engine)


def test_every_code_and_its_twin_are_in_a_campaign():
    for code, twin in TWINS.items():
        assert any({code, twin} <= set(c.engines) for c in CAMPAIGNS.values()), code
    assert "esys" in CAMPAIGNS["crosscode_bead"].engines


@pytest.mark.parametrize("code", [pytest.param(c, marks=pytest.mark.code(c)) if c in CODES
                                  else c for c in TWINS])  # fmt: skip
def test_each_code_meets_its_twin_on_a_case(tmp_path, code):
    name, case = _case(code)
    scene = scene_from_dict(case.scene, name)
    scene = dataclasses.replace(scene, run=dataclasses.replace(scene.run, transient_periods=2,
                                                               periods=2))  # fmt: skip
    row, _ = run_engine(code, scene, tmp_path)
    twin, _ = run_engine(TWINS[code], scene, tmp_path)
    assert row["status"] == twin["status"] == "ok", row["message"]
    assert row["scheme"] == twin["scheme"]
    assert pair_relation(row, twin) == "round-off"  # the report's class of the pair ...
    assert gate(row, twin)[0]  # ... which gates
    assert abs(row["reciprocal_response"] / twin["reciprocal_response"] - 1) < 1e-9

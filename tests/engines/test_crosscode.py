"""The shipped cross-code campaign: every code on scenes every code expresses.

The full campaign (60 cases, 20 minutes on two cores) is in the README; here: that every
case is a scene each engine can express (none would be a failed row of a law it lacks), and
that at one frequency, shortened, each external code meets its native twin to round-off.
"""

from __future__ import annotations

import dataclasses

import pytest
from conftest import CODES

from beadcol.harness.campaigns.campaign import load_campaign
from beadcol.harness.engines import get, run_engine, scene_from_dict
from beadcol.harness.shipped import locate

CAMPAIGN = load_campaign(locate("campaign", "crosscode")[0])
TWINS = {"lammps": "native", "liggghts": "native-secant", "yade": "native-euler",
         "kratos": "native-ahead"}  # fmt: skip


def test_every_engine_expresses_every_case():
    assert set(TWINS) | set(TWINS.values()) <= set(CAMPAIGN.engines)
    for case in CAMPAIGN.cases:
        scene = scene_from_dict(case.scene, "crosscode")
        assert get(case.engine).lacks(scene) == "", (case.label, case.engine)


@pytest.mark.parametrize("code", [pytest.param(c, marks=pytest.mark.code(c)) if c in CODES
                                  else c for c in TWINS])  # fmt: skip
def test_each_code_meets_its_twin_on_a_case(tmp_path, code):
    case = next(c for c in CAMPAIGN.cases if c.engine == code)
    scene = scene_from_dict(case.scene, "crosscode")
    scene = dataclasses.replace(scene, run=dataclasses.replace(scene.run, transient_periods=2,
                                                               periods=2))  # fmt: skip
    row, _ = run_engine(code, scene, tmp_path)
    twin, _ = run_engine(TWINS[code], scene, tmp_path)
    assert row["status"] == twin["status"] == "ok", row["message"]
    assert row["scheme"] == twin["scheme"]
    assert abs(row["reciprocal_response"] / twin["reciprocal_response"] - 1) < 1e-9

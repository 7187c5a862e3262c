"""LIGGGHTS-PUBLIC against its native twin, per law it expresses, both drives, clipped or not.

The wall is a mesh moved by its secant velocity (twin ``native-secant``); the driven bead
moves as in LAMMPS (twin ``native``). Goal: 1e-9 relative in R^-1 and 1e-6 A0 in the top
bead's trajectory; a 1 % change of a coefficient must fail it. On a machine without
``liggghts`` these tests are skipped with the reason; in CI (CI set) it is required.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from test_laws_lammps import scene

from beadcol.harness.engines import run_engine
from beadcol.harness.engines.liggghts.engine import LiggghtsEngine

pytestmark = pytest.mark.code("liggghts")

EXPRESSED = [("hertz", d) for d in ("none", "viscoelastic", "tsuji", "restitution")] + [
    ("hooke", d) for d in ("none", "velocity", "mass_velocity", "tsuji", "restitution")
]
TWIN = {"wall": "native-secant", "bead": "native"}


def pair(sc, tmp_path, twin=None):
    """Rows of LIGGGHTS and its twin, and their largest trajectory difference over A0."""
    code, z_code = run_engine("liggghts", sc, tmp_path)
    native, z_native = run_engine(twin or TWIN[sc.drive.kind], sc, tmp_path)
    assert code["status"] == "ok", code["message"]
    assert native["status"] == "ok", native["message"]
    assert (code["scheme"] == native["scheme"]) == (twin is None)
    return code, native, np.max(np.abs(z_code - z_native)) / sc.drive.amplitude


def relative(a, b):
    return abs(a["reciprocal_response"] / b["reciprocal_response"] - 1.0)


@pytest.mark.parametrize("clip", [False, True])
@pytest.mark.parametrize("kind", ["bead", "wall"])
@pytest.mark.parametrize(("law", "damping"), EXPRESSED)
def test_liggghts_matches_its_twin(tmp_path, law, damping, kind, clip):
    sc = scene(law, damping, kind, clip, strong=clip)
    code, native, trajectory = pair(sc, tmp_path)
    assert code["engine_version"] == LiggghtsEngine.version() == "3.8.0"
    assert native["separated"] == code["separated"] == clip  # the strong drive opens it
    assert relative(code, native) <= 1e-9
    assert trajectory <= 1e-6


@pytest.mark.parametrize("coefficient", ["k_pair", "k_wall", "c_pair", "c_wall"])
@pytest.mark.parametrize(("law", "damping"), [("hertz", "viscoelastic"), ("hertz", "restitution"),
                                              ("hooke", "mass_velocity")])  # fmt: skip
def test_a_one_percent_change_fails_the_twin(tmp_path, law, damping, coefficient):
    """The strong drive (the top contact opens, so damping matters) against the twin with one
    coefficient of the law 1 % off: R^-1 moves by more than 100 times the tolerance."""
    sc = scene(law, damping, "wall", clip=True, strong=True)
    code, _, _ = pair(sc, tmp_path)
    law_of = sc.column.contact_law
    changed_law = dataclasses.replace(law_of, **{coefficient: 1.01 * getattr(law_of, coefficient)})
    changed = dataclasses.replace(sc, column=dataclasses.replace(sc.column, law=changed_law))
    native, _ = run_engine("native-secant", changed, tmp_path)
    assert relative(code, native) > 100 * 1e-9


@pytest.mark.parametrize(("damping", "strong", "low", "high"), [
    ("viscoelastic", False, 1e-8, 1e-6),  # measured 1.1e-7
    ("restitution", True, 1e-3, 3e-3),  # measured 1.4e-3: above the truncation tolerance
])  # fmt: skip
def test_the_wall_variants_differ_by_truncation(tmp_path, damping, strong, low, high):
    """native (exact wall velocity) and LIGGGHTS (secant wall velocity) differ by far more
    than round-off: little on a weak drive, beyond the truncation tolerance 1e-3 at the
    automatic step where the top contact opens and the wall's velocity enters every impact."""
    sc = scene("hertz", damping, "wall", clip=strong, strong=strong)
    code, native, _ = pair(sc, tmp_path, twin="native")
    assert code["scheme"] != native["scheme"]
    assert low < relative(code, native) < high


@pytest.mark.parametrize(("law", "damping"), [("hertz", "velocity"), ("hertz", "mass_velocity"),
                                              ("hooke", "viscoelastic")])  # fmt: skip
def test_a_law_liggghts_lacks_is_a_failed_row(tmp_path, law, damping):
    row, _ = run_engine("liggghts", scene(law, damping, "wall"), tmp_path)
    assert row["status"] == "failed"
    assert row["message"].startswith("LIGGGHTS expresses Hertz with")
    assert f"not {law}/{damping}" in row["message"]


def test_liggghts_against_the_linear_response(tmp_path):
    """At 1 % of the top overlap, LIGGGHTS meets the exact discrete linear response within
    the truncation its scheme has at the harness' step."""
    sc = scene("hertz", "viscoelastic", "wall")
    code, _ = run_engine("liggghts", sc, tmp_path)
    lin, _ = run_engine("linear", sc, tmp_path)
    assert relative(code, lin) < 1e-3


def test_time_out_is_a_failed_row(tmp_path):
    sc = scene("hertz", "viscoelastic", "wall")
    sc = dataclasses.replace(sc, run=dataclasses.replace(sc.run, periods=1e4))

    class Impatient(LiggghtsEngine):
        name = "liggghts-impatient"
        timeout_s = 0.5

    row, _ = run_engine(Impatient, sc, tmp_path)
    assert row["status"] == "failed"
    assert "timed out after" in row["message"]


def test_hard_glass_beads_need_and_get_hard_particles(tmp_path):
    """E = 63 GPa: LIGGGHTS refuses Young's moduli above 1e9 Pa unless ``hard_particles yes``
    (the deck says it); the agreement is then limited by LIGGGHTS' absolute heights."""
    sc = scene("hertz", "restitution", "wall", young=6.3e10)
    code, native, _ = pair(sc, tmp_path)
    assert (
        "hard_particles  yes" in (tmp_path / f"liggghts_{sc.scene_id}" / "in.liggghts").read_text()
    )
    assert relative(code, native) < 1e-6


def test_undamped_restitution_is_one_not_a_damping_error():
    """981d7bc: e = 1 said 'cannot damp this much (beta = -0 >= 1)'."""
    from beadcol.harness.engines.liggghts.inputs import _restitution_for

    assert _restitution_for(0.0, 1e6, 1e-3) == 1.0
    with pytest.raises(ValueError, match="negative damping"):
        _restitution_for(-1.0, 1e6, 1e-3)
    with pytest.raises(ValueError, match="cannot damp this much"):
        _restitution_for(1e9, 1e6, 1e-3)

"""Every contact law LAMMPS expresses in a 1D column, native against LAMMPS to round-off.

pair_style granular with hertz and hooke and each damping model (velocity, mass_velocity,
viscoelastic, tsuji, coeff_restitution), with and without limit_damping, both drives; the
classic gran/hooke, gran/hooke/history and gran/hertz/history where they express the law.
Goal: 1e-9 relative in R^-1 and 1e-6 A0 in the top-bead trajectory; a 1 % change of the
restitution coefficient must move R^-1 by more than 100 times that tolerance.
"""

from __future__ import annotations

import numpy as np
import pytest

from beadcol.harness.engines import run_engine, scene_from_dict
from beadcol.reference_solver import linear

# soft beads (R = 1 mm): rest overlaps of 1e-6 to 1e-4 m, first resonance 10 to 100 Hz
HERTZ = {"law": "hertz", "young": 1e7, "poisson": 0.3}
HOOKE = {"law": "hooke", "k_n": 10.0}
DAMPINGS = {  # damping model -> its parameter: damping ratios of a few percent
    "none": {},
    "viscoelastic": {"gamma_n": 1e5},
    "velocity": {"eta_n": 5e-5},
    "mass_velocity": {"gamma_n": 10.0},
    "tsuji": {"restitution": 0.7},
    "restitution": {"restitution": 0.7},
}
CASES = [(law, damping) for law in ("hertz", "hooke") for damping in DAMPINGS]


def scene(law, damping, kind="bead", clip=False, style="granular", strong=False, **contact):
    """A 10-bead column driven at 0.4 of its first resonance, with an amplitude of 1 % of the
    top contact's rest overlap (strong: at twice the resonance and Gamma = 2.5)."""
    data = {
        "column": {"n_beads": 10, "radius": 1e-3, "density": 2500.0, "clip_attractive": clip},
        "contact": (HERTZ if law == "hertz" else HOOKE) | {"damping": damping}
        | DAMPINGS[damping] | contact,
        "drive": {"kind": kind, "omega": 1.0, "amplitude": 1e-9},
        "run": {"transient_periods": 2, "periods": 4, "steady": False},
        "measure": {"trajectory": True}, "lammps": {"pair_style": style},
    }  # fmt: skip
    col = scene_from_dict(data).column
    first = linear.eigenfrequencies(col, kind, 1)[0]
    if strong:  # at twice the first resonance and Gamma = 2.5: the top contact opens
        data["drive"]["omega"] = 2.0 * first
        data["drive"]["amplitude"] = 2.5 * col.gravity / data["drive"]["omega"] ** 2
    else:
        data["drive"]["omega"] = 0.4 * first
        data["drive"]["amplitude"] = 0.01 * col.rest_overlaps(kind)[-1]
    return scene_from_dict(data)


def both(sc, tmp_path):
    native, z_native = run_engine("native", sc, tmp_path)
    lammps, z_lammps = run_engine("lammps", sc, tmp_path)
    assert native["status"] == "ok", native["message"]
    assert lammps["status"] == "ok", lammps["message"]
    return native, lammps, np.max(np.abs(z_native - z_lammps)) / sc.drive.amplitude


@pytest.mark.parametrize("clip", [False, True])
@pytest.mark.parametrize("kind", ["bead", "wall"])
@pytest.mark.parametrize(("law", "damping"), CASES)
def test_native_matches_lammps(tmp_path, law, damping, kind, clip):
    sc = scene(law, damping, kind, clip, strong=clip)
    native, lammps, trajectory = both(sc, tmp_path)
    assert native["contact_law"] == f"{law}/{damping}"
    assert native["separated"] == clip  # the strong drive opens the top contact
    rel = abs(native["reciprocal_response"] / lammps["reciprocal_response"] - 1.0)
    assert rel <= 1e-9
    assert trajectory <= 1e-6


@pytest.mark.parametrize(("style", "law", "damping"), [
    ("gran/hooke", "hooke", "mass_velocity"), ("gran/hooke/history", "hooke", "mass_velocity"),
    ("gran/hooke", "hooke", "none"), ("gran/hertz/history", "hertz", "viscoelastic"),
])  # fmt: skip
@pytest.mark.parametrize("kind", ["bead", "wall"])
def test_classic_styles(tmp_path, style, law, damping, kind):
    native, lammps, trajectory = both(scene(law, damping, kind, style=style), tmp_path)
    assert abs(native["reciprocal_response"] / lammps["reciprocal_response"] - 1.0) <= 1e-9
    assert trajectory <= 1e-6


def test_a_classic_style_refuses_a_law_it_lacks(tmp_path):
    row, _ = run_engine("lammps", scene("hertz", "tsuji", style="gran/hertz/history"), tmp_path)
    assert row["status"] == "failed"
    assert "gran/hertz/history expresses only the hertz law" in row["message"]


@pytest.mark.parametrize("damping", ["tsuji", "restitution"])
def test_a_one_percent_change_of_the_restitution_is_seen(tmp_path, damping):
    a, _ = run_engine("lammps", scene("hertz", damping, strong=True, clip=True), tmp_path)
    b, _ = run_engine("native", scene("hertz", damping, strong=True, clip=True,
                                      restitution=0.707), tmp_path)  # fmt: skip
    assert abs(a["reciprocal_response"] / b["reciprocal_response"] - 1.0) > 1e2 * 1e-9

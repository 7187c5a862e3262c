"""Single impacts (Chung & Ooi 2011, tests 1 and 2): the collision study against analytic
values, and native against LAMMPS, on every law (``beadcol bench --only collisions``).

Tolerances at 400 steps per contact time and why:
- elastic Hertz (closed forms): e to 1e-7, contact time, largest overlap and force to 1e-5
  (velocity Verlet's O(dt^2) error);
- the linear spring-dashpot (exact solution): e to 1e-5 unclipped; clipped 5e-4, since the
  force's zero falls between steps (an O(dt) error); contact time 1e-4, force 1e-3 (the
  exact force is sampled at 4001 points);
- clipped viscoelastic Hertz: e to 1e-5 of the Mueller-Poeschel Pade form (whose own
  accuracy is about 1e-5 at these damping values);
- restitution-based Hertz (LAMMPS coeff_restitution, LIGGGHTS model hertz): the input e to
  1e-4 unclipped; clipped it gives e + 0.0021 (the clipped tail), speed-independent;
- Tsuji's damping (LAMMPS 22Jul2025, without the later sqrt(2)): 0.928 for the input 0.9;
- native against LAMMPS (same law, same scheme): every quantity to 1e-9 relative.
"""

from __future__ import annotations

import pandas as pd
import pytest

from beadcol.studies.collisions import run_collisions


@pytest.fixture(scope="module")
def table(tmp_path_factory) -> pd.DataFrame:
    frame = run_collisions(tmp_path_factory.mktemp("collisions"), quick=True)
    assert set(frame.status) == {"ok"}, frame.message.unique()
    return frame


def rows(table, law, clipped, engine="native"):
    out = table[(table.law == law) & (table.clipped == clipped) & (table.engine == engine)]
    assert len(out) == 4  # two setups, two speeds
    return out


def test_elastic_hertz_against_the_closed_forms(table):
    for clipped in (False, True):
        r = rows(table, "hertz", clipped)
        assert r.error_restitution.abs().max() < 1e-7
        for quantity in ("contact_time", "max_overlap", "max_force"):
            assert r[f"error_{quantity}"].abs().max() < 1e-5


@pytest.mark.parametrize(("law", "clipped", "tolerance"), [
    ("hooke", False, 1e-5), ("hooke", True, 5e-4),
    ("hooke_restitution", False, 1e-4), ("hooke_restitution", True, 5e-4),
])  # fmt: skip
def test_spring_dashpot_against_the_exact_solution(table, law, clipped, tolerance):
    r = rows(table, law, clipped)
    assert r.error_restitution.abs().max() < tolerance
    assert r.error_contact_time.abs().max() < 2e-4
    assert r.error_max_force.abs().max() < 1e-3


def test_clipped_viscoelastic_hertz_against_the_pade_form(table):
    assert rows(table, "viscoelastic", True).error_restitution.abs().max() < 1e-5


def test_restitution_laws_against_their_input(table):
    unclipped, clipped = rows(table, "restitution", False), rows(table, "restitution", True)
    assert unclipped.error_restitution.abs().max() < 1e-4
    assert (clipped.restitution - 0.9).between(0.0015, 0.0025).all()
    assert clipped.restitution.max() - clipped.restitution.min() < 1e-9  # no speed dependence
    assert rows(table, "tsuji", False).restitution.between(0.92, 0.94).all()


def test_native_equals_lammps(table):
    native = table[table.engine == "native"].reset_index(drop=True)
    lammps = table[table.engine == "lammps"].reset_index(drop=True)
    for quantity in ("restitution", "contact_time", "max_overlap", "max_force"):
        assert ((native[quantity] / lammps[quantity] - 1).abs() < 1e-9).all(), quantity

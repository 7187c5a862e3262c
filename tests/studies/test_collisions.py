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
  1e-4 unclipped at the step; clipped, e + 0.0021 (0.902026 converged), speed-independent;
- Tsuji's damping (LAMMPS 22Jul2025, without the later sqrt(2)): 0.928 for the input 0.9;
- native against LAMMPS (same law, same scheme): every quantity to 1e-9 relative.

The law apart from the scheme (e_law: native at 400 to 25600 steps per contact, extrapolated
to dt = 0): against an independent integration of the same ODE, m xi'' = -(k xi^p + c xi^q
dxi/dt), clipped or not, by scipy's DOP853 at rtol 1e-12 (written here, not in the package),
every law to 1e-9; restitution Hertz e = 0.9: e_law within 1e-9 of 0.9 unclipped and of
DOP853's 0.902026 clipped; the scheme's error at 400 steps per contact, e(400) - e_law,
2.3e-5 (unclipped) and 4.3e-5 (clipped). The Pade form within 2e-8 of DOP853 here.
"""

from __future__ import annotations

import math

import pandas as pd
import pytest
from scipy.integrate import solve_ivp

from beadcol.harness.studies import STUDIES
from beadcol.harness.studies.impacts import law_column
from beadcol.reference_solver import collision


@pytest.fixture(scope="module")
def table(tmp_path_factory) -> pd.DataFrame:
    frame = (
        STUDIES["collisions"]
        .run(tmp_path_factory.mktemp("collisions"), quick=True)
        .tables["collisions"]
    )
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


# --- the law apart from the scheme ---------------------------------------------------------


def dop853_restitution(column, setup: str, speed: float) -> float:
    """Return e of m xi'' = -F, F = k xi^p + c xi^q dxi/dt (clipped: max(F, 0)), by DOP853.

    From xi = 0 at the speed until the contact opens (xi = 0), or, clipped, until F reaches
    zero: after it the flight is free (F = xi^q (k xi^(p-q) + c dxi/dt) stays negative as xi
    shrinks at a constant rate), so the speed then is the exit speed.
    """
    law = column.contact_law
    k, c, m, _ = collision.effective(column, setup)
    p, q = law.exponent, law.damping_exponent

    def force(xi, rate):
        xi = max(xi, 0.0)
        return k * xi**p + (c * xi**q * rate if q is not None else 0.0)

    def rhs(t, y):
        f = force(y[0], y[1])
        return [y[1], -(max(f, 0.0) if column.clip_attractive else f) / m]

    def opened(t, y):
        return y[0]

    def force_zero(t, y):
        return force(y[0], y[1])

    opened.terminal = force_zero.terminal = True
    opened.direction = force_zero.direction = -1
    events = [opened] + ([force_zero] if column.clip_attractive and q is not None else [])
    t_end = 10.0 * collision.elastic_contact_time(column, setup, speed)
    sol = solve_ivp(rhs, (0.0, t_end), [0.0, speed], method="DOP853", rtol=1e-12, atol=1e-30,
                    events=events)  # fmt: skip
    assert sol.status == 1, sol.message  # ended by an event
    return -sol.y[1, -1] / speed


@pytest.fixture(scope="module")
def dop853(table) -> pd.DataFrame:
    """The native rows of the table with DOP853's e of the same law, setup and speed."""
    settings = STUDIES["collisions"].settings()
    native = table[table.engine == "native"].copy()
    values = []
    for r in native.itertuples():
        column = law_column(settings, settings["law"][r.law], r.setup, r.clipped, "test")
        values.append(dop853_restitution(column, r.setup, r.speed))
    native["e_dop853"] = values
    return native


def test_the_law_of_every_law_against_dop853(dop853):
    gap = (dop853.e_law - dop853.e_dop853).abs()  # DOP853's own error: up to 2e-10 here
    assert gap.max() < 1e-9, dop853.loc[gap.idxmax(), ["law", "setup", "clipped", "speed"]]
    assert (dop853.e_law_error < 1e-8).all()


def test_the_error_estimate_covers_the_gap_to_the_closed_forms(table):
    exact = table[table.reference.isin(["closed form", "exact solution", "linear equivalent",
                                        "input e"])]  # fmt: skip
    assert len(exact) == 80  # all but viscoelastic
    gap = (exact.e_law - exact.e_reference).abs()
    assert gap.max() < 2e-11
    assert (gap <= exact.e_law_error + 1e-12).all()  # rounding in the closed forms


def test_restitution_hertz_gives_its_input_unclipped(table):
    r = rows(table, "restitution", False)
    assert (r.e_law - 0.9).abs().max() < 1e-9
    assert (r.e_law_error < 1e-9).all()
    assert set(r.reference) == {"input e"}
    assert set(r.verdict) == {"matches"}


def test_restitution_hertz_clipped_against_dop853(dop853):
    r = dop853[(dop853.law == "restitution") & dop853.clipped]
    assert len(r) == 4
    assert (r.e_dop853 - 0.902026).abs().max() < 1e-6  # clipping: less energy lost
    assert (r.e_law - r.e_dop853).abs().max() < 1e-9
    assert (r.e_reference - r.e_dop853).abs().max() < 1e-10  # the linear equivalent
    assert set(r.verdict) == {"matches"}


def test_the_scheme_error_at_400_steps_per_contact(table):
    for clipped, (low, high) in ((False, (2.2e-5, 2.5e-5)), (True, (4.1e-5, 4.5e-5))):
        r = table[(table.law == "restitution") & (table.clipped == clipped)]
        assert len(r) == 8  # both engines, two setups, two speeds
        assert (r.steps_per_contact == 400).all()
        assert r.scheme_error.between(low, high).all()
        assert ((r.e_at_step - r.e_law - r.scheme_error).abs() < 1e-15).all()
        assert (r.e_at_step == r.restitution).all()


def test_the_verdicts(table):
    unreferenced = (table.law == "viscoelastic") & ~table.clipped
    assert set(table[unreferenced].verdict) == {"no reference"}
    assert set(table[~unreferenced].verdict) == {"matches"}
    tsuji = rows(table, "tsuji", False)  # Tsuji's law is not its input: the gap reported
    assert tsuji.input_gap.between(0.028, 0.029).all()


def test_the_pade_form_against_dop853(dop853):
    r = dop853[(dop853.law == "viscoelastic") & dop853.clipped]
    assert (r.e_reference - r.e_dop853).abs().max() < 2e-8  # the tolerance of its verdict


def test_richardson_with_the_observed_order_stops_short():
    """Restitution Hertz: dt and dt^1.25 of opposite signs; the observed order misleads."""
    settings = STUDIES["collisions"].settings()
    column = law_column(settings, settings["law"]["restitution"], "wall", False, "test")
    law_e = collision.law_restitution(column, "wall", 0.1, (400, 800, 1600, 3200, 6400), 3)
    h = [1.0 / n for n in law_e.steps]
    p = collision.observed_order(h, law_e.values)
    assert 1.3 < p < 1.5
    e2, e3 = law_e.values[-2:]
    observed = e3 - (e2 - e3) * h[-1] ** p / (h[-2] ** p - h[-1] ** p)
    assert abs(observed - 0.9) > 1e-8
    assert abs(law_e.value - 0.9) < 3e-9
    assert law_e.exponents == (1.0, 1.25, 2.0)
    nominal = (400, 800, 1600, 3200, 6400)  # each level's step moved by under a step
    assert all(math.isclose(n, m, rel_tol=2e-3) for n, m in zip(law_e.steps, nominal, strict=True))

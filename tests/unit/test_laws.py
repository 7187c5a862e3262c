"""The contact laws of the native solver: Hertz and Hooke, each damping exponent.

Each law against the plain-numpy twin (``tests/naive.py``, which writes the law out as
F = k xi^p + c xi^q dxi/dt) through a moderate drive and through impacts, and against the
exact discrete linear response of the same column at small amplitude; the rest state holds
still to the last digits; a 1 % change of a coefficient is seen.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from naive import naive_run

from beadcol.reference_solver import linear, theory
from beadcol.reference_solver.params import Column, ContactLaw, Drive
from beadcol.reference_solver.solver import Run, simulate, time_step

RADIUS, DENSITY, G = 1e-3, 2500.0, 9.81  # glass beads (m, kg/m^3, m/s^2)
MASS = 4.0 / 3.0 * math.pi * RADIUS**3 * DENSITY
HERTZ_K = 4.0 / 3.0 * 3.3e9 * math.sqrt(RADIUS / 2)  # E* = 3.3 GPa (N/m^1.5)
HOOKE_K = 2e4  # N/m
# name -> (elastic, q, damping coefficient of pairs): damping ratios of a few percent
LAWS = {
    "hertz": ("hertz", None, 0.0),
    "hertz-quarter": ("hertz", 0.25, 4.0 * math.sqrt(MASS * HERTZ_K)),
    "hertz-dashpot": ("hertz", 0.0, 0.05 * math.sqrt(MASS * 1.5 * HERTZ_K * 1e-3)),
    "hooke": ("hooke", None, 0.0),
    "hooke-dashpot": ("hooke", 0.0, 0.1 * math.sqrt(MASS * HOOKE_K)),
    "hooke-sqrt": ("hooke", 0.5, 3.0 * math.sqrt(MASS * HOOKE_K) / math.sqrt(1e-6)),
}


def column(name: str, n: int = 8, clip: bool = False, scale: float = 1.0) -> Column:
    elastic, q, c = LAWS[name]
    k = HERTZ_K if elastic == "hertz" else HOOKE_K
    wall = math.sqrt(2.0) if elastic == "hertz" else 1.0  # the wall contact as one of R* = R
    law = ContactLaw(elastic, k * scale, k * wall * scale, q, c, c * wall)
    return Column(n, RADIUS, DENSITY, 1.0, gravity=G, clip_attractive=clip, law=law)


def drive(col: Column, kind: str, Gamma: float) -> Drive:
    omega = 0.5 * linear.eigenfrequencies(col, kind, 1)[0]
    return Drive(kind, Gamma * G / omega**2, omega)


@pytest.mark.parametrize("kind", ["bead", "wall"])
@pytest.mark.parametrize("name", list(LAWS))
@pytest.mark.parametrize("Gamma", [0.3, 3.0])
def test_native_matches_the_naive_twin(name, kind, Gamma):
    col = column(name, clip=Gamma > 1)
    drv = drive(col, kind, Gamma)
    dt = time_step(col, drv, Run())[0]
    res = simulate(col, drv, Run(0.0, 1.0, dt, trajectory=True, response=False))
    nv = naive_run(col, drv, dt, res.steps)
    z = res.trajectory[: nv.u_top.size] - col.rest_heights(kind)[-1]
    scale = drv.amplitude + np.max(np.abs(nv.u_top))
    assert res.status == "ok", res.message
    assert np.max(np.abs(z - nv.u_top)) <= 1e-11 * scale + 4 * np.spacing(col.length)
    if Gamma > 1:  # the drive is strong enough to open the top contact
        assert np.any(nv.xi_top <= 0.0)


@pytest.mark.parametrize("kind", ["bead", "wall"])
@pytest.mark.parametrize("name", list(LAWS))
def test_small_amplitude_agrees_with_the_discrete_linear_response(name, kind):
    """Damped laws carry the scheme's first-order step error (damping from half-step
    velocities): it halves with dt, and the extrapolated value meets the linear response."""
    col = column(name)
    drv = drive(col, kind, 1e-4)
    exact = 1.0 / abs(linear.top_response(col, kind, np.array([drv.omega]))[0])
    if LAWS[name][1] is None:  # undamped: no first-order error; the start's free modes stay
        res = simulate(col, drv, Run(transient_periods=0.0, periods=40.0))
        assert res.status == "ok", res.message
        assert abs(res.reciprocal_response / exact - 1.0) <= 3e-3
        return
    dt = time_step(col, drv, Run())[0]
    coarse, fine = (simulate(col, drv, Run(60.0, 40.0, dt / f)).reciprocal_response / exact - 1
                    for f in (1, 2))  # fmt: skip
    assert 1.9 < coarse / fine < 2.1  # first order
    assert abs(2 * fine - coarse) <= 2e-6  # Richardson: the linear response, to 2e-6


@pytest.mark.parametrize("name", list(LAWS))
def test_the_rest_state_holds_still(name):
    col = column(name, n=20)
    drv = Drive("bead", 1e-300 * RADIUS, 100.0)
    res = simulate(col, drv, Run(0.0, 4.0, trajectory=True, response=False))
    drift = np.max(np.abs(res.trajectory - col.rest_heights("bead")[-1]))
    assert drift <= 4 * np.spacing(col.length)


@pytest.mark.parametrize("name", ["hertz-quarter", "hooke-dashpot"])
def test_a_one_percent_change_of_a_coefficient_is_seen(name):
    base, changed = column(name), column(name, scale=1.01)
    drv = drive(base, "bead", 1e-4)
    run = Run(transient_periods=60.0, periods=40.0)
    a, b = simulate(base, drv, run), simulate(changed, drv, run)
    assert abs(a.reciprocal_response / b.reciprocal_response - 1.0) > 1e-3


@pytest.mark.parametrize("cd", [0.0, 1e-4])
def test_hooke_discrete_response_converges_to_the_trigonometric_continuum(cd):
    """R^-1 = cos(Omega / sqrt(1 + i b Omega)): the discrete column's error falls as 1/N."""
    Omega = np.array([0.5, 1.0, 2.0])
    errors = []
    for n in (100, 400, 1600):
        law = ContactLaw("hooke", HOOKE_K, HOOKE_K, 0.0, cd, cd, "velocity")
        col = Column(n, RADIUS, DENSITY, 1.0, law=law)
        T = col.time_scale
        h = linear.top_response(col, "bead", Omega / T)
        exact = theory.hooke_reciprocal_response(Omega, cd / (HOOKE_K * T))
        errors.append(np.max(np.abs(np.abs(1 / h) / np.abs(exact) - 1)))
        assert np.max(np.abs(np.exp(1j * np.angle(h)) - np.exp(-1j * np.angle(exact)))) <= 2e-2 / n
    orders = np.log(np.array(errors[:-1]) / np.array(errors[1:])) / np.log(4.0)
    assert np.all(np.abs(orders - 1.0) < 0.05)
    assert errors[-1] < 2e-3


def test_the_law_table(tmp_path):
    """``beadcol bench --only laws --quick``: every law on LAMMPS to round-off, native to the
    linear response once extrapolated, the continuum approached as 1/N where it exists."""
    from beadcol.harness.studies import STUDIES

    table = STUDIES["laws"].run(tmp_path, quick=True).tables["laws"]
    assert len(table) == 11  # every law of data/studies/laws.toml, on the bead drive
    for variant in ("", "clipped_"):
        assert (table[f"lammps_{variant}status"] == "ok").all()
        assert table[f"lammps_{variant}relative_difference"].abs().max() < 1e-9
        assert table[f"lammps_{variant}trajectory_over_A0"].max() < 1e-6
    assert table.clipped_separated.all()  # the top contact opens
    classic = table.dropna(subset=["lammps_classic_status"])
    assert len(classic) == 4
    assert classic.lammps_classic_relative_difference.abs().max() < 1e-9
    assert table.linear_error_extrapolated.abs().max() < 1e-5
    assert (table.continuum == "closed form").sum() == 6  # the others: solved numerically
    assert table.continuum_order.between(0.95, 1.05).all()


@pytest.mark.parametrize("name", ["hertz", "hooke", "hooke-dashpot"])
def test_the_numerical_continuum_solution_meets_the_closed_forms(name):
    """The continuum equation integrated numerically (for laws without a closed form) gives
    the Bessel and trigonometric solutions where they exist, to 1e-9."""
    col = column(name, n=400, scale=400 / 8 if name.startswith("hooke") else 1.0)
    for Omega in (0.5, 1.0, 2.0):
        closed = complex(theory.continuum_reciprocal_response(col, Omega))
        numerical = theory.numerical_reciprocal_response(col, Omega / col.time_scale)
        assert abs(numerical / closed - 1.0) < 1e-9

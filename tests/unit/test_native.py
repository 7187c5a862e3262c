"""The native column solver (beadcol.reference_solver.solver) against an independent numpy twin.

* Trajectories: the numba kernel and ``tests/naive.py`` integrate the same equations with the
  same velocity-Verlet sequence (LAMMPS' order), so their top-bead trajectories, final states,
  responses and separation times must agree to round-off.
* Contact anchors (the Hertz impact's closed forms) on a single bead hitting the immovable
  driver without gravity: energy error of order dt^2, elastic rebound, the Mueller-Poeschel
  restitution of clipped viscoelastic collisions and the lower restitution of the unclipped
  law.
* Memory: a response-only run stores nothing per step.

Scenes: glass beads (R = 1 mm, 2500 kg/m^3), mu = 1e10 Pa, driven at 200 Hz with the
automatic time step (t_c / 100 at the drive's largest impact speed).
"""

from __future__ import annotations

import math
import tracemalloc
from dataclasses import dataclass

import numpy as np
import pytest
from naive import naive_response, naive_run
from scipy.optimize import brentq

from beadcol.reference_solver import kernels
from beadcol.reference_solver.collision import pade_restitution
from beadcol.reference_solver.params import Column, Drive
from beadcol.reference_solver.solver import (
    HERTZ_TIME,
    ColumnState,
    Run,
    impact_speed,
    simulate,
    time_step,
)

RADIUS = 1e-3  # m
DENSITY = 2500.0  # kg/m^3
MU = 1e10  # Pa
FREQUENCY = 200.0  # Hz
OMEGA = 2.0 * math.pi * FREQUENCY
G = 9.81
V_REF = 0.1  # m/s, impact speed at which the column's damping gives restitution 0.9
EPS_REF = 0.9

# Native vs naive: max |u_N native - u_N naive| <= TRAJ_TOL (A0 + max |u_N|). Measured:
# <= 5e-15 at Gamma = 0.5 (bitwise equal in most undriven-ramp cases), <= 4.3e-14 through
# impacts at Gamma = 3; final displacements <= 1.2e-13. The absolute heights of simulate()
# add the rounding of the top bead's rest height (3.5e-18 m for N = 30), allowed separately.
# Final half-step velocities: <= 2.3e-12 of (A0 w + max |v|) through damped impacts (the
# sqrt(xi) damping amplifies round-off at every impact), hence a looser V_TOL.
TRAJ_TOL = 1e-12
V_TOL = 1e-11
RESPONSE_TOL = 1e-10  # measured <= 1.2e-12 (reciprocal response), 2e-12 rad (phase)
DAMPINGS = ("undamped", "clipped", "unclipped")


def alpha_for_beta_star(beta_star: float, prefactor: float, m_eff: float, v: float) -> float:
    """alpha (Pa s) giving beta* = (gamma_d/rho) (rho/m_eff)^(2/5) v^(1/5) at impact speed v.

    rho = c mu, gamma_d = c alpha, c the contact prefactor (m^0.5).
    """
    rho = prefactor * MU
    return beta_star * MU / ((rho / m_eff) ** 0.4 * v**0.2)


def column_alpha() -> float:
    """alpha (Pa s) giving a pair restitution of 0.9 at V_REF."""
    beta_star = brentq(lambda b: pade_restitution(b) - EPS_REF, 1e-6, 1.0)
    mass = Column(1, RADIUS, DENSITY, MU).mass
    return alpha_for_beta_star(beta_star, math.sqrt(RADIUS), 0.5 * mass, V_REF)


ALPHA = column_alpha()


def scene(n: int, kind: str, damping: str, gamma: float, ramp: float) -> tuple[Column, Drive]:
    column = Column(
        n,
        RADIUS,
        DENSITY,
        MU,
        alpha=0.0 if damping == "undamped" else ALPHA,
        gravity=G,
        clip_attractive=damping == "clipped",
    )
    return column, Drive(kind, gamma * G / OMEGA**2, OMEGA, ramp_periods=ramp)


def first_open(xi_top: np.ndarray, n0: int) -> int | None:
    """First step n >= n0 at which the top contact is open (xi <= 0), or None."""
    hits = np.nonzero(xi_top[n0:] <= 0.0)[0]
    return n0 + int(hits[0]) if hits.size else None


def reopened(xi: np.ndarray) -> bool:
    """The contact opens and later closes again (separation and re-impact)."""
    open_ = xi <= 0.0
    if not open_.any():
        return False
    return bool((~open_[int(np.argmax(open_)) :]).any())


@dataclass
class Comparison:
    column: Column
    drive: Drive
    dt: float
    n_trans: int
    result: object
    naive: object
    max_diff: float
    scale: float


def compare(column: Column, drive: Drive, transient: float, periods: float) -> Comparison:
    """Run the native solver and the naive twin on one scene and check that they agree."""
    dt = time_step(column, drive, Run())[0]  # the automatic step, given explicitly
    # it resolves the stiffest collision the drive can cause (m_eff = m/2, R_eff = R/2)
    rho = math.sqrt(RADIUS) * MU
    v = impact_speed(drive, column.gravity)
    m_eff = 0.5 * column.mass
    t_c = 2.9432 * (5.0 * m_eff * v * v / (4.0 * rho)) ** 0.4 / v
    assert dt <= t_c / 100.0 * (1.0 + 1e-9)

    run = Run(transient_periods=transient, periods=periods, dt=dt, trajectory=True)
    res = simulate(column, drive, run)
    assert res.status == "ok", res.message
    n_trans = int(round(transient * drive.period / dt))
    n_win = 2 * max(1, int(round(periods * drive.period / dt / 2)))
    assert res.steps == n_trans + n_win
    nv = naive_run(column, drive, dt, res.steps)

    # displacements from the kernel itself, and its state after res.steps sweeps
    state = ColumnState(column, drive, dt)
    traj = np.empty(res.steps + 1)
    assert state.advance(res.steps, trajectory=traj)[0] == kernels.OK
    scale = drive.amplitude + np.max(np.abs(nv.u_top))
    assert np.max(np.abs(state.u[1:] - nv.u[1:])) <= TRAJ_TOL * (
        drive.amplitude + np.max(np.abs(nv.u))
    )
    v_scale = drive.amplitude * drive.omega + np.max(np.abs(nv.v_half))
    assert np.max(np.abs(state.v[1:] - nv.v_half[1:])) <= V_TOL * v_scale
    state.advance(1, trajectory=traj)
    max_diff = float(np.max(np.abs(traj - nv.u_top)))
    assert max_diff <= TRAJ_TOL * scale

    # simulate() returns absolute heights: the same samples plus the top bead's rest height
    top_rest = column.rest_heights(drive.kind)[-1]
    z = res.trajectory - top_rest
    assert np.max(np.abs(z - traj)) <= 2.0 * np.spacing(top_rest)
    assert np.max(np.abs(z - nv.u_top)) <= TRAJ_TOL * scale + 2.0 * np.spacing(top_rest)

    # response over the window n_trans..n_end, Hann weights
    rr, phase = naive_response(nv.u_top[n_trans:], n_trans, dt, drive)
    assert abs(res.reciprocal_response / rr - 1.0) <= RESPONSE_TOL
    assert abs(np.exp(1j * res.response_phase) - np.exp(1j * phase)) <= RESPONSE_TOL

    # separation bookkeeping: the first t_n >= transient with the top contact open
    n_sep = first_open(nv.xi_top, n_trans)
    if n_sep is None:
        assert not res.separated
        assert math.isnan(res.separation_time)
    else:
        assert res.separated
        assert abs(res.separation_time - n_sep * dt) <= dt
    return Comparison(column, drive, dt, n_trans, res, nv, max_diff, scale)


# ---------------------------------------------------------------------------------------------
# native vs naive


@pytest.mark.parametrize("ramp", [0.0, 0.1])
@pytest.mark.parametrize("damping", DAMPINGS)
@pytest.mark.parametrize("kind", ["bead", "wall"])
@pytest.mark.parametrize("n", [1, 2, 5, 30])
def test_native_matches_naive(n, kind, damping, ramp):
    """A few thousand steps of a moderate drive (Gamma = 0.5), the ramp inside the run."""
    c = compare(*scene(n, kind, damping, 0.5, ramp), transient=0.05, periods=0.08)
    assert 2000 < c.result.steps < 4000


@pytest.mark.parametrize(
    ("n", "kind", "damping", "ramp"),
    [(5, k, d, r) for k in ("bead", "wall") for d in DAMPINGS for r in (0.0, 0.3)]
    + [(2, k, "undamped", r) for k in ("bead", "wall") for r in (0.0, 0.3)],
)
def test_native_matches_naive_through_impacts(n, kind, damping, ramp):
    """Gamma = 3: the column leaves the driver, flies and lands again (0.8 periods)."""
    c = compare(*scene(n, kind, damping, 3.0, ramp), transient=0.05, periods=0.75)
    xi = c.naive.xi
    assert reopened(xi[:, 0]), "the bottom contact should open and close again"
    assert reopened(xi[:, -1]), "the top contact should open and close again"


def test_separation_after_transient():
    """Gamma = 1.5 after a one-period ramp: the top contact first opens at 0.88 periods."""
    c = compare(*scene(5, "bead", "clipped", 1.5, 1.0), transient=0.5, periods=0.5)
    n_sep = first_open(c.naive.xi_top, c.n_trans)
    assert n_sep is not None
    assert n_sep > c.n_trans
    assert c.naive.xi_top[n_sep - 1] > 0.0  # a genuine opening inside the window
    assert c.naive.xi_top[: c.n_trans + 1].min() > 0.0  # closed throughout the transient
    assert c.result.separated
    assert c.result.separation_time == pytest.approx(n_sep * c.dt, abs=c.dt)


def test_no_separation_below_threshold():
    """Gamma = 0.5 after a half-period ramp: the top contact stays closed."""
    c = compare(*scene(5, "bead", "undamped", 0.5, 0.5), transient=0.5, periods=1.0)
    assert c.naive.xi_top.min() > 0.0
    assert not c.result.separated
    assert math.isnan(c.result.separation_time)


# ---------------------------------------------------------------------------------------------
# one bead on the immovable driver, no gravity


@dataclass(frozen=True)
class StillDrive(Drive):
    """A driver at rest. Drive.Gamma divides by gravity, so ColumnState(...) with gravity 0
    raises ZeroDivisionError (its default v_limit uses Gamma); this drive sidesteps that."""

    def Gamma(self, gravity: float) -> float:
        return 0.0


def test_column_state_accepts_zero_gravity():
    column = Column(1, RADIUS, DENSITY, MU, gravity=0.0)
    ColumnState(column, Drive("bead", 0.0, 1.0), 1e-8)


@dataclass
class Collision:
    t_c: float  # elastic Hertz contact time (s)
    xi_max: float  # elastic maximum overlap (m)
    duration: float  # time with xi > 0 (s)
    peak: float  # largest overlap reached (m)
    energy_error: float  # max |E^n - E_0| / E_0 while in contact
    restitution: float  # rebound speed / impact speed


def collide(beta_star: float, clipped: bool, steps_per_tc: float, v: float = V_REF) -> Collision:
    """Bead 1 hits the still driver (m_eff = m, F = rho xi^1.5 + gamma_d xi^0.5 dxi/dt).

    After sweep n, ColumnState holds u^(n+1) and the half-step velocity v^(n+1/2); the
    full-step velocity v^n = (v^(n-1/2) + v^(n+1/2)) / 2 (both half kicks use the force at
    t_n), so the energy E^n = m (v^n)^2 / 2 + (2/5) rho xi_n^2.5 is measured at whole steps,
    where velocity Verlet conserves a shadow energy to O(dt^2).
    """
    mass = Column(1, RADIUS, DENSITY, MU).mass
    prefactor = math.sqrt(RADIUS)
    rho = prefactor * MU
    alpha = alpha_for_beta_star(beta_star, prefactor, mass, v)
    column = Column(1, RADIUS, DENSITY, MU, alpha=alpha, gravity=0.0, clip_attractive=clipped)
    xi_max = (5.0 * mass * v * v / (4.0 * rho)) ** 0.4
    t_c = 2.9432 * xi_max / v
    # the same t_c from the closed form with E_eff sqrt(R_eff) = (3/4) rho
    assert t_c == pytest.approx(HERTZ_TIME * (mass**2 / ((0.75 * rho) ** 2 * v)) ** 0.2, rel=1e-4)
    dt = t_c / steps_per_tc
    state = ColumnState(column, StillDrive("bead", 0.0, 1.0), dt)
    assert state.xi_rest[0] == 0.0  # touching at rest without gravity
    state.u[1] = 0.0
    state.v[1] = -v
    state.v_limit = 10.0 * v
    u = [0.0]
    v_half = []
    n_open = None
    for n in range(int(3 * steps_per_tc)):
        status, _ = state.advance(1)
        assert status == kernels.OK
        u.append(state.u[1])
        v_half.append(state.v[1])
        if n_open is None and -state.u[1] <= 0.0:  # xi = xi_rest + u_0 - u_1, u_0 = 0
            n_open = n + 1
        if n_open is not None and n > n_open + 5:
            break
    assert n_open is not None, "the collision did not end"
    u = np.array(u)
    v_half = np.array(v_half)
    v_full = np.concatenate(([-v], 0.5 * (v_half[:-1] + v_half[1:])))
    xi = np.maximum(-u[: v_full.size], 0.0)
    energy = 0.5 * mass * v_full**2 + 0.4 * rho * xi**2.5
    e0 = 0.5 * mass * v * v
    in_contact = slice(0, n_open + 1)
    return Collision(
        t_c=t_c,
        xi_max=xi_max,
        duration=n_open * dt,
        peak=float(np.max(-u)),
        energy_error=float(np.max(np.abs(energy[in_contact] - e0)) / e0),
        restitution=float(v_half[-1] / v),
    )


def test_elastic_collision_energy_order():
    """Undamped: the energy error scales as dt^2; rebound, contact time and peak overlap."""
    fractions = np.array([50.0, 100.0, 200.0])
    runs = [collide(0.0, False, f) for f in fractions]
    errors = np.array([r.energy_error for r in runs])
    order = -np.polyfit(np.log(fractions), np.log(errors), 1)[0]
    assert order == pytest.approx(2.0, abs=0.2)  # measured 1.96 (errors 5.3e-4, 1.4e-4, 3.5e-5)
    at_100 = runs[1]
    assert abs(at_100.restitution - 1.0) < 1e-4  # measured 1.5e-7
    assert at_100.duration == pytest.approx(at_100.t_c, abs=2.0 * at_100.t_c / 100.0)
    assert at_100.peak == pytest.approx(at_100.xi_max, rel=1e-3)


@pytest.mark.parametrize("beta_star", [0.05, 0.2, 0.5])
def test_clipped_restitution_matches_pade(beta_star):
    """Clipped BSHP collision at dt = t_c/500: eps within 1e-3 of Mueller-Poeschel."""
    eps = collide(beta_star, True, 500.0).restitution
    assert abs(eps - pade_restitution(beta_star)) < 1e-3  # measured <= 9e-5


def test_unclipped_restitution_is_lower():
    """Unclipped: the attractive tail lowers eps by 3.6 % at beta* = 0.5 (known result)."""
    clipped = collide(0.5, True, 500.0).restitution
    unclipped = collide(0.5, False, 500.0).restitution
    assert unclipped < clipped
    assert 1.0 - unclipped / clipped == pytest.approx(0.036, abs=0.005)  # measured 0.0360


# ---------------------------------------------------------------------------------------------
# memory


def test_response_run_stores_no_trajectory():
    """4.3 million steps measuring the response only: no per-step storage."""
    column, drive = scene(1, "bead", "clipped", 0.5, 0.0)
    run = Run(transient_periods=100.0, periods=100.0)
    simulate(column, drive, Run(transient_periods=0.1, periods=0.1))  # load the kernels
    tracemalloc.start()
    try:
        res = simulate(column, drive, run)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert res.status == "ok"
    assert res.trajectory is None
    assert res.steps > 4_000_000
    assert peak < 0.01 * 8 * res.steps  # measured 3.5 kB; a trajectory would be 34 MB
    assert math.isfinite(res.reciprocal_response)


@pytest.mark.parametrize("xi_rest", [0.0, 1e-9, 3e-3, 0.19])
def test_force_increment_equals_the_contact_law(xi_rest):
    """The sweeps' increment over the rest force plus the rest force is the contact law."""
    from beadcol.reference_solver.kernels import elastic_increment, viscoelastic_force

    k = 7.3e6
    rest = k * xi_rest**1.5
    half_inv = 0.5 / math.sqrt(xi_rest) if xi_rest > 0 else 0.0
    for change in (
        -2 * xi_rest - 1e-6,
        -xi_rest,
        -0.3 * xi_rest,
        -1e-12,
        1e-12,
        0.5 * xi_rest,
        2e-3,
        100 * xi_rest,
    ):
        xi = xi_rest + change
        law = viscoelastic_force(xi, 0.0, k, 0.0, -math.inf)
        total = rest + elastic_increment(xi, change, xi_rest, math.sqrt(xi_rest), half_inv, k)
        assert total == pytest.approx(law, rel=1e-12, abs=1e-15 * (rest + abs(law)))


def test_near_rest_series_is_exact_to_round_off():
    """Near rest (|dxi / xi_rest| <= NEAR) the series force and the closed form both equal
    the exact value (decimal, 40 digits) to a few units of the last place, for every damping
    exponent, on both sides of rest and at the edge of the series' range."""
    from decimal import Decimal, getcontext

    getcontext().prec = 40
    xi_rest, k, d, dv = 3e-3, 7.3e6, 2.1e3, -0.37
    root = math.sqrt(xi_rest)
    for damping, q in ((kernels.SQRT, 0.5), (kernels.QUARTER, 0.25), (kernels.DASHPOT, 0.0)):
        for e in (-kernels.NEAR, -3e-7, -1e-15, 1e-15, 2e-5, 0.5 * kernels.NEAR, kernels.NEAR):
            dxi = e * xi_rest
            near = kernels._near(dxi / xi_rest, dxi, k * root, d * xi_rest**q, -math.inf, dv,
                                 damping, kernels.NEAR_FREE)  # fmt: skip
            closed = kernels._contact(xi_rest + dxi, dxi, xi_rest, root, 0.5 / root, -math.inf,
                                      k, d, dv, kernels.HERTZ, damping)  # fmt: skip
            x, x0 = Decimal(xi_rest) + Decimal(dxi), Decimal(xi_rest)
            factor = x ** Decimal(q) if q else Decimal(1)
            exact = Decimal(k) * (x * x.sqrt() - x0 * x0.sqrt()) + Decimal(d * dv) * factor
            scale = k * root * abs(dxi) + d * abs(dv) * xi_rest**q  # the terms' sizes
            assert abs(near - float(exact)) <= 4e-16 * scale, (damping, e)
            assert abs(closed - float(exact)) <= 4e-16 * scale, (damping, e)


def test_sweeps_leave_the_series_far_from_rest():
    """The series is taken only while every contact is near rest: the paper's column at
    A0 = 0.1 mm stays near rest at every step, a glass column whose top contact opens does
    not, and a column without gravity (no load) never is."""
    from beadcol.harness import shipped
    from beadcol.harness.scene import load_scene

    for name, far in (("paper", 0), ("glass", None)):
        sc = load_scene(shipped.locate("scene", name)[0])
        dt = time_step(sc.column, sc.drive, Run())[0]
        state = ColumnState(sc.column, sc.drive, dt)
        counts = []
        for _ in range(50):
            state.advance(200)
            counts.append(kernels.far_contacts(state.u, state.rest))
        if far == 0:
            assert max(counts) == 0
        else:
            assert max(counts) > 0
    rest = kernels.rest_table(np.zeros(3), 1.0, 1.0, 0.0, 0.0, "hertz", None, False)
    assert kernels.far_contacts(np.zeros(4), rest) == 2  # contacts 1, 2 without load: far


def test_a_fresh_process_does_not_count_loading_the_kernels():
    """numba's one-off loading of the compiled kernels (~0.15 s, installing its typing
    registries) is left out of a row's wall_time_s, as loading LAMMPS' library is."""
    import subprocess
    import sys

    code = (
        "import time\n"
        "from beadcol.harness.engines import scene_from_dict\n"
        "from beadcol.reference_solver.solver import simulate\n"
        "sc = scene_from_dict({'column': {'n_beads': 8, 'length': 0.04, 'kappa': 1e7,\n"
        "    'b': 0.05, 'density': 2500.0},\n"
        "    'drive': {'kind': 'bead', 'Omega': 1.0, 'Gamma': 0.01},\n"
        "    'run': {'transient_periods': 2}})\n"
        "start = time.perf_counter()\n"
        "res = simulate(sc.column, sc.drive, sc.run)\n"
        "print(res.status, res.wall_time_s, time.perf_counter() - start)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    status, counted, total = out.stdout.split()
    assert status == "ok"
    assert float(counted) < 0.02 < 0.08 < float(total) - float(counted)


def test_trajectory_file_reads_back_bit_for_bit(tmp_path):
    """The trajectory CSV holds every sample exactly, with t_s = n dt, header first."""
    from beadcol.harness.output import write_trajectory

    column, drive = scene(3, "bead", "clipped", 0.5, 0.0)
    res = simulate(column, drive, Run(transient_periods=1.0, periods=2.0, trajectory=True))
    path = tmp_path / "r_trajectory_native.csv"
    write_trajectory(path, res.trajectory, res.dt)
    lines = path.read_text().splitlines()
    assert lines[0] == "t_s,z_top_m"
    t, z = np.array([[float(x) for x in ln.split(",")] for ln in lines[1:]]).T
    assert z.size == res.steps + 1
    assert np.array_equal(z, res.trajectory)
    assert np.array_equal(t, np.arange(z.size) * res.dt)
    z[5] = math.nan  # a missing sample: an empty field, as pandas writes one
    write_trajectory(path, z, res.dt)
    assert path.read_text().splitlines()[6] == f"{float(t[5])!r},"


@pytest.mark.parametrize("motion", ["euler", "ahead"])
def test_the_yade_and_kratos_twins_read_the_codes_summed_clock(motion):
    """Yade's scene time and KRATOS' time are t += dt in doubles, not n dt: over the crosscode
    campaign's 10^7 steps the sum drifts by 1e-8 rad of drive phase, and the twins drifted
    apart from Yade and KRATOS by as much until their clock was the same sum."""
    dt, steps = 1.4354121997146596e-05, 30_000
    column = Column(3, RADIUS, DENSITY, MU)
    state = ColumnState(column, Drive("wall", 1e-9, 2.0 * math.pi * 20.0), dt, motion)
    clock = 0.0
    for _ in range(steps):
        clock += dt
    assert clock != steps * dt  # the sum has drifted: the test can tell the two apart
    for chunk in (12_345, steps - 12_345):  # the clock is carried from call to call
        assert state.advance(chunk)[0] == kernels.OK
    assert state.driver[1] == clock

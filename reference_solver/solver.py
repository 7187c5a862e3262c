"""The native nonlinear column solver: time step, run set-up, result (the main model)."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import driver, kernels
from .linear import eigenfrequencies, highest_eigenfrequency
from .params import Column, Drive
from .response import WINDOWS, new_accumulator, summarize

HERTZ_TIME = 2.8682657  # t_c = HERTZ_TIME (m_eff^2 / (R_eff E_eff^2 v))^(1/5)
STEP_FRACTION = 0.1  # automatic dt as a fraction of the stability bound
STEPS_PER_CONTACT = 100  # automatic dt at most t_c / 100 at the largest impact speed
PHASE_PER_STEP = 0.02  # automatic dt: omega dt at most this for the slowest mode and the drive
CHECK_EVERY = 16  # steps between health checks of the state
# a progress bar's factory: called with the steps to come, returns what has update(steps), close()
Progress = Callable[[int], Any] | None
CHUNK_BEAD_STEPS = 20_000_000  # work per kernel call (progress and interrupt granularity)


# Schemes: name -> (driver motion code, full first kick, predicted damping velocities). The
# default "exact" is velocity Verlet in LAMMPS' order from rest (a first half kick of dt/2);
# "secant", "euler", "ahead" are other codes' (LIGGGHTS, Yade, KRATOS: symplectic Euler from
# rest, v_{1/2} = dt a_0); "predictor" is velocity Verlet with the velocities in the damping
# predicted to the force's time, second order for damped scenes.
SCHEMES = {"exact": (driver.EXACT, False, False), "secant": (driver.SECANT, False, False),
           "euler": (driver.EULER, False, False), "ahead": (driver.AHEAD, True, False),
           "predictor": (driver.EXACT, False, True)}  # fmt: skip


class UnstableStep(ValueError):
    """A fixed time step above the stability bound."""


@dataclass(frozen=True)
class Run:
    """What to integrate and measure.

    transient_periods: drive periods discarded first; periods: drive periods measured;
    dt: time step (s) or None for the automatic one; tolerance: the relative error of R^-1 the
    step is chosen for (``accuracy``; dt None), or None; steady: the relative change
    of R^-1 with the transient doubled the run must reach before it is measured (None: the
    tolerance, else ``accuracy.STEADY``; inf: no test, the scene's transient); window: "hann"
    or "rectangular"; response, separation, trajectory: what to measure (trajectory: z(t) of
    the top bead).
    """

    transient_periods: float = 20.0
    periods: float = 20.0
    dt: float | None = None
    tolerance: float | None = None
    steady: float | None = None
    window: str = "hann"
    response: bool = True
    separation: bool = True
    trajectory: bool = False

    def __post_init__(self):
        if self.window not in WINDOWS:
            raise ValueError(f"window must be one of {WINDOWS}")


@dataclass
class Result:
    """Outcome of a native run; reciprocal_response is A0 / A_N (the paper's R^-1)."""

    status: str = "ok"
    message: str = ""
    dt: float = math.nan
    dt_bound: float = math.nan
    steps: int = 0
    reciprocal_response: float = math.nan
    response_phase: float = math.nan
    response_spread: float = math.nan
    separated: bool = False
    separation_time: float = math.nan
    wall_time_s: float = 0.0
    trajectory: np.ndarray | None = field(default=None, repr=False)


def impact_speed(drive: Drive, gravity: float) -> float:
    """Largest relative impact speed (m/s) the drive can produce, A0 w (2 + pi Gamma)."""
    return drive.amplitude * drive.omega * (2.0 + math.pi * drive.Gamma(gravity))


def contact_time(column: Column, drive_kind: str, speed: float) -> float:
    """Shortest contact time (s) of the column's contacts at an impact speed (m/s).

    Hertz: the elastic impact's 2.868 (m_eff^2 / (E_eff^2 R_eff v))^(1/5), with
    E_eff sqrt(R_eff) = 3/4 k; Hooke: half the period of the contact, pi sqrt(m_eff / k).
    """
    elastic = column.contact_law.elastic
    k, _ = column.contact_coefficients(drive_kind)
    m = column.mass
    return min(impact_time(elastic, k[-1], 0.5 * m, speed),  # the driver moves as prescribed
               impact_time(elastic, k[0], m, speed))  # fmt: skip


def impact_time(elastic: str, k: float, m_eff: float, speed: float) -> float:
    """Return the undamped contact time (s) of one impact at speed (m/s).

    Hertz (k in N/m^1.5): 2.868 (m_eff^2 / ((3k/4)^2 v))^(1/5), with E_eff sqrt(R_eff) =
    3/4 k; Hooke (k in N/m): half the period of the contact, pi sqrt(m_eff / k).
    """
    if elastic == "hooke":
        return math.pi * math.sqrt(m_eff / k)
    return HERTZ_TIME * (m_eff**2 / ((0.75 * k) ** 2 * speed)) ** 0.2


def stability_bound(column: Column, drive: Drive) -> float:
    """Largest stable velocity-Verlet step (s), with the stiffening the drive can cause.

    The scheme (damping from half-step velocities) is stable for omega_max dt <
    2 (sqrt(1 + zeta^2) - zeta), omega_max the linearised column's highest mode and zeta its
    damping ratio, taken as omega_max d / (2 s) of the stiffest contact (exact for the
    paper's law, whose damping is stiffness-proportional: alpha omega_max / (3 mu)).
    A Hertz contact stiffens with the overlap the drive can add at the bottom (omega as
    xi^(1/4)); a dashpot also needs dt <= m / (2 c), the bound of the damping alone.
    """
    law = column.contact_law
    xi = column.rest_overlaps(drive.kind)
    xi0 = xi[0]
    if not xi0 > 0:  # no gravity: no static load, the contact time sets the step
        return math.inf
    stiffening = ((xi0 + 4.0 * drive.amplitude) / xi0) ** 0.25 if law.elastic == "hertz" else 1.0
    w_max = highest_eigenfrequency(column, drive.kind) * stiffening
    s, d = column.rest_stiffness(drive.kind)
    stiffest = int(np.argmax(s))
    zeta = 0.5 * w_max * d[stiffest] / s[stiffest]
    bound = 2.0 * (math.sqrt(1.0 + zeta * zeta) - zeta) / w_max
    _, c = column.contact_coefficients(drive.kind)
    if law.damping_exponent == 0.0 and np.max(c) > 0.0:
        bound = min(bound, column.mass / (2.0 * float(np.max(c))))
    return bound


def time_step(column: Column, drive: Drive, run: Run) -> tuple[float, float, int]:
    """(dt, stability bound, steps per period); the automatic dt divides the period evenly."""
    bound = stability_bound(column, drive)
    if run.dt is not None:
        if not run.dt <= bound:
            raise UnstableStep(
                f"{run.dt:.6g} s is above the stable bound {bound:.6g} s of this scene"
            )
        return run.dt, bound, 0
    v = impact_speed(drive, column.gravity)
    dt_max = STEP_FRACTION * bound
    # accuracy: Verlet's relative frequency error (omega dt)^2 / 24 <= 2e-5 for the slowest
    # mode and the drive (binding only for very short columns, N <~ 7, whose slowest mode is
    # close to the stiffest one)
    slowest = eigenfrequencies(column, drive.kind, 1)[0] if column.gravity > 0 else 0.0
    dt_max = min(dt_max, PHASE_PER_STEP / max(slowest, drive.omega))
    if v > 0:
        dt_max = min(dt_max, contact_time(column, drive.kind, v) / STEPS_PER_CONTACT)
    per_period = 2 * math.ceil(drive.period / dt_max / 2)
    return drive.period / per_period, bound, per_period


def schedule(column: Column, drive: Drive, run: Run) -> tuple[float, float, int, int, int]:
    """(dt, stability bound, steps per period or 0, first measured step, last step)."""
    dt, bound, per_period = time_step(column, drive, run)
    steps_per_period = per_period or drive.period / dt
    n_trans = int(round(run.transient_periods * steps_per_period))
    n_win = 2 * max(1, int(round(run.periods * steps_per_period / 2)))
    return dt, bound, per_period, n_trans, n_trans + n_win


class ColumnState:
    """Displacements u (m) and half-step velocities v (m/s) of beads 1..N (index 0 unused).

    The kernels take the driver's position and velocity at each step from the drive.

    Starts from the rest state shifted to the driver's t = 0 position. Tests may set u and v
    (before the first advance) and v_limit, the bead speed (m/s) taken as a runaway.
    """

    def __init__(self, column: Column, drive: Drive, dt: float, motion: str = "exact"):
        self.column, self.drive, self.dt = column, drive, dt
        self.motion, self.full_first_kick, self.predict = SCHEMES[motion]
        self.driver = np.zeros(2)  # the Euler-advanced driver position (m), the codes' clock (s)
        n = column.n_beads
        m = column.mass
        law = column.contact_law
        k, c = column.contact_coefficients(drive.kind)
        self.xi_rest = column.rest_overlaps(drive.kind)
        self.k0, self.k = k[0] / m, k[-1] / m
        self.d0, self.d = c[0] / m, c[-1] / m
        self.law = kernels.law_code(law.elastic, law.damping_exponent)
        self.rest = kernels.rest_table(self.xi_rest, self.k0, self.k, self.d0, self.d,
                                       law.elastic, law.damping_exponent,
                                       column.clip_attractive)  # fmt: skip
        self.t_ramp = drive.ramp_periods * drive.period
        u0, _, _, _ = driver.drive_at(0.0, drive.amplitude, drive.omega, drive.phase, self.t_ramp)
        self.u = np.full(n + 1, u0)
        self.v = np.zeros(n + 1)
        self.a_prev = np.zeros(n + 1)  # accelerations of the last sweep (m/s^2), predictor
        self.step = 0
        self.v_limit = 1e3 * (
            drive.amplitude * drive.omega * (1.0 + drive.Gamma(column.gravity))
            + math.sqrt(column.gravity * column.length)
        )

    def advance(self, n_steps, *, window=(0, 0, True), acc=None, win=None, sep0=-1,
                separation=None, trajectory=None):  # fmt: skip
        """Integrate n_steps sweeps; returns (status, step reached). See kernels.advance."""
        dr = self.drive
        acc = new_accumulator() if acc is None else acc
        sep = np.array([-1.0]) if separation is None else separation
        traj = np.empty(0) if trajectory is None else trajectory
        status, n = kernels.advance(
            self.u, self.v, self.a_prev, self.rest, self.k0, self.k,
            self.d0, self.d, self.law, self.dt,
            self.step, self.step + n_steps, self.step == 0 and not self.full_first_kick,
            self.motion, self.predict, self.driver,
            dr.amplitude, dr.omega, dr.phase, self.t_ramp,
            window[1] > window[0], window[0], window[1], window[2], acc,
            np.zeros(4) if win is None else win,
            sep0 >= 0, sep0, sep, traj, CHECK_EVERY, self.column.radius, self.v_limit,
        )  # fmt: skip
        self.step = n if status != kernels.OK else self.step + n_steps
        return status, n


FAILURES = {
    kernels.NON_FINITE: "the state became non-finite (NaN or inf)",
    kernels.OVERLAP: "an overlap exceeded the bead radius (outside the contact law's range)",
    kernels.RUNAWAY: "runaway: a bead's speed exceeded {v_limit:.3g} m/s",
}


def simulate(column: Column, drive: Drive, run: Run, progress: Progress = None,
             motion: str = "exact") -> Result:  # fmt: skip
    """Integrate the column from its rest state and measure what ``run`` asks for.

    progress: a progress bar's factory, called with the run's steps on long runs only (the
    harness gives one; the solver draws nothing itself), or None.

    motion: "exact" (velocity Verlet in LAMMPS' order, the drive's position and velocity at
    t_n in the forces) or a scheme variant of another code (``SCHEMES``).

    Raises UnstableStep for a fixed dt above the stability bound; numerical trouble during
    the run gives a Result with status "failed" and the reason.
    """
    start = time.perf_counter()
    dt, bound, _, n_trans, n_end = schedule(column, drive, run)
    # not timed: the state's set-up and an advance of no step, where numba loads the compiled
    # kernels (the first in a process installs numba's typing registries: ~0.15 s, once)
    loading = time.perf_counter()
    state = ColumnState(column, drive, dt, motion)
    acc, win, sep = new_accumulator(), np.zeros(4), np.array([-1.0])
    traj = np.empty(n_end + 1) if run.trajectory else None
    window = (n_trans, n_end, run.window == "hann") if run.response else (0, 0, True)
    sep0 = n_trans if run.separation else -1
    state.advance(0, window=window, acc=acc, win=win, sep0=sep0, separation=sep, trajectory=traj)
    start += time.perf_counter() - loading
    chunk = max(1, CHUNK_BEAD_STEPS // (column.n_beads + 1))
    bar = None
    if progress is not None and (n_end + 1) * column.n_beads > 20 * CHUNK_BEAD_STEPS:
        bar = progress(n_end + 1)
    result = Result(dt=dt, dt_bound=bound, steps=n_end)
    try:
        while state.step < n_end + 1:
            todo = min(chunk, n_end + 1 - state.step)
            status, n = state.advance(
                todo, window=window, acc=acc, win=win, sep0=sep0, separation=sep, trajectory=traj
            )
            if bar is not None:
                bar.update(todo)
            if status != kernels.OK:
                reason = FAILURES[status].format(v_limit=state.v_limit)
                result.status = "failed"
                result.message = f"{reason} at t = {n * dt:.6g} s (step {n}, dt = {dt:.6g} s)"
                break
    finally:
        if bar is not None:
            bar.close()
    if result.status == "ok":
        if run.response:
            rr, phase, spread = summarize(acc, drive.amplitude)
            result.reciprocal_response, result.response_phase = rr, phase
            result.response_spread = spread
        if run.separation:
            result.separated = bool(sep[0] >= 0.0)
            result.separation_time = float(sep[0]) if sep[0] >= 0.0 else math.nan
        if traj is not None:
            result.trajectory = traj + column.rest_heights(drive.kind)[-1]
    result.wall_time_s = time.perf_counter() - start
    return result

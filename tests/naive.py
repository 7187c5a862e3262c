"""A slow, plain-numpy twin of the native column integrator, written from the model.

It is the test oracle of ``tests/unit/test_native.py``: obviously correct rather than fast. It
shares only the rest state and the contact prefactors with the project
(``Column.rest_overlaps``, ``Column.contact_prefactors``); the drive law, the contact law and
the time stepping are written out here from the equations of motion (docs/scenes.md) and
LAMMPS' velocity-Verlet order (fix nve: half kick, drift, force, half kick).

State (the native solver's definition, so trajectories compare one to one): displacements
``u[j]``, j = 0..N, from the rest state (``u[0]`` the driver) and velocities ``v[j]``.
Contact k joins beads k and k+1, overlap ``xi_k = xi_rest_k + u_k - u_{k+1}``, force
``F_k = c_k (mu xi^1.5 + alpha dxi/dt sqrt(xi))`` while ``xi_k > 0`` (else 0), clipped to
``F_k >= 0`` when ``column.clip_attractive``. Bead j (1..N) feels ``F_{j-1} - F_j - m g``.

Velocity Verlet in LAMMPS' order (``fix nve`` + ``fix move``): the forces f(u^0, v^0) at
set-up; then each step: half kick, drift, driver set at t + dt (position and exact velocity),
forces from the new positions and the half-step velocities, half kick.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from beadcol.reference_solver.params import Column, Drive


def drive_motion(drive: Drive, t: float) -> tuple[float, float]:
    """Driver displacement u_0(t) = A0 r(t) cos(omega t + phase) (m) and its exact velocity.

    r = 1 without a ramp; with ``ramp_periods`` > 0 the smootherstep
    r = s^3 (10 - 15 s + 6 s^2), s = t / (ramp_periods period), while s < 1.
    """
    theta = drive.omega * t + drive.phase
    r, r_dot = 1.0, 0.0
    if drive.ramp_periods > 0.0:
        t_ramp = drive.ramp_periods * drive.period
        s = t / t_ramp
        if s < 1.0:
            r = s**3 * (10.0 - 15.0 * s + 6.0 * s**2)
            r_dot = 30.0 * s**2 * (1.0 - s) ** 2 / t_ramp
    a0 = drive.amplitude
    u0 = a0 * r * math.cos(theta)
    v0 = a0 * (r_dot * math.cos(theta) - r * drive.omega * math.sin(theta))
    return u0, v0


def contact_forces(column: Column, kind: str, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Contact forces F_k (N), k = 0..N-1, from displacements u and velocities v (j = 0..N).

    The paper's law F = c (mu xi^1.5 + alpha dxi/dt sqrt(xi)) without ``column.law``; with
    it, F = k xi^p + c xi^q dxi/dt, the wall's coefficients for contact 0 of a wall drive.
    """
    xi = column.rest_overlaps(kind) - np.diff(u)  # xi_rest_k + u_k - u_{k+1}
    xi_dot = -np.diff(v)
    xp = np.maximum(xi, 0.0)
    if column.law is None:
        c = column.contact_prefactors(kind)
        root = np.sqrt(xp)
        force = c * (column.mu * xp * root + column.alpha * xi_dot * root)
    else:
        law = column.law
        k = np.full(column.n_beads, law.k_pair)
        d = np.full(column.n_beads, law.c_pair)
        if kind == "wall":
            k[0], d[0] = law.k_wall, law.c_wall
        p = 1.5 if law.elastic == "hertz" else 1.0
        force = k * xp**p
        if law.damping_exponent is not None:
            force = force + d * xp**law.damping_exponent * xi_dot
    if column.clip_attractive:
        force = np.maximum(force, 0.0)
    return np.where(xi > 0.0, force, 0.0)


def accelerations(column: Column, kind: str, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Accelerations (m/s^2) of beads 1..N (index 0, the driver, is left 0)."""
    f = contact_forces(column, kind, u, v)
    net = f - np.append(f[1:], 0.0)  # F_{j-1} - F_j for j = 1..N (nothing above the top)
    a = np.zeros_like(u)
    a[1:] = net / column.mass - column.gravity
    return a


@dataclass
class NaiveRun:
    """Recorded naive run: samples at t_n = n dt, n = 0..n_steps.

    u_top[n] = u_N(t_n); xi[n, k] the overlap of contact k at t_n; u, v the final state
    (full-step velocity v^n); v_half the last half-step velocity v^(n-1/2) (what the native
    ColumnState holds after n sweeps, apart from the extra half kick).
    """

    u_top: np.ndarray
    xi: np.ndarray
    u: np.ndarray
    v: np.ndarray
    v_half: np.ndarray

    @property
    def xi_top(self) -> np.ndarray:
        """Overlap of the top contact (N-1) at t_n (m)."""
        return self.xi[:, -1]


def naive_run(column: Column, drive: Drive, dt: float, n_steps: int) -> NaiveRun:
    """Integrate n_steps velocity-Verlet steps from all beads at u = u_0(0), v = 0."""
    kind = drive.kind
    n = column.n_beads
    xi_rest = column.rest_overlaps(kind)
    u0, v0 = drive_motion(drive, 0.0)
    u = np.full(n + 1, u0)
    v = np.zeros(n + 1)
    v[0] = v0
    v_half = v.copy()
    u_top = np.empty(n_steps + 1)
    xi = np.empty((n_steps + 1, n))
    u_top[0] = u[n]
    xi[0] = xi_rest - np.diff(u)
    a = accelerations(column, kind, u, v)  # set-up: f(u^0, v^0)
    half = 0.5 * dt
    for step in range(1, n_steps + 1):
        v[1:] = v[1:] + half * a[1:]
        u[1:] = u[1:] + dt * v[1:]
        u[0], v[0] = drive_motion(drive, step * dt)
        v_half = v.copy()
        a = accelerations(column, kind, u, v)  # new positions, half-step velocities
        v[1:] = v[1:] + half * a[1:]
        u_top[step] = u[n]
        xi[step] = xi_rest - np.diff(u)
    return NaiveRun(u_top, xi, u, v, v_half)


def naive_trajectory(
    column: Column, drive: Drive, dt: float, n_steps: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(u_top of length n_steps + 1 at t = n dt, final u, final v): see :func:`naive_run`."""
    run = naive_run(column, drive, dt, n_steps)
    return run.u_top, run.u, run.v


def naive_response(z: np.ndarray, first_step: int, dt: float, drive: Drive) -> tuple[float, float]:
    """(reciprocal response A0/|Z|, phase arg(Z/A0)) of samples z at steps first_step + i.

    Direct projection over the n_win + 1 samples (i = 0..n_win) with the Hann weight
    w_i = sin^2(pi i / n_win): Z = (2 / sum w) sum w (z - zbar) exp(-i theta),
    zbar = sum w z / sum w, theta = omega t + phase.
    """
    z = np.asarray(z, dtype=float)
    n_win = z.size - 1
    i = np.arange(n_win + 1)
    w = np.sin(np.pi * i / n_win) ** 2
    theta = drive.omega * ((first_step + i) * dt) + drive.phase
    zbar = np.sum(w * z) / np.sum(w)
    big_z = 2.0 / np.sum(w) * np.sum(w * (z - zbar) * np.exp(-1j * theta))
    return drive.amplitude / abs(big_z), float(np.angle(big_z / drive.amplitude))

"""beadcol-toy-engine: the linearised bead column, solved exactly in time by its modes.

A plug-in engine for beadcol (the worked example of beadcol's ``docs/engines.md``). It
integrates the column linearised about its rest state,

    m u_j'' = s_{j-1} (u_{j-1} - u_j) - s_j (u_j - u_{j+1})
              + d_{j-1} (u_{j-1}' - u_j') - d_j (u_j' - u_{j+1}'),   j = 1..N,

with u_0 the driver's displacement ``A0 r(t) cos(omega t + phase)`` (r the drive's ramp),
u_{N+1} absent, and s_k, d_k (N/m, N s/m) the contact stiffness and damping at rest
(``Column.rest_stiffness``). The damping is proportional to the stiffness (d_k / s_k =
2 alpha / (3 mu) for every contact), so the modes of the undamped column decouple the
equations: each mode is a damped oscillator driven by the driver, solved in closed form
(a polynomial particular solution under the ramp's quintic, a harmonic one after it, and
the free motion fitted to the state at t = 0 and at the end of the ramp). There is no time
step: the top bead is evaluated exactly at the sample times t_n = n dt of beadcol's step
rule and measured with beadcol's own response code, like every time-domain engine.

The model is the linear one (exact for vanishing amplitude) and the time scheme is not
velocity Verlet, so beadcol holds it to the native solver with the "linear response"
tolerance and to the frequency-domain ``linear`` engine with the "truncation" one.
"""

from __future__ import annotations

import math
import time
from importlib import metadata
from pathlib import Path

import numpy as np

from beadcol.harness.engines import Engine, Outcome
from beadcol.harness.scene import OptionSection, Scene
from beadcol.reference_solver.response import response_from_samples
from beadcol.reference_solver.solver import schedule

__all__ = ["ToyEngine", "__version__"]

try:
    __version__ = metadata.version("beadcol-toy-engine")
except metadata.PackageNotFoundError:  # imported from a source tree that is not installed
    __version__ = "0.1"

MAX_BEADS = 2000  # the modes come from a dense eigensolver: small columns only
VALUES_PER_CHUNK = 4_000_000  # modes x sample times evaluated at once
# The drive's ramp r(s) = 10 s^3 - 15 s^4 + 6 s^5, s = t / t_ramp (as beadcol's kernels),
# and its derivative dr/ds, as polynomial coefficients of s^0..s^5.
RAMP = np.array([0.0, 0.0, 0.0, 10.0, -15.0, 6.0])
RAMP_DS = np.array([0.0, 0.0, 30.0, -60.0, 30.0, 0.0])


class NoSteadyState(ValueError):
    """The undamped column driven exactly at one of its eigenfrequencies."""


class _Modes:
    """The column's modes and the drive's forcing of each (SI units throughout).

    Mode j: q'' + c w_j^2 q' + w_j^2 q = g_j (u0 + c u0'), with c = d_k / s_k (s) and
    g_j = phi_{1j} s_0 / m (1/s^2); its free motion exp(lam1 t), exp(lam2 t).
    """

    def __init__(self, scene: Scene):
        col, drv = scene.column, scene.drive
        s, d = col.rest_stiffness(drv.kind)
        m = col.mass
        diag = (s + np.append(s[1:], 0.0)) / m
        matrix = np.diag(diag) + np.diag(-s[1:] / m, 1) + np.diag(-s[1:] / m, -1)
        w2, self.phi = np.linalg.eigh(matrix)
        self.c = float(d[0] / s[0])
        if not np.allclose(d, self.c * s, rtol=1e-12, atol=0.0):
            raise ValueError("the damping is not proportional to the stiffness")
        self.w2 = w2
        self.g = self.phi[0] * s[0] / m
        disc = np.sqrt((self.c * w2) ** 2 - 4.0 * w2 + 0j)
        self.lam1 = 0.5 * (-self.c * w2 + disc)
        self.lam2 = 0.5 * (-self.c * w2 - disc)
        if np.any(np.abs(self.lam1 - self.lam2) <= 1e-9 * np.abs(self.lam1)):
            raise ValueError("a mode is critically damped (not handled by the toy engine)")
        self.omega, self.phase, self.amplitude = drv.omega, drv.phase, drv.amplitude
        self.t_ramp = drv.ramp_periods * drv.period
        iw = 1j * drv.omega
        self.L = iw * iw + self.c * w2 * iw + w2  # L_j(i omega): the mode's dynamic stiffness
        self.dL = 2.0 * iw + self.c * w2  # L_j'(i omega)
        if np.any(self.L == 0.0):
            raise NoSteadyState("the undamped column is driven at an eigenfrequency")
        drive = self.amplitude * np.exp(1j * self.phase)
        self.steady = self.g * drive * (1.0 + self.c * iw) / self.L  # Y_j: q = Re Y e^{iwt}
        self.ramp = self._ramp_particular(drive) if self.t_ramp > 0 else None
        q0 = self.phi.T @ np.full(col.n_beads, self.driver(np.array([0.0]))[0][0])
        start = (self.ramp_part if self.ramp is not None else self.steady_part)(np.array([0.0]))
        self.free1 = self._fit(q0, np.zeros_like(q0), *(x[:, 0] for x in start))
        self.free2 = None
        if self.ramp is not None:  # the state at the end of the ramp starts the harmonic part
            t = np.array([self.t_ramp])
            q, v = (x[:, 0] for x in self._piece(t, self.ramp_part, self.free1, 0.0))
            self.free2 = self._fit(q, v, *(x[:, 0] for x in self.steady_part(t)))

    def _ramp_particular(self, drive: complex) -> np.ndarray:
        """Q_j(s), s = t / t_ramp, with q = Re Q(s) e^{iwt} solving mode j under the ramp.

        The forcing is Re P(s) e^{iwt}, P = drive ((1 + i c w) r + c r'(t)); the equation
        L(iw + D) Q = g P with D = d/dt gives the coefficients from the highest power down.
        """
        tr = self.t_ramp
        p = drive * ((1.0 + 1j * self.c * self.omega) * RAMP + self.c * RAMP_DS / tr)
        q = np.zeros((RAMP.size + 2, self.w2.size), dtype=complex)
        for k in range(RAMP.size - 1, -1, -1):
            rhs = self.g * p[k] - self.dL * (k + 1) * q[k + 1] / tr
            rhs -= (k + 2) * (k + 1) * q[k + 2] / tr**2
            q[k] = rhs / self.L
        return q[: RAMP.size]

    def steady_part(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The harmonic particular solution q, q' of every mode (rows) at times t."""
        e = np.exp(1j * self.omega * t)
        y = self.steady[:, None] * e
        return y.real, (1j * self.omega * y).real

    def ramp_part(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The particular solution under the ramp, q, q' of every mode at times t."""
        s = t / self.t_ramp
        powers = s[None, :] ** np.arange(RAMP.size)[:, None]
        dpowers = np.zeros_like(powers)
        dpowers[1:] = np.arange(1, RAMP.size)[:, None] * powers[:-1]
        e = np.exp(1j * self.omega * t)
        q = (self.ramp.T @ powers) * e
        dq = (self.ramp.T @ dpowers) * e / self.t_ramp + 1j * self.omega * q
        return q.real, dq.real

    def _fit(self, q, v, qp, vp) -> tuple[np.ndarray, np.ndarray]:
        """Free-motion coefficients (a, b) with q - qp = a + b, v - vp = lam1 a + lam2 b."""
        dq, dv = q - qp, v - vp
        a = (dv - self.lam2 * dq) / (self.lam1 - self.lam2)
        return a, dq - a

    def _piece(self, t, particular, free, t0) -> tuple[np.ndarray, np.ndarray]:
        a, b = free
        e1 = np.exp(self.lam1[:, None] * (t - t0))
        e2 = np.exp(self.lam2[:, None] * (t - t0))
        qp, vp = particular(t)
        q = qp + (a[:, None] * e1 + b[:, None] * e2).real
        v = vp + (self.lam1[:, None] * a[:, None] * e1 + self.lam2[:, None] * b[:, None] * e2).real
        return q, v

    def modal_state(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """q, q' (modes x times) at times t (s), t >= 0."""
        if self.ramp is None:
            return self._piece(t, self.steady_part, self.free1, 0.0)
        early = t < self.t_ramp
        q = np.empty((self.w2.size, t.size))
        v = np.empty_like(q)
        if early.any():
            q[:, early], v[:, early] = self._piece(t[early], self.ramp_part, self.free1, 0.0)
        if (~early).any():
            late = t[~early]
            q[:, ~early], v[:, ~early] = self._piece(late, self.steady_part, self.free2,
                                                     self.t_ramp)  # fmt: skip
        return q, v

    def driver(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The driver's displacement (m) and velocity (m/s) at times t (s)."""
        theta = self.omega * t + self.phase
        r, dr = np.ones_like(t), np.zeros_like(t)
        if self.t_ramp > 0:
            s = np.clip(t / self.t_ramp, 0.0, 1.0)
            r = np.polyval(RAMP[::-1], s)
            dr = np.where(t < self.t_ramp, np.polyval(RAMP_DS[::-1], s) / self.t_ramp, 0.0)
        u0 = self.amplitude * r * np.cos(theta)
        v0 = self.amplitude * (dr * np.cos(theta) - r * self.omega * np.sin(theta))
        return u0, v0

    def transient_left(self, t: float) -> float:
        """Bound on the free motion of the top bead at time t over its steady amplitude."""
        a, b = self.free2 if self.free2 is not None else self.free1
        t0 = self.t_ramp if self.free2 is not None else 0.0
        dt = max(t - t0, 0.0)
        top = np.abs(self.phi[-1])
        free = top * (
            np.abs(a) * np.exp(self.lam1.real * dt) + np.abs(b) * np.exp(self.lam2.real * dt)
        )
        return float(free.sum() / abs(self.phi[-1] @ self.steady))


class ToyEngine(Engine):
    """The linearised column, solved exactly in time by its modes (no time step)."""

    name = "toy"
    description = "linearised column solved exactly in time by its modes (beadcol-toy-engine)"
    time_domain = True  # a record in time: the onset is bisected on it
    model = "linear"  # linearised about rest: exact for vanishing amplitude
    scheme = "modal-exact"  # not velocity Verlet: no round-off twin of any other engine
    # [toy] separation = "force" (the linearised top contact force reaches zero: the linear
    # criterion) or "overlap" (the linearised top overlap reaches zero).
    options = OptionSection("toy", {"separation": "force"}, {"separation": ("force", "overlap")})
    columns = ("toy_separation", "toy_transient")

    @classmethod
    def version(cls) -> str:
        """The version of the beadcol-toy-engine distribution."""
        return __version__

    def run(self, scene: Scene, workdir: Path, progress: bool = False) -> Outcome:
        """The top bead at beadcol's sample times: response, separation, trajectory."""
        start = time.perf_counter()
        row = self.row(scene)
        criterion = self.options_of(scene)["separation"]
        row["toy_separation"] = criterion
        col, drv, run = scene.column, scene.drive, scene.run
        dt, _, _, n_trans, n_end = schedule(col, drv, run)
        row.update(dt=dt, steps=n_end, engine_version=self.version())
        if col.n_beads > MAX_BEADS:
            return self.failed(row, f"the toy engine takes at most {MAX_BEADS} beads")
        try:
            modes = _Modes(scene)
        except ValueError as err:  # a row with the reason, never an exception
            row["wall_time_s"] = time.perf_counter() - start
            return self.failed(row, str(err))
        row["toy_transient"] = modes.transient_left(n_trans * dt)
        s, d = col.rest_stiffness(drv.kind)
        xi_top, f_rest = col.rest_overlaps(drv.kind)[-1], col.mass * col.gravity
        first = 0 if run.trajectory else n_trans
        z, opened = [], math.nan
        chunk = max(64, VALUES_PER_CHUNK // col.n_beads)
        for begin in range(first, n_end + 1, chunk):
            t = np.arange(begin, min(begin + chunk, n_end + 1)) * dt
            q, v = modes.modal_state(t)
            u_top, v_top = modes.phi[-1] @ q, modes.phi[-1] @ v
            if col.n_beads > 1:
                u_below, v_below = modes.phi[-2] @ q, modes.phi[-2] @ v
            else:
                u_below, v_below = modes.driver(t)
            z.append(u_top)
            if run.separation and math.isnan(opened):
                dxi, dxidot = u_below - u_top, v_below - v_top
                if criterion == "force":
                    open_ = f_rest + s[-1] * dxi + d[-1] * dxidot <= 0.0
                else:
                    open_ = xi_top + dxi <= 0.0
                open_ &= t >= n_trans * dt
                if open_.any():
                    opened = float(t[np.argmax(open_)])
        u = np.concatenate(z)
        if run.response:
            rr, phase, spread = response_from_samples(
                u[n_trans - first :], n_trans, dt, drv.omega, drv.phase, drv.amplitude, run.window
            )
            row.update(reciprocal_response=rr, response_phase=phase, response_spread=spread)
        if run.separation:
            row["separated"] = not math.isnan(opened)
            row["separation_time"] = opened
        row["wall_time_s"] = time.perf_counter() - start
        trajectory = u + col.rest_heights(drv.kind)[-1] if run.trajectory else None
        return Outcome(row, trajectory)

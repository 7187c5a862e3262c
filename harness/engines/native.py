"""The native engine: the numba solver of ``beadcol.reference_solver`` (the main model)."""

from __future__ import annotations

import time
from dataclasses import fields
from functools import lru_cache
from pathlib import Path

import numpy as np

from beadcol.harness.engines import schemes
from beadcol.harness.engines.base import COLUMNS, Engine, Outcome
from beadcol.harness.engines.twin import error_columns
from beadcol.harness.progress import step_bar
from beadcol.harness.scene import Scene
from beadcol.reference_solver import accuracy, kernels
from beadcol.reference_solver.collision import collide
from beadcol.reference_solver.response import new_accumulator
from beadcol.reference_solver.solver import (
    CHUNK_BEAD_STEPS,
    ColumnState,
    Result,
    schedule,
    simulate,
)

# The columns a run's solver.Result gives (every field but the trajectory), in its order.
MEASURED = tuple(f.name for f in fields(Result) if f.name in COLUMNS)


# the schedule of a scene, computed once: short runs are repeated many times
_schedule = lru_cache(maxsize=64)(schedule)


def time_run(scene: Scene, workdir: Path | None = None) -> dict:
    """Time the kernels' sweeps of one run from rest, for the speed study (no workdir used).

    The step schedule, which ``simulate`` computes first, is left out (at large N it costs
    more than a short run); call it once untimed first, so that numba loads the kernels.

    Returns ``seconds`` (wall) and ``cpu_seconds`` (this thread) of the sweeps, ``steps``,
    ``dt`` (s) and ``z_top``, the top bead's final height (m).
    """
    col, drv = scene.column, scene.drive
    dt, _, _, _, steps = _schedule(col, drv, scene.run)
    state = ColumnState(col, drv, dt)
    acc, win, sep = new_accumulator(), np.zeros(4), np.array([-1.0])
    chunk = max(1, CHUNK_BEAD_STEPS // (col.n_beads + 1))
    start, cpu = time.perf_counter(), time.thread_time()
    while state.step < steps:
        todo = min(chunk, steps - state.step)
        status, n = state.advance(
            todo, window=(0, steps, True), acc=acc, win=win, sep0=-1, separation=sep
        )
        if status != kernels.OK:
            raise RuntimeError(f"native N = {col.n_beads}: kernel status {status} at step {n}")
    seconds, cpu = time.perf_counter() - start, time.thread_time() - cpu
    z_top = float(state.u[-1] + col.rest_heights(drv.kind)[-1])
    return {"seconds": seconds, "cpu_seconds": cpu, "steps": steps, "dt": dt, "z_top": z_top}


class NativeEngine(Engine):
    """The nonlinear discrete column, velocity Verlet in LAMMPS' order (numba)."""

    name = "native"
    description = "beadcol's numba solver of the discrete column"
    scheme = schemes.VERLET
    motion = "exact"  # the scheme variant (``solver.SCHEMES``)
    extrapolate = False  # report Richardson's extrapolation of dt and 2 dt (``accuracy``)
    reference = True  # under run.tolerance: the cheapest native scheme (``accuracy.cheapest``)

    time_run = staticmethod(time_run)  # the speed study: the kernels' sweeps timed

    @staticmethod
    def impact(column, setup: str, speed: float, workdir=None, steps_per_contact=400.0):
        """Run one impact on the kernels (``collision.collide``; no files: workdir unused)."""
        return collide(column, setup, speed, steps_per_contact)

    @classmethod
    def version(cls) -> str:
        """Beadcol's own version."""
        from beadcol import __version__

        return __version__

    def run(self, scene: Scene, workdir: Path, progress: bool = False) -> Outcome:
        """Integrate the column from rest; numerical trouble is a failed row.

        A measured response carries its error estimate (``accuracy``): the run at 2 dt too,
        and under ``run.tolerance`` the runs that choose dt.
        """
        row, bar = self.row(scene), step_bar if progress else None
        plan, motion, extrapolate, chosen, probes = None, self.motion, self.extrapolate, "", {}
        if scene.run.response and scene.run.tolerance is not None and self.reference:
            (motion, extrapolate), chosen, probes = accuracy.cheapest(scene)
            row["scheme"] = SCHEMES[motion, extrapolate]
        if scene.run.response:
            plan = accuracy.plan(scene, motion, bar, extrapolate, known=probes)
            res = plan.twin
        else:
            res = simulate(scene.column, scene.drive, scene.run, bar, self.motion)
        row.update({key: getattr(res, key) for key in MEASURED})
        row["engine_version"] = self.version()
        if plan is not None and res.status == "ok":
            row["wall_time_s"] = plan.seconds
            if plan.value is not None:
                row["reciprocal_response"], row["response_phase"] = plan.value
            error_columns(row, plan)
            if chosen:
                row["error_method"] = f"{chosen}; {row['error_method']}"
        return Outcome(row, res.trajectory)


class NativeSecant(NativeEngine):
    """The native twin of a driver moved by its secant velocity (LIGGGHTS' mesh wall).

    The driver is at the drive's position at t_n; the velocity entering the damping force is
    (u0(t_n) - u0(t_{n-1})) / dt, and 0 at t_0.
    """

    name = "native-secant"
    description = "native, the driver's velocity the secant of its positions (LIGGGHTS' wall)"
    scheme = schemes.SECANT
    motion = "secant"
    reference = False


class NativeEuler(NativeEngine):
    """The native twin of a driver advanced by forward Euler (Yade's HarmonicMotionEngine).

    The velocity entering the damping force is the drive's at t_n; the position is
    u0_{n+1} = u0_n + dt v0(t_n) from the drive's at t = 0.
    """

    name = "native-euler"
    description = "native, the driver advanced by forward Euler (Yade's harmonic motion)"
    scheme = schemes.EULER
    motion = "euler"
    reference = False


class NativeAhead(NativeEngine):
    """The native twin of KRATOS' scheme: symplectic Euler, the driver one step ahead.

    The forces on the state at t_n take the driver's position and velocity at t_{n+1}; the
    first kick is a full step, v_{1/2} = dt a_0.
    """

    name = "native-ahead"
    description = "native, symplectic Euler with the driver at t + dt (KRATOS' rigid face)"
    scheme = schemes.AHEAD
    motion = "ahead"
    reference = False


class NativePredictor(NativeEngine):
    """Velocity Verlet with the velocities in the damping predicted to the force's time.

    The damping force at t_n takes v^{n-1/2} + dt/2 a^{n-1} instead of LAMMPS' half-step
    v^{n-1/2}: second order for damped scenes (LAMMPS' order is first), at one more array.
    """

    name = "native-predictor"
    description = "native, second order with damping: damping velocities predicted to t_n"
    scheme = schemes.PREDICTOR
    motion = "predictor"
    reference = False


class NativeRichardson(NativePredictor):
    """The predictor's R^-1 and phase extrapolated from dt and 2 dt (Richardson, p = 2).

    Third order with damping, fourth without; the error estimate takes a third run at 4 dt,
    and 4 dt stays within the stability bound. The trajectory and the separation are the
    predictor's at dt; ``wall_time_s`` is the runs at dt and 2 dt.
    """

    name = "native-richardson"
    description = "native-predictor extrapolated to dt -> 0 from dt and 2 dt (Richardson)"
    scheme = schemes.RICHARDSON
    extrapolate = True


# the native engines, each the twin of its scheme (``schemes.SCHEMES``)
NATIVE = (NativeEngine, NativeSecant, NativeEuler, NativeAhead, NativePredictor)
SCHEMES = {(cls.motion, cls.extrapolate): cls.scheme for cls in (*NATIVE, NativeRichardson)}

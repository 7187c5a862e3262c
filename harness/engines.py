"""The engine contract: one resolved scene in, one result row out; the engine registry."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from reference_solver import linear, theory
from reference_solver.solver import simulate

from .scene import Scene

# The result columns every engine fills (CONTRACT.md), then the extras.
COLUMNS = [
    "scene_id", "engine", "status", "message", "n_beads", "drive_kind", "amplitude", "omega",
    "Omega", "b", "Gamma", "dt", "steps", "reciprocal_response", "response_phase",
    "response_spread", "separated", "wall_time_s", "lammps_version",
    "separation_time", "dt_bound", "clip_attractive", "length_convention", "pair_style",
    "window", "source",
]  # fmt: skip


def base_row(scene: Scene, engine: str) -> dict:
    """The scene's columns of a result row, before the engine's numbers."""
    col, drv = scene.column, scene.drive
    return {
        "scene_id": scene.scene_id, "engine": engine, "status": "ok", "message": "",
        "n_beads": col.n_beads, "drive_kind": drv.kind, "amplitude": drv.amplitude,
        "omega": drv.omega, "Omega": scene.Omega, "b": col.b, "Gamma": scene.Gamma,
        "dt": math.nan, "steps": 0, "reciprocal_response": math.nan,
        "response_phase": math.nan, "response_spread": math.nan, "separated": False,
        "wall_time_s": 0.0, "lammps_version": "", "separation_time": math.nan,
        "dt_bound": math.nan, "clip_attractive": col.clip_attractive,
        "length_convention": col.length_convention, "pair_style": scene.pair_style,
        "window": scene.run.window, "source": scene.source,
    }  # fmt: skip


def run_native(
    scene: Scene, workdir: Path, progress: bool = False
) -> tuple[dict, np.ndarray | None]:
    """The numba time-domain solver."""
    row = base_row(scene, "native")
    res = simulate(scene.column, scene.drive, scene.run, progress=progress)
    for key in ("status", "message", "dt", "dt_bound", "steps", "reciprocal_response",
                "response_phase", "response_spread", "separated", "separation_time",
                "wall_time_s"):  # fmt: skip
        row[key] = getattr(res, key)
    return row, res.trajectory


def _linear_criterion(row: dict) -> dict:
    """Separation predicted by the linear criterion Gamma >= R^-1."""
    row["separated"] = bool(row["Gamma"] >= row["reciprocal_response"])
    row["response_spread"] = 0.0
    return row


def run_linear(scene: Scene, workdir: Path, progress: bool = False) -> tuple[dict, None]:
    """Discrete linear response of the finite column (exact for vanishing amplitude)."""
    row = base_row(scene, "linear")
    start = time.perf_counter()
    h = linear.top_response(scene.column, scene.drive.kind, np.array([scene.drive.omega]))[0]
    row["reciprocal_response"], row["response_phase"] = 1.0 / abs(h), float(np.angle(h))
    row["wall_time_s"] = time.perf_counter() - start
    return _linear_criterion(row), None


def run_bessel(scene: Scene, workdir: Path, progress: bool = False) -> tuple[dict, None]:
    """Continuum (Bessel) theory at the scene's Omega and b."""
    row = base_row(scene, "bessel")
    start = time.perf_counter()
    rinv = complex(theory.reciprocal_response(scene.Omega, scene.column.b))
    row["reciprocal_response"], row["response_phase"] = abs(rinv), -float(np.angle(rinv))
    row["wall_time_s"] = time.perf_counter() - start
    return _linear_criterion(row), None


def run_lammps(scene: Scene, workdir: Path, progress: bool = False):
    """LAMMPS (GRANULAR package) through its Python module; deck and log kept in workdir."""
    from .lammps_engine import run_lammps as run

    return run(scene, workdir, progress)


# An engine takes a resolved scene, a folder for its files and a progress flag, and returns
# a result row and the top bead's z(t) (m, at t = n dt) when the scene asks for it.
Engine = Callable[[Scene, Path, bool], tuple[dict, "np.ndarray | None"]]
ENGINES: dict[str, Engine] = {
    "native": run_native, "lammps": run_lammps, "linear": run_linear, "bessel": run_bessel,
}  # fmt: skip


def run_engine(
    name: str, scene: Scene, workdir: Path | None = None, progress: bool = False
) -> tuple[dict, np.ndarray | None]:
    """Run one engine; an unexpected exception becomes a failed row, never a missing one."""
    try:
        return ENGINES[name](scene, Path(workdir or "."), progress)
    except Exception as err:  # noqa: BLE001 - every failure must become a row
        row = base_row(scene, name)
        row["status"], row["message"] = "failed", f"{type(err).__name__}: {err}"
        return row, None

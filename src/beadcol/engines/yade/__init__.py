"""Yade as an engine: a script of its own, the executable ``yade``, the same measurement.

The script (``column.py.tmpl``, rendered by ``script.render``) holds only what the scene
needs: the beads at their rest overlaps shifted to the driver's t = 0 position, the wall
(``utils.wall`` with ``Ig2_Wall_Sphere_ScGeom(hertzian=True)``) or the driven bead (a
sphere that is not dynamic), the law (``script.yade_coefficients``), gravity,
``NewtonIntegrator(damping=0.0)`` at the scene's dt, and a ``PyRunner`` recording the top
bead's z (and the body's below it) every step, written with every digit at the end.

Scheme: Yade's leapfrog is velocity Verlet in LAMMPS' order (forces from the positions at
t_n and the half-step velocities); the first step's kick is halved, so that the run starts
as velocity Verlet does. ``HarmonicMotionEngine`` sets the driver's velocity to
-A w sin(w t_n + phase) at t_n (with a ramp, a ``PyRunner`` sets the ramped drive's
velocity) and ``NewtonIntegrator`` moves it by dt times that velocity (forward Euler from
its exact t = 0 position): the scheme ``velocity-verlet-lammps+euler-drive`` for both drives
(the native twin ``native-euler``).
"""

from __future__ import annotations

import re
import shutil
import subprocess
import time
from functools import cache
from pathlib import Path

import numpy as np

from beadcol.engines.base import Engine, Outcome
from beadcol.engines.recorded import measure_heights, trouble
from beadcol.engines.yade.script import LAWS, Script, render, yade_coefficients
from beadcol.scene import Scene

__all__ = ["LAWS", "YadeEngine", "render", "yade_coefficients"]
EXECUTABLE = "yade"
SCHEME = "velocity-verlet-lammps+euler-drive"


@cache
def _probe() -> tuple[str, str]:
    """Return (version, why it cannot run) of the ``yade`` executable."""
    path = shutil.which(EXECUTABLE)
    if path is None:
        return "", f"{EXECUTABLE}: command not found (apt-get install yade)"
    try:
        done = subprocess.run([path, "--version"], capture_output=True, text=True, timeout=120,
                              stdin=subprocess.DEVNULL)  # fmt: skip
    except (OSError, subprocess.TimeoutExpired) as err:
        return "", f"{path} --version: {err}"
    found = re.search(r"Yade version:\s*(\S+)", done.stdout + done.stderr)
    if not found:
        return "", f"{path}: not Yade (no 'Yade version' in its --version output)"
    return found.group(1), ""


def last_error(text: str) -> str:
    """Return the last line of Yade's output that names an error (else its last line)."""
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    errors = [ln for ln in lines if re.search(r"Error|error|Exception|Traceback", ln)]
    return (errors or lines or ["no output"])[-1]


class YadeEngine(Engine):
    """Yade, the executable ``yade`` (``yade -n -x column.py``) on a script of its own."""

    name = "yade"
    description = "Yade DEM (executable yade): Hertz-Mindlin or ViscEl laws, a harmonic driver"
    scheme = SCHEME
    external = True
    timeout_s = 3600.0  # a run longer than this is a failed row
    columns = ("yade_version", "yade_law", "yade_run_s")

    @classmethod
    def version(cls) -> str:
        """Yade's version, from ``yade --version``."""
        return _probe()[0]

    @classmethod
    def unavailable(cls) -> str:
        """Why ``yade`` cannot run here ('' when it can)."""
        return _probe()[1]

    @classmethod
    def lacks(cls, scene: Scene) -> str:
        """Why Yade cannot express the scene's law ('' when it can)."""
        try:
            yade_coefficients(scene.column, scene.drive.kind)
        except ValueError as err:
            return str(err)
        return ""

    @classmethod
    def info(cls) -> list[str]:
        """Return the executable and the laws it expresses."""
        return [f"executable: {shutil.which(EXECUTABLE)}", f"laws: {LAWS}"]

    def run(self, scene: Scene, workdir: Path, progress: bool = False) -> Outcome:
        """Run the script with ``yade``; one row, and z(t) of the top bead if asked."""
        row = self.row(scene)
        row["yade_version"] = row["engine_version"] = self.version()
        start = time.perf_counter()
        folder = Path(workdir).resolve() / f"{self.name}_{scene.scene_id}"
        where = f"Yade {row['engine_version']}"

        def failed(reason: str) -> Outcome:
            row["wall_time_s"] = time.perf_counter() - start
            return self.failed(row, reason)

        try:
            script = render(scene, folder)
        except ValueError as err:
            return failed(str(err))
        row["yade_law"] = ("Law2_ScGeom_MindlinPhys_Mindlin" if script.law == "hertz"
                           else "Law2_ScGeom_ViscElPhys_Basic")  # fmt: skip
        row["dt"], row["steps"] = script.dt, script.steps
        try:
            z, below = self.simulate(script, self.timeout_s)
        except RuntimeError as err:
            return failed(f"{where}: {err} (script {script.path})")
        row["wall_time_s"] = time.perf_counter() - start
        row["yade_run_s"] = float((folder / "run_seconds.txt").read_text())
        return self.measure(row, scene, script, z, below)

    @staticmethod
    def simulate(script: Script, timeout_s: float) -> tuple[np.ndarray, np.ndarray | None]:
        """Run yade on the script; the recorded heights (m) at steps 0..n (and the body's below)."""
        folder = script.path.parent
        record = folder / "top.txt"
        record.unlink(missing_ok=True)
        command = [EXECUTABLE, "-n", "-j", "1", "-x", script.path.name]
        try:
            done = subprocess.run(command, cwd=folder, capture_output=True, text=True,
                                  timeout=timeout_s, stdin=subprocess.DEVNULL)  # fmt: skip
        except FileNotFoundError:
            raise RuntimeError(f"{EXECUTABLE}: command not found") from None
        except subprocess.TimeoutExpired:
            raise RuntimeError(f"timed out after {timeout_s:.6g} s") from None
        (folder / "yade.log").write_text(done.stdout + done.stderr)
        if done.returncode != 0 or not record.exists():
            why = last_error(done.stderr or done.stdout)
            raise RuntimeError(f"exit status {done.returncode}: {why}")
        values = np.loadtxt(record, ndmin=2)
        if values.shape[0] != script.steps + 1:
            raise RuntimeError(f"recorded {values.shape[0]} samples, expected {script.steps + 1}")
        return values[:, 0], (values[:, 1] if script.below else None)

    def measure(self, row, scene: Scene, script: Script, z, below) -> Outcome:
        """Measure the recorded heights as every external code's are."""
        below = below if scene.column.n_beads > 1 else None  # (the driver, for one bead)
        why = trouble(z, below, scene, script.dt)
        if why:
            return self.failed(row, f"Yade: {why} (script {script.path})")
        return measure_heights(row, scene, script.dt, script.first_measured, z, below)

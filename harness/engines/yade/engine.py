"""Yade as an engine: a script of its own, the executable ``yade``, the same measurement.

The script (``column.py.tmpl``, rendered by ``inputs.render``) holds only what the scene
needs: the beads at their rest overlaps shifted to the driver's t = 0 position, the wall
(``utils.wall`` with ``Ig2_Wall_Sphere_ScGeom(hertzian=True)``) or the driven bead (a
sphere that is not dynamic), the law (``inputs.yade_coefficients``), gravity,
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

import shutil
from pathlib import Path

import numpy as np

from beadcol.harness.engines import schemes
from beadcol.harness.engines.base import Row
from beadcol.harness.engines.external import ExternalCode, read_record, reason, time_loop
from beadcol.harness.engines.process import (
    ask_banner,
    failure,
    probe_cache,
    resolve,
    run_code,
)
from beadcol.harness.engines.yade.inputs import LAWS, Script, render, yade_coefficients
from beadcol.harness.scene import Scene

EXECUTABLE = "yade"


@probe_cache
def _probe() -> tuple[str, str]:
    """Return (version, why it cannot run) of the ``yade`` executable.

    A probe that a signal or its time limit ended twice is not cached (``probe_cache``).
    """
    path = shutil.which(EXECUTABLE)
    if path is None:
        return "", f"{EXECUTABLE}: command not found (apt-get install yade)"
    _, found, why = ask_banner([path, "--version"], r"Yade version:\s*(\S+)", "Yade", 120)
    if not found:
        return "", why
    return found.group(1), ""


class YadeEngine(ExternalCode):
    """Yade, the executable ``yade`` (``yade -n -x column.py``) on a script of its own."""

    name = "yade"
    description = "Yade DEM (executable yade): Hertz-Mindlin or ViscEl laws, a harmonic driver"
    scheme = schemes.EULER
    label = "Yade"
    inputs_name = "script"
    columns = ("yade_version", "yade_law", "yade_run_s", "engine_command")
    loop_column = "yade_run_s"

    time_run = classmethod(time_loop)  # the speed study: its own loop time (loop_column)

    probe = staticmethod(_probe)

    @classmethod
    def lacks(cls, scene: Scene) -> str:
        """Why Yade cannot express the scene: a law it lacks (``inputs.yade_coefficients``)."""
        return reason(yade_coefficients, scene.column, scene.drive.kind)

    @classmethod
    def commands(cls) -> list[str]:
        """Return the executable, resolved on PATH, with the options it runs with."""
        return [*resolve([EXECUTABLE]), "-n", "-j", "1", "-x"]

    @classmethod
    def info(cls) -> list[str]:
        """Return the executable and the laws it expresses."""
        return [f"runs: {cls.command_text()} column.py", f"laws: {LAWS}"]

    def write(self, scene: Scene, folder: Path) -> Script:
        """Write the scene's script and its heights (``inputs.render``)."""
        return render(scene, folder)

    def describe(self, row: Row, scene: Scene, inputs: Script) -> None:
        """Fill Yade's version and the contact law class the script uses."""
        row["yade_version"] = row["engine_version"]
        row["yade_law"] = ("Law2_ScGeom_MindlinPhys_Mindlin" if inputs.law == "hertz"
                           else "Law2_ScGeom_ViscElPhys_Basic")  # fmt: skip

    def simulate(self, inputs: Script) -> tuple[np.ndarray, np.ndarray | None]:
        """Run yade on the script; the recorded heights (m) at steps 0..n (and the one's below)."""
        folder = inputs.path.parent
        (folder / "top.txt").unlink(missing_ok=True)
        command = [*self.commands(), inputs.path.name]
        done = run_code(command, folder, self.timeout_s, "yade.log")
        if done.returncode != 0:  # (Yade's output names errors it survives, too)
            raise RuntimeError(failure(done))
        return read_record(folder / "top.txt", inputs.steps, inputs.below)

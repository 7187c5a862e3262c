"""KRATOS Multiphysics' DEM application as an engine, run in a subprocess per scene.

The inputs (``inputs.write_inputs``: the beads as ``SphericParticle3D`` in an .mdpa, the wall
as one ``RigidFace3D3N`` moving as an exact sinusoid, ``MaterialsDEM.json`` with
``DEM_D_Hertz_viscous_Coulomb``, the project parameters) go into ``kratos_SCENEID/`` of the
work folder; ``runner.py`` beside this module runs them with ``sys.executable`` there,
recording the top bead's height at every step, which is measured by the same code as every
time-domain engine (``measure.measure_heights``).

KRATOS' scheme: symplectic Euler (``v += dt F / m``, then ``x += dt v``) from rest, the forces
on the state at t_n computed with the rigid face already moved to t_{n+1} (position and
velocity): leapfrog with the wall one step ahead, first kick a full step.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from functools import cache
from importlib import metadata, util
from pathlib import Path

import numpy as np

from beadcol.engines.base import Engine, Outcome
from beadcol.engines.kratos.inputs import Inputs, kratos_material, lacks, write_inputs
from beadcol.engines.recorded import measure_heights, trouble
from beadcol.scene import Scene

__all__ = ["KratosEngine", "kratos_material", "write_inputs"]
RUNNER = Path(__file__).with_name("runner.py")
DISTRIBUTIONS = ("KratosMultiphysics", "KratosDEMApplication")
GAMMA_RTOL = 1e-9  # KRATOS' damping ratio against the scene's (the fit's granularity: 1e-13)


@cache
def _probe() -> tuple[str, str]:
    """(version, why KRATOS cannot run here): the distributions, then an import in a subprocess."""
    try:
        versions = [metadata.version(name) for name in DISTRIBUTIONS]
    except metadata.PackageNotFoundError as err:
        return "", f"{err.name} is not installed (pip install {' '.join(DISTRIBUTIONS)})"
    version = versions[0] if len(set(versions)) == 1 else ", ".join(versions)
    if util.find_spec("KratosMultiphysics") is None:
        return version, "the KratosMultiphysics module cannot be found"
    try:
        done = subprocess.run([sys.executable, "-c", "import KratosMultiphysics.DEMApplication"],
                              capture_output=True, text=True, timeout=120,
                              stdin=subprocess.DEVNULL)  # fmt: skip
    except (OSError, subprocess.TimeoutExpired) as err:
        return version, f"importing KratosMultiphysics.DEMApplication: {err}"
    if done.returncode != 0:
        return version, f"importing KratosMultiphysics.DEMApplication: {last_line(done.stderr)}"
    return version, ""


def last_line(text: str) -> str:
    """Return the last non-empty line of a program's output (its error), spaces collapsed."""
    lines = [" ".join(line.split()) for line in text.splitlines() if line.strip()]
    return lines[-1] if lines else "no output"


class KratosEngine(Engine):
    """KRATOS DEM (DEM_D_Hertz_viscous_Coulomb, symplectic Euler) on a vibrating wall."""

    name = "kratos"
    description = "KRATOS Multiphysics DEM application, in a subprocess"
    scheme = "symplectic-euler+wall-ahead"
    external = True
    timeout_s = 3600.0  # a run longer than this is a failed row
    columns = ("kratos_version", "kratos_e_pair", "kratos_e_wall")

    @classmethod
    def version(cls) -> str:
        """KRATOS' version (of KratosMultiphysics and KratosDEMApplication)."""
        return _probe()[0]

    @classmethod
    def unavailable(cls) -> str:
        """Why KRATOS cannot run here ('' when it can)."""
        return _probe()[1]

    @classmethod
    def lacks(cls, scene: Scene) -> str:
        """Why KRATOS cannot express the scene: a bead drive, a ramp, a law it lacks."""
        return lacks(scene)

    @classmethod
    def info(cls) -> list[str]:
        """Name the contact law and the scheme KRATOS runs."""
        return ["law: DEM_D_Hertz_viscous_Coulomb (Hertz; damping none, restitution, tsuji)",
                "scheme: symplectic Euler, the wall at t_{n+1} in the force at t_n"]  # fmt: skip

    def run(self, scene: Scene, workdir: Path, progress: bool = False) -> Outcome:
        """One row, and the top bead's z(t) when the scene asks for it."""
        row = self.row(scene)
        row["kratos_version"] = row["engine_version"] = self.version()
        start = time.perf_counter()
        folder = Path(workdir) / f"{self.name}_{scene.scene_id}"

        def failed(reason: str) -> Outcome:
            row["wall_time_s"] = time.perf_counter() - start
            return self.failed(row, reason)

        try:
            inputs = write_inputs(scene, folder)
        except ValueError as err:
            return failed(str(err))
        row["dt"], row["steps"] = inputs.dt, inputs.steps
        row["kratos_e_pair"] = inputs.material.e_pair
        row["kratos_e_wall"] = inputs.material.e_wall
        try:
            z, below = self.simulate(inputs, self.timeout_s)
        except RuntimeError as err:
            return failed(f"KRATOS {row['engine_version']}: {err} (inputs {inputs.folder})")
        row["wall_time_s"] = time.perf_counter() - start
        why = trouble(z, below, scene, inputs.dt)
        if why:
            return self.failed(row, f"KRATOS: {why} (inputs {inputs.folder})")
        return measure_heights(row, scene, inputs.dt, inputs.first_measured, z, below)

    def simulate(self, inputs: Inputs, timeout_s: float) -> tuple[np.ndarray, np.ndarray | None]:
        """Run the runner on the inputs; the recorded heights (m). RuntimeError: why not."""
        folder = inputs.folder
        for name in ("top.txt", "gamma.json"):
            (folder / name).unlink(missing_ok=True)
        env = {**os.environ, "OMP_NUM_THREADS": "1"}
        begun = time.monotonic()
        try:
            done = subprocess.run([sys.executable, str(RUNNER)], cwd=folder, capture_output=True,
                                  text=True, timeout=timeout_s, stdin=subprocess.DEVNULL,
                                  env=env)  # fmt: skip
        except subprocess.TimeoutExpired:
            raise RuntimeError(f"timed out after {time.monotonic() - begun:.0f} s") from None
        (folder / "kratos.log").write_text(done.stdout + done.stderr)
        if done.returncode != 0:
            raise RuntimeError(f"exit status {done.returncode}: {last_line(done.stderr)}")
        gamma = json.loads((folder / "gamma.json").read_text())
        material = inputs.material
        for contact, wanted in (("pair", material.gamma_pair), ("wall", material.gamma_wall)):
            if abs(gamma[contact] - wanted) > GAMMA_RTOL * wanted:
                raise RuntimeError(f"KRATOS derived the {contact} damping ratio "
                                   f"{gamma[contact]:.17g}, not {wanted:.17g}")  # fmt: skip
        values = np.loadtxt(folder / "top.txt", ndmin=2)
        if values.shape[0] != inputs.steps + 1:
            raise RuntimeError(f"recorded {values.shape[0]} samples, expected {inputs.steps + 1}")
        return values[:, 0], (values[:, 1] if inputs.record_below else None)

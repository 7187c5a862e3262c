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
import sys
from importlib import metadata, util
from pathlib import Path

import numpy as np

from beadcol.harness.engines import schemes
from beadcol.harness.engines.base import Row
from beadcol.harness.engines.external import ExternalCode, read_record, reason, time_loop
from beadcol.harness.engines.kratos.inputs import Inputs, check, write_inputs
from beadcol.harness.engines.process import TransientProbe, ask, failure, probe_cache, run_code
from beadcol.harness.scene import Scene

RUNNER = Path(__file__).with_name("runner.py")
DISTRIBUTIONS = ("KratosMultiphysics", "KratosDEMApplication")
GAMMA_RTOL = 1e-9  # KRATOS' damping ratio against the scene's (the fit's granularity: 1e-13)


@probe_cache
def _probe() -> tuple[str, str]:
    """(version, why KRATOS cannot run here): the distributions, then an import in a subprocess.

    An import that a signal or its time limit ended twice is not cached (``probe_cache``).
    """
    try:
        versions = [metadata.version(name) for name in DISTRIBUTIONS]
    except metadata.PackageNotFoundError as err:
        return "", f"{err.name} is not installed (pip install {' '.join(DISTRIBUTIONS)})"
    version = versions[0] if len(set(versions)) == 1 else ", ".join(versions)
    if util.find_spec("KratosMultiphysics") is None:
        return version, "the KratosMultiphysics module cannot be found"
    try:
        done = ask([sys.executable, "-c", "import KratosMultiphysics.DEMApplication"], 120)
    except TransientProbe:
        raise
    except RuntimeError as err:
        return version, f"importing KratosMultiphysics.DEMApplication: {err}"
    if done.returncode != 0:
        return version, f"importing KratosMultiphysics.DEMApplication: {failure(done)}"
    return version, ""


class KratosEngine(ExternalCode):
    """KRATOS DEM (DEM_D_Hertz_viscous_Coulomb, symplectic Euler) on a vibrating wall."""

    name = "kratos"
    description = "KRATOS Multiphysics DEM application, in a subprocess"
    scheme = schemes.AHEAD
    label = "KRATOS"
    columns = ("kratos_version", "kratos_e_pair", "kratos_e_wall", "kratos_run_s",
               "engine_command")  # fmt: skip
    loop_column = "kratos_run_s"

    time_run = classmethod(time_loop)  # the speed study: its own loop time (loop_column)

    probe = staticmethod(_probe)

    @classmethod
    def lacks(cls, scene: Scene) -> str:
        """Why KRATOS cannot express the scene: a bead drive, a ramp, a law (``inputs.check``)."""
        return reason(check, scene)

    @classmethod
    def info(cls) -> list[str]:
        """Name the contact law and the scheme KRATOS runs."""
        return ["law: DEM_D_Hertz_viscous_Coulomb (Hertz; damping none, restitution, tsuji)",
                "scheme: symplectic Euler, the wall at t_{n+1} in the force at t_n",
                f"runs: {cls.command_text()}"]  # fmt: skip

    @classmethod
    def commands(cls) -> list[str]:
        """Return this Python (absolute path) on the runner beside the module."""
        return [os.path.abspath(sys.executable), str(RUNNER)]

    def write(self, scene: Scene, folder: Path) -> Inputs:
        """Write the .mdpa files, materials and parameters (``inputs.write_inputs``)."""
        return write_inputs(scene, folder)

    def describe(self, row: Row, scene: Scene, inputs: Inputs) -> None:
        """Fill KRATOS' version and the restitution coefficients it is given."""
        row["kratos_version"] = row["engine_version"]
        row["kratos_e_pair"] = inputs.material.e_pair
        row["kratos_e_wall"] = inputs.material.e_wall

    def simulate(self, inputs: Inputs) -> tuple[np.ndarray, np.ndarray | None]:
        """Run the runner on the inputs; the recorded heights (m). RuntimeError: why not."""
        folder = inputs.path.parent
        for name in ("top.txt", "gamma.json"):
            (folder / name).unlink(missing_ok=True)
        env = {**os.environ, "OMP_NUM_THREADS": "1"}
        done = run_code(self.commands(), folder, self.timeout_s, "kratos.log", env)
        if done.returncode != 0:
            raise RuntimeError(failure(done))
        try:
            gamma = json.loads((folder / "gamma.json").read_bytes().decode("utf-8", "replace"))
            gamma = {c: float(gamma[c]) for c in ("pair", "wall")}
        except (OSError, ValueError, TypeError, KeyError) as err:
            raise RuntimeError(f"the runner's gamma.json does not read: {err}") from None
        material = inputs.material
        for contact, wanted in (("pair", material.gamma_pair), ("wall", material.gamma_wall)):
            if not abs(gamma[contact] - wanted) <= GAMMA_RTOL * wanted:
                raise RuntimeError(f"KRATOS derived the {contact} damping ratio "
                                   f"{gamma[contact]:.17g}, not {wanted:.17g}")  # fmt: skip
        return read_record(folder / "top.txt", inputs.steps, inputs.record_below)

"""ESyS-Particle as an engine: its script ``column.py`` on the column protocol's files.

Per row beadcol writes ``input.json`` (``protocol``) into the row's folder and runs
``mpirun --allow-run-as-root --oversubscribe -np 2 esysparticle guard.py column.py
input.json output.txt`` there (one worker and the master; every program by absolute path,
Debian's ``/usr/bin/mpirun`` before any other on ``PATH``) through ``process.run_code``: a
process group of its own, ended (SIGTERM, then SIGKILL) at ``timeout_s`` with every MPI rank.
``guard.py`` makes a Python error in the script end the job at once (ESyS would hang).
The record ``output.txt`` is read as a command engine's (``protocol.read_output``).

Scheme: ESyS integrates symplectic Euler (v += F/m dt, x += v dt, forces at t_n, the first
kick a full dt) and the script moves the driver to z0(t_{n+1}), v0(t_{n+1}) (the clock
t += dt) before each step: ``symplectic-euler+wall-ahead``, the native twin ``native-ahead``.
"""

from __future__ import annotations

import os
import shutil
from importlib import resources
from pathlib import Path

import numpy as np

from beadcol.harness.engines import schemes
from beadcol.harness.engines.base import Row
from beadcol.harness.engines.esys import column
from beadcol.harness.engines.external import ExternalCode, time_loop
from beadcol.harness.engines.process import ERROR_MARK, ask, failure, probe_cache, run_code
from beadcol.harness.engines.protocol import (
    INPUT,
    OUTPUT,
    Inputs,
    read_output,
    scene_input,
    write_inputs,
)
from beadcol.harness.scene import Scene

LAUNCHER = "esysparticle"
SYSTEM_BIN = "/usr/bin"  # Debian's esysparticle and mpirun: before a venv's on PATH
PACKAGE = "esys-particle"  # Debian's package
INSTALL = f"apt-get install {PACKAGE}"
MPI_OPTIONS = ("--allow-run-as-root", "--oversubscribe", "-np", "2")  # master + 1 worker


def _which(name: str) -> str | None:
    """Return the absolute path of a program: /usr/bin's first, then PATH's."""
    path = os.environ.get("PATH", "")
    found = shutil.which(name, path=os.pathsep.join([SYSTEM_BIN, path]))
    return os.path.abspath(found) if found else None


@probe_cache
def _probe() -> tuple[str, str]:
    """Return (version, why it cannot run): esysparticle and mpirun present, the version."""
    launcher, mpirun = _which(LAUNCHER), _which("mpirun")
    if launcher is None:
        return "", f"{LAUNCHER}: command not found ({INSTALL})"
    if mpirun is None:
        return "", f"mpirun: command not found ({INSTALL} brings openmpi-bin)"
    dpkg = shutil.which("dpkg-query")
    version = ""
    if dpkg is not None:
        done = ask([dpkg, "-W", "-f", "${Version}", PACKAGE])
        if done.returncode == 0:
            version = done.output.strip().split("+")[0]  # 2.3.5+dfsg2-6+b1 -> 2.3.5
    return version or "unknown", ""


def script(name: str) -> str:
    """Return the path of a script shipped in this package (``column.py``, ``guard.py``)."""
    return str(resources.files(__package__).joinpath(name))


class EsysEngine(ExternalCode):
    """ESyS-Particle 2.3.5 (Debian), ``esysparticle`` under ``mpirun`` on ``column.py``."""

    name = "esys"
    description = "ESyS-Particle (esysparticle under mpirun): Hertz or Hooke, a driven bead or wall"
    model = "discrete"
    scheme = schemes.AHEAD
    label = "ESyS-Particle"
    inputs_name = "input"
    columns = ("esys_version", "esys_run_s", "engine_command")
    loop_column = "esys_run_s"
    timeout_s = 3600.0

    time_run = classmethod(time_loop)  # the speed study: its own loop time (loop_column)

    probe = staticmethod(_probe)

    @classmethod
    def lacks(cls, scene: Scene) -> str:
        """Why ESyS cannot express the scene (``column.lacks`` on its input file's content)."""
        try:
            data = scene_input(scene, cls.scheme)
        except ValueError as err:
            return str(err)
        return column.lacks(data)

    @classmethod
    def commands(cls) -> list[str]:
        """Return mpirun, its options, esysparticle and the guard and the script (absolute)."""
        mpirun, launcher = _which("mpirun") or "mpirun", _which(LAUNCHER) or LAUNCHER
        return [mpirun, *MPI_OPTIONS, launcher, script("guard.py"), script("column.py")]

    @classmethod
    def info(cls) -> list[str]:
        """Return the command line and the laws ESyS runs."""
        return [f"runs: {cls.command_text()} {INPUT} {OUTPUT}",
                "laws: Hertz (HertzianElastic; HertzianViscoElastic, q = 1/2, clipped; "
                "HertzMindlinVisco, q = 1/4: restitution, tsuji, unclipped), "
                "bead drive; Hooke undamped (NRotElastic; NRotElasticWall)"]  # fmt: skip

    def write(self, scene: Scene, folder: Path) -> Inputs:
        """Write the scene's ``input.json`` into folder (``protocol.write_inputs``)."""
        return write_inputs(scene, folder, self.scheme)

    def describe(self, row: Row, scene: Scene, inputs: Inputs) -> None:
        """Fill ESyS' version."""
        row["esys_version"] = row["engine_version"]

    def simulate(self, inputs: Inputs) -> tuple[np.ndarray, np.ndarray | None]:
        """Run ESyS on the input; the heights (m) it recorded at steps 0..n."""
        folder = inputs.path.parent
        for name in (OUTPUT, "run_seconds.txt"):
            (folder / name).unlink(missing_ok=True)
        done = run_code([*self.commands(), INPUT, OUTPUT], folder, self.timeout_s, "screen.txt")
        if done.returncode != 0:
            raise RuntimeError(failure(done, ERROR_MARK + "|^esys column.py:"))
        return read_output(folder / OUTPUT, inputs)

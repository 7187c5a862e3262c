"""The native engine: the numba solver of ``beadcol.model`` (the main model)."""

from __future__ import annotations

from pathlib import Path

from beadcol.engines.base import Engine, Outcome
from beadcol.model.solver import simulate
from beadcol.scene import Scene

MEASURED = (
    "status", "message", "dt", "dt_bound", "steps", "reciprocal_response", "response_phase",
    "response_spread", "separated", "separation_time", "wall_time_s",
)  # fmt: skip


class NativeEngine(Engine):
    """The nonlinear discrete column, velocity Verlet in LAMMPS' order (numba)."""

    name = "native"
    description = "beadcol's numba solver of the discrete column"
    scheme = "velocity-verlet-lammps"

    @classmethod
    def version(cls) -> str:
        """Beadcol's own version."""
        from beadcol import __version__

        return __version__

    def run(self, scene: Scene, workdir: Path, progress: bool = False) -> Outcome:
        """Integrate the column from rest; numerical trouble is a failed row."""
        row = self.row(scene)
        res = simulate(scene.column, scene.drive, scene.run, progress=progress)
        row.update({key: getattr(res, key) for key in MEASURED})
        row["engine_version"] = self.version()
        return Outcome(row, res.trajectory)

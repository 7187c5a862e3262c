"""The bessel engine: the continuum theory of the column, in closed form where one exists.

Viscoelastic (or undamped) Hertz: the Bessel solution of Poeschel and Schwager; Hooke with
a constant dashpot (or undamped): the trigonometric solution of the uniform column. Other
laws (damping growing with depth) have no closed form: a failed row says so.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from beadcol.engines.base import Engine, Outcome
from beadcol.engines.linear import linear_criterion
from beadcol.model import theory
from beadcol.scene import Scene


class BesselEngine(Engine):
    """The continuum limit of the linear column: R^-1(Omega) in closed form."""

    name = "bessel"
    description = "continuum theory (Bessel for Hertz, trigonometric for Hooke) at Omega"
    time_domain = False
    model = "continuum"

    def run(self, scene: Scene, workdir: Path, progress: bool = False) -> Outcome:
        """R^-1 and phase at the scene's Omega (and b)."""
        row = self.row(scene)
        start = time.perf_counter()
        rinv = theory.continuum_reciprocal_response(scene.column, scene.Omega)
        if rinv is None:
            law = scene.column.contact_law.name
            return self.failed(row, f"no closed-form continuum theory of the law {law} (only "
                               "for viscoelastic Hertz and a uniform Hooke column)")  # fmt: skip
        rinv = complex(rinv)
        row["reciprocal_response"], row["response_phase"] = abs(rinv), -float(np.angle(rinv))
        row["wall_time_s"] = time.perf_counter() - start
        return Outcome(linear_criterion(row), None)

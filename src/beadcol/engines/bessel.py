"""The bessel engine: the continuum theory of the column, in closed form where one exists.

Viscoelastic (or undamped) Hertz: the Bessel solution of Poeschel and Schwager; Hooke with
a constant dashpot (or undamped): the trigonometric solution of the uniform column; any
other law: the continuum equation solved numerically (``theory.numerical_reciprocal_response``).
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
    description = "continuum theory at Omega (Bessel, trigonometric, or solved numerically)"
    time_domain = False
    model = "continuum"

    def run(self, scene: Scene, workdir: Path, progress: bool = False) -> Outcome:
        """R^-1 and phase at the scene's Omega (and b)."""
        row = self.row(scene)
        start = time.perf_counter()
        rinv = complex(theory.continuum_reciprocal_response(scene.column, scene.Omega))
        row["reciprocal_response"], row["response_phase"] = abs(rinv), -float(np.angle(rinv))
        row["wall_time_s"] = time.perf_counter() - start
        return Outcome(linear_criterion(row), None)

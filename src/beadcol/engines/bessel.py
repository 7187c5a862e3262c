"""The bessel engine: the continuum (Bessel) theory of Poeschel and Schwager."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from beadcol.engines.base import Engine, Outcome
from beadcol.engines.linear import linear_criterion
from beadcol.model import theory
from beadcol.scene import Scene


class BesselEngine(Engine):
    """The continuum limit of the linear column: R^-1(Omega; b) in closed form."""

    name = "bessel"
    description = "continuum (Bessel) theory at the scene's Omega and b"
    time_domain = False
    model = "continuum"

    def run(self, scene: Scene, workdir: Path, progress: bool = False) -> Outcome:
        """R^-1 and phase at the scene's Omega and b."""
        row = self.row(scene)
        start = time.perf_counter()
        rinv = complex(theory.reciprocal_response(scene.Omega, scene.column.b))
        row["reciprocal_response"], row["response_phase"] = abs(rinv), -float(np.angle(rinv))
        row["wall_time_s"] = time.perf_counter() - start
        return Outcome(linear_criterion(row), None)

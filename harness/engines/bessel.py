"""The bessel engine: the continuum theory of the column, in closed form where one exists.

Viscoelastic (or undamped) Hertz: the Bessel solution of Poeschel and Schwager; Hooke with
a constant dashpot (or undamped): the trigonometric solution of the uniform column; any
other law: the continuum equation solved numerically (``theory.numerical_reciprocal_response``).
"""

from __future__ import annotations

import numpy as np

from beadcol.harness.engines.linear import ResponseEngine
from beadcol.harness.scene import Scene
from beadcol.reference_solver import theory


class BesselEngine(ResponseEngine):
    """The continuum limit of the linear column: R^-1(Omega)."""

    name = "bessel"
    description = "continuum theory at Omega (Bessel, trigonometric, or solved numerically)"
    model = "continuum"

    def response(self, scene: Scene) -> tuple[float, float]:
        """Return |R^-1| and -arg R^-1 of the continuum at the scene's Omega (and b)."""
        rinv = complex(theory.continuum_reciprocal_response(scene.column, scene.Omega))
        return abs(rinv), -float(np.angle(rinv))

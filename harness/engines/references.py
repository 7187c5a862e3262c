"""The reference engines, evaluated at the drive frequency instead of integrated.

``linear``: the exact discrete linear response of the finite column.

``bessel``: viscoelastic (or undamped) Hertz by the Bessel solution of Poeschel and Schwager;
Hooke with a constant dashpot (or undamped) by the trigonometric solution of the uniform
column; any other law by the continuum equation solved numerically
(``theory.numerical_reciprocal_response``).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from beadcol.harness.engines.base import Engine, Outcome, Row
from beadcol.harness.scene import Scene
from beadcol.reference_solver import linear, theory


def linear_criterion(row: Row) -> Row:
    """Separation as the linear criterion predicts it: Gamma >= |R^-1|."""
    row["separated"] = bool(row["Gamma"] >= row["reciprocal_response"])
    row["response_spread"] = 0.0
    return row


class ResponseEngine(Engine):
    """An engine that evaluates the response at the drive frequency instead of integrating."""

    time_domain = False

    def response(self, scene: Scene) -> tuple[float, float]:
        """Return |R^-1| and the top bead's phase (rad) at the scene's drive."""
        raise NotImplementedError

    def run(self, scene: Scene, workdir: Path, progress: bool = False) -> Outcome:
        """R^-1 and phase at the scene's drive, and the linear criterion of separation."""
        row = self.row(scene)
        start = time.perf_counter()
        row["reciprocal_response"], row["response_phase"] = self.response(scene)
        row["wall_time_s"] = time.perf_counter() - start
        return Outcome(linear_criterion(row), None)


class LinearEngine(ResponseEngine):
    """The column linearised about rest: R^-1 at the drive frequency, exact at small A0."""

    name = "linear"
    description = "discrete linear response of the finite column (exact for vanishing amplitude)"
    model = "linear"

    def response(self, scene: Scene) -> tuple[float, float]:
        """Return 1/|H| and arg H of the discrete linear column at the scene's omega."""
        omega = np.array([scene.drive.omega])
        h = linear.top_response(scene.column, scene.drive.kind, omega)[0]
        return 1.0 / abs(h), float(np.angle(h))


class BesselEngine(ResponseEngine):
    """The continuum limit of the linear column: R^-1(Omega)."""

    name = "bessel"
    description = "continuum theory at Omega (Bessel, trigonometric, or solved numerically)"
    model = "continuum"

    def response(self, scene: Scene) -> tuple[float, float]:
        """Return |R^-1| and -arg R^-1 of the continuum at the scene's Omega (and b)."""
        rinv = complex(theory.continuum_reciprocal_response(scene.column, scene.Omega))
        return abs(rinv), -float(np.angle(rinv))

"""Engines that disagree on purpose: the native solver with a planted error.

They declare native's model and scheme, so beadcol holds them to native at round-off: a
verdict must fail them. Campaign workers find them as ``planted:ScaledModulus`` with this
folder on PYTHONPATH (the tests set it).
"""

from __future__ import annotations

from pathlib import Path

from beadcol.harness.engines import Outcome
from beadcol.harness.engines.native import NativeEngine
from beadcol.harness.scene import Scene

MODULUS_FACTOR = 1 + 1e-7  # R^-1 times this
PHASE_SHIFT = 1e-5  # rad added to the phase


class ScaledModulus(NativeEngine):
    """Native, its R^-1 multiplied by 1 + 1e-7 (the phase right)."""

    name = "planted-modulus"
    description = "native with R^-1 times 1 + 1e-7 (a planted disagreement)"

    def run(self, scene: Scene, workdir: Path, progress: bool = False) -> Outcome:
        """Native's row, R^-1 scaled."""
        row, trajectory = super().run(scene, workdir, progress)
        row["reciprocal_response"] *= MODULUS_FACTOR
        return Outcome(row, trajectory)


class ShiftedPhase(NativeEngine):
    """Native, its phase shifted by 1e-5 rad (R^-1 right)."""

    name = "planted-phase"
    description = "native with the phase plus 1e-5 rad (a planted disagreement)"

    def run(self, scene: Scene, workdir: Path, progress: bool = False) -> Outcome:
        """Native's row, phase shifted."""
        row, trajectory = super().run(scene, workdir, progress)
        row["response_phase"] += PHASE_SHIFT
        return Outcome(row, trajectory)

"""Run one KRATOS DEM column and record the top bead's height at every step.

Executed by the kratos engine as ``python runner.py`` in the run's folder, which holds
``ProjectParametersDEM.json``, ``MaterialsDEM.json``, the two .mdpa files and
``record.json`` (``steps``, ``below``, ``record_file``, ``gamma_file``). Writes the top bead's
z (m) at t = n dt, n = 0..steps (and the bead's below it when ``below``), 17 significant
digits, one step per line, and the damping ratios KRATOS derived from the restitution
coefficients (``gamma_file``: pair and wall), and the seconds of the solution loop alone
(``run_seconds.txt``).
"""

from __future__ import annotations

import json
import sys
import time


def main() -> int:
    """Run the folder's KRATOS case; 0 on success."""
    import KratosMultiphysics as Kratos
    import KratosMultiphysics.DEMApplication as DEM
    from KratosMultiphysics.DEMApplication.DEM_analysis_stage import DEMAnalysisStage

    with open("record.json") as handle:
        record = json.load(handle)
    steps, below = int(record["steps"]), bool(record["below"])

    class ColumnStage(DEMAnalysisStage):
        """DEMAnalysisStage recording the top bead after each step, for a fixed step count."""

        def Initialize(self):
            super().Initialize()
            nodes = sorted(self.spheres_model_part.Nodes, key=lambda node: node.Z)
            self.recorded = nodes[-2:] if below else nodes[-1:]
            self.heights = [[node.Z for node in self.recorded]]
            props = self.spheres_model_part.GetProperties()[1]
            self.gamma = {name: props.GetSubProperties(other)[DEM.DAMPING_GAMMA]
                          for name, other in (("pair", 1), ("wall", 2))}  # fmt: skip

        def KeepAdvancingSolutionLoop(self):
            return len(self.heights) <= steps

        def FinalizeSolutionStep(self):
            super().FinalizeSolutionStep()
            self.heights.append([node.Z for node in self.recorded])

        def OutputSolutionStep(self):
            pass

    with open("ProjectParametersDEM.json") as handle:
        parameters = Kratos.Parameters(handle.read())
    Kratos.Logger.GetDefaultOutput().SetSeverity(Kratos.Logger.Severity.WARNING)
    stage = ColumnStage(Kratos.Model(), parameters)
    stage.Initialize()
    start = time.perf_counter()
    stage.RunSolutionLoop()
    with open("run_seconds.txt", "w") as handle:  # the solution loop alone (s)
        handle.write(repr(time.perf_counter() - start))
    with open(record["gamma_file"], "w") as handle:
        json.dump(stage.gamma, handle)
    with open(record["record_file"], "w") as handle:
        handle.write("".join(" ".join(f"{z:.17g}" for z in row[::-1]) + "\n"
                             for row in stage.heights))  # fmt: skip
    stage.Finalize()
    return 0


if __name__ == "__main__":
    sys.exit(main())

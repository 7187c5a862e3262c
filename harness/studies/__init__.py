"""The studies of ``beadcol bench``: error against run time, stability, speed, impacts ...

``STUDIES``: name (what ``--only`` takes) -> ``Study``, in the order ``beadcol bench``
runs them; ``run_study`` runs one. Each study's module is imported only when it runs.
"""

from __future__ import annotations

from beadcol.harness.studies.study import Outcome, Study

_HERE = "beadcol.harness.studies"
# wall time (s) of each study on 2 cores, (full, --quick): the README's figures (precision,
# stability, workprecision, estimates in full; stability, workprecision quick), the others
# timed as `beadcol bench [--quick] --only NAME` on 2 shared cores (load 3 to 6; start-up
# and warm numba caches included)
STUDIES: dict[str, Study] = {
    study.name: study
    for study in (
        Study("precision", f"{_HERE}.precision", (540, 13)),
        Study("stability", f"{_HERE}.stability", (420, 8)),
        Study("speed", f"{_HERE}.speed", (500, 40)),
        Study("collisions", f"{_HERE}.impacts", (12, 9)),
        Study("laws", f"{_HERE}.law_table", (10, 8)),
        Study("workprecision", f"{_HERE}.workprecision", (140, 75)),
        Study("estimates", f"{_HERE}.estimates", (480, 260)),
    )
}


def run_study(name: str, out, quick: bool = False, **options) -> Outcome:
    """Run the study ``name`` into the folder ``out``; return its outcome."""
    return STUDIES[name].run(out, quick, **options)

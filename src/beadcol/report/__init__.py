"""The campaign report: tables (CSV) and figures (PNG) from a campaign folder's results.csv.

``report(folder)`` reads ``folder/results.csv`` (written by ``beadcol sweep``) and writes

- ``report_results.csv``: the main columns, one row per case and engine (failed rows too);
- ``agreement.csv``: every pair of engines that both succeeded on a scene, against the
  tolerance of what the pair differs in (``beadcol.engines.tolerance``; the same code as
  ``beadcol compare``);
- ``agreement_summary.csv``: per pair of engines, cases, passed, the worst errors;
- ``response.png``: the paper's figure, |R^-1| over Omega, theory lines and engine points;
- ``agreement.png``: relative differences of the engine pairs over Omega, tolerances drawn;
- for an onset campaign (column ``Gamma_c``) also ``onset.csv`` and ``onset.png``: the
  critical Gamma against |R^-1| and the discrete linear prediction, both amplitude regimes.

Failed rows are skipped in the figures and counted in the tables and figure titles.
"""

from __future__ import annotations

from pathlib import Path

from beadcol.report.figures import agreement_figure, onset_figure, response_figure
from beadcol.report.tables import (
    agreement_table,
    onset_table,
    read_results,
    results_table,
    summary_table,
)  # fmt: skip
from beadcol.tables import probe_folder, write_table

__all__ = ["report"]


# --- the report ---------------------------------------------------------------------------


def report(folder: str | Path) -> list[Path]:
    """Tables and figures of a campaign folder from its results.csv; the files written."""
    folder = Path(folder)
    frame = read_results(folder / "results.csv")
    probe_folder(folder, "folder")
    table = agreement_table(frame)
    written = []
    for name, data in (
        ("report_results.csv", results_table(frame)),
        ("agreement.csv", table),
        ("agreement_summary.csv", summary_table(frame, table)),
    ):
        write_table(folder / name, data)
        written.append(folder / name)
    written.append(response_figure(frame, folder / "response.png"))
    written.append(agreement_figure(table, folder / "agreement.png"))
    if "Gamma_c" in frame.columns:
        write_table(folder / "onset.csv", onset_table(frame))
        written.append(folder / "onset.csv")
        written.append(onset_figure(frame, folder / "onset.png"))
    return written

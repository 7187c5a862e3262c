"""The campaign report: verdict, tables (CSV), figures (PNG) and a page from results.csv.

``report(folder)`` reads ``folder/results.csv`` (written by ``beadcol sweep``) and writes

- ``report_results.csv``: the main columns, one row per case and engine (failed rows too);
- ``agreement.csv``: every pair of engines that both succeeded on a scene, against the
  tolerances of what the pair differs in (``beadcol.harness.engines.tolerance``; the same code as
  ``beadcol compare``), on R^-1 and on the phase, and whether it gates the verdict;
- ``agreement_summary.csv``: per pair of engines, cases, passed, the worst errors;
- ``summary.json`` and ``junit.xml``: the verdict (``beadcol.harness.report.verdict``);
- ``index.html``: one self-contained page of the verdict, matrix, figures and failures;
- ``matrix.png``: the engine-pair matrix of worst scaled errors, pass or fail in each cell;
- ``response.png``: the paper's figure, |R^-1| over Omega, theory lines and engine points;
- ``phase.png``: the phase over Omega, the references' lines (not for onset campaigns);
- ``agreement.png``: differences of R^-1 and phase of every pair over Omega, by class,
  against their tolerances;
- for an onset campaign (column ``Gamma_c``) also ``onset.csv`` and ``onset.png``: the
  critical Gamma against |R^-1| and the discrete linear prediction, both amplitude regimes.

Failed rows are skipped in the figures and counted in the tables and figure titles. The
``[verdict]`` section of the folder's ``campaign.toml`` says which classes gate.
"""

from __future__ import annotations

import json
from pathlib import Path

from beadcol.harness.campaigns.campaign import verdict_gating
from beadcol.harness.engines.tolerance import RELATIONS
from beadcol.harness.output import probe_folder, write_table
from beadcol.harness.report import verdict
from beadcol.harness.report.figures import agreement_figure, onset_figure, response_figure
from beadcol.harness.report.page import write_page
from beadcol.harness.report.tables import (
    agreement_table,
    onset_table,
    read_results,
    results_table,
    summary_table,
)  # fmt: skip
from beadcol.harness.report.verdict_figures import matrix_figure, phase_figure

__all__ = ["report"]


# --- the report ---------------------------------------------------------------------------


def versions_of(folder: Path) -> dict:
    """Return the folder's versions.json as a dict ({} when missing; trouble named, not raised)."""
    path = folder / "versions.json"
    if not path.is_file():
        return {}
    try:
        data = json.loads(path.read_bytes().decode("utf-8"))
    except (OSError, ValueError) as err:
        return {"unreadable": f"{path}: {err}"}
    return data if isinstance(data, dict) else {"unreadable": f"{path}: not a JSON object"}


def campaign_of(folder: Path) -> tuple[str | None, tuple[str, ...]]:
    """Return the campaign's name and gating classes, from the folder's campaign.toml if any."""
    path = folder / "campaign.toml"
    if not path.is_file():
        return None, RELATIONS
    import tomllib

    try:
        name = tomllib.loads(path.read_text("utf-8")).get("campaign", {}).get("name")
    except (OSError, ValueError, AttributeError):
        name = None
    return (name if isinstance(name, str) else folder.name), verdict_gating(path)


def report(folder: str | Path) -> tuple[list[Path], dict]:
    """Tables, verdict and figures of a campaign folder from its results.csv.

    Returns the files written and the summary (``verdict.summary``).
    """
    folder = Path(folder)
    frame = read_results(folder / "results.csv")
    probe_folder(folder, "folder")
    name, gating = campaign_of(folder)
    table = agreement_table(frame, gating)
    written = []
    for file, data in (
        ("report_results.csv", results_table(frame)),
        ("agreement.csv", table),
        ("agreement_summary.csv", summary_table(frame, table)),
    ):
        write_table(folder / file, data)
        written.append(folder / file)
    summary = verdict.summary(frame, table, versions_of(folder), name, str(folder))
    written += verdict.write(folder, summary, verdict.junit(table, name or folder.name))
    written.append(matrix_figure(table, folder / "matrix.png"))
    written.append(response_figure(frame, folder / "response.png"))
    onset = "Gamma_c" in frame.columns
    if not onset:  # onset rows have no phase
        written.append(phase_figure(frame, folder / "phase.png"))
    written.append(agreement_figure(table, folder / "agreement.png"))
    if onset:
        write_table(folder / "onset.csv", onset_table(frame))
        written.append(folder / "onset.csv")
        written.append(onset_figure(frame, folder / "onset.png"))
    figures = [p for p in written if p.suffix == ".png"]
    written.append(write_page(folder, summary, table, figures))
    return written, summary

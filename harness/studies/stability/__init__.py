"""Stability suite: scenes that break naive solvers, and what the project does with each.

``run(settings, out, quick)`` (``beadcol bench --only stability``) reads the suite (package
data: one scene per file in ``data/studies/stability/``, settings in
``data/studies/stability.toml``), runs every scene on its engine of beadcol's own with an
accuracy check of its own (reruns at dt/2) and on its external engines where their
estimated run time fits the mode's budget, and writes ``out/stability.csv``: one row per
scene and engine, with a status (ok, failed, refused, skipped), a verdict and the measured
numbers. Errors are relative on R^-1, or fractions of a drive period for the separation
time; times in seconds. README, "Stability", describes the check.

Modules: ``scenes`` (the files), ``judge`` (the accuracy check), ``rows`` (numbers and
verdicts), ``runner`` (the run).
"""

from __future__ import annotations

from pathlib import Path

from beadcol.harness.studies.stability.runner import run_suite
from beadcol.harness.studies.stability.scenes import KEYS, Suite
from beadcol.harness.studies.study import Outcome

__all__ = ["KEYS", "run"]


def run(settings: dict, out: Path, quick: bool = False, progress: bool = True,
        suite: Suite | None = None) -> Outcome:  # fmt: skip
    """Run the suite (``suite``: these scenes in place of the shipped files) into out."""
    frame = run_suite(settings, out, quick, progress, suite)
    counts = frame.status.value_counts()
    internal = frame.message.astype(str).str.contains("internal error of the suite")
    said = ", ".join(f"{counts.get(s, 0)} {s}" for s in ("ok", "failed", "refused", "skipped"))
    passes = int(frame.passes.fillna(False).astype(bool).sum())
    summary = f"stability: {len(frame)} rows: {said}; {passes} pass their accuracy check"
    return Outcome({"stability": frame}, [], summary, not internal.any())

"""Whether progress bars are drawn: one decision for a command and every process it starts.

``beadcol`` decides in ``main()`` and writes the answer to the environment variable
``BEADCOL_PROGRESS`` (``0`` with ``--no-progress`` or when standard error is not a
terminal, else ``1``), which worker processes inherit; every bar (the solver's steps, a
sweep's cases, a study's runs) asks :func:`bars_allowed`.
"""

from __future__ import annotations

import os
import sys

ENV = "BEADCOL_PROGRESS"


def bars_allowed() -> bool:
    """Whether a progress bar may be drawn on standard error.

    ``BEADCOL_PROGRESS=0`` says no and ``1`` yes; otherwise (unset, as in a program that
    imports beadcol) whether standard error is a terminal.
    """
    value = os.environ.get(ENV, "").strip()
    if value in ("0", "1"):
        return value == "1"
    return stderr_is_terminal()


def stderr_is_terminal() -> bool:
    """Whether standard error is a terminal (False when it is closed or missing)."""
    try:
        return sys.stderr is not None and sys.stderr.isatty()
    except (AttributeError, ValueError):  # replaced by an object without isatty, or closed
        return False


def step_bar(total: int):
    """Return a bar over a run's steps (tqdm), for ``reference_solver.solver.simulate``."""
    from tqdm import tqdm

    return tqdm(total=total, unit="step", unit_scale=True, leave=False)

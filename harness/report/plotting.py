"""Drawing helpers of the figures: engines' points, panels, legends, titles and saving.

Shared by ``figures`` (the report's response, agreement and onset figures), ``verdict_figures``
(phase, matrix, trajectories, regression) and the studies' figures.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from beadcol.harness.report.curves import _on_branches, omega_grid, pi_axis, reference_lines
from beadcol.harness.report.styles import (
    B_STYLES,
    FAIL,
    PAPER_LAWS,
    b_styles,
    engine_colours,
    engine_markers,
    engine_order,
)
from beadcol.harness.report.tables import (
    _ok,
    engines_of,
    time_domain,
)  # fmt: skip
from beadcol.reference_solver.params import (
    Column,
)  # fmt: skip

DPI = 120


def pyplot():
    """matplotlib.pyplot on the Agg backend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


MARKER_SMALLEST, MARKER_STEP, MARKER_RANGE = 4.5, 3.0, 8.5  # the first engine drawn largest
CROWDED = 5  # from this many engines on, their points stand side by side (``dodge``)


def dodge(Omega_values, n_engines: int, top: float) -> float:
    """Half-width of the side-by-side offsets of crowded engines' points at one Omega."""
    if n_engines < CROWDED:
        return 0.0
    values = np.unique(np.asarray([x for x in Omega_values if np.isfinite(x)], dtype=float))
    if values.size < 2:  # one Omega (compare): nested, a dot plot beside tells them apart
        return 0.0
    gap = np.diff(values).min()
    return float(min(0.3 * gap, 0.025 * top))


def engine_points(ax, rows: pd.DataFrame, y: str, engines=None,
                  bounds: tuple[str, str] | None = None, label=None,
                  spread: float = 0.0) -> int:  # fmt: skip
    """Points y over Omega of the engines' successful rows: colour and shape per engine.

    The engines (default: the time-domain ones) are drawn in turn, each smaller than the
    one before, so that engines that agree nest instead of hiding each other; or, with
    ``spread`` > 0, side by side at each Omega (offsets from -spread to spread, in engine
    order). Several b differ in the markers' fill (``b_styles``). ``bounds`` = (lo column,
    hi column) draws error bars; ``label(engine, group)`` the legend text. Returns the
    number of points.
    """
    engines = engine_order(time_domain(rows) if engines is None else engines)
    colours, shapes = engine_colours(engines_of(rows)), engine_markers(engines_of(rows))
    fills = b_styles(rows.b_key)
    offsets = np.linspace(-spread, spread, len(engines)) if spread else np.zeros(len(engines))
    count = 0
    for k, engine in enumerate(engines):
        step = min(MARKER_STEP, MARKER_RANGE / max(len(engines) - 1, 1))
        size = 7.0 if spread else MARKER_SMALLEST + step * (len(engines) - 1 - k)
        sub = _ok(rows[rows.engine == engine], y)
        laws = set(sub.contact_law) - set(PAPER_LAWS) if rows.contact_law.nunique() > 1 else ()
        text = label(engine, sub) if label else ", ".join([engine, *sorted(laws)])
        for b, group in sub.groupby("b_key", sort=True, dropna=False):
            yerr = None
            if bounds is not None:
                lo, hi = (group[c].to_numpy(float) for c in bounds)
                yv = group[y].to_numpy(float)
                yerr = np.nan_to_num(np.vstack([yv - lo, hi - yv]).clip(min=0))
            ax.errorbar(group.Omega + offsets[k], group[y], yerr=yerr, fmt=shapes[engine],
                        ms=size, ls="none", color=colours[engine],
                        fillstyle=fills.get(b, B_STYLES[0])[1], mew=1.3, capsize=3, label=text,
                        zorder=3 + k / 100)  # fmt: skip
            text = None
            count += len(group)
    return count


def b_keys(ax, bs) -> None:
    """Legend entries of the b styles (line style and marker fill) when there are several."""
    styles = b_styles(bs)
    if len(styles) > 1:
        for b, (ls, fill) in styles.items():
            ax.plot([], [], ls=ls, marker="o", fillstyle=fill, color="0.3",
                    label=f"b = {b:.3g} (line, marker fill)")  # fmt: skip


def _failed_note(frame: pd.DataFrame) -> str:
    failed = int((frame.status == "failed").sum())
    return f" ({failed} failed row{'s' * (failed > 1)} not shown)" if failed else ""


def _no_data(ax, what: str) -> None:
    ax.text(0.5, 0.5, f"no successful {what}", ha="center", va="center",
            transform=ax.transAxes, color="0.4")  # fmt: skip


def figure(plt, width: float, height: float):
    """Return a figure of constrained layout (legends, titles and labels inside the canvas)."""
    return plt.figure(figsize=(width, height), layout="constrained")


def panels(plt, n: int, nrows: int = 1, height: float = 4.8, width: float = 7.5):
    """Return a figure of n columns (one per drive kind) and nrows rows; axes as a 2-d array."""
    fig, axes = plt.subplots(nrows, n, figsize=(width * n, height * nrows), squeeze=False,
                             sharex="col", layout="constrained")  # fmt: skip
    return fig, axes


def legend(ax, outside: bool = False, **kw) -> None:
    """Draw the axes' legend, inside (best place) or to the right of the axes (if any)."""
    if not ax.get_legend_handles_labels()[0]:
        return
    if outside:
        ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.02, 1.0), **kw)
    else:
        ax.legend(fontsize=8, **kw)


def figure_legend(fig, axes) -> None:
    """One legend for the figure, to the right of its axes: every label once."""
    entries = {}
    for ax in np.ravel(axes):
        for handle, text in zip(*ax.get_legend_handles_labels(), strict=True):
            entries.setdefault(text, handle)
    if entries:
        fig.legend(entries.values(), entries.keys(), loc="outside right center", fontsize=8)


def verdict_title(fig, text: str, failed: bool) -> None:
    """Title the figure with its verdict, red when something fails."""
    fig.suptitle(text, color=FAIL if failed else "black", fontsize=12, fontweight="bold")


def save(plt, fig, path: Path) -> Path:
    """Save the figure to ``path`` at ``DPI`` dots per inch (constrained layout) and close it."""
    if fig.get_layout_engine() is None:
        fig.set_layout_engine("constrained")
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


OMEGA_LABEL = r"$\Omega = \omega T$ (dimensionless)"
RESPONSE_LABEL = r"reciprocal response $|R^{-1}| = A_0 / A_N$ (dimensionless)"
PHASE_LABEL = r"top bead's phase $\arg H$, unwrapped as a lag (rad)"


def response_panel(ax, rows: pd.DataFrame, engines=None, label=None,
                   column: Column | None = None, phase: bool = False) -> None:  # fmt: skip
    """|R^-1| (or the phase) over Omega: reference lines (``reference_lines``), engine points.

    engines: whose points (default: the time-domain ones); where the references cannot be
    lines, the linear response (and other laws' continuum) rows are points.
    """
    engines = tuple(time_domain(rows) if engines is None else engines)
    Omega = omega_grid(rows.Omega)
    lines = reference_lines(ax, Omega, _ok(rows), phase, column)
    if lines is None:
        paper = rows.contact_law.isin(PAPER_LAWS).all()
        models = ("linear",) if paper else ("linear", "continuum")
        response = set(rows.loc[rows.model.isin(models), "engine"])
        engines = (*engines, *[e for e in engines_of(rows) if e in response - set(engines)])
    if phase:
        rows = _on_branches(rows, Omega, lines, engines)
    y = "response_phase" if phase else "reciprocal_response"
    top = Omega[-1] if lines is not None else 1.1 * np.nanmax([*rows.Omega, 0.1])  # no lines: data
    spread = dodge(rows.Omega, len(engines), top)
    if not engine_points(ax, rows, y, engines, label=label, spread=spread):
        _no_data(ax, f"points of {', '.join(engines)}")
    if spread:
        ax.text(
            0.99,
            0.01,
            f"engines side by side at each $\\Omega$ ($\\pm${spread:.2g})",
            transform=ax.transAxes,
            ha="right",
            va="bottom",
            fontsize=8,
            color="0.35",
        )
    b_keys(ax, rows.b_key if column is None else [column.b])
    ax.set_xlim(0, top)
    ax.set_xlabel(OMEGA_LABEL)
    if phase:
        ax.axhline(0.0, color="0.6", lw=0.8)
        pi_axis(ax)
        ax.set_ylabel(PHASE_LABEL)
    else:
        ax.axhline(1.0, color="0.6", lw=0.8)
        ax.set_ylim(bottom=0)
        ax.set_ylabel(RESPONSE_LABEL)


def _kinds(frame: pd.DataFrame) -> list[str]:
    return sorted(set(frame.drive_kind)) or ["bead"]

"""The verdict's figures: phase, the engine-pair matrix, trajectories and regression (PNG).

``phase_figure`` (phase.png of a report), ``matrix_figure`` (matrix.png: the worst scaled
error of every pair of engines), ``trajectory_figure`` (compare's trajectories.png: the top
bead's z(t) of every engine and their differences) and ``regression_figure``
(regression.png of ``beadcol regress``: every check against its tolerance). Every figure's
title is its verdict; engines keep the colours of ``styles.engine_colours``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from beadcol.harness.report.figures import comparisons, response_figure, verdict_line
from beadcol.harness.report.plotting import figure, legend, pyplot, save, verdict_title
from beadcol.harness.report.styles import (  # fmt: skip
    FAIL,
    ZERO_FLOOR,
    engine_colours,
    engine_order,
)

__all__ = ["matrix_figure", "phase_figure", "regression_figure", "trajectory_figure"]


def phase_figure(frame: pd.DataFrame, path: Path) -> Path:
    """phase.png: the top bead's phase (rad) over Omega, every engine's points, one panel per drive.

    The discrete linear phase arg H (``beadcol.reference_solver.linear.top_response``, the rows'
    ``response_phase`` convention) and the continuum's are lines where they apply.
    """
    return response_figure(frame, path, phase=True)


# --- the engine-pair matrix ---------------------------------------------------------------


def pair_cells(table: pd.DataFrame) -> tuple[list[str], dict]:
    """Return the engines (figure order) and per pair (a, b) its cell.

    A cell: worst max(scaled_error, phase_scaled_error), compared, passed, gating (any of
    its comparisons gates), gating failures.
    """
    t = comparisons(table)
    cells = {}
    for (a, b), group in t.groupby(["engine_a", "engine_b"], sort=False):
        worst = pd.to_numeric(group.worst, errors="coerce")
        cells[(a, b)] = {
            "worst": float(worst.max()) if worst.notna().any() else math.nan,
            "compared": len(group), "passed": int(group.ok.sum()),
            "gating": bool(group.gating.any()),
            "gating_failed": int((group.gating & ~group.ok).sum()),
        }  # fmt: skip
    return engine_order({e for pair in cells for e in pair}), cells


def matrix_figure(agreement_table: pd.DataFrame, path: Path) -> Path:
    """matrix.png: engine by engine, the worst scaled error of each pair (log colour scale).

    Each cell: the worst max(|dR|/tol, |dphase|/tol_phase) over the pair's cases (blue
    within tolerance, red beyond 1), passed of compared; a pair whose gating comparisons
    failed framed red; a pair that only informs (no comparison gates) hatched grey.
    """
    plt = pyplot()
    from matplotlib.colors import TwoSlopeNorm
    from matplotlib.patches import Rectangle

    engines, cells = pair_cells(agreement_table)
    n = len(engines)
    fig = figure(plt, max(9.5, 1.05 * n + 3.6), max(5.0, 0.8 * n + 2.4))
    verdict_title(fig, *verdict_line(comparisons(agreement_table)))
    ax = fig.add_subplot()
    if not cells:
        ax.text(0.5, 0.5, "no pair of engines compared", ha="center", va="center")
        ax.axis("off")
        return save(plt, fig, path)
    where = {e: i for i, e in enumerate(engines)}
    values = np.full((n, n), np.nan)
    for (a, b), cell in cells.items():
        logged = math.log10(max(cell["worst"], ZERO_FLOOR)) if cell["worst"] >= 0 else math.nan
        values[where[a], where[b]] = values[where[b], where[a]] = logged
    finite = values[np.isfinite(values)]
    low, high = (finite.min(), finite.max()) if finite.size else (-1.0, 1.0)
    norm = TwoSlopeNorm(0.0, min(low, -1.0) - 0.01, max(high, 1.0) + 0.01)
    cmap = plt.get_cmap("coolwarm").with_extremes(bad="white")
    image = ax.imshow(np.ma.masked_invalid(values), cmap=cmap, norm=norm)
    for (a, b), cell in cells.items():
        for i, j in ((where[a], where[b]), (where[b], where[a])):
            _cell(ax, i, j, cell, norm, Rectangle)
    for i in range(n):
        ax.add_patch(Rectangle((i - 0.5, i - 0.5), 1, 1, color="0.96"))
    colours = engine_colours(engines)
    ax.set_xticks(range(n), engines, rotation=40, ha="right")
    ax.set_yticks(range(n), engines)
    for labels in (ax.get_xticklabels(), ax.get_yticklabels()):
        for text in labels:
            text.set_color(colours[text.get_text()])
    ax.set_xlabel("engine (the pair's other engine)")
    ax.set_ylabel("engine")
    ax.set_title("worst case of each pair: scaled error, then passed of compared", fontsize=10)
    bar = fig.colorbar(image, ax=ax, shrink=0.85)
    ticks = np.arange(math.ceil(norm.vmin), math.floor(norm.vmax) + 1)
    bar.set_ticks(ticks, labels=[f"$10^{{{int(k)}}}$" for k in ticks])
    bar.set_label("worst scaled error (dimensionless)\n"
                  "max |a - b| / tolerance of $R^{-1}$ and phase; $\\leq$ 1 passes")  # fmt: skip
    bar.ax.axhline(0.0, color="k", lw=1.5)
    return save(plt, fig, path)


def _cell(ax, i: int, j: int, cell: dict, norm, Rectangle) -> None:
    """Write the text, frame and hatching of one cell (row i, column j) of the matrix."""
    worst = cell["worst"]
    shade = norm(math.log10(max(worst, ZERO_FLOOR))) if worst >= 0 else 0.5
    dark = abs(shade - 0.5) > 0.33
    text = f"{worst:.1g}".replace("e+0", "e").replace("e-0", "e-") if math.isfinite(worst) else (
        "inf" if worst > 0 else "-")  # fmt: skip
    text += f"\n{cell['passed']}/{cell['compared']}"
    if not cell["gating"]:
        ax.add_patch(Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False, hatch="///",
                               edgecolor="0.55", lw=0))  # fmt: skip
        text += "\ninforms"
    if cell["gating_failed"]:
        ax.add_patch(Rectangle((j - 0.46, i - 0.46), 0.92, 0.92, fill=False, edgecolor=FAIL,
                               lw=2.2))  # fmt: skip
    ax.text(j, i, text, ha="center", va="center", fontsize=7,
            color="white" if dark else "black")  # fmt: skip


# --- trajectories -------------------------------------------------------------------------

MAX_POINTS = 20000  # drawn per line: longer records are thinned (differences: block maxima)


def _thin(t: np.ndarray, y: np.ndarray, envelope: bool = False):
    step = max(1, math.ceil(y.size / MAX_POINTS))
    if step == 1:
        return t, y
    n = y.size // step * step
    if envelope:
        return t[:n:step], np.fmax.reduce(y[:n].reshape(-1, step), axis=1)
    return t[::step], y[::step]


def trajectory_figure(trajectories: dict[str, tuple[np.ndarray, float]], amplitude: float,
                      path: Path) -> Path:  # fmt: skip
    """trajectories.png: the top bead's z(t) of every engine, and each one's difference.

    ``trajectories``: engine -> (z (m) at t = n dt, dt (s)), the first the reference. Top:
    z - z_ref(0) (m) of every engine (each thinner than the one before, so that engines
    that agree stay visible). Bottom: |z - z_ref| / A0 on a log axis for every engine whose
    record has the reference's length and step (others are named in the title).
    """
    plt = pyplot()
    names = list(trajectories)
    colours = engine_colours(names)
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(11, 7.5), sharex=True,
                                      layout="constrained")  # fmt: skip
    if not names:
        verdict_title(fig, "no trajectory recorded", True)
        return save(plt, fig, path)
    first = names[0]
    z_ref, dt_ref = (np.asarray(trajectories[first][0], float), float(trajectories[first][1]))
    offset = float(z_ref[0]) if z_ref.size and np.isfinite(z_ref[0]) else 0.0
    worst, skipped = {}, []
    for k, name in enumerate(names):
        z, dt = np.asarray(trajectories[name][0], float), float(trajectories[name][1])
        t = np.arange(z.size) * dt
        width = 0.8 + 2.6 * (len(names) - 1 - k) / max(len(names) - 1, 1)
        top.plot(*_thin(t, z - offset), color=colours[name], lw=width, label=name)
        if name == first:
            continue
        if z.shape != z_ref.shape or not math.isclose(dt, dt_ref, rel_tol=1e-12):
            skipped.append(name)
            continue
        diff = np.abs(z - z_ref) / amplitude
        worst[name] = float(np.fmax.reduce(diff)) if diff.size else math.nan
        shown = np.where(diff > 0, diff, np.nan)  # exact zeros: gaps on the log axis
        bottom.plot(*_thin(t, shown, envelope=True), lw=0.9,
                    color=colours[name], label=f"{name}: largest {worst[name]:.2g}")  # fmt: skip
    top.set_ylabel(f"top bead height $z - z_0$ (m), $z_0$ = {offset:.10g} m")
    top.set_title(f"top bead of every engine; drive amplitude $A_0$ = {amplitude:.3g} m",
                  fontsize=10)  # fmt: skip
    legend(top, outside=True)
    bottom.set_yscale("log")
    bottom.set_xlabel("time t (s)")
    bottom.set_ylabel(rf"$|z - z_{{\mathrm{{{first}}}}}| / A_0$ (dimensionless; 0: gaps)")
    if worst:
        legend(bottom, outside=True)
    else:
        bottom.text(0.5, 0.5, f"no other trajectory of {first}'s length and step",
                    ha="center", va="center", transform=bottom.transAxes, color="0.4")  # fmt: skip
    text = (f"largest difference from {first}: {max(worst.values()):.2g} $A_0$"
            f" ({max(worst, key=worst.get)})" if worst else f"{first} alone")  # fmt: skip
    if skipped:
        text += "; not compared (other length or step): " + ", ".join(skipped)
    verdict_title(fig, text, False)
    return save(plt, fig, path)


# --- regression ---------------------------------------------------------------------------

QUANTITY_MARKERS = {"reciprocal_response": "o", "response_phase": "^", "separated": "s"}


def regression_ratios(table: pd.DataFrame) -> pd.Series:
    """|difference| / (atol + rtol |baseline|) per check: <= 1 within tolerance.

    0 where the difference is exactly 0 (a tolerance of 0 included), inf where a nonzero
    difference meets a zero tolerance, NaN where nothing was measured (missing, failed).
    """
    diff = np.abs(pd.to_numeric(table.difference, errors="coerce").to_numpy(float))
    base = np.abs(pd.to_numeric(table.baseline, errors="coerce").to_numpy(float))
    allowed = table.atol.to_numpy(float) + table.rtol.to_numpy(float) * np.nan_to_num(base)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(diff == 0, 0.0, diff / allowed)
    return pd.Series(ratio, index=table.index)


def _case_labels(cases: list[str]) -> tuple[list[str], str]:
    """Short labels of 'key=value key=value' cases (their values) and the keys, if shared."""
    split = [[token.split("=", 1) for token in str(c).split()] for c in cases]
    keys = {tuple(k for k, *_ in s) for s in split}
    if len(keys) == 1 and all(len(kv) == 2 for s in split for kv in s):
        return [" / ".join(v for _, v in s) for s in split], " / ".join(keys.pop())
    return [str(c) for c in cases], ""


def regression_figure(table: pd.DataFrame, path: Path) -> Path:
    """regression.png: every check's difference over its tolerance, per case, on a log axis.

    ``table``: ``beadcol.harness.campaigns.regress.compare``'s (case, engine, quantity, baseline,
    now, difference, rtol, atol, moved, why). One slot per case, the engines side by side
    in it (their colours), the quantity by marker; tolerance at 1 (red line), moved
    checks ringed red, unmeasured ones (missing, failed) as red crosses at the top.
    """
    plt = pyplot()
    t = table.reset_index(drop=True)
    ratio = regression_ratios(t)
    moved = t.moved.map(lambda x: x if isinstance(x, bool | np.bool_) else str(x) == "True")
    moved = moved.astype(bool).to_numpy()
    cases = list(dict.fromkeys(t.case))
    labels, keys = _case_labels(cases)
    engines = engine_order(set(t.engine))
    colours = engine_colours(engines)
    fig = figure(plt, max(9.0, 0.55 * len(cases) + 4.5), 6.2)
    bad = int(moved.sum())
    text = (f"FAIL: {bad} of {len(t)} regression checks left their tolerance" if bad
            else f"PASS: {len(t)} of {len(t)} regression checks within tolerance")  # fmt: skip
    verdict_title(fig, text, bad > 0)
    ax = fig.add_subplot()
    ratio = ratio.to_numpy(float)
    positive = ratio[np.isfinite(ratio) & (ratio > 0)]
    floor = min(1e-3, positive.min() / 10) if positive.size else 1e-3
    ceiling = max(10.0, 3 * float(positive.max())) if positive.size else 10.0
    where = {c: i for i, c in enumerate(cases)}
    spread = np.linspace(-0.22, 0.22, len(engines)) if len(engines) > 1 else [0.0]
    offset = dict(zip(engines, spread, strict=True))
    nudge = dict(zip(QUANTITY_MARKERS, (-0.06, 0.0, 0.06), strict=True))
    x = np.array([where[c] + offset[e] + nudge.get(q, 0.0)
                  for c, e, q in zip(t.case, t.engine, t.quantity, strict=True)])  # fmt: skip
    shown = np.where(np.isnan(ratio), ceiling, np.clip(ratio, floor, ceiling))
    for engine in engines:
        for quantity, shape in QUANTITY_MARKERS.items():
            keep = ((t.engine == engine) & (t.quantity == quantity)).to_numpy() & ~np.isnan(ratio)
            if keep.any():
                ax.plot(x[keep], shown[keep], shape, ls="none", color=colours[engine], ms=6,
                        fillstyle="none", mew=1.3)  # fmt: skip
    missing = np.isnan(ratio)
    ax.plot(x[missing], shown[missing], "x", color=FAIL, ms=9, mew=2)
    ax.plot(x[moved], shown[moved], "o", ms=14, mfc="none", mec=FAIL, mew=1.6)
    for i in np.flatnonzero(moved)[:12]:  # the first few moved checks named
        ax.annotate(f"{t.engine[i]} {t.quantity[i]}", (x[i], shown[i]), xytext=(9, -3),
                    textcoords="offset points", fontsize=7, color=FAIL)  # fmt: skip
    ax.axhline(1.0, color=FAIL, lw=1.2)
    ax.axhspan(1.0, ceiling * 2, color=FAIL, alpha=0.06, lw=0)
    ax.axhline(floor, color="0.6", lw=0.8, ls=":")
    ax.text(-0.55, floor * 1.25, "exact (0)", fontsize=7.5, color="0.4", va="bottom")
    for i in range(1, len(cases)):
        ax.axvline(i - 0.5, color="0.88", lw=0.6)
    ax.set_yscale("log")
    ax.set_ylim(floor / 2, ceiling * 2)
    ax.set_xticks(range(len(cases)), labels, rotation=60, ha="right", fontsize=7.5)
    ax.set_xlim(-0.6, len(cases) - 0.4)
    ax.set_xlabel(f"case ({keys})" if keys else "case")
    ax.set_ylabel("|now - baseline| / (atol + rtol |baseline|)\n(dimensionless; <= 1 passes)")
    ax.grid(axis="y", color="0.92", lw=0.6)
    _regression_key(ax, engines, colours)
    return save(plt, fig, path)


def _regression_key(ax, engines, colours) -> None:
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], ls="none", marker="o", color=colours[e], label=e) for e in engines]
    handles += [Line2D([], [], ls="none", marker=m, color="0.3", fillstyle="none", label=q)
                for q, m in QUANTITY_MARKERS.items()]  # fmt: skip
    handles += [
        Line2D([], [], color=FAIL, lw=1.2, label="tolerance (1)"),
        Line2D([], [], ls="none", marker="o", ms=12, mfc="none", mec=FAIL, mew=1.6,
               label="moved"),
        Line2D([], [], ls="none", marker="x", color=FAIL, ms=9, mew=2,
               label="missing or failed"),
    ]  # fmt: skip
    ax.legend(handles=handles, fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))

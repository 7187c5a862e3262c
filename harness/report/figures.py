"""The report's figures: the paper's response figure, agreement and onset figures (PNG)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from beadcol.harness.report.agreement import order, tolerance, usable
from beadcol.harness.report.curves import continuum_lines, discrete_reciprocal_response, omega_grid
from beadcol.harness.report.plotting import (
    OMEGA_LABEL,
    _failed_note,
    _kinds,
    _no_data,
    b_keys,
    engine_points,
    figure,
    figure_legend,
    legend,
    panels,
    pyplot,
    response_panel,
    save,
    verdict_title,
)
from beadcol.harness.report.styles import (  # fmt: skip
    FAIL,
    PAPER_LAWS,
    ZERO_FLOOR,
    b_styles,
    engine_colours,
    engine_markers,
    engine_order,
)
from beadcol.harness.report.tables import (
    FINITE_AMPLITUDE,
    _nanmax_abs,
    _ok,
    engines_of,
    read_frame,
    time_domain,
)

__all__ = [
    "agreement_figure",
    "discrete_reciprocal_response",
    "engine_colours",
    "onset_figure",
    "response_figure",
    "scene_response_figure",
]


# --- the figures --------------------------------------------------------------------------


def rows_verdict(fig, frame: pd.DataFrame) -> None:
    """Title a figure of rows with how many succeeded (red when some failed)."""
    failed = int((frame.status == "failed").sum())
    unsteady = int((frame.status == "unsteady").sum())
    text = f"{len(frame) - failed} of {len(frame)} rows succeeded"
    text += f" ({unsteady} not steady)" if unsteady else ""
    verdict_title(fig, text + (f"; {failed} failed, not drawn" if failed else ""), failed > 0)


def response_figure(frame: pd.DataFrame, path: Path, phase: bool = False) -> Path:
    """response.png: the paper's figure with the campaign's points, one panel per drive.

    ``phase``: the top bead's phase instead (phase.png, ``beadcol.harness.report.verdict_figures``).
    """
    plt = pyplot()
    kinds = _kinds(frame)
    fig, axes = panels(plt, len(kinds), height=5.0, width=7.5 if len(kinds) == 1 else 6.5)
    for ax, kind in zip(axes[0], kinds, strict=True):
        rows = frame[frame.drive_kind == kind]
        response_panel(ax, rows, phase=phase)
        what = "Phase of the top bead" if phase else "Reciprocal response"
        laws = sorted(set(rows.contact_law) - set(PAPER_LAWS))
        law = f", {laws[0]}" if len(laws) == 1 and rows.contact_law.nunique() == 1 else ""
        ax.set_title(f"{what}, {kind} drive{law}{_failed_note(rows)}", fontsize=10.5)
    rows_verdict(fig, frame)
    figure_legend(fig, axes)
    return save(plt, fig, path)


RELATIONS = ("round-off", "truncation", "linear response", "continuum, time domain", "continuum")


def _flags(table: pd.DataFrame, column: str, default) -> pd.Series:
    """Return a boolean column (True/False or their text, read back from CSV), else ``default``."""
    if column not in table.columns:
        return pd.Series(default, index=table.index, dtype=object)
    return table[column].map(lambda x: x if isinstance(x, bool | np.bool_ | float)
                             else str(x).strip().lower() == "true")  # fmt: skip


def comparisons(table: pd.DataFrame) -> pd.DataFrame:
    """Return the agreement rows with what the verdict figures draw.

    Adds ``gating`` (the ``gates`` column; every row without it), ``ok``, ``modulus_failed``,
    ``phase_failed`` (unknown without a phase tolerance: False), ``allowed_relative`` (the
    tolerance on R^-1 as a relative difference) and ``worst`` (max of both scaled errors).
    """
    t = table.copy()
    t["gating"] = _flags(t, "gates", True).astype(bool)
    t["ok"] = _flags(t, "passed", False).astype(bool)
    scaled = pd.to_numeric(t.scaled_error, errors="coerce")
    phased = pd.to_numeric(t.get("phase_scaled_error", np.nan), errors="coerce")
    modulus = _flags(t, "modulus_passed", True) if "modulus_passed" in t.columns else scaled <= 1
    t["modulus_failed"] = ~modulus.astype(bool)
    t["phase_failed"] = (phased > 1) | (~_flags(t, "phase_passed", True).astype(bool))
    b = np.abs(pd.to_numeric(t.reciprocal_response_b, errors="coerce"))
    with np.errstate(divide="ignore", invalid="ignore"):
        t["allowed_relative"] = (t.tolerance_atol + t.tolerance_rtol * b) / b
    t["worst"] = np.fmax(scaled, phased) if "phase_scaled_error" in t.columns else scaled
    t["relation"] = t.relation.astype(object).where(t.relation.notna(), "").astype(str)
    return t


def verdict_line(table: pd.DataFrame) -> tuple[str, bool]:
    """('PASS: 12 of 12 gating comparisons within tolerance ...', failed) of agreement rows."""
    t = table if "gating" in table.columns else comparisons(table)
    gating, informing = t[t.gating], t[~t.gating]
    bad = int((~gating.ok).sum())
    what = "gating comparisons" if "gates" in t.columns else "comparisons"
    if bad:
        text = f"FAIL: {bad} of {len(gating)} {what} outside tolerance"
    else:
        text = f"PASS: {len(gating)} of {len(gating)} {what} within tolerance"
    if len(informing):
        text += f"; {len(informing)} informative ({int((~informing.ok).sum())} outside)"
    return text, bad > 0 or gating.empty


def _dots(ax, y: float, size: float, values, allowed, failed, colours, hollow) -> None:
    """One pair's row of a dot plot: its cases (offset by Omega), tolerance ticks, failures."""
    n = len(values)
    ys = y + (np.linspace(-0.35, 0.35, n) * size if n > 1 else np.zeros(n))
    x = np.maximum(np.abs(np.asarray(values, float)), ZERO_FLOOR)
    face = [("none" if h else c) for c, h in zip(colours, hollow, strict=True)]
    ax.scatter(x, ys, s=22, c=face, edgecolors=colours, linewidths=1.0, zorder=3)
    ax.plot(np.asarray(allowed, float), ys, "|", color="k", ms=8, mew=1.2, zorder=2)
    bad = np.asarray(failed, bool)
    ax.scatter(x[bad], ys[bad], s=90, facecolors="none", edgecolors=FAIL, linewidths=1.6, zorder=4)


def _class_title(rows: pd.DataFrame, relation: str) -> tuple[str, bool]:
    gating, informing = rows[rows.gating], rows[~rows.gating]
    bad = int((~gating.ok).sum())
    text = f"{relation or 'no stated relation'}: "
    parts = [f"{len(gating) - bad} of {len(gating)} gating within tolerance"] if len(gating) else []
    if len(informing):
        parts.append(f"{len(informing)} informative, {int((~informing.ok).sum())} outside")
    return text + "; ".join(parts), bad > 0


AGREEMENT_X = (r"|relative difference of $R^{-1}$| (dimensionless)",
               r"|phase difference| (rad)")  # fmt: skip


def agreement_figure(table: pd.DataFrame, path: Path) -> Path:
    """agreement.png: every pair of engines, grouped by what they differ in (one panel each).

    A dot plot: one line per pair, its cases as dots (coloured by Omega, offset by it),
    |relative difference of R^-1| left and |phase difference| right on log axes, the pair's
    tolerance at each case as a black tick, cases outside it ringed red, informative (not
    gating) cases hollow. The title is the verdict.
    """
    plt = pyplot()
    from matplotlib.colors import Normalize
    from matplotlib.lines import Line2D

    t = comparisons(table)
    classes = [r for r in RELATIONS if (t.relation == r).any()]
    classes += sorted(set(t.relation) - set(RELATIONS))
    pairs = {c: list(dict.fromkeys(zip(*(t[t.relation == c][k] for k in ("engine_a", "engine_b")),
                                       strict=True))) for c in classes}  # fmt: skip
    slots = {
        c: [
            max(1.0, ((t.relation == c) & (t.engine_a == a) & (t.engine_b == b)).sum() / 5)
            for a, b in pairs[c]
        ]
        for c in classes
    }  # a pair's height: 5 cases a line
    heights = [0.27 * sum(slots[c]) + 1.1 for c in classes]
    fig = figure(plt, 13, sum(heights) + 1.7)
    verdict_title(fig, *verdict_line(t))
    if not classes:
        _no_data(fig.add_subplot(), "engine pairs")
        return save(plt, fig, path)
    Omega = pd.to_numeric(t.get("Omega", np.nan), errors="coerce")
    finite = Omega[np.isfinite(Omega)]
    norm = Normalize(finite.min(), finite.max()) if finite.nunique() > 1 else None
    cmap = plt.get_cmap("viridis")
    grid = fig.add_gridspec(len(classes) + 1, 2, height_ratios=[*heights, 1.0])
    limits = _limits(t)
    for k, relation in enumerate(classes):
        rows = t[t.relation == relation]
        left = fig.add_subplot(grid[k, 0])
        axes = (left, fig.add_subplot(grid[k, 1], sharey=left))
        centres = np.cumsum(slots[relation]) - np.asarray(slots[relation]) / 2 - 0.5
        for y, size, (a, b) in zip(centres, slots[relation], pairs[relation], strict=True):
            pair = rows[(rows.engine_a == a) & (rows.engine_b == b)].sort_values("Omega")
            colours = [cmap(norm(w)) if norm and np.isfinite(w) else "#1f77b4" for w in pair.Omega]
            phase_tol = pair.get("phase_tolerance_rad", pd.Series(np.nan, index=pair.index))
            _dots(axes[0], y, size, pair.relative_difference, pair.allowed_relative,
                  pair.modulus_failed, colours, ~pair.gating)  # fmt: skip
            _dots(axes[1], y, size, pair.phase_difference_rad, phase_tol, pair.phase_failed,
                  colours, ~pair.gating)  # fmt: skip
        names = [f"{a} vs {b}" for a, b in pairs[relation]]
        axes[0].set_yticks(centres, names, fontsize=8)
        axes[0].set_ylim(sum(slots[relation]) - 0.5, -0.5)
        axes[1].tick_params(labelleft=False)
        for ax, label, limit in zip(axes, AGREEMENT_X, limits, strict=True):
            ax.set_xscale("log")
            ax.set_xlim(*limit)
            ax.set_xlabel(label)
            ax.grid(axis="x", color="0.9", lw=0.6)
        text, failed = _class_title(rows, relation)
        axes[0].set_title(text, color=FAIL if failed else "black", fontsize=10, loc="left")
    key = [fig.add_subplot(grid[-1, j]) for j in (0, 1)]
    key[0].axis("off")
    proxies = [
        Line2D([], [], ls="none", marker="o", color="#1f77b4", label="a case (gating)"),
        Line2D([], [], ls="none", marker="o", mfc="none", color="#1f77b4",
               label="a case that informs, does not gate"),
        Line2D([], [], ls="none", marker="|", color="k", ms=9, mew=1.2,
               label="the pair's tolerance at that case"),
        Line2D([], [], ls="none", marker="o", mfc="none", mec=FAIL, ms=10, mew=1.6,
               label="outside its tolerance"),
    ]  # fmt: skip
    floor = f"exact zeros at {ZERO_FLOOR:g}"
    key[0].legend(handles=proxies, loc="center", ncols=2, fontsize=8, title=floor, frameon=False)
    key[1].axis("off")
    if norm:
        cax = key[1].inset_axes((0.0, 0.62, 1.0, 0.22))
        cbar = fig.colorbar(plt.cm.ScalarMappable(norm, cmap), cax=cax, orientation="horizontal")
        cbar.set_label(OMEGA_LABEL + "; a pair's dots top to bottom by Omega", fontsize=9)
    return save(plt, fig, path)


def _limits(t: pd.DataFrame) -> list[tuple[float, float]]:
    """Log-axis limits of the relative and the phase differences, the same in every panel."""
    out = []
    for cols in (("relative_difference", "allowed_relative"),
                 ("phase_difference_rad", "phase_tolerance_rad")):  # fmt: skip
        values = np.abs(np.concatenate([pd.to_numeric(t[c], errors="coerce").to_numpy(float)
                                        for c in cols if c in t.columns]))  # fmt: skip
        values = np.maximum(values[np.isfinite(values)], ZERO_FLOOR)
        lo, hi = (values.min(), values.max()) if values.size else (1e-12, 1.0)
        out.append((lo / 4, max(hi * 4, lo * 100)))
    return out


def onset_figure(frame: pd.DataFrame, path: Path, threshold: float = FINITE_AMPLITUDE) -> Path:
    """onset.png: Gamma_c over Omega against the theory and the discrete linear prediction.

    Top: Gamma_c of the time-domain engines (bisection brackets as error bars), |R^-1|
    of the continuum per b, the discrete linear Gamma_c, Gamma = 1; points in the
    finite-amplitude regime (A0_c / gamma^2 > threshold) on a grey disc. Bottom: A0_c / gamma^2.
    """
    plt = pyplot()
    kinds = _kinds(frame)
    fig, axes = panels(plt, len(kinds), nrows=2, height=4.2, width=9.0)
    regime_label = f"finite amplitude: $A_{{0c}}/\\gamma^2 > {threshold:g}$"
    linear_colour = engine_colours(["linear"])["linear"]
    for j, kind in enumerate(kinds):
        top, bottom = axes[0, j], axes[1, j]
        rows = frame[frame.drive_kind == kind]
        timed = _ok(rows[rows.engine.isin(time_domain(rows))], "Gamma_c")
        Omega = omega_grid(rows.Omega)
        styles = b_styles(rows.b_key)
        continuum_lines(top, Omega, styles)
        finite = timed[timed.amplitude_over_gamma_squared > threshold]
        if len(finite):
            top.scatter(finite.Omega, finite.Gamma_c, s=320, color="0.82", zorder=1,
                        label=regime_label)  # fmt: skip
        lin = _ok(rows, "Gamma_c_linear").drop_duplicates(["Omega", "b_key", "n_beads"])
        for b, group in lin.sort_values("Omega").groupby("b_key"):
            top.plot(group.Omega, group.Gamma_c_linear, "x", ls=styles[b][0], lw=0.7, ms=8,
                     mew=1.5, color=linear_colour,
                     label=f"discrete linear $\\Gamma_c = |R^{{-1}}|$, b = {b:.3g}")  # fmt: skip
        label = lambda e, g: f"{e} $\\Gamma_c$ (bisection)"  # noqa: E731
        if not engine_points(top, rows, "Gamma_c", bounds=("Gamma_c_lo", "Gamma_c_hi"),
                             label=label):  # fmt: skip
            _no_data(top, "time-domain onsets")
        b_keys(top, rows.b_key)
        top.axhline(1.0, color=FAIL, lw=1, label=r"$\Gamma = 1$")
        top.set_xlim(0, Omega[-1])
        top.set_ylim(bottom=0)
        top.set_ylabel(r"critical drive $\Gamma_c = A_{0c}\omega^2/g$ (dimensionless)")
        top.set_title(f"Onset of separation, {kind} drive{_failed_note(rows)}")
        legend(top, outside=True)
        engine_points(bottom, rows, "amplitude_over_gamma_squared")
        top_value = _nanmax_abs(timed.amplitude_over_gamma_squared)
        top_value = max(10 * threshold, 2 * top_value if np.isfinite(top_value) else 0.0)
        bottom.axhspan(threshold, top_value, color="0.9", zorder=0, label=regime_label)
        bottom.axhline(threshold, color="0.4", ls="--", lw=1)
        bottom.set_yscale("log")
        bottom.set_xlabel(OMEGA_LABEL)
        bottom.set_ylabel(r"onset amplitude $A_{0c}/\gamma^2$ (dimensionless)")
        bottom.set_title("Onset amplitude against the static compression scale $\\gamma^2$")
        legend(bottom, outside=True)
    below = timed_below(frame)
    verdict_title(fig, below[0], below[1])
    return save(plt, fig, path)


def timed_below(frame: pd.DataFrame) -> tuple[str, bool]:
    """('top bead separates below Gamma = 1 at 27 of 28 onsets ...', any failed row)."""
    timed = _ok(frame[frame.engine.isin(time_domain(frame))], "Gamma_c")
    failed = int((frame.status == "failed").sum())
    text = (
        f"separation below $\\Gamma = 1$ at {int((timed.Gamma_c < 1).sum())} of {len(timed)} onsets"
    )
    return text + (f"; {failed} failed rows, not drawn" if failed else ""), failed > 0


def scene_response_figure(scene, rows: list[dict], path) -> Path:
    """Draw compare's response.png: R^-1 at the scene over Omega, each engine against the first.

    Left: continuum theory, the scene's discrete linear line and every engine's point
    (nested markers). Right: each engine's |relative difference of R^-1| from the first
    successful engine on a log axis, with the pair's tolerance as a black tick.
    """
    plt = pyplot()
    frame = read_frame(pd.DataFrame(rows))
    col = scene.column
    fig, (left, right) = plt.subplots(1, 2, figsize=(13, 4.8), layout="constrained",
                                      width_ratios=(1.25, 1))  # fmt: skip
    response_panel(left, frame, engines=engines_of(frame), column=col)
    left.set_xlabel(rf"$\Omega = \omega T$ (dimensionless; T = {col.time_scale:.4g} s)")
    lines = [
        (h, t)
        for h, t in zip(*left.get_legend_handles_labels(), strict=True)
        if t.startswith(("continuum", "discrete"))
    ]  # engines: the right panel's markers
    if lines:
        left.legend(*zip(*lines, strict=True), fontsize=8, loc="upper center", ncols=2,
                    bbox_to_anchor=(0.5, -0.13))  # fmt: skip
    left.set_title(f"{scene.source}: $A_0$ = {scene.drive.amplitude:.3g} m, "
                   f"$\\Gamma$ = {scene.Gamma:.3g}, N = {col.n_beads}", fontsize=10)  # fmt: skip
    verdict_title(fig, *against_first(right, rows))
    return save(plt, fig, path)


def against_first(ax, rows: list[dict]) -> tuple[str, bool]:
    """Draw each row's |R^-1 / R^-1_first - 1| and its tolerance; return (verdict, failed)."""
    ok = sorted((r for r in rows if usable(r)), key=order)
    colours, shapes = (
        engine_colours([r["engine"] for r in rows]),
        engine_markers([r["engine"] for r in rows]),
    )
    if not ok:
        _no_data(ax, "rows")
        return "no engine succeeded", True
    first = ok[0]
    rank = {e: i for i, e in enumerate(engine_order(r["engine"] for r in ok))}
    others = sorted(ok[1:], key=lambda r: rank[r["engine"]])
    ref = float(first["reciprocal_response"])
    names, bad = [], 0
    for i, row in enumerate(others):
        rtol, atol, _ = tolerance(row, first)
        value = abs(float(row["reciprocal_response"]) / ref - 1)
        allowed = (atol + rtol * abs(ref)) / abs(ref)
        fails = not value <= allowed
        bad += fails
        ax.plot(max(value, ZERO_FLOOR), i, shapes[row["engine"]], color=colours[row["engine"]],
                ms=8, mew=1.5, fillstyle="none")  # fmt: skip
        ax.plot(allowed, i, "|", color="k", ms=12, mew=1.4)
        if fails:
            ax.plot(max(value, ZERO_FLOOR), i, "o", ms=15, mfc="none", mec=FAIL, mew=1.6)
        names.append(f"{row['engine']}: {float(row['reciprocal_response']):.10g}")
    failed = [r for r in rows if not usable(r)]
    ax.set_yticks(range(len(names)), names, fontsize=8)
    ax.set_ylim(max(len(names), 1) - 0.5, -0.5)
    ax.set_xscale("log")
    ax.set_xlabel(rf"|relative difference of $R^{{-1}}$ from {first['engine']}| (dimensionless)"
                  "\nblack ticks: each pair's tolerance")  # fmt: skip
    ax.grid(axis="x", color="0.9", lw=0.6)
    n = len(others)
    text = (f"{n - bad} of {n} engines within tolerance of {first['engine']}" if not bad
            else f"{bad} of {n} engines outside tolerance of {first['engine']}")  # fmt: skip
    if failed:
        text += f"; {len(failed)} failed: " + ", ".join(r["engine"] for r in failed)
    ax.set_title(f"{first['engine']}: $R^{{-1}}$ = {ref:.10g}", fontsize=10)
    return text, bool(bad or failed)

"""The report's figures: the paper's response figure, agreement and onset figures (PNG)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from beadcol.model import linear, theory
from beadcol.model.params import (
    DRIVE_KINDS,
    LENGTH_CONVENTIONS,
    Column,
    alpha_from_beta,
    mu_from_kappa,
    radius_from_length,
)  # fmt: skip
from beadcol.report.agreement import declared
from beadcol.report.tables import (
    FINITE_AMPLITUDE,
    _b_key,
    _nanmax_abs,
    _ok,
    engines_of,
    read_frame,
    time_domain,
)  # fmt: skip
from beadcol.scene import MAX_BEADS

DPI = 120
PAPER_LAWS = ("hertz/viscoelastic", "hertz/none", "")  # "": rows of beadcol 0.1
# (marker, size, filled): response engines by model; external codes in turn.
REFERENCE_MARKERS = {"linear": ("x", 7, True), "continuum": ("+", 9, True)}
EXTERNAL_MARKERS = (("s", 10, False), ("D", 8, False), ("^", 9, False), ("v", 9, False))
ZERO_FLOOR = 1e-17  # an exactly vanishing difference on a log axis


# --- the discrete linear line without the scene -------------------------------------------


def discrete_reciprocal_response(
    Omega, n_beads: int, b: float, drive_kind: str = "bead", length_convention: str = "paper"
) -> np.ndarray:
    """Complex R^-1 = 1/H of the discrete linear column at dimensionless frequencies Omega.

    In the continuum units (T, gamma^2) the linearised column depends only on N, b, the
    drive kind and the length convention, so a column with L = kappa = g = 1 (T = 1 s)
    gives the response of every column with those four (the ``linear`` engine's values).
    """
    density = 1.0
    column = Column(
        int(n_beads), radius_from_length(int(n_beads), 1.0, length_convention), density,
        mu_from_kappa(1.0, density), alpha_from_beta(float(b), density), gravity=1.0,
        length_convention=length_convention,
    )  # fmt: skip
    return 1.0 / linear.top_response(column, drive_kind, np.asarray(Omega, dtype=float))


# --- drawing helpers shared by the figures ------------------------------------------------


def pyplot():
    """matplotlib.pyplot on the Agg backend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def b_colours(bs) -> dict[float, str]:
    """One colour per damping value (the same in every figure of a report)."""
    return {b: f"C{i % 10}" for i, b in enumerate(sorted({x for x in bs if np.isfinite(x)}))}


def omega_grid(Omega_values, n: int = 800) -> np.ndarray:
    """Omega from near 0 to beyond the data (at least to 6, the paper's range)."""
    finite = [x for x in Omega_values if np.isfinite(x)]
    top = max([6.0] + [1.1 * x for x in finite])
    return np.linspace(top / n, top, n)


def theory_lines(ax, Omega: np.ndarray, bs, colours: dict) -> None:
    """|R^-1(Omega; b)| of the continuum: undamped (solid black) and each b > 0 (dashed)."""
    ax.plot(Omega, np.abs(theory.reciprocal_response(Omega, 0.0)), "k-", lw=1.2,
            label="continuum theory, undamped (paper)")  # fmt: skip
    for b in sorted(set(bs)):
        if b > 0:
            ax.plot(Omega, np.abs(theory.reciprocal_response(Omega, b)), "--", lw=1.2,
                    color=colours.get(b, "k"), label=f"continuum theory, b = {b:.3g}")  # fmt: skip


def _uniform(values):
    """Return the single value of a column, or None when it takes several (or none)."""
    distinct = {v for v in values if not (isinstance(v, float) and math.isnan(v))}
    return distinct.pop() if len(distinct) == 1 else None


def discrete_lines(ax, Omega: np.ndarray, panel: pd.DataFrame, colours: dict) -> bool:
    """Draw the discrete linear |R^-1| per b when the panel has one N.

    Returns True, or False (drawing nothing) if the panel has several.
    """
    n_beads = _uniform(panel.n_beads)
    kinds = _uniform(panel.drive_kind)
    conventions = panel.get("length_convention", pd.Series(["paper"]))
    convention = _uniform(conventions) or "paper"
    if (n_beads is None or kinds not in DRIVE_KINDS or convention not in LENGTH_CONVENTIONS
            or not float(n_beads).is_integer() or not 1 <= n_beads <= MAX_BEADS):  # fmt: skip
        return False
    for b in sorted(set(panel.b_key.dropna())):
        r = discrete_reciprocal_response(Omega, int(n_beads), b, kinds, convention)
        ax.plot(Omega, np.abs(r), "-", lw=0.8, alpha=0.9, color=colours.get(b, "0.3"),
                label=f"discrete linear, N = {int(n_beads)}, b = {b:.3g}")  # fmt: skip
    return True


def marker(rows: pd.DataFrame, engine: str) -> tuple[str, int, bool]:
    """Return (marker, size, filled) of an engine.

    The main model filled circles, external codes open squares (then other open shapes),
    linear response crosses, continuum pluses.
    """
    model = rows.loc[rows.engine == engine, "model"].iloc[0]
    if model in REFERENCE_MARKERS:
        return REFERENCE_MARKERS[model]
    external = [e for e in engines_of(rows) if declared(_first(rows, e))["external"]]
    if engine not in external:
        return ("o", 6, True)
    return EXTERNAL_MARKERS[external.index(engine) % len(EXTERNAL_MARKERS)]


def _first(rows: pd.DataFrame, engine: str) -> dict:
    return rows[rows.engine == engine].iloc[0].to_dict()


def engine_points(ax, rows: pd.DataFrame, y: str, colours: dict, engines=None,
                  bounds: tuple[str, str] | None = None, label=None) -> int:  # fmt: skip
    """Points y over Omega of the engines' successful rows, marker per engine, colour per b.

    engines: which (default: the time-domain ones); ``bounds`` = (lo column, hi column)
    draws error bars; returns the number of points.
    """
    count = 0
    for engine in time_domain(rows) if engines is None else engines:
        marker_, size, filled = marker(rows, engine)
        sub = _ok(rows[rows.engine == engine], y)
        for b, group in sub.groupby("b_key", sort=True, dropna=False):
            colour = colours.get(b, "0.3")
            yerr = None
            if bounds is not None:
                lo, hi = (group[c].to_numpy(float) for c in bounds)
                yv = group[y].to_numpy(float)
                yerr = np.nan_to_num(np.vstack([yv - lo, hi - yv]).clip(min=0))
            laws = set(group.contact_law) - set(PAPER_LAWS)
            what = ", ".join(sorted(laws)) if laws else f"b = {b:.3g}"
            text = label(engine, b, group) if label else f"{engine}, {what}"
            ax.errorbar(group.Omega, group[y], yerr=yerr, fmt=marker_, ms=size, ls="none",
                        mfc=colour if filled else "none", mec=colour, ecolor=colour,
                        mew=1.3, capsize=3, label=text, zorder=3)  # fmt: skip
            count += len(group)
    return count


def _failed_note(frame: pd.DataFrame) -> str:
    failed = int((frame.status != "ok").sum())
    return f" ({failed} failed row{'s' * (failed > 1)} not shown)" if failed else ""


def _no_data(ax, what: str) -> None:
    ax.text(0.5, 0.5, f"no successful {what}", ha="center", va="center",
            transform=ax.transAxes, color="0.4")  # fmt: skip


def panels(plt, n: int, nrows: int = 1, height: float = 4.8, width: float = 7.5):
    """Return a figure of n columns (one per drive kind) and nrows rows; axes as a 2-d array."""
    fig, axes = plt.subplots(nrows, n, figsize=(width * n, height * nrows), squeeze=False,
                             sharex="col")  # fmt: skip
    return fig, axes


def legend(ax, outside: bool = False) -> None:
    """Draw the axes' legend, inside (best place) or to the right of the axes (if any)."""
    if not ax.get_legend_handles_labels()[0]:
        return
    if outside:
        ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    else:
        ax.legend(fontsize=8)


def save(plt, fig, path: Path) -> Path:
    """Lay out the figure, save it to ``path`` at ``DPI`` dots per inch and close it."""
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


OMEGA_LABEL = r"$\Omega = \omega T$ (dimensionless)"
RESPONSE_LABEL = r"reciprocal response $|R^{-1}| = A_0 / A_N$ (dimensionless)"


def response_panel(ax, rows: pd.DataFrame, colours: dict, engines=None,
                   label=None, column: Column | None = None) -> None:  # fmt: skip
    """|R^-1| over Omega: continuum theory lines, discrete linear line(s), engine points.

    engines: whose points (default: the time-domain ones). ``column`` (a scene's column)
    draws its exact discrete linear line instead of the per-b lines of the rows; when
    neither applies (several N) the linear response rows are points.
    """
    engines = tuple(time_domain(rows) if engines is None else engines)
    Omega = omega_grid(rows.Omega)
    bs = set(rows.b_key.dropna()) if column is None else {_b_key(column.b)}
    paper = rows.contact_law.isin(PAPER_LAWS).all() if column is None else column.law is None
    if paper:  # the lines are the paper law's (another law's references are its rows)
        theory_lines(ax, Omega, bs, colours)
    if column is not None:
        kind = _uniform(rows.drive_kind) or "bead"
        h = linear.top_response(column, kind, Omega / column.time_scale)
        ax.plot(Omega, 1 / np.abs(h), "-", lw=0.8, color=colours.get(_b_key(column.b), "C0"),
                label=f"discrete linear, N = {column.n_beads}, {kind} drive")  # fmt: skip
    elif not (paper and discrete_lines(ax, Omega, _ok(rows), colours)):
        models = ("linear",) if paper else ("linear", "continuum")  # their rows as points
        response = set(rows.loc[rows.model.isin(models), "engine"])
        engines = (*engines, *[e for e in engines_of(rows) if e in response - set(engines)])
    if not engine_points(ax, rows, "reciprocal_response", colours, engines, label=label):
        _no_data(ax, f"points of {', '.join(engines)}")
    ax.axhline(1.0, color="0.6", lw=0.8)
    ax.set_xlim(0, Omega[-1])
    ax.set_ylim(bottom=0)
    ax.set_xlabel(OMEGA_LABEL)
    ax.set_ylabel(RESPONSE_LABEL)
    legend(ax)


def _kinds(frame: pd.DataFrame) -> list[str]:
    return sorted(set(frame.drive_kind)) or ["bead"]


# --- the figures --------------------------------------------------------------------------


def response_figure(frame: pd.DataFrame, path: Path) -> Path:
    """response.png: the paper's figure with the campaign's points, one panel per drive."""
    plt = pyplot()
    colours = b_colours(frame.b_key)
    kinds = _kinds(frame)
    fig, axes = panels(plt, len(kinds))
    for ax, kind in zip(axes[0], kinds, strict=True):
        rows = frame[frame.drive_kind == kind]
        response_panel(ax, rows, colours)
        ax.set_title(f"Reciprocal response, {kind} drive{_failed_note(rows)}")
    return save(plt, fig, path)


def _pair_values(table: pd.DataFrame, a: str, b: str) -> pd.DataFrame:
    pair = table[(table.engine_a == a) & (table.engine_b == b)]
    return pair[np.isfinite(pair.relative_difference.astype(float))].sort_values("Omega")


def figure_pairs(table: pd.DataFrame) -> list[tuple[str, str]]:
    """Return the pairs drawn: the first engine against the others, the references' pairs.

    The first engine against the continuum is left out when a linear response engine is
    there too: the linear vs continuum pair shows the same (finite N) difference.
    """
    pairs = dict.fromkeys(zip(table.engine_a, table.engine_b, table.relation, strict=True))
    first = next(iter(pairs))[0] if pairs else None
    references = [(a, b) for a, b, relation in pairs if relation == "continuum"]
    mine = [(a, b) for a, b, relation in pairs if a == first
            and (relation != "continuum, time domain" or not references)]  # fmt: skip
    return mine + references


def agreement_figure(table: pd.DataFrame, path: Path) -> Path:
    """agreement.png: |relative difference| and the scaled error of the pairs over Omega."""
    plt = pyplot()
    fig, axes = panels(plt, 1, nrows=2, height=3.8, width=10.5)
    top, bottom = axes[0, 0], axes[1, 0]
    floored = False
    drawn = 0
    for i, (a, b) in enumerate(figure_pairs(table)):
        pair = _pair_values(table, a, b)
        if pair.empty:
            continue
        colour = f"C{i}"
        first = pair.iloc[0]
        rtol, atol, what = first.tolerance_rtol, first.tolerance_atol, first.what_differs
        rel = np.abs(pair.relative_difference.to_numpy(float))
        floored |= bool((rel < ZERO_FLOOR).any())
        passed = int(pair.passed.astype(bool).sum())
        label = f"{a} vs {b} ({what}): {passed}/{len(pair)} within tolerance"
        top.plot(pair.Omega, np.maximum(rel, ZERO_FLOOR), "o-", color=colour, ms=5, lw=0.8,
                 label=label)  # fmt: skip
        top.axhline(rtol + atol, color=colour, ls="--", lw=1,
                    label=f"tolerance {a} vs {b}: rtol + atol = {rtol + atol:.2g}")  # fmt: skip
        bottom.plot(pair.Omega, np.maximum(pair.scaled_error.to_numpy(float), ZERO_FLOOR), "o-",
                    color=colour, ms=5, lw=0.8, label=f"{a} vs {b}")  # fmt: skip
        drawn += 1
    top.set_yscale("log")
    bottom.set_yscale("log")
    bottom.axhline(1.0, color="r", lw=1.2, label="tolerance (scaled error = 1)")
    if not drawn:
        _no_data(top, "engine pairs")
    floor_note = f"; exact zeros drawn at {ZERO_FLOOR:g}" if floored else ""
    top.set_ylabel(f"|relative difference of $R^{{-1}}$| (dimensionless{floor_note})")
    top.set_title("Agreement between engines; relative tolerance at $|R^{-1}| = 1$ dashed")
    bottom.set_ylabel(r"scaled error $|a-b| / (atol + rtol |b|)$ (dimensionless)")
    bottom.set_title("Scaled error: a pair passes at or below 1")
    bottom.set_xlabel(OMEGA_LABEL)
    for ax in (top, bottom):
        legend(ax, outside=True)
    return save(plt, fig, path)


def onset_figure(frame: pd.DataFrame, path: Path, threshold: float = FINITE_AMPLITUDE) -> Path:
    """onset.png: Gamma_c over Omega against the theory and the discrete linear prediction.

    Top: Gamma_c of the time-domain engines (bisection brackets as error bars), |R^-1|
    of the continuum per b, the discrete linear Gamma_c, Gamma = 1; points in the
    finite-amplitude regime (A0_c / gamma^2 > threshold) on a grey disc. Bottom: A0_c / gamma^2.
    """
    plt = pyplot()
    colours = b_colours(frame.b_key)
    kinds = _kinds(frame)
    fig, axes = panels(plt, len(kinds), nrows=2, height=4.2, width=10.5)
    regime_label = f"finite amplitude: $A_{{0c}}/\\gamma^2 > {threshold:g}$"
    for j, kind in enumerate(kinds):
        top, bottom = axes[0, j], axes[1, j]
        rows = frame[frame.drive_kind == kind]
        timed = _ok(rows[rows.engine.isin(time_domain(rows))], "Gamma_c")
        Omega = omega_grid(rows.Omega)
        theory_lines(top, Omega, set(rows.b_key.dropna()), colours)
        finite = timed[timed.amplitude_over_gamma_squared > threshold]
        if len(finite):
            top.scatter(finite.Omega, finite.Gamma_c, s=320, color="0.82", zorder=1,
                        label=regime_label)  # fmt: skip
        lin = _ok(rows, "Gamma_c_linear").drop_duplicates(["Omega", "b_key", "n_beads"])
        for b, group in lin.groupby("b_key"):
            top.plot(group.Omega, group.Gamma_c_linear, "x", ms=8, mew=1.5,
                     color=colours.get(b, "0.3"),
                     label=f"discrete linear $\\Gamma_c = |R^{{-1}}|$, b = {b:.3g}")  # fmt: skip
        if not engine_points(
            top,
            rows,
            "Gamma_c",
            colours,
            bounds=("Gamma_c_lo", "Gamma_c_hi"),
            label=lambda e, b, g: f"{e} $\\Gamma_c$ (bisection), b = {b:.3g}",
        ):
            _no_data(top, "time-domain onsets")  # fmt: skip
        top.axhline(1.0, color="r", lw=1, label=r"$\Gamma = 1$")
        top.set_xlim(0, Omega[-1])
        top.set_ylim(bottom=0)
        top.set_ylabel(r"critical drive $\Gamma_c = A_{0c}\omega^2/g$ (dimensionless)")
        top.set_title(f"Onset of separation, {kind} drive{_failed_note(rows)}")
        legend(top, outside=True)
        engine_points(bottom, rows, "amplitude_over_gamma_squared", colours,
                      label=lambda e, b, g: f"{e}, b = {b:.3g}")  # fmt: skip
        top_value = _nanmax_abs(timed.amplitude_over_gamma_squared)
        top_value = max(10 * threshold, 2 * top_value if np.isfinite(top_value) else 0.0)
        bottom.axhspan(threshold, top_value, color="0.9", zorder=0, label=regime_label)
        bottom.axhline(threshold, color="0.4", ls="--", lw=1)
        bottom.set_yscale("log")
        bottom.set_xlabel(OMEGA_LABEL)
        bottom.set_ylabel(r"onset amplitude $A_{0c}/\gamma^2$ (dimensionless)")
        bottom.set_title("Onset amplitude against the static compression scale $\\gamma^2$")
        legend(bottom, outside=True)
    return save(plt, fig, path)


def scene_response_figure(scene, rows: list[dict], path) -> Path:
    """R^-1 over Omega: continuum theory, discrete linear response, engine points at the scene."""
    plt = pyplot()
    frame = read_frame(pd.DataFrame(rows))
    col = scene.column
    fig, axes = plt.subplots(figsize=(7, 4.5))
    response_panel(axes, frame, b_colours(frame.b_key), engines=engines_of(frame), column=col,
                   label=lambda e, b, g: f"{e}: {g.reciprocal_response.iloc[0]:.6g}")  # fmt: skip
    axes.set_xlabel(rf"$\Omega = \omega T$ (dimensionless; T = {col.time_scale:.4g} s)")
    axes.set_title(f"{scene.source}: A0 = {scene.drive.amplitude:.3g} m, Gamma = {scene.Gamma:.3g}")
    return save(plt, fig, path)

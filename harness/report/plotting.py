"""Drawing helpers of the figures: one colour and marker per engine, reference lines, points.

Shared by ``figures`` (the report's response, agreement and onset figures), ``verdict_figures``
(phase, matrix, trajectories, regression) and the studies' figures.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from beadcol.harness.report.tables import (
    _b_key,
    _ok,
    engines_of,
    time_domain,
)  # fmt: skip
from beadcol.harness.scene import MAX_BEADS
from beadcol.reference_solver import linear, theory
from beadcol.reference_solver.params import (
    DRIVE_KINDS,
    LENGTH_CONVENTIONS,
    Column,
    alpha_from_beta,
    mu_from_kappa,
    radius_from_length,
)  # fmt: skip

DPI = 120
PAPER_LAWS = ("hertz/viscoelastic", "hertz/none", "")  # "": rows of beadcol 0.1
# One colour and one marker per engine, the same in every figure: each code beside its
# round-off twin (LAMMPS: native, LIGGGHTS: native-secant, Yade: native-euler, KRATOS:
# native-ahead); red is left for what fails. Other engines take FALLBACK in name order.
ENGINE_STYLE = {
    "native": ("#1f77b4", "o"), "lammps": ("#ff7f0e", "s"),
    "native-secant": ("#17becf", "v"), "liggghts": ("#2ca02c", "D"),
    "native-euler": ("#e377c2", "^"), "yade": ("#9467bd", "h"),
    "native-ahead": ("#bcbd22", "<"), "kratos": ("#8c564b", "p"),
    "native-predictor": ("#843c39", ">"), "native-richardson": ("#393b79", "8"),
    "linear": ("#737373", "x"), "bessel": ("#000000", "+"),
}  # fmt: skip
FALLBACK = (("#637939", "*"), ("#7b4173", "d"), ("#3182bd", "H"), ("#e6550d", "P"),
            ("#31a354", "X"), ("#756bb1", "*"), ("#636363", "d"), ("#ce6dbd", "H"))  # fmt: skip
FAIL = "#d62728"
# b when a figure has several: line style of the reference lines, fill of the points.
B_STYLES = (("-", "none"), ("--", "full"), (":", "left"), ("-.", "bottom"))
ZERO_FLOOR = 1e-17  # an exactly vanishing difference on a log axis


def _style_of(engines) -> dict[str, tuple[str, str]]:
    names = list(dict.fromkeys(str(e) for e in engines))
    others = sorted(e for e in names if e not in ENGINE_STYLE)
    style = {e: FALLBACK[i % len(FALLBACK)] for i, e in enumerate(others)}
    return {e: ENGINE_STYLE.get(e) or style[e] for e in names}


def engine_colours(engines) -> dict[str, str]:
    """One colour per engine, the same in every figure (known engines fixed, others by name)."""
    return {e: colour for e, (colour, _) in _style_of(engines).items()}


def engine_markers(engines) -> dict[str, str]:
    """One marker shape per engine, as stable as ``engine_colours``."""
    return {e: shape for e, (_, shape) in _style_of(engines).items()}


def engine_order(engines) -> list[str]:
    """Engines in the figures' order: the known ones as in ENGINE_STYLE, then by name."""
    known = list(ENGINE_STYLE)
    rank = {e: (known.index(e) if e in known else len(known) - 2, e) for e in set(engines)}
    return sorted(rank, key=rank.get)


def b_styles(bs) -> dict[float, tuple[str, str]]:
    """(line style, marker fill) per damping value b; one b: solid lines, open markers."""
    values = sorted({float(x) for x in bs if np.isfinite(x)})
    return {b: B_STYLES[i % len(B_STYLES)] for i, b in enumerate(values)}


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


def omega_grid(Omega_values, n: int = 800) -> np.ndarray:
    """Omega from near 0 to beyond the data (at least to 6, the paper's range)."""
    finite = [x for x in Omega_values if np.isfinite(x)]
    top = max([6.0] + [1.1 * x for x in finite])
    return np.linspace(top / n, top, n)


def _uniform(values):
    """Return the single value of a column, or None when it takes several (or none)."""
    distinct = {v for v in values if not (isinstance(v, float) and math.isnan(v))}
    return distinct.pop() if len(distinct) == 1 else None


LEAD = np.pi / 4  # a phase lag shrinks by less than this between neighbouring Omega


def unwrap_lag(phi) -> np.ndarray:
    """Unwrap a phase over increasing Omega as a lag that starts at 0 (Omega -> 0).

    Each step is taken in (-2 pi + LEAD, LEAD]: the lag grows (each resonance adds pi)
    and shrinks by less than LEAD between neighbours. NaNs stay NaN.
    """
    phi = np.asarray(phi, dtype=float).copy()
    ok = np.isfinite(phi)
    steps = np.diff(np.concatenate([[0.0], phi[ok]]))
    phi[ok] = np.cumsum(LEAD - np.mod(LEAD - steps, 2 * np.pi))
    return phi


def onto(phi, Omega, ref_Omega, ref_phi) -> np.ndarray:
    """Return phases moved by multiples of 2 pi to the branch nearest a reference's."""
    phi, keep = np.asarray(phi, dtype=float), np.isfinite(ref_phi)
    if not keep.any():
        return phi
    target = np.interp(Omega, np.asarray(ref_Omega)[keep], np.asarray(ref_phi)[keep])
    return phi + 2 * np.pi * np.round((target - phi) / (2 * np.pi))


def _quantity(r: np.ndarray, phase: bool) -> np.ndarray:
    """|R^-1|, or the top bead's phase arg H = -arg R^-1 (rad, as rows' response_phase).

    The phase unwrapped as a lag (``unwrap_lag``).
    """
    return unwrap_lag(-np.angle(r)) if phase else np.abs(r)


def continuum_lines(ax, Omega, bs, phase: bool = False) -> None:
    """Draw the paper law's continuum theory: per b > 0 (black), undamped (grey, |R^-1| only)."""
    styles = b_styles(bs)
    if not phase:
        ax.plot(Omega, np.abs(theory.reciprocal_response(Omega, 0.0)), "-", lw=0.8,
                color="0.6", label="continuum theory, undamped (paper)")  # fmt: skip
    for b in sorted(styles):
        if b > 0:
            ax.plot(Omega, _quantity(theory.reciprocal_response(Omega, b), phase), lw=1.1,
                    ls=styles[b][0], color=engine_colours(["bessel"])["bessel"],
                    label=f"continuum theory, b = {b:.3g}")  # fmt: skip


def reference_lines(ax, Omega, rows: pd.DataFrame, phase: bool = False,
                    column: Column | None = None) -> dict | None:  # fmt: skip
    """Draw the paper law's continuum theory per b and the discrete linear line(s).

    ``column`` (a scene's) draws its exact discrete linear line; else one per b when the
    rows have one N. Returns the discrete linear lines' values on Omega per b, or None when
    the rows' references have to be points instead (several N, or a law other than the
    paper's, whose references are only its rows).
    """
    colours = engine_colours(["linear", "bessel"])
    bs = set(rows.b_key.dropna()) if column is None else {_b_key(column.b)}
    styles = b_styles(bs)
    paper = rows.contact_law.isin(PAPER_LAWS).all() if column is None else column.law is None
    if paper:
        continuum_lines(ax, Omega, bs, phase)
    if column is not None:
        kind = _uniform(rows.drive_kind) or "bead"
        values = _quantity(1 / linear.top_response(column, kind, Omega / column.time_scale), phase)
        ax.plot(Omega, values, "-", lw=1.1, color=colours["linear"],
                label=f"discrete linear, N = {column.n_beads}")  # fmt: skip
        return {_b_key(column.b): values}
    n_beads = _uniform(rows.n_beads)
    kind = _uniform(rows.drive_kind)
    convention = _uniform(rows.get("length_convention", pd.Series(["paper"]))) or "paper"
    if not paper or (n_beads is None or kind not in DRIVE_KINDS
            or convention not in LENGTH_CONVENTIONS or not float(n_beads).is_integer()
            or not 1 <= n_beads <= MAX_BEADS):  # fmt: skip
        return None
    lines = {}
    for b in sorted(bs):
        r = discrete_reciprocal_response(Omega, int(n_beads), b, kind, convention)
        lines[b] = _quantity(r, phase)
        ax.plot(Omega, lines[b], lw=1.1, ls=styles[b][0], color=colours["linear"],
                label=f"discrete linear, N = {int(n_beads)}, b = {b:.3g}")  # fmt: skip
    return lines


def _on_branches(rows: pd.DataFrame, Omega, lines: dict | None, engines) -> pd.DataFrame:
    """Rows whose phases sit on the branch of their b's discrete linear line.

    Without lines, on the unwrapped phases of the linear response rows (else of the first
    engine's).
    """
    rows = rows.copy()
    for b, group in rows.groupby("b_key", dropna=False):
        if lines and b in lines:
            ref = (Omega, lines[b])
        else:
            ok = _ok(group, "response_phase").sort_values("Omega")
            linear_rows = ok[ok.model == "linear"]
            ref_rows = linear_rows if len(linear_rows) else ok[ok.engine == (engines or [""])[0]]
            ref_rows = ref_rows.drop_duplicates("Omega")
            ref = (ref_rows.Omega.to_numpy(float), unwrap_lag(ref_rows.response_phase))
        if len(ref[0]):
            rows.loc[group.index, "response_phase"] = onto(group.response_phase, group.Omega, *ref)
    return rows


def pi_axis(ax) -> None:
    """Ticks at multiples of pi / 2 (pi, 2 pi on longer ranges) labelled as such."""
    from matplotlib.ticker import FuncFormatter, MultipleLocator

    lo, hi = ax.get_ylim()
    step = np.pi * (0.5 if hi - lo <= 3 * np.pi else 1.0 if hi - lo <= 12 * np.pi else 4.0)

    def name(y, _):
        k = round(2 * y / np.pi)
        if k == 0:
            return "0"
        if k % 2:
            return rf"${'-' * (k < 0)}{abs(k) if abs(k) != 1 else ''}\pi/2$"
        return rf"${'-' * (k < 0)}{abs(k) // 2 if abs(k) != 2 else ''}\pi$"

    ax.yaxis.set_major_locator(MultipleLocator(step))
    ax.yaxis.set_major_formatter(FuncFormatter(name))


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

"""The campaign report: tables (CSV) and figures (PNG) from a campaign folder's results.csv.

``report(folder)`` reads ``folder/results.csv`` (written by ``beadcol sweep``) and writes

- ``report_results.csv``: the main columns, one row per case and engine (failed rows too);
- ``agreement.csv``: every pair of engines that both succeeded on a scene, against the
  pair's stated tolerance (``compare.TOLERANCES``; the same code as ``beadcol compare``);
- ``agreement_summary.csv``: per pair of engines, cases, passed, the worst errors;
- ``response.png``: the paper's figure, |R^-1| over Omega, theory lines and engine points;
- ``agreement.png``: relative differences of the engine pairs over Omega, tolerances drawn;
- for an onset campaign (column ``Gamma_c``) also ``onset.csv`` and ``onset.png``: the
  critical Gamma against |R^-1| and the discrete linear prediction, both amplitude regimes.

Failed rows are skipped in the figures and counted in the tables and figure titles.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from reference_solver import linear, theory
from reference_solver.params import Column, alpha_from_beta, mu_from_kappa, radius_from_length

from .compare import ENGINE_ORDER, TOLERANCES, agreement, tolerance
from .results import write_table
from .scene import SceneError

__all__ = ["TOLERANCES", "report", "FINITE_AMPLITUDE"]

# report_results.csv: the main columns, then the onset columns when present.
MAIN_COLUMNS = [
    "case", "engine", "status", "n_beads", "drive_kind", "Omega", "b", "Gamma", "amplitude",
    "reciprocal_response", "response_phase", "response_spread", "dt", "steps", "wall_time_s",
    "lammps_version", "message",
]  # fmt: skip
ONSET_COLUMNS = [
    "Gamma_c", "Gamma_c_lo", "Gamma_c_hi", "Gamma_c_linear", "Gamma_c_theory",
    "onset_tolerance", "onset_amplitude", "amplitude_over_gamma_squared", "gamma_squared",
    "separated_below_one",
]  # fmt: skip
SCENE_COLUMNS = ["case", "Omega", "b", "n_beads", "drive_kind", "Gamma", "amplitude"]
AGREEMENT_COLUMNS = SCENE_COLUMNS + [
    "scene_id", "engine_a", "engine_b", "reciprocal_response_a", "reciprocal_response_b",
    "relative_difference", "phase_difference_rad", "scaled_error", "tolerance_rtol",
    "tolerance_atol", "passed", "what_differs", "window_spread",
]  # fmt: skip
SUMMARY_COLUMNS = [
    "engine_a", "engine_b", "cases", "compared", "passed", "failed", "not_compared",
    "worst_scaled_error", "worst_case", "worst_abs_relative_difference",
    "worst_abs_phase_difference_rad", "tolerance_rtol", "tolerance_atol", "what_differs",
]  # fmt: skip
ONSET_TABLE_COLUMNS = [
    "case", "Omega", "b", "n_beads", "drive_kind", "engine", "status", "Gamma_c",
    "Gamma_c_lo", "Gamma_c_hi", "bracket", "Gamma_c_linear", "Gamma_c_theory",
    "relative_difference_to_linear", "relative_difference_to_theory", "onset_amplitude",
    "amplitude_over_gamma_squared", "regime", "separated_below_one", "message",
]  # fmt: skip

TIME_DOMAIN = ("native", "lammps")
# The pairs drawn in agreement.png.
FIGURE_PAIRS = (("native", "linear"), ("native", "lammps"), ("linear", "bessel"))
# Onset amplitude over gamma^2 (the static compression scale) above which the onset is in
# the finite-amplitude regime, where the linear criterion Gamma_c = |R^-1| need not hold.
FINITE_AMPLITUDE = 0.1
# Marker, size and filled per engine (native filled circles, lammps open squares).
MARKERS = {"native": ("o", 6, True), "lammps": ("s", 10, False),
           "linear": ("x", 7, True), "bessel": ("+", 9, True)}  # fmt: skip
DPI = 120
ZERO_FLOOR = 1e-17  # an exactly vanishing difference on a log axis


# --- reading ------------------------------------------------------------------------------


def _b_key(b) -> float:
    """b rounded to 10 significant digits, so that one damping value is one group."""
    return float(f"{b:.10g}") if np.isfinite(b) else math.nan


def read_results(path: str | Path) -> pd.DataFrame:
    """results.csv, through ``read_frame``; a missing or unreadable file is a SceneError."""
    try:
        frame = pd.read_csv(path)
    except FileNotFoundError:
        raise SceneError(f"{path}: missing (run beadcol sweep with --out on this folder)") from None
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as err:
        raise SceneError(f"{path}: not a results table: {err}") from None
    if "engine" not in frame.columns or "status" not in frame.columns:
        raise SceneError(f"{path}: not a results table (no engine and status columns)")
    return read_frame(frame)


def read_frame(frame: pd.DataFrame) -> pd.DataFrame:
    """Result rows with every column the report uses (missing ones empty), types tidied."""
    frame = frame.copy()
    for col in MAIN_COLUMNS + ["scene_id"]:
        if col not in frame.columns:
            frame[col] = math.nan
    numeric = ["n_beads", "Omega", "b", "Gamma", "amplitude", "reciprocal_response",
               "response_phase", "response_spread", "dt", "steps", "wall_time_s"]  # fmt: skip
    numeric += [c for c in ONSET_COLUMNS if c in frame.columns and c != "separated_below_one"]
    for col in numeric:
        frame[col] = pd.to_numeric(frame[col], errors="coerce")
    for col in ("case", "engine", "status", "drive_kind", "lammps_version", "message"):
        values = frame[col].astype(object)
        frame[col] = values.where(values.notna(), "").astype(str)
    frame.loc[frame.drive_kind == "", "drive_kind"] = "bead"
    if frame.case.eq("").all():
        frame["case"] = [f"row {i}" for i in range(len(frame))]
    ids = frame.scene_id.astype(object)
    frame["scene_id"] = ids.where(ids.notna() & (ids.astype(str) != ""), "case " + frame.case)
    frame["b_key"] = frame.b.map(_b_key)
    return frame


def _ok(frame: pd.DataFrame, column: str | None = None) -> pd.DataFrame:
    """The rows that succeeded (and have a finite ``column``)."""
    keep = frame.status == "ok"
    if column is not None:
        keep &= np.isfinite(frame[column].astype(float))
    return frame[keep]


def _engines(frame: pd.DataFrame) -> list[str]:
    present = set(frame.engine)
    return [e for e in ENGINE_ORDER if e in present] + sorted(present - set(ENGINE_ORDER))


# --- tables -------------------------------------------------------------------------------


def results_table(frame: pd.DataFrame) -> pd.DataFrame:
    """report_results.csv: the main columns (and the onset ones), one row per case/engine."""
    cols = MAIN_COLUMNS + [c for c in ONSET_COLUMNS if c in frame.columns]
    return frame[cols].reset_index(drop=True)


def agreement_table(frame: pd.DataFrame) -> pd.DataFrame:
    """agreement.csv: ``compare.agreement`` of every scene, with the scene's coordinates."""
    parts = []
    for _, scene in frame.groupby("scene_id", sort=False):
        rows = scene.to_dict("records")
        table = agreement(rows)
        if len(table):
            first = rows[0]
            for col in SCENE_COLUMNS:
                table[col] = first[col]
            parts.append(table[AGREEMENT_COLUMNS])
    if not parts:
        return pd.DataFrame(columns=AGREEMENT_COLUMNS)
    return pd.concat(parts, ignore_index=True)


def _nanmax_abs(values) -> float:
    values = np.abs(np.asarray(values, dtype=float))
    values = values[~np.isnan(values)]
    return float(values.max()) if values.size else math.nan


def summary_table(frame: pd.DataFrame, table: pd.DataFrame) -> pd.DataFrame:
    """agreement_summary.csv: per pair of engines present, how many scenes, passed, worst."""
    engines = _engines(frame)
    by_scene = {sid: set(s.engine) for sid, s in frame.groupby("scene_id", sort=False)}
    out = []
    for i, a in enumerate(engines):
        for b in engines[i + 1 :]:
            cases = sum(a in e and b in e for e in by_scene.values())
            if not cases:
                continue
            pair = table[(table.engine_a == a) & (table.engine_b == b)]
            scaled = pair.scaled_error.astype(float)
            worst = pair.loc[scaled.idxmax()] if scaled.notna().any() else None
            rtol, atol, what = tolerance(a, b)
            out.append({
                "engine_a": a, "engine_b": b, "cases": cases, "compared": len(pair),
                "passed": int(pair.passed.astype(bool).sum()),
                "failed": int((~pair.passed.astype(bool)).sum()),
                "not_compared": cases - len(pair),
                "worst_scaled_error": math.nan if worst is None else float(worst.scaled_error),
                "worst_case": "" if worst is None else worst.case,
                "worst_abs_relative_difference": _nanmax_abs(pair.relative_difference),
                "worst_abs_phase_difference_rad": _nanmax_abs(pair.phase_difference_rad),
                "tolerance_rtol": rtol, "tolerance_atol": atol, "what_differs": what,
            })  # fmt: skip
    return pd.DataFrame(out, columns=SUMMARY_COLUMNS)


def regime(amplitude_over_gamma_squared: float, threshold: float = FINITE_AMPLITUDE) -> str:
    """'small amplitude', 'finite amplitude' (A0_c / gamma^2 > threshold), or '' if unknown."""
    x = float(amplitude_over_gamma_squared)
    if not np.isfinite(x):
        return ""
    return "finite amplitude" if x > threshold else "small amplitude"


def _relative(a: pd.Series, b: pd.Series) -> pd.Series:
    with np.errstate(divide="ignore", invalid="ignore"):
        return (a - b) / b


def onset_table(frame: pd.DataFrame, threshold: float = FINITE_AMPLITUDE) -> pd.DataFrame:
    """onset.csv: the critical Gamma of every case and engine against both predictions."""
    out = frame.copy()
    for col in ONSET_COLUMNS:
        if col not in out.columns:
            out[col] = math.nan
    out["bracket"] = out.Gamma_c_hi - out.Gamma_c_lo
    out["relative_difference_to_linear"] = _relative(out.Gamma_c, out.Gamma_c_linear)
    out["relative_difference_to_theory"] = _relative(out.Gamma_c, out.Gamma_c_theory)
    out["regime"] = [regime(x, threshold) for x in out.amplitude_over_gamma_squared]
    return out[ONSET_TABLE_COLUMNS].reset_index(drop=True)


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
    """The single value of a column, or None when it takes several (or none)."""
    distinct = {v for v in values if not (isinstance(v, float) and math.isnan(v))}
    return distinct.pop() if len(distinct) == 1 else None


def discrete_lines(ax, Omega: np.ndarray, panel: pd.DataFrame, colours: dict) -> bool:
    """The discrete linear |R^-1| per b when the panel has one N; False if it has several."""
    n_beads = _uniform(panel.n_beads)
    kinds = _uniform(panel.drive_kind)
    conventions = panel.get("length_convention", pd.Series(["paper"]))
    convention = _uniform(conventions) or "paper"
    if n_beads is None or kinds is None or convention not in ("paper", "surface"):
        return False
    for b in sorted(set(panel.b_key.dropna())):
        r = discrete_reciprocal_response(Omega, int(n_beads), b, kinds, convention)
        ax.plot(Omega, np.abs(r), "-", lw=0.8, alpha=0.9, color=colours.get(b, "0.3"),
                label=f"discrete linear, N = {int(n_beads)}, b = {b:.3g}")  # fmt: skip
    return True


def engine_points(ax, rows: pd.DataFrame, y: str, colours: dict, engines=TIME_DOMAIN,
                  bounds: tuple[str, str] | None = None, label=None) -> int:  # fmt: skip
    """Points y over Omega of the engines' successful rows, marker per engine, colour per b.

    ``bounds`` = (lo column, hi column) draws error bars; returns the number of points.
    """
    count = 0
    for engine in engines:
        marker, size, filled = MARKERS.get(engine, ("d", 7, True))
        sub = _ok(rows[rows.engine == engine], y)
        for b, group in sub.groupby("b_key", sort=True, dropna=False):
            colour = colours.get(b, "0.3")
            yerr = None
            if bounds is not None:
                lo, hi = (group[c].to_numpy(float) for c in bounds)
                yv = group[y].to_numpy(float)
                yerr = np.nan_to_num(np.vstack([yv - lo, hi - yv]).clip(min=0))
            text = label(engine, b, group) if label else f"{engine}, b = {b:.3g}"
            ax.errorbar(group.Omega, group[y], yerr=yerr, fmt=marker, ms=size, ls="none",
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
    """A figure of n columns (one per drive kind) and nrows rows; axes as a 2-d array."""
    fig, axes = plt.subplots(nrows, n, figsize=(width * n, height * nrows), squeeze=False,
                             sharex="col")  # fmt: skip
    return fig, axes


def legend(ax, outside: bool = False) -> None:
    """The axes' legend, inside (best place) or to the right of the axes."""
    if outside:
        ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    else:
        ax.legend(fontsize=8)


def save(plt, fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


OMEGA_LABEL = r"$\Omega = \omega T$ (dimensionless)"
RESPONSE_LABEL = r"reciprocal response $|R^{-1}| = A_0 / A_N$ (dimensionless)"


def response_panel(ax, rows: pd.DataFrame, colours: dict, engines=TIME_DOMAIN,
                   label=None, column: Column | None = None) -> None:  # fmt: skip
    """|R^-1| over Omega: continuum theory lines, discrete linear line(s), engine points.

    ``column`` (a scene's column) draws its exact discrete linear line instead of the
    per-b lines of the rows; when neither applies (several N) the linear rows are points.
    """
    Omega = omega_grid(rows.Omega)
    bs = set(rows.b_key.dropna()) if column is None else {_b_key(column.b)}
    theory_lines(ax, Omega, bs, colours)
    if column is not None:
        kind = _uniform(rows.drive_kind) or "bead"
        h = linear.top_response(column, kind, Omega / column.time_scale)
        ax.plot(Omega, 1 / np.abs(h), "-", lw=0.8, color=colours.get(_b_key(column.b), "C0"),
                label=f"discrete linear, N = {column.n_beads}, {kind} drive")  # fmt: skip
    elif not discrete_lines(ax, Omega, _ok(rows), colours) and "linear" not in engines:
        engines = (*engines, "linear")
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


def agreement_figure(table: pd.DataFrame, path: Path) -> Path:
    """agreement.png: |relative difference| and the scaled error of the pairs over Omega."""
    plt = pyplot()
    fig, axes = panels(plt, 1, nrows=2, height=3.8, width=10.5)
    top, bottom = axes[0, 0], axes[1, 0]
    floored = False
    drawn = 0
    for i, (a, b) in enumerate(FIGURE_PAIRS):
        pair = _pair_values(table, a, b)
        if pair.empty:
            continue
        colour = f"C{i}"
        rtol, atol, what = tolerance(a, b)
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
        timed = _ok(rows[rows.engine.isin(TIME_DOMAIN)], "Gamma_c")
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


# --- the report ---------------------------------------------------------------------------


def report(folder: str | Path) -> list[Path]:
    """Tables and figures of a campaign folder from its results.csv; the files written."""
    folder = Path(folder)
    frame = read_results(folder / "results.csv")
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

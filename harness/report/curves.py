"""The references' curves over Omega: continuum and discrete linear R^-1 and phase lines.

The phase is unwrapped as a lag, on an axis in multiples of pi.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from beadcol.harness.report.styles import PAPER_LAWS, b_styles, engine_colours
from beadcol.harness.report.tables import (
    _b_key,
    _ok,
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

"""Agreement between engines on one scene (one implementation, used by ``beadcol compare``
and by the campaign report), and the response figure of one scene."""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping

import numpy as np
import pandas as pd

# Engines in the order of a pair: the second of a pair is the reference of the first.
ENGINE_ORDER = ("native", "lammps", "linear", "bessel")

# Stated tolerances per engine pair: (rtol, atol, what differs between the two).
# A pair passes when |a - b| <= atol + rtol |b| on the reciprocal response (b the reference).
TOLERANCES: dict[frozenset, tuple[float, float, str]] = {
    frozenset(("native", "lammps")): (1e-6, 1e-9, "same model, dt and window: round-off"),
    frozenset(("native", "linear")): (1e-3, 1e-3, "finite amplitude, dt, window"),
    frozenset(("lammps", "linear")): (1e-3, 1e-3, "finite amplitude, dt, window"),
    frozenset(("linear", "bessel")): (2e-2, 2e-2, "finite N (discrete vs continuum)"),
    frozenset(("native", "bessel")): (2e-2, 2e-2, "finite N, finite amplitude, dt, window"),
    frozenset(("lammps", "bessel")): (2e-2, 2e-2, "finite N, finite amplitude, dt, window"),
}
NO_TOLERANCE = (math.nan, math.nan, "no stated tolerance for this pair")


def tolerance(engine_a: str, engine_b: str) -> tuple[float, float, str]:
    """(rtol, atol, what differs) of a pair of engines, in either order."""
    return TOLERANCES.get(frozenset((engine_a, engine_b)), NO_TOLERANCE)


def _rank(engine: str) -> int:
    return ENGINE_ORDER.index(engine) if engine in ENGINE_ORDER else len(ENGINE_ORDER)


def _finite(x) -> bool:
    try:
        return math.isfinite(float(x))
    except (TypeError, ValueError):
        return False


def usable(row: Mapping) -> bool:
    """A row that succeeded and measured a finite reciprocal response."""
    return row.get("status") == "ok" and _finite(row.get("reciprocal_response"))


def wrap_phase(dphi: float) -> float:
    """A phase difference wrapped to (-pi, pi]."""
    wrapped = math.remainder(dphi, 2 * math.pi)  # [-pi, pi]
    return math.pi if wrapped == -math.pi else wrapped


def scaled_error(a: float, b: float, rtol: float, atol: float) -> float:
    """|a - b| / (atol + rtol |b|): at most 1 within tolerance (nan without a tolerance)."""
    allowed = atol + rtol * abs(b)
    if math.isnan(allowed):
        return math.nan
    diff = abs(a - b)
    return diff / allowed if allowed > 0 else (0.0 if diff == 0 else math.inf)


def pair_agreement(a: Mapping, b: Mapping) -> dict:
    """The agreement of two successful rows of one scene; b is the reference.

    Relative difference (a - b)/b, phase difference wrapped to (-pi, pi], and the scaled
    error |a - b| / (atol + rtol |b|) against the pair's stated tolerance (passed if <= 1).
    """
    ra, rb = float(a["reciprocal_response"]), float(b["reciprocal_response"])
    rtol, atol, what = tolerance(a["engine"], b["engine"])
    scaled = scaled_error(ra, rb, rtol, atol)
    dphase = float(a["response_phase"]) - float(b["response_phase"])
    spreads = [float(r.get("response_spread", math.nan)) for r in (a, b)]
    return {
        "scene_id": a["scene_id"], "engine_a": a["engine"], "engine_b": b["engine"],
        "reciprocal_response_a": ra, "reciprocal_response_b": rb,
        "relative_difference": (ra - rb) / rb if rb != 0 else math.inf * (ra - rb),
        "phase_difference_rad": wrap_phase(dphase) if math.isfinite(dphase) else math.nan,
        "scaled_error": scaled, "tolerance_rtol": rtol, "tolerance_atol": atol,
        "passed": bool(scaled <= 1.0), "what_differs": what,
        "window_spread": max(spreads) if any(map(math.isfinite, spreads)) else math.nan,
        "wall_time_a_s": a.get("wall_time_s", math.nan),
        "wall_time_b_s": b.get("wall_time_s", math.nan),
    }  # fmt: skip


def pairs(rows: list[Mapping]):
    """Every pair (a, b) of usable rows, b the later engine of ENGINE_ORDER."""
    ok = sorted((r for r in rows if usable(r)), key=lambda r: _rank(r["engine"]))
    return itertools.combinations(ok, 2)


def agreement(rows: list[dict], trajectories: dict | None = None, amplitude: float = 1.0):
    """One row per pair of successful engines of one scene: ``pair_agreement`` of each.

    Where both engines recorded the top bead's z(t), the largest difference over A0 too.
    """
    trajectories = trajectories or {}
    out = []
    for a, b in pairs(rows):
        entry = pair_agreement(a, b)
        za, zb = trajectories.get(a["engine"]), trajectories.get(b["engine"])
        traj = math.nan
        if za is not None and zb is not None and za.shape == zb.shape:
            traj = float(np.max(np.abs(za - zb))) / amplitude
        entry["trajectory_max_difference_over_A0"] = traj
        out.append(entry)
    return pd.DataFrame(out)


def response_figure(scene, rows: list[dict], path) -> None:
    """R^-1 over Omega: continuum theory, discrete linear response, engine points at the scene."""
    from .report import b_colours, pyplot, read_frame, response_panel, save

    plt = pyplot()
    frame = read_frame(pd.DataFrame(rows))
    col = scene.column
    fig, axes = plt.subplots(figsize=(7, 4.5))
    response_panel(axes, frame, b_colours(frame.b_key), engines=ENGINE_ORDER, column=col,
                   label=lambda e, b, g: f"{e}: {g.reciprocal_response.iloc[0]:.6g}")  # fmt: skip
    axes.set_xlabel(rf"$\Omega = \omega T$ (dimensionless; T = {col.time_scale:.4g} s)")
    axes.set_title(f"{scene.source}: A0 = {scene.drive.amplitude:.3g} m, Gamma = {scene.Gamma:.3g}")
    save(plt, fig, path)

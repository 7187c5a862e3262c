"""Agreement between engines on one scene, with tolerances from what each pair differs in.

One implementation, used by ``beadcol compare`` and by the campaign report.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping

import numpy as np
import pandas as pd

from beadcol import engines
from beadcol.engines.tolerance import TOLERANCES, rank, relation
from beadcol.scene import SceneError

NO_TOLERANCE = (math.nan, math.nan, "no stated tolerance for this pair")
ESTIMATED = "same model, other time scheme: the rows' error estimates plus round-off"


def declared(row: Mapping) -> dict:
    """Return model, scheme and external of a row's engine.

    The row's own columns, else (results of an older beadcol) the engine's declaration, else
    unknown.
    """
    model, scheme = row.get("model"), row.get("scheme")
    try:
        cls = engines.get(str(row.get("engine")))
    except SceneError:
        cls = None
    if not (isinstance(model, str) and model):
        model, scheme = (cls.model, cls.scheme) if cls else ("", "")
    scheme = scheme if isinstance(scheme, str) else ""
    time_domain = cls.time_domain if cls else model == "discrete"
    return {"model": model, "scheme": scheme, "external": cls.external if cls else True,
            "time_domain": time_domain}  # fmt: skip


def pair_relation(a: Mapping, b: Mapping) -> str:
    """Return what two rows' engines differ in ('' when one of them is unknown)."""
    da, db = declared(a), declared(b)
    return relation(da, db) if da["model"] and db["model"] else ""


def tolerance(a: Mapping, b: Mapping) -> tuple[float, float, str]:
    """(rtol, atol, what differs) of two rows' engines, in either order.

    Two rows of one model and different schemes that both carry an ``error_estimate`` are
    held to the sum of their estimates plus round-off, else to the relation's stated
    tolerance (``TOLERANCES``).
    """
    relation = pair_relation(a, b)
    if relation == "truncation":
        estimates = [_number(r.get("error_estimate")) for r in (a, b)]
        if all(map(math.isfinite, estimates)):
            rtol, atol, _ = TOLERANCES["round-off"]
            return sum(estimates) + rtol, atol, ESTIMATED
    return TOLERANCES.get(relation, NO_TOLERANCE)


def _number(x) -> float:
    try:
        return float(x)
    except (TypeError, ValueError):
        return math.nan


def order(row: Mapping) -> tuple:
    """Sort key of a row in a pair: the later row of a pair is the reference."""
    d = declared(row)
    return (rank(d["model"]), d["external"], str(row.get("engine")))


def _finite(x) -> bool:
    return math.isfinite(_number(x))


def usable(row: Mapping) -> bool:
    """Return True for a row that succeeded and measured a finite reciprocal response."""
    return row.get("status") == "ok" and _finite(row.get("reciprocal_response"))


def wrap_phase(dphi: float) -> float:
    """Wrap a phase difference to (-pi, pi]."""
    wrapped = math.remainder(dphi, 2 * math.pi)  # [-pi, pi]
    return math.pi if wrapped == -math.pi else wrapped


def scaled_error(a: float, b: float, rtol: float, atol: float) -> float:
    """Return |a - b| / (atol + rtol |b|): at most 1 within tolerance (nan without a tolerance)."""
    allowed = atol + rtol * abs(b)
    if math.isnan(allowed):
        return math.nan
    diff = abs(a - b)
    return diff / allowed if allowed > 0 else (0.0 if diff == 0 else math.inf)


def pair_agreement(a: Mapping, b: Mapping) -> dict:
    """Return the agreement of two successful rows of one scene; b is the reference.

    Relative difference (a - b)/b, phase difference wrapped to (-pi, pi], and the scaled
    error |a - b| / (atol + rtol |b|) against the pair's stated tolerance (passed if <= 1).
    """
    ra, rb = float(a["reciprocal_response"]), float(b["reciprocal_response"])
    rtol, atol, what = tolerance(a, b)
    scaled = scaled_error(ra, rb, rtol, atol)
    dphase = float(a["response_phase"]) - float(b["response_phase"])
    spreads = [float(r.get("response_spread", math.nan)) for r in (a, b)]
    return {
        "scene_id": a["scene_id"], "engine_a": a["engine"], "engine_b": b["engine"],
        "reciprocal_response_a": ra, "reciprocal_response_b": rb,
        "relative_difference": (ra - rb) / rb if rb != 0 else math.inf * (ra - rb),
        "phase_difference_rad": wrap_phase(dphase) if math.isfinite(dphase) else math.nan,
        "scaled_error": scaled, "tolerance_rtol": rtol, "tolerance_atol": atol,
        "relation": pair_relation(a, b),
        "passed": bool(scaled <= 1.0), "what_differs": what,
        "window_spread": max(spreads) if any(map(math.isfinite, spreads)) else math.nan,
        "wall_time_a_s": a.get("wall_time_s", math.nan),
        "wall_time_b_s": b.get("wall_time_s", math.nan),
    }  # fmt: skip


def pairs(rows: list[Mapping]):
    """Every pair (a, b) of usable rows, b the reference (``order``)."""
    ok = sorted((r for r in rows if usable(r)), key=order)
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

"""Agreement tolerances, from what a pair of engines differs in (not from their names).

A pair of results a, b (b the reference) agrees on R^-1 when |a - b| <= atol + rtol |b|,
and on the phase when |phi_a - phi_b| <= the phase tolerance (rad). A relative error e of
the complex response moves its phase by e radians, so a pair's phase tolerance is its
relative allowance on R^-1, (atol + rtol |b|) / |b|, unless the rows estimate the phase's
own error (truncation pairs, ``error_phase``).

Round-off pairs (same model, scheme, dt and window) are held to what doubles can carry:
heights of a column of height H carry about eps H, eps H / A_N relative to the top bead's
amplitude A_N = A0 / R^-1, so rtol = ROUNDOFF_SAFETY eps H max(R^-1, 1) / A0 (the paper's
scene: about 1e-9), from the rows' ``top_height`` and ``amplitude``; rows without a height
(an older beadcol) keep the fixed ``TOLERANCES["round-off"]``. A column held in contact
keeps that error bounded; one whose top contact opens (``separated``) lets each step's
rounding of the heights add up in flight, a random walk: sqrt(steps) times as much.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from beadcol.harness.engines.base import MODELS

# relation -> (rtol, atol, what differs)
TOLERANCES: dict[str, tuple[float, float, str]] = {
    "round-off": (1e-6, 1e-9, "same model, dt and window: round-off"),
    "truncation": (1e-3, 1e-3, "same model, other time scheme: truncation"),
    "linear response": (1e-3, 1e-3, "finite amplitude, dt, window"),
    "continuum": (2e-2, 2e-2, "finite N (discrete vs continuum)"),
    "continuum, time domain": (2e-2, 2e-2, "finite N, finite amplitude, dt, window"),
}
RELATIONS = tuple(TOLERANCES)
EPS = 2.0**-52  # the spacing of doubles at 1
ROUNDOFF_SAFETY = 10.0  # the round-off tolerance over eps H / A_N
ROUNDOFF_FLOOR = 16 * EPS  # the least round-off tolerance (relative)
# Regression: an engine held to its own earlier values, and a round-off twin to those.
REGRESSION_SELF = 1e-12
REGRESSION_TWIN = 1e-8


def relation(a: Mapping, b: Mapping) -> str:
    """Return what two engines differ in, from their ``model`` and ``scheme`` (rows or classes)."""
    models = {a["model"], b["model"]}
    if "continuum" in models and models != {"continuum"}:
        return "continuum, time domain" if "discrete" in models else "continuum"
    if "linear" in models and models != {"linear"}:
        return "linear response"
    return "round-off" if a["scheme"] == b["scheme"] else "truncation"


def tolerance(a: Mapping, b: Mapping) -> tuple[float, float, str]:
    """(rtol, atol, what differs) of a pair of engines, in either order."""
    return TOLERANCES[relation(a, b)]


def number(x) -> float:
    """Return x as a float (NaN when it is none: an empty CSV field, a string)."""
    try:
        return float(x)
    except (TypeError, ValueError):
        return math.nan


def flag(x) -> bool:
    """Return whether a row's flag is set (True, or its CSV text "True"/"true")."""
    return str(x).lower() == "true"


def per_sample(row: Mapping) -> float:
    """Return eps H max(R^-1, 1) / A0: the round-off of a row's heights relative to A_N.

    NaN when the row has no height or amplitude (an older beadcol).
    """
    height, amplitude = number(row.get("top_height")), number(row.get("amplitude"))
    if not (math.isfinite(height) and amplitude > 0):
        return math.nan
    r = number(row.get("reciprocal_response"))
    return EPS * abs(height) * max(r if math.isfinite(r) else 1.0, 1.0) / amplitude


def flight(row: Mapping) -> float:
    """Return sqrt(steps) for a row whose top contact opened (``separated``), else 1."""
    steps = number(row.get("steps"))
    return math.sqrt(steps) if flag(row.get("separated")) and steps >= 1 else 1.0


def roundoff(a: Mapping, b: Mapping) -> tuple[float, float, str]:
    """(rtol, atol, what) of the round-off of two rows: from their heights and amplitudes.

    ``ROUNDOFF_SAFETY`` x the larger ``per_sample``, times sqrt(steps) when a row separated.
    """
    scale, walk = max(per_sample(a), per_sample(b)), max(flight(a), flight(b))
    if not math.isfinite(scale):
        return TOLERANCES["round-off"]
    rtol = max(ROUNDOFF_FLOOR, ROUNDOFF_SAFETY * scale * walk)
    how = f"{ROUNDOFF_SAFETY:g} eps H / A_N" + (" x sqrt(steps), separated" if walk > 1 else "")
    return rtol, 0.0, f"same model, dt and window: round-off ({how} = {rtol:.2g})"


def phase_tolerance(rtol: float, atol: float, reference: float) -> float:
    """Return the phase tolerance (rad) of rtol, atol on R^-1 at the reference's R^-1."""
    if not math.isfinite(reference) or reference == 0:
        return math.nan
    return (atol + rtol * abs(reference)) / abs(reference)


def rank(model: str) -> int:
    """Position of a model in a pair: the reference comes later (discrete, linear, continuum)."""
    return MODELS.index(model) if model in MODELS else len(MODELS)

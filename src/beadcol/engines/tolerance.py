"""Agreement tolerances, from what a pair of engines differs in (not from their names).

A pair of results a, b (b the reference) agrees when |a - b| <= atol + rtol |b| on R^-1.
"""

from __future__ import annotations

from collections.abc import Mapping

from beadcol.engines.base import MODELS

# relation -> (rtol, atol, what differs)
TOLERANCES: dict[str, tuple[float, float, str]] = {
    "round-off": (1e-6, 1e-9, "same model, dt and window: round-off"),
    "truncation": (1e-3, 1e-3, "same model, other time scheme: truncation"),
    "linear response": (1e-3, 1e-3, "finite amplitude, dt, window"),
    "continuum": (2e-2, 2e-2, "finite N (discrete vs continuum)"),
    "continuum, time domain": (2e-2, 2e-2, "finite N, finite amplitude, dt, window"),
}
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


def rank(model: str) -> int:
    """Position of a model in a pair: the reference comes later (discrete, linear, continuum)."""
    return MODELS.index(model) if model in MODELS else len(MODELS)

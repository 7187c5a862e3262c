"""The onset of separation: the critical Gamma by bisection on the drive amplitude."""

from __future__ import annotations

from collections.abc import Callable


def bisect_onset(
    separates: Callable[[float], bool], lo: float, hi: float, tol: float = 1e-3
) -> tuple[float, float]:
    """Bracket [lo, hi] of the critical Gamma, narrowed until hi - lo <= tol * hi.

    ``separates(Gamma)`` runs a scene at that Gamma and says whether the top bead separated;
    it must be False at lo and True at hi.
    """
    if separates(lo):
        raise ValueError(f"the top bead already separates at the lower bracket Gamma = {lo:g}")
    if not separates(hi):
        raise ValueError(f"the top bead does not separate at the upper bracket Gamma = {hi:g}")
    while hi - lo > tol * hi:
        mid = 0.5 * (lo + hi)
        if separates(mid):
            hi = mid
        else:
            lo = mid
    return lo, hi

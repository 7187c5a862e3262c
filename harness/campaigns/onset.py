"""The onset of separation: the critical Gamma by bisection on the drive amplitude."""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable

import numpy as np

from beadcol.harness import engines
from beadcol.reference_solver import linear, theory


def bisect_onset(
    separates: Callable[[float], bool], lo: float, hi: float, tol: float = 1e-3,
    check: bool = True,
) -> tuple[float, float]:  # fmt: skip
    """Bracket [lo, hi] of the critical Gamma, narrowed until hi - lo <= tol * hi.

    ``separates(Gamma)`` runs a scene at that Gamma and says whether the top bead separated;
    it must be False at lo and True at hi (checked unless check is False). The bisection
    also stops when the bracket cannot shrink: lo and hi adjacent doubles, whose midpoint
    is one of them (a tol below the doubles' spacing would otherwise never end).
    """
    if check and separates(lo):
        raise ValueError(f"the top bead already separates at the lower bracket Gamma = {lo:g}")
    if check and not separates(hi):
        raise ValueError(f"the top bead does not separate at the upper bracket Gamma = {hi:g}")
    while hi - lo > tol * hi:
        mid = 0.5 * (lo + hi)
        if not lo < mid < hi:  # adjacent doubles: no narrower bracket exists
            break
        if separates(mid):
            hi = mid
        else:
            lo = mid
    return lo, hi


def onset_row(scene, engine: str, tol: float, workdir) -> dict:
    """Find the critical Gamma of a scene's frequency and column on one engine, as a row.

    Time-domain engines bisect on the drive amplitude: a Gamma separates when the top
    contact opens after the transient. Response engines give the linear criterion
    Gamma_c = |R^-1| of their own model. The row also holds both predictions and the onset
    amplitude against gamma^2, the column's static compression scale.
    """
    col, drv = scene.column, scene.drive
    g = col.gravity
    start = time.perf_counter()
    h = linear.top_response(col, drv.kind, np.array([drv.omega]))[0]
    linear_gamma = 1.0 / abs(h)
    theory_gamma = float(abs(theory.continuum_reciprocal_response(col, scene.Omega)))
    cls = engines.get(engine)
    row = cls().row(scene)
    row.update(Gamma_c_linear=linear_gamma, Gamma_c_theory=theory_gamma, onset_tolerance=tol,
               gamma_squared=col.gamma_squared)  # fmt: skip
    run = dataclasses.replace(scene.run, response=False, separation=True, trajectory=False)
    evaluations = [0]

    def separates(Gamma: float) -> bool:
        amplitude = Gamma * g / drv.omega**2
        if amplitude >= col.radius:
            raise ValueError(f"Gamma = {Gamma:.4g} needs an amplitude beyond the bead radius")
        trial = dataclasses.replace(scene, drive=dataclasses.replace(drv, amplitude=amplitude),
                                    run=run)  # fmt: skip
        result, _ = engines.run_engine(cls, trial, workdir)
        evaluations[0] += 1
        if result["status"] != "ok":
            raise RuntimeError(f"at Gamma = {Gamma:.6g}: {result['message']}")
        row.update({k: result[k] for k in ("dt", "engine_version", *cls.columns)})
        return bool(result["separated"])

    if not cls.time_domain:
        response, _ = engines.run_engine(cls, scene, workdir)
        if response["status"] != "ok":
            raise RuntimeError(response["message"])
        lo = hi = float(response["reciprocal_response"])
        row["engine_version"] = response["engine_version"]
    else:
        lo, hi = 0.7 * linear_gamma, 1.3 * linear_gamma
        hi_separates = False
        while separates(lo):  # widen the bracket downwards
            lo, hi, hi_separates = 0.5 * lo, lo, True
            if lo < 1e-4:
                raise ValueError("the top bead separates at every Gamma tried")
        while not hi_separates and not separates(hi):  # or upwards
            lo, hi = hi, 1.5 * hi
        lo, hi = bisect_onset(separates, lo, hi, tol, check=False)
    gamma_c = 0.5 * (lo + hi)
    amplitude = gamma_c * g / drv.omega**2
    row.update(
        Gamma_c=gamma_c, Gamma_c_lo=lo, Gamma_c_hi=hi, onset_amplitude=amplitude,
        amplitude_over_gamma_squared=amplitude / col.gamma_squared,
        evaluations=evaluations[0], Gamma=gamma_c, amplitude=amplitude,
        separated_below_one=bool(hi < 1.0), wall_time_s=time.perf_counter() - start,
    )  # fmt: skip
    row["reciprocal_response"] = math.nan if cls.time_domain else gamma_c
    return row

"""Agreement between engines on one scene, with tolerances from what each pair differs in.

One implementation, used by ``beadcol compare`` and by the campaign report.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping

import numpy as np
import pandas as pd

from beadcol.harness import engines
from beadcol.harness.engines.tolerance import (
    RELATIONS,
    TOLERANCES,
    flag,
    phase_tolerance,
    rank,
    relation,
    roundoff,
)  # fmt: skip
from beadcol.harness.engines.tolerance import number as _number
from beadcol.harness.reader import InputError

NO_TOLERANCE = (math.nan, math.nan, "no stated tolerance for this pair")
ESTIMATED = "same model, other time scheme: the rows' error estimates plus round-off"
# The regime of the references (linear response, continuum): a time-domain row is compared
# with them as a gate only within it.
LINEAR_STRAIN = 1e-2  # largest |dynamic overlap| / rest overlap of the linear solution
FINITE_N = 0.5  # of the continuum's allowance: the discrete linear column's own difference
REFERENCES = ("linear response", "continuum", "continuum, time domain")


def declared(row: Mapping) -> dict:
    """Return model, scheme and external of a row's engine.

    The row's own columns, else (results of an older beadcol) the engine's declaration, else
    unknown.
    """
    model, scheme = row.get("model"), row.get("scheme")
    try:
        cls = engines.get(str(row.get("engine")))
    except InputError:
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
    if not (da["model"] and db["model"]):
        return ""
    what = relation(da, db)
    steps = [_number(r.get("dt")) for r in (a, b)]
    if what == "round-off" and all(map(math.isfinite, steps)) and (
            steps[0] != steps[1] or not same_run(a, b)):  # fmt: skip
        return "truncation"  # one scheme at two steps or lengths (a tolerance's reference)
    return what


def tolerance(a: Mapping, b: Mapping) -> tuple[float, float, str]:
    """(rtol, atol, what differs) of two rows' engines, in either order.

    Round-off pairs: from the rows' heights and amplitudes (``tolerance.roundoff``). Two
    rows of one model and different schemes that both carry an ``error_estimate`` are held
    to the sum of their estimates plus round-off, else to the relation's stated tolerance
    (``TOLERANCES``); against a reference, its rtol plus the time-domain rows' estimates
    (the reference has no step: the row's own truncation is on top of the model's).
    """
    relation = pair_relation(a, b)
    if relation == "round-off":
        return roundoff(a, b)
    if relation == "truncation":
        estimates = [_number(r.get("error_estimate")) for r in (a, b)]
        if all(map(math.isfinite, estimates)):
            rtol, atol, _ = roundoff(a, b)
            lengths = _estimates(a, b, "error_transient") if not same_run(a, b) else 0.0
            return sum(estimates) + lengths + rtol, atol, ESTIMATED
    rtol, atol, what = TOLERANCES.get(relation, NO_TOLERANCE)
    if relation in REFERENCES:  # the time-domain rows' own step and length errors on top
        own = _estimates(a, b, "error_estimate") + _estimates(a, b, "error_transient")
        if own:
            return rtol + own, atol, f"{what} (+ the rows' error estimates, {own:.2g})"
    return rtol, atol, what


def same_run(a: Mapping, b: Mapping) -> bool:
    """Whether two rows measured the same length of run (ramp, transient, window)."""
    keys = ("ramp_periods", "transient_periods", "periods")
    return all(_number(a.get(k)) == _number(b.get(k)) for k in keys)


def _estimates(a: Mapping, b: Mapping, column: str) -> float:
    """Return the sum of the finite ``column`` estimates of the pair's time-domain rows."""
    values = [_number(r.get(column)) for r in (a, b) if declared(r)["time_domain"]]
    return sum(v for v in values if math.isfinite(v))


def phase_allowed(a: Mapping, b: Mapping, rtol: float, atol: float) -> float:
    """Return the phase tolerance (rad) of a pair (b the reference) held to rtol, atol.

    Truncation pairs whose rows estimate their phase errors (``error_phase``): their sum
    plus round-off; pairs with a reference: the reference's relative allowance at b, in
    radians, plus the time-domain rows' ``error_phase``; every other pair: its relative
    allowance on R^-1 at b, in radians.
    """
    rb = _number(b.get("reciprocal_response"))
    relation = pair_relation(a, b)
    if relation == "truncation":
        estimates = [_number(r.get("error_phase")) for r in (a, b)]
        if all(map(math.isfinite, estimates)):
            lengths = _estimates(a, b, "error_transient") if not same_run(a, b) else 0.0
            return sum(estimates) + lengths + phase_tolerance(*roundoff(a, b)[:2], rb)
    if relation in REFERENCES:  # the reference's own allowance, the rows' phase errors on top
        ref_rtol, ref_atol, _ = TOLERANCES[relation]
        own = _estimates(a, b, "error_phase") + _estimates(a, b, "error_transient")
        return phase_tolerance(ref_rtol, ref_atol, rb) + own
    return phase_tolerance(rtol, atol, rb)


def gate(a: Mapping, b: Mapping, gating=RELATIONS) -> tuple[bool, str]:
    """Whether a pair's comparison gates the verdict, and why (b the reference).

    Round-off and truncation pairs gate (when ``gating`` has their class). A row with status
    ``unsteady`` is not comparable with a reference, nor with a row of another run length. A
    pair with a
    reference (linear response, continuum) gates only where its time-domain rows are in the
    reference's regime: not separated, the linear solution's strain at most
    ``LINEAR_STRAIN`` (and a clipped contact never asked to pull), the window steady to the
    reference's rtol (spread / R^-1 and ``error_transient``); against the continuum also the
    finite N: the scene's discrete linear R^-1 within ``FINITE_N`` of the allowance of the
    continuum's.
    """
    relation = pair_relation(a, b)
    if relation not in gating:
        return False, f"informs: the campaign gates {', '.join(gating) or 'no class'}"
    unsteady = [f"{r.get('engine')} {r.get('message') or 'not steady'}" for r in (a, b)
                if r.get("status") == "unsteady"]  # fmt: skip
    if unsteady and (relation in REFERENCES or not same_run(a, b)):
        return False, f"not comparable: {'; '.join(unsteady)}"
    if relation not in REFERENCES:
        return True, f"{relation} pairs gate"
    why = []
    steady = TOLERANCES[relation][0]  # the reference's own rtol, not widened by the rows'
    for row in (a, b):
        if declared(row)["time_domain"]:
            why += _outside(row, steady)
    if relation.startswith("continuum"):
        discrete = a if declared(a)["model"] != "continuum" else b
        continuum = b if discrete is a else a
        lin, cont = (_number(discrete.get("linear_reciprocal_response")),
                     _number(continuum.get("reciprocal_response")))  # fmt: skip
        allowed = TOLERANCES[relation][1] + TOLERANCES[relation][0] * abs(cont)
        if not abs(lin - cont) <= FINITE_N * allowed:
            why.append(f"finite N: the discrete linear R^-1 is {abs(lin - cont):.2g} from the "
                       f"continuum's (> {FINITE_N:g} of its allowance)")  # fmt: skip
    if why:
        return False, "informs: " + "; ".join(why)
    return True, f"{relation} gates: in its regime"


def _outside(row: Mapping, rtol: float) -> list[str]:
    """Why a time-domain row is outside the references' regime (empty: inside)."""
    why = []
    if flag(row.get("separated")):
        why.append("separated")
    strain = _number(row.get("linear_strain"))
    if not strain <= LINEAR_STRAIN:
        why.append(f"strain {strain:.2g} > {LINEAR_STRAIN:g}" if math.isfinite(strain)
                   else "linear strain unknown")  # fmt: skip
    clipped = flag(row.get("clip_attractive"))
    if clipped and not _number(row.get("linear_force_ratio")) < 1.0:
        why.append("a clipped contact would pull (force ratio >= 1)")
    r, spread = _number(row.get("reciprocal_response")), _number(row.get("response_spread"))
    if not abs(spread / r) <= rtol:
        why.append(f"not steady (spread / R^-1 = {abs(spread / r):.2g} > {rtol:g})")
    transient = _number(row.get("error_transient"))
    if transient > rtol:  # NaN (not estimated): the spread alone
        why.append(f"not steady (error_transient = {transient:.2g} > {rtol:g}: the transient "
                   "doubled moves R^-1)")  # fmt: skip
    return why


def order(row: Mapping) -> tuple:
    """Sort key of a row in a pair: the later row of a pair is the reference."""
    d = declared(row)
    return (rank(d["model"]), d["external"], str(row.get("engine")))


def _finite(x) -> bool:
    return math.isfinite(_number(x))


def usable(row: Mapping) -> bool:
    """Return True for a row that measured a finite reciprocal response (ok or unsteady)."""
    return row.get("status") in ("ok", "unsteady") and _finite(row.get("reciprocal_response"))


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


def pair_agreement(a: Mapping, b: Mapping, gating=RELATIONS) -> dict:
    """Return the agreement of two successful rows of one scene; b is the reference.

    Relative difference (a - b)/b, phase difference wrapped to (-pi, pi], the scaled
    errors |a - b| / (atol + rtol |b|) and |phi_a - phi_b| / phase tolerance against the
    pair's tolerances (each passed if <= 1; ``passed`` both), and whether it gates.
    """
    ra, rb = float(a["reciprocal_response"]), float(b["reciprocal_response"])
    rtol, atol, what = tolerance(a, b)
    scaled = scaled_error(ra, rb, rtol, atol)
    dphase = float(a["response_phase"]) - float(b["response_phase"])
    dphase = wrap_phase(dphase) if math.isfinite(dphase) else math.nan
    phase_tol = phase_allowed(a, b, rtol, atol)
    phase_scaled = scaled_error(dphase, 0.0, 0.0, phase_tol)
    unphased = not all(_finite(r.get("response_phase")) for r in (a, b))
    if unphased:  # a row without a phase (onset rows): the modulus alone is judged
        phase_tol = phase_scaled = math.nan
    gates, reason = gate(a, b, gating)
    spreads = [_number(r.get("response_spread", math.nan)) for r in (a, b)]
    return {
        "scene_id": a["scene_id"], "engine_a": a["engine"], "engine_b": b["engine"],
        "reciprocal_response_a": ra, "reciprocal_response_b": rb,
        "relative_difference": (ra - rb) / rb if rb != 0 else math.inf * (ra - rb),
        "phase_difference_rad": dphase, "scaled_error": scaled,
        "phase_scaled_error": phase_scaled, "tolerance_rtol": rtol, "tolerance_atol": atol,
        "phase_tolerance_rad": phase_tol, "relation": pair_relation(a, b),
        "modulus_passed": bool(scaled <= 1.0),
        "phase_passed": bool(unphased or phase_scaled <= 1.0),
        "passed": bool(scaled <= 1.0 and (unphased or phase_scaled <= 1.0)), "gates": gates,
        "gate_reason": reason, "what_differs": what,
        "window_spread": max(spreads) if any(map(math.isfinite, spreads)) else math.nan,
        "wall_time_a_s": a.get("wall_time_s", math.nan),
        "wall_time_b_s": b.get("wall_time_s", math.nan),
    }  # fmt: skip


def pairs(rows: list[Mapping]):
    """Every pair (a, b) of usable rows and their twins (``twins``), b the reference."""
    ok = [r for r in rows if usable(r)]
    return itertools.combinations(sorted(ok + twins(ok), key=order), 2)


def twins(rows: list[Mapping]) -> list[dict]:
    """Return the twin run of each external row no row of the case ran, as a row of its own.

    An external code's row carries its native twin's R^-1 and phase at its own step and
    length (``twin_*``, from its error estimate's runs); where no row of the case has that
    scheme, step and length (a tolerance sets the reference's step apart), the twin is
    compared as the row "<twin engine> (twin)", at round-off.
    """
    out = []
    for row in rows:
        r = _number(row.get("twin_reciprocal_response"))
        if not math.isfinite(r):
            continue
        ran = [
            o
            for o in rows
            if o is not row
            and o.get("scheme") == row.get("scheme")
            and _number(o.get("dt")) == _number(row.get("dt"))
            and same_run(o, row)
        ]
        if not ran:
            out.append(
                dict(
                    row,
                    engine=f"{row['twin_engine']} (twin)",
                    reciprocal_response=r,
                    response_phase=row.get("twin_response_phase"),
                    wall_time_s=math.nan,
                    twin_reciprocal_response=math.nan,
                )
            )
    return out


def agreement(rows: list[dict], trajectories: dict | None = None, amplitude: float = 1.0,
              gating=RELATIONS):  # fmt: skip
    """One row per pair of successful engines of one scene: ``pair_agreement`` of each.

    Where both engines recorded the top bead's z(t), the largest difference over A0 too.
    ``gating``: the classes (relations) that may gate.
    """
    trajectories = trajectories or {}
    out = []
    for a, b in pairs(rows):
        entry = pair_agreement(a, b, gating)
        za, zb = trajectories.get(a["engine"]), trajectories.get(b["engine"])
        traj = math.nan
        if za is not None and zb is not None and za.shape == zb.shape:
            traj = float(np.max(np.abs(za - zb))) / amplitude
        entry["trajectory_max_difference_over_A0"] = traj
        out.append(entry)
    return pd.DataFrame(out)

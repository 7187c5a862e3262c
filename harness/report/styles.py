"""One colour and marker per engine and one line style per damping b, in every figure."""

from __future__ import annotations

import numpy as np

PAPER_LAWS = ("hertz/viscoelastic", "hertz/none", "")  # "": rows of beadcol 0.1
# One colour and one marker per engine, the same in every figure: each code beside its
# round-off twin (LAMMPS: native, LIGGGHTS: native-secant, Yade: native-euler, KRATOS:
# native-ahead); red is left for what fails. Other engines take FALLBACK in name order.
ENGINE_STYLE = {
    "native": ("#1f77b4", "o"), "lammps": ("#ff7f0e", "s"),
    "native-secant": ("#17becf", "v"), "liggghts": ("#2ca02c", "D"),
    "native-euler": ("#e377c2", "^"), "yade": ("#9467bd", "h"),
    "native-ahead": ("#bcbd22", "<"), "kratos": ("#8c564b", "p"), "esys": ("#6b6ecf", "P"),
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

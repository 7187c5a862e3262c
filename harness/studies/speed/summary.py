"""The speed study's summary (Markdown) and figures: what was measured, what bounds each code.

ns per bead-step in the tables; fits of seconds per step = a + b N (``cost_model``).
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pandas as pd

from beadcol.harness.report.plotting import pyplot, save
from beadcol.harness.studies.speed.setup import SpeedStudy

COLORS, MARKERS, STYLES = ("C0", "C3", "C1", "C2", "C4", "C5"), "os^vDP", ("-", "--", ":", "-.")


def cost_model(n_beads, seconds, steps) -> tuple[float, float]:
    """Fit seconds per step = a + b N by relative least squares: (a in s, b in s)."""
    n = np.asarray(n_beads, float)
    t = np.asarray(seconds, float) / np.asarray(steps, float)
    (a, b), *_ = np.linalg.lstsq(np.column_stack([1.0 / t, n / t]), np.ones_like(t), rcond=None)
    return float(a), float(b)


def _load() -> float:
    return os.getloadavg()[0] if hasattr(os, "getloadavg") else math.nan


def _series(study: SpeedStudy) -> list[tuple[str, str, str]]:
    """(engine, column prefix, label) of every timing run at each N: engines and variants."""
    out = []
    for engine in study.engines:
        out.append((engine, engine, study.label(engine)))
        out += [(engine, f"{engine}_{v.name}", v.label) for v in study.variants_of(engine, True)]
    return out


def _sections(frame: pd.DataFrame) -> list[str]:
    """Return the breakdown's sections: names with a ``_seconds`` and a ``_fraction`` column."""
    names = [c.removesuffix("_fraction") for c in frame.columns if c.endswith("_fraction")]
    return [name for name in names if f"{name}_seconds" in frame.columns]


def _duration(seconds: float) -> str:
    return f"{1e6 * seconds:.3g} us" if abs(seconds) >= 1e-6 else f"{1e9 * seconds:.3g} ns"


def _ratio_label(study: SpeedStudy, column: str) -> str:
    """Return a table header for a ratio column: "LAMMPS / native", "CPU time"."""
    if column.startswith("ratio_cpu"):
        return "CPU-time ratio"
    what, _, over = column.removeprefix("ratio_").partition("_over_")
    return f"{study.label(what)} / {study.label(over)}"


def _breakdown_lines(study: SpeedStudy, engine: str, frame: pd.DataFrame) -> list[str]:
    sections = _sections(frame)
    own = frame[frame["variant"] == study.run_name(engine)]
    large = own[own["n_beads"] >= 1000] if (own["n_beads"] >= 1000).any() else own
    small = own[own["n_beads"] == own["n_beads"].min()]
    name = {s: s.capitalize() for s in sections}
    per_bead = {
        s: (1e9 * large[f"{s}_seconds"] / (large["n_beads"] * large["steps"])).median()
        for s in sections
    }
    lines = [
        f"- Breakdown at N >= {large['n_beads'].min()} (median): "
        + ", ".join(
            f"{name[s]} {100 * large[f'{s}_fraction'].median():.1f} % ({per_bead[s]:.2g} ns)"
            for s in sections
        )
        + " per bead-step.",
        f"- Breakdown at N = {small['n_beads'].iloc[0]} (median), us per step: "
        + ", ".join(
            f"{name[s]} {(1e6 * small[f'{s}_seconds'] / small['steps']).median():.2f}"
            for s in sections
        )
        + ".",
    ]
    keys = ["n_beads", "damping"]
    for v in study.variants_of(engine):
        other = frame[frame["variant"] == v.name]
        both = own.merge(other, on=keys, suffixes=("", "_v"))
        if not len(both):
            continue
        diff = {s: (1e6 * (both[f"{s}_seconds_v"] - both[f"{s}_seconds"]) / both["steps"]).median()
                for s in sections}  # fmt: skip
        lines.append(
            f"- {v.label} against {study.run_name(engine)}, us per step (median over "
            f"{len(both)} runs): " + ", ".join(f"{name[s]} {diff[s]:+.2f}" for s in sections)
            + "."
        )  # fmt: skip
    return lines


def summary_text(
    study: SpeedStudy, speed: pd.DataFrame, breakdowns: dict, memory: pd.DataFrame,
    linear: pd.DataFrame,
) -> str:  # fmt: skip
    """Return Markdown: the measured table, the goal, fits and breakdowns per engine, memory."""
    ref = study.reference
    label = {e: study.label(e) for e in study.engines}
    lines = [f"# Speed: {', '.join(label.values())} on identical scenes", ""]
    versions = ", ".join(f"{label[e]} {speed[f'{e}_version'].iloc[0]}" for e in study.externals)
    start = speed.attrs.get("load_start", math.nan)
    lines += [
        f"{versions}; 1-minute load average {start:.2f} at the start, {_load():.2f} at the "
        f"end, on {os.cpu_count()} cores. ns per bead-step; ratios over {label[ref]} "
        "(README, Speed, tells what is timed).",
        "",
    ]
    series = _series(study)
    ratios = [c for c in speed.columns if c.startswith("ratio_")]
    fractions = [c for c in speed.columns if c.endswith("_fraction")]
    head = ["N", "damping", "steps", *(s[2] for s in series)]
    head += [_ratio_label(study, c) for c in ratios]
    head += [c.removesuffix("_fraction").capitalize() for c in fractions]
    lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for _, r in speed.iterrows():
        cells = [str(r["n_beads"]), r["damping"], str(r["steps"])]
        cells += [f"{r[f'{s[1]}_ns_per_bead_step']:.3g}" for s in series]
        cells += [f"{r[c]:.0f}" for c in ratios]
        cells += [f"{100 * r[c]:.0f} %" for c in fractions]
        lines.append("| " + " | ".join(cells) + " |")
    goal, from_n = study.data.get("ratio_goal"), study.data.get("goal_from_beads", 0)
    big = speed[speed["n_beads"] >= from_n]
    for engine in study.externals if goal and len(big) else ():
        column = f"ratio_{engine}_over_{ref}"
        worst = big.loc[big[column].idxmin()]
        verdict = "met" if worst[column] >= goal else "NOT met"
        lines += [
            "",
            f"Goal ({label[ref]} >= {goal:.0f} x faster than {label[engine]} per bead-step "
            f"for N >= {from_n}): {verdict}; smallest ratio {worst[column]:.0f} at "
            f"N = {worst['n_beads']} ({worst['damping']}).",
        ]
    for column in (c for c in speed.columns if c.startswith("top_z_difference")):
        lines += ["", f"Final top-bead heights, {label[ref]} minus the other engine: "
                  f"{np.abs(speed[column]).max():.3g} m at most."]  # fmt: skip
    for engine in (*study.externals, ref):
        lines += ["", f"## What bounds {label[engine]} (measured)", ""]
        for damping in study.dampings:
            sub = speed[speed["damping"] == damping]
            for e, prefix, name in series:
                if e != engine or len(sub) < 2:
                    continue
                a, b = cost_model(sub["n_beads"], sub[f"{prefix}_seconds"], sub["steps"])
                lines.append(
                    f"- {damping}, {name}: {_duration(a)} per step + {_duration(b)} per "
                    "bead-step (fit over N)."
                )
        if engine in breakdowns:
            lines += _breakdown_lines(study, engine, breakdowns[engine])
    lines += ["", "## Memory (peak RSS increase, MiB)", ""]
    lines += ["| run | steps | MiB |", "|---|---|---|"]
    lines += [
        f"| {r.engine} | {r.steps} | {r.peak_increase_mib:.2f} |" for r in memory.itertuples()
    ]
    lines += ["", "## Discrete linear response", ""]
    lines += [
        f"- N = {r.n_beads}, {r.n_frequencies} frequencies: {r.seconds:.4f} s"
        for r in linear.itertuples()
    ]
    return "\n".join(lines) + "\n"


def codes_text(codes: pd.DataFrame, left_out: list[str]) -> str:
    """Return the Markdown section of the codes table."""
    lines = [
        "",
        "## Every code on one scene (`codes.csv`)",
        "",
        "ns per bead-step of each code's own step loop; fixed cost: the whole run through the "
        "code's process (start-up, input files, set-up) minus the loop, where it has one.",
        "",
        "| N | code | scene | ns per bead-step | us per step | fixed cost (s) |",
        "|---|---|---|---|---|---|",
    ]
    for r in codes.itertuples():
        lines.append(f"| {r.n_beads} | {r.label} {r.version} | {r.scene} | "
                     f"{r.ns_per_bead_step:.3g} | {r.us_per_step:.3g} | "
                     f"{r.fixed_seconds:.3g} |")  # fmt: skip
    lines += [f"- left out: {why}" for why in left_out]
    return "\n".join(lines) + "\n"


def plot_speed(study: SpeedStudy, speed: pd.DataFrame, path: Path) -> Path:
    """Plot ns per bead-step over N (log-log) of every timing, and the ratios."""
    plt = pyplot()
    fig, (ax, axr) = plt.subplots(
        2, 1, figsize=(7, 7.5), sharex=True, gridspec_kw={"height_ratios": [2, 1]}
    )
    series = _series(study)
    ref = study.reference
    for k, damping in enumerate(study.dampings):
        style = STYLES[k % len(STYLES)]
        sub = speed[speed["damping"] == damping].sort_values("n_beads")
        for i, (_, prefix, label) in enumerate(series):
            ax.loglog(
                sub["n_beads"],
                sub[f"{prefix}_ns_per_bead_step"],
                style,
                color=COLORS[i % len(COLORS)],
                marker=MARKERS[i % len(MARKERS)],
                label=f"{label}, {damping}",
            )
        for i, engine in enumerate(study.externals):
            axr.loglog(
                sub["n_beads"],
                sub[f"ratio_{engine}_over_{ref}"],
                style,
                color="k" if i == 0 else COLORS[i % len(COLORS)],
                marker="o",
                label=f"{study.label(engine)} / {study.label(ref)}, {damping}",
            )
    goal = study.data.get("ratio_goal")
    if goal:
        axr.axhline(goal, color="0.5", lw=1, ls=":", label=f"goal {goal:.0f}")
    ax.set_ylabel("time per bead-step (ns)")
    ax.set_title("Identical scenes: same N, steps and dt (one core)")
    ax.legend(fontsize=7, ncol=2)
    ax.grid(True, which="both", alpha=0.3)
    axr.set_xlabel("number of beads N")
    axr.set_ylabel(f"time per bead-step over {study.label(ref)}'s (-)")
    axr.legend(fontsize=7)
    axr.grid(True, which="both", alpha=0.3)
    return save(plt, fig, path)


def plot_memory(study: SpeedStudy, memory: pd.DataFrame, path: Path) -> Path:
    """Plot the peak RSS increase against run length, one line per engine or variant."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 4))
    labels = {e: f"{study.label(e)} (engine run)" for e in study.engines}
    labels |= {f"{v.engine}_{v.name}": v.label for v in study.variants}
    for engine, sub in memory.groupby("engine", sort=False):
        ax.semilogx(sub["steps"], sub["peak_increase_mib"], "o-", label=labels.get(engine, engine))
    n = memory["n_beads"].iloc[0]
    ax.set_xlabel("run length (steps)")
    ax.set_ylabel("peak RSS increase (MiB)")
    ax.set_title(f"Runs from rest, N = {n}, {memory['damping'].iloc[0]}")
    ax.legend()
    ax.grid(True, which="both", alpha=0.3)
    return save(plt, fig, path)

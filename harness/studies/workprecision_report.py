"""The work-precision study's summary (Markdown) and figure: error against run time and dt.

Errors relative (dimensionless), times in seconds.
"""

from __future__ import annotations

import platform
from pathlib import Path

import numpy as np
import pandas as pd

from beadcol.harness.report.plotting import pyplot, save
from beadcol.harness.studies import files

NAME = "workprecision"
FIRST_ORDER = 0.3  # an observed order within 1 +- this is called first order


def cpu_name() -> str:
    """Return the CPU's model name from /proc/cpuinfo (else what Python knows)."""
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.lower().startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown"


def verdict(twins: pd.DataFrame, tolerance: float) -> tuple[bool, str]:
    """Whether every external engine's twin runs agree with their twins, and the line saying so."""
    paired = twins[twins.twin != ""]
    if paired.empty:
        return True, "no external engine with a twin ran"
    bad = paired[~paired.agree.astype(bool)]
    if bad.empty:
        return True, (f"PASS: {len(paired)} of {len(paired)} runs of {paired.engine.nunique()} "
                      f"codes agree with their twins to {tolerance:g}")  # fmt: skip
    return False, (f"FAIL: {len(bad)} of {len(paired)} runs differ from their twins by more "
                   f"than {tolerance:g} ({', '.join(dict.fromkeys(bad.engine))})")  # fmt: skip


def _scene_text(study, frames: dict, name: str, scene) -> list[str]:
    """Return one scene's Markdown: the scene, its reference, orders, costs, twins, left out."""
    pick = lambda table: table[table.scene == name]  # noqa: E731
    frame, orders = pick(frames[NAME]), pick(frames[f"{NAME}_orders"])
    ref, twins = pick(frames[f"{NAME}_reference"]), pick(frames[f"{NAME}_twins"])
    col, drv, attrs = scene.column, scene.drive, frames[NAME].attrs
    r_ref, spread = attrs["reference"][name], attrs["uncertainty"][name]
    lines = [
        f"## Scene `{name}`", "",
        f"N = {col.n_beads} beads, {drv.kind} drive, {col.contact_law.name}"
        f"{', clipped' if col.clip_attractive else ''}, Omega = {scene.Omega:.3g}, "
        f"Gamma = {scene.Gamma:.3g}, {scene.run.transient_periods:g} transient and "
        f"{scene.run.periods:g} measured periods; "
        f"dt_auto = {files.step_of(study.scenes[name])(1.0):.6g} s.",
        "",
        f"Converged reference: {study.reference} at dt = "
        + ", ".join(f"{f:g}" for f in study.reference_factors)
        + f" dt_auto, Richardson-extrapolated (error orders {study.orders}): R^-1 = "
        f"{r_ref:.12g} (uncertainty {spread / r_ref:.2g} relative).",
    ]  # fmt: skip
    for engine, group in ref.groupby("engine", sort=False):
        if engine != study.reference:
            limit = group["limit"].iloc[0]
            lines.append(f"The limit of {engine} differs from it by {abs(limit / r_ref - 1):.2g} "
                         "relative: the schemes share the continuous-time limit.")  # fmt: skip
    lines += ["", "| engine | scheme | version | observed order (fit, finest pair) | error at "
              "dt_auto | s at dt_auto | finest error | s at finest | own limit - reference |",
              "|---" * 9 + "|"]  # fmt: skip
    versions = attrs.get("versions", {})
    for o in orders.itertuples():
        sub = frame[(frame.engine == o.engine) & (frame.status == "ok")]
        auto, finest = sub[sub.factor == 1.0], sub.sort_values("dt").head(1)
        cell = lambda s, c, fmt: format(s[c].iloc[0], fmt) if len(s) else "-"  # noqa: E731
        lines.append(
            f"| {o.engine} | {o.scheme} | {versions.get(o.engine, '')} | {o.order:.2f}, "
            f"{o.order_finest:.2f} | "
            f"{cell(auto, 'relative_error', '.2e')} | {cell(auto, 'wall_time_s', '.3g')} | "
            f"{cell(finest, 'relative_error', '.2e')} | {cell(finest, 'wall_time_s', '.3g')} | "
            f"{o.limit_offset:+.1e} |"
        )
    first = orders[(orders.order - 1).abs() < FIRST_ORDER]
    lines += ["", f"First order ({', '.join(first.engine) or 'none'}): the damping force takes "
              "the half-step velocities, lagging by dt/2, so the schemes are first order in "
              "the damping (second order without it)."]  # fmt: skip
    for o in orders[(orders.order - 1).abs() >= FIRST_ORDER].itertuples():
        sub = frame[(frame.engine == o.engine) & (frame.status == "ok")].sort_values("dt")
        signed = ", ".join(f"{r.signed_error:+.2e} at {r.factor:g}" for r in sub.itertuples())
        lines.append(f"- {o.engine}: not first order over these steps; signed error "
                     f"(R^-1 / reference - 1) by dt / dt_auto: {signed}.")  # fmt: skip
    for r in frame[frame.status != "ok"].itertuples():
        lines.append(f"- {r.engine} at {r.factor:g} dt_auto failed: {r.message}")
    lines += ["", f"Round-off twins (tolerance {study.tolerance:g} relative in R^-1):", ""]
    paired = twins[twins.twin != ""]
    for (engine, twin), group in paired.groupby(["engine", "twin"], sort=False):
        lines.append(
            f"- {engine} against {twin} ({group.scheme.iloc[0]}): at most "
            f"{group.relative_difference.max():.2g} relative in R^-1, "
            f"{group.trajectory_difference_A0.max():.2g} A0 in the top bead's trajectory, "
            f"at {len(group)} time steps: {'agree' if group.agree.all() else 'DO NOT agree'}."
        )
    for engine, group in twins[twins.twin == ""].groupby("engine", sort=False):
        lines.append(f"- {engine}: no engine of beadcol's own with its scheme "
                     f"{group.scheme.iloc[0]} in the list.")  # fmt: skip
    left = attrs["left_out"].get(name, {})
    if left:
        lines += ["", "Left out:", ""] + [f"- {e}: {why}" for e, why in left.items()]
    return lines + [""]


def summary_text(study, frames: dict, scenes: dict, quick: bool) -> str:
    """Return Markdown: the verdict, then per scene its reference, orders and costs, twins."""
    lines = [
        "# Work and precision across codes", "",
        f"CPU: {cpu_name()}; {'quick' if quick else 'full'} mode; one run per engine and dt "
        "after a warm-up run (wall time of `run_engine`, process start-up included).", "",
        f"Round-off twins: {verdict(frames[f'{NAME}_twins'], study.tolerance)[1]}.", "",
        "Own limit - reference: the engine's finest steps Richardson-extrapolated like the "
        "reference, relative to it (near 0: the same limit).", "",
    ]  # fmt: skip
    for name, scene in scenes.items():
        lines += _scene_text(study, frames, name, scene)
    return "\n".join(lines)


def figure(frame: pd.DataFrame, twins: pd.DataFrame, path: Path, external=(),
           tolerance: float = 1e-9) -> Path:  # fmt: skip
    """Log-log, one row per scene: error against wall time and against dt, a line per engine.

    The title gives the twins' verdict. The engines named in ``external`` are drawn dashed
    with open markers, so that a twin lying on its native engine stays visible.
    """
    from matplotlib.ticker import NullFormatter

    plt = pyplot()
    scenes = list(dict.fromkeys(frame.scene))
    fig, axes = plt.subplots(len(scenes), 2, figsize=(11, 0.6 + 4.2 * len(scenes)),
                             squeeze=False)  # fmt: skip
    passed, text = verdict(twins, tolerance)
    fig.suptitle(f"Work and precision. Round-off twins: {text}", fontsize=10,
                 color="tab:green" if passed else "tab:red")  # fmt: skip
    engines = list(dict.fromkeys(frame.engine))
    for (ax, ax_dt), scene in zip(axes, scenes, strict=True):
        sub = frame[(frame.scene == scene) & (frame.status == "ok")]
        for engine, group in sub.groupby("engine", sort=False):
            group = group.sort_values("dt")
            error = np.maximum(group.relative_error.to_numpy(float), 1e-16)
            i = engines.index(engine)  # one colour and marker per engine in every panel
            style = dict(marker="osD^vP*X"[i % 8], color=f"C{i % 10}", ls="-", ms=4,
                         label=engine)  # fmt: skip
            if engine in external:
                style.update(ls="--", ms=8, mfc="none")
            ax.loglog(group.wall_time_s, error, **style)
            ax_dt.loglog(group.dt, error, **style)
        floor = frame.attrs["uncertainty"][scene] / frame.attrs["reference"][scene]
        for a in (ax, ax_dt):
            a.axhline(max(floor, 1e-16), color="0.6", lw=0.8, ls="--",
                      label="reference uncertainty")  # fmt: skip
            a.set_ylabel("relative error of R^-1 (dimensionless)")
            a.grid(True, which="both", alpha=0.3)
            a.legend(fontsize=7)
        ax.set_xlabel("wall time of the run (s)")
        ax.set_title(f"scene {scene}: error against run time", fontsize=10)
        ax_dt.set_xlabel("time step dt (s)")
        ax_dt.xaxis.set_minor_formatter(NullFormatter())
        steps = sorted(sub.dt.unique())
        ax_dt.set_xticks(steps, [f"{dt:.2g}" for dt in steps], fontsize=7)
        ax_dt.set_title(f"scene {scene}: error against time step", fontsize=10)
    return save(plt, fig, path)

"""Work-precision study: error against run time, with the three kinds of error kept apart.

For each reference scene, with the converged reference run at the finest step and the
longest window:

- time-step error: the same window, steps dt_auto x 8 ... 1/2, against dt_auto / 4;
- window error: the automatic step, 5 ... 80 measured periods, Hann and rectangular,
  against a much longer Hann window;
- model error: native against the discrete linear response (finite amplitude), discrete
  linear against Bessel as N grows (finite N);
- the cheapest native setting (step, window length, window kind) reaching 1e-4 relative
  error in R^-1, and the LAMMPS run time for the same setting (same integrator, so the
  same error).
"""

from __future__ import annotations

import copy
import math
from pathlib import Path

import numpy as np
import pandas as pd

from beadcol.engines import run_engine, scene_from_dict
from beadcol.model import linear, theory
from beadcol.model.params import Column, alpha_from_beta, mu_from_kappa, radius_from_length
from beadcol.model.solver import time_step
from beadcol.scene import read_toml
from beadcol.shipped import shipped_path
from beadcol.tables import write_table

TARGET = 1e-4  # relative error in R^-1 the cheapest setting must reach
STEP_FACTORS = (8.0, 4.0, 2.0, 1.0, 0.5)  # dt / dt_auto
REFERENCE_STEP = 0.25
PERIODS = (5, 10, 20, 40, 80)
REFERENCE_PERIODS = 320
WINDOWS = ("hann", "rectangular")


def _paper(**settings) -> dict:
    data = read_toml(shipped_path("scene", "paper"), "paper")
    for key, value in settings.items():
        section, _, name = key.partition("__")
        data.setdefault(section, {})[name] = value
    return data


def reference_scenes(quick: bool) -> dict[str, dict]:
    """Scene dicts of the study; quick: 10 beads and short transients."""
    glass = read_toml(shipped_path("scene", "glass"), "glass")
    scenes = {
        "paper, b = 0.03, bead": _paper(run__transient_periods=40),
        "paper, undamped, ramped, bead": _paper(
            column__b=0.0, drive__ramp_periods=20, run__transient_periods=30
        ),
        "paper, b = 0.01, wall": _paper(
            drive__kind="wall", column__b=0.01, run__transient_periods=60
        ),
        "glass beads, 100 Hz, clipped": glass,
    }
    if quick:  # the two paper scenes, 10 beads, short transients
        scenes = dict(list(scenes.items())[:2])
        for data in scenes.values():
            data["column"]["n_beads"] = 10
            if "length" in data["column"]:
                data["column"]["length"] = 5.0
            data["run"]["transient_periods"] = min(data["run"]["transient_periods"], 10)
            data["drive"]["ramp_periods"] = min(data["drive"].get("ramp_periods", 0), 5)
    return scenes


def _variant(data: dict, dt=None, periods=None, window=None) -> dict:
    out = copy.deepcopy(data)
    if dt is not None:
        out["run"]["dt"] = dt
    if periods is not None:
        out["run"]["periods"] = periods
    if window is not None:
        out.setdefault("measure", {})["window"] = window
    return out


def _run(engine: str, data: dict, name: str, workdir: Path, **labels) -> dict:
    row, _ = run_engine(engine, scene_from_dict(copy.deepcopy(data), name), workdir)
    keep = (
        "engine",
        "status",
        "message",
        "dt",
        "steps",
        "reciprocal_response",
        "response_spread",
        "wall_time_s",
        "n_beads",
    )
    return {"scene": name, **labels, **{k: row[k] for k in keep}}


def _steps(data: dict):
    """dt(factor): factor times the automatic step, rounded so that an even number of steps
    fills the period (LAMMPS' wall wiggle needs whole half periods)."""
    scene = scene_from_dict(copy.deepcopy(data))
    period = scene.drive.period
    per_period = time_step(scene.column, scene.drive, scene.run)[2]
    return lambda factor: period / (2 * max(1, round(per_period / factor / 2)))


def _error(rows: list[dict], reference: float) -> list[dict]:
    for row in rows:
        row["relative_error"] = abs(row["reciprocal_response"] / reference - 1)
    return rows


def scene_study(name: str, data: dict, workdir: Path, periods, factors, lammps: bool):
    """The three tables of one scene: step, window, cheapest setting (+ LAMMPS)."""
    step = _steps(data)
    window_periods = 20 if max(periods) >= 20 else max(periods)
    ref_step = _run(
        "native", _variant(data, step(REFERENCE_STEP), window_periods, "hann"), name, workdir
    )["reciprocal_response"]
    engines = (("native", factors), ("lammps", factors[-3:] if lammps else ()))
    steps = [
        _run(
            engine,
            _variant(data, step(f), window_periods, "hann"),
            name,
            workdir,
            kind="time step",
            method=engine,
            factor=f,
        )
        for engine, engine_factors in engines
        for f in engine_factors
    ]
    if lammps:
        ref_lmp = _run(
            "lammps", _variant(data, step(REFERENCE_STEP), window_periods, "hann"), name, workdir
        )
        for row in steps:
            if row["method"] == "lammps":
                row["reference"] = ref_lmp["reciprocal_response"]
    for row in steps:
        row["relative_error"] = abs(row["reciprocal_response"] / row.get("reference", ref_step) - 1)
    ref_window = _run(
        "native",
        _variant(data, None, REFERENCE_PERIODS * max(periods) // 80, "hann"),
        name,
        workdir,
    )["reciprocal_response"]
    windows = _error(
        [
            _run(
                "native",
                _variant(data, None, p, w),
                name,
                workdir,
                kind="window",
                method=f"native, {w}",
                periods=p,
            )
            for w in WINDOWS
            for p in periods
        ],
        ref_window,
    )
    # the converged reference of the scene: fine step, long window
    ref = _run(
        "native",
        _variant(data, step(REFERENCE_STEP), REFERENCE_PERIODS * max(periods) // 80, "hann"),
        name,
        workdir,
    )["reciprocal_response"]
    grid = _error(
        [
            _run(
                "native",
                _variant(data, step(f), p, w),
                name,
                workdir,
                kind="setting",
                method=f"native, {w}",
                factor=f,
                periods=p,
            )
            for f in factors
            for p in periods
            for w in WINDOWS
        ],
        ref,
    )
    good = [r for r in grid if r["status"] == "ok" and r["relative_error"] < TARGET]
    best = min(good, key=lambda r: r["wall_time_s"]) if good else None
    cheapest = {"scene": name, "target": TARGET, "reference": ref, "reached": best is not None}
    if best is not None:
        cheapest.update(
            {
                f"native_{k}": best[k]
                for k in (
                    "factor",
                    "periods",
                    "method",
                    "dt",
                    "steps",
                    "relative_error",
                    "wall_time_s",
                )
            }
        )
        if lammps:
            window = best["method"].split(", ")[1]
            lmp = _run(
                "lammps",
                _variant(data, step(best["factor"]), best["periods"], window),
                name,
                workdir,
            )
            cheapest.update(
                lammps_status=lmp["status"],
                lammps_wall_time_s=lmp["wall_time_s"],
                lammps_relative_error=abs(lmp["reciprocal_response"] / ref - 1),
                lammps_over_native_time=lmp["wall_time_s"] / best["wall_time_s"],
            )
    return steps, windows, grid, cheapest


def observed_orders(steps: pd.DataFrame) -> pd.DataFrame:
    """Convergence table: error ratio of successive steps (factor 2 apart) and the order."""
    out = []
    for (scene, method), group in steps.groupby(["scene", "method"]):
        group = group[group.status == "ok"].sort_values("factor")
        for small, large in zip(
            group.iloc[:-1].itertuples(), group.iloc[1:].itertuples(), strict=True
        ):
            ratio = large.relative_error / small.relative_error
            out.append(
                {
                    "scene": scene,
                    "method": method,
                    "dt_small": small.dt,
                    "dt_large": large.dt,
                    "error_small": small.relative_error,
                    "error_large": large.relative_error,
                    "order": math.log(ratio) / math.log(large.factor / small.factor),
                }
            )
    return pd.DataFrame(out)


def finite_n(kappa=2000.0, length=50.0, b=0.03, Omega=1.0, sizes=(25, 50, 100, 200, 400, 800)):
    """Model error of the discrete linear response against Bessel as N grows, with the order."""
    density, g = 2500.0, 9.81
    T = (length**5 / (g * kappa**2)) ** (1 / 6)
    exact = abs(complex(theory.reciprocal_response(Omega, b)))
    out = []
    for convention in ("paper", "surface"):
        for n in sizes:
            col = Column(
                n,
                radius_from_length(n, length, convention),
                density,
                mu_from_kappa(kappa, density),
                alpha_from_beta(b * kappa * T, density),
                g,
                length_convention=convention,
            )
            value = 1 / abs(linear.top_response(col, "bead", np.array([Omega / T]))[0])
            out.append(
                {
                    "convention": convention,
                    "n_beads": n,
                    "linear": value,
                    "bessel": exact,
                    "relative_error": abs(value / exact - 1),
                }
            )
    frame = pd.DataFrame(out)
    frame["order"] = np.nan
    for _, group in frame.groupby("convention"):
        e, n = group.relative_error.to_numpy(), group.n_beads.to_numpy()
        frame.loc[group.index[1:], "order"] = -np.diff(np.log(e)) / np.diff(np.log(n))
    return frame


def figure(steps: pd.DataFrame, windows: pd.DataFrame, path: Path) -> Path:
    """Log-log: error against seconds, one line per engine or window, points per dt."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scenes = list(dict.fromkeys(steps.scene))
    fig, axes = plt.subplots(2, len(scenes), figsize=(4.2 * len(scenes), 7.5), squeeze=False)
    for col, scene in enumerate(scenes):
        for row, (frame, what) in enumerate(((steps, "time-step"), (windows, "window"))):
            ax = axes[row, col]
            for method, group in frame[(frame.scene == scene) & (frame.status == "ok")].groupby(
                "method"
            ):
                group = group.sort_values("wall_time_s")
                error = np.maximum(group.relative_error, 1e-16)
                ax.loglog(group.wall_time_s, error, "o-", label=method, ms=4)
            ax.axhline(TARGET, color="0.6", lw=0.8, ls="--")
            ax.set_title(f"{scene}\n{what} error", fontsize=9)
            ax.set_xlabel("wall time (s)")
            ax.set_ylabel("relative error of R^-1 (dimensionless)")
            ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def run_precision(out_dir: str | Path, quick: bool = False, lammps: bool = True) -> dict:
    """Run the study; write precision_*.csv and precision.png into out_dir."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    periods = PERIODS[:2] if quick else PERIODS
    factors = STEP_FACTORS[1:] if quick else STEP_FACTORS
    steps, windows, grid, cheapest = [], [], [], []
    for name, data in reference_scenes(quick).items():
        s, w, g, c = scene_study(name, data, out / "runs", periods, factors, lammps)
        steps += s
        windows += w
        grid += g
        cheapest.append(c)
    tables = {
        "precision_time_step": pd.DataFrame(steps),
        "precision_window": pd.DataFrame(windows),
        "precision_settings": pd.DataFrame(grid),
        "precision_cheapest": pd.DataFrame(cheapest),
        "precision_finite_n": finite_n(),
    }
    tables["precision_orders"] = observed_orders(tables["precision_time_step"])
    for name, frame in tables.items():
        write_table(out / f"{name}.csv", frame)
    figure(tables["precision_time_step"], tables["precision_window"], out / "precision.png")
    return tables

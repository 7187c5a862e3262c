"""Work-precision study: error of R^-1 against run time, the three kinds of error kept apart.

``run(settings, out, quick)`` (``beadcol bench --only precision``) takes its scenes and
engines from the package data ``data/studies/precision.toml`` and writes into ``out`` the
CSV tables
``precision_time_step``, ``precision_window``, ``precision_settings``, ``precision_cheapest``,
``precision_orders``, ``precision_finite_n`` and the figure ``precision.png``. Errors are
relative on R^-1 (dimensionless), times in seconds, steps in seconds or as factors of the
automatic step. README, "Error against run time", describes the study.
"""

from __future__ import annotations

import copy
import math
from pathlib import Path

import numpy as np
import pandas as pd

from beadcol.harness.engines import run_engine, scene_from_dict
from beadcol.harness.output import write_table
from beadcol.harness.reader import InputError
from beadcol.harness.report.plotting import pyplot, save
from beadcol.harness.studies import files
from beadcol.harness.studies.study import Key, Outcome, positive
from beadcol.reference_solver import linear, theory

TARGET = 1e-4  # relative error in R^-1 the cheapest setting must reach
STEP_FACTORS = (8.0, 4.0, 2.0, 1.0, 0.5)  # dt / dt_auto
REFERENCE_STEP = 0.25
EXTERNAL_STEPS = 3  # the external engines run the finest factors only
PERIODS = (5, 10, 20, 40, 80)
REFERENCE_PERIODS = 320
WINDOWS = ("hann", "rectangular")
SOURCE = "studies/precision.toml"
KEYS = (
    Key("engines", "list", item="string"), Key("schemes", "list", ["native"], item="string"),
    Key("scene", (Key("name", "string"), Key("base", "string"), Key("set", "table", {})),
        each="item"),
    Key("quick", (Key("scenes", "integer"), Key("n_beads", "integer"),
                  Key("max_transient_periods", check=positive),
                  Key("max_ramp_periods", check=positive))),
    Key("finite_n", (Key("base", "string"), Key("sizes", "list", item="integer"),
                     Key("conventions", "list", item="string"))),
)  # fmt: skip


def study_engines(data: dict) -> tuple[str, list[str]]:
    """Return the study's engine of beadcol's own and the others (of the settings ``data``).

    The others: its external engines, then ``schemes``, other native schemes, which run as
    the external engines do (the finest steps, against their own converged step).
    """
    classes = files.engine_classes(data.get("engines"), SOURCE)
    own = files.reference_engine(classes, SOURCE)
    schemes = list(files.engine_classes(data["schemes"], SOURCE))
    return own, [e for e in classes if e != own] + [e for e in schemes if e != own]


def reference_scenes(data: dict, quick: bool) -> dict[str, dict]:
    """Return the scene dicts of the settings by name; quick: fewer scenes, beads, periods."""
    scenes = {}
    for i, entry in enumerate(data["scene"]):
        where = f"{SOURCE}: scene {i + 1}"
        base = files.base_scene(entry.get("base"), where)
        settings = files.settings(entry.get("set", {}), f"{where}: set")
        scenes[entry["name"]] = files.with_settings(base, settings, f"{where}: set")
    if not scenes:
        raise InputError(f"{SOURCE}: no [[scene]]")
    if quick:
        q = data["quick"]
        scenes = dict(list(scenes.items())[: q["scenes"]])
        for scene in scenes.values():
            column, n = scene["column"], q["n_beads"]
            if "length" in column:  # the same bead size
                column["length"] = column["length"] * n / column["n_beads"]
            column["n_beads"] = n
            run, drive = scene["run"], scene["drive"]
            run["transient_periods"] = min(run["transient_periods"], q["max_transient_periods"])
            drive["ramp_periods"] = min(drive.get("ramp_periods", 0), q["max_ramp_periods"])
    return scenes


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


def _error(rows: list[dict], reference: float) -> list[dict]:
    for row in rows:
        row["relative_error"] = abs(row["reciprocal_response"] / reference - 1)
    return rows


def scene_study(
    name: str, data: dict, workdir: Path, periods, factors, engines: tuple[str, list[str]]
):
    """Return the tables of one scene: step, window, setting grid, cheapest setting.

    ``engines``: (beadcol's own engine, the external engines to run beside it).
    """
    own, externals = engines
    step = files.step_of(data)
    window_periods = 20 if max(periods) >= 20 else max(periods)
    ref_step = _run(
        own, files.with_run(data, step(REFERENCE_STEP), window_periods, "hann"), name, workdir
    )["reciprocal_response"]
    series = [(own, factors)] + [(e, factors[-EXTERNAL_STEPS:]) for e in externals]
    steps = [
        _run(
            engine,
            files.with_run(data, step(f), window_periods, "hann"),
            name,
            workdir,
            kind="time step",
            method=engine,
            factor=f,
        )
        for engine, engine_factors in series
        for f in engine_factors
    ]
    for engine in externals:  # each engine against its own converged step
        ref_ext = _run(
            engine,
            files.with_run(data, step(REFERENCE_STEP), window_periods, "hann"),
            name,
            workdir,
        )
        for row in steps:
            if row["method"] == engine:
                row["reference"] = ref_ext["reciprocal_response"]
    for row in steps:
        row["relative_error"] = abs(row["reciprocal_response"] / row.get("reference", ref_step) - 1)
    ref_window = _run(
        own,
        files.with_run(data, None, REFERENCE_PERIODS * max(periods) // 80, "hann"),
        name,
        workdir,
    )["reciprocal_response"]
    windows = _error(
        [
            _run(
                own,
                files.with_run(data, None, p, w),
                name,
                workdir,
                kind="window",
                method=f"{own}, {w}",
                periods=p,
            )
            for w in WINDOWS
            for p in periods
        ],
        ref_window,
    )
    # the converged reference of the scene: fine step, long window
    ref = _run(
        own,
        files.with_run(data, step(REFERENCE_STEP), REFERENCE_PERIODS * max(periods) // 80, "hann"),
        name,
        workdir,
    )["reciprocal_response"]
    grid = _error(
        [
            _run(
                own,
                files.with_run(data, step(f), p, w),
                name,
                workdir,
                kind="setting",
                method=f"{own}, {w}",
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
                f"{own}_{k}": best[k]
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
        window = best["method"].split(", ")[1]
        for engine in externals:
            ext = _run(
                engine,
                files.with_run(data, step(best["factor"]), best["periods"], window),
                name,
                workdir,
            )
            cheapest.update(
                {
                    f"{engine}_status": ext["status"],
                    f"{engine}_wall_time_s": ext["wall_time_s"],
                    f"{engine}_relative_error": abs(ext["reciprocal_response"] / ref - 1),
                    f"{engine}_over_{own}_time": ext["wall_time_s"] / best["wall_time_s"],
                }
            )
    return steps, windows, grid, cheapest


def observed_orders(steps: pd.DataFrame) -> pd.DataFrame:
    """Return the convergence table: error ratio of successive steps (factor 2) and the order."""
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


def finite_n(data: dict, sizes=None, conventions=None) -> pd.DataFrame:
    """Return the discrete linear R^-1 against Bessel as N grows, with the observed order.

    The column (length, kappa, b) and the drive frequency are those of the base scene of
    ``[finite_n]`` in the settings ``data``; ``sizes`` and ``conventions`` default to its.
    """
    spec = data["finite_n"]
    base = files.base_scene(spec["base"], f"{SOURCE}: finite_n")
    sizes = spec["sizes"] if sizes is None else sizes
    conventions = spec["conventions"] if conventions is None else conventions
    out = []
    for convention in conventions:
        for n in sizes:
            settings = {"column.n_beads": n, "column.length_convention": convention}
            scene = scene_from_dict(files.with_settings(base, settings, f"{SOURCE}: finite_n"))
            col, drive = scene.column, scene.drive
            exact = abs(complex(theory.reciprocal_response(scene.Omega, col.b)))
            value = 1 / abs(linear.top_response(col, drive.kind, np.array([drive.omega]))[0])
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
    plt = pyplot()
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
    return save(plt, fig, path)


def run(settings: dict, out: Path, quick: bool = False, external: bool = True) -> Outcome:
    """Run the study; write precision_*.csv and precision.png into out.

    ``external``: also run the external engines (False: beadcol's own engine only).
    """
    out.mkdir(parents=True, exist_ok=True)
    own, externals = study_engines(settings)
    engines = (own, externals if external else [])
    periods = PERIODS[:2] if quick else PERIODS
    factors = STEP_FACTORS[1:] if quick else STEP_FACTORS
    steps, windows, grid, cheapest = [], [], [], []
    for name, data in reference_scenes(settings, quick).items():
        s, w, g, c = scene_study(name, data, out / "runs", periods, factors, engines)
        steps += s
        windows += w
        grid += g
        cheapest.append(c)
    tables = {
        "precision_time_step": pd.DataFrame(steps),
        "precision_window": pd.DataFrame(windows),
        "precision_settings": pd.DataFrame(grid),
        "precision_cheapest": pd.DataFrame(cheapest),
        "precision_finite_n": finite_n(settings),
    }
    tables["precision_orders"] = observed_orders(tables["precision_time_step"])
    for name, frame in tables.items():
        write_table(out / f"{name}.csv", frame)
    figures = [figure(tables["precision_time_step"], tables["precision_window"],
                      out / "precision.png")]  # fmt: skip
    cheapest = tables["precision_cheapest"]
    reached = int(cheapest["reached"].sum()) if "reached" in cheapest else 0
    summary = (f"precision: the cheapest setting reaches {TARGET:g} on {reached} of "
               f"{len(cheapest)} scenes")  # fmt: skip
    return Outcome(tables, figures, summary, reached == len(cheapest))

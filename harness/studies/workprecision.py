"""Work and precision across codes: every engine's error of R^-1 against its run time.

``run_workprecision(out_dir, quick)`` reads the study from the package data
``data/studies/workprecision.toml`` (one scene, the engines, the step factors, the
reference) and runs every engine on the scene at dt = factor x dt_auto through
``beadcol.harness.engines.run_engine``. It writes into ``out_dir``:

- ``workprecision.csv``: one row per engine and dt (engine, scheme, factor, dt (s), steps,
  reciprocal_response, relative_error against the converged reference, wall_time_s,
  status, message);
- ``workprecision_reference.csv``: the reference runs and the Richardson limit of every
  engine of beadcol's own in the list;
- ``workprecision_twins.csv``: each external engine against the engine of beadcol's own
  with its scheme at the same dt (relative in R^-1, trajectory in units of A0);
- ``workprecision_orders.csv``: the observed order of each engine (slope of log error
  against log dt);
- ``workprecision.png`` and ``workprecision_summary.md``.

Errors are relative (dimensionless), times in seconds. Engines that cannot run here or
cannot express the scene are left out, with the reason printed and in the summary.
"""

from __future__ import annotations

import argparse
import copy
import math
import platform
import sys
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from beadcol.harness.engines import Engine, get, names, run_engine, scene_from_dict
from beadcol.harness.output import write_table
from beadcol.harness.scene import SceneError
from beadcol.harness.studies import files
from beadcol.reference_solver.progress import bars_allowed

SOURCE = "studies/workprecision.toml"
NAME = "workprecision"
FIRST_ORDER = 0.3  # an observed order within 1 +- this is called first order
CSV_COLUMNS = ["engine", "scheme", "factor", "dt", "steps", "reciprocal_response",
               "relative_error", "signed_error", "wall_time_s", "status", "message"]  # fmt: skip


@dataclass(frozen=True)
class Study:
    """The study as its data file gives it, checked."""

    engines: tuple[str | type[Engine], ...]
    scene: dict
    factors: dict[str, list[float]]
    reference: str
    reference_factors: list[float]
    orders: list[float]
    tolerance: float


def load_study() -> Study:
    """Read and check ``data/studies/workprecision.toml`` (at each call: package data)."""
    data = files.read(NAME)
    engines = data.get("engines")
    if not (isinstance(engines, list) and engines and all(isinstance(e, str) for e in engines)):
        raise SceneError(f"{SOURCE}: engines: must be a non-empty list of engine names")
    spec = data.get("scene", {})
    where = f"{SOURCE}: scene"
    scene = files.with_settings(
        files.base_scene(spec.get("base"), where), files.settings(spec.get("set", {}), where),
        where,
    )  # fmt: skip
    scene["run"]["dt"] = "auto"
    steps, ref = data.get("steps", {}), data.get("reference", {})
    for mode in ("full", "quick"):
        if not (isinstance(steps.get(mode), list) and steps[mode]):
            raise SceneError(f"{SOURCE}: steps.{mode}: give a list of factors of dt_auto")
    factors, orders = ref.get("factors", []), ref.get("orders", [])
    if len(factors) < 2 or len(orders) != len(factors) - 1:
        raise SceneError(f"{SOURCE}: reference: give n factors and n - 1 orders of the error")
    tolerance = float(data.get("twins", {}).get("tolerance", 1e-9))
    study = Study(tuple(engines), scene, {m: [float(f) for f in steps[m]] for m in steps},
                  ref.get("engine", "native"), sorted(float(f) for f in factors),
                  [float(p) for p in orders], tolerance)  # fmt: skip
    scene_from_dict(copy.deepcopy(scene), SOURCE)  # the settings make a valid scene
    return study


# --- steps, runs ----------------------------------------------------------------------------


def left_out(engines: Sequence, data: dict) -> tuple[dict[str, type[Engine]], dict[str, str]]:
    """Split the engines into those that run the scene and those left out (name -> reason).

    An engine is left out when it cannot be loaded, cannot run here (``unavailable``),
    cannot express the scene (``lacks``) or does not integrate the discrete column in time.
    A name no engine has (a typo) is refused (SceneError).
    """
    scene = scene_from_dict(copy.deepcopy(data), NAME)
    run, out = {}, {}
    for engine in engines:
        label = engine if isinstance(engine, str) else getattr(engine, "name", str(engine))
        if isinstance(engine, str) and engine not in names() and ":" not in engine:
            raise SceneError(
                f"{SOURCE}: engines: no engine {engine!r} (known: {', '.join(names())})"
            )
        try:
            cls = get(engine)
        except (SceneError, TypeError) as err:
            out[label] = f"cannot be loaded: {err}"
            continue
        why = cls.unavailable()
        if why:
            out[cls.name] = f"unavailable: {why}"
        elif not cls.time_domain or cls.model != "discrete":
            out[cls.name] = "does not integrate the discrete column in time"
        elif cls.lacks(scene):
            out[cls.name] = f"lacks: {cls.lacks(scene)}"
        else:
            run[cls.name] = cls
    return run, out


def one_run(cls: type[Engine], data: dict, workdir: Path, factor: float) -> tuple[dict, object]:
    """Run the scene dict once; return the study's row and the top bead's trajectory (m)."""
    row, trajectory = run_engine(cls, scene_from_dict(copy.deepcopy(data), NAME), workdir)
    out = {"engine": cls.name, "scheme": row["scheme"], "factor": factor, "dt": data["run"]["dt"],
           **{k: row[k] for k in CSV_COLUMNS[4:] if not k.endswith("_error")},
           "engine_version": row["engine_version"], "amplitude": row["amplitude"]}  # fmt: skip
    out["message"] = str(out["message"]).splitlines()[0] if out["message"] else ""
    return out, trajectory


def richardson(dt: Sequence[float], values: Sequence[float], orders: Sequence[float]):
    """Return (limit, uncertainty) of values(dt) = limit + sum_k c_k dt^orders[k].

    The uncertainty is the change of the limit when the last order is dropped and only the
    finest steps are used.
    """
    h, r = np.asarray(dt, float), np.asarray(values, float)

    def limit(n: int) -> float:
        order = np.argsort(h)[:n]
        a = np.column_stack([np.ones(n)] + [h[order] ** p for p in orders[: n - 1]])
        return float(np.linalg.solve(a, r[order])[0])

    best = limit(len(h))
    return best, abs(best - limit(len(h) - 1))


# --- tables ---------------------------------------------------------------------------------


def observed_orders(frame: pd.DataFrame, reference: float, orders: Sequence[float]):
    """Per engine: the observed order and where its own steps extrapolate to.

    ``order``: least-squares slope of log error against log dt; ``order_finest``: that of
    the two finest steps; ``limit_offset``: the engine's own finest steps Richardson-
    extrapolated (``orders``), relative to the reference (0 when it converges to it).
    """
    out = []
    for engine, group in frame.groupby("engine", sort=False):
        ok = group[(group.status == "ok") & (group.relative_error > 0)].sort_values("dt")
        row = {"engine": engine, "scheme": ";".join(dict.fromkeys(group.scheme)),
               "points": len(ok), "order": math.nan, "order_finest": math.nan,
               "limit_offset": math.nan}  # fmt: skip
        if len(ok) >= 2:
            x, y = np.log(ok.dt.to_numpy()), np.log(ok.relative_error.to_numpy())
            row["order"] = float(np.polyfit(x, y, 1)[0])
            row["order_finest"] = float((y[1] - y[0]) / (x[1] - x[0]))
        n = min(len(ok), len(orders) + 1)
        if n >= 2:
            finest = ok.head(n)
            limit = richardson(finest.dt, finest.reciprocal_response, orders[: n - 1])[0]
            row["limit_offset"] = limit / reference - 1
        out.append(row)
    return pd.DataFrame(out)


def twin_table(rows: list[dict], trajectories: dict, classes: dict, tolerance: float):
    """Each external engine's rows against the engine of beadcol's own with the row's scheme."""
    own = {name for name, cls in classes.items() if not cls.external}
    by_key = {(r["engine"], r["factor"]): r for r in rows if r["status"] == "ok"}
    out = []
    for row in rows:
        if row["engine"] in own or row["status"] != "ok":
            continue
        twins = [e for e in own if (e, row["factor"]) in by_key
                 and by_key[e, row["factor"]]["scheme"] == row["scheme"]]  # fmt: skip
        entry = {"engine": row["engine"], "twin": twins[0] if twins else "",
                 "scheme": row["scheme"], "factor": row["factor"], "dt": row["dt"],
                 "reciprocal_response": row["reciprocal_response"],
                 "twin_reciprocal_response": math.nan, "relative_difference": math.nan,
                 "trajectory_difference_A0": math.nan, "agree": False}  # fmt: skip
        if twins:
            twin = by_key[twins[0], row["factor"]]
            entry["twin_reciprocal_response"] = twin["reciprocal_response"]
            diff = abs(row["reciprocal_response"] / twin["reciprocal_response"] - 1)
            entry["relative_difference"] = diff
            z, z_twin = (trajectories.get((e, row["factor"])) for e in (row["engine"], twins[0]))
            if z is not None and z_twin is not None and len(z) == len(z_twin):
                entry["trajectory_difference_A0"] = float(
                    np.max(np.abs(np.asarray(z) - np.asarray(z_twin))) / row["amplitude"]
                )
            entry["agree"] = bool(diff <= tolerance)
        out.append(entry)
    return pd.DataFrame(out, columns=["engine", "twin", "scheme", "factor", "dt",
                                      "reciprocal_response", "twin_reciprocal_response",
                                      "relative_difference", "trajectory_difference_A0",
                                      "agree"])  # fmt: skip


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


# --- the run --------------------------------------------------------------------------------


def _bar(total: int, enabled: bool):
    from tqdm import tqdm

    disable = not (enabled and bars_allowed())
    return tqdm(total=total, unit="run", disable=disable, file=sys.stderr, leave=False)


def converged(study: Study, cls: type[Engine], work: Path, bar) -> list[dict]:
    """Run one engine at the reference steps; the rows carry its Richardson limit."""
    step, runs = files.step_of(study.scene), []
    for f in study.reference_factors:
        bar.set_description(f"{cls.name} reference, dt = {f:g} dt_auto")
        runs.append(one_run(cls, files.with_run(study.scene, step(f)), work, f)[0])
        bar.update()
    limit, spread = math.nan, math.nan
    if all(r["status"] == "ok" for r in runs):
        dt, values = [r["dt"] for r in runs], [r["reciprocal_response"] for r in runs]
        limit, spread = richardson(dt, values, study.orders)
    for r in runs:
        r["limit"], r["limit_uncertainty"] = limit, spread
    return runs


def warm_up(data: dict, cls: type[Engine], work: Path, factor: float, bar) -> None:
    """Run one measured period first, untimed (numba compiles, caches fill)."""
    bar.set_description(f"{cls.name} warm-up")
    one_run(cls, files.with_run(data, files.step_of(data)(factor), 1), work, factor)
    bar.update()


def run_workprecision(
    out_dir, quick: bool = False, engines: Sequence | None = None, progress: bool = True
) -> dict[str, pd.DataFrame]:
    """Run the study; write the CSVs, figure and summary into out_dir (see the module).

    ``engines``: names or Engine classes in place of the data file's list. Returns the
    tables by file name; ``frames["workprecision"].attrs`` holds the summary, the reference
    (``reference``, ``uncertainty``) and the engines left out (``left_out``: name -> reason).
    RuntimeError when the reference engine cannot run or its runs fail.
    """
    study = load_study()
    data = study.scene
    classes, missing = left_out(study.engines if engines is None else engines, data)
    for engine, why in missing.items():
        print(f"work-precision study: leaving out {engine}: {why}", file=sys.stderr)
    ref_cls = get(study.reference)
    if ref_cls.unavailable():
        raise RuntimeError(f"the study needs {study.reference}: {ref_cls.unavailable()}")
    step, factors = files.step_of(data), study.factors["quick" if quick else "full"]
    own = [ref_cls] + [c for n, c in classes.items() if not c.external and n != ref_cls.name]
    rows, trajectories, reference = [], {}, []
    total = len(classes) * (len(factors) + 1) + len(own) * (len(study.reference_factors) + 1)
    with tempfile.TemporaryDirectory(prefix="beadcol_wp_") as tmp, _bar(total, progress) as bar:
        work = Path(tmp)
        for cls in own:
            warm_up(data, cls, work, max(factors), bar)
            reference += converged(study, cls, work, bar)
        r_ref = reference[0]["limit"]
        if not math.isfinite(r_ref):
            why = "; ".join(r["message"] for r in reference if r["message"])
            raise RuntimeError(f"the reference runs of {ref_cls.name} failed: {why}")
        for name, cls in classes.items():
            warm_up(data, cls, work, max(factors), bar)
            for f in factors:
                bar.set_description(f"{name}, dt = {f:g} dt_auto")
                row, trajectories[name, f] = one_run(cls, files.with_run(data, step(f)), work, f)
                row["signed_error"] = row["reciprocal_response"] / r_ref - 1
                row["relative_error"] = abs(row["signed_error"])
                rows.append(row)
                bar.update()
    frames = {
        NAME: pd.DataFrame(rows, columns=CSV_COLUMNS),
        f"{NAME}_reference": pd.DataFrame(reference).drop(columns=["amplitude"]),
        f"{NAME}_twins": twin_table(rows, trajectories, classes, study.tolerance),
    }
    frames[f"{NAME}_orders"] = observed_orders(frames[NAME], r_ref, study.orders)
    frame = frames[NAME]
    frame.attrs.update(reference=r_ref, uncertainty=reference[0]["limit_uncertainty"],
                       left_out=missing)  # fmt: skip
    frame.attrs["versions"] = {r["engine"]: r["engine_version"] for r in rows}
    text = summary_text(study, frames, scene_from_dict(copy.deepcopy(data), NAME), quick)
    frame.attrs["summary"] = text
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    for name, table in frames.items():
        write_table(out / f"{name}.csv", table)
    (out / f"{NAME}_summary.md").write_text(text)
    external = [n for n, c in classes.items() if c.external]
    figure(frame, r_ref, frame.attrs["uncertainty"], out / f"{NAME}.png", external)
    if progress:
        print(text)
    return frames


# --- summary and figure ---------------------------------------------------------------------


def summary_text(study: Study, frames: dict, scene, quick: bool) -> str:
    """Return Markdown: the scene, the reference, per engine order and cost, twins, left out."""
    frame, orders = frames[NAME], frames[f"{NAME}_orders"]
    ref, twins = frames[f"{NAME}_reference"], frames[f"{NAME}_twins"]
    col, drv = scene.column, scene.drive
    r_ref, spread = frame.attrs["reference"], frame.attrs["uncertainty"]
    lines = [
        "# Work and precision across codes", "",
        f"CPU: {cpu_name()}; {'quick' if quick else 'full'} mode; one run per engine and dt "
        "after a warm-up run (wall time of `run_engine`, process start-up included).", "",
        f"Scene: N = {col.n_beads} beads, {drv.kind} drive, {col.contact_law.name}"
        f"{', clipped' if col.clip_attractive else ''}, Omega = {scene.Omega:.3g}, "
        f"Gamma = {scene.Gamma:.3g}, {scene.run.transient_periods:g} transient and "
        f"{scene.run.periods:g} measured periods; "
        f"dt_auto = {files.step_of(study.scene)(1.0):.6g} s.",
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
    versions = frame.attrs.get("versions", {})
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
    lines += ["", "Own limit - reference: the engine's finest steps Richardson-extrapolated "
              "like the reference, relative to it (near 0: the same limit)."]  # fmt: skip
    first = orders[(orders.order - 1).abs() < FIRST_ORDER]
    lines += ["", f"First order ({', '.join(first.engine) or 'none'}): the damping force takes "
              "the half-step velocities, lagging by dt/2, so the schemes are first order in "
              "the damping (second order without it)."]  # fmt: skip
    for o in orders[(orders.order - 1).abs() >= FIRST_ORDER].itertuples():
        sub = frame[(frame.engine == o.engine) & (frame.status == "ok")].sort_values("dt")
        signed = ", ".join(f"{r.signed_error:+.2e} at {r.factor:g}" for r in sub.itertuples())
        lines.append(f"- {o.engine}: not first order over these steps; signed error "
                     f"(R^-1 / reference - 1) by dt / dt_auto: {signed}.")  # fmt: skip
    failed = frame[frame.status != "ok"]
    for r in failed.itertuples():
        lines.append(f"- {r.engine} at {r.factor:g} dt_auto failed: {r.message}")
    lines += ["", f"## Round-off twins (tolerance {study.tolerance:g} relative in R^-1)", ""]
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
    if frame.attrs["left_out"]:
        lines += ["", "## Left out", ""]
        lines += [f"- {e}: {why}" for e, why in frame.attrs["left_out"].items()]
    return "\n".join(lines) + "\n"


def figure(
    frame: pd.DataFrame, reference: float, uncertainty: float, path: Path, external=()
) -> Path:
    """Log-log: error against wall time and against dt, one line per engine.

    The engines named in ``external`` are drawn dashed with open markers, so that a twin
    lying on its native engine stays visible.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import NullFormatter

    fig, (ax, ax_dt) = plt.subplots(1, 2, figsize=(11, 4.5))
    for i, (engine, group) in enumerate(frame[frame.status == "ok"].groupby("engine", sort=False)):
        group = group.sort_values("dt")
        error = np.maximum(group.relative_error.to_numpy(float), 1e-16)
        style = dict(marker="osD^vP*X"[i % 8], ls="-", ms=4, label=engine)
        if engine in external:
            style.update(ls="--", ms=8, mfc="none")
        ax.loglog(group.wall_time_s, error, **style)
        ax_dt.loglog(group.dt, error, **style)
    for a in (ax, ax_dt):
        a.axhline(max(uncertainty / reference, 1e-16), color="0.6", lw=0.8, ls="--",
                  label="reference uncertainty")  # fmt: skip
        a.set_ylabel("relative error of R^-1 (dimensionless)")
        a.grid(True, which="both", alpha=0.3)
        a.legend(fontsize=7)
    ax.set_xlabel("wall time of the run (s)")
    ax.set_title("error against run time", fontsize=10)
    ax_dt.set_xlabel("time step dt (s)")
    ax_dt.xaxis.set_minor_formatter(NullFormatter())
    steps = sorted(frame.dt.unique())
    ax_dt.set_xticks(steps, [f"{dt:.2g}" for dt in steps], fontsize=7)
    ax_dt.set_title("error against time step", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> int:
    """Command line: ``python -m beadcol.harness.studies.workprecision --out DIR [--quick]``."""
    parser = argparse.ArgumentParser(description=(__doc__ or "").split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=Path("results/bench"))
    parser.add_argument("--quick", action="store_true", help="the quick mode's step factors")
    parser.add_argument("--engine", action="append", help="run only this engine (repeatable)")
    args = parser.parse_args(argv)
    run_workprecision(args.out, args.quick, args.engine)
    return 0


if __name__ == "__main__":
    sys.exit(main())

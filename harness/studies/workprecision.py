"""Work and precision across codes: every engine's error of R^-1 against its run time.

``run(settings, out, quick)`` (``beadcol bench --only workprecision``) takes the study from
the package data ``data/studies/workprecision.toml`` (its scenes by name, the engines, the
step factors, the reference) and runs every engine on each scene at dt = factor x dt_auto
through ``beadcol.harness.engines.run_engine``. It writes into ``out`` (every table's first
column is the scene's name):

- ``workprecision.csv``: one row per scene, engine and dt (engine, scheme, factor, dt (s),
  steps, reciprocal_response, relative_error against the scene's converged reference,
  wall_time_s, status, message);
- ``workprecision_reference.csv``: the reference runs and the Richardson limit of every
  engine of beadcol's own in the list;
- ``workprecision_twins.csv``: each external engine against the engine of beadcol's own
  with its scheme at the same dt (relative in R^-1, trajectory in units of A0);
- ``workprecision_orders.csv``: the observed order of each engine (slope of log error
  against log dt);
- ``workprecision.png`` and ``workprecision_summary.md``.

Errors are relative (dimensionless), times in seconds. An engine that cannot run here or
cannot express a scene is left out of it, with the reason printed and in the summary.
"""

from __future__ import annotations

import copy
import math
import sys
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from beadcol.harness.engines import Engine, get, names, run_engine, scene_from_dict
from beadcol.harness.output import write_table
from beadcol.harness.progress import bars_allowed
from beadcol.harness.reader import InputError
from beadcol.harness.studies import files
from beadcol.harness.studies.study import Key, Outcome, modes, positive
from beadcol.harness.studies.workprecision_report import figure, summary_text, verdict

SOURCE = "studies/workprecision.toml"
NAME = "workprecision"
CSV_COLUMNS = ["scene", "engine", "scheme", "factor", "dt", "steps", "reciprocal_response",
               "relative_error", "signed_error", "wall_time_s", "status", "message"]  # fmt: skip


def _reference(table: dict) -> str:
    if len(table["factors"]) < 2 or len(table["orders"]) != len(table["factors"]) - 1:
        return "give n factors and n - 1 orders of the error"
    return ""


KEYS = (
    Key("engines", "list", item="string"),
    Key("scenes", (Key("base", "string"), Key("set", "table", {})), each="name"),
    Key("steps", modes("number")),
    Key("reference", (Key("engine", "string", "native"),
                      Key("factors", "list", item="number", check=positive),
                      Key("orders", "list", item="number")), check=_reference),
    Key("twins", (Key("tolerance", default=1e-9, check=positive),), {"tolerance": 1e-9}),
)  # fmt: skip


@dataclass(frozen=True)
class Study:
    """The study as its settings give it, checked."""

    engines: tuple[str | type[Engine], ...]
    scenes: dict[str, dict]  # name -> scene dict, dt = "auto"
    factors: dict[str, list[float]]
    reference: str
    reference_factors: list[float]
    orders: list[float]
    tolerance: float


def load_study(data: dict) -> Study:
    """Return the study of its checked settings (``data/studies/workprecision.toml``)."""
    scenes = {}
    for name, spec in data["scenes"].items():
        where = f"{SOURCE}: scenes.{name}"
        scene = files.with_settings(files.base_scene(spec["base"], where),
                                    files.settings(spec["set"], where), where)  # fmt: skip
        scene["run"]["dt"] = "auto"
        scene_from_dict(copy.deepcopy(scene), where)  # the settings make a valid scene
        scenes[name] = scene
    if not scenes:
        raise InputError(f"{SOURCE}: scenes: give at least one scene ([scenes.NAME])")
    steps, ref = data["steps"], data["reference"]
    return Study(tuple(data["engines"]), scenes,
                 {m: [float(f) for f in steps[m]] for m in ("full", "quick")},
                 ref["engine"], sorted(float(f) for f in ref["factors"]),
                 [float(p) for p in ref["orders"]], float(data["twins"]["tolerance"]))  # fmt: skip


# --- steps, runs ----------------------------------------------------------------------------


def left_out(engines: Sequence, data: dict) -> tuple[dict[str, type[Engine]], dict[str, str]]:
    """Split the engines into those that run the scene and those left out (name -> reason).

    An engine is left out when it cannot be loaded, cannot run here (``unavailable``),
    cannot express the scene (``lacks``) or does not integrate the discrete column in time.
    A name no engine has (a typo) is refused (InputError).
    """
    scene = scene_from_dict(copy.deepcopy(data), NAME)
    run, out = {}, {}
    for engine in engines:
        label = engine if isinstance(engine, str) else getattr(engine, "name", str(engine))
        if isinstance(engine, str) and engine not in names() and ":" not in engine:
            raise InputError(
                f"{SOURCE}: engines: no engine {engine!r} (known: {', '.join(names())})"
            )
        try:
            cls = get(engine)
        except (InputError, TypeError) as err:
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


def one_run(cls: type[Engine], data: dict, workdir: Path, factor: float,
            scene: str = "") -> tuple[dict, object]:  # fmt: skip
    """Run the scene dict once; return the study's row and the top bead's trajectory (m)."""
    row, trajectory = run_engine(cls, scene_from_dict(copy.deepcopy(data), NAME), workdir)
    out = {"scene": scene, "engine": cls.name, "scheme": row["scheme"], "factor": factor,
           "dt": data["run"]["dt"],
           **{k: row[k] for k in CSV_COLUMNS[5:] if not k.endswith("_error")},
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


def observed_orders(frame: pd.DataFrame, references: dict[str, float], orders: Sequence[float]):
    """Per scene and engine: the observed order and where its own steps extrapolate to.

    ``order``: least-squares slope of log error against log dt; ``order_finest``: that of
    the two finest steps; ``limit_offset``: the engine's own finest steps Richardson-
    extrapolated (``orders``), relative to the scene's reference (0 when it converges to it).
    """
    out = []
    for (scene, engine), group in frame.groupby(["scene", "engine"], sort=False):
        ok = group[(group.status == "ok") & (group.relative_error > 0)].sort_values("dt")
        row = {"scene": scene, "engine": engine, "scheme": ";".join(dict.fromkeys(group.scheme)),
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
            row["limit_offset"] = limit / references[scene] - 1
        out.append(row)
    return pd.DataFrame(out)


TWIN_COLUMNS = ["scene", "engine", "twin", "scheme", "factor", "dt", "reciprocal_response",
                "twin_reciprocal_response", "relative_difference", "trajectory_difference_A0",
                "agree"]  # fmt: skip


def twin_table(rows: list[dict], trajectories: dict, classes: dict, tolerance: float):
    """Each external engine's rows against the engine of beadcol's own with the row's scheme.

    ``trajectories``: (scene, engine, factor) -> the top bead's heights (m).
    """
    own = [name for name, cls in classes.items() if not cls.external]  # the first is the twin
    by_key = {(r["scene"], r["engine"], r["factor"]): r for r in rows if r["status"] == "ok"}
    out = []
    for row in rows:
        if row["engine"] in own or row["status"] != "ok":
            continue
        key = row["scene"], row["factor"]
        twins = [e for e in own if (key[0], e, key[1]) in by_key
                 and by_key[key[0], e, key[1]]["scheme"] == row["scheme"]]  # fmt: skip
        entry = {"scene": row["scene"], "engine": row["engine"], "twin": twins[0] if twins else "",
                 "scheme": row["scheme"], "factor": row["factor"], "dt": row["dt"],
                 "reciprocal_response": row["reciprocal_response"],
                 "twin_reciprocal_response": math.nan, "relative_difference": math.nan,
                 "trajectory_difference_A0": math.nan, "agree": False}  # fmt: skip
        if twins:
            twin = by_key[key[0], twins[0], key[1]]
            entry["twin_reciprocal_response"] = twin["reciprocal_response"]
            diff = abs(row["reciprocal_response"] / twin["reciprocal_response"] - 1)
            entry["relative_difference"] = diff
            z, z_twin = (trajectories.get((key[0], e, key[1])) for e in (row["engine"], twins[0]))
            if z is not None and z_twin is not None and len(z) == len(z_twin):
                entry["trajectory_difference_A0"] = float(
                    np.max(np.abs(np.asarray(z) - np.asarray(z_twin))) / row["amplitude"]
                )
            entry["agree"] = bool(diff <= tolerance)
        out.append(entry)
    return pd.DataFrame(out, columns=TWIN_COLUMNS)


# --- the run --------------------------------------------------------------------------------


def _bar(total: int, enabled: bool):
    from tqdm import tqdm

    disable = not (enabled and bars_allowed())
    return tqdm(total=total, unit="run", disable=disable, file=sys.stderr, leave=False)


def converged(study: Study, scene: str, cls: type[Engine], work: Path, bar) -> list[dict]:
    """Run one engine on a scene at the reference steps; the rows carry its Richardson limit."""
    data = study.scenes[scene]
    step, runs = files.step_of(data), []
    for f in study.reference_factors:
        bar.set_description(f"{scene}: {cls.name} reference, dt = {f:g} dt_auto")
        runs.append(one_run(cls, files.with_run(data, step(f)), work, f, scene)[0])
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


@dataclass
class _Runs:
    """What the runs of the study gathered, over its scenes."""

    rows: list = field(default_factory=list)
    reference: list = field(default_factory=list)
    trajectories: dict = field(default_factory=dict)
    limits: dict = field(default_factory=dict)  # scene -> (R^-1 limit, its uncertainty)


def own_engines(study: Study, classes: dict) -> list[type[Engine]]:
    """Return the engines converged on a scene: the reference, then beadcol's others."""
    ref_cls = get(study.reference)
    return [ref_cls] + [c for n, c in classes.items() if not c.external and n != ref_cls.name]


def run_scene(study: Study, scene: str, classes: dict, factors, work: Path, bar, runs: _Runs):
    """Run the reference, then every engine at every factor, on one scene (into runs)."""
    data, reference = study.scenes[scene], []
    for cls in own_engines(study, classes):
        warm_up(data, cls, work, max(factors), bar)
        reference += converged(study, scene, cls, work, bar)
    r_ref = reference[0]["limit"]
    if not math.isfinite(r_ref):
        why = "; ".join(r["message"] for r in reference if r["message"])
        raise RuntimeError(f"{scene}: the reference runs of {study.reference} failed: {why}")
    runs.reference += reference
    runs.limits[scene] = r_ref, reference[0]["limit_uncertainty"]
    step = files.step_of(data)
    for name, cls in classes.items():
        warm_up(data, cls, work, max(factors), bar)
        for f in factors:
            bar.set_description(f"{scene}: {name}, dt = {f:g} dt_auto")
            row, z = one_run(cls, files.with_run(data, step(f)), work, f, scene)
            runs.trajectories[scene, name, f] = z
            row["signed_error"] = row["reciprocal_response"] / r_ref - 1
            row["relative_error"] = abs(row["signed_error"])
            runs.rows.append(row)
            bar.update()


def run(
    settings: dict, out: Path, quick: bool = False, engines: Sequence | None = None,
    progress: bool = True,
) -> Outcome:  # fmt: skip
    """Run the study; write the CSVs, figure and summary into out (see the module).

    ``engines``: names or Engine classes in place of the settings' list. The outcome's
    tables are by file name; ``tables["workprecision"].attrs`` holds the summary, per scene
    the reference (``reference``, ``uncertainty``: scene -> R^-1) and the engines left out
    (``left_out``: scene -> {name: reason}). RuntimeError when the reference engine cannot
    run or its runs fail.
    """
    study = load_study(settings)
    ref_cls = get(study.reference)
    if ref_cls.unavailable():
        raise RuntimeError(f"the study needs {study.reference}: {ref_cls.unavailable()}")
    chosen = study.engines if engines is None else engines
    split = {name: left_out(chosen, data) for name, data in study.scenes.items()}
    for scene, (_, missing) in split.items():
        for engine, why in missing.items():
            print(f"work-precision study, {scene}: leaving out {engine}: {why}", file=sys.stderr)
    factors = study.factors["quick" if quick else "full"]
    total = sum(len(classes) * (len(factors) + 1) + len(own_engines(study, classes))
                * (len(study.reference_factors) + 1) for classes, _ in split.values())  # fmt: skip
    runs, everyone = _Runs(), {}
    with tempfile.TemporaryDirectory(prefix="beadcol_wp_") as tmp, _bar(total, progress) as bar:
        for scene, (classes, _) in split.items():
            run_scene(study, scene, classes, factors, Path(tmp), bar, runs)
            everyone.update(classes)
    references = {scene: limit for scene, (limit, _) in runs.limits.items()}
    frames = {
        NAME: pd.DataFrame(runs.rows, columns=CSV_COLUMNS),
        f"{NAME}_reference": pd.DataFrame(runs.reference).drop(columns=["amplitude"]),
        f"{NAME}_twins": twin_table(runs.rows, runs.trajectories, everyone, study.tolerance),
    }
    frames[f"{NAME}_orders"] = observed_orders(frames[NAME], references, study.orders)
    frame = frames[NAME]
    frame.attrs.update(reference=references, left_out={s: m for s, (_, m) in split.items()},
                       uncertainty={s: u for s, (_, u) in runs.limits.items()},
                       versions={r["engine"]: r["engine_version"] for r in runs.rows})  # fmt: skip
    scenes = {name: scene_from_dict(copy.deepcopy(d), NAME) for name, d in study.scenes.items()}
    text = summary_text(study, frames, scenes, quick)
    frame.attrs["summary"] = text
    out.mkdir(parents=True, exist_ok=True)
    for name, table in frames.items():
        write_table(out / f"{name}.csv", table)
    (out / f"{NAME}_summary.md").write_text(text)
    external = [n for n, c in everyone.items() if c.external]
    twins = frames[f"{NAME}_twins"]
    figures = [figure(frame, twins, out / f"{NAME}.png", external, study.tolerance)]
    if progress:
        print(text)
    passed, line = verdict(twins, study.tolerance)
    left = sum(len(m) for _, m in split.values())
    summary = (f"{NAME}: {len(everyone)} engines on {len(scenes)} scenes; {line}; {left} "
               "engine-scene pairs left out")  # fmt: skip
    return Outcome(frames, figures, summary, passed)

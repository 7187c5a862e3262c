"""Work and precision across codes: every engine's error of R^-1 against its run time.

``run(settings, out, quick)`` (``beadcol bench --only workprecision``) takes the study from
the package data ``data/studies/workprecision.toml`` (one scene, the engines, the step
factors, the reference) and runs every engine on the scene at dt = factor x dt_auto through
``beadcol.harness.engines.run_engine``. It writes into ``out``:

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

import copy
import math
import sys
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from beadcol.harness.engines import Engine, get, names, run_engine, scene_from_dict
from beadcol.harness.output import write_table
from beadcol.harness.progress import bars_allowed
from beadcol.harness.reader import InputError
from beadcol.harness.studies import files
from beadcol.harness.studies.study import Key, Outcome, modes, positive
from beadcol.harness.studies.workprecision_report import figure, summary_text

SOURCE = "studies/workprecision.toml"
NAME = "workprecision"
CSV_COLUMNS = ["engine", "scheme", "factor", "dt", "steps", "reciprocal_response",
               "relative_error", "signed_error", "wall_time_s", "status", "message"]  # fmt: skip


def _reference(table: dict) -> str:
    if len(table["factors"]) < 2 or len(table["orders"]) != len(table["factors"]) - 1:
        return "give n factors and n - 1 orders of the error"
    return ""


KEYS = (
    Key("engines", "list", item="string"),
    Key("scene", (Key("base", "string"), Key("set", "table", {}))),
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
    scene: dict
    factors: dict[str, list[float]]
    reference: str
    reference_factors: list[float]
    orders: list[float]
    tolerance: float


def load_study(data: dict) -> Study:
    """Return the study of its checked settings (``data/studies/workprecision.toml``)."""
    spec = data["scene"]
    where = f"{SOURCE}: scene"
    scene = files.with_settings(files.base_scene(spec["base"], where),
                                files.settings(spec["set"], where), where)  # fmt: skip
    scene["run"]["dt"] = "auto"
    steps, ref = data["steps"], data["reference"]
    study = Study(tuple(data["engines"]), scene,
                  {m: [float(f) for f in steps[m]] for m in ("full", "quick")},
                  ref["engine"], sorted(float(f) for f in ref["factors"]),
                  [float(p) for p in ref["orders"]], float(data["twins"]["tolerance"]))  # fmt: skip
    scene_from_dict(copy.deepcopy(scene), SOURCE)  # the settings make a valid scene
    return study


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


def run(
    settings: dict, out: Path, quick: bool = False, engines: Sequence | None = None,
    progress: bool = True,
) -> Outcome:  # fmt: skip
    """Run the study; write the CSVs, figure and summary into out (see the module).

    ``engines``: names or Engine classes in place of the settings' list. The outcome's
    tables are by file name; ``tables["workprecision"].attrs`` holds the summary, the
    reference (``reference``, ``uncertainty``) and the engines left out (``left_out``:
    name -> reason). RuntimeError when the reference engine cannot run or its runs fail.
    """
    study = load_study(settings)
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
    out.mkdir(parents=True, exist_ok=True)
    for name, table in frames.items():
        write_table(out / f"{name}.csv", table)
    (out / f"{NAME}_summary.md").write_text(text)
    external = [n for n, c in classes.items() if c.external]
    figures = [figure(frame, r_ref, frame.attrs["uncertainty"], out / f"{NAME}.png", external)]
    if progress:
        print(text)
    twins = frames[f"{NAME}_twins"]
    paired = twins[twins.twin != ""]
    agree = int(paired.agree.sum())
    summary = (f"{NAME}: {len(classes)} engines; {agree} of {len(paired)} twin runs agree to "
               f"{study.tolerance:g}; {len(missing)} engines left out")  # fmt: skip
    return Outcome(frames, figures, summary, agree == len(paired))

"""Estimates study: how close each native scheme's error estimate is to its true error.

``run(settings, out, quick)`` (``beadcol bench --only estimates``) takes the settings of
``data/studies/estimates.toml``. Every scene runs
on every scheme (native, native-predictor, native-richardson) at the automatic step and at
each tolerance; each row's true error is measured against the converged value of its own
run (``converged``). The figure campaigns are swept side by side for their wall time. It
writes into ``out``:

- ``estimates.csv``: per row, the scene, scheme, tolerance, R^-1, dt (s), run time (s),
  error_estimate and error_transient (relative), the converged value and its uncertainty,
  the true error, the ratio estimate / true error, resolved, within (ratio >= 1) and
  honest (ratio within [1, ratio_band]);
- ``estimates_summary.csv``: per scheme, the resolved rows, the ratio's range, the
  fractions within and honest;
- ``estimates_cost.csv``: per campaign, its rows, failed and unsteady rows, wall time (s);
- ``estimates.png``: estimate against true error, log-log, with the band.
"""

from __future__ import annotations

import copy
import math
import shutil
import time
from pathlib import Path

import numpy as np
import pandas as pd

from beadcol.harness import shipped
from beadcol.harness.campaigns.campaign import load_campaign
from beadcol.harness.campaigns.sweep import sweep
from beadcol.harness.engines import run_engine, scene_from_dict
from beadcol.harness.engines.tolerance import EPS
from beadcol.harness.output import write_table
from beadcol.harness.report.plotting import pyplot, save, verdict_title
from beadcol.harness.scene import apply_setting
from beadcol.harness.studies import files
from beadcol.harness.studies.study import Key, Outcome, positive
from beadcol.reference_solver.solver import Run, simulate, time_step

NAME = "estimates"
CAMPAIGN = (Key("label", "string"), Key("campaign", "string"), Key("set", "table", {}))
KEYS = (
    Key("schemes", "list", item="string"), Key("tolerances", "list", item="number"),
    Key("reference_factors", "list", item="number", check=positive),
    Key("ratio_band", check=positive), Key("resolved", check=positive),
    Key("scene", (Key("name", "string"), Key("base", "string"), Key("contact", "table", None),
                  Key("set", "table", {})), each="item"),
    Key("cost", (Key("workers", "integer"), Key("campaigns", CAMPAIGN, each="item"))),
    Key("quick", (Key("scenes", "integer"), Key("every", "integer"))),
)  # fmt: skip


def scenes(spec: dict, quick: bool) -> list[tuple[str, dict]]:
    """Return the study's scenes as (name, scene dict): base, contact replaced, settings."""
    out = []
    for i, entry in enumerate(spec["scene"][: spec["quick"]["scenes"] if quick else None]):
        where = f"studies/{NAME}.toml: scene[{i}]"
        data = files.base_scene(entry["base"], where)
        if entry.get("contact") is not None:
            data["contact"] = dict(entry["contact"])
        data = files.with_settings(data, files.settings(entry.get("set", {}), where), where)
        out.append((entry["name"], data))
    return out


def converged(data: dict, row: dict, factors: list[float]) -> tuple[float, float]:
    """Return R_conv of a row's own run and its relative uncertainty.

    native-predictor (second order) at factors x dt_auto (three, each half the last) over
    the row's ramp, transient and window: two Richardson levels (p = 2, then p = 3);
    the uncertainty is the difference of the last level from the first's finer value.
    """
    sc = scene_from_dict(copy.deepcopy(data))
    col, drv = sc.column, sc.drive
    drv = type(drv)(**{**drv.__dict__, "ramp_periods": row["ramp_periods"]})
    per_period = time_step(col, drv, Run())[2]
    values = []
    for f in factors:
        dt = drv.period / (2 * max(1, round(per_period / f / 2)))
        run = Run(transient_periods=row["transient_periods"], periods=row["periods"], dt=dt,
                  window=sc.run.window, separation=False)  # fmt: skip
        values.append(simulate(col, drv, run, motion="predictor").reciprocal_response)
    r1, r2, r3 = values
    e1, e2 = r2 + (r2 - r1) / 3, r3 + (r3 - r2) / 3
    value = e2 + (e2 - e1) / 7
    return value, abs(value - e2) / abs(value)


def _rows(spec: dict, quick: bool, out: Path) -> pd.DataFrame:
    table, cache = [], {}
    for name, data in scenes(spec, quick):
        for tol in [None, *spec["tolerances"]]:
            scene = copy.deepcopy(data)
            if tol is not None:
                apply_setting(scene, "run.tolerance", tol, NAME)
            for engine in spec["schemes"]:
                row = run_engine(engine, scene_from_dict(copy.deepcopy(scene)), out).row
                if row["status"] == "failed":
                    table.append(
                        {
                            "scene": name,
                            "engine": engine,
                            "tolerance": tol,
                            "status": row["status"],
                            "message": row["message"],
                        }
                    )
                    continue
                key = (name, row["ramp_periods"], row["transient_periods"], row["periods"])
                if key not in cache:
                    cache[key] = converged(data, row, spec["reference_factors"])
                ref, uncertainty = cache[key]
                true = abs(row["reciprocal_response"] / ref - 1)
                estimate = float(row["error_estimate"])
                floor = EPS * row["top_height"] * max(ref, 1) / row["amplitude"]
                resolved = true >= spec["resolved"] * max(uncertainty, floor)
                table.append({
                    "scene": name, "engine": engine, "scheme": row["scheme"], "tolerance": tol,
                    "status": row["status"], "reciprocal_response": row["reciprocal_response"],
                    "dt": row["dt"], "steps": row["steps"], "run_time_s": row["wall_time_s"],
                    "transient_periods": row["transient_periods"],
                    "error_estimate": estimate, "error_transient": row["error_transient"],
                    "converged": ref, "converged_uncertainty": uncertainty,
                    "true_error": true, "ratio": estimate / true if true > 0 else math.inf,
                    "resolved": resolved, "message": row["message"],
                })  # fmt: skip
    frame = pd.DataFrame(table)
    frame["resolved"] = frame.resolved.fillna(False).astype(bool)
    band = spec["ratio_band"]
    frame["within"] = frame.ratio >= 1
    frame["honest"] = frame.within & (frame.ratio <= band)
    return frame


def _summary(frame: pd.DataFrame, band: float) -> pd.DataFrame:
    out = []
    for engine, group in frame.groupby("engine", sort=False):
        ok = group[group.resolved]
        out.append({
            "engine": engine, "rows": len(group), "resolved": len(ok),
            "ratio_min": float(ok.ratio.min()), "ratio_max": float(ok.ratio.max()),
            "ratio_median": float(ok.ratio.median()), "ratio_band": band,
            "within_fraction": float(ok.within.mean()),
            "honest_fraction": float(ok.honest.mean()),
            "verdict": "PASS" if len(ok) and bool(ok.honest.all()) else "FAIL",
        })  # fmt: skip
    return pd.DataFrame(out)


def _cost(spec: dict, quick: bool, out: Path) -> pd.DataFrame:
    """Sweep the figure campaigns one after the other (fresh folders); wall time of each."""
    cost = spec["cost"]
    rows = []
    for entry in cost["campaigns"]:
        campaign = load_campaign(shipped.locate("campaign", entry["campaign"])[0])
        for key, value in entry.get("set", {}).items():
            for case in campaign.cases:
                apply_setting(case.scene, key, value, NAME)
        if quick:  # every n-th value of the last axis
            axis, values = campaign.axes[-1]
            keep = {repr(v) for v in values[:: spec["quick"]["every"]]}
            campaign.cases = [c for c in campaign.cases if _value(c.scene, axis) in keep]
        folder = out / f"{NAME}_{len(rows)}"
        if folder.exists():
            shutil.rmtree(folder)
        start = time.perf_counter()
        done = sweep(campaign, folder, cost["workers"], progress=False)
        rows.append({
            "campaign": entry["label"], "cases": len(done),
            "failed": sum(r["status"] == "failed" for r in done),
            "unsteady": sum(r["status"] == "unsteady" for r in done),
            "wall_time_s": time.perf_counter() - start, "workers": cost["workers"],
        })  # fmt: skip
    return pd.DataFrame(rows)


def _value(scene: dict, key: str) -> str:
    section, _, name = key.partition(".")
    return repr(scene.get(section, {}).get(name))


def run(settings: dict, out: Path, quick: bool = False) -> Outcome:
    """Run the study; write estimates.csv, estimates_summary.csv, estimates_cost.csv, .png."""
    out.mkdir(parents=True, exist_ok=True)
    frame = _rows(settings, quick, out)
    summary = _summary(frame, settings["ratio_band"])
    cost = _cost(settings, quick, out)
    write_table(out / f"{NAME}.csv", frame)
    write_table(out / f"{NAME}_summary.csv", summary)
    write_table(out / f"{NAME}_cost.csv", cost)
    figures = [figure(frame, settings["ratio_band"], out / f"{NAME}.png")]
    passed = bool(len(summary)) and bool((summary.verdict == "PASS").all())
    line = "; ".join(f"{r.engine} {r.verdict}" for r in summary.itertuples())
    return Outcome({"estimates": frame, "summary": summary, "cost": cost}, figures,
                   f"{NAME}: error estimates within [1, {settings['ratio_band']:g}] x the true "
                   f"error: {line}", passed)  # fmt: skip


def figure(frame: pd.DataFrame, band: float, path: Path) -> Path:
    """Log-log: each row's error estimate against its true error, with the band [1, band].

    The title says the verdict: whether every resolved row of every scheme is in the band.
    """
    plt = pyplot()
    ok = frame[frame.status != "failed"]
    resolved = ok[ok.resolved]
    fig, ax = plt.subplots(figsize=(6, 5.2), layout="constrained")
    for (engine, group), marker in zip(ok.groupby("engine", sort=False), "os^v", strict=False):
        good = group[group.resolved]
        ax.loglog(good.true_error, good.error_estimate, marker, ms=5, label=engine)
        rest = group[~group.resolved]
        if len(rest):
            ax.loglog(np.maximum(rest.true_error, 1e-17), rest.error_estimate, marker, ms=5,
                      mfc="none", color="0.5")  # fmt: skip
    lo = max(1e-15, float(np.nanmin(resolved.true_error)) / 3) if len(resolved) else 1e-15
    hi = float(np.nanmax(ok.error_estimate)) * 3
    x = np.array([lo, hi])
    ax.loglog(x, x, "k-", lw=0.8, label="estimate = true error")
    ax.fill_between(x, x, x * band, color="0.85", label=f"honest: 1 to {band:g} x the true error")
    ax.set_xlabel("true relative error of R^-1 (against its run converged, dimensionless)")
    ax.set_ylabel("error_estimate (relative, dimensionless)")
    honest = bool(len(resolved)) and bool(resolved.honest.all())
    lo_r, hi_r = (resolved.ratio.min(), resolved.ratio.max()) if len(resolved) else (0, 0)
    verdict_title(fig, f"{'PASS' if honest else 'FAIL'}: {len(resolved)} resolved rows, "
                  f"estimate / true error {lo_r:.2g} to {hi_r:.2g}", not honest)  # fmt: skip
    ax.set_title("open markers: not resolved (true error near round-off)", fontsize=9)
    ax.legend(fontsize=8, loc="upper left")
    return save(plt, fig, path)

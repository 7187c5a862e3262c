"""Estimates study: how honest the rows' error estimates are, and what a tolerance saves.

``run_estimates(out_dir, quick)`` reads ``data/studies/estimates.toml``: a campaign that
states ``run.tolerance`` and its baseline at the automatic step. It sweeps both (the same
cases and workers, wall time of each) and compares every time-domain row of the first with
its converged value: the Richardson limit (p = 2) of native-predictor at the study's
``reference_factors`` x dt_auto, over the scene's full run (``converged``). It writes into
``out_dir``:

- ``estimates.csv``: per row, R^-1, dt (s), error_estimate and error_step (relative), the
  measured relative error against the converged value, their ratio, within (the measured
  error at most the estimate) and honest (the ratio within the band);
- ``estimates_summary.csv``: rows, the fraction within their estimate and honest, the
  worst ratios, the wall time (s) of each campaign and their ratio;
- ``estimates.png``: estimate against measured error, log-log, with the band.
"""

from __future__ import annotations

import copy
import math
import shutil
import time
from pathlib import Path

import numpy as np
import pandas as pd

from beadcol import shipped
from beadcol.campaigns.campaign import load_campaign
from beadcol.campaigns.sweep import sweep
from beadcol.engines import get, scene_from_dict
from beadcol.model.solver import Run, simulate, time_step
from beadcol.studies import files
from beadcol.tables import write_table

NAME = "estimates"


def _campaign(name: str, every: int | None):
    campaign = load_campaign(shipped.locate("campaign", name)[0])
    if every:  # quick: every n-th value of the last axis
        key, values = campaign.axes[-1]
        keep = {repr(v) for v in values[::every]}
        campaign.cases = [c for c in campaign.cases if _value(c.scene, key) in keep]
    return campaign


def _value(scene: dict, key: str) -> str:
    section, _, name = key.partition(".")
    return repr(scene.get(section, {}).get(name))


def converged(scene: dict, row: dict, factors: list[float]) -> float:
    """Return the Richardson limit (p = 2) of native-predictor at factors x dt_auto.

    At the scene's own ramp, transient and window, or the row's transient where a tolerance
    run lengthened it (from the row's steps and dt): a run the tolerance shortened is
    compared with the scene's full run.
    """
    sc = scene_from_dict(copy.deepcopy(scene))
    col, drv = sc.column, sc.drive
    per_period = time_step(col, drv, Run())[2]
    spp = drv.period / row["dt"]
    n_win = 2 * max(1, round(sc.run.periods * spp / 2))
    transient = max(sc.run.transient_periods, (row["steps"] - n_win) / spp)
    values = []
    for f in factors:
        dt = drv.period / (2 * max(1, round(per_period / f / 2)))
        run = Run(transient_periods=transient, periods=sc.run.periods, dt=dt,
                  window=sc.run.window, separation=False)  # fmt: skip
        values.append((dt, simulate(col, drv, run, motion="predictor").reciprocal_response))
    (h1, r1), (h2, r2) = values
    return r2 + (r2 - r1) / ((h1 / h2) ** 2 - 1)


def run_estimates(out_dir: str | Path, quick: bool = False) -> dict[str, pd.DataFrame]:
    """Run the study; write estimates.csv, estimates_summary.csv and estimates.png."""
    spec = files.read(NAME)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    every = spec["quick"]["every"] if quick else None
    timed = {}
    rows = {}
    for which in ("baseline", "campaign"):
        campaign = _campaign(spec[which], every)
        folder = out / f"{NAME}_{campaign.name}"
        if folder.exists():  # a fresh sweep: the wall time is the study's point
            shutil.rmtree(folder)
        start = time.perf_counter()
        rows[which] = sweep(campaign, folder, spec["workers"], progress=False)
        timed[which] = time.perf_counter() - start
        if which == "campaign":
            scenes = {c.key: c.scene for c in campaign.cases}
            keys = [c.key for c in campaign.cases]
    table = []
    for key, row in zip(keys, rows["campaign"], strict=True):
        if not get(row["engine"]).time_domain or row["status"] != "ok":
            continue
        ref = converged(scenes[key], row, spec["reference_factors"])
        measured = abs(row["reciprocal_response"] / ref - 1)
        estimate = float(row["error_estimate"])
        table.append({
            "engine": row["engine"], "Omega": row["Omega"], "b": row["b"], "dt": row["dt"],
            "steps": row["steps"], "reciprocal_response": row["reciprocal_response"],
            "converged": ref, "error_estimate": estimate, "error_step": row["error_step"],
            "error_window": row["error_window"], "measured_error": measured,
            "ratio": estimate / measured if measured > 0 else math.inf,
            "within": measured <= estimate,
        })  # fmt: skip
    frame = pd.DataFrame(table)
    band = spec["ratio_band"]
    frame["honest"] = (frame.ratio <= band) & (frame.ratio >= 1 / band)
    failed = {w: sum(r["status"] != "ok" for r in rows[w]) for w in rows}
    summary = pd.DataFrame([{
        "rows": len(frame), "within_estimate": float(frame.within.mean()),
        "honest_fraction": float(frame.honest.mean()), "ratio_band": band,
        "ratio_min": float(frame.ratio.min()), "ratio_median": float(frame.ratio.median()),
        "ratio_max": float(frame.ratio.max()),
        "worst_measured_error": float(frame.measured_error.max()),
        "tolerance_campaign": spec["campaign"], "baseline_campaign": spec["baseline"],
        "tolerance_wall_time_s": timed["campaign"], "baseline_wall_time_s": timed["baseline"],
        "wall_time_ratio": timed["baseline"] / timed["campaign"],
        "tolerance_failed_rows": failed["campaign"], "baseline_failed_rows": failed["baseline"],
        "workers": spec["workers"],
    }])  # fmt: skip
    write_table(out / f"{NAME}.csv", frame)
    write_table(out / f"{NAME}_summary.csv", summary)
    figure(frame, band, out / f"{NAME}.png")
    return {"estimates": frame, "summary": summary}


def figure(frame: pd.DataFrame, band: float, path: Path) -> Path:
    """Log-log: each row's error estimate against its measured error, with the band."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 5))
    for engine, group in frame.groupby("engine"):
        ax.loglog(np.maximum(group.measured_error, 1e-16), group.error_estimate, "o",
                  ms=4, label=engine)  # fmt: skip
    lo = max(1e-12, float(np.nanmin(frame.measured_error.replace(0, np.nan))) / 3)
    hi = float(np.nanmax(frame.error_estimate)) * 3
    x = np.array([lo, hi])
    ax.loglog(x, x, "k-", lw=0.8, label="estimate = measured")
    ax.fill_between(x, x / band, x * band, color="0.85", label=f"within a factor {band:g}")
    ax.set_xlabel("measured relative error of R^-1 (against converged, dimensionless)")
    ax.set_ylabel("error_estimate (relative, dimensionless)")
    ax.set_title("Honesty of the rows' error estimates", fontsize=10)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path

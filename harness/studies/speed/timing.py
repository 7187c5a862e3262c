"""Timing the speed study's engines: one run, the best of several, every code on one scene.

Times in seconds; ``timed`` keeps the fastest of an engine's repeated runs (its
``[timing]`` table), ``measure`` times one with the engine's ``time_run`` or through
``run_engine``.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pandas as pd

from beadcol.harness.engines import get, run_engine
from beadcol.harness.scene import Scene
from beadcol.harness.studies import files
from beadcol.harness.studies.speed.setup import (
    SOURCE,
    SpeedStudy,
    exact_steps,
    speed_scene,
    steps_for,
)
from beadcol.reference_solver.linear import top_response
from beadcol.reference_solver.solver import schedule

MAX_RUNS = 1000  # of one timing repeated until its min_seconds are spent


def _through_engine(engine: str, scene: Scene, workdir: Path) -> dict:
    """Time one run through ``run_engine``: its row's wall time, this thread's CPU time."""
    cpu = time.thread_time()
    row, trajectory = run_engine(engine, scene, workdir)
    cpu = time.thread_time() - cpu
    if row["status"] != "ok":
        raise RuntimeError(f"{engine}: {row['message']}")
    z_top = float(trajectory[-1]) if trajectory is not None else math.nan
    return {"seconds": row["wall_time_s"], "cpu_seconds": cpu, "steps": row["steps"],
            "dt": row["dt"], "z_top": z_top}  # fmt: skip


def measure(study: SpeedStudy, engine: str, scene: Scene, workdir: Path, options=None) -> dict:
    """Time one run of the engine: with its timing function, else through ``run_engine``."""
    function = study.timers.get(engine)
    if function is None:
        return _through_engine(engine, scene, workdir)
    return function(scene, workdir, **(options or {}))


def timed(
    study: SpeedStudy, engine: str, scene: Scene, workdir: Path, quick: bool, options=None
) -> dict:
    """Return the fastest of the engine's repeated timings of the scene (see the data file)."""
    spec = study.timing(engine)
    runs = spec.get("best_of", 1)
    if not quick and scene.column.n_beads <= spec.get("full_best_of_max_beads", math.inf):
        runs = spec.get("full_best_of", runs)
    min_seconds = spec.get("min_seconds", 0.0)
    best, total, count = None, 0.0, 0
    while count < runs or (total < min_seconds and count < MAX_RUNS):
        result = measure(study, engine, scene, Path(workdir) / f"r{count}", options)
        if best is None or result["seconds"] < best["seconds"]:
            best = result
        total, count = total + result["seconds"], count + 1
    return best


def warm_up(study: SpeedStudy, workdir: Path) -> None:
    """Run every engine once on small scenes before anything is timed (numba compiles)."""
    n = min(study.sizes(True))
    for damping in study.dampings:
        scene = speed_scene(study, n, damping, 64)
        for engine in study.engines:
            measure(study, engine, scene, workdir / f"warm_{engine}_{damping}")
            run_engine(engine, scene, workdir / f"warm_{engine}_{damping}")


def codes_table(study: SpeedStudy, workdir: Path, quick: bool, progress: bool):
    """Return (table, left out): every engine of ``[codes]`` on one scene, at each N.

    Each engine is timed by its timing function (its own step loop: native's sweeps,
    LAMMPS' run command, LIGGGHTS' loop time, Yade's and KRATOS' timing of their loop), else
    through ``run_engine``. A code that lacks the shared scene runs its own (``[codes.own]``:
    the same N and steps, another base). Columns: n_beads, engine, label, scene (the base
    scene's name), steps, dt, ns_per_bead_step,
    us_per_step, fixed_seconds (the whole run through its process minus the loop, where the
    timing gives it), version. ``left out``: "engine: why" for engines that cannot run here
    or cannot express the scene.
    """
    spec = study.data["codes"]
    where = f"{SOURCE}: codes"
    shared = study.data["scene"].get("set", {})
    scenes = {None: (spec["base"], files.base_scene(spec["base"], where),
                     files.settings(shared | spec.get("set", {}), where))}  # fmt: skip
    for engine, own in spec.get("own", {}).items():  # a code that lacks the shared scene
        at = f"{where}: own.{engine}"
        scenes[engine] = (own["base"], files.base_scene(own["base"], at),
                          files.settings(shared | own.get("set", {}), at))  # fmt: skip

    def scene(engine: str, n: int | None = None, steps: int | None = None) -> Scene:
        _, base, settings = scenes.get(engine, scenes[None])
        data = files.with_settings(base, settings | ({"column.n_beads": n} if n else {}), where)
        return exact_steps(data, steps or steps_for(study, n, quick, spec["steps"]))

    sizes = spec["sizes"]["quick" if quick else "full"]
    rows, left = [], []
    for engine in spec["engines"]:
        cls = get(engine)
        why = cls.unavailable() or cls.lacks(scene(engine, sizes[0]))
        if why:
            left.append(f"{engine}: {why}")
            continue
        measure(study, engine, scene(engine, steps=64), workdir / f"warm_{engine}")
        for n in sizes:
            at = scene(engine, n)
            r = timed(study, engine, at, workdir / f"{engine}_N{n}", quick)
            steps = r["steps"]
            process = r.get("compare", {}).get("process", math.nan)
            rows.append({"n_beads": n, "engine": engine, "label": study.label(engine),
                         "scene": scenes.get(engine, scenes[None])[0],
                         "steps": steps, "dt": r["dt"],
                         "ns_per_bead_step": 1e9 * r["seconds"] / (n * steps),
                         "us_per_step": 1e6 * r["seconds"] / steps,
                         "fixed_seconds": process - r["seconds"],
                         "version": cls.version()})  # fmt: skip
            if progress:
                print(
                    f"codes: {engine:>9} N = {n:>5}, {steps} steps: "
                    f"{rows[-1]['ns_per_bead_step']:8.3g} ns per bead-step"
                )
    return pd.DataFrame(rows), left


def time_top_response(study: SpeedStudy, n_beads: int) -> float:
    """Return the best seconds of one top_response call over the data file's Omega range."""
    spec = study.data["linear_cost"]
    scene = speed_scene(study, n_beads, spec["damping"], 2)
    column = scene.column
    lo, hi = spec["Omega"]
    omega = np.linspace(lo, hi, spec["frequencies"]) / column.time_scale
    top_response(column, scene.drive.kind, omega[:2])
    best = math.inf
    for _ in range(spec["best_of"]):
        start = time.perf_counter()
        h = top_response(column, scene.drive.kind, omega)
        best = min(best, time.perf_counter() - start)
    if not np.all(np.isfinite(h)):
        raise RuntimeError(f"top_response at N = {n_beads} is not finite")
    return best


def linear_table(study: SpeedStudy, quick: bool) -> pd.DataFrame:
    """Return the cost of the discrete linear response at each size of the mode."""
    spec = study.data["linear_cost"]
    rows = []
    for n in spec["quick_sizes"] if quick else spec["sizes"]:
        seconds = time_top_response(study, n)
        rows.append(
            {
                "n_beads": n,
                "n_frequencies": spec["frequencies"],
                "seconds": seconds,
                "ns_per_bead_frequency": 1e9 * seconds / (n * spec["frequencies"]),
            }
        )
    return pd.DataFrame(rows)


def speed_row(
    study: SpeedStudy, n: int, damping: str, steps: int, dt: float, results: dict
) -> dict:  # fmt: skip
    """Return the speed table's row from the timings ``results[(engine, variant or '')]``."""
    ref = study.reference
    own = results[ref, ""]
    row = {"n_beads": n, "damping": damping, "steps": steps, "dt": dt}
    series = []
    for engine in study.engines:
        series.append((engine, "", f"{engine}"))
        series += [(engine, v.name, f"{engine}_{v.name}") for v in study.variants_of(engine, True)]
    for engine, variant, name in series:
        row[f"{name}_seconds"] = results[engine, variant]["seconds"]
    for engine, variant, name in series:
        row[f"{name}_ns_per_bead_step"] = 1e9 * results[engine, variant]["seconds"] / (n * steps)
    for engine in study.externals:
        row[f"ratio_{engine}_over_{ref}"] = results[engine, ""]["seconds"] / own["seconds"]
    for v in study.variants:
        if v.compare and not v.smallest_only:
            row[f"ratio_{v.name}_over_{ref}"] = (
                results[v.engine, v.name]["seconds"] / own["seconds"]
            )
    for engine in study.engines:
        for key, seconds in results[engine, ""].get("compare", {}).items():
            row[f"ratio_{key}_over_{ref}"] = seconds / own["seconds"]
    for engine in study.engines:
        row[f"{engine}_cpu_seconds"] = results[engine, ""]["cpu_seconds"]
    for engine, name in {e: f"ratio_cpu_{e}_over_{ref}" for e in study.externals}.items():
        row[name] = results[engine, ""]["cpu_seconds"] / own["cpu_seconds"]
    for engine in study.engines:
        row.update(results[engine, ""].get("columns", {}))
    for engine, name in {e: f"top_z_difference_{e}_m" for e in study.externals}.items():
        row[name] = own["z_top"] - results[engine, ""]["z_top"]
    return row


def speed_tables(study: SpeedStudy, workdir: Path, quick: bool, progress: bool):
    """Return (speed table, breakdown tables by engine): the engines on identical scenes."""
    versions = {f"{e}_version": get(e).version() for e in study.externals}
    sizes = study.sizes(quick)
    rows = []
    breakdown: dict[str, list[dict]] = {e: [] for e in study.engines}
    order = (*study.externals, study.reference)  # the reference last, as it was measured
    for n in sizes:
        steps = steps_for(study, n, quick)
        for damping in study.dampings:
            scene = speed_scene(study, n, damping, steps)
            dt = schedule(scene.column, scene.drive, scene.run)[0]
            base = workdir / f"N{n}_{damping}"
            results = {}
            for engine in order:
                results[engine, ""] = timed(study, engine, scene, base / engine, quick)
                for v in study.variants_of(engine):
                    if v.smallest_only and n != min(sizes):
                        continue
                    at = speed_scene(study, n, damping, steps, v.settings) if v.settings else scene
                    where = base / f"{engine}_{v.name}"
                    results[engine, v.name] = timed(study, engine, at, where, quick, v.options)
            for (engine, variant), r in results.items():
                if r["steps"] != steps or r["dt"] != dt:
                    raise RuntimeError(
                        f"{engine} {variant or 'run'} ran {r['steps']} steps at {r['dt']}"
                    )
                if "breakdown" in r:
                    breakdown[engine].append(
                        {"n_beads": n, "damping": damping,
                         "variant": variant or study.run_name(engine), "steps": steps,
                         "seconds": r["seconds"]}
                        | r["breakdown"]
                        | {"cpu_seconds": r["cpu_seconds"], "z_top": r["z_top"], "dt": r["dt"]}
                    )  # fmt: skip
            row = speed_row(study, n, damping, steps, dt, results) | versions
            rows.append(row)
            if progress:
                ns = [row[c] for c in row if c.endswith("_ns_per_bead_step")]
                ratios = [row[f"ratio_{e}_over_{study.reference}"] for e in study.externals]
                print(
                    f"{n:>7} {damping:>12} {steps:>7} "
                    + " ".join(f"{x:>10.3g}" for x in ns)
                    + " "
                    + " ".join(f"{x:>7.0f}" for x in ratios),
                    flush=True,
                )
    tables = {e: pd.DataFrame(b) for e, b in breakdown.items() if b}
    return pd.DataFrame(rows), tables

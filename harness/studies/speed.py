"""Speed: the study's engines on identical scenes (same N, steps and dt), one core.

``run_speed(out_dir, quick)`` reads the study from the package data
``data/studies/speed.toml`` (engines, scenes, how each engine is timed) and writes into
``out_dir``:

- ``speed.csv``: per N and damping, seconds and ns per bead-step of every engine and variant,
  the ratios to the reference engine (wall and CPU time), and the columns the engines'
  timing functions add;
- ``ENGINE_breakdown.csv`` for an engine whose timing function returns a breakdown (LAMMPS:
  its log's timing per section): one row per timed run;
- ``memory.csv``: peak RSS increase (MiB) against run length;
- ``linear_cost.csv``: seconds of the discrete linear response over a frequency grid;
- ``speed.png``, ``memory.png`` and ``speed_summary.md`` (the measured numbers; also in
  ``frames["speed"].attrs["summary"]``).

Times in seconds (ns per bead-step in the table). README, "Speed", tells what is timed.
"""

from __future__ import annotations

import argparse
import ctypes
import dataclasses
import gc
import math
import os
import sys
import tempfile
import threading
import time
import tracemalloc
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from beadcol.harness.engines import get, run_engine, scene_from_dict
from beadcol.harness.scene import Scene, SceneError
from beadcol.harness.studies import files
from beadcol.reference_solver.linear import top_response
from beadcol.reference_solver.solver import schedule

SOURCE = "studies/speed.toml"
MODES = ("quick", "full")
MAX_RUNS = 1000  # of one timing repeated until its min_seconds are spent


# --- the study's data -----------------------------------------------------------------------


@dataclass(frozen=True)
class Variant:
    """A further timed run of an engine: options of its timing function, scene settings."""

    engine: str
    name: str
    label: str
    options: dict
    settings: dict
    compare: bool = False  # also a ratio to the reference engine
    memory: bool = False  # also in the memory table
    smallest_only: bool = False  # only at the smallest N


@dataclass(frozen=True)
class Study:
    """The speed study as its data file gives it, checked."""

    data: dict
    reference: str
    externals: tuple[str, ...]
    functions: dict[str, Callable[..., dict]]
    variants: tuple[Variant, ...]

    @property
    def engines(self) -> tuple[str, ...]:
        """Return the reference engine, then the external ones."""
        return (self.reference, *self.externals)

    def timing(self, engine: str) -> dict:
        """Return the engine's ``[timing]`` table ({} when it has none)."""
        return self.data.get("timing", {}).get(engine, {})

    def label(self, engine: str) -> str:
        """Return the engine's name in the summary and figures."""
        return self.timing(engine).get("label", engine)

    def run_name(self, engine: str) -> str:
        """Return the name of the engine's own run in its breakdown table."""
        return self.timing(engine).get("run", "engine")

    def variants_of(self, engine: str, every_size: bool = False) -> list[Variant]:
        """Return the engine's variants (every_size: those run at every N only)."""
        return [
            v for v in self.variants if v.engine == engine and not (every_size and v.smallest_only)
        ]

    def sizes(self, quick: bool) -> list[int]:
        """Return the numbers of beads of a mode."""
        return list(self.data["sizes"]["quick" if quick else "full"])

    @property
    def dampings(self) -> dict[str, dict]:
        """Return damping label -> scene settings."""
        return self.data["damping"]


def load_study() -> Study:
    """Read and check ``data/studies/speed.toml`` (at each call: package data)."""
    data = files.read("speed")
    classes = files.engine_classes(data.get("engines"), SOURCE)
    reference = files.reference_engine(classes, SOURCE)
    for key in ("scene", "damping", "sizes", "steps", "timing", "memory", "linear_cost"):
        if not isinstance(data.get(key), dict):
            raise SceneError(f"{SOURCE}: [{key}]: missing")
    for mode in MODES:
        if mode not in data["sizes"] or mode not in data["steps"]:
            raise SceneError(f"{SOURCE}: sizes, steps: give both modes ({', '.join(MODES)})")
    codes = data.get("codes", {}).get("engines", [])
    for engine in data["timing"]:
        if engine not in classes and engine not in codes:
            raise SceneError(f"{SOURCE}: timing.{engine}: not one of the study's engines")
    functions = {
        engine: files.hook(table["function"], f"{SOURCE}: timing.{engine}.function")
        for engine, table in data["timing"].items()
        if "function" in table
    }
    variants = []
    for i, table in enumerate(data.get("variant", [])):
        where = f"{SOURCE}: variant {i + 1}"
        variant = Variant(
            table.get("engine"), table.get("name"), table.get("label", table.get("name")),
            dict(table.get("options", {})), files.settings(table.get("set", {}), f"{where}: set"),
            bool(table.get("compare", False)), bool(table.get("memory", False)),
            bool(table.get("smallest_only", False)),
        )  # fmt: skip
        if variant.engine not in classes or not isinstance(variant.name, str):
            raise SceneError(f"{where}: give the name of a variant of one of the study's engines")
        if variant.options and variant.engine not in functions:
            raise SceneError(f"{where}: options need a timing function of {variant.engine}")
        variants.append(variant)
    study = Study(data, reference, tuple(e for e in classes if e != reference), functions,
                  tuple(variants))  # fmt: skip
    files.base_scene(data["scene"].get("base"), f"{SOURCE}: scene")
    for label in study.dampings:
        speed_scene(study, min(study.sizes(True)), label, 2)  # the settings are scene keys
    for section in ("memory", "linear_cost"):
        if data[section].get("damping") not in study.dampings:
            raise SceneError(f"{SOURCE}: {section}.damping: one of {', '.join(study.dampings)}")
    return study


# --- scenes -------------------------------------------------------------------------------


def scene_dict(study: Study, n_beads: int, damping: str, settings: dict | None = None) -> dict:
    """Return the base scene scaled to N beads, with the damping's and more settings."""
    spec = study.data["scene"]
    base = files.base_scene(spec["base"], f"{SOURCE}: scene")
    n_base = base["column"]["n_beads"]
    scaled = {}
    for key in spec.get("scale_with_beads", []):
        section, _, name = key.partition(".")
        scaled[key] = base[section][name] * n_beads / n_base
    where = f"{SOURCE}: scene"
    data = files.with_settings(base, files.settings(spec.get("set", {}), where), where)
    data = files.with_settings(data, {"column.n_beads": n_beads} | scaled, where)
    data = files.with_settings(data, study.dampings[damping], f"{SOURCE}: damping.{damping}")
    return files.with_settings(data, settings, where)


def speed_scene(study: Study, n_beads: int, damping: str, steps: int, settings=None) -> Scene:
    """Return the scaled scene whose run is exactly ``steps`` steps at the automatic dt."""
    return exact_steps(scene_dict(study, n_beads, damping, settings), steps)


def exact_steps(data: dict, steps: int) -> Scene:
    """Return the scene of a dict whose run is exactly ``steps`` steps at the automatic dt."""
    data["run"]["periods"] = 1
    probe = scene_from_dict(data, "speed")
    per_period = schedule(probe.column, probe.drive, probe.run)[2]
    data["run"]["periods"] = steps / per_period
    scene = scene_from_dict(data, "speed")
    n_end = schedule(scene.column, scene.drive, scene.run)[4]
    if n_end != steps:
        raise RuntimeError(f"scene run has {n_end} steps, wanted {steps}")
    return scene


def steps_for(study: Study, n_beads: int, quick: bool, table: dict | None = None) -> int:
    """Return the steps of one timed run: a fixed number of bead-steps, bounded, even.

    table: the modes' settings (the study's ``[steps]`` by default).
    """
    spec = (table or study.data["steps"])["quick" if quick else "full"]
    steps = min(spec["max"], max(spec["min"], spec["bead_steps"] / n_beads))
    return 2 * int(round(steps / 2))


# --- timing ---------------------------------------------------------------------------------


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


def measure(study: Study, engine: str, scene: Scene, workdir: Path, options=None) -> dict:
    """Time one run of the engine: with its timing function, else through ``run_engine``."""
    function = study.functions.get(engine)
    if function is None:
        return _through_engine(engine, scene, workdir)
    return function(scene, workdir, **(options or {}))


def timed(
    study: Study, engine: str, scene: Scene, workdir: Path, quick: bool, options=None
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


def warm_up(study: Study, workdir: Path) -> None:
    """Run every engine once on small scenes before anything is timed (numba compiles)."""
    n = min(study.sizes(True))
    for damping in study.dampings:
        scene = speed_scene(study, n, damping, 64)
        for engine in study.engines:
            measure(study, engine, scene, workdir / f"warm_{engine}_{damping}")
            run_engine(engine, scene, workdir / f"warm_{engine}_{damping}")


# --- every code on one scene they all express -----------------------------------------------


def codes_text(codes: pd.DataFrame, left_out: list[str]) -> str:
    """Return the Markdown section of the codes table."""
    lines = [
        "",
        "## Every code on one scene (`codes.csv`)",
        "",
        "ns per bead-step of each code's own step loop; fixed cost: the whole run through the "
        "code's process (start-up, input files, set-up) minus the loop, where it has one.",
        "",
        "| N | code | ns per bead-step | us per step | fixed cost (s) |",
        "|---|---|---|---|---|",
    ]
    for r in codes.itertuples():
        lines.append(f"| {r.n_beads} | {r.label} {r.version} | {r.ns_per_bead_step:.3g} | "
                     f"{r.us_per_step:.3g} | {r.fixed_seconds:.3g} |")  # fmt: skip
    lines += [f"- left out: {why}" for why in left_out]
    return "\n".join(lines) + "\n"


def codes_table(study: Study, workdir: Path, quick: bool, progress: bool):
    """Return (table, left out): every engine of ``[codes]`` on one scene, at each N.

    Each engine is timed by its timing function (its own step loop: native's sweeps,
    LAMMPS' run command, LIGGGHTS' loop time, Yade's and KRATOS' timing of their loop), else
    through ``run_engine``. Columns: n_beads, engine, label, steps, dt, ns_per_bead_step,
    us_per_step, fixed_seconds (the whole run through its process minus the loop, where the
    timing gives it), version. ``left out``: "engine: why" for engines that cannot run here
    or cannot express the scene.
    """
    spec = study.data["codes"]
    where = f"{SOURCE}: codes"
    base = files.base_scene(spec["base"], where)
    settings = files.settings(study.data["scene"].get("set", {}) | spec.get("set", {}), where)

    def scene(n: int) -> Scene:
        data = files.with_settings(base, settings | {"column.n_beads": n}, where)
        return exact_steps(data, steps_for(study, n, quick, spec["steps"]))

    sizes = spec["sizes"]["quick" if quick else "full"]
    rows, left = [], []
    for engine in spec["engines"]:
        cls = get(engine)
        why = cls.unavailable() or cls.lacks(scene(sizes[0]))
        if why:
            left.append(f"{engine}: {why}")
            continue
        measure(study, engine, exact_steps(files.with_settings(base, settings, where), 64),
                workdir / f"warm_{engine}")  # fmt: skip
        for n in sizes:
            at = scene(n)
            r = timed(study, engine, at, workdir / f"{engine}_N{n}", quick)
            steps = r["steps"]
            process = r.get("compare", {}).get("process", math.nan)
            rows.append({"n_beads": n, "engine": engine, "label": study.label(engine),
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


# --- memory ---------------------------------------------------------------------------------


def _status_kib() -> dict:
    with open("/proc/self/status") as fh:
        fields = dict(line.split(":", 1) for line in fh if ":" in line)
    return {k: int(fields[k].split()[0]) for k in ("VmRSS", "VmHWM") if k in fields}


def _reset_peak() -> bool:
    """Reset the process's peak RSS (VmHWM) to its current RSS (Linux >= 4.0)."""
    try:
        with open("/proc/self/clear_refs", "w") as fh:
            fh.write("5")
        return True
    except OSError:
        return False


class _Sampler(threading.Thread):
    """Fallback when VmHWM cannot be reset: poll the RSS every millisecond."""

    def __init__(self):
        super().__init__(daemon=True)
        self.peak, self.stop = _status_kib()["VmRSS"], threading.Event()

    def run(self):
        while not self.stop.wait(1e-3):
            self.peak = max(self.peak, _status_kib()["VmRSS"])


def _trim() -> None:
    """Return the heap's free pages to the system (glibc malloc_trim).

    Memory freed by earlier runs and reused by the next one then counts again.
    """
    try:
        ctypes.CDLL("libc.so.6").malloc_trim(0)
    except (OSError, AttributeError):
        pass


def peak_rss_increase(fn) -> tuple[float, str]:
    """Return (peak RSS during fn() minus RSS before (MiB), method)."""
    gc.collect()
    _trim()
    if _reset_peak():
        before = _status_kib()["VmRSS"]
        fn()
        return (_status_kib()["VmHWM"] - before) / 1024.0, "VmHWM"
    before = _status_kib()["VmRSS"]
    sampler = _Sampler()
    sampler.start()
    try:
        fn()
    finally:
        sampler.stop.set()
        sampler.join()
    peak = max(sampler.peak, _status_kib()["VmRSS"])
    return (peak - before) / 1024.0, "RSS polled every 1 ms"


def _engine_run(engine: str, workdir: Path):
    def run(scene: Scene) -> None:
        row = run_engine(engine, scene, workdir)[0]
        if row["status"] != "ok":
            raise RuntimeError(f"{engine}: {row['message']}")

    return run


def _variant_run(study: Study, variant: Variant, workdir: Path):
    def run(scene: Scene) -> None:
        measure(study, variant.engine, scene, workdir, variant.options)

    return run


def memory_table(study: Study, workdir: Path, quick: bool, progress: bool) -> pd.DataFrame:
    """Peak memory increase of engine runs (and memory variants) against run length."""
    spec = study.data["memory"]
    n, damping = spec["n_beads"], spec["damping"]
    targets = [(e, _engine_run(e, workdir / f"mem_{e}"), get(e).external, {})
               for e in study.engines]  # fmt: skip
    targets += [
        (f"{v.engine}_{v.name}", _variant_run(study, v, workdir / f"mem_{v.engine}_{v.name}"),
         get(v.engine).external, v.settings)
        for v in study.variants
        if v.memory
    ]  # fmt: skip
    for _, run, _, settings in targets:  # warm up
        run(speed_scene(study, n, damping, 1000, settings))
    rows = []
    for steps in spec["steps"]:
        for label, run, external, settings in targets:
            if quick and external and steps not in spec["quick_external_steps"]:
                continue
            scene = speed_scene(study, n, damping, steps, settings)
            mib, method = peak_rss_increase(lambda run=run, scene=scene: run(scene))
            traced = math.nan
            if not external:  # in-process allocations of beadcol's own engine
                tracemalloc.start()
                run(scene)
                traced = tracemalloc.get_traced_memory()[1] / 2**20
                tracemalloc.stop()
            rows.append(
                {
                    "engine": label,
                    "n_beads": n,
                    "damping": damping,
                    "steps": steps,
                    "peak_increase_mib": mib,
                    "method": method,
                    "tracemalloc_peak_mib": traced,
                }
            )
            if progress:
                print(
                    f"memory {label:>16} {steps:>8} steps: +{mib:.2f} MiB ({method})"
                    + ("" if external else f", tracemalloc {traced:.3f} MiB"),
                    flush=True,
                )
    return pd.DataFrame(rows)


# --- linear ---------------------------------------------------------------------------------


def time_top_response(study: Study, n_beads: int) -> float:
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


def linear_table(study: Study, quick: bool) -> pd.DataFrame:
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


# --- the speed table ------------------------------------------------------------------------


def speed_row(
    study: Study, n: int, damping: str, steps: int, dt: float, results: dict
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


def speed_tables(study: Study, workdir: Path, quick: bool, progress: bool):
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


# --- summary and figures --------------------------------------------------------------------


def cost_model(n_beads, seconds, steps) -> tuple[float, float]:
    """Fit seconds per step = a + b N by relative least squares: (a in s, b in s)."""
    n = np.asarray(n_beads, float)
    t = np.asarray(seconds, float) / np.asarray(steps, float)
    (a, b), *_ = np.linalg.lstsq(np.column_stack([1.0 / t, n / t]), np.ones_like(t), rcond=None)
    return float(a), float(b)


def _load() -> float:
    return os.getloadavg()[0] if hasattr(os, "getloadavg") else math.nan


def _series(study: Study) -> list[tuple[str, str, str]]:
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


def _ratio_label(study: Study, column: str) -> str:
    """Return a table header for a ratio column: "LAMMPS / native", "CPU time"."""
    if column.startswith("ratio_cpu"):
        return "CPU-time ratio"
    what, _, over = column.removeprefix("ratio_").partition("_over_")
    return f"{study.label(what)} / {study.label(over)}"


def _breakdown_lines(study: Study, engine: str, frame: pd.DataFrame) -> list[str]:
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
    study: Study, speed: pd.DataFrame, breakdowns: dict, memory: pd.DataFrame,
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


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


COLORS, MARKERS, STYLES = ("C0", "C3", "C1", "C2", "C4", "C5"), "os^vDP", ("-", "--", ":", "-.")


def plot_speed(study: Study, speed: pd.DataFrame, path: Path) -> None:
    """Plot ns per bead-step over N (log-log) of every timing, and the ratios."""
    plt = _pyplot()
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
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_memory(study: Study, memory: pd.DataFrame, path: Path) -> None:
    """Plot the peak RSS increase against run length, one line per engine or variant."""
    plt = _pyplot()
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
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def available(study: Study) -> Study:
    """Return the study without the external engines that cannot run here (said, not hidden).

    RuntimeError when the reference engine cannot run.
    """
    why = get(study.reference).unavailable()
    if why:
        raise RuntimeError(f"the speed study needs {study.reference}: {why}")
    missing = {e: get(e).unavailable() for e in study.externals}
    missing = {e: why for e, why in missing.items() if why}
    for engine, why in missing.items():
        print(f"speed study: leaving out {engine}: {why}", file=sys.stderr)
    if not missing:
        return study
    return dataclasses.replace(
        study, externals=tuple(e for e in study.externals if e not in missing),
        variants=tuple(v for v in study.variants if v.engine not in missing),
    )  # fmt: skip


def run_speed(out_dir, quick: bool, progress: bool = True) -> dict[str, pd.DataFrame]:
    """Run the study; write the CSVs, figures and summary into out_dir (see the module)."""
    study = available(load_study())
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    load_start = _load()
    with tempfile.TemporaryDirectory(prefix="beadcol_speed_") as tmp:
        work = Path(tmp)
        warm_up(study, work / "warm")
        speed, breakdowns = speed_tables(study, work / "speed", quick, progress)
        memory = memory_table(study, work / "memory", quick, progress)
        codes, left_out = codes_table(study, work / "codes", quick, progress)
    linear = linear_table(study, quick)
    if progress:
        for r in linear.itertuples():
            print(f"linear N = {r.n_beads}, {r.n_frequencies} frequencies: {r.seconds:.4f} s")
    speed.attrs["load_start"] = load_start
    text = summary_text(study, speed, breakdowns, memory, linear) + codes_text(codes, left_out)
    speed.attrs["summary"] = text
    frames = {"speed": speed}
    frames |= {f"{engine}_breakdown": frame for engine, frame in breakdowns.items()}
    frames |= {"memory": memory, "linear_cost": linear, "codes": codes}
    for name, frame in frames.items():
        frame.to_csv(out / f"{name}.csv", index=False, float_format="%.6g")
    (out / "speed_summary.md").write_text(text)
    plot_speed(study, speed, out / "speed.png")
    plot_memory(study, memory, out / "memory.png")
    if progress:
        print(text)
    return frames


def main(argv: list[str] | None = None) -> None:
    """Command line: ``python -m beadcol.harness.studies.speed [DIR] [--quick]``."""
    parser = argparse.ArgumentParser(description=(__doc__ or "").split("\n\n")[0])
    parser.add_argument("out", type=Path, nargs="?", default=Path("tests/benchmarks/out/speed"))
    parser.add_argument("--quick", action="store_true", help="the quick mode's sizes and steps")
    args = parser.parse_args(argv)
    run_speed(args.out, args.quick)


if __name__ == "__main__":
    sys.exit(main())

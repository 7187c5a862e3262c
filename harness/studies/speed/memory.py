"""Peak memory of the speed study's runs: the process's RSS, its peak reset before each run.

``peak_rss_increase(fn)`` (MiB): the peak RSS during fn() minus the RSS before it, from
Linux's VmHWM (reset through ``/proc/self/clear_refs``) or, where that cannot be reset, the
RSS polled every millisecond.
"""

from __future__ import annotations

import ctypes
import gc
import math
import threading
import tracemalloc
from pathlib import Path

import pandas as pd

from beadcol.harness.engines import get, run_engine
from beadcol.harness.scene import Scene
from beadcol.harness.studies.speed.setup import SpeedStudy, Variant, speed_scene
from beadcol.harness.studies.speed.timing import measure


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


def _variant_run(study: SpeedStudy, variant: Variant, workdir: Path):
    def run(scene: Scene) -> None:
        measure(study, variant.engine, scene, workdir, variant.options)

    return run


def memory_table(study: SpeedStudy, workdir: Path, quick: bool, progress: bool) -> pd.DataFrame:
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

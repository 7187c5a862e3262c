"""Speed: the native solver and LAMMPS side by side on identical scenes (issue 5, part 3).

``run_speed(out_dir, quick)`` runs both engines in one process on the same scenes (same N,
same number of steps, same dt) and writes

- ``speed.csv``: per N and damping, the seconds and ns per bead-step of the native kernel
  and of LAMMPS, the ratio LAMMPS / native, and LAMMPS' own timing breakdown (fractions of
  Pair, Neigh, Comm, Output, Modify, Other from the log's "MPI task timing breakdown");
- ``lammps_breakdown.csv``: every LAMMPS run (variant ``recorded``, ``norecord``,
  ``classic``): wall and loop seconds, seconds per section, neighbor-list builds, ghosts,
  LAMMPS' memory estimate;
- ``memory.csv``: peak RSS increase (MiB) of response-only runs of 1e4, 1e5, 1e6 steps;
- ``linear_cost.csv``: the discrete linear response over 1000 frequencies;
- ``speed.png`` (ns per bead-step over N, log-log, and the ratio), ``memory.png``;
- ``speed_summary.md``: the table and what bounds each engine, from these measurements
  (also in ``frames["speed"].attrs["summary"]``).

The scene: the paper's column (continuum form, b = 0 or 0.03, density 2500 kg/m^3; drive
bead, Omega = 1, A0 = 0.1 mm) scaled to N beads with L = 0.5 N m (bead radius 0.25 m) and
kappa = 20 N m^2/s^2 (2000 at N = 100): kappa grows with L so that the static strain
profile, g L / kappa, stays the paper's. With kappa fixed at 2000 the bottom rest overlap
exceeds the bead radius from N ~ 1000 on (the scene is refused). dt is the scene's automatic
step (``run.dt = "auto"``); the damped step is far smaller at large N (the damping ratio of
the highest mode grows with N) but the cost per step does not depend on dt. The response is
measured, separation is not (``measure.separation = false``): response-only runs.

How it is timed:

- LAMMPS: the deck is rendered by ``lammps_engine.render`` into a temporary folder and set up
  by ``open_deck``; only ``lmp.command("run STEPS post yes")`` is timed (time.perf_counter), so
  the wall time includes LAMMPS' run set-up (init, neighbor build, first forces); the log's
  "Loop time" (without set-up) is reported too. Variants, each on a fresh instance:
  ``recorded`` is the deck as the engine runs it (``fix vector`` recording the top bead's z
  every step) and gives ``lammps_seconds`` and the ratio; ``norecord`` issues
  ``unfix record`` (and ``unfix record_below`` when the deck has it) before the run;
  ``classic`` is the same scene with ``pair_style gran/hertz/history`` (recorded).
  The thread's CPU time (time.thread_time) is recorded beside the wall time of both engines:
  ``ratio_cpu`` is the ratio less disturbed by other processes on a loaded machine.
  One run each (best of 2 for N <= 1000 in the full benchmark). At the smallest N also
  ``nodrive`` (no recording, ``unfix drive``: the driven bead stays still), which measures
  what the drive's ``fix move variable`` costs per step.
- native: ``ColumnState.advance`` from the rest state for the same steps at LAMMPS' dt,
  response accumulated every step (window over all steps), chunked as ``simulate`` does;
  numba warmed up first, best of at least 3 runs (repeated until 0.3 s are spent). The
  native final top height is compared with LAMMPS' (``top_z_difference_m``): the two
  engines ran the same scene.
- memory: the process's peak RSS (Linux VmHWM, reset through /proc/self/clear_refs before
  each run, after gc and glibc's malloc_trim so that reused freed pages count again) minus
  the RSS before the run, around the engines' own entry points
  (``engines.run_native`` = ``simulate``; ``lammps_engine.run_lammps``), N = 100, damped;
  the native run is also measured with tracemalloc (Python and numpy allocations).
- linear: best of 3 of ``beadcol.model.linear.top_response`` over Omega in [0.01, 10].

Measured on this machine (AMD EPYC Zen 5, 2 cores shared with other jobs, load 2.6-2.9;
LAMMPS 22Jul2025 from PyPI, one MPI rank; full benchmark, 100 s; ``speed_summary.md`` has
the numbers of each run; a second run on a busier machine gave the same ratios within ~10 %
from N = 100 on):

- ratio LAMMPS / native (wall; the CPU-time ratio is within 5 % of it from N = 100 on):
  109-118 at N = 100, 147-150 at 300, 165-166 at 1000, 177-220 from 3000 to 1e5; 46-66 at
  N = 10 and 63-74 at N = 30, where both engines are dominated by their per-step costs. The
  goal (>= 50 from N = 100 on) is met everywhere. The final top-bead heights of the two
  engines agree to 6e-12 m (round-off of the absolute heights): both ran the same scene.
- native, fit over N: about 40 ns per step + 0.27 (undamped) / 0.30 (damped) ns per
  bead-step. Per bead, one fused sweep (force, two half kicks, drift) costing about 1.3
  times the one square root the Hertz law needs (vectorised 8 wide; README, "Speed of the
  native solver"); per step, the drive's cos and sin and the response accumulation.
- LAMMPS, fit over N: 1.3-2.3 us per step + 55-57 ns per bead-step (48-50 ns with the
  classic gran/hertz/history style). Its own breakdown at N >= 1000: Pair 78 % (43 ns per
  bead-step, one contact per bead), Modify 19 % (10 ns: fix nve/sphere, gravity and the
  per-atom loops of the other fixes), Other 2.5 %, Neigh 0 (no neighbor-list rebuild in any
  run: the beads move far less than half the skin; the list is built once in the run's
  set-up, which is up to 15 % of the timed run command at N = 1e5 with 100 steps), Comm 0
  (one rank, no ghost atoms). At N = 10, Modify is 1.9 us of the ~2.7 us per step, and
  removing the drive's ``fix move variable`` (``nodrive``) takes 1.5 us of it away: LAMMPS'
  fixed per-step cost is the equal-style variables the drive evaluates every step (the
  damped deck has two, the undamped one; the recording ``fix vector`` adds ~0.25 us), not
  the pair loop. The pair loop is a per-atom walk of a half neighbor list with 3D distances
  and velocities through the GranularModel's sub-models; the classic style's own loop is
  only 15 % cheaper, so the general code path is not the main cost: the per-contact work of
  a general 3D DEM loop is.
- memory: the native response-only run does not grow with run length (+0.00 MiB RSS for
  1e4, 1e5 and 1e6 steps; tracemalloc peak 0.01 MiB for each). The LAMMPS engine grows by
  about 32 bytes per step (+32.4 MiB at 1e6 steps: the ``fix vector`` recording, 8 bytes
  per step, and its copies when ``run_lammps`` extracts it and measures the response); the
  deck without recording stays at +1.1 MiB.
- discrete linear response, 1000 frequencies: 0.046 s at N = 1e4, 0.46 s at N = 1e5.
"""

from __future__ import annotations

import argparse
import ctypes
import gc
import math
import os
import re
import sys
import tempfile
import threading
import time
import tracemalloc
from pathlib import Path

import numpy as np
import pandas as pd

from beadcol.engines import lammps as lammps_engine
from beadcol.engines import run_engine, scene_from_dict
from beadcol.model import kernels
from beadcol.model.linear import top_response
from beadcol.model.response import new_accumulator
from beadcol.model.solver import CHUNK_BEAD_STEPS, ColumnState, schedule
from beadcol.scene import Scene

SIZES = (10, 30, 100, 300, 1000, 3000, 10000, 30000, 100000)
QUICK_SIZES = (10, 1000)
DAMPINGS = {"none": 0.0, "viscoelastic": 0.03}  # damping choice -> b
BEAD_STEPS, STEPS_RANGE = 1e7, (100, 500_000)  # LAMMPS ~1 s per run at ~60 ns/bead-step
QUICK_BEAD_STEPS, QUICK_STEPS_RANGE = 1e5, (50, 10_000)
NATIVE_REPEATS, NATIVE_MIN_SECONDS = 3, 0.3
LAMMPS_VARIANTS = ("recorded", "norecord", "classic")
SECTIONS = ("Pair", "Neigh", "Comm", "Output", "Modify", "Other")
MEMORY_BEADS, MEMORY_DAMPING = 100, "viscoelastic"
MEMORY_STEPS = (10_000, 100_000, 1_000_000)
QUICK_LAMMPS_MEMORY_STEPS = (10_000, 100_000)
LINEAR_SIZES, QUICK_LINEAR_SIZES, N_FREQUENCIES = (100, 1000, 10000, 100000), (10000,), 1000
RATIO_GOAL = 50.0

SPEED_COLUMNS = [
    "n_beads",
    "damping",
    "steps",
    "dt",
    "native_seconds",
    "lammps_seconds",
    "lammps_norecord_seconds",
    "lammps_classic_seconds",
    "native_ns_per_bead_step",
    "lammps_ns_per_bead_step",
    "lammps_norecord_ns_per_bead_step",
    "lammps_classic_ns_per_bead_step",
    "ratio_lammps_over_native",
    "ratio_norecord_over_native",
    "ratio_loop_over_native",
    "native_cpu_seconds",
    "lammps_cpu_seconds",
    "ratio_cpu",
    "lammps_cpu_use",
    "lammps_loop_seconds",
    "lammps_setup_seconds",
    "pair_fraction",
    "neigh_fraction",
    "comm_fraction",
    "output_fraction",
    "modify_fraction",
    "other_fraction",
    "neighbor_builds",
    "top_z_difference_m",
    "lammps_version",
]


# --- scenes -------------------------------------------------------------------------------


def scene_dict(n_beads: int, damping: str, periods: float = 0.01, pair_style="granular"):
    """The paper's scene scaled to N beads (L = 0.5 N m, kappa = 20 N m^2/s^2), response only."""
    return {
        "column": {
            "n_beads": n_beads,
            "length": 0.5 * n_beads,
            "kappa": 20.0 * n_beads,
            "b": DAMPINGS[damping],
            "density": 2500.0,
        },
        "drive": {"kind": "bead", "Omega": 1.0, "amplitude": 1e-4},
        "run": {"transient_periods": 0.0, "periods": periods, "dt": "auto"},
        "measure": {"response": True, "separation": False, "trajectory": False},
        "lammps": {"pair_style": pair_style},
    }


def speed_scene(n_beads: int, damping: str, steps: int, pair_style="granular") -> Scene:
    """The scaled paper scene whose run is exactly ``steps`` (even) steps at the automatic dt."""
    probe = scene_from_dict(scene_dict(n_beads, damping), "speed")
    _, _, per_period, _, _ = schedule(probe.column, probe.drive, probe.run)
    scene = scene_from_dict(scene_dict(n_beads, damping, steps / per_period, pair_style), "speed")
    n_end = schedule(scene.column, scene.drive, scene.run)[4]
    if n_end != steps:
        raise RuntimeError(f"scene run has {n_end} steps, wanted {steps}")
    return scene


def steps_for(n_beads: int, quick: bool) -> int:
    """Steps of one timed run: a fixed number of bead-steps, bounded, even."""
    bead_steps, (lo, hi) = (
        (QUICK_BEAD_STEPS, QUICK_STEPS_RANGE) if quick else (BEAD_STEPS, STEPS_RANGE)
    )
    return 2 * int(round(min(hi, max(lo, bead_steps / n_beads)) / 2))


# --- native ---------------------------------------------------------------------------------


def warm_up_native() -> None:
    """Compile (or load from numba's cache) the kernels before anything is timed."""
    for damping in DAMPINGS:
        scene = speed_scene(10, damping, 64)
        dt = schedule(scene.column, scene.drive, scene.run)[0]
        _native_run(scene, dt, 64)
        run_engine("native", scene, Path(tempfile.gettempdir()))
    top_response(scene.column, "bead", np.array([0.1, 0.2]))


def _native_run(scene: Scene, dt: float, steps: int) -> tuple[float, float, ColumnState]:
    """One response-measuring native run of ``steps`` sweeps from the rest state:
    (wall seconds, CPU seconds of this thread, final state)."""
    col, drv = scene.column, scene.drive
    state = ColumnState(col, drv, dt)
    acc, win, sep = new_accumulator(), np.zeros(4), np.array([-1.0])
    chunk = max(1, CHUNK_BEAD_STEPS // (col.n_beads + 1))
    start, cpu = time.perf_counter(), time.thread_time()
    while state.step < steps:
        todo = min(chunk, steps - state.step)
        status, n = state.advance(
            todo, window=(0, steps, True), acc=acc, win=win, sep0=-1, separation=sep
        )
        if status != kernels.OK:
            raise RuntimeError(f"native N = {col.n_beads}: kernel status {status} at step {n}")
    return time.perf_counter() - start, time.thread_time() - cpu, state


def time_native(scene: Scene, dt: float, steps: int, repeats: int = NATIVE_REPEATS):
    """(best wall seconds, best CPU seconds of at least ``repeats`` runs, final top z (m)).

    Short runs are repeated until NATIVE_MIN_SECONDS have been spent (at most 1000 runs).
    """
    best, best_cpu, state, total, count = math.inf, math.inf, None, 0.0, 0
    while count < repeats or (total < NATIVE_MIN_SECONDS and count < 1000):
        seconds, cpu, state = _native_run(scene, dt, steps)
        best, best_cpu = min(best, seconds), min(best_cpu, cpu)
        total, count = total + seconds, count + 1
    z_top = state.u[-1] + scene.column.rest_heights(scene.drive.kind)[-1]
    return best, best_cpu, float(z_top)


# --- LAMMPS ---------------------------------------------------------------------------------

_LOOP = re.compile(r"^Loop time of (\S+) on (\d+) procs for (\d+) steps with (\d+) atoms", re.M)
_CPU = re.compile(r"^(\S+)% CPU use", re.M)
_BUILDS = re.compile(r"^Neighbor list builds = (\d+)", re.M)
_GHOSTS = re.compile(r"^Nghost:\s+(\S+)", re.M)
_MEMORY = re.compile(r"^Per MPI rank memory allocation \(min/avg/max\) = \S+ \| (\S+)", re.M)


def parse_log(text: str) -> dict:
    """Loop time, per-section seconds and fractions, neighbor builds, ghosts, memory (MiB)
    of the last run in a LAMMPS log (printed when the run has ``post yes``)."""
    loops = list(_LOOP.finditer(text))
    if not loops:
        raise ValueError("no 'Loop time' line in the LAMMPS log")
    tail = text[loops[-1].start() :]
    out = {"loop_seconds": float(loops[-1].group(1)), "procs": int(loops[-1].group(2))}
    head = tail.find("MPI task timing breakdown")
    if head < 0:
        raise ValueError("no 'MPI task timing breakdown' in the LAMMPS log (run without post?)")
    for line in tail[head:].splitlines()[3:]:
        fields = [f.strip() for f in line.split("|")]
        if len(fields) != 6 or fields[0] not in SECTIONS:
            break
        name = fields[0].lower()
        out[f"{name}_seconds"] = float(fields[2])
        out[f"{name}_fraction"] = float(fields[5]) / 100.0
    for section in SECTIONS:
        if f"{section.lower()}_fraction" not in out:
            raise ValueError(f"section {section} missing from the LAMMPS timing breakdown")
    found = _CPU.search(tail)
    out["cpu_use"] = float(found.group(1)) / 100.0 if found else math.nan
    found = _BUILDS.search(tail)
    out["neighbor_builds"] = int(found.group(1)) if found else -1
    found = _GHOSTS.search(tail)
    out["ghosts"] = float(found.group(1)) if found else math.nan
    memory = list(_MEMORY.finditer(text[: loops[-1].start()]))
    out["lammps_memory_mib"] = float(memory[-1].group(1)) if memory else math.nan
    return out


def time_lammps(scene: Scene, workdir: Path, record: bool = True, unfix=()) -> dict:
    """Time ``run STEPS post yes`` of the scene's deck on a fresh instance.

    record=False removes the deck's recording fixes first; unfix names more fixes to remove
    (a diagnostic of their cost: ``drive`` leaves the driven bead still). Returns the wall
    and CPU seconds of the run command, the final top-bead height and the parsed log.
    """
    deck = lammps_engine.render(scene, workdir)
    log = Path(workdir) / "log.lammps"
    lmp = lammps_engine.open_deck(deck, log)
    try:
        if not record:
            for fix in ("record", "record_below"):
                if re.search(rf"^fix\s+{fix}\s", deck.setup, re.M):
                    lmp.command(f"unfix {fix}")
        for fix in unfix:
            lmp.command(f"unfix {fix}")
        start, cpu = time.perf_counter(), time.thread_time()
        lmp.command(f"run {deck.steps} post yes")
        seconds, cpu = time.perf_counter() - start, time.thread_time() - cpu
        z_top = float(lmp.extract_variable("ztop"))
    finally:
        lmp.close()
    info = parse_log(log.read_text(errors="replace"))
    info.update(seconds=seconds, cpu_seconds=cpu, z_top=z_top, steps=deck.steps, dt=deck.dt)
    return info


def _lammps_best(scene: Scene, workdir: Path, record: bool, repeats: int, unfix=()) -> dict:
    runs = [time_lammps(scene, workdir / f"r{i}", record, unfix) for i in range(repeats)]
    return min(runs, key=lambda r: r["seconds"])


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
    """Return the heap's free pages to the system (glibc malloc_trim), so that memory freed
    by earlier runs and reused by the next one counts again as an RSS increase."""
    try:
        ctypes.CDLL("libc.so.6").malloc_trim(0)
    except (OSError, AttributeError):
        pass


def peak_rss_increase(fn) -> tuple[float, str]:
    """(peak RSS during fn() minus RSS before (MiB), method)."""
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


def _check_row(row: dict, what: str) -> None:
    if row["status"] != "ok":
        raise RuntimeError(f"{what}: {row['message']}")


def memory_table(workdir: Path, quick: bool, progress: bool) -> pd.DataFrame:
    """Peak memory increase of response-only runs against run length, both engines."""
    rows = []

    def native(scene):
        return lambda: _check_row(run_engine("native", scene, workdir)[0], "native")

    def lammps(scene, sub):
        return lambda: _check_row(run_engine("lammps", scene, workdir / sub)[0], "lammps")

    def lammps_norecord(scene, sub):
        return lambda: time_lammps(scene, workdir / sub, record=False)

    warm = speed_scene(MEMORY_BEADS, MEMORY_DAMPING, 1000)
    native(warm)()
    lammps(warm, "mem_warm")()
    lammps_norecord(warm, "mem_warm_norecord")()
    lammps_steps = QUICK_LAMMPS_MEMORY_STEPS if quick else MEMORY_STEPS
    for steps in MEMORY_STEPS:
        scene = speed_scene(MEMORY_BEADS, MEMORY_DAMPING, steps)
        runs = [("native", native(scene))]
        if steps in lammps_steps:
            runs += [
                ("lammps", lammps(scene, f"mem_{steps}")),
                ("lammps_norecord", lammps_norecord(scene, f"mem_{steps}_norecord")),
            ]
        for engine, fn in runs:
            mib, method = peak_rss_increase(fn)
            traced = math.nan
            if engine == "native":
                tracemalloc.start()
                fn()
                traced = tracemalloc.get_traced_memory()[1] / 2**20
                tracemalloc.stop()
            rows.append(
                {
                    "engine": engine,
                    "n_beads": MEMORY_BEADS,
                    "damping": MEMORY_DAMPING,
                    "steps": steps,
                    "peak_increase_mib": mib,
                    "method": method,
                    "tracemalloc_peak_mib": traced,
                }
            )
            if progress:
                print(
                    f"memory {engine:>16} {steps:>8} steps: +{mib:.2f} MiB ({method})"
                    + (f", tracemalloc {traced:.3f} MiB" if engine == "native" else ""),
                    flush=True,
                )
    return pd.DataFrame(rows)


# --- linear ---------------------------------------------------------------------------------


def time_top_response(n_beads: int, n_frequencies: int, repeats: int = 3) -> float:
    """Best seconds of one top_response call over Omega in [0.01, 10] (damped scene)."""
    column = speed_scene(n_beads, "viscoelastic", 2).column
    omega = np.linspace(0.01, 10.0, n_frequencies) / column.time_scale
    top_response(column, "bead", omega[:2])
    best = math.inf
    for _ in range(repeats):
        start = time.perf_counter()
        h = top_response(column, "bead", omega)
        best = min(best, time.perf_counter() - start)
    if not np.all(np.isfinite(h)):
        raise RuntimeError(f"top_response at N = {n_beads} is not finite")
    return best


def linear_table(quick: bool) -> pd.DataFrame:
    rows = []
    for n in QUICK_LINEAR_SIZES if quick else LINEAR_SIZES:
        seconds = time_top_response(n, N_FREQUENCIES)
        rows.append(
            {
                "n_beads": n,
                "n_frequencies": N_FREQUENCIES,
                "seconds": seconds,
                "ns_per_bead_frequency": 1e9 * seconds / (n * N_FREQUENCIES),
            }
        )
    return pd.DataFrame(rows)


# --- the benchmark --------------------------------------------------------------------------


def speed_tables(workdir: Path, quick: bool, progress: bool):
    """(speed table, LAMMPS breakdown table): both engines on identical scenes."""
    version = lammps_engine.check_lammps()
    rows, breakdown = [], []
    if progress:
        print(
            f"{'N':>7} {'damping':>12} {'steps':>7} {'native ns':>10} {'LAMMPS ns':>10} "
            f"{'no-rec ns':>10} {'classic ns':>10} {'ratio':>7}",
            flush=True,
        )
    sizes = QUICK_SIZES if quick else SIZES
    for n in sizes:
        steps = steps_for(n, quick)
        repeats = 2 if (n <= 1000 and not quick) else 1
        for damping in DAMPINGS:
            scene = speed_scene(n, damping, steps)
            dt = schedule(scene.column, scene.drive, scene.run)[0]
            base = workdir / f"N{n}_{damping}"
            runs = {
                "recorded": _lammps_best(scene, base / "recorded", True, repeats),
                "norecord": _lammps_best(scene, base / "norecord", False, repeats),
                "classic": _lammps_best(
                    speed_scene(n, damping, steps, "gran/hertz/history"),
                    base / "classic",
                    True,
                    repeats,
                ),
            }
            if n == min(sizes):  # what the per-step fixed cost is: the drive's fix move
                runs["nodrive"] = _lammps_best(scene, base / "nodrive", False, repeats, ["drive"])
            native_s, native_cpu, native_z = time_native(scene, dt, steps)
            for variant, r in runs.items():
                if r["steps"] != steps or r["dt"] != dt:
                    raise RuntimeError(f"LAMMPS {variant} ran {r['steps']} steps at {r['dt']}")
                breakdown.append(
                    {
                        "n_beads": n,
                        "damping": damping,
                        "variant": variant,
                        "steps": steps,
                        "seconds": r["seconds"],
                    }
                    | {k: v for k, v in r.items() if k not in ("seconds", "steps")}
                )
            rec = runs["recorded"]
            bead_steps = n * steps
            row = {
                "n_beads": n,
                "damping": damping,
                "steps": steps,
                "dt": dt,
                "native_seconds": native_s,
                "lammps_seconds": rec["seconds"],
                "lammps_norecord_seconds": runs["norecord"]["seconds"],
                "lammps_classic_seconds": runs["classic"]["seconds"],
                "native_ns_per_bead_step": 1e9 * native_s / bead_steps,
                "lammps_ns_per_bead_step": 1e9 * rec["seconds"] / bead_steps,
                "lammps_norecord_ns_per_bead_step": 1e9 * runs["norecord"]["seconds"] / bead_steps,
                "lammps_classic_ns_per_bead_step": 1e9 * runs["classic"]["seconds"] / bead_steps,
                "ratio_lammps_over_native": rec["seconds"] / native_s,
                "ratio_norecord_over_native": runs["norecord"]["seconds"] / native_s,
                "ratio_loop_over_native": rec["loop_seconds"] / native_s,
                "native_cpu_seconds": native_cpu,
                "lammps_cpu_seconds": rec["cpu_seconds"],
                "ratio_cpu": rec["cpu_seconds"] / native_cpu,
                "lammps_cpu_use": rec["cpu_use"],
                "lammps_loop_seconds": rec["loop_seconds"],
                "lammps_setup_seconds": rec["seconds"] - rec["loop_seconds"],
                **{f"{s.lower()}_fraction": rec[f"{s.lower()}_fraction"] for s in SECTIONS},
                "neighbor_builds": rec["neighbor_builds"],
                "top_z_difference_m": native_z - rec["z_top"],
                "lammps_version": version,
            }
            rows.append(row)
            if progress:
                print(
                    f"{n:>7} {damping:>12} {steps:>7} {row['native_ns_per_bead_step']:>10.3f} "
                    f"{row['lammps_ns_per_bead_step']:>10.1f} "
                    f"{row['lammps_norecord_ns_per_bead_step']:>10.1f} "
                    f"{row['lammps_classic_ns_per_bead_step']:>10.1f} "
                    f"{row['ratio_lammps_over_native']:>7.0f}",
                    flush=True,
                )
    return pd.DataFrame(rows, columns=SPEED_COLUMNS), pd.DataFrame(breakdown)


def cost_model(n_beads, seconds, steps) -> tuple[float, float]:
    """Least-squares (relative) fit of seconds per step = a + b N: (a in s, b in s)."""
    n = np.asarray(n_beads, float)
    t = np.asarray(seconds, float) / np.asarray(steps, float)
    (a, b), *_ = np.linalg.lstsq(np.column_stack([1.0 / t, n / t]), np.ones_like(t), rcond=None)
    return float(a), float(b)


def _load() -> float:
    return os.getloadavg()[0] if hasattr(os, "getloadavg") else math.nan


def summary_text(
    speed: pd.DataFrame, breakdown: pd.DataFrame, memory: pd.DataFrame, linear: pd.DataFrame
) -> str:
    """Markdown: the table, the goal, and what bounds each engine, from the measurements."""
    lines = ["# Native vs LAMMPS on identical scenes", ""]
    load = _load()
    start = speed.attrs.get("load_start", math.nan)
    lines += [
        f"LAMMPS {speed['lammps_version'].iloc[0]}, one MPI rank; 1-minute load average "
        f"{start:.2f} at the start, {load:.2f} at the end, on {os.cpu_count()} cores "
        "(other processes running make the timings noisy). ns per bead-step; ratio = LAMMPS "
        "(deck as the engine runs it, recording z every step, wall time of the run "
        "command) / native.",
        "",
    ]
    lines += [
        "| N | damping | steps | native | LAMMPS | LAMMPS no record | LAMMPS classic "
        "| ratio | ratio (CPU time) | Pair | Modify | set-up share |",
        "|" + "---|" * 12,
    ]
    for r in speed.itertuples():
        lines.append(
            f"| {r.n_beads} | {r.damping} | {r.steps} | {r.native_ns_per_bead_step:.3g} | "
            f"{r.lammps_ns_per_bead_step:.3g} | {r.lammps_norecord_ns_per_bead_step:.3g} | "
            f"{r.lammps_classic_ns_per_bead_step:.3g} | {r.ratio_lammps_over_native:.0f} | "
            f"{r.ratio_cpu:.0f} | "
            f"{100 * r.pair_fraction:.0f} % | {100 * r.modify_fraction:.0f} % | "
            f"{100 * r.lammps_setup_seconds / r.lammps_seconds:.0f} % |"
        )
    big = speed[speed["n_beads"] >= 100]
    if len(big):
        worst = big.loc[big["ratio_lammps_over_native"].idxmin()]
        verdict = "met" if worst["ratio_lammps_over_native"] >= RATIO_GOAL else "NOT met"
        lines += [
            "",
            f"Goal (native >= {RATIO_GOAL:.0f} x faster per bead-step for N >= 100): "
            f"{verdict}; smallest ratio {worst['ratio_lammps_over_native']:.0f} at "
            f"N = {worst['n_beads']} ({worst['damping']}).",
        ]
    dz = np.abs(speed["top_z_difference_m"]).max()
    lines += [
        "",
        f"Same scene: the final top-bead heights of the two engines differ by at most {dz:.3g} m.",
    ]

    lines += ["", "## What bounds LAMMPS (measured)", ""]
    for damping in DAMPINGS:
        sub = speed[speed["damping"] == damping]
        for label, col in (
            ("recorded", "lammps_seconds"),
            ("no record", "lammps_norecord_seconds"),
            ("classic", "lammps_classic_seconds"),
        ):
            a, b = cost_model(sub["n_beads"], sub[col], sub["steps"])
            lines.append(
                f"- {damping}, {label}: {1e6 * a:.2f} us per step + "
                f"{1e9 * b:.1f} ns per bead-step (fit over N)."
            )
    rec = breakdown[breakdown["variant"] == "recorded"]
    large = rec[rec["n_beads"] >= 1000] if (rec["n_beads"] >= 1000).any() else rec
    small = rec[rec["n_beads"] == rec["n_beads"].min()]
    frac = {s: large[f"{s.lower()}_fraction"].median() for s in SECTIONS}
    per_bead = {
        s: (1e9 * large[f"{s.lower()}_seconds"] / (large["n_beads"] * large["steps"])).median()
        for s in SECTIONS
    }
    lines.append(
        f"- Breakdown at N >= {large['n_beads'].min()} (median): "
        + ", ".join(f"{s} {100 * frac[s]:.1f} % ({per_bead[s]:.2g} ns)" for s in SECTIONS)
        + " per bead-step."
    )
    per_step = {
        s: (1e6 * small[f"{s.lower()}_seconds"] / small["steps"]).median() for s in SECTIONS
    }
    lines.append(
        f"- Breakdown at N = {small['n_beads'].iloc[0]} (median), us per step: "
        + ", ".join(f"{s} {per_step[s]:.2f}" for s in SECTIONS)
        + "."
    )
    lines.append(
        f"- Pair alone: {per_bead['Pair']:.1f} ns per bead-step at large N (one contact per "
        "bead): a half neighbor list walked per atom, 3D distance and relative velocity, "
        "the GranularModel's sub-model objects (normal, damping, a tangential model with "
        "zero coefficients), forces and torques written to both atoms."
    )
    cls = breakdown[
        (breakdown["variant"] == "classic") & (breakdown["n_beads"].isin(large["n_beads"]))
    ]
    if len(cls):
        cls_ns = 1e9 * cls["pair_seconds"] / (cls["n_beads"] * cls["steps"])
        lines.append(
            f"- Pair with the classic gran/hertz/history style (its own loop, shear history): "
            f"{cls_ns.median():.1f} ns per bead-step."
        )
    lines.append(
        f"- Neighbor list rebuilds during the runs: {int(rec['neighbor_builds'].max())} "
        "at most (the beads move far less than half the skin; the lists are built once in "
        f"the run's set-up). Ghost atoms: {rec['ghosts'].max():g} (one rank), so Comm is "
        "a fixed per-step cost, no data moves."
    )
    keys = ["n_beads", "damping"]
    both = rec.merge(breakdown[breakdown["variant"] == "norecord"], on=keys, suffixes=("", "_n"))
    modify = (both["modify_seconds"] - both["modify_seconds_n"]) / both["steps"]
    wall = (both["seconds"] - both["seconds_n"]) / both["steps"]
    lines.append(
        "- Recording z (fix vector of an equal-style variable, every step): Modify grows by "
        f"{1e6 * modify.median():.2f} us per step (median; wall-time difference "
        f"{1e6 * wall.median():.2f} us per step, noisier)."
    )
    drive = both.merge(breakdown[breakdown["variant"] == "nodrive"], on=keys, suffixes=("", "_d"))
    if len(drive):
        cost = (drive["modify_seconds_n"] - drive["modify_seconds_d"]) / drive["steps"]
        lines.append(
            f"- The drive (fix move with two equal-style variables of time, evaluated every "
            f"step), measured by removing it at N = {drive['n_beads'].iloc[0]}: Modify falls "
            f"by {1e6 * cost.median():.2f} us per step (median): most of LAMMPS' fixed "
            "per-step cost."
        )
    setup = speed["lammps_setup_seconds"] / speed["lammps_seconds"]
    lines.append(
        f"- Run set-up inside the timed run command: {100 * setup.max():.1f} % at most "
        f"(at N = {speed.loc[setup.idxmax(), 'n_beads']})."
    )

    lines += ["", "## What bounds the native solver", ""]
    for damping in DAMPINGS:
        sub = speed[speed["damping"] == damping]
        a, b = cost_model(sub["n_beads"], sub["native_seconds"], sub["steps"])
        lines.append(
            f"- {damping}: {1e9 * a:.1f} ns per step + {1e9 * b:.3f} ns per bead-step (fit over N)."
        )
    lines.append(
        "- Per bead: one fused sweep (force, two half kicks, drift), one sqrt per bead "
        "vectorised 8 wide (a bare sqrt loop costs ~0.22 ns per element, "
        "benchmarks/bench_native.py); per step: the drive's cos and sin, the "
        "response accumulation and a health check every 16 steps."
    )

    lines += ["", "## Memory (peak RSS increase, MiB)", ""]
    lines += ["| engine | steps | MiB |", "|---|---|---|"]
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


def plot_speed(speed: pd.DataFrame, path: Path) -> None:
    plt = _pyplot()
    fig, (ax, axr) = plt.subplots(
        2, 1, figsize=(7, 7.5), sharex=True, gridspec_kw={"height_ratios": [2, 1]}
    )
    series = (
        ("native_ns_per_bead_step", "native", "C0", "o"),
        ("lammps_ns_per_bead_step", "LAMMPS (deck, recording)", "C3", "s"),
        ("lammps_norecord_ns_per_bead_step", "LAMMPS, no recording", "C1", "^"),
        ("lammps_classic_ns_per_bead_step", "LAMMPS gran/hertz/history", "C2", "v"),
    )
    styles = {"none": "-", "viscoelastic": "--"}
    for damping, style in styles.items():
        sub = speed[speed["damping"] == damping].sort_values("n_beads")
        for col, label, color, marker in series:
            ax.loglog(
                sub["n_beads"],
                sub[col],
                style,
                color=color,
                marker=marker,
                label=f"{label}, {damping}",
            )
        axr.loglog(
            sub["n_beads"],
            sub["ratio_lammps_over_native"],
            style,
            color="k",
            marker="o",
            label=f"LAMMPS / native, {damping}",
        )
    axr.axhline(RATIO_GOAL, color="0.5", lw=1, ls=":", label=f"goal {RATIO_GOAL:.0f}")
    ax.set_ylabel("time per bead-step (ns)")
    ax.set_title("Identical scenes: same N, steps and dt (one core)")
    ax.legend(fontsize=7, ncol=2)
    ax.grid(True, which="both", alpha=0.3)
    axr.set_xlabel("number of beads N")
    axr.set_ylabel("LAMMPS / native time per bead-step (-)")
    axr.legend(fontsize=7)
    axr.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_memory(memory: pd.DataFrame, path: Path) -> None:
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6, 4))
    labels = {
        "native": "native (simulate)",
        "lammps": "LAMMPS engine (run_lammps, recording z)",
        "lammps_norecord": "LAMMPS deck without recording",
    }
    for engine, sub in memory.groupby("engine", sort=False):
        ax.semilogx(sub["steps"], sub["peak_increase_mib"], "o-", label=labels.get(engine, engine))
    n = memory["n_beads"].iloc[0]
    ax.set_xlabel("run length (steps)")
    ax.set_ylabel("peak RSS increase (MiB)")
    ax.set_title(f"Response-only runs, N = {n}, {memory['damping'].iloc[0]}")
    ax.legend()
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def run_speed(out_dir, quick: bool, progress: bool = True) -> dict[str, pd.DataFrame]:
    """Run the benchmark; write the CSVs, figures and summary into out_dir (see the module)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    load_start = _load()
    warm_up_native()
    with tempfile.TemporaryDirectory(prefix="beadcol_speed_") as tmp:
        work = Path(tmp)
        speed, breakdown = speed_tables(work / "speed", quick, progress)
        memory = memory_table(work / "memory", quick, progress)
    linear = linear_table(quick)
    if progress:
        for r in linear.itertuples():
            print(f"linear N = {r.n_beads}, {r.n_frequencies} frequencies: {r.seconds:.4f} s")
    speed.attrs["load_start"] = load_start
    text = summary_text(speed, breakdown, memory, linear)
    speed.attrs["summary"] = text
    for name, frame in (
        ("speed", speed),
        ("lammps_breakdown", breakdown),
        ("memory", memory),
        ("linear_cost", linear),
    ):
        frame.to_csv(out / f"{name}.csv", index=False, float_format="%.6g")
    (out / "speed_summary.md").write_text(text)
    plot_speed(speed, out / "speed.png")
    plot_memory(memory, out / "memory.png")
    if progress:
        print(text)
    return {"speed": speed, "lammps_breakdown": breakdown, "memory": memory, "linear_cost": linear}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("out", type=Path, nargs="?", default=Path("benchmarks/out/speed"))
    parser.add_argument("--quick", action="store_true", help=f"N in {QUICK_SIZES}, few steps")
    args = parser.parse_args(argv)
    run_speed(args.out, args.quick)


if __name__ == "__main__":
    sys.exit(main())

"""Timing of one LAMMPS run, and what LAMMPS' log says about it (for the speed study).

``time_run(scene, workdir, remove=())`` renders the scene's deck into ``workdir`` as the
engine does, sets it up on a fresh instance, removes the named fixes, times the deck's run
commands alone (its script's run stage; wall and this thread's CPU seconds, so LAMMPS' run
set-up is included, the deck's rendering and the instance are not) and parses the log:
"Loop time", the "MPI task timing breakdown" (seconds and fractions per section), CPU use,
neighbor-list builds, ghost atoms and LAMMPS' memory estimate (MiB).
"""

from __future__ import annotations

import math
import re
import time
from collections.abc import Sequence
from pathlib import Path

from beadcol.harness.engines.lammps.inputs import render
from beadcol.harness.engines.lammps.library import open_deck, run_deck
from beadcol.harness.scene import Scene

SECTIONS = ("Pair", "Neigh", "Comm", "Output", "Modify", "Other")

_LOOP = re.compile(r"^Loop time of (\S+) on (\d+) procs for (\d+) steps with (\d+) atoms", re.M)
_CPU = re.compile(r"^(\S+)% CPU use", re.M)
_BUILDS = re.compile(r"^Neighbor list builds = (\d+)", re.M)
_GHOSTS = re.compile(r"^Nghost:\s+(\S+)", re.M)
_MEMORY = re.compile(r"^Per MPI rank memory allocation \(min/avg/max\) = \S+ \| (\S+)", re.M)


def parse_log(text: str) -> dict:
    """Parse a LAMMPS log: the timing summaries of its runs (``post yes``), added up.

    Returns the loop time (s) summed over the runs (a ramped deck's two), the number of
    ranks, per section its seconds summed and its fraction of the summed loop time, CPU use
    (fraction, weighted by loop time), neighbor-list builds (summed; -1 when a run does not
    say), ghost atoms and
    LAMMPS' memory estimate per rank (MiB) of the last run. ValueError when a run has no
    timing breakdown.
    """
    loops = list(_LOOP.finditer(text))
    if not loops:
        raise ValueError("no 'Loop time' line in the LAMMPS log")
    ends = [found.start() for found in loops[1:]] + [len(text)]
    out = {"loop_seconds": 0.0, "procs": int(loops[-1].group(2))}
    out |= {f"{s.lower()}_seconds": 0.0 for s in SECTIONS}
    cpu, builds = 0.0, []
    for found, end in zip(loops, ends, strict=True):
        block = text[found.start() : end]
        loop = float(found.group(1))
        out["loop_seconds"] += loop
        head = block.find("MPI task timing breakdown")
        if head < 0:
            raise ValueError("no 'MPI task timing breakdown' in the LAMMPS log (run without post?)")
        seen = set()
        for line in block[head:].splitlines()[3:]:
            fields = [f.strip() for f in line.split("|")]
            if len(fields) != 6 or fields[0] not in SECTIONS:
                break
            out[f"{fields[0].lower()}_seconds"] += float(fields[2])
            seen.add(fields[0])
        missing = [s for s in SECTIONS if s not in seen]
        if missing:
            raise ValueError(f"section {missing[0]} missing from the LAMMPS timing breakdown")
        use = _CPU.search(block)
        cpu += loop * (float(use.group(1)) / 100.0 if use else math.nan)
        built = _BUILDS.search(block)
        builds.append(int(built.group(1)) if built else None)
        ghosts = _GHOSTS.search(block)
        out["ghosts"] = float(ghosts.group(1)) if ghosts else math.nan
    for section in SECTIONS:
        name = section.lower()
        out[f"{name}_fraction"] = out[f"{name}_seconds"] / out["loop_seconds"]
    out["cpu_use"] = cpu / out["loop_seconds"]
    out["neighbor_builds"] = -1 if None in builds else sum(builds)
    memory = list(_MEMORY.finditer(text[: loops[-1].start()]))
    out["lammps_memory_mib"] = float(memory[-1].group(1)) if memory else math.nan
    return out


def fixes_to_remove(setup: str, remove: Sequence[str]) -> list[str]:
    """Return the deck's fixes among ``remove``, each followed by the ones that serve it.

    Those are named ``NAME_*``: ``record_window`` feeds ``record``, ``drive_phase`` leads
    ``drive``; they are removed after it.
    """
    fixes = re.findall(r"^fix\s+(\S+)\s", setup, re.M)
    out = []
    for name in remove:
        for fix in [f for f in fixes if f == name] + [f for f in fixes if f.startswith(f"{name}_")]:
            if fix not in out:
                out.append(fix)
    return out


def time_run(scene: Scene, workdir: Path, remove: Sequence[str] = ()) -> dict:
    """Time the run command of the scene's deck on a fresh LAMMPS instance.

    ``remove``: fixes of the deck to remove before the run, where the deck has them, with the
    fixes that serve them (``fixes_to_remove``; a diagnostic of their cost: ``record`` records
    the heights, ``drive`` moves the driven bead). Returns ``seconds`` and ``cpu_seconds`` of
    the deck's run commands, ``steps``, ``dt`` (s), ``z_top`` (the top bead's final height, m);
    ``breakdown``, the parsed log; ``columns``, this engine's columns of the speed table;
    ``compare``, further timings of the run (s) to compare with other engines: ``loop``,
    LAMMPS' loop time.
    """
    workdir = Path(workdir)
    deck = render(scene, workdir)
    log = workdir / "log.lammps"
    lmp = open_deck(deck, log)
    try:
        for fix in fixes_to_remove(deck.setup, remove):
            lmp.command(f"unfix {fix}")
        start, cpu = time.perf_counter(), time.thread_time()
        run_deck(lmp, deck)
        seconds, cpu = time.perf_counter() - start, time.thread_time() - cpu
        z_top = float(lmp.extract_variable("ztop"))
    finally:
        lmp.close()
    info = parse_log(log.read_text(errors="replace"))
    name = "lammps"
    columns = {
        f"{name}_cpu_use": info["cpu_use"],
        f"{name}_loop_seconds": info["loop_seconds"],
        f"{name}_setup_seconds": seconds - info["loop_seconds"],
        **{f"{s.lower()}_fraction": info[f"{s.lower()}_fraction"] for s in SECTIONS},
        "neighbor_builds": info["neighbor_builds"],
    }
    return {
        "seconds": seconds, "cpu_seconds": cpu, "steps": deck.steps, "dt": deck.dt,
        "z_top": z_top, "breakdown": info, "columns": columns,
        "compare": {"loop": info["loop_seconds"]},
    }  # fmt: skip

"""Speed: the study's engines on identical scenes (same N, steps and dt), one core.

``run(settings, out, quick)`` (``beadcol bench --only speed``) takes the study from the
package data ``data/studies/speed.toml`` (engines, scenes, how each engine is timed) and
writes into ``out``:

- ``speed.csv``: per N and damping, seconds and ns per bead-step of every engine and variant,
  the ratios to the reference engine (wall and CPU time), and the columns the engines'
  timing functions (``Engine.time_run``) add;
- ``ENGINE_breakdown.csv`` for an engine whose timing function returns a breakdown (LAMMPS:
  its log's timing per section): one row per timed run;
- ``memory.csv``: peak RSS increase (MiB) against run length;
- ``linear_cost.csv``: seconds of the discrete linear response over a frequency grid;
- ``codes.csv``: every code on one scene they all express;
- ``speed.png``, ``memory.png`` and ``speed_summary.md`` (the measured numbers; also in
  ``tables["speed"].attrs["summary"]``).

Times in seconds (ns per bead-step in the table). README, "Speed", tells what is timed.
Modules: ``setup`` (settings, scenes), ``timing`` (runs, tables), ``memory``, ``summary``
(Markdown, figures).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

from beadcol.harness.studies.speed.memory import memory_table
from beadcol.harness.studies.speed.setup import KEYS, SpeedStudy, available, load_study
from beadcol.harness.studies.speed.summary import (
    _load,
    codes_text,
    plot_memory,
    plot_speed,
    summary_text,
)
from beadcol.harness.studies.speed.timing import codes_table, linear_table, speed_tables, warm_up
from beadcol.harness.studies.study import Outcome

__all__ = ["KEYS", "run"]


def run(settings: dict, out: Path, quick: bool = False, progress: bool = True) -> Outcome:
    """Run the study; write the CSVs, figures and summary into out (see the module)."""
    study = available(load_study(settings))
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
    figures = [plot_speed(study, speed, out / "speed.png"),
               plot_memory(study, memory, out / "memory.png")]  # fmt: skip
    if progress:
        print(text)
    line, passed = verdict(study, speed)
    return Outcome(frames, figures, line, passed)


def verdict(study: SpeedStudy, speed) -> tuple[str, bool]:
    """Return the verdict line (the smallest ratio to each external code) and the goal met."""
    goal, from_n = study.data.get("ratio_goal"), study.data.get("goal_from_beads", 0)
    big = speed[speed["n_beads"] >= from_n]
    ratios = {e: float(big[f"ratio_{e}_over_{study.reference}"].min()) for e in study.externals
              if len(big)}  # fmt: skip
    passed = not goal or all(r >= goal for r in ratios.values())
    said = ", ".join(f"{study.label(e)} {r:.0f}" for e, r in ratios.items()) or "no external code"
    goal_text = f" (goal {goal:g} from N = {from_n}: {'met' if passed else 'NOT met'})"
    return f"speed: {study.label(study.reference)} faster per bead-step than {said} x" + (
        goal_text if goal else ""), passed  # fmt: skip

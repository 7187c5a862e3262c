"""The stability suite's run: every scene on its engines, the checked one in a worker thread.

``run_suite`` writes ``stability.csv``: one row per scene and engine, with a status (ok,
failed, refused, skipped), a verdict and the measured numbers.
"""

from __future__ import annotations

import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pandas as pd

from beadcol.harness.engines import get, run_engine, scene_from_dict
from beadcol.harness.output import write_table
from beadcol.harness.reader import InputError
from beadcol.harness.studies.stability.judge import _bead_steps, _checked_task, step_limits
from beadcol.harness.studies.stability.rows import (
    COLUMN_ORDER,
    LAST_COLUMNS,
    _simple_row,
    checked_row,
    compared_row,
)
from beadcol.harness.studies.stability.scenes import Suite, load_suite


def unavailable(engine: str, label: str) -> str:
    """'' when the engine can run here, else the reason (from its ``unavailable``)."""
    try:
        return get(engine).unavailable()
    except Exception as err:  # noqa: BLE001 - any start-up failure: skip the engine
        return f"{label} does not start: {type(err).__name__}: {err}"


def run_suite(settings: dict, out_dir: Path, quick: bool, progress: bool = True,
              suite: Suite | None = None) -> pd.DataFrame:  # fmt: skip
    """Run every scene of the suite; write ``out_dir/stability.csv`` and return the table.

    ``suite``: the scenes to run (default: ``load_suite(settings)``, the shipped files). The
    checked engine's runs (with their accuracy checks) go to one worker thread (the numba
    kernels release the GIL) while the external engines run one at a time in the calling
    thread.
    """
    suite = load_suite(settings) if suite is None else suite
    out_dir.mkdir(parents=True, exist_ok=True)
    mode = "quick" if quick else "full"
    budget = suite.budget[mode]

    def say(text: str) -> None:
        if progress:
            print(f"[stability {mode}] {text}", file=sys.stderr, flush=True)

    externals = dict.fromkeys(e for sc in suite.scenes for e in sc.compared)
    missing = {e: unavailable(e, suite.label(e)) for e in externals}
    plans = []  # (suite scene, data, scene or None, refusal message or skip reason)
    for sc in suite.scenes:
        data = sc.data(quick)
        if data is None:
            plans.append((sc, None, None, f"full run only: {sc.full_only}"))
            continue
        try:
            scene = scene_from_dict(data, f"stability:{sc.name}")
        except InputError as err:
            plans.append((sc, data, None, str(err)))
            continue
        plans.append((sc, data, scene, ""))

    rows: dict[tuple[str, str], dict] = {}
    checked = {}
    # longest checked work first, so that it overlaps the external runs
    order = sorted((p for p in plans if p[2] is not None), key=lambda p: -_bead_steps(p[2]))
    with ThreadPoolExecutor(max_workers=1) as pool:
        for sc, data, scene, _ in order:
            checked[sc.name] = pool.submit(_checked_task, sc.checked, data, scene, sc.quantity)
        external_rows: dict[tuple[str, str], dict | tuple[str, str]] = {}
        for sc, _, scene, _ in plans:
            if scene is None:
                continue
            for engine in sc.compared:
                label = suite.label(engine)
                seconds, steps = suite.estimate(engine, scene)
                if missing[engine]:
                    external_rows[sc.name, engine] = ("skipped", f"skipped: {missing[engine]}")
                elif seconds > budget:
                    external_rows[sc.name, engine] = (
                        "skipped",
                        f"skipped: the {label} run would take about {seconds:.3g} s ({steps} "
                        f"steps of {scene.column.n_beads + 1} atoms), above the {mode} mode's "
                        f"budget of {budget:g} s per run",
                    )
                else:
                    say(f"{sc.name}: {label}, {steps} steps (about {seconds:.2g} s)")
                    erow, _ = run_engine(engine, scene, out_dir / engine)
                    external_rows[sc.name, engine] = erow
                    say(f"{sc.name}: {label} {erow['status']} in {erow['wall_time_s']:.3g} s")
        for sc, _, scene, _ in plans:
            if scene is None:
                continue
            try:
                out = checked[sc.name].result()
                say(
                    f"{sc.name}: {suite.label(sc.checked)} done ({len(out.runs)} runs, "
                    f"{out.seconds:.3g} s)"
                )
                limits = step_limits(scene)
                rows[sc.name, sc.checked] = checked_row(suite, sc, scene, out, limits)
                for engine in sc.compared:
                    got = external_rows.get((sc.name, engine))
                    if isinstance(got, tuple):
                        rows[sc.name, engine] = (
                            _simple_row(sc, scene, engine, got[0], got[1], got[1]) | limits
                        )
                    elif got is not None:
                        rows[sc.name, engine] = compared_row(
                            suite, sc, scene, engine, got, out, limits
                        )
            except Exception as err:  # noqa: BLE001 - every scene and engine must have a row
                msg = f"internal error of the suite: {type(err).__name__}: {err}"
                for engine in sc.engines:
                    rows.setdefault(
                        (sc.name, engine),
                        _simple_row(sc, scene, engine, "failed", msg, f"failed: {msg}"),
                    )

    table = []
    for sc, data, _, reason in plans:
        for engine in sc.engines:
            if (sc.name, engine) in rows:
                table.append(rows[sc.name, engine])
            elif data is None:
                table.append(
                    _simple_row(
                        sc, None, engine, "skipped", f"skipped: {reason}", f"skipped: {reason}"
                    )
                )
            else:
                table.append(_simple_row(sc, None, engine, "refused", reason, f"refused: {reason}"))
    frame = pd.DataFrame(table)
    order_ = COLUMN_ORDER + list(suite.columns) + LAST_COLUMNS
    columns = [c for c in order_ if c in frame.columns]
    frame = frame[columns + [c for c in frame.columns if c not in columns]]
    write_table(out_dir / "stability.csv", frame)
    say(f"wrote {out_dir / 'stability.csv'}")
    return frame

"""``beadcol run`` and ``beadcol compare``: one scene on one or more engines."""

from __future__ import annotations

import math
from pathlib import Path

from beadcol.harness.cli.terminal import (
    EXIT_CHECK,
    EXIT_OK,
    say,
)
from beadcol.harness.output import probe_folder
from beadcol.harness.reader import InputError


def _campaign_folder(folder: Path) -> bool:
    return (folder / "campaign.toml").exists()


def _load_scene(args):
    from beadcol.harness.engines import load_scene
    from beadcol.harness.shipped import locate

    path, source = locate("scene", args.scene)
    return load_scene(path, args.set, source)


def _run_engines(scene, engines, workdir, progress=True):
    from beadcol.harness.engines import run_engine

    rows, trajectories = [], {}
    for name in engines:
        row, traj = run_engine(name, scene, workdir, progress)
        rows.append(row)
        if traj is not None:
            trajectories[name] = (traj, row["dt"])
        estimate = row.get("error_estimate", float("nan"))
        say(f"{name:>7}: {row['status']:6} R^-1 = {row['reciprocal_response']:.10g}"
            f"  spread = {row['response_spread']:.2g}"
            + (f"  error ~ {estimate:.2g}" if math.isfinite(estimate) else "")
            + f"  {row['wall_time_s']:.3g} s"
            + (f"  ({row['message']})" if row["message"] else ""))  # fmt: skip
    return rows, trajectories


def cmd_run(args) -> int:
    """Run one scene on the engines named; write the rows (and trajectories)."""
    from beadcol.harness import engines
    from beadcol.harness.engines import rows_frame
    from beadcol.harness.output import probe_file, write_table, write_trajectory

    for name in args.engine:
        engines.get(name)
    scene = _load_scene(args)
    out = Path(args.out or f"{Path(args.scene).stem}_results.csv")
    if out.exists() and Path(args.scene).exists() and out.samefile(args.scene):
        raise InputError(f"--out: {out} is the scene file itself")
    if out.is_dir():
        raise InputError(f"--out: {out} is a folder; give a CSV file name")
    if _campaign_folder(out.parent):
        raise InputError(f"--out: {out.parent} is a campaign folder (beadcol sweep's); "
                         "give a file elsewhere")  # fmt: skip
    probe_file(out, "--out")  # a file made and removed there: before the run, not after
    rows, trajectories = _run_engines(scene, args.engine or [engines.names()[0]], out.parent)
    write_table(out, rows_frame(rows))  # an OSError names out (atomic_write_text)
    for name, (z, dt) in trajectories.items():
        write_trajectory(out.with_name(f"{out.stem}_trajectory_{name}.csv"), z, dt)
    say(f"wrote {out}")
    return EXIT_CHECK if any(r["status"] == "failed" for r in rows) else EXIT_OK


def cmd_compare(args) -> int:
    """Run engines (default: every one) on one scene; write rows, agreement, the figure."""
    from beadcol.harness.campaigns.store import FolderLock

    scene = _load_scene(args)
    out = Path(args.out or f"{Path(args.scene).stem}_compare")
    if _campaign_folder(out):
        raise InputError(f"--out: {out} is a campaign folder (beadcol sweep's); give another")
    probe_folder(out, "--out")
    with FolderLock(out, "beadcol compare"):
        return _compare(scene, out, args.engine or _expressing(scene))


def _expressing(scene) -> list[str]:
    """Every engine that can run here and express the scene (saying which are left out)."""
    from beadcol.harness import engines

    out = []
    for name in engines.names():
        cls = engines.get(name)
        why = cls.unavailable() or cls.lacks(scene)
        if why:
            say(f"{name:>7}: left out: {why}")
        else:
            out.append(name)
    return out


def _compare(scene, out: Path, names: list[str]) -> int:
    from beadcol.harness.engines import rows_frame
    from beadcol.harness.output import write_table, write_trajectory
    from beadcol.harness.report.agreement import agreement
    from beadcol.harness.report.figures import scene_response_figure
    from beadcol.harness.report.verdict import line as verdict_line
    from beadcol.harness.report.verdict import worst
    from beadcol.harness.report.verdict_figures import matrix_figure, trajectory_figure

    rows, trajectories = _run_engines(scene, names, out)
    write_table(out / "results.csv", rows_frame(rows))
    table = agreement(rows, {k: z for k, (z, _) in trajectories.items()}, scene.drive.amplitude)
    write_table(out / "agreement.csv", table)
    for name, (z, dt) in trajectories.items():
        write_trajectory(out / f"trajectory_{name}.csv", z, dt)
    scene_response_figure(scene, rows, out / "response.png")
    written = ["results.csv", "agreement.csv", "response.png"]
    if trajectories:
        trajectory_figure(trajectories, scene.drive.amplitude, out / "trajectories.png")
        written.append("trajectories.png")
    if len(table):
        matrix_figure(table, out / "matrix.png")
        written.append("matrix.png")
        say(_pairs_text(table))
    say(f"wrote {out}/{', '.join(written)}")
    gating = table[table.gates] if len(table) else table
    failing = gating[~gating.passed] if len(table) else table
    first = worst(failing) if len(failing) else None
    first = None if first is None else first.to_dict() | {"case": scene.scene_id}
    say(verdict_line(len(failing), len(gating), first))
    failed_rows = any(r["status"] == "failed" for r in rows)
    return EXIT_CHECK if failed_rows or len(failing) else EXIT_OK


def _pairs_text(table) -> str:
    """Return the agreement of each pair, one line each: the numbers against their tolerances."""
    lines = [f"{'pair':<34} {'relation':<22} {'rel. diff':>10} {'x tol':>8} "
             f"{'phase rad':>10} {'x tol':>8}  verdict"]  # fmt: skip
    for _, r in table.iterrows():
        verdict = ("pass" if r.passed else "FAIL") if r.gates else (
            "informs" + ("" if r.passed else " (outside)"))  # fmt: skip
        lines.append(
            f"{r.engine_a + ' vs ' + r.engine_b:<34} {r.relation:<22} "
            f"{r.relative_difference:>10.2e} {r.scaled_error:>8.2g} "
            f"{r.phase_difference_rad:>10.2e} {r.phase_scaled_error:>8.2g}  {verdict}"
        )
    return "\n".join(lines)

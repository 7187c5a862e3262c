"""The ``beadcol`` command line.

Exit 0 success; 1 a run failed or a check did not pass; 2 bad input (one line on standard
error naming the file and the key, nothing written); 130 interrupted (Ctrl-C).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path

from beadcol.harness import studies
from beadcol.harness.campaigns.sweep import SweepStopped
from beadcol.harness.output import OutputError, probe_folder
from beadcol.harness.scene import SceneError

EXIT_OK, EXIT_CHECK, EXIT_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, as every bad input
        self.exit(EXIT_INPUT, f"beadcol: {message}\n")


def say(text: str) -> None:
    """Print a line on standard output; a closed pipe (``| head``) does not stop the work."""
    try:
        print(text, flush=True)  # the one print to standard output
    except BrokenPipeError:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())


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
        raise SceneError(f"--out: {out} is the scene file itself")
    if out.is_dir():
        raise SceneError(f"--out: {out} is a folder; give a CSV file name")
    if _campaign_folder(out.parent):
        raise SceneError(f"--out: {out.parent} is a campaign folder (beadcol sweep's); "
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
        raise SceneError(f"--out: {out} is a campaign folder (beadcol sweep's); give another")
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


def cmd_sweep(args) -> int:
    """Run a campaign into its results folder (only the cases not there yet)."""
    from beadcol.harness.campaigns.sweep import check_workers, sweep

    check_workers(args.workers)
    campaign = _load_campaign(args.campaign)
    rows = sweep(campaign, args.out, args.workers, args.scheduler, args.retry_failed,
                 new_versions=args.new_versions)  # fmt: skip
    failed = sum(r["status"] == "failed" for r in rows)
    unsteady = sum(r["status"] == "unsteady" for r in rows)
    also = f", {unsteady} unsteady" if unsteady else ""
    say(f"{len(rows)} cases, {failed} failed runs{also}: wrote "
        f"{Path(args.out) / 'results.csv'} (the verdict: beadcol report {args.out})")  # fmt: skip
    return EXIT_CHECK if failed else EXIT_OK


def _load_campaign(text: str, engines: list[str] | None = None):
    from beadcol.harness.campaigns.campaign import load_campaign
    from beadcol.harness.shipped import locate

    path, _ = locate("campaign", text)
    return load_campaign(path, engines)


def cmd_regress(args) -> int:
    """Rerun a campaign against a baseline, or write the baseline (--update)."""
    from beadcol.harness.campaigns.regress import (
        compare,
        make_baseline,
        read_baseline,
        reference_of,
    )
    from beadcol.harness.campaigns.sweep import check_workers, sweep
    from beadcol.harness.output import write_table
    from beadcol.harness.shipped import locate

    check_workers(args.workers)
    campaign = _load_campaign(args.campaign)
    if args.update:
        reference = reference_of(campaign.engines, args.reference)
        probe_folder(Path(args.baseline).parent, "--baseline")
    else:
        path, source = locate("baseline", args.baseline)
        baseline = read_baseline(path, source)
        reference = str(baseline.reference_engine.iloc[0])
        if args.against:  # another build in the reference's place
            from beadcol.harness import engines

            engines.get(args.against)
            swapped = [args.against if e == reference else e for e in campaign.engines]
            campaign = _load_campaign(args.campaign, swapped)
    suffix = f"_{args.against}" if args.against and not args.update else ""
    out = Path(args.out or f"regress_{campaign.name}{suffix}")
    rows = sweep(campaign, out, args.workers, args.scheduler, new_versions=args.new_versions)
    if args.update:
        try:
            baseline = make_baseline(rows, reference)
        except ValueError as err:  # the reference failed on a case: no baseline of it
            return _fail(f"no baseline written: {err}", EXIT_CHECK)
        write_table(args.baseline, baseline)
        say(f"wrote the baseline {args.baseline}")
        return EXIT_OK
    table = compare(baseline, rows, args.against)
    write_table(out / "regression.csv", table)
    from beadcol.harness.report import verdict, versions_of

    summary = verdict.regression_summary(table, reference, versions_of(out), campaign.name,
                                         str(out))  # fmt: skip
    verdict.write(out, summary, verdict.regression_junit(table, campaign.name))
    from beadcol.harness.report.verdict_figures import regression_figure

    regression_figure(table, out / "regression.png")
    versions = sorted({str(v) for v in baseline.reference_version})
    now = args.against or reference
    current = sorted({str(r["engine_version"]) for r in rows if r["engine"] == now})
    say(f"{reference}: baseline {', '.join(versions)}; {now} now {', '.join(current) or '-'}")
    moved = table[table.moved]
    if len(moved):
        cols = ["case", "engine", "quantity", "baseline", "now", "difference", "rtol", "atol",
                "why"]  # fmt: skip
        say(moved[cols].to_string(index=False, float_format=lambda x: f"{x:.6g}"))
        say(f"REGRESSION: {len(moved)} of {len(table)} checks left their tolerance "
            f"(table in {out / 'regression.csv'})")  # fmt: skip
        return EXIT_CHECK
    say(f"all {len(table)} checks within tolerance ({out / 'regression.csv'})")
    return EXIT_OK


def cmd_check(args) -> int:
    """Verify a campaign folder; one line per problem."""
    from beadcol.harness.report.check import check_folder

    if args.rerun is not None and args.rerun < 1:
        raise SceneError(f"--rerun: must be at least 1 case, got {args.rerun}")
    if args.seed is not None and not args.rerun:
        raise SceneError("--seed: chooses the cases of --rerun; give --rerun K with it")
    problems, summary = check_folder(Path(args.folder), args.campaign and Path(args.campaign),
                                     args.rerun or 0, args.seed, args.case, say)  # fmt: skip
    for line in problems:
        say(f"PROBLEM: {line}")
    say(summary)
    return EXIT_CHECK if problems else EXIT_OK


def cmd_report(args) -> int:
    """Write the report's verdict, tables and figures of a campaign folder; exit 1 on FAIL."""
    from beadcol.harness.report import report

    written, summary = report(args.folder)
    for path in written:
        say(f"wrote {path}")
    say(summary["line"])
    return EXIT_CHECK if summary["verdict"] == "fail" else EXIT_OK


STUDIES = studies.STUDIES  # name -> Study, in the order `beadcol bench` runs them
STUDY_SECONDS = {name: study.seconds for name, study in STUDIES.items()}  # (full, --quick)


def cmd_bench(args) -> int:
    """Run the studies (precision ... workprecision, estimates) into --out."""
    out = Path(args.out)
    probe_folder(out, "--out")
    if not args.only:  # how long, before it starts

        def about(seconds: float) -> str:
            minutes = seconds / 60
            return f"about {seconds:.0f} s" if seconds < 120 else f"about {minutes:.0f} minutes"

        full, quick = (sum(t[i] for t in STUDY_SECONDS.values()) for i in (0, 1))
        this, other = (about(quick), f"in full: {about(full)}") if args.quick else (
            about(full), f"--quick: {about(quick)}")  # fmt: skip
        say(f"running {len(STUDIES)} studies{' (--quick)' if args.quick else ''}: "
            f"{', '.join(STUDIES)}; {this} on 2 cores ({other}); --only NAME runs one")  # fmt: skip
    for name in args.only or STUDIES:
        say(f"--- {name} ---")
        studies.run_study(name, out, quick=args.quick)
    say(f"wrote the studies into {out}")
    return EXIT_OK


def _program_lines(cls, shown: list[str]) -> list[str]:
    """Lines of ``beadcol info`` on the programs an engine runs (none for in-process engines).

    An engine whose class runs an external command (``commands``, its programs resolved by
    ``shutil.which``; the configured words in ``command`` when it has them, an engines file's
    engine): the command as configured (unless ``shown``, its ``info`` lines, has it), then
    each program (the first word, and every later word that resolved: an MPI launcher's
    program) with its absolute path, or ``not found``.
    """
    import shlex
    import shutil

    commands = getattr(cls, "commands", None)
    try:
        resolved = [str(word) for word in commands()] if callable(commands) else []
    except Exception as err:  # noqa: BLE001 - one engine's trouble, the others listed
        return [f"command: cannot be resolved: {err}"]
    if not resolved:
        return []
    given = [str(word) for word in getattr(cls, "command", None) or ()]
    if len(given) != len(resolved):  # a built-in: its programs are looked up by name
        given = [os.path.basename(w) if os.path.isabs(w) and shutil.which(os.path.basename(w))
                 == w else w for w in resolved]  # fmt: skip
    programs = [0] + [i for i in range(1, len(given)) if resolved[i] != given[i]]
    out = [] if any(s.startswith("command:") for s in shown) else [f"command: {shlex.join(given)}"]
    for i in programs:
        found = os.path.isabs(resolved[i]) and os.access(resolved[i], os.X_OK)
        out.append(f"path of {given[i]}: {resolved[i] if found else 'not found'}")
    return out


def cmd_info(args) -> int:
    """Print each engine: its version, or why it cannot run here, and what it adds.

    Engines that run an external command also print it as configured and the absolute path
    of each of its programs (``shutil.which``), or ``not found``.
    """
    from beadcol.harness import engines

    missing = 0
    for name in engines.names():
        try:
            cls = engines.get(name)
            why = cls.unavailable()
        except Exception as err:  # noqa: BLE001 - one engine's trouble, the others listed
            say(f"{name:>8}: unavailable: {err}")
            missing += 1
            continue
        if why:
            say(f"{name:>8}: unavailable: {why}")
            shown = []
            if getattr(cls, "command_text", None) and cls.command_text():  # which one failed
                shown = [f"runs: {cls.command_text()}"]
            for line in shown + _program_lines(cls, shown):
                say(f"{'':>10}{line}")
            missing += 1
            continue
        version = cls.version()
        say(f"{name:>8}: {cls.description}" + (f" ({version})" if version else ""))
        shown = list(cls.info())
        for line in shown + _program_lines(cls, shown):
            say(f"{'':>10}{line}")
    return EXIT_CHECK if missing else EXIT_OK


def cmd_list(args) -> int:
    """List the shipped scenes, campaigns and baselines, by name."""
    from beadcol.harness.shipped import KINDS, names

    for kind in KINDS:
        say(f"{kind}s: {', '.join(names(kind))}")
    return EXIT_OK


def cmd_copy(args) -> int:
    """Copy shipped files into a folder, to edit."""
    from beadcol.harness.shipped import copy

    for name in args.names:
        say(f"wrote {copy(name, Path(args.to))}")
    return EXIT_OK


def _execution(p) -> None:
    """Add the options of running a campaign: workers, scheduler, versions."""
    p.add_argument("--workers", type=int, help="local worker processes (default: all cores)")
    p.add_argument("--scheduler", help="address of a Dask scheduler (tcp://host:8786)")
    p.add_argument("--new-versions", action="store_true",
                   help="resume a folder made with other versions (rows keep theirs)")  # fmt: skip


def build_parser() -> argparse.ArgumentParser:
    """Return the argument parser of every command."""
    from beadcol import __version__

    parser = _Parser(prog="beadcol", description=__doc__)
    parser.add_argument("--version", action="version", version=f"beadcol {__version__}")
    parser.add_argument(
        "--engines", metavar="FILE", help="an engines file naming more engines (LAMMPS executables)"
    )
    parser.add_argument("--no-progress", action="store_true", help="draw no progress bars "
                        "(they are off anyway when standard error is not a terminal)")  # fmt: skip
    parser.add_argument("--debug", action="store_true",
                        help="an internal error prints its traceback, then its line")  # fmt: skip
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    p = sub.add_parser("run", help="run one scene on one or more engines")
    p.add_argument("scene", help="a scene file, or the name of a shipped scene")
    p.add_argument("--engine", action="append", default=[],
                   help="an engine (beadcol info lists them; default: the first)")  # fmt: skip
    p.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE")
    p.add_argument("--out", help="result CSV (default SCENE_results.csv)")
    p.set_defaults(func=cmd_run)
    p = sub.add_parser("compare", help="engines on one scene and their agreement")
    p.add_argument("scene", help="a scene file, or the name of a shipped scene")
    p.add_argument("--engine", action="append", default=[],
                   help="an engine (repeatable; default: every engine)")  # fmt: skip
    p.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE")
    p.add_argument("--out", help="output folder (default SCENE_compare)")
    p.set_defaults(func=cmd_compare)
    p = sub.add_parser("sweep", help="run a campaign (resumable: only missing cases run)")
    p.add_argument("campaign", help="a campaign file, or the name of a shipped campaign")
    p.add_argument("--out", required=True, help="results folder")
    _execution(p)
    p.add_argument("--retry-failed", action="store_true", help="rerun the failed cases too")
    p.set_defaults(func=cmd_sweep)
    p = sub.add_parser("check", help="verify a campaign folder: every case once, valid, tables")
    p.add_argument("folder")
    p.add_argument("--campaign", help="the campaign file (default: DIR/campaign.toml; give it "
                   "when its scene path is relative to where the campaign file lives)")  # fmt: skip
    p.add_argument("--rerun", type=int, metavar="K", help="rerun K cases in a temporary folder "
                   "and compare them with their stored rows (the --case ones, then at "
                   "random)")  # fmt: skip
    p.add_argument("--seed", type=int, metavar="S", help="with --rerun: the seed of the random "
                   "choice (printed when not given)")  # fmt: skip
    p.add_argument("--case", action="append", default=[], metavar="KEY",
                   help="rerun this case (its key, the name of cases/KEY.json; "
                   "repeatable)")  # fmt: skip
    p.set_defaults(func=cmd_check)
    p = sub.add_parser("report", help="tables (CSV) and figures (PNG) from a campaign folder")
    p.add_argument("folder")
    p.set_defaults(func=cmd_report)
    p = sub.add_parser("regress", help="rerun a campaign against a baseline of a reference code")
    p.add_argument("campaign", help="a campaign file, or the name of a shipped campaign")
    p.add_argument("--baseline", required=True, help="baseline CSV (or a shipped name)")
    p.add_argument("--reference", help="with --update: the reference engine (default: the "
                   "campaign's only external engine)")  # fmt: skip
    p.add_argument("--out", help="results folder (default regress_NAME)")
    _execution(p)
    p.add_argument("--update", action="store_true", help="write the baseline from this run")
    p.add_argument("--against", metavar="ENGINE", help="run ENGINE (another build of the "
                   "reference code) in the reference's place, against its values")  # fmt: skip
    p.set_defaults(func=cmd_regress)
    p = sub.add_parser("bench", help="precision, stability, speed, collisions, contact laws")
    p.add_argument("--out", default="results/bench", help="output folder")
    p.add_argument("--quick", action="store_true", help="small sizes (a smoke run)")
    p.add_argument("--only", action="append", choices=STUDIES, help="run only this study")
    p.set_defaults(func=cmd_bench)
    p = sub.add_parser("info", help="the engines: versions, availability, LAMMPS' styles")
    p.set_defaults(func=cmd_info)
    p = sub.add_parser("list", help="the shipped scenes, campaigns and baselines")
    p.set_defaults(func=cmd_list)
    p = sub.add_parser("copy", help="copy shipped scenes or campaigns into a folder to edit")
    p.add_argument("names", nargs="+", metavar="NAME")
    p.add_argument("--to", default=".", help="folder (default: the current one)")
    p.set_defaults(func=cmd_copy)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run one command; every failure ends as one line on standard error and an exit code."""
    from beadcol.harness.progress import ENV, stderr_is_terminal

    args = build_parser().parse_args(argv)
    if args.no_progress:  # one decision, inherited by the worker processes
        os.environ[ENV] = "0"
    elif os.environ.get(ENV, "").strip() not in ("0", "1"):
        os.environ[ENV] = "1" if stderr_is_terminal() else "0"
    try:
        if args.engines:
            _engines_file(args.engines)
        return args.func(args)
    except (SceneError, OutputError) as err:
        return _fail(str(err), EXIT_INPUT)
    except OSError as err:  # a file that cannot be read or written, a full disk
        where = f"{err.filename}: " if err.filename else ""
        return _fail(f"{where}{err.strerror or err}", EXIT_INPUT)
    except SweepStopped as err:
        return _fail(str(err), EXIT_CHECK)
    except KeyboardInterrupt:
        return _fail("interrupted; finished cases are kept (rerun to resume)", EXIT_INTERRUPTED)
    except Exception as err:  # noqa: BLE001 - a traceback only with --debug
        if args.debug:
            import traceback

            traceback.print_exc(file=sys.stderr)
        return _fail(f"internal error: {type(err).__name__}: {err}", EXIT_CHECK)


def _engines_file(text: str) -> None:
    """Name the engines file for this process and its workers; check it first."""
    from beadcol.harness.engines.registry import ENGINES_FILE, configured

    path = Path(text).resolve()
    if not path.is_file():
        raise SceneError(f"--engines: {text}: no such file")
    os.environ[ENGINES_FILE] = str(path)
    configured()


def _fail(message: str, code: int) -> int:
    print(f"beadcol: {' '.join(message.split())}", file=sys.stderr)
    return code


if __name__ == "__main__":
    sys.exit(main())

"""The ``beadcol`` command line: the parser and ``main``.

The commands are in ``scenes``, ``campaigns`` and ``about``; what they print in ``terminal``.

Exit 0 success; 1 a run failed or a check did not pass; 2 bad input (one line on standard
error naming the file and the key, nothing written); 130 interrupted (Ctrl-C).
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from beadcol.harness.campaigns.sweep import SweepStopped
from beadcol.harness.cli.about import STUDIES, cmd_bench, cmd_copy, cmd_info, cmd_list
from beadcol.harness.cli.campaigns import cmd_check, cmd_regress, cmd_report, cmd_sweep
from beadcol.harness.cli.scenes import cmd_compare, cmd_run
from beadcol.harness.cli.terminal import (
    EXIT_CHECK,
    EXIT_INPUT,
    EXIT_INTERRUPTED,
    fail,
)
from beadcol.harness.reader import InputError


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, as every bad input
        self.exit(EXIT_INPUT, f"beadcol: {message}\n")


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
    for name, what, engines, out, func in (
        ("run", "run one scene on one or more engines",
         "an engine (beadcol info lists them; default: the first)",
         "result CSV (default SCENE_results.csv)", cmd_run),
        ("compare", "engines on one scene and their agreement",
         "an engine (repeatable; default: every engine)",
         "output folder (default SCENE_compare)", cmd_compare),
    ):  # fmt: skip
        p = sub.add_parser(name, help=what)
        p.add_argument("scene", help="a scene file, or the name of a shipped scene")
        p.add_argument("--engine", action="append", default=[], help=engines)
        p.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE")
        p.add_argument("--out", help=out)
        p.set_defaults(func=func)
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
    except InputError as err:  # OutputError too: bad input of any kind
        return fail(str(err), EXIT_INPUT)
    except OSError as err:  # a file that cannot be read or written, a full disk
        where = f"{err.filename}: " if err.filename else ""
        return fail(f"{where}{err.strerror or err}", EXIT_INPUT)
    except SweepStopped as err:
        return fail(str(err), EXIT_CHECK)
    except KeyboardInterrupt:
        return fail("interrupted; finished cases are kept (rerun to resume)", EXIT_INTERRUPTED)
    except Exception as err:  # noqa: BLE001 - a traceback only with --debug
        if args.debug:
            import traceback

            traceback.print_exc(file=sys.stderr)
        return fail(f"internal error: {type(err).__name__}: {err}", EXIT_CHECK)


def _engines_file(text: str) -> None:
    """Name the engines file for this process and its workers; check it first."""
    from beadcol.harness.engines.registry import ENGINES_FILE, configured

    path = Path(text).resolve()
    if not path.is_file():
        raise InputError(f"--engines: {text}: no such file")
    os.environ[ENGINES_FILE] = str(path)
    configured()

"""``beadcol bench``, ``info``, ``list``, ``copy``: the studies, engines and shipped data."""

from __future__ import annotations

import os
from pathlib import Path

from beadcol.harness import studies
from beadcol.harness.cli.terminal import (
    EXIT_CHECK,
    EXIT_OK,
    say,
)
from beadcol.harness.output import probe_folder

STUDIES = studies.STUDIES  # name -> Study, in the order `beadcol bench` runs them
STUDY_SECONDS = {name: study.seconds for name, study in STUDIES.items()}  # (full, --quick)


def cmd_bench(args) -> int:
    """Run the studies (precision ... workprecision, estimates) into --out.

    Each study's verdict line (PASS or FAIL: its summary) follows it; exit 1 when one fails.
    """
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
    chosen, failed = args.only or list(STUDIES), []
    for name in chosen:
        say(f"--- {name} ---")
        outcome = studies.run_study(name, out, quick=args.quick)
        say(f"{'PASS' if outcome.passed else 'FAIL'}: {outcome.summary or name}")
        if not outcome.passed:
            failed.append(name)
    say(f"wrote the studies into {out}")
    if failed:  # a study that does not find what it checks is a failing verdict: exit 1
        say(f"FAIL: {len(failed)} of {len(chosen)} studies did not find what "
            f"they check: {', '.join(failed)}")  # fmt: skip
        return EXIT_CHECK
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

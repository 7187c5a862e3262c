"""``beadcol sweep``, ``regress``, ``check`` and ``report``: campaigns and their folders."""

from __future__ import annotations

from pathlib import Path

from beadcol.harness.cli.terminal import (
    EXIT_CHECK,
    EXIT_OK,
    fail,
    say,
)
from beadcol.harness.output import probe_folder
from beadcol.harness.reader import InputError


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
            return fail(f"no baseline written: {err}", EXIT_CHECK)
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
        raise InputError(f"--rerun: must be at least 1 case, got {args.rerun}")
    if args.seed is not None and not args.rerun:
        raise InputError("--seed: chooses the cases of --rerun; give --rerun K with it")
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

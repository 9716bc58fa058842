"""``pidrobust reproduce``: the paper's study, its tables, claims and report."""

from __future__ import annotations

import argparse

from pidrobust._files import output_lock
from pidrobust.cli.common import Progress, count, positive_float
from pidrobust.studies import paper
from pidrobust.studies.paper.reproduce import (
    check_claims,
    format_tables,
    prepare_output,
    run_study,
    select_cases,
    write_report,
)

__all__ = ["register"]


def cmd_reproduce(args: argparse.Namespace) -> int:
    """Run the paper's cases, print the tables and the claims' verdicts, write the report."""
    out = prepare_output(args.out)
    cases = select_cases(args.cases)
    with output_lock(out.parent / f".{out.name}.lock"):
        return _reproduce(args, out, cases)


def _reproduce(args: argparse.Namespace, out, cases) -> int:
    with Progress() as progress:
        study = run_study(cases, duration=args.duration, dt=args.dt, jobs=args.jobs, progress=progress)
    print(format_tables(study))
    for claim in check_claims(study):
        paper_verdict = (
            "" if claim.paper_passed is None else f" (published numbers: {'PASS' if claim.paper_passed else 'FAIL'})"
        )
        print(f"[{'PASS' if claim.passed else 'FAIL'}] {claim.text}{paper_verdict}\n       {claim.evidence}")
    folder = write_report(study, out)
    print(f"\n{len(study.results)} runs in {study.seconds:.1f} s; report: {folder / 'report.html'}")
    return 0


def register(sub) -> None:
    """Add ``pidrobust reproduce`` to the sub-command parsers ``sub``."""
    p = sub.add_parser("reproduce", help="reproduce the paper's Tables 1-3 and Figs. 1-10, with a report")
    p.add_argument("--out", default="pidrobust-report", help="report directory (replaced atomically)")
    p.add_argument(
        "--cases",
        default=None,
        help="tables '1,2,3' or case keys " + ",".join(c.key for c in paper.CASES) + " (default: all)",
    )
    p.add_argument("--duration", type=positive_float, default=paper.DURATION, help="horizon [s]")
    p.add_argument("--dt", type=positive_float, default=paper.DT, help="physics step [s]")
    p.add_argument("--jobs", type=count(1024), default=None, help="worker processes (default: one per core)")
    p.set_defaults(func=cmd_reproduce)

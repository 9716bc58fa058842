"""``pidrobust reproduce``: the paper's study, its tables, claims and report."""

from __future__ import annotations

import argparse

from pidrobust.cli.common import Outputs, Progress, add_output, count, positive_float
from pidrobust.exceptions import ParameterError
from pidrobust.studies import paper
from pidrobust.studies.paper.readings import Grid, check_readings, describe_reading, parse_horizons, run_readings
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
    if args.horizons is not None and not args.readings:
        raise ParameterError("--horizons sets the horizons of --readings; add --readings")
    horizons = parse_horizons("10,20,30" if args.horizons is None else args.horizons) if args.readings else None
    if horizons is not None:  # the readings' size, before the study runs
        check_readings(Grid(horizons=horizons, cases=cases), args.jobs)
    return _reproduce(args, out, cases, horizons)  # --out is locked by `main` (`output_locks`)


def _reproduce(args: argparse.Namespace, out, cases, horizons) -> int:
    with Progress() as progress:
        study = run_study(cases, duration=args.duration, dt=args.dt, jobs=args.jobs, progress=progress)
    readings = None
    if args.readings:
        with Progress() as progress:
            readings = run_readings(Grid(horizons=horizons, cases=cases), jobs=args.jobs, progress=progress)
    outputs = Outputs()  # the report first; the tables are printed even when it cannot be written
    folder = outputs.write(write_report, study, out, readings)
    print(format_tables(study))
    for claim in check_claims(study):
        paper_verdict = (
            "" if claim.paper_passed is None else f" (published numbers: {'PASS' if claim.paper_passed else 'FAIL'})"
        )
        print(f"[{'PASS' if claim.passed else 'FAIL'}] {claim.text}{paper_verdict}\n       {claim.evidence}")
    if readings is not None:
        for law in ("computed torque law", "robust PID", "overall"):
            for r in readings.best(law, 1):
                print(f"closest reading, {law}: distance {r['distance']:.3g} {describe_reading(r)}")
    report = "not written" if folder is None else folder / "report.html"
    print(f"\n{len(study.results)} runs in {study.seconds:.1f} s; report: {report}")
    if readings is not None and folder is not None:
        print(f"readings: {len(readings.outputs)} runs in {readings.seconds:.1f} s; {folder / 'readings.md'}")
    outputs.done()
    return 0


def register(sub) -> None:
    """Add ``pidrobust reproduce`` to the sub-command parsers ``sub``."""
    p = sub.add_parser("reproduce", help="reproduce the paper's Tables 1-3 and Figs. 1-10, with a report")
    add_output(p, "--out", folder=True, default="pidrobust-report", help="report directory (replaced atomically)")
    p.add_argument(
        "--cases",
        default=None,
        help="tables '1,2,3' or case keys " + ",".join(c.key for c in paper.CASES) + " (default: all)",
    )
    p.add_argument("--duration", type=positive_float, default=paper.DURATION, help="horizon [s]")
    p.add_argument("--dt", type=positive_float, default=paper.DT, help="physics step [s]")
    p.add_argument("--jobs", type=count(1024), default=None, help="worker processes (default: one per core)")
    p.add_argument(
        "--readings",
        action="store_true",
        help="also run the cases under every reading of the text and rank them by distance to the tables",
    )
    p.add_argument("--horizons", default=None, help="horizons [s] of --readings, comma separated (default 10,20,30)")
    p.set_defaults(func=cmd_reproduce)

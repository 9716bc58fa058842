"""``pidrobust sweep SPEC.toml``: a grid / Monte-Carlo sweep, resumable, on any executor."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from pidrobust._files import check_output
from pidrobust.batch.sweep import STATUSES, dask_executor, load_spec, sweep
from pidrobust.cli.common import Progress, add_output, count

__all__ = ["register"]

#: Characters of the progress bar on a terminal.
BAR_WIDTH = 30


def cmd_sweep(args: argparse.Namespace) -> int:
    """Run the sweep of ``args.spec`` into ``--out`` (resuming what is there); print the counts."""
    out = Path(args.out) if args.out else Path(args.spec).with_suffix("")
    if not args.out:  # the default folder, checked as --out is
        check_output(out, folder=True, option="the sweep's folder (default of --out)")
    spec = load_spec(args.spec)
    failed_write = None
    with Progress(bar_width=BAR_WIDTH) as progress:
        executor, close = dask_executor(args.dask, args.local_cluster)
        try:
            result = sweep(
                spec.get("base", {}),
                spec.get("grid"),
                spec.get("samples"),
                spec.get("n_samples", 0),
                seed=spec.get("seed", 0),
                executor=executor,
                chunk_size=spec.get("chunk_size", 64),
                out=out,
                progress=progress,
            )
        except OSError as exc:  # the tables could not be written: the counts are shown all the same
            if getattr(exc, "sweep_result", None) is None:
                raise
            failed_write, result = exc, exc.sweep_result
        finally:
            close()
    counts = {s: sum(r["status"] == s for r in result.rows) for s in STATUSES}
    if args.json:
        print(json.dumps({"out": str(out), "counts": counts, "rows": result.rows}))
    else:
        print(
            f"{len(result.rows)} points: {counts['ok']} ok, {counts['diverged']} diverged, {counts['unstable']} unstable, "
            f"{counts['error']} errors; "
            f"table: {out / 'results.csv'}"
        )
    if failed_write is not None:
        raise failed_write
    failed = [r for r in result.rows if r["status"] != "ok"]
    if failed:
        first = failed[0]
        print(
            f"pidrobust sweep: {len(failed)} of {len(result.rows)} points failed; first: point {first['index']} "
            f"{first['status']}: {first['message']}",
            file=sys.stderr,
        )
        return 1
    return 0


def register(sub) -> None:
    """Add ``pidrobust sweep`` to the sub-command parsers ``sub``."""
    p = sub.add_parser("sweep", help="run a grid / Monte-Carlo sweep described by a TOML file")
    p.add_argument("spec", help="TOML file with [base], [grid], [samples], n_samples, seed, chunk_size")
    add_output(
        p, "--out", folder=True, default=None, help="result directory (default: the spec's name); re-running resumes"
    )
    where = p.add_mutually_exclusive_group()
    where.add_argument("--dask", default=None, metavar="ADDRESS", help="a dask.distributed scheduler address")
    where.add_argument(
        "--local-cluster", type=count(1024), default=None, metavar="N", help="start a local dask cluster of N workers"
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_sweep)

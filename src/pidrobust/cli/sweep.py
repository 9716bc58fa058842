"""``pidrobust sweep SPEC.toml``: a grid / Monte-Carlo sweep, resumable, on any executor."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

from pidrobust.batch.sweep import STATUSES, dask_executor, load_spec, sweep


def cmd_sweep(args) -> int:
    spec = load_spec(args.spec)
    out = Path(args.out) if args.out else Path(args.spec).with_suffix("")
    interactive = sys.stderr.isatty() and not os.environ.get("CI")

    def progress(done, total):
        if interactive:
            width = 30
            filled = int(width * done / max(total, 1))
            sys.stderr.write(f"\r[{'#' * filled}{'.' * (width - filled)}] {done}/{total}")
            sys.stderr.flush()

    executor, close = dask_executor(args.dask, args.local_cluster)
    try:
        result = sweep(
            spec.get("base", {}),
            spec.get("grid"),
            spec.get("samples"),
            int(spec.get("n_samples", 0)),
            seed=int(spec.get("seed", 0)),
            executor=executor,
            chunk_size=int(spec.get("chunk_size", 64)),
            out=out,
            progress=progress,
        )
    finally:
        close()
    if interactive:
        sys.stderr.write("\n")
    counts = {s: sum(r["status"] == s for r in result.rows) for s in STATUSES}
    if args.json:
        print(json.dumps({"out": str(out), "counts": counts, "rows": result.rows}))
    else:
        print(
            f"{len(result.rows)} points: {counts['ok']} ok, {counts['diverged']} diverged, {counts['unstable']} unstable, "
            f"{counts['error']} errors; "
            f"table: {out / 'results.csv'}"
        )
    return 0


def register(sub) -> None:
    p = sub.add_parser("sweep", help="run a grid / Monte-Carlo sweep described by a TOML file")
    p.add_argument("spec", help="TOML file with [base], [grid], [samples], n_samples, seed, chunk_size")
    p.add_argument("--out", default=None, help="result directory (default: the spec's name); re-running resumes")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--dask", default=None, metavar="ADDRESS", help="a dask.distributed scheduler address")
    where.add_argument(
        "--local-cluster", type=int, default=None, metavar="N", help="start a local dask cluster of N workers"
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_sweep)

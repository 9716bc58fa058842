"""Sweeps: many scenarios from a base spec, a grid and / or Monte-Carlo samples.

Each point is a scenario spec (see `pidrobust.io.scenario_spec`). Points are cut into chunks;
a chunk runs batched in one process (`simulate_batch`), locally by
default or on any ``concurrent.futures.Executor`` (a ``dask.distributed`` client's
``get_executor()`` spreads chunks over a cluster). Every point gives one row: its index and parameters and
its outcome (`pidrobust.batch.outcome.RunOutcome`: status, message, failed_at_s and the metrics per
joint); no point is dropped.
With ``out`` the rows are appended to ``out/rows.jsonl`` as chunks finish, so an interrupted
sweep resumes without recomputing what is done.

The execution pieces serve every batch of the toolkit, spec points here and Python-built
scenarios in `pidrobust.batch.runner.run_scenarios`: `run_chunks` (here or on an
executor) and `run_batched` (build, group, simulate batched, keep failures); each outcome is
classified once, by `RunOutcome.classify`.
"""

from __future__ import annotations

import csv
import hashlib
import itertools
import json
import math
import os
from collections.abc import Callable
from concurrent.futures import Executor, as_completed
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pidrobust._checks import MAX_RUNS, MAX_TOTAL_STEPS, integer, known_keys, seed, work_size
from pidrobust._files import atomic_write, check_output, file_digest, output_lock
from pidrobust.batch.outcome import STATUSES, RunOutcome, upgrade_row
from pidrobust.exceptions import ParameterError, PidRobustError
from pidrobust.sim.simulate import batch_key, simulate_batch

_DISTRIBUTIONS = ("uniform", "normal", "loguniform", "choice", "integers")


def expand_points(
    base: dict, grid: dict | None = None, samples: dict | None = None, n_samples: int = 0, seed: int = 0
) -> list[dict]:
    """The list of point specs: the grid's Cartesian product, each combined with ``n_samples`` draws.

    Args:
        base: the spec every point starts from.
        grid: key -> list of values (all combinations).
        samples: key -> ``[distribution, *args]``: ``["uniform", lo, hi]``, ``["normal", mean, std]``,
            ``["loguniform", lo, hi]``, ``["integers", lo, hi]`` (hi exclusive), ``["choice", [values]]``.
        n_samples: Monte-Carlo draws per grid point (0: none; the grid alone).
        seed: seed of the draws (the same seed gives the same points).
    """
    grid = grid or {}
    samples = samples or {}
    for key, values in grid.items():
        if not isinstance(values, list | tuple) or not values:
            raise ParameterError(f"grid {key!r} must be a non-empty list of values, got {values!r}")
    if samples and n_samples < 1:
        raise ParameterError("samples are given but n_samples < 1; set n_samples")
    count = math.prod(len(v) for v in grid.values()) * (max(1, n_samples) if samples else 1)
    work_size(count, MAX_RUNS, "the sweep's number of points", "use a smaller grid or fewer n_samples")
    rng = np.random.default_rng(seed)
    combos = [dict(zip(grid, combo, strict=True)) for combo in itertools.product(*grid.values())] or [{}]
    points = []
    for combo in combos:
        for _ in range(max(1, n_samples) if samples else 1):
            drawn = {key: _draw(rng, key, spec) for key, spec in samples.items()}
            points.append({**base, **combo, **drawn})
    return points


def _draw(rng, key, spec):
    _check_law(key, spec)  # expand_points is public: the law checked here too, not only by check_sweep
    kind, *args = spec
    try:
        if kind == "uniform":
            return float(rng.uniform(*args))
        if kind == "normal":
            return float(rng.normal(*args))
        if kind == "loguniform":
            return float(np.exp(rng.uniform(np.log(args[0]), np.log(args[1]))))
        if kind == "integers":
            return int(rng.integers(*args))
        return args[0][int(rng.integers(len(args[0])))]
    except (TypeError, ValueError, IndexError) as exc:
        raise ParameterError(f"sample {key!r} = {spec!r}: {exc}") from None


def outcome_status(outcome) -> tuple[str, str, float | None]:
    """(status, message, failed_at_s) of an outcome (a Result or the pidrobust error that stopped
    the run). Deprecated (kept one release): use `RunOutcome.classify`, which also gives the metrics."""
    import warnings

    warnings.warn(
        "outcome_status is deprecated and will be removed: use pidrobust.batch.outcome.RunOutcome.classify",
        DeprecationWarning,
        stacklevel=2,
    )
    record = RunOutcome.classify(outcome)
    return record.status, record.message, record.failed_at_s


def run_batched(items: list, build: Callable) -> list:
    """Build every item (``build(item) -> Scenario``) and simulate them batched; one outcome per item, in order.

    Scenarios that can share a batch (the same `batch_key`) run in
    one `simulate_batch`. An outcome is the item's Result or the
    pidrobust error that stopped it (while building, refused before running, or diverged); any
    other exception is a bug and propagates.
    """
    outcomes: list = [None] * len(items)
    groups: dict[tuple, list] = {}
    for k, item in enumerate(items):
        try:
            scenario = build(item)
        except PidRobustError as exc:
            outcomes[k] = exc
            continue
        groups.setdefault(batch_key(scenario), []).append((k, scenario))
    for members in groups.values():
        for (k, _), outcome in zip(members, _simulate_group([sc for _, sc in members]), strict=True):
            outcomes[k] = outcome
    return outcomes


def _simulate_group(scenarios: list) -> list:
    """simulate_batch with failures returned; if the batch as a whole fails, each member runs alone."""
    try:
        return simulate_batch(scenarios, on_error="return")
    except PidRobustError as exc:
        if len(scenarios) == 1:
            return [exc]
        return [_simulate_group([sc])[0] for sc in scenarios]


def check_executor(executor) -> None:
    """Refuse an ``executor`` that is neither None nor an Executor (something with ``submit``)."""
    if executor is not None and not callable(getattr(executor, "submit", None)):
        raise ParameterError(
            f"executor must be None (run here) or a concurrent.futures.Executor, e.g. ProcessPoolExecutor() or a "
            f"Dask client's get_executor(), got {type(executor).__name__} {executor!r:.60}"
        )


def run_chunks(work: Callable, chunks: list, executor: Executor | None, record: Callable) -> None:
    """``record(work(chunk))`` for every chunk, in order here (executor None) or as the executor's workers finish."""
    if executor is None:
        for chunk in chunks:
            record(work(chunk))
        return
    futures = [executor.submit(work, chunk) for chunk in chunks]
    for future in as_completed(futures):
        record(future.result())


def auto_chunk_size(n: int, executor: Executor | None) -> int:
    """Items per chunk: 64 in this process; with an executor, about 8 chunks (at most 64 items each)."""
    return 64 if executor is None else max(1, min(64, -(-n // 8)))


def run_points(indexed_points: list[tuple[int, dict]]) -> list[dict]:
    """Run a chunk of (index, spec) points batched; one row per point (picklable: runs on workers)."""
    from pidrobust.io.scenario_spec import build_scenario

    outcomes = run_batched([spec for _, spec in indexed_points], build_scenario)
    return [
        RunOutcome.classify(outcome).to_row(index, spec)
        for (index, spec), outcome in zip(indexed_points, outcomes, strict=True)
    ]


def _flat(value):
    return value if isinstance(value, str | int | float) or value is None else json.dumps(value)


@dataclass
class SweepResult:
    """All rows of a sweep, in point order. ``rows[i]`` = {index, params, status, message,
    failed_at_s, metrics} (`RunOutcome.to_row`; `RunOutcome.from_row` reads one back)."""

    rows: list[dict]

    def ok(self) -> list[dict]:
        return [r for r in self.rows if r["status"] == "ok"]

    def outcomes(self) -> list[RunOutcome]:
        """Each row's `RunOutcome` (status, message, failed_at_s, metrics), in point order."""
        return [RunOutcome.from_row(r) for r in self.rows]

    def table(self) -> tuple[list[str], list[list]]:
        """Header and flat rows: index, status, message, failed_at_s, each varied parameter, each metric per joint."""
        keys = sorted({k for r in self.rows for k in r["params"]})
        varied = [k for k in keys if len({json.dumps(r["params"].get(k)) for r in self.rows}) > 1]
        metric_names = []
        for r in self.rows:
            if r["metrics"]:
                metric_names = [(m, j) for m, v in r["metrics"].items() if isinstance(v, list) for j in range(len(v))]
                break
        header = ["index", "status", "message", "failed_at_s"] + varied + [f"{m}[{j}]" for m, j in metric_names]
        body = []
        for r in self.rows:
            values = [r["index"], r["status"], r["message"], r.get("failed_at_s")]
            values += [_flat(r["params"].get(k)) for k in varied]
            values += [(r["metrics"][m][j] if r["metrics"] else "") for m, j in metric_names]
            body.append(values)
        return header, body

    def to_csv(self, path) -> Path:
        header, body = self.table()

        def write(f):
            w = csv.writer(f)
            w.writerow(header)
            w.writerows(body)

        atomic_write(path, write)
        return Path(path)

    def to_json(self, path) -> Path:
        atomic_write(path, lambda f: json.dump({"rows": self.rows}, f))
        return Path(path)


def sweep(
    base: dict,
    grid: dict | None = None,
    samples: dict | None = None,
    n_samples: int = 0,
    *,
    seed: int = 0,
    executor: Executor | None = None,
    chunk_size: int | None = 64,
    out: str | os.PathLike | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> SweepResult:
    """Run a sweep (see `expand_points`); rows come back in point order.

    Args:
        base, grid, samples, n_samples, seed: the points.
        executor, chunk_size, out, progress: see `run_sweep`.
    """
    check_sweep(base, grid, samples, n_samples, seed, chunk_size)
    check_executor(executor)
    points = expand_points(base, grid, samples, n_samples, seed)
    return run_sweep(points, executor=executor, chunk_size=chunk_size, out=out, progress=progress)


#: The top-level keys of a sweep file besides its sections.
_TOP_LEVEL = ("n_samples", "seed", "chunk_size")


def check_sweep(base, grid=None, samples=None, n_samples=0, seed_=0, chunk_size=64) -> None:
    """Check a sweep's sections before any point is drawn: tables of known scenario keys, grid
    values as non-empty lists, sample laws as ``[distribution, args...]``, ``n_samples`` and ``seed``
    integers >= 0, ``chunk_size`` an integer >= 1 (or None).

    Raises:
        ParameterError: the first problem, naming the section and key.
    """
    from pidrobust.control.gains import ALL_GAINS
    from pidrobust.io.scenario_spec import DEFAULTS, RENAMED_KEYS

    valid = set(DEFAULTS) | set(ALL_GAINS) | set(RENAMED_KEYS)  # an old spelling warns when the point is built
    for name, table in (("base", base), ("grid", grid), ("samples", samples)):
        if table is None and name != "base":
            continue
        if not isinstance(table, dict):
            raise ParameterError(f"sweep section {name!r} must be a table of scenario keys, got {table!r}")
        top = sorted((set(table) & set(_TOP_LEVEL)) - valid)  # 'seed' is also a scenario key
        if top:  # TOML: a key written after [base] belongs to [base]
            raise ParameterError(
                f"{top[0]!r} is a top-level key of a sweep file, not a {name} key: write it before the first "
                "[section] (in TOML every key after [base] belongs to [base])"
            )
        known_keys(table, valid, f"{name} key")
    both = sorted(set(grid or {}) & set(samples or {}))
    if both:  # the draws would replace every grid value: no grid value would ever run
        raise ParameterError(
            f"{both[0]!r} is both in [grid] and in [samples]: a key is either swept over listed values or drawn; "
            "remove it from one of them"
        )
    for key, values in (grid or {}).items():
        if not isinstance(values, list | tuple) or not values:
            raise ParameterError(f"grid {key!r} must be a non-empty list of values, got {values!r}")
    for key, law in (samples or {}).items():
        _check_law(key, law)
    integer(n_samples, "n_samples", minimum=0)
    seed(seed_, "sweep seed")
    if chunk_size is not None:
        integer(chunk_size, "chunk_size", minimum=1)


def _check_law(key: str, law) -> None:
    """A sample law: ``[uniform|loguniform|normal|integers, a, b]`` with numbers in range, or ``[choice, [values]]``."""
    if not isinstance(law, list | tuple) or not law or law[0] not in _DISTRIBUTIONS:
        raise ParameterError(f"sample {key!r}: write [distribution, args...] with a distribution in {_DISTRIBUTIONS}")
    kind, *args = law
    if kind == "choice":
        if len(args) != 1 or not isinstance(args[0], list | tuple) or not args[0]:
            raise ParameterError(f"sample {key!r} = {law!r}: write ['choice', [value, ...]] with at least one value")
        return
    usage = {"uniform": "LO, HI", "loguniform": "LO, HI", "normal": "MEAN, STD", "integers": "LO, HI (HI exclusive)"}[
        kind
    ]
    numbers = all(isinstance(a, int | float) and not isinstance(a, bool) and math.isfinite(a) for a in args)
    if len(args) != 2 or not numbers:
        raise ParameterError(f"sample {key!r} = {law!r}: write [{kind!r}, {usage}] with two finite numbers")
    a, b = args
    valid = {
        "uniform": a <= b,
        "loguniform": 0 < a <= b,
        "normal": b >= 0,
        "integers": a < b and float(a).is_integer() and float(b).is_integer(),
    }[kind]
    if not valid:
        need = {"uniform": "LO <= HI", "loguniform": "0 < LO <= HI", "normal": "STD >= 0", "integers": "whole LO < HI"}
        raise ParameterError(f"sample {key!r} = {law!r}: {kind} needs {need[kind]}")


def _structure(point: dict) -> str:
    """What a point's build depends on beyond plain numbers: the robot, controller, files, and the
    model names of its specs (``dahl`` of ``dahl:sigma0=..``; their numbers vary from point to point)."""

    def shape(key, value):
        if key in ("robot", "trajectory") or not isinstance(value, str | list | tuple):
            return value
        if isinstance(value, str):
            return value.split(":", 1)[0]
        return [shape(key, v) for v in value]

    return json.dumps(
        {k: shape(k, v) for k, v in point.items() if not isinstance(v, int | float)}, sort_keys=True, default=str
    )


def check_points(points: list[dict]) -> None:
    """Check every point before the first one runs: its keys and values
    (`check_spec`), the sweep's total size, and one build
    (robot, controller, friction, disturbance, payload, reference) per distinct structure.

    Raises:
        ParameterError (or another PidRobustError): ``sweep point i: <the reason>``.
    """
    from pidrobust.io.scenario_spec import build_scenario, check_spec

    total_steps = 0.0
    built: set[str] = set()
    for i, point in enumerate(points):
        try:
            s = check_spec(point)
            total_steps += (s["duration"] or 20.0) / s["dt"]
            key = _structure(point)
            if key not in built:
                build_scenario(point)
                built.add(key)
        except PidRobustError as exc:
            raise type(exc)(f"sweep point {i} of {len(points)}: {exc}") from None
    work_size(total_steps, MAX_TOTAL_STEPS, "the sweep's physics steps in all", "use fewer points or larger dt")


def run_sweep(
    points: list[dict],
    *,
    executor: Executor | None = None,
    chunk_size: int | None = 64,
    out: str | os.PathLike | None = None,
    progress: Callable[[int, int], None] | None = None,
    check: bool = True,
) -> SweepResult:
    """Run given point specs (a grid of `sweep`, or points drawn by a study); rows in point order.

    Args:
        points: scenario specs (`pidrobust.io.scenario_spec`), picklable for an executor.
        executor: ``None`` runs the chunks here, one after the other (each chunk batched); any
            ``concurrent.futures.Executor`` runs them on its workers.
        chunk_size: points per chunk (per batch); None: `auto_chunk_size`.
        out: a directory for ``rows.jsonl`` (resume), ``results.csv`` and ``results.json``.
        progress: called as progress(points done, points total).
        check: check every point first (`check_points`): a bad point stops the sweep
            before anything runs, rather than becoming an error row.

    Raises:
        ParameterError: a bad point (with ``check``), another sweep in ``out``, or another run
            writing to it at the same time (a lock file, ``out/.lock``).
        OSError: ``results.csv`` / ``results.json`` could not be written (a full disk); the
            computed `SweepResult` is the exception's ``sweep_result`` (the rows are also in
            ``rows.jsonl``, from which a rerun resumes).
    """
    check_executor(executor)
    if check:
        check_points(points)
    if out is None:
        return _run_sweep(points, executor, chunk_size, None, progress)
    out = check_output(out, folder=True, option="out (the sweep's folder)")
    out.mkdir(parents=True, exist_ok=True)
    with output_lock(out / ".lock"):
        return _run_sweep(points, executor, chunk_size, out, progress)


def _run_sweep(points, executor, chunk_size, out, progress) -> SweepResult:
    if chunk_size is None:
        chunk_size = auto_chunk_size(len(points), executor)
    chunk_size = integer(chunk_size, "chunk_size", minimum=1)
    done: dict[int, dict] = {}
    journal = None
    if out is not None:
        fingerprint = hashlib.sha256(json.dumps(points, sort_keys=True, default=str).encode()).hexdigest()
        files = named_files(points)
        meta = out / "sweep.json"
        journal = out / "rows.jsonl"
        if journal.exists():
            done = _read_journal(journal, points)
        if meta.exists():
            _check_same_sweep(meta, out, fingerprint, files, resumed=bool(done))
        elif done:
            raise ParameterError(
                f"{str(out)!r} holds rows but no sweep.json (the record of which sweep they belong to); "
                "choose another out folder or delete this one to start again"
            )
        record = {"fingerprint": fingerprint, "points": len(points), "files": files}
        atomic_write(meta, lambda f: json.dump(record, f))
    todo = [(i, p) for i, p in enumerate(points) if i not in done]
    chunks = [todo[k : k + chunk_size] for k in range(0, len(todo), chunk_size)]
    total = len(points)

    def record(rows):
        for row in rows:
            done[row["index"]] = row
        if journal is not None:
            with open(journal, "a", encoding="utf-8") as f:
                f.write("".join(json.dumps(r) + "\n" for r in rows))
                f.flush()
                os.fsync(f.fileno())
        if progress:
            progress(len(done), total)

    if progress:
        progress(len(done), total)
    run_chunks(run_points, chunks, executor, record)
    result = SweepResult([done[i] for i in range(total)])
    if out is not None:
        try:
            result.to_csv(out / "results.csv")
            result.to_json(out / "results.json")
        except OSError as exc:  # a full disk: the rows are computed (and journaled); the caller may show them
            exc.sweep_result = result
            raise
    return result


def named_files(points: list[dict]) -> dict[str, str]:
    """The files the points name (a URDF ``robot``, a ``trajectory`` CSV, any text value that is
    an existing file), as written in the spec -> the SHA-256 of their content now."""
    digests: dict[str, str] = {}
    for point in points:
        for value in point.values():
            if isinstance(value, str | os.PathLike) and str(value) not in digests and os.path.isfile(value):
                digests[str(value)] = file_digest(value)
    return digests


def _check_same_sweep(meta: Path, out: Path, fingerprint: str, files: dict, resumed: bool) -> None:
    """Refuse to resume into ``out`` another sweep, or this one after a file it names changed."""
    try:
        record = json.loads(meta.read_text(encoding="utf-8"))
        if not isinstance(record, dict) or not isinstance(record.get("fingerprint"), str):
            raise ValueError("no fingerprint")
    except (ValueError, OSError, UnicodeDecodeError) as exc:
        raise ParameterError(
            f"{str(meta)!r} is not a readable sweep record ({' '.join(str(exc).split())}): it says which sweep the "
            f"rows in {str(out)!r} belong to; delete the folder to start again, or choose another out folder"
        ) from None
    if record["fingerprint"] != fingerprint:
        raise ParameterError(f"{str(out)!r} holds a different sweep; choose another out folder or delete it")
    before = record.get("files")
    if not resumed or not isinstance(before, dict):  # nothing done yet, or a record from before files were kept
        return
    changed = sorted(name for name in set(before) | set(files) if before.get(name) != files.get(name))
    if changed:
        raise ParameterError(
            f"{changed[0]!r}, named by the sweep in {str(out)!r}, changed since its rows were computed: resuming "
            "would mix results of both; restore the file, or delete the folder (or choose another out folder) "
            "to run the whole sweep on the new one"
        )


def _read_journal(journal: Path, points: list[dict]) -> dict[int, dict]:
    """The rows of ``rows.jsonl`` that belong to ``points``: a line cut by an interruption is
    removed, and a line that is not a row of this sweep (corrupt, ``{}``, another point's
    parameters, an index out of range) is dropped: its point runs again. A row written before
    the message was named ``message`` (its ``error``) is read as it is now (`upgrade_row`)."""
    try:
        text = journal.read_text(encoding="utf-8", errors="replace")
    except OSError as exc:
        raise OSError(exc.errno, exc.strerror or str(exc), str(journal)) from None
    if text and not text.endswith("\n"):  # a line cut by an interruption: dropped, its points recomputed
        text = text[: text.rfind("\n") + 1]
        with open(journal, "r+", encoding="utf-8") as f:
            f.truncate(len(text.encode()))
    expected = [json.loads(json.dumps(p, default=str)) for p in points]
    done: dict[int, dict] = {}
    for line in text.splitlines():
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            continue
        try:
            row = upgrade_row(row)
        except (KeyError, TypeError):  # not a row (``{}``, a list, a key missing)
            continue
        index = row["index"]
        if (
            isinstance(index, int)
            and not isinstance(index, bool)
            and 0 <= index < len(points)
            and row["status"] in STATUSES
            and row["params"] == expected[index]
        ):
            done[index] = row
    return done


def load_spec(path: str | os.PathLike) -> dict:
    """Read a sweep file (TOML): ``[base]``, ``[grid]``, ``[samples]``, and ``n_samples``, ``seed``,
    ``chunk_size`` at the top level."""
    from pidrobust.io.spec_file import read_toml

    path = Path(path)
    data = read_toml(path, "sweep file")
    unknown = set(data) - {"base", "grid", "samples", *_TOP_LEVEL}
    if unknown:
        raise ParameterError(
            f"{str(path)!r}: unknown section(s) {sorted(unknown)}; valid: base, grid, samples, "
            "n_samples, seed, chunk_size"
        )
    try:
        check_sweep(
            data.get("base", {}),
            data.get("grid"),
            data.get("samples"),
            data.get("n_samples", 0),
            data.get("seed", 0),
            data.get("chunk_size", 64),
        )
    except ParameterError as exc:
        raise ParameterError(f"{str(path)!r}: {exc}") from None
    return data


def dask_executor(address: str | None = None, local_workers: int | None = None):
    """A ``concurrent.futures.Executor`` on Dask and the function that closes it.

    Args:
        address: a running dask.distributed scheduler's address; or
        local_workers: start a local cluster of that many worker processes, on 127.0.0.1 only
            (its dashboard too).

    Returns:
        ``(executor, close)``; ``(None, no-op)`` when neither is given (run in this process).
    """
    if address is None and local_workers is None:
        return None, lambda: None
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise ParameterError("--dask / --local-cluster need dask.distributed: pip install 'pidrobust[dask]'") from None
    if address is not None:
        try:
            client = Client(address, timeout="10s")
        except (ValueError, TypeError, OSError) as exc:  # a malformed address, no scheduler there, a timeout
            reason = " ".join(str(exc).split()) or type(exc).__name__
            raise ParameterError(f"cannot reach a Dask scheduler at {address!r} (--dask HOST:PORT): {reason}") from None
        return client.get_executor(), client.close
    if local_workers < 1:
        raise ParameterError(f"a local Dask cluster needs at least 1 worker (--local-cluster), got {local_workers}")
    cluster = LocalCluster(
        n_workers=local_workers,
        threads_per_worker=1,
        host="127.0.0.1",
        dashboard_address="127.0.0.1:0",
        processes=True,
    )
    client = Client(cluster)

    def close():
        client.close()
        cluster.close()

    return client.get_executor(), close

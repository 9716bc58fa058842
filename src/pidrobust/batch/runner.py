"""Run many Python-built scenarios on the machinery of `pidrobust.batch.sweep`, keeping failures.

``sweep`` runs plain-data specs; this runs Scenarios, or factories building them, for studies
whose scenarios are no specs (a paper case with a sensor model, ...), with an optional
``measure(result)`` applied where the run happens. Both cut the items into chunks run here or on
an executor (``run_chunks``), build and simulate each chunk batched (``run_batched``) and
record every outcome the same way (`pidrobust.batch.outcome.RunOutcome`: a `RunRecord` holds the
one a sweep row holds).

Pinocchio 4.1 pickles a model with mimic joints (the paper arm's geared rotor) but the copy
crashes the interpreter when used, so a Scenario of the paper arm cannot go to a worker process.
Give executors *factories* instead: picklable zero-argument callables that build the Scenario in
the worker (the studies' factories carry a robot source string such as ``"paper"``), or specs.
"""

from __future__ import annotations

import contextlib
import functools
import os
from collections.abc import Callable, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass

from pidrobust._checks import integer
from pidrobust._processes import die_with_parent
from pidrobust.batch.outcome import STATUSES, RunOutcome
from pidrobust.batch.sweep import auto_chunk_size, check_executor, run_batched, run_chunks
from pidrobust.sim.result import TrackingMetrics

__all__ = ["STATUSES", "RunOutcome", "RunRecord", "make_executor", "process_pool", "run_scenarios", "stop_executor"]


@dataclass(frozen=True)
class RunRecord:
    """The outcome of one scenario of `run_scenarios`: its index, its `RunOutcome` and what
    ``measure`` made of its Result.

    Attributes:
        index: position in the input list.
        outcome: how the run ended (status, message, failed_at_s, metrics), as a sweep row records it.
        value: what ``measure(result)`` returned (None unless ok or no ``measure``).

    ``status``, ``message``, ``failed_at_s``, ``metrics`` and ``ok`` read the outcome's.
    """

    index: int
    outcome: RunOutcome
    value: object = None

    @property
    def status(self) -> str:
        """One of `STATUSES` (ok, diverged, unstable, error)."""
        return self.outcome.status

    @property
    def message(self) -> str:
        """The error message of a failed run ("" when ok)."""
        return self.outcome.message

    @property
    def failed_at_s(self) -> float | None:
        """Simulation time [s] of the divergence (None otherwise)."""
        return self.outcome.failed_at_s

    @property
    def metrics(self) -> TrackingMetrics | None:
        """The run's TrackingMetrics (None unless ``status == "ok"``)."""
        return self.outcome.metrics

    @property
    def ok(self) -> bool:
        return self.outcome.ok

    @classmethod
    def from_outcome(cls, index: int, outcome, measure: Callable | None = None) -> RunRecord:
        """The record of an outcome of `run_batched` (a Result or an error)."""
        record = RunOutcome.classify(outcome)
        return cls(index, record, None if measure is None or not record.ok else measure(outcome))

    @classmethod
    def from_row(cls, row: dict, index: int | None = None) -> RunRecord:
        """The record of a sweep row (``index`` replaces the row's point index); also a row
        written with the old ``"error"`` key."""
        return cls(row["index"] if index is None else index, RunOutcome.from_row(row))

    def to_row(self, params) -> dict:
        """The sweep row of this record with the point parameters ``params`` (`RunOutcome.to_row`)."""
        return self.outcome.to_row(self.index, params)


def _build(item):
    from pidrobust.sim.simulate import Scenario

    return item if isinstance(item, Scenario) else item()


def _run_chunk(chunk: list, measure: Callable | None = None) -> list[RunRecord]:
    """Records of a chunk of (index, item) pairs, simulated batched (picklable: runs on workers)."""
    outcomes = run_batched([item for _, item in chunk], _build)
    return [RunRecord.from_outcome(i, o, measure) for (i, _), o in zip(chunk, outcomes, strict=True)]


def run_scenarios(
    items: Sequence,
    executor: Executor | None = None,
    *,
    measure: Callable | None = None,
    progress: Callable[[int, int], None] | None = None,
    chunk_size: int | None = None,
) -> list[RunRecord]:
    """Simulate every item and return one `RunRecord` per item, in input order.

    Args:
        items: Scenarios, or zero-argument callables returning a Scenario (needed with a process
            executor for robots with mimic joints, see the module doc).
        executor: None runs in this process; else any ``concurrent.futures.Executor`` (a
            ``ProcessPoolExecutor``, a Dask client's executor). Items, ``measure`` and its return
            values must then be picklable.
        measure: optional ``measure(result) -> value`` applied where the run happens (so big
            Results need not travel back); its value lands in ``RunRecord.value``.
        progress: called as ``progress(done, total)`` after each chunk.
        chunk_size: items per chunk, each chunk simulated batched (None:
            `auto_chunk_size`).

    Diverged and refused runs are recorded (status, message, time), never dropped.
    """
    check_executor(executor)
    items = list(items)
    total = len(items)
    size = auto_chunk_size(total, executor) if chunk_size is None else integer(chunk_size, "chunk_size", minimum=1)
    indexed = list(enumerate(items))
    chunks = [indexed[k : k + size] for k in range(0, total, size)]
    records: list = [None] * total
    done = 0

    def record(batch: list[RunRecord]) -> None:
        nonlocal done
        for r in batch:
            records[r.index] = r
        done += len(batch)
        if progress:
            progress(done, total)

    run_chunks(functools.partial(_run_chunk, measure=measure), chunks, executor, record)
    return records


def make_executor(jobs: int | None, work: int | None = None):
    """None for ``jobs`` in (None, 1) (run in process), else a ProcessPoolExecutor of ``jobs``
    workers that die with this process (Linux ``PR_SET_PDEATHSIG``; start it from the thread that
    lives as long as the pool: the main thread). With ``work`` (the number of tasks), no more
    workers than tasks start (a forked pool starts all its workers at once).

    Raises:
        ParameterError: ``jobs`` is not an integer >= 1 (or None).
    """
    if jobs is None:
        return None
    jobs = integer(jobs, "jobs (worker processes)", minimum=1, maximum=1024)
    if work is not None:
        jobs = max(1, min(jobs, int(work)))
    if jobs == 1:
        return None
    from concurrent.futures import ProcessPoolExecutor

    return ProcessPoolExecutor(max_workers=jobs, initializer=die_with_parent, initargs=(os.getpid(),))


def stop_executor(executor, interrupted: bool = False) -> None:
    """Shut a pool down: wait for it normally; when ``interrupted`` (an exception, Ctrl-C, SIGTERM)
    cancel what is queued and terminate a process pool's workers at once."""
    if executor is None:
        return
    if not interrupted:
        executor.shutdown()
        return
    processes = list((getattr(executor, "_processes", None) or {}).values())  # ProcessPoolExecutor's workers
    executor.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        with contextlib.suppress(Exception):
            process.terminate()
    for process in processes:
        with contextlib.suppress(Exception):
            process.join(timeout=2)


@contextlib.contextmanager
def process_pool(jobs: int | None, work: int | None = None):
    """``with process_pool(jobs, work) as executor``: `make_executor`, stopped on leaving the
    block (workers terminated at once if the block raised or was interrupted)."""
    executor = make_executor(jobs, work)
    try:
        yield executor
    except BaseException:
        stop_executor(executor, interrupted=True)
        raise
    stop_executor(executor)

"""Run many scenarios, in process or on any ``concurrent.futures.Executor``, keeping failures.

This is the one place the studies run batches; it is meant to be swapped for ``pidrobust.sweep``
when that exists (same inputs: scenarios or picklable scenario factories, an optional executor).

Pinocchio 4.1 pickles a model with mimic joints (the paper arm's geared rotor) but the copy
crashes the interpreter when used, so a Scenario of the paper arm cannot go to a worker process.
Give executors *factories* instead: picklable zero-argument callables that build the Scenario in
the worker (the studies' factories carry a robot source string such as ``"paper"``).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass

from ..exceptions import PidRobustError, SimulationDiverged, UnstableSettingsError
from ..result import TrackingMetrics

#: Status of a run: finished, diverged (SimulationDiverged), refused by the pre-run stability
#: check (UnstableSettingsError), or refused for another pidrobust reason (bad settings).
STATUSES = ("ok", "diverged", "unstable", "error")


@dataclass(frozen=True)
class RunRecord:
    """The outcome of one scenario.

    Attributes:
        index: position in the input list; label: the scenario's label.
        status: one of :data:`STATUSES`.
        metrics: the run's TrackingMetrics (None unless ``status == "ok"``).
        value: what ``measure(result)`` returned (None unless ok or no ``measure``).
        message: the error message of a failed run ("" when ok).
        failed_at_s: simulation time [s] of the divergence (None otherwise).
        seconds: wall time of the run [s].
    """

    index: int
    label: str
    status: str
    metrics: TrackingMetrics | None = None
    value: object = None
    message: str = ""
    failed_at_s: float | None = None
    seconds: float = 0.0

    @property
    def ok(self) -> bool:
        return self.status == "ok"


def run_one(index: int, item, measure: Callable | None = None) -> RunRecord:
    """Build (if ``item`` is a factory) and simulate one scenario; failures become records.

    Only pidrobust's own errors are recorded; anything else is a bug and propagates.
    """
    from ..simulate import Scenario, simulate

    start = time.perf_counter()
    label = ""
    try:
        scenario = item if isinstance(item, Scenario) else item()
        label = scenario.label
        result = simulate(scenario)
    except SimulationDiverged as exc:
        return RunRecord(index, label, "diverged", message=str(exc), failed_at_s=exc.time, seconds=_since(start))
    except UnstableSettingsError as exc:
        return RunRecord(index, label, "unstable", message=str(exc), seconds=_since(start))
    except PidRobustError as exc:
        return RunRecord(index, label, "error", message=str(exc), seconds=_since(start))
    value = None if measure is None else measure(result)
    return RunRecord(index, label, "ok", result.metrics(), value, seconds=_since(start))


def _since(start: float) -> float:
    return time.perf_counter() - start


def run_scenarios(
    items: Sequence,
    executor: Executor | None = None,
    *,
    measure: Callable | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> list[RunRecord]:
    """Simulate every item and return one :class:`RunRecord` per item, in input order.

    Args:
        items: Scenarios, or zero-argument callables returning a Scenario (needed with a process
            executor for robots with mimic joints, see the module doc).
        executor: None runs in this process, one after the other; else any
            ``concurrent.futures.Executor`` (a ``ProcessPoolExecutor``, a Dask client's executor).
            Items, ``measure`` and its return values must then be picklable.
        measure: optional ``measure(result) -> value`` applied where the run happens (so big
            Results need not travel back); its value lands in ``RunRecord.value``.
        progress: called as ``progress(done, total)`` after each run.

    Diverged and refused runs are recorded (status, message, time), never dropped.
    """
    items = list(items)
    total = len(items)
    records: list[RunRecord | None] = [None] * total
    if executor is None:
        for i, item in enumerate(items):
            records[i] = run_one(i, item, measure)
            if progress:
                progress(i + 1, total)
    else:
        from concurrent.futures import as_completed

        futures = {executor.submit(run_one, i, item, measure): i for i, item in enumerate(items)}
        for done, future in enumerate(as_completed(futures), start=1):
            records[futures[future]] = future.result()
            if progress:
                progress(done, total)
    return [r for r in records if r is not None]


def make_executor(jobs: int | None):
    """None for ``jobs`` in (None, 0, 1) (run in process), else a ProcessPoolExecutor of ``jobs`` workers."""
    if jobs is None or int(jobs) <= 1:
        return None
    from concurrent.futures import ProcessPoolExecutor

    return ProcessPoolExecutor(max_workers=int(jobs))

"""The outcome of one run as every batch of the toolkit records it: `RunOutcome`.

A run ends with a Result or with the pidrobust error that stopped it (while building the
scenario, refused before running, or diverged). `RunOutcome.classify` turns either into one
record: ``status`` (`STATUSES`), ``message``, ``failed_at_s`` and the run's ``metrics``. A sweep
row (`pidrobust.batch.sweep`, one line of ``rows.jsonl``) is such a record with the point's
index and parameters (`RunOutcome.to_row`, `RunOutcome.from_row`), and a
`pidrobust.batch.runner.RunRecord` holds one with the item's index: the same fields, the same
names, whichever way a batch ran.

Rows written before the message had this name carry it under ``"error"``: `RunOutcome.from_row`
and `upgrade_row` read both, and a row's ``row["error"]`` still answers (with a
DeprecationWarning naming ``"message"``) for one release.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

from pidrobust.exceptions import ParameterError, PidRobustError, SimulationDiverged, UnstableSettingsError
from pidrobust.sim.result import TrackingMetrics

__all__ = ["ROW_KEYS", "STATUSES", "RunOutcome", "SweepRow", "upgrade_row"]

#: Status of a run: finished; diverged (SimulationDiverged); refused by the pre-run stability
#: check (UnstableSettingsError); refused for another pidrobust reason (invalid settings).
STATUSES = ("ok", "diverged", "unstable", "error")
#: The keys of a row, in order: the point's index and parameters, then the outcome's fields.
ROW_KEYS = ("index", "params", "status", "message", "failed_at_s", "metrics")
#: The row key the message had before (read from old ``rows.jsonl`` files; deprecated).
_OLD_MESSAGE_KEY = "error"


@dataclass(frozen=True)
class RunOutcome:
    """How one run ended.

    Attributes:
        status: one of `STATUSES` (ok, diverged, unstable, error).
        message: the error's message of a failed run ("" when ok).
        failed_at_s: the simulation time [s] of a divergence (None otherwise).
        metrics: the run's TrackingMetrics (None unless ``status == "ok"``).
    """

    status: str
    message: str = ""
    failed_at_s: float | None = None
    metrics: TrackingMetrics | None = None

    def __post_init__(self):
        if self.status not in STATUSES:
            raise ParameterError(f"run status must be one of {', '.join(STATUSES)}; got {self.status!r}")

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    def __eq__(self, other) -> bool:
        """Equal fields, the metrics compared value by value (as their rows are)."""
        if not isinstance(other, RunOutcome):
            return NotImplemented
        return self.to_row(0, None) == other.to_row(0, None)

    __hash__ = None  # metrics hold arrays

    @classmethod
    def classify(cls, outcome) -> RunOutcome:
        """The record of an outcome: a Result (ok, with its metrics) or the pidrobust error that
        stopped the run (diverged with its time, unstable, or error)."""
        if isinstance(outcome, SimulationDiverged):
            return cls("diverged", str(outcome), outcome.time)
        if isinstance(outcome, UnstableSettingsError):
            return cls("unstable", str(outcome))
        if isinstance(outcome, PidRobustError):
            return cls("error", str(outcome))
        return cls("ok", metrics=outcome.metrics())

    def to_row(self, index: int, params) -> SweepRow:
        """The sweep row of this outcome (JSON-friendly: metrics as lists), keys `ROW_KEYS`."""
        metrics = None if self.metrics is None else self.metrics.to_dict()
        return SweepRow(
            index=index,
            params=params,
            status=self.status,
            message=self.message,
            failed_at_s=self.failed_at_s,
            metrics=metrics,
        )

    @classmethod
    def from_row(cls, row: dict) -> RunOutcome:
        """The outcome a sweep row records (also a row written with the old ``"error"`` key)."""
        metrics = row.get("metrics")
        return cls(
            row["status"],
            _message(row),
            row.get("failed_at_s"),
            None if metrics is None else TrackingMetrics.from_dict(metrics),
        )


def _message(row: dict) -> str:
    return dict.get(row, "message", dict.get(row, _OLD_MESSAGE_KEY, ""))


class SweepRow(dict):
    """A sweep row: a plain dict of `ROW_KEYS` (it is written as JSON as it is), whose old key
    ``"error"`` still reads the message for one release, with a DeprecationWarning."""

    def __missing__(self, key):
        if key == _OLD_MESSAGE_KEY and "message" in self:
            _warn_old_key()
            return self["message"]
        raise KeyError(key)

    def get(self, key, default=None):
        if key == _OLD_MESSAGE_KEY and key not in self and "message" in self:
            _warn_old_key()
            return self["message"]
        return super().get(key, default)


def _warn_old_key() -> None:
    warnings.warn(
        'a sweep row\'s "error" is deprecated and will be removed: use row["message"]', DeprecationWarning, stacklevel=3
    )


def upgrade_row(row: dict) -> SweepRow:
    """A row as this version writes it, from one read from a file: the keys in `ROW_KEYS` order,
    the message under ``"message"`` (an old row's ``"error"``), ``failed_at_s`` None where absent.

    Raises:
        KeyError: the row lacks ``index``, ``params``, ``status`` or ``metrics``, or has no message.
    """
    if "message" not in row and _OLD_MESSAGE_KEY not in row:
        raise KeyError("message")
    values = {**row, "message": _message(row), "failed_at_s": row.get("failed_at_s")}
    values.pop(_OLD_MESSAGE_KEY, None)
    return SweepRow({key: values[key] for key in ROW_KEYS})

"""One run-outcome record (`RunOutcome`) behind sweep rows and RunRecords; old rows still read."""

from __future__ import annotations

import functools
import json
import warnings

import pytest

from pidrobust.batch.outcome import ROW_KEYS, STATUSES, RunOutcome, SweepRow, upgrade_row
from pidrobust.batch.runner import RunRecord, run_scenarios
from pidrobust.batch.sweep import outcome_status, run_sweep
from pidrobust.exceptions import ParameterError
from pidrobust.io.scenario_spec import build_scenario

BASE = {"robot": "paper", "friction": "none", "duration": 0.2, "dt": 5e-4}
#: ok; refused by the stability check; diverging; an invalid gain (refused while building).
POINTS = [
    {**BASE, "gamma": 0.0275},
    {**BASE, "gamma": 0.01},
    {**BASE, "gamma": 0.01, "stability_check": False},
    {**BASE, "gamma": -1.0},
]


@pytest.fixture(scope="module")
def both():
    """The four points as sweep rows and as RunRecords of run_scenarios."""
    rows = run_sweep(POINTS, check=False).rows
    records = run_scenarios([functools.partial(build_scenario, p) for p in POINTS])
    return rows, records


def test_a_sweep_row_and_a_run_record_say_the_same(both):
    """ok, unstable, diverged and error: the same status, message, time and metrics through a row and a record."""
    rows, records = both
    assert [r["status"] for r in rows] == [r.status for r in records] == ["ok", "unstable", "diverged", "error"]
    for row, record in zip(rows, records, strict=True):
        assert list(row) == list(ROW_KEYS)
        assert row["message"] == record.message and row["failed_at_s"] == record.failed_at_s
        assert row == record.to_row(row["params"])
        assert RunRecord.from_row(row) == RunRecord(row["index"], RunOutcome.from_row(row))
        assert RunOutcome.from_row(row).to_row(row["index"], row["params"]) == row
    assert rows[0]["message"] == "" and rows[0]["metrics"] == records[0].metrics.to_dict()
    assert "unstable" in rows[1]["message"] and rows[1]["failed_at_s"] is None and rows[1]["metrics"] is None
    assert "diverged" in rows[2]["message"] and 0 < rows[2]["failed_at_s"] <= BASE["duration"]
    assert "gamma" in rows[3]["message"] and "must be > 0" in rows[3]["message"] and records[3].metrics is None


def test_an_unknown_status_is_refused():
    """A RunOutcome's status is one of STATUSES, else ParameterError listing them."""
    with pytest.raises(ParameterError, match="ok, diverged, unstable, error"):
        RunOutcome("crashed")
    assert RunOutcome("ok").ok and not RunOutcome("error", "bad").ok and STATUSES[0] == "ok"


def _old_format(row: dict, failed_at: bool = True) -> dict:
    """A row as the previous version wrote it: the message under "error" (and, before that, no failed_at_s)."""
    old = {"index": row["index"], "params": row["params"], "status": row["status"], "error": row["message"]}
    if failed_at:
        old["failed_at_s"] = row["failed_at_s"]
    return {**old, "metrics": row["metrics"]}


def test_a_journal_of_the_previous_version_resumes_without_recomputing(tmp_path, both, monkeypatch):
    """rows.jsonl written with the old "error" key: every row is taken, read under "message", nothing runs again."""
    rows, _ = both
    points = POINTS[:3]  # the sweep's check refuses the invalid point before anything runs
    out = tmp_path / "out"
    run_sweep(points, out=out)
    lines = [json.loads(x) for x in (out / "rows.jsonl").read_text().splitlines()]
    old = [_old_format(r, failed_at=r["index"] != 1) for r in lines]
    (out / "rows.jsonl").write_text("".join(json.dumps(r) + "\n" for r in old))
    import pidrobust.batch.sweep as sw

    monkeypatch.setattr(sw, "run_points", lambda chunk: pytest.fail(f"recomputed {chunk}"))
    again = run_sweep(points, out=out).rows
    assert again == rows[:3] and all(list(r) == list(ROW_KEYS) for r in again)
    header = (out / "results.csv").read_text().splitlines()[0].split(",")
    assert header[:4] == ["index", "status", "message", "failed_at_s"]
    assert [r["message"] for r in json.loads((out / "results.json").read_text())["rows"]] == [
        r["message"] for r in rows[:3]
    ]


def test_an_old_row_reads_into_the_same_record(both):
    """RunRecord.from_row and upgrade_row read a row written with "error" as the row written with "message"."""
    rows, records = both
    for row, record in zip(rows, records, strict=True):
        old = _old_format(row)
        assert RunRecord.from_row(old).message == record.message
        assert upgrade_row(old) == row and upgrade_row(_old_format(row, failed_at=False))["failed_at_s"] is None
    with pytest.raises(KeyError):
        upgrade_row({"index": 0, "params": {}, "status": "ok", "metrics": None})


def test_a_rows_old_error_key_works_and_warns(both):
    """row["error"] and row.get("error") give the message with a DeprecationWarning naming "message"; the new key does not warn."""
    row = both[0][1]
    assert isinstance(row, SweepRow)
    with pytest.warns(DeprecationWarning, match='row\\["message"\\]'):
        assert row["error"] == row["message"]
    with pytest.warns(DeprecationWarning, match="message"):
        assert row.get("error") == row["message"]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert row["message"] and row.get("message") == row["message"] and row.get("other", 1) == 1
        with pytest.raises(KeyError):
            row["other"]


def test_outcome_status_is_deprecated_and_agrees(both):
    """outcome_status (kept one release) warns, naming RunOutcome.classify, and gives its status, message, time."""
    error = ParameterError("gamma must be > 0")
    with pytest.warns(DeprecationWarning, match="RunOutcome.classify"):
        assert outcome_status(error) == ("error", "gamma must be > 0", None)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert RunOutcome.classify(error) == RunOutcome("error", "gamma must be > 0")

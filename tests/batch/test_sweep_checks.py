"""A sweep is checked whole before its first point runs; its folder is locked; its journal heals."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from pidrobust.batch.sweep import check_points, check_sweep, expand_points, run_sweep, sweep
from pidrobust.cli.main import main
from pidrobust.exceptions import ParameterError

BASE = {"robot": "paper", "duration": 0.02}


def test_a_bad_point_stops_the_sweep_before_any_point_runs(tmp_path):
    """The last point's bad value is refused before the first one runs: no journal, no rows."""
    points = [dict(BASE, seed=0), dict(BASE, seed=1), dict(BASE, controller="foo")]
    with pytest.raises(ParameterError, match=r"sweep point 2 of 3: unknown controller 'foo'"):
        run_sweep(points, out=tmp_path / "o")
    assert not (tmp_path / "o" / "rows.jsonl").exists()


@pytest.mark.parametrize(
    "sections, message",
    [
        ({"base": {"durration": 1}}, "did you mean 'duration'"),
        ({"base": BASE, "grid": {"gama": [0.1]}}, "did you mean 'gamma'"),
        ({"base": BASE, "grid": {"seed": 3}}, "non-empty list"),
        ({"base": BASE, "samples": {"seed": ["gauss", 0, 1]}, "n_samples": 2}, "distribution"),
        ({"base": BASE, "n_samples": -1}, "n_samples must be >= 0"),
        ({"base": BASE, "n_samples": True}, "n_samples must be an integer"),
        ({"base": BASE, "seed_": -3}, "sweep seed must be >= 0"),
        ({"base": BASE, "chunk_size": 0}, "chunk_size must be >= 1"),
        ({"base": [1, 2]}, "'base' must be a table"),
    ],
)
def test_sweep_sections_are_checked(sections, message):
    """Unknown keys (with a close match), wrong types and out-of-range counts are refused by name."""
    with pytest.raises(ParameterError, match=message):
        check_sweep(**sections)


def test_the_number_of_points_is_bounded_before_drawing():
    """10**11 samples are refused at once, saying how many, without drawing them."""
    with pytest.raises(ParameterError, match=r"1e\+11.*limit"):
        expand_points(BASE, samples={"payload_kg": ["uniform", 0, 1]}, n_samples=10**11)


def test_the_total_work_is_bounded():
    """Points whose physics steps add up beyond the limit are refused before running."""
    points = [dict(BASE, duration=1e4, dt=1e-4, seed=i) for i in range(2000)]  # 2000 x 1e8 steps
    with pytest.raises(ParameterError, match="physics steps in all"):
        check_points(points)


def test_failed_points_make_the_sweep_exit_1_with_the_count_and_first_reason(tmp_path, capsys):
    """A finished sweep with an unstable point exits 1; stderr says how many failed and why the first did."""
    spec = tmp_path / "s.toml"
    spec.write_text("[base]\nduration = 0.02\n[grid]\ndt = [1e-4, 2e-3]\n")
    assert main(["sweep", str(spec), "--out", str(tmp_path / "o")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "1 of 2 points failed; first: point 1 unstable" in err[0]


def test_a_cut_journal_line_is_dropped_and_recomputed_once(tmp_path):
    """A journal whose last line was cut is repaired: the next rows start on a line of their own."""
    out = tmp_path / "o"
    sweep(BASE, {"seed": [0, 1, 2]}, chunk_size=1, out=out)
    journal = out / "rows.jsonl"
    lines = journal.read_text().splitlines(keepends=True)
    journal.write_text("".join(lines[:2]) + lines[2][: len(lines[2]) // 2])
    first = sweep(BASE, {"seed": [0, 1, 2]}, chunk_size=1, out=out)
    sweep(BASE, {"seed": [0, 1, 2]}, chunk_size=1, out=out)
    rows = [json.loads(line) for line in journal.read_text().splitlines()]  # every line whole
    assert sorted(r["index"] for r in rows) == [0, 1, 2]
    assert [r["status"] for r in first.rows] == ["ok"] * 3


def test_two_sweeps_cannot_share_one_folder(tmp_path):
    """While a sweep writes to a folder, a second one on it is refused naming the first's pid."""
    out = tmp_path / "o"
    out.mkdir()
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import time; from pidrobust._files import output_lock\n"
            f"with output_lock({str(out / '.lock')!r}):\n    print('held', flush=True); time.sleep(30)",
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(ParameterError, match=rf"another run \(pid {holder.pid}\)"):
            sweep(BASE, {"seed": [0, 1]}, out=out)
        assert not (out / "rows.jsonl").exists()
    finally:
        holder.kill()
        holder.wait()


@pytest.mark.parametrize(
    "law, message",
    [
        (["uniform", 1], "two finite numbers"),
        (["uniform", 2, 1], "LO <= HI"),
        (["loguniform", 0, 1], "0 < LO"),
        (["normal", 0, -1], "STD >= 0"),
        (["integers", 0, -5], "whole LO < HI"),
        (["integers", 0, 2.5], "whole LO < HI"),
        (["choice", []], "at least one value"),
        (["uniform", "a", 1], "two finite numbers"),
    ],
)
def test_sample_laws_are_checked_before_drawing(law, message):
    """A sample law with missing, non-numeric or out-of-order arguments is refused by name."""
    with pytest.raises(ParameterError, match=message):
        check_sweep(BASE, samples={"payload_kg": law}, n_samples=2)


@pytest.mark.parametrize(
    "law", [["uniform", True, 1], ["uniform", float("nan"), 1], ["loguniform", 0, 1], ["choice"]], ids=repr
)
def test_expand_points_checks_its_sample_laws_too(law):
    """expand_points (public) refuses what check_sweep refuses, instead of numpy's OverflowError or a log(0) warning."""
    import warnings

    from pidrobust.batch.sweep import expand_points

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(ParameterError, match="sample 'payload_kg'"):
            expand_points(BASE, samples={"payload_kg": law}, n_samples=2)

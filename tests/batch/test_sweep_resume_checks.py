"""Sweeps are never silently wrong and never crash on what they find in their folder (issue 23):
a key both gridded and sampled, a named file edited between runs, corrupt rows and records,
nested lists."""

from __future__ import annotations

import json

import pytest

from pidrobust.batch.sweep import load_spec, run_sweep, sweep
from pidrobust.cli.main import main
from pidrobust.exceptions import ParameterError
from pidrobust.io.scenario_spec import build_scenario, check_spec
from tests.conftest import CARTESIAN_URDF

BASE = {"duration": 0.02}


def test_a_key_in_grid_and_samples_is_refused():
    """gamma in [grid] and in [samples]: the draws would replace every grid value; refused, naming it."""
    with pytest.raises(ParameterError, match="'gamma' is both in \\[grid\\] and in \\[samples\\]"):
        sweep(BASE, {"gamma": [0.02, 0.03]}, {"gamma": ["uniform", 0.01, 0.05]}, 2)


def test_a_top_level_key_under_base_names_the_toml_rule(tmp_path):
    """n_samples written after [base] (TOML puts it in [base]) is explained, not 'unknown base key'."""
    spec = tmp_path / "s.toml"
    spec.write_text('[base]\nduration = 0.02\nn_samples = 2\n[samples]\ngamma = ["uniform", 0.01, 0.05]\n')
    with pytest.raises(ParameterError, match="'n_samples' is a top-level key of a sweep file"):
        load_spec(spec)


@pytest.mark.parametrize(
    "spec",
    [{"gamma": [[0.02, 0.03]]}, {"kp": [[100.0]]}, {"torque_limit": [[50.0, 50.0]]}],
    ids=["gamma", "kp", "torque_limit"],
)
def test_nested_lists_are_refused_by_the_spec_check(spec):
    """A list of lists for a per-joint key is refused before anything is loaded or run."""
    with pytest.raises(ParameterError, match="flat list, one per joint"):
        check_spec({**BASE, **spec})
    with pytest.raises(ParameterError, match="flat list"):
        build_scenario({**BASE, **spec})


def test_nested_lists_in_base_and_grid_stop_the_sweep_before_it_runs(tmp_path):
    """[base] gamma = [[..]] and a grid value [[..]] stop the sweep before any row is written."""
    with pytest.raises(ParameterError, match="flat list"):
        sweep({**BASE, "gamma": [[0.02, 0.03]]}, out=tmp_path / "a")
    with pytest.raises(ParameterError, match="sweep point 0 of 1: .*flat list"):
        sweep(BASE, {"gamma": [[[0.02, 0.03]]]}, out=tmp_path / "b")
    assert not (tmp_path / "a" / "rows.jsonl").exists() and not (tmp_path / "b" / "rows.jsonl").exists()


def _interrupted(out, points, keep: int):
    """Run the sweep, then cut its journal back to its first ``keep`` rows (an interrupted run)."""
    run_sweep(points, out=out, chunk_size=1)
    lines = (out / "rows.jsonl").read_text().splitlines(keepends=True)
    (out / "rows.jsonl").write_text("".join(lines[:keep]))


def test_resume_after_the_urdf_changed_is_refused(tmp_path):
    """Rows of the old arm are never mixed with rows of the edited one: the resume is refused, naming the file."""
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(CARTESIAN_URDF)
    points = [{**BASE, "robot": str(urdf), "gamma": g, "m_hat": 1.0} for g in (0.02, 0.03, 0.04)]
    out = tmp_path / "out"
    _interrupted(out, points, keep=1)
    urdf.write_text(CARTESIAN_URDF.replace('mass value="2.0"', 'mass value="4.0"'))
    with pytest.raises(ParameterError, match="arm.urdf'.* changed since its rows were computed"):
        run_sweep(points, out=out, chunk_size=1)
    urdf.write_text(CARTESIAN_URDF)  # restored: the resume goes on
    assert [r["status"] for r in run_sweep(points, out=out).rows] == ["ok"] * 3


def test_resume_after_the_trajectory_csv_changed_is_refused(tmp_path):
    """A trajectory CSV named by the points is fingerprinted too."""
    csv = tmp_path / "ref.csv"
    csv.write_text("t,q1,q2\n" + "".join(f"{0.01 * i},0,{0.001 * i}\n" for i in range(6)))
    points = [{"trajectory": str(csv), "gamma": g} for g in (0.02, 0.03)]
    out = tmp_path / "out"
    _interrupted(out, points, keep=1)
    csv.write_text(csv.read_text().replace(",0,", ",0.01,"))
    with pytest.raises(ParameterError, match="ref.csv'.* changed"):
        run_sweep(points, out=out)


@pytest.mark.parametrize(
    "line",
    [
        "{}",
        "[1, 2]",
        '"text"',
        '{"index": 99, "params": {}, "status": "ok", "message": "", "metrics": null}',
        "{not json",
    ],
    ids=["empty-object", "list", "string", "index-out-of-range", "not-json"],
)
def test_a_corrupt_journal_line_is_recomputed(tmp_path, line):
    """A line of rows.jsonl that is no row of this sweep is dropped and its point runs again: all rows, no crash."""
    points = [{**BASE, "gamma": g} for g in (0.02, 0.03)]
    out = tmp_path / "out"
    _interrupted(out, points, keep=1)
    with open(out / "rows.jsonl", "a") as f:
        f.write(line + "\n")
    rows = run_sweep(points, out=out).rows
    assert [r["index"] for r in rows] == [0, 1] and all(r["status"] == "ok" for r in rows)
    assert [r["params"]["gamma"] for r in rows] == [0.02, 0.03]


def test_a_row_of_other_parameters_is_not_taken(tmp_path):
    """A journal row whose parameters are not its point's (an edited journal) is recomputed, not reported."""
    points = [{**BASE, "gamma": g} for g in (0.02, 0.03)]
    out = tmp_path / "out"
    run_sweep(points, out=out)
    rows = [json.loads(x) for x in (out / "rows.jsonl").read_text().splitlines()]
    rows[1]["params"]["gamma"] = 0.5
    rows[1]["metrics"] = None
    (out / "rows.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    again = run_sweep(points, out=out).rows
    assert again[1]["params"]["gamma"] == 0.03 and again[1]["metrics"] is not None


@pytest.mark.parametrize("text", ["garbage", "[]", '{"points": 2}', ""], ids=["garbage", "list", "no-print", "empty"])
def test_a_corrupt_sweep_record_is_refused_with_what_to_do(tmp_path, text, capsys):
    """A corrupt sweep.json: one line naming the file and what to do (from Python and from the command)."""
    points = [{**BASE, "gamma": g} for g in (0.02, 0.03)]
    out = tmp_path / "out"
    _interrupted(out, points, keep=1)
    (out / "sweep.json").write_text(text)
    with pytest.raises(ParameterError, match="sweep.json' is not a readable sweep record.*delete the folder"):
        run_sweep(points, out=out)
    spec = tmp_path / "s.toml"
    spec.write_text("[base]\nduration = 0.02\n[grid]\ngamma = [0.02, 0.03]\n")
    assert main(["sweep", str(spec), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "not a readable sweep record" in err


def test_rows_without_a_record_are_refused(tmp_path):
    """Rows with their sweep.json deleted cannot be told apart from another sweep's: refused."""
    points = [{**BASE, "gamma": g} for g in (0.02, 0.03)]
    out = tmp_path / "out"
    _interrupted(out, points, keep=1)
    (out / "sweep.json").unlink()
    with pytest.raises(ParameterError, match="no sweep.json"):
        run_sweep(points, out=out)

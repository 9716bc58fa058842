"""What is computed is never lost to the way it is shown: every command prints in any encoding
and writes its files first; a full disk still shows the table (exit 2 naming the file); a closed
stdout ends quietly (exit 141, no traceback) after the files were written; every ``--out`` is
locked; a diverged run's saved partial result says so."""

from __future__ import annotations

import errno
import io
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pidrobust._files import lock_path, output_lock
from pidrobust._text import plain, plain_streams
from pidrobust.cli.main import CLOSED_PIPE_STATUS, main

ROOT = Path(__file__).resolve().parents[2]
SWEEP = "[base]\nduration = 0.05\n[grid]\nseed = [0, 1]\n"

#: One short run of every command; {tmp} is the test's folder. The files each must write.
COMMANDS = {
    "reproduce": (
        ["reproduce", "--cases", "case1", "--duration", "0.2", "--jobs", "1", "--out", "{tmp}/r"],
        ["r/report.html"],
    ),
    "simulate": (
        ["simulate", "--duration", "0.2", "--out", "{tmp}/run.npz", "--csv", "{tmp}/run.csv"],
        ["run.npz", "run.csv"],
    ),
    "analyze": (["analyze", "gamma", "--gammas", "0.03", "--duration", "0.2", "--out", "{tmp}/g"], ["g"]),
    "export": (["export", "--duration", "0.2", "--control-period", "5e-4", "--out", "{tmp}/e.yaml"], ["e.yaml"]),
    "robots": (["robots"], []),
    "check": (["check", "--samples", "20"], []),
    "sweep": (["sweep", "{tmp}/s.toml", "--out", "{tmp}/s"], ["s/results.csv"]),
}
ENCODINGS = {
    "PYTHONIOENCODING=ascii": {"PYTHONIOENCODING": "ascii"},
    "LC_ALL=C PYTHONUTF8=0": {"LC_ALL": "C", "LANG": "C", "PYTHONUTF8": "0", "PYTHONCOERCECLOCALE": "0"},
}


def _env(extra: dict) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONIOENCODING", "LC_ALL", "LANG", "PYTHONUTF8")}
    env["PYTHONPATH"] = str(ROOT / "src")
    env.update(extra)
    return env


def _argv(argv: list[str], tmp: Path) -> list[str]:
    return [a.replace("{tmp}", str(tmp)) for a in argv]


def test_plain_spells_what_ascii_cannot_hold():
    """plain(): the characters the output uses in a plain spelling, accents dropped, else '?'."""
    assert plain("γ — ≤ ² ≥ ± λmin µs é 日") == "gamma - <= ^2 >= +/- lambdamin us e ?"
    assert plain("plain ascii [rad]") == "plain ascii [rad]"


def test_plain_streams_write_what_the_encoding_cannot_encode():
    """An ASCII stream under plain_streams prints '—' and 'γ' plainly; its own handler comes back after."""
    raw = io.BytesIO()
    stream = io.TextIOWrapper(raw, encoding="ascii", errors="strict")
    with plain_streams(stream):
        print("Table 1 — γ ≤ 0.03", file=stream)
        stream.flush()
    assert raw.getvalue() == b"Table 1 - gamma <= 0.03\n" and stream.errors == "strict"
    chosen = io.TextIOWrapper(io.BytesIO(), encoding="ascii", errors="replace")
    with plain_streams(chosen):
        assert chosen.errors == "replace"  # a handler the user chose stays


@pytest.mark.parametrize("encoding", list(ENCODINGS))
@pytest.mark.parametrize("command", list(COMMANDS))
def test_every_command_prints_in_any_encoding_and_writes_its_files(command, encoding, tmp_path):
    """Under an ASCII-only stdout each command exits 0 without a traceback and writes its files."""
    (tmp_path / "s.toml").write_text(SWEEP)
    argv, files = COMMANDS[command]
    done = subprocess.run(
        [sys.executable, "-m", "pidrobust", *_argv(argv, tmp_path)],
        env=_env(ENCODINGS[encoding]),
        cwd=tmp_path,
        capture_output=True,
        timeout=600,
    )
    err = done.stderr.decode("ascii", "replace")
    assert done.returncode == 0 and "Traceback" not in err, err
    assert done.stdout.decode("ascii")  # printed, in ASCII (decoding fails on any other byte)
    for name in files:
        assert (tmp_path / name).exists(), name


def test_reproduce_writes_its_report_before_it_prints(tmp_path, monkeypatch):
    """reproduce: the report is on disk before the first table line is printed."""
    from pidrobust.cli import reproduce

    seen = []

    def tables(study):
        seen.append((tmp_path / "r" / "report.html").exists())
        return "tables"

    monkeypatch.setattr(reproduce, "format_tables", tables)
    assert (
        main(["reproduce", "--cases", "case1", "--duration", "0.2", "--jobs", "1", "--out", str(tmp_path / "r")]) == 0
    )
    assert seen == [True]


# ----------------------------------------------------------------------------- a closed stdout
@pytest.mark.parametrize("command", ["simulate", "robots", "reproduce"])
def test_a_closed_stdout_ends_quietly_after_the_files_were_written(command, tmp_path):
    """stdout closed by its reader before anything is printed: exit 141, nothing on stderr, files written."""
    (tmp_path / "s.toml").write_text(SWEEP)
    argv, files = COMMANDS[command]
    proc = subprocess.Popen(
        [sys.executable, "-m", "pidrobust", *_argv(argv, tmp_path)],
        env=_env({}),
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    proc.stdout.close()  # the reader is gone (`| head` that has read enough)
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=600) == CLOSED_PIPE_STATUS, err
    assert err == "", err
    for name in files:
        assert (tmp_path / name).exists(), name


def test_a_closed_stdout_in_process_returns_141(monkeypatch, capsys):
    """main(): a stdout that raises BrokenPipeError ends the command with 141 and no message."""

    class Closed(io.StringIO):
        def write(self, text):
            raise BrokenPipeError(errno.EPIPE, "Broken pipe")

    monkeypatch.setattr(sys, "stdout", Closed())
    assert main(["robots"]) == CLOSED_PIPE_STATUS
    assert capsys.readouterr().err == ""


# ----------------------------------------------------------------------------- a full disk
def _full_disk(monkeypatch):
    """Every rename into place (atomic writes, the report's swap) fails as on a full disk."""

    def full(src, dst, *args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device", str(dst))

    monkeypatch.setattr(os, "replace", full)
    monkeypatch.setattr(os, "rename", full)


FULL = {
    "simulate": (["simulate", "--duration", "0.2", "--out", "{tmp}/run.npz"], "max|e| [rad]", "run.npz"),
    "analyze gamma": (["analyze", "gamma", "--gammas", "0.03", "--duration", "0.2", "--out", "{tmp}/g"], "gamma", "g"),
    "export": (
        ["export", "--duration", "0.2", "--control-period", "5e-4", "--out", "{tmp}/e.yaml"],
        "max|e| as exported",
        "e.yaml",
    ),
    "reproduce": (
        ["reproduce", "--cases", "case1", "--duration", "0.2", "--jobs", "1", "--out", "{tmp}/r"],
        "[PASS]",
        "r",
    ),
}


@pytest.mark.parametrize("name", list(FULL))
def test_a_full_disk_still_prints_the_result_and_says_what_failed(name, tmp_path, monkeypatch, capsys):
    """The files cannot be written: the computed table is printed all the same, then exit 2 with
    one line naming the file and the reason."""
    argv, shown, target = FULL[name]
    _full_disk(monkeypatch)
    assert main(_argv(argv, tmp_path)) == 2
    out, err = capsys.readouterr()
    assert shown in out, out
    assert len(err.strip().splitlines()) == 1 and "No space left on device" in err and target in err, err


# ----------------------------------------------------------------------------- one run per --out
LOCKED = {
    "simulate --out": (["simulate", "--duration", "0.2", "--out", "{tmp}/run.npz"], "run.npz"),
    "simulate --out NAME (saved as NAME.npz)": (["simulate", "--duration", "0.2", "--out", "{tmp}/run"], "run.npz"),
    "simulate --csv": (["simulate", "--duration", "0.2", "--csv", "{tmp}/run.csv"], "run.csv"),
    "analyze gamma": (["analyze", "gamma", "--gammas", "0.03", "--duration", "0.2", "--out", "{tmp}/o"], "o"),
    "analyze sampling": (["analyze", "sampling", "--out", "{tmp}/o"], "o"),
    "analyze attenuation": (["analyze", "attenuation", "--out", "{tmp}/o"], "o"),
    "analyze montecarlo": (["analyze", "montecarlo", "--out", "{tmp}/o"], "o"),
    "reproduce": (["reproduce", "--out", "{tmp}/o"], "o"),
    "sweep": (["sweep", "{tmp}/s.toml", "--out", "{tmp}/o"], "o"),
    "export --out": (["export", "--out", "{tmp}/e.yaml"], "e.yaml"),
    "export (default file)": (["export"], "paper-ros2-control.yaml"),
    "view --html": (["view", "--case", "case1", "--html", "{tmp}/v.html"], "v.html"),
}


@pytest.mark.parametrize("name", list(LOCKED))
def test_a_second_run_into_the_same_out_is_refused_before_any_work(name, tmp_path, monkeypatch, capsys):
    """While another run holds an output's lock, a command writing there exits 2 naming that run,
    before any simulation, and leaves the output alone."""
    import pidrobust.sim.simulate as simulate_module
    from pidrobust.studies.paper import reproduce

    def no_work(*args, **kwargs):
        raise AssertionError("work started while another run held the output's lock")

    monkeypatch.setattr(simulate_module, "_prepare", no_work)
    monkeypatch.setattr(reproduce, "run_study", no_work)
    monkeypatch.chdir(tmp_path)
    (tmp_path / "s.toml").write_text(SWEEP)
    argv, target = LOCKED[name]
    with output_lock(lock_path(tmp_path / target)):
        code = main(_argv(argv, tmp_path))
    err = capsys.readouterr().err
    assert code == 2 and f"another run (pid {os.getpid()})" in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / target).exists()


def test_the_lock_file_is_gone_after_the_run(tmp_path):
    """A command leaves no lock file beside its output."""
    assert main(["simulate", "--duration", "0.1", "--out", str(tmp_path / "run.npz")]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.npz"]


# ----------------------------------------------------------------------------- export
def test_export_checks_its_outputs_before_the_design(tmp_path, monkeypatch, capsys):
    """export --out under a file, or a default file that is a folder, is refused before the gains
    are designed or simulated."""
    from pidrobust.io import gain_files

    def no_work(*args, **kwargs):
        raise AssertionError("the export was designed before its output was checked")

    monkeypatch.setattr(gain_files, "export_from_spec", no_work)
    (tmp_path / "FILE").write_text("x")
    assert main(["export", "--out", str(tmp_path / "FILE" / "e.yaml")]) == 2
    assert "FILE' is a file, not a folder" in capsys.readouterr().err
    monkeypatch.chdir(tmp_path)
    (tmp_path / "ur5-ros2-control.yaml").mkdir()
    assert main(["export", "--robot", "ur5"]) == 2
    assert "is a directory" in capsys.readouterr().err


def test_export_says_what_simulate_says():
    """export carries the design's FLAG lines (the same text simulate prints under its design
    table) in its warnings, and the scenario's warnings."""
    from pidrobust.io.gain_files import export_from_spec, render
    from pidrobust.io.scenario_spec import build_scenario

    spec = {"robot": "ur5", "duration": 0.2, "dt": 1e-3, "tolerance": 1e-4, "friction": "static"}
    _, design = build_scenario(spec, with_design=True)
    flags = design.flag_lines()
    assert flags and all(line.startswith("FLAG ") and line in design.table() for line in flags)
    export = export_from_spec(spec, simulate=False)
    assert list(export.flags) == flags
    assert [line for line in export.warnings() if line.startswith("FLAG")] == flags
    assert any("friction 'static' is zero" in line for line in export.warnings())
    import json

    assert json.loads(render(export, "json"))["warnings"] == export.warnings()


def test_export_prints_the_flag_lines(capsys, tmp_path):
    """On the command line, the FLAG lines are printed as simulate prints them."""
    out = tmp_path / "e.json"
    assert main(["export", "--robot", "ur5", "--duration", "0.2", "--tolerance", "1e-4", "--no-simulate",
                 "--format", "json", "--out", str(out)]) == 0  # fmt: skip
    printed = [line for line in capsys.readouterr().out.splitlines() if line.startswith("FLAG ")]
    import json

    assert printed and printed == [w for w in json.loads(out.read_text())["warnings"] if w.startswith("FLAG")]


# ----------------------------------------------------------------------------- a diverged run
def test_a_diverged_runs_partial_result_says_so_in_file_result_and_metrics(paper_robot, tmp_path):
    """The partial Result of a diverged run is marked (status, time, reason), keeps the mark
    through save and load, and its metrics and their printout say so; a normal run is 'ok'."""
    from pidrobust import SimulationDiverged
    from pidrobust.cli.common import joint_metrics_table
    from pidrobust.control.laws import make_controller
    from pidrobust.plant.disturbance import ConstantDisturbance
    from pidrobust.sim.result import Result
    from pidrobust.sim.simulate import Scenario, simulate
    from pidrobust.studies import paper

    blown = Scenario(
        paper_robot,
        make_controller("robust-pid"),
        paper.trajectory(),
        duration=0.05,
        disturbance=ConstantDisturbance([1e9, 0.0]),
        stability_check=False,
    )
    with pytest.raises(SimulationDiverged) as info:
        simulate(blown)
    partial = info.value.partial_result
    assert partial.status == "diverged"
    assert partial.diverged == {"time": info.value.time, "step": info.value.step, "reason": info.value.reason}
    loaded = Result.load(partial.save(tmp_path / "partial.npz"))
    assert loaded.status == "diverged" and loaded.diverged == partial.diverged
    metrics = loaded.metrics()
    assert metrics.diverged == partial.diverged and metrics.to_dict()["diverged"] == partial.diverged
    assert str(metrics).startswith("DIVERGED at t = ")
    assert joint_metrics_table(loaded.joint_names, metrics).startswith("DIVERGED at t = ")
    ok = simulate(Scenario(paper_robot, make_controller("robust-pid"), paper.trajectory(), duration=0.02))
    assert ok.status == "ok" and Result.load(ok.save(tmp_path / "ok.npz")).diverged is None
    assert "diverged" not in ok.metrics().to_dict() and "DIVERGED" not in str(ok.metrics())
    assert np.all(np.isfinite(metrics.max_abs_error))


def test_a_sweep_whose_tables_cannot_be_written_still_prints_its_counts(tmp_path, monkeypatch, capsys):
    """sweep: results.csv on a full disk; the counts are printed, then exit 2 naming the file; the
    rows are in rows.jsonl."""
    from pidrobust.batch.sweep import SweepResult

    def full(self, path):
        raise OSError(errno.ENOSPC, "No space left on device", str(path))

    monkeypatch.setattr(SweepResult, "to_csv", full)
    (tmp_path / "s.toml").write_text(SWEEP)
    assert main(["sweep", str(tmp_path / "s.toml"), "--out", str(tmp_path / "s")]) == 2
    out, err = capsys.readouterr()
    assert "2 points: 2 ok" in out, out
    assert len(err.strip().splitlines()) == 1 and "No space left on device" in err and "results.csv" in err, err
    assert len((tmp_path / "s" / "rows.jsonl").read_text().splitlines()) == 2


def test_export_warns_where_its_reference_file_leaves_the_limits_as_simulate_does(tmp_path, capsys):
    """A --trajectory beyond a joint's velocity limit (the paper arm's 10 rad/s): export and
    simulate print the same warning."""
    path = tmp_path / "fast.csv"
    path.write_text("t,q1,q2\n0,0.7,1.1\n0.1,0.7,3.0\n0.2,0.7,1.1\n0.3,0.7,1.1\n")
    common = ["--trajectory", str(path), "--duration", "0.2"]
    main(["simulate", *common])
    simulate_err = capsys.readouterr().err
    main(["export", *common, "--control-period", "5e-4", "--no-simulate", "--out", str(tmp_path / "e.yaml")])
    export_out = capsys.readouterr().out
    said = [line.split("warning: ", 1)[1] for line in simulate_err.splitlines() if str(path) in line]
    assert said and all(f"WARNING {line}" in export_out for line in said)

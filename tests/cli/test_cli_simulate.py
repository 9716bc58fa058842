"""`pidrobust simulate` as a user runs it (a subprocess): JSON output, saved results, bad arguments."""

import json
import subprocess
import sys

import numpy as np
import pytest

from pidrobust.sim.result import Result

METRICS = ("max_abs_error", "norm2", "l2", "rms_error", "peak_torque", "rms_torque", "saturated_fraction")


def _run(*args):
    return subprocess.run(
        [sys.executable, "-m", "pidrobust", "simulate", *args], capture_output=True, text=True, timeout=120
    )


def test_json_prints_one_object_with_settings_and_per_joint_metrics(tmp_path):
    """--json prints exactly one JSON object: the settings and each metric as a per-joint list, equal to the saved result's."""
    out = tmp_path / "run.npz"
    proc = _run(
        "--duration", "0.05", "--disturbance", "constant:-10,20", "--friction", "dahl", "--seed", "3",
        "--json", "--out", str(out),
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.count("\n") == 1
    data = json.loads(proc.stdout)
    assert set(data) >= {"settings", "metrics"}
    for key in METRICS:
        assert isinstance(data["metrics"][key], list) and len(data["metrics"][key]) == 2, key
    settings = data["settings"]
    assert settings["duration"] == 0.05 and settings["dt"] == 1e-4
    assert settings["controller"]["type"] == "robust-pid"
    assert settings["disturbance"] == {"type": "constant", "value": [-10.0, 20.0]}
    assert settings["friction"]["type"] == "dahl"
    saved = Result.load(out)
    assert saved.settings == settings
    for key in METRICS:
        np.testing.assert_array_equal(getattr(saved.metrics(), key), data["metrics"][key])
    assert max(data["metrics"]["max_abs_error"]) < 1e-3


def test_text_output_is_a_table_per_joint():
    """Without --json the command prints a header line and a metrics table with one row per joint."""
    proc = _run("--duration", "0.02", "--controller", "computed-torque")
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert lines[0].startswith("paper, computed-torque, 0.02 s at dt = 0.0001 s")
    assert [line.split()[0] for line in lines[2:]] == ["joint1", "joint2"]


BAD = [
    (["--duration", "-1"], "duration"),
    (["--controller", "lqr"], "invalid choice: 'lqr'"),
    (["--dt", "1e-3"], "largest stable period is 0.66"),
    (["--control-dt", "1.5e-4"], "integer multiple of dt"),
    (["--gamma", "0"], "--gamma: '0': every value must be > 0"),
    (["--kp", "100", "--kv", "10"], r"kv^2 > 2 kp"),
    (["--kv", "20,20,20"], "gain kv has 3 entries"),
    (
        ["--pid-kp", "5"],
        "takes gains --kp, --kv, --gamma, --m-hat; got --pid-kp; --pid-kp is the PID proportional gain Kp [N m/rad], --kp the reference-error gain kp [1/s^2]",
    ),
    (["--Kp", "5"], "--Kp was removed"),
    (["--torque-limit", "1,2,3"], "--torque-limit must be one value or nv = 2 values"),
    (["--disturbance", "random:amp=1,2,3"], "random amplitude"),
    (["--disturbance", "wind:3"], "unknown disturbance 'wind'"),
    (["--friction", "dahl:sigma0=-1"], "sigma0 must be > 0"),
    (["--payload", "gripper:1"], "no link or frame 'gripper'"),
    (["--log-every", "0"], "--log-every"),
    (["--robot", "no_such_robot"], "unknown robot 'no_such_robot'"),
]


@pytest.mark.parametrize("args, reason", BAD, ids=[" ".join(a) for a, _ in BAD])
def test_bad_arguments_exit_2_with_one_line(args, reason):
    """A bad argument exits with status 2 and one stderr line giving the reason, with no traceback."""
    proc = _run("--duration", "0.01", *args)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    assert proc.stderr.count("\n") == 1 and proc.stderr.startswith("pidrobust simulate: error: ")
    assert reason in proc.stderr
    assert proc.stdout == ""


def test_spec_file_runs_and_bad_spec_files_exit_2_with_one_line(tmp_path):
    """--spec FILE runs a spec file's [base] (options given override it); a missing file, a sweep file or a bad key
    exits 2 with one line naming the file."""
    spec = tmp_path / "s.toml"
    spec.write_text('[base]\nrobot = "paper"\nduration = 0.05\ngamma = 0.03\n')
    ran = _run("--spec", str(spec), "--json")
    assert ran.returncode == 0, ran.stderr
    assert json.loads(ran.stdout)["settings"]["controller"]["gamma"] == 0.03
    override = _run("--spec", str(spec), "--gamma", "0.02", "--json")
    assert json.loads(override.stdout)["settings"]["controller"]["gamma"] == 0.02
    sweep = tmp_path / "sweep.toml"
    sweep.write_text('[base]\nrobot = "paper"\n[grid]\ngamma = [0.02, 0.03]\n')
    bad = tmp_path / "bad.toml"
    bad.write_text("[base]\ngama = 0.03\n")
    for path, reason in ((tmp_path / "none.toml", "does not exist"), (sweep, "sweep file"), (bad, "gama")):
        proc = _run("--spec", str(path))
        assert proc.returncode == 2 and reason in proc.stderr and proc.stderr.count("\n") == 1, proc.stderr

"""`pidrobust export` as a user runs it: the UR5 ros2_control file, other formats, bad arguments."""

import json
import subprocess
import sys

import numpy as np
import yaml

UR5_JOINTS = [
    "shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint", "wrist_3_joint",
]  # fmt: skip


def _run(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "pidrobust", "export", *args], capture_output=True, text=True, timeout=120, cwd=cwd
    )


def test_ur5_ros2_control_file_has_the_six_joints_and_the_designed_gains(tmp_path, ur5):
    """`export --robot ur5 --format ros2-control` writes ur5-ros2-control.yaml: six UR5 joints, gains = the design."""
    from pidrobust.io.scenario_spec import build_scenario

    proc = _run("--robot", "ur5", "--format", "ros2-control", "--duration", "4", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "not expressed" in proc.stdout and "ur5-ros2-control.yaml" in proc.stdout
    data = yaml.safe_load((tmp_path / "ur5-ros2-control.yaml").read_text())
    params = data["pid_controller"]["ros__parameters"]
    assert params["dof_names"] == UR5_JOINTS and list(params["gains"]) == UR5_JOINTS
    assert params["command_interface"] == "effort"
    assert data["controller_manager"]["ros__parameters"]["update_rate"] == 1000
    _, design = build_scenario({"robot": "ur5", "dt": 1e-3, "torque_limit": "urdf", "duration": 4}, with_design=True)
    got = np.array([[params["gains"][n][k] for n in UR5_JOINTS] for k in ("p", "i", "d")])
    np.testing.assert_array_equal(got, np.stack([design.Kp, design.Ki, design.Kd]))
    np.testing.assert_array_equal([params["gains"][n]["u_clamp_max"] for n in UR5_JOINTS], ur5.effort_limit)


def test_json_to_stdout_is_one_document():
    """--format json --out - prints the export as JSON on stdout, the notes on stderr."""
    proc = _run("--robot", "paper", "--control-period", "1e-4", "--duration", "1", "--format", "json", "--out", "-")
    assert proc.returncode == 0, proc.stderr
    data = json.loads(proc.stdout)
    assert data["controller"] == "robust-pid" and data["control_period"] == 1e-4
    assert "not expressed" in proc.stderr


def test_unstable_period_exits_2_with_one_line(tmp_path):
    """The paper's gains at the default 1 ms: exit 2, one line naming the stable limit and --auto-gains."""
    proc = _run("--robot", "paper", cwd=tmp_path)
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "0.6674 ms" in proc.stderr and "--auto-gains" in proc.stderr
    assert not list(tmp_path.iterdir())


def test_a_gain_of_another_law_exits_2():
    """--gamma for the pid controller: exit 2, one line listing the pid's options."""
    proc = _run("--controller", "pid", "--gamma", "0.1", "--out", "-")
    assert proc.returncode == 2 and "--pid-kp" in proc.stderr and proc.stderr.count("\n") == 1


def test_humble_says_the_output_clamp_is_missing_in_the_output_and_the_file(tmp_path):
    """--ros-distro humble: no u_clamp keys, and both the command's output and the header say what to do."""
    proc = _run("--robot", "ur5", "--ros-distro", "humble", "--duration", "1", "--out", "ur5.yaml", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    text = (tmp_path / "ur5.yaml").read_text()
    for where in (proc.stdout, text):
        assert "has no output clamp" in where and "Limit it in the hardware" in where
    assert "u_clamp_max:" not in text and "clamp (hardware)" in proc.stdout


def test_json_reports_both_errors_and_the_table_shows_them(tmp_path):
    """The JSON has as_exported / full_law max_abs_error per joint; the table has both columns."""
    proc = _run("--robot", "ur5", "--duration", "1", "--format", "json", "--out", "ur5.json", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    data = json.loads((tmp_path / "ur5.json").read_text())
    assert len(data["as_exported"]["max_abs_error"]) == len(data["full_law"]["max_abs_error"]) == 6
    assert "max|e| as exported (jazzy)" in proc.stdout and "max|e| full robust-pid" in proc.stdout


def test_a_costly_feedforward_is_said_before_the_file_is_written(tmp_path):
    """With a tolerance the missing feed-forward exceeds, a WARNING line comes before the 'wrote' line."""
    proc = _run("--robot", "ur5", "--duration", "1", "--tolerance", "1e-7", "--out", "ur5.yaml", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "WARNING" in proc.stdout and proc.stdout.index("WARNING") < proc.stdout.index("wrote")


def test_panda_fingers_are_left_out_unless_included(tmp_path):
    """Panda: 7 arm joints and a line naming the fingers left out; --include-fingers adds them, in N/m."""
    proc = _run("--robot", "panda", "--no-simulate", "--out", "p.yaml", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    params = yaml.safe_load((tmp_path / "p.yaml").read_text())["pid_controller"]["ros__parameters"]
    assert params["dof_names"] == [f"panda_joint{k}" for k in range(1, 8)] and "left out: panda_finger" in proc.stdout
    proc = _run("--robot", "panda", "--no-simulate", "--include-fingers", "--out", "f.yaml", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert (
        "panda_finger_joint1"
        in yaml.safe_load((tmp_path / "f.yaml").read_text())["pid_controller"]["ros__parameters"]["dof_names"]
    )
    assert " N/m " in proc.stdout


def test_simulate_runs_the_exported_controller():
    """`simulate --controller ros2-pid` runs pid_controller with the designed gains; its max|e| is the export's."""
    sim = subprocess.run(
        [sys.executable, "-m", "pidrobust", "simulate", "--robot", "ur5", "--controller", "ros2-pid",
         "--ros-distro", "kilted", "--dt", "1e-3", "--duration", "1", "--torque-limit", "urdf",
         "--log-every", "1", "--json"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert sim.returncode == 0, sim.stderr
    got = json.loads(sim.stdout)["metrics"]["max_abs_error"]
    ex = _run("--robot", "ur5", "--ros-distro", "kilted", "--duration", "1", "--format", "json", "--out", "-")
    np.testing.assert_allclose(got, json.loads(ex.stdout)["as_exported"]["max_abs_error"], rtol=0, atol=1e-9)


def test_an_arm_without_effort_limits_exports_unlimited_as_the_help_says(tmp_path, capsys):
    """--torque-limit urdf (the default) on a URDF with effort="0": exported and simulated unlimited
    ('unlimited where none', as --help says), the clamp 'none', no refusal (issue 33)."""
    from pidrobust.cli.main import build_parser, main
    from tests.cli.test_bad_input import NO_EFFORT

    urdf = tmp_path / "no_effort.urdf"
    urdf.write_text(NO_EFFORT)
    out = tmp_path / "g.json"
    code = main(["export", "--robot", str(urdf), "--format", "json", "--duration", "0.2", "--out", str(out)])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    data = json.loads(out.read_text())
    assert data["simulation"]["torque_limit"] == [None, None] and data["effort_limit"] == [None, None]
    for key in ("as_exported", "full_law"):  # both runs ran, unlimited
        assert np.all(np.isfinite(data[key]["max_abs_error"]))
    export_help = build_parser()._subparsers._group_actions[0].choices["export"].format_help()
    assert "unlimited where none" in " ".join(export_help.split())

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

    proc = _run("--robot", "ur5", "--format", "ros2-control", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "not expressed" in proc.stdout and "ur5-ros2-control.yaml" in proc.stdout
    data = yaml.safe_load((tmp_path / "ur5-ros2-control.yaml").read_text())
    params = data["pid_controller"]["ros__parameters"]
    assert params["dof_names"] == UR5_JOINTS and list(params["gains"]) == UR5_JOINTS
    assert params["command_interface"] == "effort"
    assert data["controller_manager"]["ros__parameters"]["update_rate"] == 1000
    _, design = build_scenario({"robot": "ur5", "dt": 1e-3, "torque_limit": "urdf"}, with_design=True)
    got = np.array([[params["gains"][n][k] for n in UR5_JOINTS] for k in ("p", "i", "d")])
    np.testing.assert_array_equal(got, np.stack([design.Kp, design.Ki, design.Kd]))
    np.testing.assert_array_equal([params["gains"][n]["u_clamp_max"] for n in UR5_JOINTS], ur5.effort_limit)


def test_json_to_stdout_is_one_document():
    """--format json --out - prints the export as JSON on stdout, the notes on stderr."""
    proc = _run("--robot", "paper", "--control-period", "1e-4", "--format", "json", "--out", "-")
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

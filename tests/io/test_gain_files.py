"""Gain files (pidrobust.io.gain_files): loaded back with a YAML / JSON parser, equal to the design."""

import json

import numpy as np
import pytest
import yaml

from pidrobust.control.design import design_robust_pid
from pidrobust.io.gain_files import FORMATS, export_from_spec, render, write_gains
from pidrobust.io.scenario_spec import build_scenario


def test_export_from_spec_uses_the_gains_simulate_would(ur5):
    """The exported gains are those of the spec's scenario (designed along its reference for the period)."""
    spec = {"robot": "ur5", "dt": 1e-3, "torque_limit": "urdf"}
    ex = export_from_spec(spec)
    scenario, design = build_scenario(spec, with_design=True)
    np.testing.assert_array_equal(ex.p, design.Kp)
    np.testing.assert_array_equal(ex.i, design.Ki)
    np.testing.assert_array_equal(ex.d, design.Kd)
    np.testing.assert_array_equal(ex.effort_limit, ur5.effort_limit)
    assert ex.design["gamma"] == design.to_dict()["gamma"] and ex.max_stable_period == design.max_stable_period


def test_ros2_control_file_loads_with_a_yaml_parser(tmp_path):
    """The ros2-control file is YAML with a comment header naming what is not expressed."""
    ex = export_from_spec({"robot": "paper", "dt": 1e-4})
    path = write_gains(ex, tmp_path / "gains.yaml", "ros2-control")
    text = path.read_text()
    assert text.startswith("# ") and "not expressed" in text and "m_hat" in text
    data = yaml.safe_load(text)
    gains = data["pid_controller"]["ros__parameters"]["gains"]
    assert list(gains) == ["joint1", "joint2"]
    assert gains["joint1"]["p"] == pytest.approx(26546.28, rel=1e-6)
    assert gains["joint1"]["i"] == pytest.approx(132231.4, rel=1e-6)
    assert gains["joint1"]["d"] == pytest.approx(1342.314, rel=1e-6)


@pytest.mark.parametrize("fmt", ["json", "yaml"])
def test_data_formats_hold_the_whole_export_with_units(fmt):
    """json / yaml hold the gains, the design, the notes and a units table, loaded back equal."""
    ex = export_from_spec({"robot": "ur5", "dt": 5e-4})
    text = render(ex, fmt)
    data = json.loads(text) if fmt == "json" else yaml.safe_load(text)
    assert data["pid"]["p"] == ex.p.tolist() and data["joint_names"] == list(ex.joint_names)
    assert data["units"]["p"] == "N m/rad" and data["units"]["m_hat"] == "kg m^2"
    assert data["design"]["control_period"] == 5e-4 and data["not_expressed"]


def test_design_equals_a_direct_design_call(ur5):
    """Exported designed gains equal design_robust_pid's along the same reference."""
    scenario = build_scenario({"robot": "ur5", "dt": 1e-3})
    direct = design_robust_pid(ur5, 1e-3, trajectory=scenario.trajectory, duration=scenario.duration)
    np.testing.assert_array_equal(export_from_spec({"robot": "ur5", "dt": 1e-3}).p, direct.Kp)


def test_unknown_format_is_refused():
    """render() with an unknown format raises ParameterError listing the formats."""
    from pidrobust.exceptions import ParameterError

    ex = export_from_spec({"robot": "paper", "dt": 1e-4})
    with pytest.raises(ParameterError, match="ros2-control"):
        render(ex, "toml")
    assert set(FORMATS) == {"ros2-control", "json", "yaml"}


@pytest.mark.parametrize(
    "spec, distro",
    [
        ({"robot": "ur5", "dt": 1e-3, "torque_limit": "urdf", "duration": 2.0}, "jazzy"),
        ({"robot": "ur5", "dt": 1e-3, "torque_limit": "urdf", "duration": 2.0}, "humble"),
        ({"robot": "panda", "dt": 1e-3, "torque_limit": "urdf", "duration": 2.0}, "kilted"),
        ({"robot": "paper", "dt": 1e-4, "duration": 1.0}, "rolling"),
    ],
)
def test_as_exported_equals_a_simulate_run_of_the_exported_file(spec, distro):
    """as_exported is `simulate` of ros2-pid with the gains read back from the file (to 1e-9 rad), and
    full_law is `simulate` of the spec itself."""
    from pidrobust.sim.simulate import simulate

    ex = export_from_spec(spec, distro=distro)
    params = yaml.safe_load(render(ex, "ros2-control"))["pid_controller"]["ros__parameters"]
    gains = {key: [params["gains"][n][key] for n in params["dof_names"]] for key in ("p", "i", "d")}
    common = {**spec, "log_every": 1, "lock_fingers": bool(ex.left_out)}
    run = {
        **common,
        "controller": "ros2-pid",
        "Kp": gains["p"],
        "Ki": gains["i"],
        "Kd": gains["d"],
        "ros_distro": distro,
    }
    as_run = simulate(build_scenario(run)).metrics().max_abs_error
    np.testing.assert_allclose(as_run, ex.as_exported, rtol=0, atol=1e-9)
    np.testing.assert_allclose(simulate(build_scenario(common)).metrics().max_abs_error, ex.full_law, rtol=0, atol=1e-9)
    assert np.all(ex.as_exported > 0) and not np.array_equal(ex.as_exported, ex.full_law)


def test_json_holds_both_errors_per_joint():
    """--format json has as_exported.max_abs_error and full_law.max_abs_error, one number per joint [rad]."""
    ex = export_from_spec({"robot": "ur5", "dt": 1e-3, "torque_limit": "urdf", "duration": 1.0})
    data = json.loads(render(ex, "json"))
    for key in ("as_exported", "full_law"):
        assert len(data[key]["max_abs_error"]) == 6 and all(x > 0 for x in data[key]["max_abs_error"])
    assert data["ros_distro"] == "jazzy" and data["units"]["max_abs_error"].startswith("rad")


def test_the_header_holds_both_errors_and_a_warning_beyond_the_tolerance():
    """With a tolerance below the cost of the missing feed-forward, warnings name the joints (after
    the design's FLAG lines); the header has them."""
    ex = export_from_spec({"robot": "ur5", "dt": 1e-3, "torque_limit": "urdf", "duration": 1.0, "tolerance": 1e-6})
    costly = [n for j, n in enumerate(ex.joint_names) if ex.as_exported[j] - ex.full_law[j] > 1e-6]
    tracking = [w for w in ex.warnings() if w not in (*ex.flags, *ex.run_warnings)]
    assert costly and ex.flags and [w.split(":")[0] for w in tracking] == costly
    header = render(ex, "ros2-control").split("controller_manager:")[0]
    assert "as exported (pid_controller as jazzy runs it)" in header and ex.warnings()[0][:40] in header
    assert not export_from_spec({"robot": "ur5", "dt": 1e-3, "duration": 1.0, "tolerance": 1.0}).warnings()


def test_fingers_are_left_out_unless_included():
    """Panda exports its 7 arm joints by default; include_fingers exports the two prismatic fingers too."""
    ex = export_from_spec({"robot": "panda", "dt": 1e-3, "duration": 1.0}, simulate=False)
    assert len(ex.joint_names) == 7 and ex.left_out == ("panda_finger_joint1", "panda_finger_joint2")
    full = export_from_spec({"robot": "panda", "dt": 1e-3, "duration": 1.0}, include_fingers=True, simulate=False)
    assert full.joint_names[-2:] == ex.left_out and full.joint_kinds[-2:] == ("prismatic", "prismatic")
    assert full.unit("p", 8) == "N/m" and not full.left_out


def test_a_simulated_export_refuses_another_release():
    """The errors are those of one release: rendering the file of another is refused."""
    from pidrobust.exceptions import ParameterError

    ex = export_from_spec({"robot": "ur5", "dt": 1e-3, "duration": 0.5}, distro="jazzy")
    with pytest.raises(ParameterError, match="simulated for jazzy"):
        render(ex, "ros2-control", distro="humble")

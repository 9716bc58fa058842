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

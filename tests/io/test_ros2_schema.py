"""Exported ros2_control files checked against pid_controller's and control_toolbox's own parameter
definitions, per ROS 2 release (the facts and their upstream sources: tests/data/pid_controller_schema.yaml).

Every file is read as the ROS 2 parameter parser reads it (rcl_yaml_param_parser's scalar rules),
so a gain written ``100`` (an integer, refused for a double parameter) would fail here.
"""

import math
import re
from pathlib import Path

import pytest
import yaml

from pidrobust.control.laws import ROS_DISTROS
from pidrobust.io.gain_files import export_from_spec, render

DATA = Path(__file__).resolve().parents[1] / "data"
FACTS = yaml.safe_load((DATA / "pid_controller_schema.yaml").read_text())
PRISMATIC_ARM = str(DATA / "prismatic_arm.urdf")

#: robot -> the spec it is exported with (the paper's own gains need a period below 0.667 ms)
ROBOTS = {
    "ur5": {"robot": "ur5", "dt": 1e-3, "torque_limit": "urdf"},
    "panda": {"robot": "panda", "dt": 1e-3, "torque_limit": "urdf"},
    "paper": {"robot": "paper", "dt": 1e-4, "torque_limit": [300.0, 100.0]},
    "prismatic": {"robot": PRISMATIC_ARM, "dt": 1e-3, "torque_limit": "urdf"},
}

_BOOL = {
    *"y Y yes Yes YES true True TRUE on On ON".split(),
    *"n N no No NO false False FALSE off Off OFF".split(),
}
_INT = re.compile(r"^[+-]?(0[xX][0-9a-fA-F]+|0[0-7]*|[1-9][0-9]*)$")
_DOUBLE = re.compile(r"^[+-]?((\d+\.?\d*|\.\d+)([eE][+-]?\d+)?|\.(inf|Inf|INF|nan|NaN|NAN))$")


def release(distro: str) -> dict:
    """The facts of a release (rolling: kilted's parameters)."""
    facts = FACTS["releases"][distro]
    return {**FACTS["releases"][facts["same_as"]], **facts} if "same_as" in facts else facts


def rcl_value(node):
    """(type, value) of a YAML node as rcl_yaml_param_parser types it (parse.c get_value)."""
    if isinstance(node, yaml.MappingNode):
        return "map", {k.value: rcl_value(v) for k, v in node.value}
    if isinstance(node, yaml.SequenceNode):
        items = [rcl_value(v) for v in node.value]
        kinds = {t for t, _ in items}
        assert len(kinds) == 1, f"a parameter array mixes types {kinds}"
        return f"{kinds.pop()}_array", [v for _, v in items]
    text, plain = node.value, node.style is None
    if plain and text in _BOOL:
        return "bool", text.lower() in ("y", "yes", "true", "on")
    if plain and _INT.match(text):
        return "int", int(text, 0)
    if plain and _DOUBLE.match(text):
        return "double", float(text.replace(".Inf", "inf").replace(".INF", "inf").replace(".inf", "inf"))
    return "string", text


def check_rules(rules, value, name):
    for rule in rules:
        if rule == "unique":
            assert len(set(value)) == len(value), f"{name} has duplicates"
        elif rule == "not_empty":
            assert len(value) > 0, f"{name} is empty"
        elif rule == "size_lt_3":
            assert len(value) < 3, f"{name} has {len(value)} entries"
        elif rule == "gt_0":
            assert value > 0, f"{name} = {value}"
        else:
            raise AssertionError(f"unknown rule {rule}")


def check_gain_rules(rules, g, name):
    u_max, u_min = g["u_clamp_max"], g["u_clamp_min"]
    i_max, i_min = g["i_clamp_max"], g["i_clamp_min"]
    for rule in rules:
        ok = {
            "i_min_le_i_max": i_min <= i_max,
            "u_min_lt_u_max": u_min < u_max,
            "u_not_nan": not (math.isnan(u_min) or math.isnan(u_max)),
            "i_min_le_0": i_min <= 0,
            "i_max_ge_0": i_max >= 0,
            "tracking_time_constant_ge_0": g["antiwindup_strategy"] != "back_calculation"
            or (g["tracking_time_constant"] >= 0 and math.isfinite(g["tracking_time_constant"])),
        }[rule]
        assert ok, f"{name}: {rule} fails ({g})"


def validate(text: str, distro: str) -> dict:
    """Check a ros2-control file against the release's facts; returns the pid_controller parameters."""
    facts = release(distro)
    kind, root = rcl_value(yaml.compose(text))
    assert kind == "map" and set(root) == {"controller_manager", "pid_controller"}
    cm = root["controller_manager"][1]["ros__parameters"][1]
    for key, fact in FACTS["controller_manager"].items():
        assert cm[key][0] == fact["type"], f"controller_manager.{key} is {cm[key]}"
        check_rules(fact.get("rules", []), cm[key][1], key)
    assert cm["pid_controller"][1]["type"] == ("string", "pid_controller/PidController")
    params = root["pid_controller"][1]["ros__parameters"][1]
    top = facts["top_level"]
    unknown = set(params) - set(top) - {"gains"}
    assert not unknown, f"{distro} declares no {sorted(unknown)}"
    for key, fact in top.items():
        if fact.get("required"):
            assert key in params, f"{key} is required"
        if key in params:
            assert params[key][0] == fact["type"], f"{key} is {params[key][0]}, not {fact['type']}"
            check_rules(fact.get("rules", []), params[key][1], key)
    dofs = params["dof_names"][1]
    gains = params["gains"][1]
    assert list(gains) == dofs, "gains must hold one entry per dof_names joint"
    for joint, (kind, entries) in gains.items():
        assert kind == "map"
        unknown = set(entries) - set(facts["gains"])
        assert not unknown, f"{distro}'s pid_controller / PidROS declare no gains.{joint}.{sorted(unknown)}"
        values = {k: f.get("default") for k, f in facts["gains"].items()}
        for key, (kind, value) in entries.items():
            fact = facts["gains"][key]
            assert kind == fact["type"], f"gains.{joint}.{key} is {kind}, not {fact['type']}"
            if "one_of" in fact:
                assert value in fact["one_of"], f"gains.{joint}.{key} = {value!r} not in {fact['one_of']}"
            values[key] = value
        if distro == "humble":
            values.setdefault("u_clamp_max", math.inf)
            values.setdefault("u_clamp_min", -math.inf)
            values.setdefault("antiwindup_strategy", None)
        check_gain_rules(facts["gain_rules"], values, f"gains.{joint}")
    return {k: v for k, (_, v) in params.items() if k != "gains"} | {
        "gains": {j: {k: v for k, (_, v) in e.items()} for j, (_, e) in gains.items()}
    }


@pytest.fixture(scope="module")
def exports():
    """One export per robot (the file of each release is rendered from it)."""
    return {name: export_from_spec(spec, simulate=False) for name, spec in ROBOTS.items()}


@pytest.mark.parametrize("distro", ROS_DISTROS)
@pytest.mark.parametrize("robot", list(ROBOTS))
def test_every_exported_file_passes_the_release_schema(exports, robot, distro):
    """Every key is declared by that release, with its type, and every validation rule of pid_controller
    and control_toolbox passes; p, i, d equal the export."""
    ex = exports[robot]
    params = validate(render(ex, "ros2-control", distro=distro), distro)
    assert params["dof_names"] == list(ex.joint_names)
    for j, name in enumerate(ex.joint_names):
        g = params["gains"][name]
        assert (g["p"], g["i"], g["d"]) == (ex.p[j], ex.i[j], ex.d[j])
        assert g["feedforward_gain"] == 0.0


@pytest.mark.parametrize("distro", ROS_DISTROS)
def test_only_jazzy_on_clamps_the_output(exports, distro):
    """u_clamp_* and antiwindup_strategy appear from Jazzy on; Humble's file states the missing clamp."""
    text = render(exports["ur5"], "ros2-control", distro=distro)
    gains = yaml.safe_load(text)["pid_controller"]["ros__parameters"]["gains"]["elbow_joint"]
    if distro == "humble":
        assert "u_clamp_max" not in gains and "antiwindup_strategy" not in gains and gains["antiwindup"] is True
        assert "has no output clamp" in text and "Limit it in the hardware" in text
    else:
        assert gains["u_clamp_max"] == 150.0 and gains["antiwindup_strategy"] == "conditional_integration"
        assert "has no output clamp" not in text


@pytest.mark.parametrize("distro", ROS_DISTROS)
def test_no_header_says_the_feedforward_multiplies_the_position_reference(exports, distro):
    """The headers say feedforward_gain multiplies the velocity reference (values_dot), never the position."""
    for ex in exports.values():
        header = "".join(
            line for line in render(ex, "ros2-control", distro=distro).splitlines() if line.startswith("#")
        )
        assert "position reference" not in header and "values_dot" in header


def test_panda_exports_its_seven_arm_joints_and_names_the_fingers_left_out(exports):
    """Panda's dof_names are panda_joint1..7; the fingers are left out, and the header says so."""
    ex = exports["panda"]
    text = render(ex, "ros2-control")
    assert yaml.safe_load(text)["pid_controller"]["ros__parameters"]["dof_names"] == [
        f"panda_joint{k}" for k in range(1, 8)
    ]
    assert ex.left_out == ("panda_finger_joint1", "panda_finger_joint2") and "--include-fingers" in text


def test_prismatic_joints_are_stated_in_linear_units(exports):
    """The prismatic arm's lift joint is listed with N/m, N s/m and N in the header."""
    text = render(exports["prismatic"], "ros2-control")
    assert "prismatic joints (lift_joint) p [N/m], i [N/(m s)], d [N s/m], clamps [N]" in " ".join(
        line.lstrip("# ").strip() for line in text.splitlines() if line.startswith("#")
    )


def test_the_parser_rules_catch_an_integer_gain():
    """The rcl typing used here is strict: a gain written 100 is an int, which a double parameter refuses."""
    text = render(export_from_spec(ROBOTS["ur5"], simulate=False), "ros2-control")
    bad = re.sub(r"(\n\s+p: )[0-9.e+-]+", r"\g<1>100", text, count=1)
    with pytest.raises(AssertionError, match="is int, not double"):
        validate(bad, "jazzy")

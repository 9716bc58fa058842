"""build_scenario: a dict spec -> Scenario; unknown keys and foreign gains refused, preset vs designed gains, locks."""

import copy
import json

import numpy as np
import pytest

import pidrobust
from pidrobust.control.design import design_robust_pid
from pidrobust.control.gains import ALL_GAINS
from pidrobust.exceptions import ParameterError
from pidrobust.io.scenario_spec import DEFAULTS, build_scenario, spec_robot
from pidrobust.model.registry import PAPER_ARM

UR5 = {"robot": "ur5", "duration": 1.0}


def _settings(scenario) -> str:
    """The scenario's settings without its free-text label, as canonical JSON."""
    described = scenario.describe()
    described.pop("label")
    return json.dumps(described, sort_keys=True)


# ------------------------------------------------------------------------------------- refusals
@pytest.mark.parametrize("key", ["robto", "gains", "Dt"])
def test_unknown_key_is_refused_listing_the_valid_keys(key):
    """An unknown key raises ParameterError naming it and listing every valid key."""
    with pytest.raises(ParameterError) as info:
        build_scenario({"robot": "paper", key: 1})
    message = str(info.value)
    assert repr(key) in message and "valid" in message
    for valid in (*DEFAULTS, *ALL_GAINS):
        assert repr(valid) in message


@pytest.mark.parametrize(
    "controller, gain",
    [("pid", "kp"), ("pid", "gamma"), ("computed-torque", "gamma"), ("robust-pid", "Kp"), ("pd-gravity", "Ki")],
)
def test_gains_the_controller_does_not_take_are_refused(controller, gain):
    """A gain outside the law's schema raises ParameterError naming the law, its gains and the intruder."""
    with pytest.raises(ParameterError, match=rf"controller {controller!r} takes gains .*{gain!r}"):
        build_scenario({"robot": "paper", "controller": controller, gain: 1.0})


@pytest.mark.parametrize(
    "controller, given, meant", [("pid", "kp", "Kp"), ("ros2-pid", "kp", "Kp"), ("paper-eq5", "Kp", "kp")]
)
def test_a_gain_given_for_its_case_twin_is_refused_naming_both_with_units(controller, given, meant):
    """kp [1/s^2] and Kp [N m/rad] differ by case only: a spec giving one to a law that takes the other is refused
    naming both, what each is and its unit (the one foreign-gains rule, as on the command line)."""
    words = {"kp": "the reference-error gain kp [1/s^2]", "Kp": "the PID proportional gain Kp [N m/rad]"}
    with pytest.raises(ParameterError) as info:
        build_scenario({"robot": "paper", "controller": controller, given: 1.0})
    assert str(info.value).endswith(f"got {given!r}; {given!r} is {words[given]}, {meant!r} {words[meant]}")


def test_unknown_controller_is_refused_listing_the_names():
    """An unknown controller name raises ParameterError listing the valid names."""
    with pytest.raises(ParameterError, match="valid names: robust-pid, computed-torque"):
        build_scenario({"controller": "lqr"})


def test_auto_gains_with_another_law_is_refused():
    """auto_gains designs robust-pid gains only: with computed-torque it raises ParameterError."""
    with pytest.raises(ParameterError, match="auto_gains"):
        build_scenario({"controller": "computed-torque", "auto_gains": True})


# ------------------------------------------------------------------------- gains and reference
def test_paper_arm_gets_the_registry_preset_gains_without_design():
    """On the paper arm the robust PID takes the registry's Eq. 8 gains (kp 100, kv 20, gamma 0.0275, m_hat 1)."""
    scenario, design = build_scenario({"robot": "paper"}, with_design=True)
    assert design is None
    preset = PAPER_ARM.gains["robust-pid"]
    assert preset == {"kp": 100.0, "kv": 20.0, "gamma": 0.0275, "m_hat": 1.0}
    gains = scenario.controller.gains()
    assert {k: gains[k] for k in preset} == preset
    assert gains["Kd"] == pytest.approx(1342.3, rel=1e-4)


def test_paper_arm_reference_is_eq_9():
    """On the paper arm the default reference is Eq. 9, pidrobust.paper.trajectory()."""
    scenario = build_scenario({"robot": "paper", "duration": 2.0})
    eq9 = pidrobust.paper.trajectory()
    assert scenario.trajectory.describe() == eq9.describe()
    t = np.linspace(0.0, 2.0, 11)
    for got, want in zip(scenario.trajectory.sample(t), eq9.sample(t), strict=True):
        np.testing.assert_array_equal(got, want)


def test_a_spec_gain_overrides_the_preset_and_keeps_the_rest():
    """On the paper arm a given gamma replaces the preset one; kp, kv, m_hat stay the registry's; nothing is designed."""
    scenario, design = build_scenario({"robot": "paper", "gamma": 0.05}, with_design=True)
    assert design is None
    gains = scenario.controller.gains()
    assert (gains["gamma"], gains["kp"], gains["kv"], gains["m_hat"]) == (0.05, 100.0, 20.0, 1.0)


def test_ur5_gains_are_designed_along_the_reference():
    """On UR5 (no preset) the robust PID's gains are designed for the step along the spec's reference."""
    scenario, design = build_scenario({**UR5, "dt": 5e-4}, with_design=True)
    assert design is not None and design.region == "reference" and design.control_period == 5e-4
    gains = scenario.controller.gains()
    for key in ("kp", "kv", "gamma", "m_hat"):
        np.testing.assert_array_equal(gains[key], getattr(design, key))
    direct = design_robust_pid(spec_robot("ur5"), 5e-4, trajectory=scenario.trajectory, duration=1.0)
    np.testing.assert_array_equal(direct.Kd, design.Kd)


def test_ur5_with_gamma_and_m_hat_given_is_not_designed():
    """On UR5 a spec giving both gamma and m_hat uses them as they are."""
    scenario, design = build_scenario({**UR5, "gamma": 0.05, "m_hat": 0.5}, with_design=True)
    assert design is None
    assert scenario.controller.gains()["gamma"] == 0.05 and scenario.controller.gains()["m_hat"] == 0.5


def test_auto_gains_designs_on_the_paper_arm_too():
    """auto_gains = true designs robust-pid gains even where the registry has a preset."""
    scenario, design = build_scenario({"robot": "paper", "auto_gains": True, "duration": 1.0}, with_design=True)
    assert design is not None
    np.testing.assert_array_equal(scenario.controller.gains()["gamma"], design.gamma)


# ------------------------------------------------------------------------------ reproducibility
@pytest.mark.parametrize(
    "spec",
    [
        {"robot": "paper", "friction": "dahl", "disturbance": ["constant:-10,20", "random:amp=1,2,hold=0.05"]},
        {**UR5, "payload_kg": 1.5, "noise": 1e-4, "seed": 7},
    ],
)
def test_same_spec_twice_gives_identical_settings(spec):
    """Building one spec twice gives identical describe() settings, label included; the spec is not modified."""
    before = copy.deepcopy(spec)
    a, b = build_scenario(spec), build_scenario(spec)
    assert a.describe() == b.describe()
    assert json.dumps(a.describe(), sort_keys=True) == json.dumps(b.describe(), sort_keys=True)
    assert spec == before


def test_controller_model_is_never_the_plant():
    """The controller's nominal model is its own Robot, never the plant object (no shared Data)."""
    scenario = build_scenario({"robot": "paper", "controller": "computed-torque"})
    assert scenario.controller.nominal is not scenario.plant
    assert scenario.controller.nominal.data is not scenario.plant.data


# ------------------------------------------------------------------------------------------ locks
@pytest.mark.parametrize(
    "text, mapping",
    [
        ("wrist_3_joint=0.5", {"wrist_3_joint": 0.5}),
        ("wrist_2_joint=0.1,wrist_3_joint=0", {"wrist_3_joint": 0, "wrist_2_joint": 0.1}),
    ],
)
def test_lock_as_text_and_as_dict_give_the_same_robot(text, mapping):
    """`lock` written "J=V,..." and as {J: V} lock the same joints at the same values: same robot, same settings."""
    a = build_scenario({**UR5, "lock": text})
    b = build_scenario({**UR5, "lock": mapping})
    assert a.plant.nq == b.plant.nq == 6 - len(mapping)
    assert a.plant.joint_names == b.plant.joint_names
    assert a.plant.description.locked_joints == b.plant.description.locked_joints
    assert sorted(name for name, _ in a.plant.description.locked_joints) == sorted(mapping)
    q = a.plant.q_home
    np.testing.assert_array_equal(a.plant.mass_matrix(q), b.plant.mass_matrix(q))
    assert _settings(a) == _settings(b)


def test_lock_value_matters():
    """Locking a joint at another value gives another robot (the locked link moves)."""
    a = build_scenario({**UR5, "lock": "wrist_2_joint=0"})
    b = build_scenario({**UR5, "lock": "wrist_2_joint=1.2"})
    q = a.plant.q_home
    assert not np.array_equal(a.plant.mass_matrix(q), b.plant.mass_matrix(q))


@pytest.mark.parametrize(
    "lock, pattern",
    [("nojoint=1", "no such joint"), ("wrist_3_joint", "JOINT=VALUE"), (5, "must map joint names")],
)
def test_bad_lock_is_refused(lock, pattern):
    """A lock naming no joint of the arm, without a value, or of the wrong type raises ParameterError."""
    with pytest.raises(ParameterError, match=pattern):
        build_scenario({**UR5, "lock": lock})


# ------------------------------------------------------------------- values of the wrong type
@pytest.mark.parametrize("key", ["dt", "control_period", "seed", "noise", "log_every"])
def test_non_numeric_value_is_refused_naming_its_key(key):
    """A number key given as non-numeric text raises ParameterError naming the key."""
    with pytest.raises(ParameterError, match=repr(key)):
        build_scenario({"robot": "paper", "duration": 0.01, key: "abc"})


@pytest.mark.parametrize("key", ["delay", "stability_check", "auto_gains"])
def test_flag_given_as_text_false_is_never_read_as_true(key):
    """A flag written as the text "false" is refused naming the key, or read as False: never silently True."""
    try:
        scenario, design = build_scenario({"robot": "paper", "duration": 0.01, key: "false"}, with_design=True)
    except ParameterError as exc:
        assert key in str(exc)
        return
    flag = {"delay": scenario.delay, "stability_check": scenario.stability_check, "auto_gains": design is not None}
    assert flag[key] is False


def test_scenarios_built_in_one_thread_share_no_robot():
    """Two scenarios built from specs in the same thread hold distinct plant and nominal Robots (changing one changes
    neither the other nor the next build)."""
    from pidrobust.io.scenario_spec import build_scenario

    spec = {"robot": "ur5", "controller": "computed-torque", "duration": 0.1, "dt": 1e-3}
    a, b = build_scenario(spec), build_scenario(spec)
    assert a.plant is not b.plant and a.controller.nominal is not b.controller.nominal
    assert a.plant is not a.controller.nominal
    a.plant.model.armature[:] = 0.5
    assert not b.plant.armature.any() and not build_scenario(spec).plant.armature.any()


def test_a_robot_object_changed_in_place_is_built_as_changed():
    """A spec holding a Robot object, built, then the robot changed in place: the next build sees the change (the
    spec caches key a Robot by content, not by identity)."""
    from pidrobust import load_robot
    from pidrobust.io.scenario_spec import build_scenario

    robot = load_robot("ur5")
    spec = {"robot": robot, "controller": "pid", "duration": 0.1, "dt": 1e-3}
    assert not build_scenario(spec).plant.armature.any()
    robot.model.armature[:] = 0.25
    np.testing.assert_array_equal(build_scenario(spec).plant.armature, np.full(robot.nv, 0.25))


def test_scenarios_built_on_several_threads_hold_robots_of_their_own():
    """The same spec built on four threads at once: four distinct plants and nominal models, all of equal content."""
    from concurrent.futures import ThreadPoolExecutor

    spec = {"robot": "ur5", "controller": "computed-torque", "duration": 0.1, "dt": 1e-3, "payload_kg": 0.5}
    with ThreadPoolExecutor(4) as pool:
        scenarios = list(pool.map(lambda _: build_scenario(spec), range(4)))
    robots = [s.plant for s in scenarios] + [s.controller.nominal for s in scenarios]
    assert len({id(r) for r in robots}) == len({id(r.data) for r in robots}) == 8
    assert (
        len({s.plant.fingerprint() for s in scenarios})
        == len({s.controller.nominal.fingerprint() for s in scenarios})
        == 1
    )
    assert scenarios[0].plant.fingerprint() != scenarios[0].controller.nominal.fingerprint()  # the payload: plant only


# ------------------------------------------------------------------------- deprecated spellings
def test_control_dt_is_the_deprecated_spelling_of_control_period():
    """``control_dt`` still sets the control period, with a DeprecationWarning naming ``control_period`` that points
    at the caller's line; ``control_period`` builds the same scenario without a warning."""
    import warnings

    with pytest.warns(DeprecationWarning, match="'control_dt' is deprecated.*use 'control_period'") as caught:
        old = build_scenario({"robot": "paper", "duration": 0.05, "control_dt": 2e-4})
    assert [w.filename for w in caught] == [__file__]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        new = build_scenario({"robot": "paper", "duration": 0.05, "control_period": 2e-4})
    assert old.control_period == new.control_period == pytest.approx(2e-4)
    assert _settings(old) == _settings(new)


def test_control_dt_and_control_period_together_are_refused_naming_both():
    """A spec giving both spellings of the control period raises ParameterError naming both."""
    with pytest.raises(ParameterError, match="'control_dt' and 'control_period'"):
        build_scenario({"robot": "paper", "duration": 0.05, "control_dt": 2e-4, "control_period": 2e-4})


def test_spec_robot_names_locks_and_armature_and_takes_the_old_tuple_with_a_warning():
    """spec_robot(lock=, armature=) loads as the spec's keys do; the tuple (lock_fingers, locks, armature) the loader
    cache took still works for this release, with a DeprecationWarning, and gives the same robot."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        named = spec_robot("ur5", lock={"wrist_3_joint": 0.2}, armature=0.01)
    built = build_scenario({**UR5, "lock": "wrist_3_joint=0.2", "armature": 0.01, "controller": "pid"}).plant
    assert named.nv == 5 and named.fingerprint() == built.fingerprint()
    with pytest.warns(DeprecationWarning, match="lock_fingers as a tuple.*lock_fingers=, lock= and armature="):
        old = spec_robot("ur5", (False, (("wrist_3_joint", 0.2),), 0.01))
    assert old.fingerprint() == named.fingerprint() and old is not named
    with pytest.warns(DeprecationWarning), pytest.raises(ParameterError, match="either in the lock_fingers tuple"):
        spec_robot("ur5", (False, ()), lock={"wrist_3_joint": 0.2})

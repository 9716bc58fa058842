"""The design's predicted error is a claim about the run: it holds against the simulated run on several arms."""

import numpy as np
import pytest

from pidrobust.control.prediction import TERMS, predict_error
from pidrobust.io.scenario_spec import build_scenario
from pidrobust.sim.simulate import simulate

ARMS = [
    ("ur5", {}),
    ("panda", {"lock_fingers": True}),
    ("kinova", {}),
    ("xarm7", {}),
    ("z1", {}),
    ("so100", {"lock_fingers": True}),
    ("so100", {}),
]
SETTINGS = [{}, {"friction": "typical"}, {"friction": "typical", "bumpless": True}]
CASES = [(arm, {**base, **extra}) for arm, base in ARMS for extra in SETTINGS]


def _case_id(arm, extra):
    return "-".join([arm, *(k for k in extra if k != "friction"), extra.get("friction", "default")])


@pytest.mark.parametrize(("arm", "extra"), CASES, ids=[_case_id(a, e) for a, e in CASES])
def test_predicted_error_holds_against_the_run(arm, extra):
    """Designed robust PID, default reference, 3 s: every joint above 1e-5 rad has actual / predicted in
    [1/3, 1.5] (never more than 1.5x too small, at most 3x too large), and the flag agrees with the run
    away from the tolerance. A setting the stability check refuses (SO-100's gripper under typical
    friction at the default dt) is refused before it runs, naming the step that would hold it."""
    from pidrobust.exceptions import UnstableSettingsError

    scenario, design = build_scenario({"robot": arm, "duration": 3.0, **extra}, with_design=True)
    if arm == "so100" and "lock_fingers" not in extra and "friction" in extra:
        with pytest.raises(UnstableSettingsError, match="Use dt below"):
            simulate(scenario)
        return
    actual = simulate(scenario).metrics().max_abs_error
    predicted = design.predicted_error
    big = actual > 1e-5
    ratio = actual[big] / predicted[big]
    assert np.all((ratio >= 1 / 3) & (ratio <= 1.5)), dict(
        zip(np.array(design.joint_names)[big], ratio.round(2), strict=True)
    )
    clear = np.abs(actual - design.tolerance) > 0.3 * design.tolerance
    np.testing.assert_array_equal(design.flagged[clear], (actual > design.tolerance)[clear])
    assert set(design.dominant) <= set(TERMS) and len(design.dominant) == len(actual)


def test_a_bumpless_start_removes_the_start_up_term():
    """Gravity at q(0) from a zero integral is the start-up term; the bumpless integral removes it (on the model)."""
    _, design = build_scenario({"robot": "ur5", "duration": 2.0}, with_design=True)
    _, bumpless = build_scenario({"robot": "ur5", "duration": 2.0, "bumpless": True}, with_design=True)
    assert design.dominant[2] == "start-up"
    assert bumpless.predicted_error[2] < 0.2 * design.predicted_error[2]


def test_the_prediction_is_linear_in_its_terms():
    """The error is the sum of the terms' errors: doubling a constant disturbance doubles its term only."""
    import pidrobust
    from pidrobust.model.trajectory import default_reference
    from pidrobust.plant.disturbance import ConstantDisturbance

    robot = pidrobust.load_robot("ur5")
    ref = default_reference(robot, 1.0)
    gains = dict(kp=100.0, kv=20.0, m_hat=1.0, k=500.0, control_period=1e-3)
    one = predict_error(robot, ref, 1.0, disturbance=ConstantDisturbance(np.ones(6)), **gains)
    two = predict_error(robot, ref, 1.0, disturbance=ConstantDisturbance(2 * np.ones(6)), **gains)
    d = TERMS.index("disturbance")
    np.testing.assert_allclose(two.terms[d], 2 * one.terms[d], rtol=1e-12)
    np.testing.assert_allclose(np.delete(two.terms, d, 0), np.delete(one.terms, d, 0), rtol=1e-12)


FAMILY = [
    (arm, {**base, "friction": friction})
    for arm, base in (ARMS[0], ARMS[1], ARMS[2], ARMS[4], ARMS[5])
    for friction in ("typical:coulomb=0.1,viscous=0", "stribeck:coulomb=1,breakaway=2,viscous=0.1")
] + [("xarm7", {"friction": "typical:coulomb=0.1,viscous=0"})]


@pytest.mark.parametrize(("arm", "extra"), FAMILY, ids=[f"{a}-{e['friction'].split(':')[0]}" for a, e in FAMILY])
def test_friction_dominated_joints_are_not_predicted_too_small(arm, extra):
    """Five times the typical Coulomb level, or a Stribeck breakaway twice its Coulomb level: joints that
    friction holds at rest while the reference moves (stick-slip) still have actual / predicted in [1/3, 1.5]."""
    scenario, design = build_scenario({"robot": arm, "duration": 3.0, **extra}, with_design=True)
    actual = simulate(scenario).metrics().max_abs_error
    big = actual > 1e-5
    ratio = actual[big] / design.predicted_error[big]
    assert np.all((ratio >= 1 / 3) & (ratio <= 1.5)), dict(
        zip(np.array(design.joint_names)[big], ratio.round(2), strict=True)
    )


def test_friction_dominated_joints_are_named_and_others_are_not():
    """xArm7 under typical friction: its light, Coulomb-heavy joints are marked stick-slip in the table and
    the dict; without friction no joint is, and the table says nothing of it."""
    _, sticky = build_scenario({"robot": "xarm7", "duration": 2.0, "friction": "typical"}, with_design=True)
    _, clean = build_scenario({"robot": "xarm7", "duration": 2.0}, with_design=True)
    names = dict(zip(sticky.joint_names, sticky.stick_slip, strict=True))
    assert names["joint1"] and names["joint3"] and not names["joint2"]
    assert "friction-dominated (stick-slip): joint1, joint3" in sticky.table()
    assert "friction (stick-slip)" in sticky.table()
    assert sticky.to_dict()["stick_slip"] == sticky.stick_slip.tolist()
    assert not clean.stick_slip.any() and "stick-slip" not in clean.table()


def test_friction_along_is_the_steady_friction_where_nothing_sticks():
    """Light friction on a fast reference: the stick-slip model's torque is the friction at the joint's own
    velocity, within 1 % of the torque at the reference velocity, and no joint is held; no friction: zeros."""
    from pidrobust.control.prediction import friction_along
    from pidrobust.plant.friction import ViscousCoulomb

    t = np.arange(0.0, 2.0, 5e-4)
    v_ref = np.stack([1.0 + 0.5 * np.sin(3 * t), -2.0 + np.cos(2 * t)], axis=1)
    gains = dict(kp=np.full(2, 100.0), kv=np.full(2, 20.0), k=np.full(2, 500.0), h=5e-4)
    model = ViscousCoulomb(viscous=np.array([0.1, 0.2]), coulomb=np.array([0.5, 0.3]))
    F, held = friction_along(model, None, v_ref, np.zeros_like(v_ref), **gains)
    np.testing.assert_allclose(F, model.steady_torque(v_ref), rtol=1e-2)
    assert not held.any()
    zero, none_held = friction_along(None, np.zeros(2), v_ref, np.zeros_like(v_ref), **gains)
    assert not zero.any() and not none_held.any()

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

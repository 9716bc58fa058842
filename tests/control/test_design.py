"""design_robust_pid on UR5: stable with the stated margin, Eq. 8 relations, stiffer for shorter periods, errors."""

import math

import numpy as np
import pytest

from pidrobust.control.design import DEFAULT_MARGIN, design_robust_pid, sample_configurations
from pidrobust.dynamics.stability import stable_period
from pidrobust.exceptions import ParameterError

PERIODS = (4e-3, 2e-3, 1e-3, 5e-4)  # [s], longest first


@pytest.fixture(scope="module")
def designs(ur5):
    """The default design (margin 2, joint ranges) for each period of PERIODS."""
    return {h: design_robust_pid(ur5, h) for h in PERIODS}


@pytest.fixture(scope="module")
def ranges_M(ur5):
    """M(q) [kg m^2] at the configurations the default design samples, shape (257, 6, 6)."""
    return np.stack([ur5.mass_matrix(q) for q in sample_configurations(ur5)])


@pytest.mark.parametrize("h", PERIODS)
def test_designed_gains_meet_the_stability_rule_with_the_margin(designs, ranges_M, h):
    """margin * h * lambda_max(M(q)^-1 diag(Kd)) <= 2 at every sampled configuration, with equality at the worst."""
    d = designs[h]
    assert d.margin == DEFAULT_MARGIN and d.control_period == h
    limit = stable_period(ranges_M, np.diag(d.Kd)[None])
    assert limit >= d.margin * h * (1 - 1e-9)
    assert limit == pytest.approx(d.margin * h, rel=1e-9)
    assert d.max_stable_period == pytest.approx(limit, rel=1e-9)


@pytest.mark.parametrize("margin", [1.5, 3.0])
@pytest.mark.parametrize("delay", [False, True])
def test_stated_margin_and_delay_are_honoured(ur5, ranges_M, margin, delay):
    """With margin m (and a one-period delay) the gains are stable up to exactly m * h under the matching rule."""
    h = 1e-3
    d = design_robust_pid(ur5, h, margin=margin, delay=delay)
    assert d.margin == margin
    limit = stable_period(ranges_M, np.diag(d.Kd)[None], delay=delay)
    assert limit == pytest.approx(margin * h, rel=1e-9)


@pytest.mark.parametrize("h", PERIODS)
def test_gamma_positive_and_kv_squared_above_two_kp(designs, h):
    """gamma > 0 and finite on every joint, and the paper's kv^2 > 2 kp is kept."""
    d = designs[h]
    assert d.gamma.shape == (6,) and np.all(np.isfinite(d.gamma)) and np.all(d.gamma > 0)
    assert np.all(d.kv**2 > 2 * d.kp)
    d.controller()  # RobustPID re-validates the gains


@pytest.mark.parametrize("h", PERIODS)
def test_gains_follow_eq_8(designs, h):
    """k = 1/gamma^2, Kd = kv m_hat + k, Kp = kp m_hat + kv k, Ki = kp k."""
    d = designs[h]
    k = 1.0 / d.gamma**2
    np.testing.assert_allclose(d.k, k, rtol=1e-12)
    np.testing.assert_allclose(d.Kd, d.kv * d.m_hat + k, rtol=1e-12)
    np.testing.assert_allclose(d.Kp, d.kp * d.m_hat + d.kv * k, rtol=1e-12)
    np.testing.assert_allclose(d.Ki, d.kp * k, rtol=1e-12)


def test_shorter_period_never_gives_softer_kd(designs):
    """Going to a shorter control period, Kd never decreases on any joint (it scales as 1 / period)."""
    kd = [designs[h].Kd for h in PERIODS]
    for longer, shorter in zip(kd, kd[1:], strict=False):
        assert np.all(shorter >= longer)
    for h in PERIODS:
        np.testing.assert_allclose(designs[h].Kd * h, designs[PERIODS[0]].Kd * PERIODS[0], rtol=1e-9)


@pytest.mark.parametrize("h", PERIODS)
def test_m_hat_within_inertia_range_and_capped_at_half_kd(designs, h):
    """m_hat never exceeds the middle of M_jj's range, and kv m_hat <= Kd / 2 wherever it was capped."""
    d = designs[h]
    assert np.all(d.m_hat > 0) and np.all(d.m_hat <= d.inertia.middle * (1 + 1e-12))
    capped = d.m_hat_capped
    assert np.all(d.kv[capped] * d.m_hat[capped] <= 0.5 * d.Kd[capped] * (1 + 1e-12))
    np.testing.assert_array_equal(d.m_hat[~capped], d.inertia.middle[~capped])


@pytest.mark.parametrize("period", [0.0, -1e-3, math.nan, math.inf])
def test_bad_period_is_refused_naming_it(ur5, period):
    """A control period that is not finite and > 0 raises ParameterError naming control_period."""
    with pytest.raises(ParameterError, match="control_period"):
        design_robust_pid(ur5, period)


@pytest.mark.parametrize("margin", [1.0, 0.5, 0.0, -2.0, math.nan, math.inf])
def test_bad_margin_is_refused_naming_it(ur5, margin):
    """A margin that is not finite and > 1 raises ParameterError naming margin."""
    with pytest.raises(ParameterError, match="margin"):
        design_robust_pid(ur5, 1e-3, margin=margin)


@pytest.mark.parametrize("period", ["abc", None])
def test_non_numeric_period_is_refused_naming_it(ur5, period):
    """A non-numeric control period raises ParameterError naming control_period."""
    with pytest.raises(ParameterError, match="control_period"):
        design_robust_pid(ur5, period)


@pytest.mark.parametrize("margin", ["abc", None])
def test_non_numeric_margin_is_refused_naming_it(ur5, margin):
    """A non-numeric margin raises ParameterError naming margin."""
    with pytest.raises(ParameterError, match="margin"):
        design_robust_pid(ur5, 1e-3, margin=margin)


def test_kv_squared_not_above_two_kp_is_refused(ur5):
    """kp = 300, kv = 20 (kv^2 = 400 <= 600) raises ParameterError stating the condition."""
    with pytest.raises(ParameterError, match=r"kv\^2 > 2 kp"):
        design_robust_pid(ur5, 1e-3, kp=300.0, kv=20.0)


@pytest.mark.parametrize("gain", ["kp", "kv"])
def test_non_positive_reference_gain_is_refused_naming_it(ur5, gain):
    """kp or kv <= 0 raises ParameterError naming the gain."""
    with pytest.raises(ParameterError, match=gain):
        design_robust_pid(ur5, 1e-3, **{gain: 0.0})


def test_period_too_long_for_kv_m_hat_names_the_joint(ur5):
    """A given m_hat whose kv m_hat alone exceeds the stable Kd is refused, naming the joint and the fix."""
    with pytest.raises(ParameterError, match=r"joint '\w+'.*shorten the control period"):
        design_robust_pid(ur5, 1e-2, m_hat=50.0)


# ---------------------------------------------------------------- designs that tell the truth
@pytest.fixture(scope="module")
def xarm7():
    import pidrobust

    return pidrobust.load_robot("xarm7")


def _xarm_design(robot, **kw):
    from pidrobust.model.trajectory import default_reference

    reference = default_reference(robot, 5.0)
    return design_robust_pid(robot, 1e-4, trajectory=reference, duration=5.0, friction_level=1.0, **kw)


def test_design_flags_the_light_wrist_and_says_what_lifts_it(xarm7):
    """xArm7 with 1 N m of friction at 0.1 ms: the wrist (M_77 = 1.4e-4 kg m^2) is flagged as period-limited,
    with a shorter period and a rotor inertia that would lift it; the heavy joints 2 and 4 are not flagged."""
    d = _xarm_design(xarm7)
    assert d.flagged[6] and not d.flagged[1] and not d.flagged[3]
    assert d.limiting[6] == "control period"
    assert "control period <=" in d.remedies[6] and "rotor inertia" in d.remedies[6]
    assert "FLAG joint7" in d.table() and d.to_dict()["flagged"][6]
    assert all(r == "" for r, f in zip(d.remedies, d.flagged, strict=True) if not f)


def test_rotor_inertia_lowers_the_predicted_error(xarm7):
    """0.02 kg m^2 of armature (the remedy's order of magnitude) brings every xArm7 joint within 1 mrad."""
    plain, geared = _xarm_design(xarm7), _xarm_design(xarm7.with_armature(0.02))
    assert np.all(geared.predicted_error < plain.predicted_error)
    assert not np.any(geared.flagged)


def test_tolerance_and_torque_limit_change_the_verdict(xarm7):
    """A looser tolerance unflags joints; a torque limit below the reference's needs names the torque limit."""
    assert not np.any(_xarm_design(xarm7, tolerance=1.0).flagged)
    tight = _xarm_design(xarm7, torque_limit=0.01)
    assert tight.limiting[1] == "torque limit" and tight.flagged[1] and "above the limit" in tight.remedies[1]
    with pytest.raises(ParameterError, match="tolerance"):
        _xarm_design(xarm7, tolerance=0.0)

"""The ros2-pid law: pid_controller's PID as each ROS 2 release computes it (control_toolbox's compute_command)."""

import numpy as np
import pytest

from pidrobust import Scenario, simulate
from pidrobust.control.design import design_robust_pid
from pidrobust.control.laws import ROS2PID, ROS_DISTROS, bumpless_integral, make_controller
from pidrobust.exceptions import ParameterError

DT = 1e-3


def law(distro="jazzy", nv=1, limit=None, **kw):
    """A one-joint law reset for a run at DT (torque_limit: the actuator)."""
    c = ROS2PID(Kp=10.0, Ki=100.0, Kd=2.0, distro=distro, **kw)
    c.reset((nv,), DT, limit)
    return c


def call(c, e=0.0, de=0.0, v_ref=0.0):
    """One update with position error e [rad] and velocity error de [rad/s] (q = 0, v = v_ref - de)."""
    z = np.zeros(1)
    return float(c(0.0, z, z + v_ref - de, z + e, z + v_ref, z)[0])


@pytest.mark.parametrize("distro", ROS_DISTROS)
def test_the_integral_convention_of_each_release(distro):
    """Humble (and Jazzy's legacy) integrate before use, so the first command has i dt e; Jazzy on, the
    command at update k uses the errors up to k - 1."""
    c = law(distro)
    first, second = call(c, e=0.1), call(c, e=0.1)
    with_current = distro == "humble"
    assert first == pytest.approx(10 * 0.1 + (100 * DT * 0.1 if with_current else 0.0), rel=1e-12)
    assert second == pytest.approx(10 * 0.1 + 100 * DT * 0.1 * (2 if with_current else 1), rel=1e-12)


def test_jazzy_legacy_integrates_first():
    """Jazzy's 'legacy' strategy adds dt i e before forming the command (as Humble does)."""
    assert call(law("jazzy", antiwindup_strategy="legacy"), e=0.1) == pytest.approx(1.0 + 100 * DT * 0.1, rel=1e-12)


def test_the_derivative_acts_on_the_velocity_error():
    """d multiplies v_ref - v, not a difference of position errors."""
    assert call(law(), de=0.5) == pytest.approx(2.0 * 0.5, rel=1e-12)
    assert call(law(), de=0.0, v_ref=3.0) == 0.0


def test_conditional_integration_stops_only_when_saturated_and_pushing_further():
    """Saturated with the error along the command: no integration; saturated with the error against the
    command: it integrates; 'none' integrates while saturated."""
    c = law(u_clamp=0.5)
    for _ in range(3):
        assert call(c, e=0.1) == 0.5  # p e = 1 > 0.5: clamped, e pushes further: frozen
    assert c.integral[0] == 0.0
    c = law(u_clamp=0.5)
    call(c, e=0.1, de=-1.0)  # unclamped command 1 - 2 = -1 is clamped, e > 0 opposes it: integrates
    assert c.integral[0] == pytest.approx(DT * 0.1, rel=1e-12)
    c = law(u_clamp=0.5, antiwindup_strategy="none")
    for _ in range(3):
        call(c, e=0.1)
    assert c.integral[0] == pytest.approx(3 * DT * 0.1, rel=1e-12)


def test_the_integral_term_is_held_within_i_clamp():
    """i_term never leaves +-i_clamp [N m] (Jazzy on), Humble's i_term neither (antiwindup: true holds the
    integral itself at i_clamp / i)."""
    c = law(i_clamp=0.02, antiwindup_strategy="none")
    for _ in range(100):
        call(c, e=1.0)
    assert 100 * c.integral[0] == pytest.approx(0.02, rel=1e-12)
    h = law("humble", i_clamp=0.02)
    for _ in range(100):
        out = call(h, e=1.0)
    assert out == pytest.approx(10.0 + 0.02, rel=1e-12) and h.integral[0] == pytest.approx(0.02 / 100)
    h = law("humble", i_clamp=0.02, antiwindup=False)  # only the term is clamped: the integral winds up
    for _ in range(100):
        out = call(h, e=1.0)
    assert out == pytest.approx(10.02, rel=1e-12) and h.integral[0] == pytest.approx(100 * DT)


def test_back_calculation_defaults_its_time_constant():
    """tracking_time_constant 0 means sqrt(d / i) (p / i when d = 0), as control_toolbox sets it."""
    assert law(antiwindup_strategy="back_calculation").tracking_time_constant == pytest.approx(np.sqrt(2 / 100))
    c = ROS2PID(Kp=10.0, Ki=100.0, Kd=0.0, antiwindup_strategy="back_calculation")
    assert c.tracking_time_constant == pytest.approx(0.1)


@pytest.mark.parametrize("distro", ROS_DISTROS)
def test_feedforward_multiplies_the_velocity_reference_when_switched_on(distro):
    """feedforward_gain * v_ref is added (after the clamp) only when on: Humble / Jazzy by a switch, Kilted on always."""
    off = call(law(distro, feedforward_gain=4.0), v_ref=0.5)
    on = call(law(distro, feedforward_gain=4.0, feedforward=True), v_ref=0.5)
    assert on == pytest.approx(2.0)
    assert off == (2.0 if distro in ("kilted", "rolling") else 0.0)
    if distro != "humble":
        assert call(law(distro, feedforward_gain=4.0, feedforward=True, u_clamp=0.1), e=1.0, v_ref=0.5) == 2.1


def test_the_actuator_clips_without_the_pid_knowing():
    """The scenario's torque limit clips the command; Humble's integral keeps winding (it has no output clamp)."""
    c = law("humble", limit=np.array([0.5]))
    for _ in range(10):
        assert call(c, e=1.0) == 0.5
    assert c.integral[0] == pytest.approx(10 * DT)


def test_invalid_settings_are_refused_naming_the_release():
    """Humble has no output clamp nor strategy; 'legacy' is gone from Kilted; clamps must be positive."""
    with pytest.raises(ParameterError, match="no output clamp"):
        ROS2PID(distro="humble", u_clamp=10.0)
    with pytest.raises(ParameterError, match="antiwindup_strategy"):
        ROS2PID(distro="humble", antiwindup_strategy="none")
    with pytest.raises(ParameterError, match="kilted"):
        ROS2PID(distro="kilted", antiwindup_strategy="legacy")
    with pytest.raises(ParameterError, match="u_clamp"):
        ROS2PID(u_clamp=0.0)
    with pytest.raises(ParameterError, match="i_clamp"):
        ROS2PID(i_clamp=-1.0)
    with pytest.raises(ParameterError, match="humble"):
        ROS2PID(distro="foxy")


def test_a_bumpless_start_is_refused():
    """pid_controller starts its integral at 0: a bumpless start is refused for ros2-pid."""
    with pytest.raises(ParameterError, match="starts its integral at 0"):
        bumpless_integral(ROS2PID(), None, np.zeros(1))


def test_humble_without_clamps_is_the_simulators_pid(ur5):
    """Humble's PID with no clamps computes exactly the built-in PID (integral with the current error)."""
    from pidrobust.model.trajectory import default_reference

    ref = default_reference(ur5, 0.5)
    d = design_robust_pid(ur5, 1e-3)
    gains = {"Kp": d.Kp, "Ki": d.Ki, "Kd": d.Kd}
    a = simulate(Scenario(ur5, make_controller("pid", **gains), ref, duration=0.5, dt=1e-3))
    b = simulate(Scenario(ur5, make_controller("ros2-pid", distro="humble", **gains), ref, duration=0.5, dt=1e-3))
    np.testing.assert_array_equal(a.q, b.q)


def test_a_batch_equals_its_members_alone(ur5):
    """Two ros2-pid scenarios with different gains run as a batch give the results of each run alone."""
    from pidrobust import simulate_batch
    from pidrobust.model.trajectory import default_reference

    ref = default_reference(ur5, 0.3)
    d = design_robust_pid(ur5, 1e-3)
    scenarios = [
        Scenario(ur5, ROS2PID(Kp=x * d.Kp, Ki=d.Ki, Kd=x * d.Kd, u_clamp=20.0), ref, duration=0.3, dt=1e-3)
        for x in (1.0, 0.8)
    ]
    batch = simulate_batch(scenarios)
    for s, r in zip(scenarios, batch, strict=True):
        np.testing.assert_array_equal(simulate(s).q, r.q)


def test_the_integral_reads_back_as_an_integral_of_the_error():
    """From Jazzy on control_toolbox keeps i_term [N m]; the law's state is i_term / i [rad s]."""
    c = law(antiwindup_strategy="none")
    for _ in range(4):
        call(c, e=0.2)
    assert c.integral[0] == pytest.approx(4 * DT * 0.2, rel=1e-12)


def test_a_spec_refuses_a_strategy_the_release_lacks():
    """ros_distro humble with an antiwindup_strategy, or kilted with 'legacy': ParameterError naming the release."""
    from pidrobust.io.scenario_spec import check_spec

    with pytest.raises(ParameterError, match="humble's pid_controller has none"):
        check_spec({"controller": "ros2-pid", "ros_distro": "humble", "antiwindup_strategy": "none"})
    with pytest.raises(ParameterError, match="antiwindup_strategy"):
        check_spec({"controller": "ros2-pid", "ros_distro": "kilted", "antiwindup_strategy": "legacy"})
    with pytest.raises(ParameterError, match="Kp, Ki and Kd together"):
        check_spec({"controller": "ros2-pid", "Kp": 1.0})


def test_integral0_starts_the_integral_term(ur5):
    """A scenario's integral0 [rad s] starts the law's i_term at i * integral0 (the run's State holds it)."""
    from pidrobust.model.trajectory import default_reference

    ref = default_reference(ur5, 0.01)
    d = design_robust_pid(ur5, 1e-3)
    start = ur5.gravity(ref.sample(np.zeros(1))[0][0]) / d.Ki
    runs = [
        simulate(Scenario(ur5, ROS2PID(Kp=d.Kp, Ki=d.Ki, Kd=d.Kd), ref, duration=0.01, dt=1e-3, integral0=x))
        for x in (None, start)
    ]
    np.testing.assert_allclose(runs[1].tau[0], ur5.gravity(ref.sample(np.zeros(1))[0][0]), rtol=1e-9)
    assert np.abs(runs[1].error).max() < np.abs(runs[0].error).max()

"""The simulator: accuracy and order, stability check, divergence, energy, determinism, timing options, bad input."""

import dataclasses
import json
import math
import re

import numpy as np
import pytest

from pidrobust import DimensionError, ParameterError, SimulationDiverged, UnstableSettingsError
from pidrobust.control.laws import Controller, RobustPID, make_controller
from pidrobust.model.trajectory import Constant
from pidrobust.plant.disturbance import ConstantDisturbance, RandomDisturbance
from pidrobust.plant.friction import Dahl, Friction, ViscousCoulomb
from pidrobust.plant.measurement import Measurement
from pidrobust.sim.simulate import Scenario, check_stability, simulate, simulate_batch
from pidrobust.studies import paper

TD = ConstantDisturbance(paper.TD)


class ClockController(Controller):
    """Test double: commands tau = t [N m] on every joint, so the log shows when each command was made."""

    name = "clock"

    def __call__(self, t, q, v, q_ref, v_ref, a_ref):
        return np.full(np.shape(q), float(t))

    def damping_matrix(self, q):
        return np.zeros((q.shape[-1], q.shape[-1]))


class RecordingPID(RobustPID):
    """The robust PID, recording the measured q it is given."""

    def reset(self, shape, period, torque_limit=None):
        super().reset(shape, period, torque_limit)
        self.seen_q = []

    def __call__(self, t, q, v, q_ref, v_ref, a_ref):
        self.seen_q.append(np.array(q))
        return super().__call__(t, q, v, q_ref, v_ref, a_ref)


def _ct_max_error(robot, reference, dt, duration=2.0):
    ct = make_controller("computed-torque", nominal=robot.copy())
    res = simulate(Scenario(robot, ct, reference, duration=duration, dt=dt, log_every=round(1e-3 / dt)))
    return np.abs(res.error).max()


# ---------------------------------------------------------------- accuracy and order
def test_computed_torque_exact_model_tracks_to_2e_5_first_order(paper_robot, paper_reference):
    """Computed torque with the exact model tracks Eq. 9 to < 2e-5 rad at dt = 1e-4; halving dt halves the error."""
    coarse = _ct_max_error(paper_robot, paper_reference, 1e-4)
    fine = _ct_max_error(paper_robot, paper_reference, 5e-5)
    assert coarse < 2e-5
    assert coarse / fine == pytest.approx(2.0, rel=0.1)


def test_one_step_is_semi_implicit_euler(paper_robot, paper_reference):
    """Each logged step is v1 = v0 + dt a(q0, v0, tau - F - Td), then q1 = q0 + dt v1 (the new velocity)."""
    friction = ViscousCoulomb(viscous=[1, 1], coulomb=[5, 1])
    dt = 1e-3
    res = simulate(
        Scenario(
            paper_robot,
            make_controller("pid", Kp=50, Ki=0, Kd=5),
            paper_reference,
            duration=5 * dt,
            dt=dt,
            friction=friction,
            disturbance=TD,
            q0=np.array([0.3, 0.9]),
            v0=np.array([0.5, -1.0]),
        )
    )
    for n in range(4):
        q, v = res.q[n], res.v[n]
        np.testing.assert_array_equal(res.tau_friction[n], friction.torque(v, None))
        a = paper_robot.forward_dynamics(q, v, res.tau[n] - res.tau_friction[n] - res.tau_disturbance[n])
        np.testing.assert_allclose(res.v[n + 1], v + dt * a, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(res.q[n + 1], q + dt * res.v[n + 1], rtol=1e-12, atol=1e-14)


def test_initial_state_defaults_to_reference(paper_robot, paper_reference):
    """Without q0 / v0 the run starts on the reference: q(0) = q_ref(0), v(0) = v_ref(0)."""
    res = simulate(Scenario(paper_robot, make_controller("robust-pid"), paper_reference, duration=1e-3))
    np.testing.assert_array_equal(res.q[0], res.q_ref[0])
    np.testing.assert_array_equal(res.v[0], res.v_ref[0])
    np.testing.assert_allclose(res.q_ref[0], [0.1, 0.1], atol=1e-15)  # Eq. 9 at t = 0


# ---------------------------------------------------------------- the paper's gains and the stability check
def test_robust_pid_rejects_paper_disturbance_to_1e_3(paper_robot, paper_reference):
    """The robust PID with the paper's gains at dt = 1e-4 keeps |e| < 1e-3 rad under Td = [-10, 20]."""
    res = simulate(
        Scenario(
            paper_robot, make_controller("robust-pid"), paper_reference, duration=2.0, disturbance=TD, log_every=10
        )
    )
    np.testing.assert_array_equal(res.tau_disturbance, np.broadcast_to([-10.0, 20.0], res.q.shape))
    assert np.abs(res.error).max() < 1e-3


def test_stability_check_refuses_1ms_accepts_0_1ms_for_paper_gains(paper_robot, paper_reference):
    """The paper's gains are refused at dt = 1 ms (max_stable_period = 2 min lambda_min(M) / Kd ~ 0.667 ms), accepted at 0.1 ms."""
    pid = make_controller("robust-pid")
    with pytest.raises(UnstableSettingsError, match=r"largest stable period is 0\.66\d+ ms") as info:
        simulate(Scenario(paper_robot, pid, paper_reference, duration=2.0, dt=1e-3))
    check_stability(Scenario(paper_robot, pid, paper_reference, duration=2.0, dt=1e-4), 1e-4)  # no error
    q_ref, _, _ = paper_reference.sample(np.linspace(0, 2.0, 200))
    lam_min = min(np.linalg.eigvalsh(paper.mass_matrix(q))[0] for q in q_ref)
    assert info.value.max_stable_period == pytest.approx(2 * lam_min / pid.Kd, rel=1e-9)
    assert info.value.max_stable_period == pytest.approx(0.667e-3, rel=2e-3)


def test_stability_check_uses_the_control_period_and_delay(paper_robot, paper_reference):
    """The check applies to the control period (dt = 1e-4, period 1 ms is refused) and halves the limit with a delay."""
    pid = make_controller("robust-pid")
    with pytest.raises(UnstableSettingsError) as plain:
        simulate(Scenario(paper_robot, pid, paper_reference, duration=0.1, dt=1e-4, control_period=1e-3))
    with pytest.raises(UnstableSettingsError, match="one-period delay") as delayed:
        simulate(Scenario(paper_robot, pid, paper_reference, duration=0.1, dt=1e-4, control_period=4e-4, delay=True))
    assert delayed.value.max_stable_period == pytest.approx(plain.value.max_stable_period / 2, rel=1e-12)


def test_divergence_reports_the_bad_state_at_the_first_bad_step(paper_robot, paper_reference):
    """The state carried by SimulationDiverged is the one that failed the check, and the step before it passed."""
    dt, bound = 1e-3, 50.0
    scenario = Scenario(
        paper_robot,
        make_controller("robust-pid"),
        paper_reference,
        duration=2.0,
        dt=dt,
        stability_check=False,
        divergence_bound=bound,
        log_every=1,
    )
    with pytest.raises(SimulationDiverged) as info:
        simulate(scenario)
    exc = info.value
    bad = ~(np.abs(exc.q) < bound).all() or ~(np.abs(exc.v) < bound).all()
    assert bad, f"the reported state {exc.q}, {exc.v} is within the bound"
    last = exc.partial_result
    assert len(last.t) == exc.step  # every step before the bad one was logged (log_every = 1)
    assert np.all(np.abs(last.q[-1]) < bound) and np.all(np.abs(last.v[-1]) < bound)


def _bounded_runs(paper_robot, paper_reference):
    """Three scenarios on three plants (three plant groups, stepped one after the other): the first
    leaves |q|, |v| < 0.15 late, the second < 0.12 early, the third never leaves 1e4."""
    plants = [paper_robot.with_mass_scale(scale, ["link2"]) for scale in (1.0, 1.2, 1.4)]
    return [
        Scenario(p, make_controller("robust-pid"), paper_reference, duration=0.5, dt=1e-4, divergence_bound=bound)
        for p, bound in zip(plants, (0.15, 0.12, 1e4), strict=True)
    ]


def _solo_error(scenario):
    with pytest.raises(SimulationDiverged) as info:
        simulate(scenario)
    return info.value


def test_a_batch_raises_the_divergence_a_step_by_step_run_meets_first(paper_robot, paper_reference):
    """Groups run one after the other over a segment of steps; on_error="raise" still raises the
    earliest divergence in time (here in the second group, met after the first group's later one),
    with the state, step and partial Result that scenario gives alone."""
    scenarios = _bounded_runs(paper_robot, paper_reference)
    late, early = _solo_error(scenarios[0]), _solo_error(scenarios[1])
    assert early.step < late.step  # both within one segment (chunk_steps below)
    with pytest.raises(SimulationDiverged) as info:
        simulate_batch(scenarios, chunk_steps=10_000)
    got = info.value
    assert (got.step, got.reason) == (early.step, early.reason)
    assert np.array_equal(got.q, early.q) and np.array_equal(got.v, early.v)
    assert np.array_equal(got.partial_result.q, early.partial_result.q)


def test_a_batch_returns_each_divergence_and_the_other_runs_as_alone(paper_robot, paper_reference):
    """on_error="return": each diverged row's error (step, state, partial Result) is the one it gives
    alone, and the row that does not diverge equals its own run bit for bit."""
    scenarios = _bounded_runs(paper_robot, paper_reference)
    out = simulate_batch(scenarios, on_error="return", chunk_steps=10_000)
    for got, scenario in zip(out[:2], scenarios[:2], strict=True):
        alone = _solo_error(scenario)
        assert isinstance(got, SimulationDiverged) and got.step == alone.step
        assert np.array_equal(got.q, alone.q) and np.array_equal(got.partial_result.q, alone.partial_result.q)
    alone = simulate(scenarios[2])
    assert np.array_equal(out[2].q, alone.q) and np.array_equal(out[2].tau, alone.tau)


def test_unchecked_1ms_run_diverges_with_details(paper_robot, paper_reference):
    """With stability_check=False the 1 ms run diverges: SimulationDiverged with time, step, reason and a partial result."""
    dt = 1e-3
    with pytest.raises(SimulationDiverged) as info:
        simulate(
            Scenario(
                paper_robot,
                make_controller("robust-pid"),
                paper_reference,
                duration=2.0,
                dt=dt,
                disturbance=TD,
                stability_check=False,
            )
        )
    exc = info.value
    assert 0 < exc.time < 2.0 and exc.step >= 1
    assert exc.time == pytest.approx(exc.step * dt, rel=1e-12)
    assert "divergence_bound" in exc.reason or "non-finite" in exc.reason
    assert f"step {exc.step}" in str(exc)
    assert exc.q.shape == (2,) and exc.v.shape == (2,)
    partial = exc.partial_result
    assert 0 < len(partial.t) <= exc.step
    assert partial.t[-1] < exc.time
    assert partial.q.shape == (len(partial.t), 2)
    assert np.all(np.isfinite(partial.q[:10]))


# ---------------------------------------------------------------- energy
def test_potential_energy_gradient_is_gravity(paper_robot, rng):
    """d(potential energy)/dq equals G(q) on the paper arm (mimic rotor included)."""
    h = 1e-6
    for _ in range(5):
        q = rng.uniform(-np.pi, np.pi, 2)
        grad = [
            (paper_robot.potential_energy(q + h * e) - paper_robot.potential_energy(q - h * e)) / (2 * h)
            for e in np.eye(2)
        ]
        np.testing.assert_allclose(grad, paper_robot.gravity(q), rtol=1e-7, atol=1e-6)


def test_unforced_frictionless_arm_conserves_energy(paper_robot, paper_reference):
    """With zero torque and no friction, kinetic + potential energy drifts < 0.1 % over 10 s at dt = 1e-4."""
    res = simulate(
        Scenario(
            paper_robot,
            make_controller("pid", Kp=0, Ki=0, Kd=0),
            paper_reference,
            duration=10.0,
            q0=np.array([1.0, -0.5]),
            v0=np.zeros(2),
            log_every=100,
        )
    )
    assert np.all(res.tau == 0)
    energy = np.array(
        [paper_robot.kinetic_energy(q, v) + paper_robot.potential_energy(q) for q, v in zip(res.q, res.v, strict=True)]
    )
    rest = paper_robot.potential_energy(np.zeros(2))  # the lowest energy: hanging still
    assert np.ptp(res.q[:, 0]) > 1.0  # it really swung
    assert np.abs(energy - energy[0]).max() < 1e-3 * (energy[0] - rest)


# ---------------------------------------------------------------- determinism
def _noisy_scenario(robot, reference, seed):
    return Scenario(
        robot,
        make_controller("robust-pid"),
        reference,
        duration=0.2,
        friction=Dahl(sigma0=[1, 1.2], sigma1=[1, 1], coulomb=[5, 1]),
        disturbance=TD + RandomDisturbance([1, 2], nv=2, hold=0.01, seed=seed),
        measurement=Measurement(q_noise=1e-5, v_noise=1e-3, seed=seed),
        log_every=10,
    )


def _assert_same_result(a, b):
    for name in ("t", "q", "v", "q_ref", "v_ref", "a_ref", "tau", "tau_friction", "tau_disturbance", "torque_limit"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert a.settings == b.settings


def test_same_seed_same_result(paper_robot, paper_reference):
    """Two runs with the same seed (random disturbance and measurement noise) give identical results; another seed differs."""
    first = simulate(_noisy_scenario(paper_robot, paper_reference, 5))
    _assert_same_result(first, simulate(_noisy_scenario(paper_robot, paper_reference, 5)))
    other = simulate(_noisy_scenario(paper_robot, paper_reference, 6))
    assert not np.array_equal(first.q, other.q)
    assert not np.array_equal(first.tau_disturbance, other.tau_disturbance)


def test_rerunning_a_scenario_resets_controller_and_friction_state(paper_robot, paper_reference):
    """The same Scenario object simulated twice gives identical results (integral and Dahl state reset)."""
    scenario = _noisy_scenario(paper_robot, paper_reference, 3)
    _assert_same_result(simulate(scenario), simulate(scenario))


def test_encoder_quantization_is_what_the_controller_sees(paper_robot, paper_reference):
    """With q_resolution the controller only sees multiples of the resolution; the plant state is not quantized."""
    resolution = 1e-3
    ctrl = RecordingPID()
    res = simulate(
        Scenario(
            paper_robot,
            ctrl,
            paper_reference,
            duration=0.05,
            measurement=Measurement(q_resolution=resolution),
        )
    )
    seen = np.array(ctrl.seen_q)
    np.testing.assert_allclose(seen / resolution, np.round(seen / resolution), atol=1e-9)
    assert not np.allclose(res.q / resolution, np.round(res.q / resolution), atol=1e-9)


# ---------------------------------------------------------------- control period, delay, saturation, logging
def test_zero_order_hold_keeps_torque_piecewise_constant(paper_robot, paper_reference):
    """With control_period = 5 dt the logged torque is constant over each period and changes between periods."""
    res = simulate(
        Scenario(paper_robot, make_controller("robust-pid"), paper_reference, duration=0.05, control_period=5e-4)
    )
    tau = res.tau.reshape(-1, 5, 2)
    np.testing.assert_array_equal(tau, np.broadcast_to(tau[:, :1], tau.shape))
    assert np.all(np.any(np.diff(tau[:, 0], axis=0) != 0, axis=1))
    assert res.settings["control_period"] == 5e-4


@pytest.mark.parametrize("delay", [False, True])
def test_control_timing_and_one_period_delay(paper_robot, paper_reference, delay):
    """The command computed at t_k = k period is applied over [t_k, t_k+1), or over [t_k+1, t_k+2) with delay."""
    dt, ratio, steps = 1e-4, 5, 100
    res = simulate(
        Scenario(
            paper_robot,
            ClockController(),
            paper_reference,
            duration=steps * dt,
            dt=dt,
            control_period=ratio * dt,
            delay=delay,
        )
    )
    k = np.arange(steps) // ratio
    if delay:
        k = np.maximum(k - 1, 0)  # the first period applies the first command
    np.testing.assert_array_equal(res.tau[:, 0], (k * ratio) * dt)


def test_saturation_clips_torque_and_freezes_integral(paper_robot):
    """With a 5 N m limit and a far set point the torque stays at the limit and the integral stays exactly zero."""
    far = Constant([0.5, 0.5])
    pid = make_controller("robust-pid")
    scenario = Scenario(paper_robot, pid, far, duration=0.05, q0=np.zeros(2), torque_limit=5.0)
    (res,), state = simulate_batch([scenario], return_state=True)
    np.testing.assert_array_equal(np.abs(res.tau), 5.0)
    np.testing.assert_array_equal(res.metrics().saturated_fraction, [1.0, 1.0])
    np.testing.assert_array_equal(state.integral.reshape(-1), np.zeros(2))  # state of a batch of one: (1, nv)
    _, free = simulate_batch([dataclasses.replace(scenario, torque_limit=None)], return_state=True)
    assert np.all(free.integral > 0)  # without a limit the same run integrates


def test_urdf_torque_limit(paper_robot):
    """torque_limit='urdf' applies the URDF effort limits (500 N m on the paper arm)."""
    res = simulate(
        Scenario(
            paper_robot,
            make_controller("robust-pid"),
            Constant([0.5, 0.5]),
            duration=0.05,
            q0=np.zeros(2),
            torque_limit="urdf",
        )
    )
    np.testing.assert_array_equal(res.torque_limit, [500.0, 500.0])
    assert np.abs(res.tau).max() == 500.0
    assert np.all(res.metrics().saturated_fraction > 0)


def test_log_every_subsamples_without_changing_the_run(paper_robot, paper_reference):
    """log_every = 7 logs every 7th step (ceil(steps / 7) samples), identical to those of the every-step log."""

    def run(log_every):
        scenario = Scenario(
            paper_robot,
            make_controller("robust-pid"),
            paper_reference,
            duration=0.1,
            disturbance=TD,
            log_every=log_every,
        )
        return simulate(scenario)

    full, sparse = run(1), run(7)
    assert len(full.t) == 1000 and len(sparse.t) == math.ceil(1000 / 7)
    assert sparse.log_interval == pytest.approx(7e-4, rel=1e-12)
    for name in ("t", "q", "v", "tau", "q_ref", "tau_disturbance"):
        np.testing.assert_array_equal(getattr(sparse, name), getattr(full, name)[::7], err_msg=name)


def test_log_size_refusal_suggests_a_log_every_that_fits(paper_robot, paper_reference):
    """A log beyond max_log_bytes is refused with its size and the smallest log_every that fits (that one runs)."""
    steps = 20
    bytes_per_sample = (1 + 8 * 2) * 8
    for max_log_bytes in range(bytes_per_sample, steps * bytes_per_sample, 37):

        def scenario(log_every=1, limit=max_log_bytes):
            return Scenario(
                paper_robot,
                make_controller("robust-pid"),
                paper_reference,
                duration=steps * 1e-4,
                log_every=log_every,
                max_log_bytes=limit,
            )

        with pytest.raises(ParameterError, match=r"the log would need .* GB \(20 samples\)") as info:
            simulate(scenario())
        suggested = int(re.search(r"use log_every >= (\d+)", str(info.value)).group(1))
        assert len(simulate(scenario(suggested)).t) * bytes_per_sample <= max_log_bytes
        if suggested > 1:
            with pytest.raises(ParameterError, match="log_every"):
                simulate(scenario(suggested - 1))


def test_friction_torque_is_logged(paper_robot, paper_reference):
    """A run with static friction logs tau_friction = friction.torque(logged v); with Dahl |tau_f - sigma1 v| <= Fc."""
    static = paper.static_friction()
    res = simulate(
        Scenario(
            paper_robot, make_controller("robust-pid"), paper_reference, duration=0.5, friction=static, log_every=10
        )
    )
    assert np.any(res.tau_friction != 0)
    np.testing.assert_array_equal(res.tau_friction, static.torque(res.v, None))
    dahl = paper.dahl_friction()
    res = simulate(
        Scenario(paper_robot, make_controller("robust-pid"), paper_reference, duration=0.5, friction=dahl, log_every=10)
    )
    bristle = res.tau_friction - dahl.sigma1 * res.v
    assert np.all(np.abs(bristle) <= dahl.coulomb * (1 + 1e-12)) and np.abs(bristle).max() > 0


# ---------------------------------------------------------------- bad input
def _bad_scenarios(robot, ref):
    pid = make_controller("robust-pid")
    three = np.zeros(3)
    return {
        "non-multiple control period": (
            lambda: Scenario(robot, pid, ref, duration=0.01, control_period=1.5e-4),
            ParameterError,
            r"control_period .* integer multiple of dt",
        ),
        "negative duration": (
            lambda: Scenario(robot, pid, ref, duration=-1.0),
            ParameterError,
            r"duration \[s\] must be",
        ),
        "zero dt": (lambda: Scenario(robot, pid, ref, dt=0.0), ParameterError, r"dt \[s\] must be"),
        "nan dt": (lambda: Scenario(robot, pid, ref, dt=np.nan), ParameterError, r"dt \[s\] must be"),
        "wrong q0 shape": (
            lambda: Scenario(robot, pid, ref, duration=0.01, q0=three),
            DimensionError,
            r"q0 must have shape \(2,\)",
        ),
        "wrong v0 shape": (lambda: Scenario(robot, pid, ref, duration=0.01, v0=three), DimensionError, r"v0 \(2,\)"),
        "trajectory nq": (
            lambda: Scenario(robot, pid, Constant(three), duration=0.01),
            DimensionError,
            "trajectory has 3 joints",
        ),
        "log_every 0": (lambda: Scenario(robot, pid, ref, duration=0.01, log_every=0), ParameterError, "log_every"),
        "log_every float": (
            lambda: Scenario(robot, pid, ref, duration=0.01, log_every=2.5),
            ParameterError,
            "log_every",
        ),
        "no controller": (lambda: Scenario(robot, None, ref, duration=0.01), ParameterError, "controller must be"),
        "gain size": (
            lambda: Scenario(robot, RobustPID(kv=[20, 20, 20]), ref, duration=0.01),
            DimensionError,
            "gain kv",
        ),
        "nominal nv": (
            lambda: Scenario(robot, make_controller("computed-torque", nominal=_three_dof()), ref, duration=0.01),
            DimensionError,
            "nominal model has nv = 3",
        ),
        "friction size": (
            lambda: Scenario(robot, pid, ref, duration=0.01, friction=ViscousCoulomb([1, 1, 1])),
            DimensionError,
            "friction viscous",
        ),
        "disturbance size": (
            lambda: Scenario(robot, pid, ref, duration=0.01, disturbance=ConstantDisturbance([1, 2, 3])),
            DimensionError,
            "disturbance",
        ),
        "torque limit size": (
            lambda: Scenario(robot, pid, ref, duration=0.01, torque_limit=[1, 2, 3]),
            DimensionError,
            "torque_limit",
        ),
        "negative torque limit": (
            lambda: Scenario(robot, pid, ref, duration=0.01, torque_limit=-1.0),
            ParameterError,
            "torque_limit must be > 0",
        ),
        "torque limit name": (
            lambda: Scenario(robot, pid, ref, duration=0.01, torque_limit="max"),
            ParameterError,
            "'urdf'",
        ),
        "negative noise": (
            lambda: Scenario(robot, pid, ref, duration=0.01, measurement=Measurement(q_noise=-1)),
            ParameterError,
            "q_noise",
        ),
    }


def _three_dof():
    from pidrobust import load_robot

    return load_robot(
        "<robot name='three'><link name='b'/>"
        + "".join(
            f"<joint name='j{i}' type='prismatic'><parent link='{p}'/><child link='l{i}'/><axis xyz='1 0 0'/>"
            f"<limit lower='-1' upper='1' effort='10' velocity='1'/></joint>"
            f"<link name='l{i}'><inertial><mass value='1'/><inertia ixx='0.1' ixy='0' ixz='0' iyy='0.1' iyz='0' izz='0.1'/>"
            "</inertial></link>"
            for i, p in enumerate(["b", "l0", "l1"])
        )
        + "</robot>"
    )


_BAD_NAMES = sorted(_bad_scenarios(None, None))


@pytest.mark.parametrize("case", _BAD_NAMES)
def test_bad_input_raises_its_error_before_running(paper_robot, paper_reference, case):
    """Each invalid setting raises its own error type and a message naming the setting, before any step."""
    build, error, pattern = _bad_scenarios(paper_robot, paper_reference)[case]
    with pytest.raises(error, match=pattern):
        simulate(build())


class PythonDahl(Friction):
    """Test double: the Dahl model written by a user (a Friction subclass the kernel does not know)."""

    name = "python-dahl"
    state_size = 1

    def __init__(self, model):
        self.model = model

    def torque(self, v, z):
        return self.model.torque(v, z)

    def advance(self, v, z, dt):
        return self.model.advance(v, z, dt)


def test_a_users_friction_model_runs_through_the_generic_path(paper_robot, paper_reference):
    """A Friction subclass of the user's gives the built-in model's run when it computes the same torque and state."""
    dahl = paper.dahl_friction()
    base = Scenario(
        paper_robot, make_controller("robust-pid"), paper_reference, duration=0.2, friction=dahl, disturbance=TD
    )
    builtin = simulate(base)
    custom = simulate(dataclasses.replace(base, friction=PythonDahl(dahl)))
    np.testing.assert_allclose(custom.q, builtin.q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(custom.tau_friction, builtin.tau_friction, rtol=0, atol=1e-9)


def _generic(obj):
    """The same law / friction model as a user's subclass: simulated by its NumPy methods, not the kernel."""
    cls = type(obj)
    clone = object.__new__(type(f"User{cls.__name__}", (cls,), {}))
    for key, value in vars(obj).items():
        object.__setattr__(clone, key, value)
    return clone


@pytest.mark.parametrize("law", ["robust-pid", "pid", "pd-gravity", "computed-torque", "paper-eq5", "nonlinear-hinf"])
@pytest.mark.parametrize("friction", ["none", "static", "stribeck", "dahl", "lugre"])
def test_kernel_equals_the_numpy_methods_of_every_law_and_friction(paper_robot, paper_reference, law, friction):
    """The compiled step and the classes' NumPy methods (the generic path) give the same run for every built-in law and friction."""
    from pidrobust.plant.friction import friction_from_name

    models = {
        "none": friction_from_name("none"),
        "static": paper.static_friction(),
        "stribeck": friction_from_name("stribeck", coulomb=[2.0, 1.0], breakaway=[3.0, 1.5], viscous=0.5),
        "dahl": paper.dahl_friction(),
        "lugre": friction_from_name("lugre", sigma0=1e3, sigma1=10.0, coulomb=[2.0, 1.0], breakaway=[3.0, 1.5]),
    }
    controller = make_controller(law, nominal=paper_robot.copy())
    base = Scenario(
        paper_robot,
        controller,
        paper_reference,
        duration=0.1,
        friction=models[friction],
        disturbance=TD,
        torque_limit=200.0,
    )
    compiled = simulate(base)
    user_law, user_friction = _generic(controller), _generic(models[friction])
    assert user_law.kernel_parameters() is None and user_friction.kernel_parameters() is None  # the generic path
    generic = simulate(dataclasses.replace(base, controller=user_law, friction=user_friction))
    np.testing.assert_allclose(generic.q, compiled.q, rtol=0, atol=1e-10)
    np.testing.assert_allclose(generic.tau, compiled.tau, rtol=1e-9, atol=1e-7)


@pytest.mark.parametrize(("control_period", "log_every"), [(None, 1), (None, 7), (5e-4, 10), (5e-4, 3)])
def test_result_reference_is_the_trajectory_at_the_logged_times(
    paper_robot, paper_reference, control_period, log_every
):
    """Result.q_ref, v_ref, a_ref are the reference sampled at Result.t, whether or not logged steps are control steps."""
    scenario = Scenario(
        paper_robot,
        make_controller("robust-pid"),
        paper_reference,
        duration=0.5,
        control_period=control_period,
        log_every=log_every,
    )
    (res,) = simulate_batch([scenario], chunk_steps=333)  # several chunks, none a multiple of log_every
    for ours, exact in zip((res.q_ref, res.v_ref, res.a_ref), paper_reference.sample(res.t), strict=True):
        np.testing.assert_allclose(ours, exact, rtol=0, atol=1e-15)


@pytest.mark.parametrize("law", ["robust-pid", "computed-torque", "nonlinear-hinf"])
def test_one_scenario_on_several_threads_at_once_gives_identical_runs(paper_robot, paper_reference, law):
    """A Scenario is reentrant: simulated on four threads at once, every run equals the run alone, and the scenario is unchanged."""
    from concurrent.futures import ThreadPoolExecutor

    scenario = Scenario(
        paper_robot,
        make_controller(law, nominal=paper_robot.copy()),
        paper_reference,
        duration=0.3,
        friction=paper.dahl_friction(),
        disturbance=TD,
        measurement=Measurement(q_noise=1e-5, seed=3),
    )
    before = json.dumps(scenario.describe(), sort_keys=True)
    alone = simulate(scenario)
    with ThreadPoolExecutor(max_workers=4) as pool:
        runs = list(pool.map(lambda _: simulate(scenario), range(8)))
    for run in runs:
        _assert_same_result(run, alone)
    assert json.dumps(scenario.describe(), sort_keys=True) == before


def test_progress_climbs_by_chunks_to_the_whole_run():
    """simulate(progress=...) reports (done, total) physics steps: increasing, ending at total."""
    from pidrobust import load_robot, make_controller
    from pidrobust.studies import paper

    calls = []
    s = Scenario(load_robot("paper"), make_controller("robust-pid"), paper.trajectory(), duration=0.5, dt=1e-4)
    simulate(s, progress=lambda done, total: calls.append((done, total)))
    assert calls[0] == (0, 5000) and calls[-1] == (5000, 5000)
    assert [d for d, _ in calls] == sorted(d for d, _ in calls) and len(calls) > 2


@pytest.mark.parametrize("chunk_steps", [100, 997])
def test_a_sticking_run_is_the_same_in_any_chunking_and_batch(chunk_steps):
    """The sticking rule's M(q)^-1 is refreshed on a fixed schedule of steps: a run with stops gives the
    same numbers, bit for bit, alone and in a batch cut into chunks of any length (chunks only say how
    much input is sampled at once; a large batch gets short chunks)."""
    from pidrobust.model.loader import load_robot
    from pidrobust.model.trajectory import default_reference
    from pidrobust.plant.friction import ViscousCoulomb

    ur5 = load_robot("ur5")
    reference = default_reference(ur5)

    def scenario(coulomb):
        return Scenario(
            ur5,
            make_controller("robust-pid", kp=100.0, kv=20.0, gamma=1.0, m_hat=0.1),
            reference,
            duration=5.0,
            dt=1e-3,
            friction=ViscousCoulomb(viscous=0.2, coulomb=coulomb),
        )

    alone = simulate(scenario(3.0))
    held = (alone.v == 0.0).sum(axis=0)
    assert held[1:].sum() > 0, "the property needs stops: some joint must be held at rest at some step"
    batch = simulate_batch([scenario(3.0), scenario(2.5)], chunk_steps=chunk_steps)
    _assert_same_result(batch[0], alone)


def test_the_stepping_loop_leaves_the_garbage_collector_as_the_caller_has_it(paper_robot, paper_reference):
    """The cyclic collector is neither switched off nor on by a run (a switch for the whole process
    would reach other threads' runs): a user's law sees it as the caller set it, on or off, and it is
    so after the run, also when the run raises."""
    import gc

    seen = []

    class Probe(Controller):
        name = "probe"

        def __call__(self, t, q, v, q_ref, v_ref, a_ref):
            seen.append(gc.isenabled())
            return np.zeros_like(q)

    def run(**kw):
        return simulate(Scenario(paper_robot, Probe(), paper_reference, duration=0.01, stability_check=False, **kw))

    assert gc.isenabled()
    run()
    assert seen and all(seen) and gc.isenabled()
    gc.disable()
    try:
        seen.clear()
        run()
        assert seen and not any(seen) and not gc.isenabled()
    finally:
        gc.enable()
    with pytest.raises(SimulationDiverged):
        run(divergence_bound=1e-9, q0=np.full(2, 1.0))
    assert gc.isenabled()


@pytest.mark.parametrize("bad", [0, -5, 2.5, "100", True])
def test_chunk_steps_must_be_a_whole_number_of_steps(paper_robot, paper_reference, bad):
    scenario = Scenario(paper_robot, make_controller("robust-pid"), paper_reference, duration=0.01)
    with pytest.raises(ParameterError, match="chunk_steps"):
        simulate_batch([scenario], chunk_steps=bad)


@pytest.mark.parametrize("bad", [0, 1.5, "2"])
def test_threads_must_be_none_or_a_whole_number(paper_robot, paper_reference, bad):
    scenario = Scenario(paper_robot, make_controller("robust-pid"), paper_reference, duration=0.01)
    with pytest.raises(ParameterError, match="threads"):
        simulate_batch([scenario], threads=bad)


@pytest.mark.parametrize("law", ["robust-pid", "pid"])
def test_a_measurement_that_adds_nothing_changes_nothing(ur5, law):
    """Without a measurement the robust PID and PID read the plant's state in place; with one that adds
    no noise and no rounding they read the measured copy. Both runs are the same bit for bit (a
    sticking friction, a torque limit and a slower control period included)."""
    from pidrobust.model.trajectory import default_reference

    base = Scenario(
        ur5,
        make_controller(law),
        default_reference(ur5),
        duration=0.3,
        dt=1e-3,
        control_period=2e-3,
        friction=ViscousCoulomb(viscous=0.5, coulomb=2.0),
        torque_limit=20.0,
        stability_check=False,
    )
    plain = simulate(base)
    measured = simulate(dataclasses.replace(base, measurement=Measurement(seed=1)))
    for name in ("q", "v", "tau", "tau_friction"):
        np.testing.assert_array_equal(getattr(measured, name), getattr(plain, name))
    assert np.any(plain.tau == 20.0) or np.any(plain.tau == -20.0)  # the limit acted

"""``simulate --log``: what a robot would log, read back by `read_log` to the same arrays (issue 35)."""

from __future__ import annotations

import numpy as np
import pytest

from pidrobust.io.log_writer import sensor_log, write_log
from pidrobust.io.logs import read_log
from pidrobust.plant.measurement import Measurement
from pidrobust.sim.result import Result
from tests.cli.test_cli_options import run

RESOLUTION = 2.0**-16
RUN = ["simulate", "--robot", "ur5", "--duration", "0.5", "--resolution", repr(RESOLUTION), "--noise", "1e-5"]


@pytest.mark.parametrize("suffix", [".csv", ".npz"])
def test_simulate_log_reads_back_to_the_same_arrays(tmp_path, capsys, ur5, suffix):
    """The --log file read by read_log gives the run's t, the measured q and v and the torque
    (with its sensor noise) exactly, in the robot's joint order."""
    log, out = tmp_path / f"log{suffix}", tmp_path / "run.npz"
    code, text, err = run([*RUN, "--torque-noise", "0.1", "--seed", "3", "--log", str(log), "--out", str(out)], capsys)
    assert code == 0, err
    assert "logged" in text
    result = Result.load(out)
    t, q, v, tau, names = sensor_log(result, Measurement(q_noise=1e-5, q_resolution=RESOLUTION, seed=3), 0.1, 3)
    read = read_log(log, robot=ur5)
    assert read.joint_names == tuple(ur5.joint_names) == names
    np.testing.assert_array_equal(read.t, t - t[0])
    np.testing.assert_array_equal(read.q, q)
    np.testing.assert_array_equal(read.v, v)
    np.testing.assert_array_equal(read.tau, tau)


def test_sensor_log_applies_the_measurement():
    """q is quantized to the encoder step and differs from the true q by noise of the given
    size; tau's noise has the given standard deviation; no measurement, no noise: the run's arrays."""
    rng = np.random.default_rng(0)
    n, nv = 4000, 2
    truth = Result(
        t=np.arange(n) * 0.01,
        q=rng.uniform(-1, 1, (n, nv)),
        v=rng.uniform(-1, 1, (n, nv)),
        q_ref=np.zeros((n, nv)),
        v_ref=np.zeros((n, nv)),
        a_ref=np.zeros((n, nv)),
        tau=rng.uniform(-5, 5, (n, nv)),
        tau_friction=np.zeros((n, nv)),
        tau_disturbance=np.zeros((n, nv)),
        torque_limit=np.full(nv, np.inf),
        joint_names=("a", "b"),
        log_interval=0.01,
    )
    _, q, v, tau, _ = sensor_log(truth, Measurement(q_noise=1e-3, q_resolution=1e-4, seed=1), torque_noise=0.2)
    np.testing.assert_allclose(q / 1e-4, np.round(q / 1e-4), atol=1e-9)
    assert 0.9e-3 < np.std(q - truth.q) < 1.1e-3
    np.testing.assert_array_equal(v, truth.v)
    assert 0.19 < np.std(tau - truth.tau) < 0.21
    _, q0, v0, tau0, _ = sensor_log(truth)
    np.testing.assert_array_equal(q0, truth.q)
    np.testing.assert_array_equal(tau0, truth.tau)
    with pytest.raises(ValueError, match="torque_noise"):
        sensor_log(truth, torque_noise=-1.0)


def test_torque_noise_without_a_log_is_refused(capsys):
    """--torque-noise does nothing without --log: exit 2, one line."""
    code, _, err = run([*RUN, "--torque-noise", "0.1"], capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1 and "--log" in err


def test_write_log_checks_shapes(tmp_path):
    """A log whose arrays do not fit the time axis and the joint names is refused, nothing written."""
    with pytest.raises(ValueError, match=r"log q must have shape \(3, 2\)"):
        write_log(tmp_path / "x.csv", [0, 1, 2], np.zeros((3, 1)), None, np.zeros((3, 2)), ["a", "b"])
    assert not (tmp_path / "x.csv").exists()


def test_controller_draws_are_the_noise_the_controller_saw():
    """With draws="controller" the logged q is what the PD law measured: its torque rebuilt from the
    logged q and v matches the run's on every row logged at a control tick (half the rows here)."""
    from pidrobust.io.scenario_spec import build_scenario
    from pidrobust.sim.simulate import simulate

    kp, kd = np.array([100.0, 50.0]), np.array([5.0, 5.0])
    spec = {"robot": "paper", "controller": "pid", "Kp": kp.tolist(), "Ki": [1e-9, 1e-9], "Kd": kd.tolist()}
    spec |= {"duration": 0.3, "dt": 1e-4, "control_period": 1e-3, "log_every": 5, "noise": 1e-3, "seed": 7}
    scenario = build_scenario(spec)
    result = simulate(scenario)
    _, q, v, tau, _ = sensor_log(result, scenario.measurement, draws="controller")
    rebuilt = kp * (np.asarray(result.q_ref) - q) + kd * (np.asarray(result.v_ref) - v)
    on_tick = np.arange(len(q)) % 2 == 0
    np.testing.assert_allclose(rebuilt[on_tick], np.asarray(tau)[on_tick], atol=1e-9)
    assert np.abs(rebuilt[~on_tick] - np.asarray(tau)[~on_tick]).max() > 1e-3  # between ticks: the log's own draws
    _, q_own, _, _, _ = sensor_log(result, scenario.measurement)
    assert not np.allclose(q_own, q)


def test_controller_draws_refuse_what_they_cannot_replay():
    """draws="controller" refuses velocity noise and a measurement other than the run's; an unknown
    draws value lists the valid ones."""
    from pidrobust.exceptions import ParameterError
    from pidrobust.io.scenario_spec import build_scenario
    from pidrobust.sim.simulate import simulate

    scenario = build_scenario({"robot": "paper", "duration": 0.05, "noise": 1e-4, "seed": 2})
    result = simulate(scenario)
    with pytest.raises(ParameterError, match="velocity noise"):
        sensor_log(result, Measurement(q_noise=1e-4, v_noise=1e-3, seed=2), draws="controller")
    with pytest.raises(ParameterError, match="the run's own measurement"):
        sensor_log(result, Measurement(q_noise=1e-4, seed=3), draws="controller")
    with pytest.raises(ParameterError, match="valid: independent, controller"):
        sensor_log(result, scenario.measurement, draws="shared")


def test_log_noise_needs_a_log(capsys):
    """simulate --log-noise without --log exits 2 naming --log."""
    code, _, err = run([*RUN, "--log-noise", "controller"], capsys)
    assert code == 2 and "--log FILE" in err

"""The Python API refuses wrong types with a pidrobust error naming the field and what it takes
(issue 23): no AttributeError, NumPy promotion error or bare NotImplementedError from deep inside."""

from __future__ import annotations

import dataclasses
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import pidrobust
from pidrobust.batch.runner import make_executor, run_scenarios
from pidrobust.batch.sweep import sweep
from pidrobust.control.laws import Controller
from pidrobust.exceptions import DimensionError, ParameterError
from pidrobust.io.scenario_spec import build_scenario
from pidrobust.sim.simulate import Scenario, simulate, simulate_batch


@pytest.fixture(scope="module")
def scenario():
    return build_scenario({"duration": 0.02})


@pytest.mark.parametrize(
    "field, value, message",
    [
        ("duration", "0.2", "duration \\[s\\] must be a number.*, got '0.2'"),
        ("dt", "1e-4", "dt \\[s\\] must be a number"),
        ("control_period", True, "control_period \\[s\\] must be a number"),
        ("plant", "paper", "Scenario plant must be a Robot, e.g. pidrobust.load_robot\\('paper'\\), got str"),
        ("controller", "robust-pid", "Scenario controller must be a Controller"),
        ("trajectory", "sines", "Scenario trajectory must be a reference"),
        ("friction", "dahl", "Scenario friction must be a Friction model"),
        ("disturbance", "constant:1", "Scenario disturbance must be a Disturbance"),
        ("measurement", "noisy", "Scenario measurement must be None or a Measurement"),
        ("delay", "no", "Scenario delay must be true or false"),  # "no" was read as True
        ("stability_check", "false", "Scenario stability_check must be true or false"),
        ("divergence_bound", "1e4", "divergence_bound must be a number"),
    ],
)
def test_a_scenario_field_of_the_wrong_type_is_named(scenario, field, value, message):
    """Each wrong type gives a ParameterError naming the field (not a crash deep in the run)."""
    with pytest.raises(ParameterError, match=message):
        simulate(dataclasses.replace(scenario, **{field: value}))


def test_scenario_built_with_a_text_duration_is_refused(scenario):
    """Scenario(..., duration="0.2") as a user writes it: refused, naming duration."""
    s = Scenario(scenario.plant, scenario.controller, scenario.trajectory, duration="0.2")
    with pytest.raises(ParameterError, match="duration"):
        simulate(s)


@pytest.mark.parametrize("value", [None, "scenario", 3], ids=["None", "text", "number"])
def test_simulate_of_a_non_scenario_says_what_it_takes(value):
    """simulate(None) and friends: 'simulate takes a Scenario', with how to build one."""
    with pytest.raises(ParameterError, match="simulate takes a Scenario, got .*build one with"):
        simulate(value)


def test_simulate_batch_of_a_scenario_says_it_takes_a_list(scenario):
    """simulate_batch(scenario) (not a list) is explained."""
    with pytest.raises(ParameterError, match="simulate_batch takes a list of Scenarios"):
        simulate_batch(scenario)
    with pytest.raises(ParameterError, match="simulate takes a Scenario"):
        simulate_batch([scenario, None])


@pytest.mark.parametrize("executor", ["threads", 4, object()], ids=["text", "number", "object"])
def test_an_executor_that_is_not_one_is_refused(executor, scenario):
    """sweep(executor="threads") and run_scenarios(...): refused before any point runs."""
    with pytest.raises(ParameterError, match="executor must be None .* or a concurrent.futures.Executor"):
        sweep({"duration": 0.02}, {"gamma": [0.02, 0.03]}, executor=executor)
    with pytest.raises(ParameterError, match="executor must be"):
        run_scenarios([scenario], executor)


class OnlyTorque(Controller):
    """A user's law that defines torque() only."""

    name = "only-torque"

    def torque(self, q, v, e, de, integral, q_ref, v_ref, a_ref):
        return 100.0 * e + 20.0 * de


class WrongShape(OnlyTorque):
    """A user's law returning three torques for a two-joint arm."""

    def torque(self, q, v, e, de, integral, q_ref, v_ref, a_ref):
        return np.zeros(q.shape[:-1] + (3,))

    def damping_matrix(self, q):
        return 20.0 * np.eye(2)


class NotNumbers(WrongShape):
    def torque(self, q, v, e, de, integral, q_ref, v_ref, a_ref):
        return None


def test_a_law_without_a_velocity_gain_says_what_to_define(scenario):
    """torque() only: the stability check says to define damping_matrix (or switch the check off), and then it runs."""
    s = dataclasses.replace(scenario, controller=OnlyTorque())
    with pytest.raises(ParameterError, match="defines neither damping_matrix\\(q\\).*stability_check=False"):
        simulate(s)
    result = simulate(dataclasses.replace(s, stability_check=False))
    assert np.all(np.isfinite(result.q))


def test_a_law_returning_the_wrong_shape_names_it(scenario):
    """Three torques for two joints: a DimensionError naming the law and both shapes."""
    with pytest.raises(DimensionError, match="WrongShape.torque\\(\\) returned shape \\(1, 3\\).*shape \\(1, 2\\)"):
        simulate(dataclasses.replace(scenario, controller=WrongShape()))
    with pytest.raises(ParameterError, match="NotNumbers.torque\\(\\) must return joint torques"):
        simulate(dataclasses.replace(scenario, controller=NotNumbers()))


def test_no_more_workers_than_work():
    """--jobs 50 for 3 runs starts 3 workers; one task runs in this process."""
    executor = make_executor(50, work=3)
    try:
        assert executor._max_workers == 3
    finally:
        executor.shutdown()
    assert make_executor(50, work=1) is None
    assert make_executor(1, work=10) is None


@pytest.mark.skipif(
    not (sys.platform.startswith("linux") and os.geteuid() == 0 and shutil.which("unshare")),
    reason="needs root and unshare (read-only bind mounts)",
)
def test_works_when_no_numba_cache_can_be_written(tmp_path):
    """A read-only package folder and HOME (numba has nowhere to cache): import and a run still work."""
    package = Path(pidrobust.__file__).parent  # a checkout's src/pidrobust or an installed one (urdf/ inside)
    copy = tmp_path / "pkg"
    shutil.copytree(package, copy / "src" / "pidrobust", ignore=shutil.ignore_patterns("__pycache__"))
    if (package.parents[1] / "urdf").is_dir() and not (package / "urdf").is_dir():
        shutil.copytree(package.parents[1] / "urdf", copy / "urdf")  # a checkout keeps the URDFs beside src/
    home = tmp_path / "home"
    home.mkdir()
    code = (
        "from pidrobust.io.scenario_spec import build_scenario; from pidrobust.sim.simulate import simulate; "
        "r = simulate(build_scenario({'duration': 0.01})); print('ran', r.q.shape)"
    )
    script = (
        f"for d in {copy} {home}; do mount --bind $d $d && mount -o remount,bind,ro $d || exit 3; done; "
        f'cd {home} && exec {sys.executable} -c "{code}"'
    )
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "XDG_CACHE_HOME")}
    env.update(HOME=str(home), PYTHONPATH=str(copy / "src"))
    done = subprocess.run(["unshare", "-m", "sh", "-c", script], env=env, capture_output=True, text=True, timeout=600)
    if done.returncode == 3:
        pytest.skip("bind mounts not permitted here")
    assert done.returncode == 0, done.stderr[-2000:]
    assert "ran" in done.stdout

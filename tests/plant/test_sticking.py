"""Friction that sticks: within a step friction may stop a joint but never reverse it, at any dt and inertia."""

import numpy as np
import pytest

from pidrobust.control.laws import make_controller
from pidrobust.model.trajectory import default_reference
from pidrobust.plant.friction import Dahl, LuGre, Stribeck, ViscousCoulomb
from pidrobust.sim import kernel
from pidrobust.sim.simulate import Scenario, simulate

MODELS = {
    "static": ViscousCoulomb(viscous=0.1, coulomb=2.0),
    "stribeck": Stribeck(coulomb=1.0, static=2.0, viscous=0.1),
    "lugre": LuGre(sigma0=1e4, sigma1=100.0, coulomb=1.0, static=1.5),
}


def _step_rate_flips(v: np.ndarray) -> int:
    """How often a joint's velocity (logged every step) changes sign at two consecutive steps: + - + chatter."""
    flips = np.sign(v[1:]) * np.sign(v[:-1]) < 0
    return int((flips[1:] & flips[:-1]).sum())


@pytest.mark.parametrize("name", list(MODELS))
def test_numpy_stick_equals_the_kernels(name, rng):
    """Friction.stick (NumPy) and the compiled step's _stick give the same end velocity joint by joint."""
    model = MODELS[name]
    S = np.zeros((kernel.N_STATE, 200, 3))
    S[kernel.V] = rng.choice([-1, 0, 1], (200, 3)) * rng.uniform(0, 2, (200, 3))
    S[kernel.FRICTION] = rng.uniform(-3, 3, (200, 3))
    v_new = rng.uniform(-2, 2, (200, 3))
    expected = model.stick(S[kernel.V], v_new, S[kernel.FRICTION])
    sticking = kernel.STICKING_KINDS.index(model.sticking)
    got = np.array([[kernel._stick(sticking, S, b, j, v_new[b, j]) for j in range(3)] for b in range(200)])
    np.testing.assert_array_equal(got, expected)
    assert np.any(expected == 0) and np.all((expected == 0) | (expected == v_new))


def test_stick_never_reverses_against_friction_and_leaves_the_rest(rng):
    """Where friction opposes v and the step would reverse it, the joint ends at rest; elsewhere v_new stands."""
    model = MODELS["static"]
    v = rng.uniform(-1, 1, 5000)
    F = model.torque(v, None)
    v_new = rng.uniform(-1, 1, 5000)
    out = model.stick(v, v_new, F)
    assert np.all(out * v >= 0)
    np.testing.assert_array_equal(out[v * v_new > 0], v_new[v * v_new > 0])
    np.testing.assert_array_equal(Dahl().stick(v, v_new, F), v_new)  # Dahl (the paper's) is left as it is


@pytest.mark.parametrize("name", list(MODELS))
@pytest.mark.parametrize("dt", [1e-3, 2e-4])
@pytest.mark.parametrize("armature", [0.0, 0.05])
def test_no_step_rate_sign_chatter_from_friction(asr, name, dt, armature):
    """A light planar arm with strong friction, logged every step: friction never flips a joint's velocity
    from one step to the next, whatever the step and the inertia (the Kinova wrist of issue 14)."""
    robot = asr.with_armature(armature)
    reference = default_reference(robot, 0.5)
    controller = make_controller("pid", Kp=0.5, Ki=0.0, Kd=0.0)
    scenario = Scenario(robot, controller, reference, duration=0.5, dt=dt, friction=MODELS[name], log_every=1)
    result = simulate(scenario)
    assert np.all(np.isfinite(result.v))
    assert _step_rate_flips(result.v) == 0


@pytest.fixture(scope="module")
def asr():
    import pidrobust

    return pidrobust.load_robot("asr_twodof")


def test_kinova_wrist_has_no_step_rate_chatter():
    """Issue 14's case: Kinova, typical friction, 1 kg at the flange, dt 0.5 ms, logged every step: no + - + flips,
    and the design flags the light wrist joints (4 and 6) it cannot hold to 1 mrad."""
    from pidrobust.io.scenario_spec import build_scenario

    spec = {"robot": "kinova", "friction": "typical", "payload": "flange:1", "dt": 5e-4, "duration": 1.0}
    scenario, design = build_scenario({**spec, "log_every": 1}, with_design=True)
    result = simulate(scenario)
    assert _step_rate_flips(result.v) == 0
    assert design.flagged[3] and design.flagged[5]

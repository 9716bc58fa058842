"""Friction that sticks: within a step friction may stop a joint but never reverse it, at any dt and inertia."""

from dataclasses import replace

import numpy as np
import pytest

from pidrobust.control.laws import make_controller
from pidrobust.model.trajectory import default_reference
from pidrobust.plant.friction import Dahl, LuGre, NoFriction, Stribeck, ViscousCoulomb
from pidrobust.sim import kernel
from pidrobust.sim.simulate import Scenario, simulate

MODELS = {
    "static": ViscousCoulomb(viscous=0.1, coulomb=2.0),
    "stribeck": Stribeck(coulomb=1.0, breakaway=2.0, viscous=0.1),
    "lugre": LuGre(sigma0=1e4, sigma1=100.0, coulomb=1.0, breakaway=1.5),
}


def _step_rate_flips(v: np.ndarray) -> int:
    """How often a joint's velocity (logged every step) changes sign at two consecutive steps: + - + chatter."""
    flips = np.sign(v[1:]) * np.sign(v[:-1]) < 0
    return int((flips[1:] & flips[:-1]).sum())


def _kernel_rows(model, v, z, inverse_inertia):
    """The compiled step's arrays for rows of one model: parameters packed, state v, z, FSTICK, then the
    rows' M^-1 (B, nv, nv) from row N_FIXED on."""
    B, nv = v.shape
    G = np.zeros((kernel.N_FIXED + nv, B, nv))
    G[kernel.N_FIXED :] = np.transpose(inverse_inertia, (1, 0, 2))
    for slot, value in enumerate(kernel.slot_values(kernel.FRICTION_SLOTS, model.kernel_parameters()), start=kernel.F0):
        G[slot] = value
    G[kernel.V], G[kernel.Z] = v, z
    fkind = kernel.FRICTION_KINDS.index(model.kernel_parameters()[0])
    G[kernel.FRICTION] = [[kernel._friction_torque(fkind, G, b, j) for j in range(nv)] for b in range(B)]
    G[kernel.FSTICK] = [[kernel._sticking_torque(fkind, G, b, j) for j in range(nv)] for b in range(B)]
    return G, fkind


@pytest.mark.parametrize("name", list(MODELS))
def test_numpy_stick_equals_the_kernels(name, rng):
    """Friction.stick (NumPy) and the compiled step's _stick give the same end velocity joint by joint, and
    Friction.sticking_torque equals the kernel's."""
    model = MODELS[name]
    v = rng.choice([-1, 0, 1], (400, 3)) * rng.uniform(0, 2, (400, 3))
    z = rng.uniform(-1e-4, 1e-4, (400, 3))
    A = rng.normal(size=(400, 3, 3))
    im = A @ np.transpose(A, (0, 2, 1)) + 0.1 * np.eye(3)  # M^-1 per row, symmetric positive definite
    dt = 0.05
    G, fkind = _kernel_rows(model, v, z, im)
    np.testing.assert_allclose(G[kernel.FSTICK], model.sticking_torque(v, z), rtol=1e-12, atol=1e-12)
    v_new = v + rng.uniform(-2, 2, (400, 3))
    expected = model.stick(v, v_new, G[kernel.FSTICK], im, dt)
    got = v_new.copy()
    for b in range(400):
        kernel._stick_row(fkind, G, kernel.N_FIXED, b, got[b], dt)
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12)
    assert np.any(got == 0)
    stopped = (v_new != got).any(axis=1)
    # rows where nothing stopped keep v_new; a stopped joint ends exactly at rest
    np.testing.assert_array_equal(got[~stopped], v_new[~stopped])


def test_friction_stops_what_it_reverses_and_lets_the_drive_reverse(rng):
    """A reversal that the Coulomb torque makes ends at rest; one the drive makes (the velocity without
    friction reverses too) passes through zero; without reversal v_new stands; never a reversal against v
    that friction caused."""
    model = ViscousCoulomb(viscous=0.0, coulomb=1.0)
    v = rng.uniform(-1, 1, (5000, 1))  # 5000 rows of one joint
    im, dt = np.full((5000, 1, 1), 2.0), 0.1  # the Coulomb torque changes v by dt im Fc = 0.2 per step
    fs = model.sticking_torque(v, None)
    v_free = v + rng.uniform(-1.5, 1.5, (5000, 1))  # the step without friction
    v_new = v_free - dt * im[:, :, 0] * fs
    out = model.stick(v, v_new, fs, im, dt)
    by_friction = (v_new * v < 0) & (v_free * v > 0)
    np.testing.assert_array_equal(out[by_friction], 0.0)
    np.testing.assert_array_equal(out[~by_friction], v_new[~by_friction])
    assert np.any(~by_friction & (v_new * v < 0))  # drive reversals exist in the sample and pass


def test_a_damper_alone_never_stops_a_joint(rng):
    """Viscous friction is not a sticking torque: with coulomb = 0 the rule changes nothing, however the step ends."""
    model = ViscousCoulomb(viscous=5.0, coulomb=0.0)
    v = rng.uniform(-1, 1, (5000, 1))
    v_new = rng.uniform(-1, 1, (5000, 1))
    out = model.stick(v, v_new, model.sticking_torque(v, None), np.full((5000, 1, 1), 3.0), 0.1)
    np.testing.assert_array_equal(out, v_new)
    np.testing.assert_array_equal(
        Dahl().stick(v, v_new, v, np.ones((1, 1)), 0.1), v_new
    )  # Dahl (the paper's) has no rule


def test_a_joint_at_rest_is_held_below_the_holding_level_only():
    """Coulomb stiction: at rest, a torque within the holding level (Fc; Stribeck's Fs) leaves the joint at
    rest, a larger one moves it; the tanh variant and LuGre hold nothing."""
    dt, im = 0.01, np.full((6, 1, 1), 4.0)  # torque tau gives v_new = dt im tau
    torque = np.array([-3.0, -1.9, 0.5, 1.9, 2.1, 3.0])[:, None]  # six rows of one joint
    v_new = dt * 4.0 * torque
    zero = np.zeros_like(torque)
    for model, level in ((ViscousCoulomb(coulomb=2.0), 2.0), (Stribeck(coulomb=1.0, breakaway=2.0), 2.0)):
        out = model.stick(zero, v_new, zero, im, dt)
        np.testing.assert_array_equal(out, np.where(np.abs(torque) <= level, 0.0, v_new))
    for model in (ViscousCoulomb(coulomb=2.0, smoothing=0.01), LuGre()):
        np.testing.assert_array_equal(model.stick(zero, v_new, zero, im, dt), v_new)


@pytest.mark.parametrize("compiled", [False, True])
def test_joints_held_together_each_hold_no_more_than_their_holding_level(rng, compiled):
    """Statics: an arm at rest held by friction alone has each joint's friction equal to its own net torque,
    so every joint that stays at rest has |tau_j| within its holding level, however strongly M couples the
    joints (a joint whose own torque exceeds its level slips even where, with the others free, it would
    not); joints that all start and end at rest are held exactly (their impulses are dt tau)."""
    model = ViscousCoulomb(coulomb=np.array([1.0, 0.6, 0.8]))
    B, nv, dt = 2000, 3, 0.01
    A = rng.normal(size=(B, nv, nv))
    im = A @ np.transpose(A, (0, 2, 1)) + 0.5 * np.eye(nv)  # M^-1 per row, coupled (condition up to ~40)
    tau = rng.uniform(-3.0, 3.0, (B, nv))
    v = np.zeros((B, nv))
    v_new = dt * np.einsum("bij,bj->bi", im, tau)
    if compiled:
        G, fkind = _kernel_rows(model, v, np.zeros((B, nv)), im)
        out = v_new.copy()
        for b in range(B):
            kernel._stick_row(fkind, G, kernel.N_FIXED, b, out[b], dt)
    else:
        out = model.stick(v, v_new, np.zeros_like(v), im, dt)
    rest = out == 0.0
    # each joint at rest whose row is all at rest held its own torque: within its level
    all_rest = rest.all(axis=1)
    assert 20 < all_rest.sum() < B
    assert np.all(np.abs(tau[all_rest]) <= model.coulomb * (1 + 1e-6))
    # a joint whose own torque exceeds its level never stays at rest with the rest of its row at rest
    over = np.abs(tau) > model.coulomb
    assert not np.any(over & rest & all_rest[:, None])
    # and the old rule's case exists in the sample: held alone (others free) but not in the set
    alone = np.abs(v_new) <= dt * np.diagonal(im, axis1=1, axis2=2) * model.coulomb
    assert np.any(alone.all(axis=1) & over.any(axis=1))


@pytest.mark.parametrize("robot_name", ["paper", "ur5"])
def test_a_viscous_only_run_equals_the_run_without_the_rule(robot_name):
    """A pure damper: the run with the sticking rule equals the run with sticking="none" to 1e-9 rad."""
    import pidrobust
    from pidrobust.io.scenario_spec import build_scenario

    base = build_scenario({"robot": robot_name, "duration": 1.0, "dt": 2e-4})
    nv = base.plant.nv
    runs = [
        simulate(replace(base, friction=ViscousCoulomb(viscous=np.full(nv, 2.0), coulomb=0.0, sticking=sticking)))
        for sticking in ("no-reversal", "none")
    ]
    assert np.abs(runs[0].q - runs[1].q).max() <= 1e-9
    assert pidrobust.Scenario is Scenario and np.abs(runs[0].v).max() > 0


def test_sticking_is_validated_and_kept_in_the_description():
    """sticking takes 'none' or 'no-reversal' (the message lists them), and a non-default one is in describe()."""
    from pidrobust.exceptions import ParameterError

    with pytest.raises(ParameterError, match="none, no-reversal"):
        ViscousCoulomb(coulomb=1.0, sticking="yes")
    assert ViscousCoulomb(coulomb=1.0, sticking="none").describe()["sticking"] == "none"
    assert "sticking" not in ViscousCoulomb(coulomb=1.0).describe()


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


@pytest.mark.parametrize(
    "model",
    [*MODELS.values(), ViscousCoulomb(viscous=0.1, coulomb=2.0, smoothing=0.01), Dahl(), NoFriction()],
    ids=[*MODELS, "static-smooth", "dahl", "none"],
)
def test_friction_and_its_sticking_part_at_once_equal_each_alone(model, rng):
    """The compiled finish works out a joint's friction torque and its sticking part at once (the sign
    once): bit for bit what _friction_torque and _sticking_torque give, at v = +-0 too."""
    v = rng.choice([-1, 0, 1], (200, 3)) * rng.uniform(0, 2, (200, 3))
    v[0] = -0.0
    G, fkind = _kernel_rows(model, v, rng.uniform(-1e-4, 1e-4, (200, 3)), np.tile(np.eye(3), (200, 1, 1)))
    for b in range(200):
        for j in range(3):
            both = kernel._friction_and_sticking(fkind, G, b, j)
            alone = (kernel._friction_torque(fkind, G, b, j), kernel._sticking_torque(fkind, G, b, j))
            assert np.array(both).tobytes() == np.array(alone).tobytes(), (b, j, both, alone)

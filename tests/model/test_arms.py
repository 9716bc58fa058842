"""Any URDF arm: tracking on UR5 and Panda, locked joints, the design helper, CSV references, CLI."""

import json

import numpy as np
import pinocchio as pin
import pytest

import pidrobust
from pidrobust import RobotLoadError
from pidrobust.cli.main import main
from pidrobust.control.design import (
    design_computed_torque,
    design_robust_pid,
    inertia_bounds,
    max_stable_period,
    sample_configurations,
)
from pidrobust.control.laws import ComputedTorque
from pidrobust.exceptions import ParameterError, SimulationDiverged
from pidrobust.model import arms
from pidrobust.model.loader import load_robot
from pidrobust.model.registry import REGISTRY
from pidrobust.model.trajectory import Constant, check_limits, default_reference, reference_home
from pidrobust.plant.friction import NoFriction, typical_friction
from pidrobust.sim.simulate import Scenario, simulate, stability_limit

#: The tracking tests' settings (see docs_snippets/arms.md): 3 s, dt = 0.5 ms, gains designed
#: along the reference with a stability margin of 2, 2 kg at the flange, typical friction.
DT, DURATION, PAYLOAD = 5e-4, 3.0, 2.0


@pytest.fixture(scope="module")
def ur5_arm():
    return load_robot("ur5")


@pytest.fixture(scope="module")
def panda_arm():
    return load_robot("panda", lock_fingers=True)


def _arm(name, request):
    return request.getfixturevalue({"ur5": "ur5_arm", "panda": "panda_arm"}[name])


# ----------------------------------------------------------------------------- tracking
@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_robust_pid_tracks_with_payload_and_friction(name, request):
    """Robust PID (gains from the arm's M) tracks within 1e-2 rad on every joint with 2 kg at the
    flange, viscous + Coulomb friction and URDF torque limits."""
    robot = _arm(name, request)
    plant = arms.with_flange_payload(robot, PAYLOAD)
    friction = typical_friction(robot)
    assert np.all(friction.coulomb > 0) and np.all(friction.viscous > 0)
    reference = default_reference(robot, DURATION)
    design = design_robust_pid(robot, DT, trajectory=reference, duration=DURATION)
    scenario = Scenario(
        plant, design.controller(), reference, duration=DURATION, dt=DT, friction=friction, torque_limit="urdf"
    )
    result = simulate(scenario)
    metrics = result.metrics()
    assert np.all(metrics.max_abs_error < 1e-2), metrics.max_abs_error
    assert np.all(metrics.saturated_fraction == 0.0)
    # the reference really moves every joint (not a trivial hold)
    assert np.all(np.ptp(result.q_ref, axis=0) > 0.1)


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_computed_torque_suffers_from_unknown_payload(name, request):
    """Computed torque whose model lacks the 2 kg payload tracks measurably worse than with it."""
    robot = _arm(name, request)
    plant = arms.with_flange_payload(robot, PAYLOAD)
    reference = default_reference(robot, DURATION)
    l2 = {}
    for label, nominal in (("missing", robot), ("known", plant)):
        controller = ComputedTorque(nominal.copy(), kp=100.0, kv=20.0)
        result = simulate(Scenario(plant, controller, reference, duration=DURATION, dt=1e-3, friction=NoFriction()))
        l2[label] = np.linalg.norm(result.metrics().l2)
    assert l2["missing"] > 100 * l2["known"]
    assert l2["missing"] > 1e-2


# ----------------------------------------------------------------------------- design
def test_robust_pid_design_follows_eq8(ur5_arm):
    """The design's Kp, Ki, Kd are Eq. 8 of its kp, kv, gamma, m_hat, and the controller it builds has them."""
    d = design_robust_pid(ur5_arm, 1e-3, kp=80.0, kv=25.0)
    k = 1.0 / d.gamma**2
    np.testing.assert_allclose(d.Kd, d.kv * d.m_hat + k, rtol=1e-12)
    np.testing.assert_allclose(d.Kp, d.kp * d.m_hat + d.kv * k, rtol=1e-12)
    np.testing.assert_allclose(d.Ki, d.kp * k, rtol=1e-12)
    c = d.controller()
    np.testing.assert_allclose(c.Kp, d.Kp)
    np.testing.assert_allclose(c.Ki, d.Ki)
    np.testing.assert_allclose(c.Kd, d.Kd)
    assert np.all(d.kp == 80.0) and np.all(d.kv == 25.0)


def test_design_m_hat_from_mass_matrix_bounds(ur5_arm):
    """m_hat lies within the sampled range of diag M(q), which brackets M at every sample; same seed, same design."""
    Q = sample_configurations(ur5_arm, 64, seed=3)
    bounds = inertia_bounds(ur5_arm, configurations=Q)
    diag = np.array([np.diag(ur5_arm.mass_matrix(q)) for q in Q])
    np.testing.assert_allclose(bounds.lower, diag.min(axis=0))
    np.testing.assert_allclose(bounds.upper, diag.max(axis=0))
    d = design_robust_pid(ur5_arm, 1e-3, samples=64, seed=3)
    assert np.all(d.m_hat >= d.inertia.lower - 1e-12) and np.all(d.m_hat <= d.inertia.upper + 1e-12)
    again = design_robust_pid(ur5_arm, 1e-3, samples=64, seed=3)
    np.testing.assert_array_equal(d.gamma, again.gamma)


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_designed_period_is_the_stability_limit(name, request):
    """The reported stable period is margin x the control period, agrees with the simulator's check,
    and is real: held where the loop is stiffest, 20 % beyond it the arm loses its set point (oscillates
    off by > 0.1 rad or diverges), 20 % below it holds."""
    robot = _arm(name, request)
    reference = default_reference(robot, 1.0)
    d = design_robust_pid(robot, 1e-3, trajectory=reference, duration=1.0, margin=2.0)
    assert d.max_stable_period == pytest.approx(2e-3, rel=1e-9)
    sim_limit = stability_limit(robot, d.controller(), reference, 1.0)
    assert sim_limit == pytest.approx(d.max_stable_period, rel=0.05)
    Q = reference.sample(np.linspace(0, 1.0, 257))[0]
    assert max_stable_period(robot, d.controller(), Q) == pytest.approx(d.max_stable_period, rel=1e-6)
    lam = [
        np.linalg.eigvals(np.linalg.solve(robot.mass_matrix(q), d.controller().damping_matrix(q))).real.max() for q in Q
    ]
    hold = Constant(Q[int(np.argmax(lam))])
    for factor, diverges in ((0.8, False), (1.2, True)):
        dt = factor * d.max_stable_period
        s = Scenario(robot, d.controller(), hold, duration=0.5, dt=dt, stability_check=False, log_every=10)
        try:
            error = np.abs(simulate(s).error).max()
        except SimulationDiverged:
            error = np.inf
        assert (error > 0.1) if diverges else (error < 0.02), (factor, error)


def test_design_refuses_an_impossible_period(ur5_arm):
    """A period too long for kv m_hat alone is refused, naming the joint and what to change."""
    with pytest.raises(ParameterError, match=r"joint '.*'.*lower kv or m_hat, or shorten the control period"):
        design_robust_pid(ur5_arm, 1e-3, m_hat=50.0)


def test_computed_torque_design(ur5_arm):
    """kp = wn^2, kv = 2 zeta wn, stable up to 2/kv with an exact model; too long a period is refused."""
    d = design_computed_torque(ur5_arm, wn=[10, 10, 12, 15, 15, 20], zeta=0.9, control_period=1e-3)
    np.testing.assert_allclose(d.kp, np.array([10, 10, 12, 15, 15, 20.0]) ** 2)
    np.testing.assert_allclose(d.kv, 2 * 0.9 * np.array([10, 10, 12, 15, 15, 20.0]))
    assert d.max_stable_period == pytest.approx(2 / d.kv.max(), rel=1e-6)
    with pytest.raises(pidrobust.UnstableSettingsError, match="stable only below"):
        design_computed_torque(ur5_arm, wn=2000.0, control_period=1e-3)


# ----------------------------------------------------------------------------- locked joints
def test_locked_fingers_model(panda):
    """Locking Panda's fingers leaves nv = 7 and M, G, RNEA equal to the full model's free rows at the lock value."""
    opening = 0.03
    locked = panda.with_locked_joints({"panda_finger_joint1": opening, "panda_finger_joint2": opening})
    assert (locked.nq, locked.nv) == (7, 7)
    assert locked.joint_names == panda.joint_names[:7]
    assert dict(locked.description.locked_joints) == {"panda_finger_joint1": opening, "panda_finger_joint2": opening}
    rng = np.random.default_rng(7)
    for _ in range(5):
        q = rng.uniform(locked.lower_position_limit, locked.upper_position_limit)
        v, a = rng.normal(size=7), rng.normal(size=7)
        q_full = np.r_[q, opening, opening]
        v_full, a_full = np.r_[v, 0.0, 0.0], np.r_[a, 0.0, 0.0]
        np.testing.assert_allclose(locked.mass_matrix(q), panda.mass_matrix(q_full)[:7, :7], atol=1e-12)
        np.testing.assert_allclose(locked.gravity(q), panda.gravity(q_full)[:7], atol=1e-12)
        np.testing.assert_allclose(
            locked.inverse_dynamics(q, v, a), panda.inverse_dynamics(q_full, v_full, a_full)[:7], atol=1e-10
        )
    np.testing.assert_allclose(locked.effort_limit, panda.effort_limit[:7])


def test_locked_joint_errors(panda):
    """Unknown names list the valid joints; a value outside the limits names the joint and its limits."""
    with pytest.raises(ParameterError, match=r"no such joint.*panda_joint1"):
        panda.with_locked_joints({"finger": 0.0})
    with pytest.raises(ParameterError, match=r"panda_finger_joint1.*outside its limits \[0, 0.04\]"):
        panda.with_locked_joints({"panda_finger_joint1": 0.5})


def test_lock_fingers_finds_grippers():
    """--lock-fingers locks Panda's fingers and SO-100's jaw (a joint named like a link), and refuses a UR5."""
    assert load_robot("panda", lock_fingers=True).nv == 7
    so100 = load_robot("so100", lock_fingers=True)
    assert so100.nv == 5 and "gripper" not in so100.joint_names
    assert [f.name for f in so100.model.frames].count("gripper") == 2  # the link and the locked joint's frame
    with pytest.raises(ParameterError, match="no finger or gripper joint"):
        load_robot("ur5", lock_fingers=True)


# ----------------------------------------------------------------------------- loading arms
def test_fast_loader_equals_example_robot_data_loader():
    """The mesh-free example-robot-data loader builds the same model and home as example-robot-data's own loader."""
    from pidrobust.model.loader import _load_example_robot, _load_example_robot_with_loader

    for name in ("ur5", "panda"):
        fast = _load_example_robot(name, None)
        slow = _load_example_robot_with_loader(name, None)
        np.testing.assert_array_equal(fast.q_home, slow.q_home)
        q = np.random.default_rng(1).uniform(-1, 1, slow.nq)
        np.testing.assert_array_equal(fast.mass_matrix(q), slow.mass_matrix(q))
        np.testing.assert_array_equal(fast.gravity(q), slow.gravity(q))
        assert fast.description.package_dirs == slow.description.package_dirs


def test_continuous_joints_become_revolute():
    """Kinova's continuous joints are unbounded revolute joints with the same dynamics as Pinocchio's (cos, sin) joints."""
    from pidrobust.model.loader import load_source

    raw = load_source("kinova", REGISTRY["kinova"], None)
    arm = load_robot("kinova")
    assert (raw.nq, raw.nv) == (9, 6) and (arm.nq, arm.nv) == (6, 6)
    angles = np.random.default_rng(2).uniform(0.5, 2.5, 6)
    q_raw = []
    for j in range(1, raw.model.njoints):
        joint, x = raw.model.joints[j], angles[j - 1]
        q_raw += [np.cos(x), np.sin(x)] if joint.nq == 2 else [x]
    np.testing.assert_allclose(arm.mass_matrix(angles), raw.mass_matrix(np.array(q_raw)), atol=1e-12)
    np.testing.assert_allclose(arm.gravity(angles), raw.gravity(np.array(q_raw)), atol=1e-12)
    assert np.isinf(arm.upper_position_limit[0]) and np.isinf(arm.lower_position_limit[0])


def test_every_listed_arm_is_a_serial_chain_and_tracks():
    """Every listed example-robot-data arm loads, is one chain (fingers locked) and tracks a 0.5 s
    default reference with designed robust-PID gains."""
    from pidrobust.cli.robots import check_arm

    infos = {a.name: a for a in arms.list_arms()}
    assert {"ur5", "panda", "so100", "so101", "kinova", "z1", "xarm7"} <= set(infos)
    for name, info in infos.items():
        if name != "paper":
            assert info.serial, name
        assert info.nv >= 2
        check = check_arm(name)
        assert check["ok"], check
        assert check["payload_kg"] > 0  # with a payload at the flange, as --payload flange:KG puts it


@pytest.mark.parametrize("name", sorted(k for k, e in REGISTRY.items() if e.origin == "example-robot-data"))
def test_default_reference_within_limits(name):
    """The default reference (sines and quintic) starts at rest at home and keeps position, velocity and
    acceleration within the limits; the flange frame exists."""
    try:
        robot = load_robot(name)
    except RobotLoadError:  # massless fingers (bravo7_gripper)
        robot = load_robot(name, lock_fingers=True)
    assert robot.model.existFrame(arms.flange_frame(robot))
    for shape in ("sines", "quintic"):
        reference = default_reference(robot, 10.0, shape=shape)
        report = check_limits(robot, reference, 12.0)
        assert report.ok, report.problems()
        q0, v0, _ = reference.sample([0.0])
        np.testing.assert_allclose(q0[0], reference_home(robot), atol=1e-12)
        np.testing.assert_allclose(v0[0], 0.0, atol=1e-12)


def test_home_moves_off_the_limits(panda):
    """Panda's fingers (home at their lower limit) and panda_collision's joint 4 (zero is outside) get a home inside."""
    home = reference_home(panda)
    lo, hi = panda.lower_position_limit, panda.upper_position_limit
    assert np.all(home > lo) and np.all(home < hi)
    np.testing.assert_allclose(home[:7], panda.q_home[:7])
    collision = load_robot("panda_collision")
    h = reference_home(collision)
    assert np.all(h > collision.lower_position_limit) and np.all(h < collision.upper_position_limit)


# ----------------------------------------------------------------------------- bad URDFs
_USER_ARM = """<?xml version="1.0"?>
<robot name="user_arm">
  <link name="base"/>
  <link name="l1"><inertial><origin xyz="0 0 0.15"/><mass value="2.0"/>
    <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.004"/></inertial></link>
  <link name="l2"><inertial><origin xyz="0 0 0.15"/><mass value="1.5"/>
    <inertia ixx="0.012" ixy="0" ixz="0" iyy="0.012" iyz="0" izz="0.003"/></inertial></link>
  <link name="l3"><inertial><origin xyz="0 0 0.05"/><mass value="0.5"/>
    <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.0005"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="80" velocity="2"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0 0 0.3"/>
    <axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="60" velocity="2"/></joint>
  <joint name="j3" type="revolute"><parent link="l2"/><child link="l3"/><origin xyz="0 0 0.3"/>
    <axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="20" velocity="3"/></joint>
</robot>
"""


def test_user_urdf_simulates(tmp_path, capsys):
    """A user's URDF file runs through `pidrobust simulate --robot FILE` with designed gains and a flange payload."""
    path = tmp_path / "user_arm.urdf"
    path.write_text(_USER_ARM)
    code = main(
        ["simulate", "--robot", str(path), "--duration", "1", "--dt", "5e-4", "--payload", "flange:0.5"]
        + ["--friction", "typical", "--torque-limit", "urdf", "--json"]
    )
    out = json.loads(capsys.readouterr().out)
    assert code == 0
    assert out["design"]["region"] == "reference" and len(out["design"]["gamma"]) == 3
    assert max(out["metrics"]["max_abs_error"]) < 1e-2


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ('<mass value="1.5"/>', '<mass value="-1.5"/>', r"link 'l2'.*mass -1.5 kg is not positive"),
        ('iyy="0.012"', 'iyy="-0.012"', r"link 'l2'.*not positive definite"),
        (
            '<axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="20"',
            '<axis xyz="0 0 0"/><limit lower="-2" upper="2" effort="20"',
            r"joint 'j3'.*zero",
        ),
        (
            '<mass value="0.5"/>\n    <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.0005"/>',
            '<mass value="0"/>\n    <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>',
            r"joints \['j3'\] move no mass.*lock them",
        ),
        ("</robot>", "", r"malformed XML"),
    ],
)
def test_user_urdf_with_a_problem_fails_clearly(tmp_path, capsys, old, new, message):
    """A broken user URDF fails with a RobotLoadError naming the link or joint, and the CLI exits 2 with it."""
    assert old in _USER_ARM
    path = tmp_path / "broken.urdf"
    path.write_text(_USER_ARM.replace(old, new, 1))
    with pytest.raises(RobotLoadError, match=message):
        load_robot(path)
    assert main(["simulate", "--robot", str(path), "--duration", "0.1"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("pidrobust simulate: error:") and len(err.strip().splitlines()) == 1


# ----------------------------------------------------------------------------- CLI
def test_robots_command_lists_ur5_and_panda(capsys):
    """`pidrobust robots` lists the paper arm, ur5 and panda with nq / nv; --json gives the same."""
    assert main(["robots"]) == 0
    out = capsys.readouterr().out
    rows = {line.split()[0]: line.split() for line in out.splitlines() if line and not line.startswith(" ")}
    assert rows["ur5"][2:4] == ["6", "6"]
    assert rows["panda"][2:6] == ["9", "9", "9", "7"]
    assert "paper" in rows
    assert main(["robots", "--json"]) == 0
    listed = {a["name"]: a for a in json.loads(capsys.readouterr().out)}
    assert (listed["panda"]["nq"], listed["panda"]["dof_locked"]) == (9, 7)


def test_simulate_panda_with_locks_and_csv(tmp_path, capsys):
    """`simulate --robot panda --lock-fingers --trajectory FILE.csv` tracks the CSV reference for its length."""
    from pidrobust.model.trajectory import save_trajectory_csv

    robot = load_robot("panda", lock_fingers=True)
    t = np.linspace(0, 1.5, 16)
    q = reference_home(robot) + 0.2 * np.sin(np.pi * t / 1.5)[:, None] * np.linspace(1, 0.4, 7)
    path = save_trajectory_csv(tmp_path / "ref.csv", t, q, robot.joint_names)
    code = main(["simulate", "--robot", "panda", "--lock-fingers", "--trajectory", str(path), "--dt", "5e-4", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == 0
    assert out["settings"]["duration"] == 1.5
    assert out["joint_names"] == robot.joint_names
    assert out["settings"]["trajectory"]["type"] == "cubic_spline"
    assert max(out["metrics"]["max_abs_error"]) < 1e-2
    code = main(
        ["simulate", "--robot", "panda", "--lock", "panda_finger_joint1=0.01,panda_finger_joint2=0.01"]
        + ["--duration", "0.2", "--dt", "5e-4"]
    )
    assert code == 0
    assert "stable up to" in capsys.readouterr().out


def test_arm_option_errors(capsys):
    """A bad --lock, --auto-gains on a model-based controller and a bad --friction typical name the problem."""
    assert main(["simulate", "--robot", "panda", "--lock", "panda_finger_joint1"]) == 2
    assert "JOINT=VALUE" in capsys.readouterr().err
    assert main(["simulate", "--robot", "ur5", "--lock", "elbow=0"]) == 2
    assert "no such joint" in capsys.readouterr().err
    assert main(["simulate", "--robot", "ur5", "--controller", "computed-torque", "--auto-gains"]) == 2
    assert "--auto-gains designs robust-pid gains" in capsys.readouterr().err
    assert main(["simulate", "--robot", "ur5", "--friction", "typical:stiction=1"]) == 2
    assert "typical[:coulomb=FRACTION,viscous=FRACTION]" in capsys.readouterr().err


def test_fast_csv_reference_is_warned_about(tmp_path, capsys):
    """A CSV reference beyond the velocity limit runs, with a warning naming the joint."""
    from pidrobust.model.trajectory import save_trajectory_csv

    robot = load_robot("ur5")
    home = reference_home(robot)
    q = np.vstack([home, home + np.r_[1.5, 0, 0, 0, 0, 0]])
    path = save_trajectory_csv(tmp_path / "fast.csv", [0.0, 0.5], q, robot.joint_names)
    assert main(["simulate", "--robot", "ur5", "--trajectory", str(path), "--dt", "5e-4", "--json"]) == 0
    err = capsys.readouterr().err
    assert "warning" in err and "'shoulder_pan_joint' peaks at 1.43 x its velocity limit" in err


def test_typical_friction_needs_effort_limits():
    """Friction scaled from effort limits refuses a URDF without them, naming the joints."""
    with pytest.raises(ParameterError, match=r"joints \['joint1', 'joint2'\] have no effort limit"):
        typical_friction(load_robot("double_pendulum"))
    f = typical_friction(load_robot("ur5"))
    np.testing.assert_allclose(f.coulomb, 0.02 * np.array([150, 150, 150, 28, 28, 28.0]))


def test_paper_arm_unchanged_by_arm_options(capsys):
    """The paper arm keeps the paper's gains and Eq. 9 unless --auto-gains is asked for."""
    assert main(["simulate", "--robot", "paper", "--duration", "0.5", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["design"] is None and out["settings"]["controller"]["gamma"] == 0.0275
    assert out["settings"]["trajectory"]["type"] == "sum_of_sines"
    assert main(["simulate", "--robot", "paper", "--duration", "0.5", "--auto-gains", "--dt", "1e-3", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["design"]["control_period"] == 1e-3


def test_reduced_model_keeps_pinocchio_consistency(panda):
    """The locked model's ABA inverts its RNEA (a consistent Pinocchio model)."""
    locked = arms.lock_fingers(panda)
    data = locked.model.createData()
    q = reference_home(locked)
    tau = np.linspace(-3, 3, 7)
    a = pin.aba(locked.model, data, q, np.zeros(7), tau)
    np.testing.assert_allclose(pin.rnea(locked.model, data, q, np.zeros(7), a), tau, atol=1e-9)

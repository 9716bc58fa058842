"""Model uncertainty: payload and mass-scale copies against Pinocchio's inertia algebra and the paper's closed forms."""

import numpy as np
import pinocchio as pin
import pytest

from pidrobust import DimensionError, ParameterError, load_robot
from pidrobust.control.laws import make_controller
from pidrobust.sim.simulate import Scenario, simulate
from pidrobust.studies import paper

PAYLOAD_INERTIA = np.array([[0.03, 0.001, 0.0], [0.001, 0.025, 0.002], [0.0, 0.002, 0.02]])  # physical: PD, triangle OK


def _states(rng, n=20):
    for _ in range(n):
        yield rng.uniform(-np.pi, np.pi, 2), rng.uniform(-2, 2, 2)


def _body(robot, link):
    return robot.model.inertias[robot.model.frames[robot.frame_id(link)].parentJoint]


# ---------------------------------------------------------------- the paper's Case 3
def test_case3_choice_is_written_in_paper_module():
    """paper.py states Case 3's change: link2's body, +10 % of its mass (mass and rotational inertia scaled)."""
    assert (paper.PAYLOAD_LINK, paper.PAYLOAD_FRACTION) == ("link2", 0.10)
    assert "link 2" in paper.perturbed_plant.__doc__ and "mass and inertia" in paper.perturbed_plant.__doc__


def test_case3_plant_scales_link2_body_only(paper_robot):
    """The Case 3 plant has link 2's mass 1.26 -> 1.386 kg and inertia x 1.1, same centre of mass, other bodies unchanged."""
    plant = paper.perturbed_plant(paper_robot)
    before, after = _body(paper_robot, "link2"), _body(plant, "link2")
    assert before.mass == pytest.approx(1.26, abs=1e-12) and after.mass == pytest.approx(1.386, abs=1e-12)
    np.testing.assert_array_equal(after.lever, before.lever)
    np.testing.assert_allclose(after.inertia, 1.1 * before.inertia, rtol=1e-14)
    for j in range(paper_robot.model.njoints):
        if j != paper_robot.model.frames[paper_robot.frame_id("link2")].parentJoint:
            assert plant.model.inertias[j] == paper_robot.model.inertias[j]


def test_case3_plant_dynamics_follow_the_closed_form(paper_robot, rng):
    """Case 3 (m2 +10 %): G2 and V scale by 1.1 and M, G1 gain 10 % of link 2's closed-form share; the nominal is unchanged."""
    plant = paper.perturbed_plant(paper_robot)
    m2, l1, lc2, g = 1.26, 17 / 21, 0.5, paper.GRAVITY
    for q, v in _states(rng):
        c2, s1, s12 = np.cos(q[1]), np.sin(q[0]), np.sin(q[0] + q[1])
        link2_share = np.array(
            [[0.48 + m2 * l1**2 + 2 * m2 * l1 * lc2 * c2, 0.48 + m2 * l1 * lc2 * c2], [0.48 + m2 * l1 * lc2 * c2, 0.48]]
        )
        np.testing.assert_allclose(plant.mass_matrix(q), paper.mass_matrix(q) + 0.1 * link2_share, atol=1e-12)
        G, G0 = plant.gravity(q), paper.gravity(q)
        assert G[1] == pytest.approx(1.1 * G0[1], rel=1e-12, abs=1e-12)
        assert G[0] == pytest.approx(G0[0] + 0.1 * g * (m2 * l1 * s1 + m2 * lc2 * s12), rel=1e-12, abs=1e-12)
        np.testing.assert_allclose(plant.coriolis_matrix(q, v), 1.1 * paper.coriolis_matrix(q, v), atol=1e-12)
        np.testing.assert_allclose(paper_robot.mass_matrix(q), paper.mass_matrix(q), atol=1e-12)


def test_mass_scale_of_every_body_scales_m_and_g(paper_robot, rng):
    """with_mass_scale(2) on all bodies doubles M(q) and G(q)."""
    heavy = paper_robot.with_mass_scale(2.0)
    for q, _ in _states(rng, 5):
        np.testing.assert_allclose(heavy.mass_matrix(q), 2 * paper_robot.mass_matrix(q), rtol=1e-13)
        np.testing.assert_allclose(heavy.gravity(q), 2 * paper_robot.gravity(q), rtol=1e-13, atol=1e-12)


# ---------------------------------------------------------------- payloads
def _with_fixed_payload_link(robot, link, mass, com, inertia):
    """The robot's URDF with the payload written as an extra link fixed to ``link`` (Pinocchio merges it)."""
    xyz = " ".join(repr(float(x)) for x in com)
    (ixx, ixy, ixz), (_, iyy, iyz), (_, _, izz) = np.asarray(inertia, dtype=float).tolist()
    extra = (
        f'<joint name="payload_joint" type="fixed"><parent link="{link}"/><child link="payload"/></joint>'
        f'<link name="payload"><inertial><origin xyz="{xyz}"/><mass value="{mass!r}"/>'
        f'<inertia ixx="{ixx!r}" ixy="{ixy!r}" ixz="{ixz!r}" iyy="{iyy!r}" iyz="{iyz!r}" izz="{izz!r}"/>'
        "</inertial></link></robot>"
    )
    text = robot.description.urdf_xml.replace("</robot>", extra)
    merged = load_robot(text)
    merged.model.gravity = robot.model.gravity
    return merged


@pytest.mark.parametrize("link", ["link2", "tool", "link1"])
def test_payload_equals_a_fixed_link_in_the_urdf(paper_robot, rng, link):
    """with_payload(link, m, com, I) gives the M, C and G of the URDF with that payload as a fixed child link."""
    mass, com = 0.7, np.array([0.05, -0.02, -0.3])
    plant = paper_robot.with_payload(link, mass, com=com, inertia=PAYLOAD_INERTIA)
    reference = _with_fixed_payload_link(paper_robot, link, mass, com, PAYLOAD_INERTIA)
    changed = False
    for q, v in _states(rng):
        np.testing.assert_allclose(plant.mass_matrix(q), reference.mass_matrix(q), atol=1e-12)
        np.testing.assert_allclose(plant.gravity(q), reference.gravity(q), atol=1e-11)
        np.testing.assert_allclose(plant.coriolis_matrix(q, v), reference.coriolis_matrix(q, v), atol=1e-11)
        changed |= not np.allclose(plant.mass_matrix(q), paper_robot.mass_matrix(q))
    assert changed


def test_point_mass_payload_adds_m_jt_j_and_its_weight(paper_robot, rng):
    """A point mass m at p on link2 adds m Jp^T Jp to M and -m Jp^T g to G (Jp by finite differences of p(q))."""
    mass, com = 2.0, np.array([0.1, 0.0, -0.8])
    plant = paper_robot.with_payload("link2", mass, com=com)
    model, data = paper_robot.model.copy(), paper_robot.model.createData()
    fid = model.getFrameId("link2")

    def point(q):
        pin.framesForwardKinematics(model, data, q)
        return data.oMf[fid].act(com)

    g = paper_robot.gravity_vector
    h = 1e-6
    for q, _ in _states(rng, 10):
        J = np.column_stack([(point(q + h * e) - point(q - h * e)) / (2 * h) for e in np.eye(2)])
        np.testing.assert_allclose(plant.mass_matrix(q) - paper_robot.mass_matrix(q), mass * J.T @ J, atol=1e-8)
        np.testing.assert_allclose(plant.gravity(q) - paper_robot.gravity(q), -mass * J.T @ g, atol=1e-7)


def test_copies_leave_the_original_and_own_their_data(paper_robot):
    """Payload and mass-scale copies leave the original robot unchanged and never share Model or Data with it."""
    before = [Y.copy() for Y in paper_robot.model.inertias]
    for plant in (paper_robot.with_payload("link2", 1.0), paper_robot.with_mass_scale(1.1, ["link2"])):
        assert plant.model is not paper_robot.model and plant.data is not paper_robot.data
    assert all(a == b for a, b in zip(before, paper_robot.model.inertias, strict=True))


def test_model_based_controller_keeps_its_nominal_model(paper_robot, paper_reference):
    """Computed torque keeps the nominal model when the plant changes: exact on the nominal plant, not on the Case 3 plant."""

    def error(plant):
        ct = make_controller("computed-torque", nominal=paper_robot.copy())
        res = simulate(Scenario(plant, ct, paper_reference, duration=1.0, log_every=10))
        return np.abs(res.error).max()

    exact, perturbed = error(paper_robot), error(paper.perturbed_plant(paper_robot))
    assert exact < 2e-5 and perturbed > 10 * exact


# ---------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    "call, error, pattern",
    [
        (lambda r: r.with_payload("link2", 0.0), ParameterError, "payload mass must be finite and non-zero"),
        (lambda r: r.with_payload("link2", np.nan), ParameterError, "payload mass"),
        (lambda r: r.with_payload("link2", 1.0, com=(0, 0)), DimensionError, "payload com"),
        (lambda r: r.with_payload("link2", 1.0, com=(0, 0, np.inf)), ParameterError, "payload com"),
        (lambda r: r.with_payload("link2", 1.0, inertia=np.eye(2)), DimensionError, "payload inertia"),
        (lambda r: r.with_payload("link2", -2.0), ParameterError, "leaves a body with mass"),
        (lambda r: r.with_payload("gripper", 1.0), ParameterError, "no link or frame 'gripper'.*link2"),
        (lambda r: r.with_mass_scale(0.0), ParameterError, "mass scale must be > 0"),
        (lambda r: r.with_mass_scale(np.inf), ParameterError, "mass scale"),
        (lambda r: r.with_mass_scale(1.1, links=["arm"]), ParameterError, "no link or frame 'arm'"),
    ],
    ids=lambda x: None,
)
def test_bad_payload_is_clear(paper_robot, call, error, pattern):
    """An invalid payload or mass scale raises ParameterError / DimensionError naming what is wrong."""
    with pytest.raises(error, match=pattern):
        call(paper_robot)


def test_flange_payload_on_so100_with_its_gripper_locked():
    """SO-100 with the jaw locked has a link and a fixed joint named 'gripper': the payload goes on the link
    (chosen by frame type), through the API and the --payload spec, instead of Pinocchio's "Several frames"."""
    import pinocchio as pin

    from pidrobust.io.spec_text import apply_payload
    from pidrobust.model.arms import with_flange_payload

    robot = load_robot("so100", lock_fingers=True)
    assert [f.type for f in robot.model.frames if f.name == "gripper"].count(pin.FrameType.BODY) == 1
    assert robot.model.frames[robot.frame_id("gripper")].type == pin.FrameType.BODY
    loaded = with_flange_payload(robot, 0.2)
    assert loaded.model.inertias[loaded.model.frames[loaded.frame_id("gripper")].parentJoint].mass == pytest.approx(
        robot.model.inertias[robot.model.frames[robot.frame_id("gripper")].parentJoint].mass + 0.2
    )
    spec = apply_payload(robot, "flange:0.2")
    np.testing.assert_allclose(spec.mass_matrix(robot.q_home), loaded.mass_matrix(robot.q_home))


def test_payload_on_an_unknown_link_names_the_link_not_the_syntax(paper_robot):
    """A well-formed payload spec on a missing link says the link is unknown (the syntax hint is for bad syntax)."""
    from pidrobust.io.spec_text import apply_payload

    with pytest.raises(ParameterError, match="no link or frame 'nope'"):
        apply_payload(paper_robot, "nope:1")

"""Foundation: the paper URDF against the paper's closed forms, dynamics identities, copies, bad input."""

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import pidrobust
from pidrobust import RobotLoadError
from pidrobust.model.loader import bundled_urdf_path
from pidrobust.studies import paper


def _random_states(robot, rng, n):
    lo = np.maximum(robot.lower_position_limit, -np.pi)
    hi = np.minimum(robot.upper_position_limit, np.pi)
    for _ in range(n):
        yield rng.uniform(lo, hi), rng.uniform(-3, 3, robot.nv)


def test_paper_urdf_matches_closed_form(paper_robot, rng):
    """Pinocchio's M, C, C v and G of the paper URDF equal the paper's closed forms to 1e-9."""
    worst = 0.0
    for q, v in _random_states(paper_robot, rng, 200):
        C = paper_robot.coriolis_matrix(q, v)
        diffs = [
            paper_robot.mass_matrix(q) - paper.mass_matrix(q),
            C - paper.coriolis_matrix(q, v),
            C @ v - paper.coriolis_matrix(q, v) @ v,
            paper_robot.gravity(q) - paper.gravity(q),
            paper_robot.nonlinear_effects(q, v) - (paper.coriolis_matrix(q, v) @ v + paper.gravity(q)),
        ]
        worst = max(worst, *(np.abs(d).max() for d in diffs))
    assert worst < 1e-9


def test_paper_constants_round_with_g_9_8():
    """The paper's G coefficients are m*l products times g = 9.8."""
    assert paper.GRAVITY == 9.8
    np.testing.assert_allclose(paper.gravity(np.array([np.pi / 2, 0.0])), [(7.6 + 0.63) * 9.8, 0.63 * 9.8])


def test_closed_form_batches():
    """The closed forms accept a leading batch axis and agree with the single evaluation."""
    q = np.random.default_rng(0).normal(size=(5, 2))
    v = np.random.default_rng(1).normal(size=(5, 2))
    for i in range(5):
        np.testing.assert_array_equal(paper.mass_matrix(q)[i], paper.mass_matrix(q[i]))
        np.testing.assert_array_equal(paper.coriolis_matrix(q, v)[i], paper.coriolis_matrix(q[i], v[i]))
        np.testing.assert_array_equal(paper.gravity(q)[i], paper.gravity(q[i]))


def test_paper_urdf_bodies_are_physical():
    """Every body of the paper URDF has mass > 0 and a PD inertia obeying the triangle inequality."""
    model = pin.buildModelFromUrdf(str(bundled_urdf_path("paper_two_link.urdf")), mimic=True)
    for Y in list(model.inertias)[1:]:
        assert Y.mass > 0
        e = np.sort(np.linalg.eigvalsh(Y.inertia))
        assert e[0] > 0 and e[0] + e[1] >= e[2]


@pytest.mark.parametrize("name", ["paper", "ur5", "panda"])
def test_dynamics_identities(name, rng, request):
    """M is SPD, Mdot - 2C is skew (finite differences), and RNEA(ABA(tau)) == tau."""
    robot = {"paper": "paper_robot", "ur5": "ur5", "panda": "panda"}[name]
    robot = request.getfixturevalue(robot)
    for q, v in _random_states(robot, rng, 10):
        M = robot.mass_matrix(q)
        np.testing.assert_allclose(M, M.T, atol=1e-12)
        assert np.linalg.eigvalsh(M)[0] > 0
        h = 1e-6
        Mdot = (robot.mass_matrix(robot.integrate(q, v, h)) - robot.mass_matrix(robot.integrate(q, v, -h))) / (2 * h)
        S = Mdot - 2 * robot.coriolis_matrix(q, v)
        np.testing.assert_allclose(S, -S.T, atol=1e-6 * max(1.0, np.abs(M).max()))
        tau = rng.normal(scale=10, size=robot.nv)
        a = robot.forward_dynamics(q, v, tau)
        np.testing.assert_allclose(robot.inverse_dynamics(q, v, a), tau, atol=1e-8)


def test_paper_mass_matrix_min_eigenvalue(paper_robot):
    """lambda_min of the paper's M is about 0.447 (at q2 = 0)."""
    lam = min(np.linalg.eigvalsh(paper.mass_matrix(np.array([0.0, q2])))[0] for q2 in np.linspace(-np.pi, np.pi, 721))
    assert abs(lam - 0.447) < 1e-3


def test_payload_copy_equals_pinocchio_inertia_addition(paper_robot):
    """with_payload adds exactly Pinocchio's spatial inertia, leaving the original untouched."""
    com = np.array([0.01, 0.0, -0.9])
    I = np.diag([0.01, 0.02, 0.03])
    loaded = paper_robot.with_payload("link2", 0.5, com=com, inertia=I)
    model = pin.Model(paper_robot.model)
    frame = model.frames[model.getFrameId("link2")]
    model.inertias[frame.parentJoint] += frame.placement.act(pin.Inertia(0.5, com, I))
    data = model.createData()
    q = np.array([0.4, -1.1])
    expected = pin.crba(model, data, q)
    expected = np.triu(expected) + np.triu(expected, 1).T
    np.testing.assert_allclose(loaded.mass_matrix(q), expected, atol=1e-12)
    np.testing.assert_allclose(loaded.gravity(q), pin.computeGeneralizedGravity(model, data, q), atol=1e-12)
    np.testing.assert_allclose(paper_robot.mass_matrix(q), paper.mass_matrix(q), atol=1e-9)
    assert loaded.data is not paper_robot.data


def test_mass_scale_copy(paper_robot):
    """Scaling link 2 by 1.1 scales its mass and inertia, nothing else."""
    scaled = paper_robot.with_mass_scale(1.1, links=["link2"])
    j = paper_robot.model.frames[paper_robot.frame_id("link2")].parentJoint
    assert scaled.model.inertias[j].mass == pytest.approx(1.1 * 1.26)
    q = np.array([0.3, 0.2])
    # G2 = m2 lc2 g sin(q1 + q2) scales by exactly 1.1
    assert scaled.gravity(q)[1] == pytest.approx(1.1 * paper.gravity(q)[1])


def test_load_from_text_and_path_agree(paper_robot, tmp_path):
    """Loading the same URDF from text, from a path, and as 'paper' gives the same dynamics."""
    text = bundled_urdf_path("paper_two_link.urdf").read_text()
    from_text = pidrobust.load_robot(text, gravity=9.8)
    path = tmp_path / "arm.urdf"
    path.write_text(text)
    from_path = pidrobust.load_robot(path, gravity=9.8)
    q = np.array([0.2, 0.7])
    for r in (from_text, from_path):
        np.testing.assert_allclose(r.mass_matrix(q), paper_robot.mass_matrix(q), atol=1e-14)
        np.testing.assert_allclose(r.gravity(q), paper_robot.gravity(q), atol=1e-14)


def test_bundled_urdf_is_in_package_data():
    """The wheel carries the URDF (hatch force-include), so non-editable installs find it."""
    assert bundled_urdf_path("paper_two_link.urdf").is_file()
    pyproject = (Path(__file__).resolve().parents[2] / "pyproject.toml").read_text()
    assert '"urdf" = "pidrobust/urdf"' in pyproject


def test_dimension_errors(paper_robot):
    """Wrong shapes raise DimensionError naming the argument."""
    with pytest.raises(pidrobust.DimensionError, match="q must have shape"):
        paper_robot.mass_matrix(np.zeros(3))
    with pytest.raises(pidrobust.DimensionError, match="tau must have shape"):
        paper_robot.forward_dynamics(np.zeros(2), np.zeros(2), np.zeros(1))


# ----------------------------------------------------------------------------- bad input
def _paper_text():
    return bundled_urdf_path("paper_two_link.urdf").read_text()


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ('<mass value="1.26"/>', '<mass value="-1.26"/>', r"link 'link2'.*mass -1.26 kg is not positive"),
        ('<mass value="1.26"/>', '<mass value="0"/>', r"link 'link2'.*mass 0 kg is not positive"),
        ('<mass value="1.26"/>', '<mass value="nan"/>', r"link 'link2'.*not finite"),
        ('<mass value="1.26"/>', '<mass value="abc"/>', r"link 'link2'.*'abc' is not a number"),
        ('iyy="0.165"', 'iyy="-0.165"', r"link 'link2'.*not positive definite"),
        ('ixx="0.165" ixy="0"', 'ixx="0.001" ixy="0"', r"link 'link2'.*triangle inequality"),
    ],
)
def test_bad_link_raises(old, new, message):
    """Each physically invalid link is named in a RobotLoadError."""
    text = _paper_text()
    assert old in text
    with pytest.raises(RobotLoadError, match=message):
        pidrobust.load_robot(text.replace(old, new, 1))


def test_zero_axis_raises():
    """A zero joint axis is named in a RobotLoadError."""
    text = _paper_text().replace('<axis xyz="0 1 0"/>', '<axis xyz="0 0 0"/>', 1)
    with pytest.raises(RobotLoadError, match=r"joint 'joint1'.*axis.*zero"):
        pidrobust.load_robot(text)


def test_missing_file_raises(tmp_path):
    """A missing URDF path says the file does not exist."""
    with pytest.raises(RobotLoadError, match="does not exist"):
        pidrobust.load_robot(tmp_path / "nope.urdf")


def test_malformed_xml_raises(tmp_path):
    """Truncated XML is reported as malformed, with the file name."""
    path = tmp_path / "broken.urdf"
    path.write_text(_paper_text()[:500])
    with pytest.raises(RobotLoadError, match=r"broken.urdf: malformed XML"):
        pidrobust.load_robot(path)


def test_not_a_urdf_raises():
    """XML whose root is not <robot> is refused."""
    with pytest.raises(RobotLoadError, match="expected <robot>"):
        pidrobust.load_robot("<sdf></sdf>")


def test_unknown_name_lists_valid_names():
    """An unknown robot name lists the valid names."""
    with pytest.raises(RobotLoadError, match=r"unknown robot 'ur55'.*panda.*ur5"):
        pidrobust.load_robot("ur55")


def test_pinocchio_failure_is_surfaced():
    """A structural URDF error that only Pinocchio detects carries Pinocchio's reason."""
    text = _paper_text().replace(
        '<parent link="link1"/>\n    <child link="link2"/>', '<parent link="nolink"/>\n    <child link="link2"/>'
    )
    with pytest.raises(RobotLoadError, match="Pinocchio could not build a model"):
        pidrobust.load_robot(text)


def test_prismatic_mimic_joints_are_independent_by_default(panda):
    """Panda's prismatic finger mimic becomes an independent joint (Pinocchio's Coriolis is wrong otherwise)."""
    assert not panda.has_mimic and panda.nv == 9


def test_fingerprint_is_equal_for_copies_and_changes_with_what_the_dynamics_read(ur5):
    """Copies share a fingerprint; an inertia, a joint placement, the armature or gravity changed in place each change it."""
    import pinocchio as pin

    base = ur5.fingerprint()
    assert ur5.copy().fingerprint() == base and len(base) == 32
    changes = [
        lambda m: m.inertias.__setitem__(
            2, pin.Inertia(m.inertias[2].mass * 1.01, m.inertias[2].lever, m.inertias[2].inertia)
        ),
        lambda m: m.jointPlacements.__setitem__(
            3, pin.SE3(m.jointPlacements[3].rotation, m.jointPlacements[3].translation + 1e-9)
        ),
        lambda m: m.armature.__setitem__(0, 1e-6),
        lambda m: setattr(m, "gravity", pin.Motion(np.array([0, 0, -9.8, 0, 0, 0]))),
    ]
    seen = {base}
    for change in changes:
        robot = ur5.copy()
        change(robot.model)
        seen.add(robot.fingerprint())
    assert len(seen) == len(changes) + 1

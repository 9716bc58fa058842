"""Any URDF arm: the example-robot-data arms that can be simulated, loading them ready for
joint-space tracking, gripper locking, flange payloads and a typical friction.

:func:`load_arm` is :func:`pidrobust.load_robot` plus what a tracking study of an arm needs:

- continuous joints (stored by Pinocchio as cos/sin, nq > nv) become unbounded revolute joints,
  so that ``q`` is a vector of angles and ``e = q_ref - q`` is meaningful (Kinova, Bravo 7);
- a home configuration: the loader's reference posture, or a curated one where the loader gives
  none (the UR family's all-zero posture is the outstretched arm; Panda's collision variant is
  outside its joint-4 limits at zero);
- joints locked at a value (Pinocchio's reduced model), e.g. grippers with ``lock_grippers``;
- a check that every controlled joint moves some mass (a massless finger makes M(q) singular).

Which arms are listed (:data:`EXAMPLE_ROBOT_ARMS`) was decided by loading every
example-robot-data robot (5.0.0): the fixed-base serial manipulators, with so100 / so101
(marked free-flyer by their loaders but desk arms) and without the vehicle- or drone-mounted
arms (bluevolta / falcon Bravo 7, borinot, hextilt), the legged, humanoid, mobile and dual-arm
robots (tree-shaped), the hands, and ``finger_edu``, whose URDF fails the physics checks (a
link inertia with a zero principal moment). Panda and Bravo 7 with gripper are serial once their
fingers are locked.
"""

from __future__ import annotations

import os
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np
import pinocchio as pin

from .exceptions import ParameterError, RobotLoadError
from .friction import ViscousCoulomb
from .robot import PAPER_GRAVITY, Robot, load_robot

_UR_HOME = (0.0, -np.pi / 2, np.pi / 2, -np.pi / 2, -np.pi / 2, 0.0)
_PANDA_HOME = (0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4, 0.0, 0.0)


@dataclass(frozen=True)
class ArmEntry:
    """A registered example-robot-data arm.

    Attributes:
        flange: the link (frame) where a payload is mounted.
        home: a curated home [rad], shape (nq of the loaded model, angles for continuous
            joints), used instead of the loader's posture; None keeps the loader's.
        note: what a user should know about it.
    """

    flange: str
    home: tuple[float, ...] | None = None
    note: str = ""


_UR_NOTE = "home [0, -pi/2, pi/2, -pi/2, -pi/2, 0] (the loader's zero posture is the outstretched arm)"

#: example-robot-data names that :func:`load_arm` turns into simulable fixed-base serial arms.
EXAMPLE_ROBOT_ARMS: dict[str, ArmEntry] = {
    "ur3": ArmEntry(
        "tool0", _UR_HOME, "example-robot-data 5.0 maps 'ur3' to its UR5 loader: this is a UR5; " + _UR_NOTE
    ),
    "ur3_limited": ArmEntry("tool0", _UR_HOME, _UR_NOTE),
    "ur3_gripper": ArmEntry("tool0", _UR_HOME, "its URDF carries UR10 effort limits (330 N m); " + _UR_NOTE),
    "ur5": ArmEntry("tool0", _UR_HOME, _UR_NOTE),
    "ur5_limited": ArmEntry("tool0", _UR_HOME, _UR_NOTE),
    "ur5_gripper": ArmEntry("tool0", _UR_HOME, _UR_NOTE),
    "ur10": ArmEntry("tool0", _UR_HOME, _UR_NOTE),
    "ur10_limited": ArmEntry("tool0", _UR_HOME, _UR_NOTE),
    "panda": ArmEntry("panda_link8", None, "two prismatic fingers (tree): --lock-fingers makes it a 7-joint chain"),
    "panda_collision": ArmEntry(
        "panda_link8", _PANDA_HOME, "Panda's home (zero is outside joint 4's limits); fingers as for panda"
    ),
    "z1": ArmEntry("link06", None, "last joint is the gripper (--lock-fingers)"),
    "xarm7": ArmEntry("link_eef"),
    "kinova": ArmEntry("j2s6s200_link_6", None, "3 continuous joints, simulated as unbounded revolute joints"),
    "talos_arm": ArmEntry("arm_left_7_link", None, "last joint is the gripper (--lock-fingers)"),
    "so100": ArmEntry("gripper", None, "loader marks it free-flyer; fixed base here; last joint is the jaw"),
    "so101": ArmEntry("gripper_link", None, "loader marks it free-flyer; fixed base here; last joint is the jaw"),
    "bravo7_no_ee": ArmEntry(
        "force_torque_sensor", None, "3 continuous joints (unbounded revolute); no effort limit on them"
    ),
    "bravo7_gripper": ArmEntry(
        "force_torque_sensor", None, "massless fingers: needs --lock-fingers; continuous joints as bravo7_no_ee"
    ),
    "asr_twodof": ArmEntry("Tip", None, "planar 2-joint arm"),
    "double_pendulum": ArmEntry("link2", None, "no effort or velocity limits in its URDF"),
    "double_pendulum_simple": ArmEntry("link2", None, "no effort or velocity limits in its URDF"),
    "double_pendulum_continuous": ArmEntry("link2", None, "continuous joints (unbounded revolute); no limits"),
}

#: Joint names that :func:`gripper_joints` treats as fingers / grippers (case-insensitive).
GRIPPER_PATTERN = re.compile(r"finger|gripper|jaw", re.IGNORECASE)


# ---------------------------------------------------------------------------------- loading
def _angles(model: pin.Model, q: np.ndarray) -> list[float]:
    """Per joint: its value, or the angle of a continuous joint's (cos, sin)."""
    out = []
    for j in range(1, model.njoints):
        joint = model.joints[j]
        if joint.nq == 1:
            out.append(float(q[joint.idx_q]))
        elif joint.nq == 2 and joint.nv == 1:
            c, s = q[joint.idx_q : joint.idx_q + 2]
            out.append(float(np.arctan2(s, c)))
        elif joint.nq:
            raise RobotLoadError(f"joint {model.names[j]!r} ({joint.shortname()}) is not a 1-DoF joint")
    return out


def _unwrap_continuous(robot: Robot) -> Robot:
    """The same robot with its continuous joints as revolute joints without position limits."""
    model = robot.model
    continuous = [
        model.names[j]
        for j in range(1, model.njoints)
        if model.joints[j].nq == 2
        and model.joints[j].nv == 1
        and model.joints[j].shortname().startswith("JointModelRUB")
    ]
    if not continuous:
        return robot
    from .robot import _build_model

    root = ET.fromstring(robot.description.urdf_xml)
    for joint in root.iter("joint"):
        if joint.get("name") in continuous and joint.get("type") == "continuous":
            joint.set("type", "revolute")
            limit = joint.find("limit")
            if limit is None:
                limit = ET.SubElement(joint, "limit", effort="0", velocity="0")
            # URDF needs finite numbers; the model's limits are set to +-inf below
            limit.set("lower", "-1e9")
            limit.set("upper", "1e9")
    text = ET.tostring(root, encoding="unicode")
    new = _build_model(text, f"{robot.name} (continuous joints made revolute)", robot.has_mimic or None)
    for name in continuous:
        i = new.joints[new.getJointId(name)].idx_q
        new.lowerPositionLimit[i] = -np.inf
        new.upperPositionLimit[i] = np.inf
    new.gravity = robot.model.gravity
    q_home = np.array(_angles(model, np.asarray(robot.q_home)))
    desc = replace(robot.description, urdf_xml=text, urdf_path=None)
    return Robot(new, desc, q_home)


def is_serial_chain(robot: Robot) -> bool:
    """True when every joint's parent is the previous joint (one chain from the base)."""
    m = robot.model
    return all(m.parents[j] == j - 1 for j in range(1, m.njoints))


def gripper_joints(robot: Robot) -> list[str]:
    """Names of the joints that look like fingers or grippers (:data:`GRIPPER_PATTERN`)."""
    return [n for n in robot.joint_names if GRIPPER_PATTERN.search(n)]


def lock_grippers(robot: Robot, value: float | None = None) -> Robot:
    """``robot`` with its finger / gripper joints locked (Panda's fingers, z1's gripper, ...).

    Args:
        robot: the arm.
        value: the lock value [rad or m] of every gripper joint; default each joint's home value
            clipped into its limits (Panda: fingers closed, 0 m).

    Raises:
        ParameterError: the robot has no joint that looks like a gripper (the joints are listed).
    """
    names = gripper_joints(robot)
    if not names:
        raise ParameterError(
            f"robot {robot.name!r} has no finger or gripper joint (names matching {GRIPPER_PATTERN.pattern!r}); "
            f"its joints: {robot.joint_names}; lock joints by name instead"
        )
    return robot.with_locked_joints({n: _home_value(robot, n) if value is None else value for n in names})


def _home_value(robot: Robot, name: str) -> float:
    joint = robot.model.joints[robot.model.getJointId(name)]
    i = joint.idx_q
    lo, hi = robot.model.lowerPositionLimit[i], robot.model.upperPositionLimit[i]
    value = float(robot.q_home[i])
    return float(np.clip(value, lo, hi)) if hi > lo else value


def check_moving_mass(robot: Robot) -> None:
    """Raise when a controlled joint moves no mass (M(q) singular): a massless finger, say.

    Raises:
        RobotLoadError: naming the joints and suggesting to lock them.
    """
    from .trajectory import reference_home

    q = reference_home(robot, 0.0)
    M = robot.mass_matrix(q)
    diag = np.diag(M)
    scale = max(float(diag.max()), 1e-300)
    dead = [robot.joint_names[j] for j in np.flatnonzero(diag <= 1e-12 * scale)]
    if dead:
        raise RobotLoadError(
            f"robot {robot.name!r}: joints {dead} move no mass (their links have zero mass and inertia), so "
            f"M(q) is singular and the arm cannot be simulated; lock them (--lock {dead[0]}=0 or --lock-fingers, "
            "Robot.with_locked_joints) or give their links an <inertial>"
        )
    try:
        np.linalg.cholesky(M)
    except np.linalg.LinAlgError:
        raise RobotLoadError(f"robot {robot.name!r}: M(q) is not positive definite at its home configuration") from None


def load_arm(
    source: str | os.PathLike,
    *,
    lock: dict[str, float] | None = None,
    lock_fingers: bool = False,
    gravity: float | None = None,
    home=None,
) -> Robot:
    """Load an arm ready for joint-space tracking (see the module notes).

    Args:
        source: ``"paper"``, an example-robot-data name (:data:`EXAMPLE_ROBOT_ARMS` are the
            tested ones), a URDF path or URDF text, as for :func:`pidrobust.load_robot`.
        lock: joints to lock, name -> value [rad or m] (angles for continuous joints).
        lock_fingers: also lock the finger / gripper joints (:func:`lock_grippers`) at their home.
        gravity: gravity magnitude [m/s^2] (default 9.8 for the paper arm, 9.81 otherwise).
        home: a home configuration [rad] of the loaded (unwrapped, unlocked) model, shape (nq,).

    Returns:
        A :class:`~pidrobust.robot.Robot` with nq == nv.

    Raises:
        RobotLoadError: as :func:`pidrobust.load_robot`, plus a joint that moves no mass.
        ParameterError: an unknown joint to lock or a value outside its limits.
    """
    name = str(source)
    if name in EXAMPLE_ROBOT_ARMS:
        robot = load_robot(name)
        entry = EXAMPLE_ROBOT_ARMS[name]
        if gravity is not None:
            robot.model.gravity.linear = np.array([0.0, 0.0, -float(gravity)])
            robot.data = robot.model.createData()
    else:
        robot = load_robot(source, gravity=gravity)
        entry = None
    robot = _unwrap_continuous(robot)
    chosen = home if home is not None else (entry.home if entry is not None else None)
    if chosen is not None:
        chosen = np.array(chosen, dtype=float)
        if chosen.shape != (robot.nq,):
            raise ParameterError(f"home must have shape ({robot.nq},) for {robot.name!r}, got {chosen.shape}")
        robot.q_home = chosen
    locks: dict[str, float] = {}
    if lock_fingers:
        names = gripper_joints(robot)
        if not names:
            lock_grippers(robot)  # raises with the joint list
        locks.update({n: _home_value(robot, n) for n in names})
    locks.update(lock or {})
    if locks:
        robot = robot.with_locked_joints(locks)
    check_moving_mass(robot)
    return robot


# ---------------------------------------------------------------------------------- helpers
def flange_frame(robot: Robot) -> str:
    """The frame where a payload is mounted: the registered flange of a known arm, else the last
    frame attached to the last non-gripper joint of the chain (``tool0`` on a UR URDF)."""
    entry = EXAMPLE_ROBOT_ARMS.get(robot.name)
    if entry is not None and robot.model.existFrame(entry.flange):
        return entry.flange
    grippers = set(gripper_joints(robot))
    joints = [  # moving joints (mimic joints have nv = 0: the paper arm's rotor is not its tip)
        j
        for j in range(1, robot.model.njoints)
        if robot.model.joints[j].nv > 0 and robot.model.names[j] not in grippers
    ]
    last = max(joints) if joints else robot.model.njoints - 1
    frames = [f.name for f in robot.model.frames if f.parentJoint == last]
    return frames[-1] if frames else robot.end_effector_frame


def with_flange_payload(robot: Robot, mass: float, com=(0.0, 0.0, 0.0), inertia=None) -> Robot:
    """A copy with a payload [kg] at the flange (:func:`flange_frame`); com [m] in its frame."""
    return robot.with_payload(flange_frame(robot), mass, com=com, inertia=inertia)


def typical_friction(
    robot: Robot, coulomb: float = 0.02, viscous: float = 0.01, smoothing: float = 0.0
) -> ViscousCoulomb:
    """Viscous + Coulomb friction scaled to each joint's size by its URDF effort limit.

    CHOICE (URDFs rarely carry friction): ``Fc_j = coulomb * effort_j`` [N m] and
    ``Fv_j = viscous * effort_j`` [N m s/rad] with a unit of 1 s/rad. The defaults (2 %, 1 %)
    give UR5 Fc = 3 N m on the big joints and 0.56 N m on the wrists; Panda 1.74 and 0.24 N m
    (above the values identified for a real Panda, a conservative test).

    Raises:
        ParameterError: a joint without a positive effort limit (named): give Fv, Fc yourself.
    """
    effort = robot.effort_limit
    missing = [robot.joint_names[j] for j in np.flatnonzero(~(np.isfinite(effort) & (effort > 0)))]
    if missing:
        raise ParameterError(
            f"robot {robot.name!r}: joints {missing} have no effort limit to scale friction from; "
            "build ViscousCoulomb(viscous=..., coulomb=...) with your own values"
        )
    if coulomb < 0 or viscous < 0:
        raise ParameterError(f"coulomb and viscous fractions must be >= 0, got {coulomb!r} and {viscous!r}")
    return ViscousCoulomb(viscous=viscous * effort, coulomb=coulomb * effort, smoothing=smoothing)


# ---------------------------------------------------------------------------------- listing
@dataclass(frozen=True)
class ArmInfo:
    """One simulable arm, as ``pidrobust robots`` lists it.

    Attributes:
        name: what ``--robot`` takes; source: ``"bundled"`` or ``"example-robot-data"``.
        nq, nv: as Pinocchio loads the URDF (continuous joints count 2 in nq).
        dof: joints controlled after :func:`load_arm` (continuous joints unwrapped) and, with
            ``dof_locked``, after ``--lock-fingers``.
        serial: a single chain (after locking the fingers when it has them).
        effort_limits: the URDF gives a positive effort limit for every joint.
        flange: payload frame; note: remarks.
    """

    name: str
    source: str
    nq: int
    nv: int
    dof: int
    dof_locked: int
    serial: bool
    effort_limits: bool
    flange: str
    note: str

    def to_dict(self) -> dict:
        return dict(self.__dict__)


def _info(name: str, source: str, robot: Robot, flange: str, note: str) -> ArmInfo:
    unwrapped = _unwrap_continuous(robot)
    grippers = gripper_joints(unwrapped)
    locked = unwrapped.with_locked_joints({n: _home_value(unwrapped, n) for n in grippers}) if grippers else unwrapped
    effort = robot.effort_limit
    return ArmInfo(
        name=name,
        source=source,
        nq=robot.nq,
        nv=robot.nv,
        dof=unwrapped.nv,
        dof_locked=locked.nv,
        serial=is_serial_chain(locked),
        effort_limits=bool(np.all(np.isfinite(effort) & (effort > 0))),
        flange=flange,
        note=note,
    )


@lru_cache(maxsize=1)
def list_arms() -> tuple[ArmInfo, ...]:
    """The bundled paper arm and :data:`EXAMPLE_ROBOT_ARMS`, with their sizes (no mesh loaded)."""
    paper = load_robot("paper", gravity=PAPER_GRAVITY)
    out = [_info("paper", "bundled", paper, "link2", "the paper's 2-link arm (geared rotor as a mimic joint)")]
    for name, entry in EXAMPLE_ROBOT_ARMS.items():
        out.append(_info(name, "example-robot-data", load_robot(name), entry.flange, entry.note))
    return tuple(out)

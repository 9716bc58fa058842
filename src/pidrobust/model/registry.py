"""The registry of named arms: what ``load_robot(name)`` knows about each one.

An entry is data only: where the URDF comes from, the gravity and home posture to use, the
flange that carries a payload, which joints are fingers, the default parameters of the friction
models on that arm, a reference motion and preset gains where the arm has published ones. The
paper's two-link arm is one entry like the others (its values are those of the paper's
section IV); nothing in the toolkit tests a robot's *name*: a loaded ``Robot`` carries the entry
it came from (``robot.entry``), and a user's URDF carries none.

Which example-robot-data arms are listed was decided by loading every example-robot-data robot
(5.0.0): the fixed-base serial manipulators, with so100 / so101 (marked free-flyer by their
loaders but desk arms) and without the vehicle- or drone-mounted arms (bluevolta / falcon Bravo 7,
borinot, hextilt), the legged, humanoid, mobile and dual-arm robots (tree-shaped), the hands, and
``finger_edu``, whose URDF fails the physics checks (a link inertia with a zero principal moment).
Panda and Bravo 7 with gripper are serial once their fingers are locked.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

__all__ = ["ArmEntry", "GRIPPER_PATTERN", "PAPER_ARM", "REGISTRY", "entry_for"]

#: Joint names treated as fingers / grippers (case-insensitive).
GRIPPER_PATTERN = re.compile(r"finger|gripper|jaw", re.IGNORECASE)


@dataclass(frozen=True)
class ArmEntry:
    """A named arm.

    Attributes:
        key: the name ``load_robot`` takes.
        origin: ``"bundled"`` (a URDF shipped with pidrobust, file ``urdf``) or
            ``"example-robot-data"`` (the loader of that name).
        flange: the link (frame) where a payload is mounted.
        home: a curated home [rad], shape (nq of the loaded model, angles for continuous joints),
            used instead of the loader's posture; None keeps the loader's (or the neutral one).
        gravity: gravity magnitude [m/s^2] along -z; None keeps Pinocchio's 9.81.
        urdf: the bundled URDF file name (``origin == "bundled"``).
        note: what a user should know about it.
        friction: friction model name -> its default parameters on this arm (``--friction dahl``
            on the paper arm takes the paper's sigma0, sigma1, Fc); models not listed take the
            generic defaults (``static`` reads the URDF's ``<dynamics>``).
        reference: the arm's own reference motion, ``SumOfSines`` fields (amplitude, omega,
            phase [rad, rad/s, rad] of shape (K, nq), offset (nq,)); None: the generic default.
        gains: law name -> preset gains used instead of a designed set (the paper's Eq. 8 gains
            on the paper arm); laws not listed get designed gains.
        disturbance: a typical disturbance spec on this arm (studies' base value), or None.
        placeholder_limits: the arm's URDF writes ``lower = upper = 0`` for position limits it
            does not give (example-robot-data's double pendulums, whose effort and velocity are 0
            too): the loader reads them as none (unbounded). Without it equal limits hold a joint
            in place and `load_robot` refuses them (`pidrobust.model.loader.check_position_limits`).
    """

    key: str
    origin: str
    flange: str
    home: tuple[float, ...] | None = None
    gravity: float | None = None
    urdf: str | None = None
    note: str = ""
    friction: dict = field(default_factory=dict)
    reference: dict | None = None
    gains: dict = field(default_factory=dict)
    disturbance: str | None = None
    placeholder_limits: bool = False


_UR_HOME = (0.0, -math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, 0.0)
_PANDA_HOME = (0.0, -math.pi / 4, 0.0, -3 * math.pi / 4, 0.0, math.pi / 2, math.pi / 4, 0.0, 0.0)
_UR_NOTE = "home [0, -pi/2, pi/2, -pi/2, -pi/2, 0] (the loader's zero posture is the outstretched arm)"

#: The paper's two-link arm (section IV): g = 9.8 makes its constants round (74.48 = 7.6 * 9.8);
#: friction of section IV (Dahl sigma0 = diag(1, 1.2), sigma1 = diag(1, 1), Fc = diag(5, 1); the
#: paper gives no Fv for the static model: sigma1 is used); reference Eq. 9; gains of Case 1.
PAPER_ARM = ArmEntry(
    key="paper",
    origin="bundled",
    urdf="paper_two_link.urdf",
    flange="link2",
    gravity=9.8,
    note="the paper's 2-link arm (geared rotor as a mimic joint)",
    friction={
        "static": {"viscous": (1.0, 1.0), "coulomb": (5.0, 1.0)},
        "dahl": {"sigma0": (1.0, 1.2), "sigma1": (1.0, 1.0), "coulomb": (5.0, 1.0)},
    },
    reference={
        "amplitude": ((0.3, 0.5), (0.3, 0.5)),
        "omega": ((0.7, 0.9), (0.1, 0.1)),
        "phase": ((-math.pi / 2, -math.pi / 2), (-math.pi / 2, -math.pi / 2)),
        "offset": (0.7, 1.1),
    },
    gains={"robust-pid": {"kp": 100.0, "kv": 20.0, "gamma": 0.0275, "m_hat": 1.0}},
    disturbance="constant:-10,20",
)


def _erd(key: str, flange: str, home=None, note: str = "", **fields) -> ArmEntry:
    return ArmEntry(key=key, origin="example-robot-data", flange=flange, home=home, note=note, **fields)


_PENDULUM_NOTE = "its URDF writes 0 for every limit (lower = upper = effort = velocity = 0): read as no limits"


#: Every named arm: the bundled paper arm, then the example-robot-data arms.
REGISTRY: dict[str, ArmEntry] = {
    e.key: e
    for e in (
        PAPER_ARM,
        _erd(
            "ur3", "tool0", _UR_HOME, "example-robot-data 5.0 maps 'ur3' to its UR5 loader: this is a UR5; " + _UR_NOTE
        ),
        _erd("ur3_limited", "tool0", _UR_HOME, _UR_NOTE),
        _erd("ur3_gripper", "tool0", _UR_HOME, "its URDF carries UR10 effort limits (330 N m); " + _UR_NOTE),
        _erd("ur5", "tool0", _UR_HOME, _UR_NOTE),
        _erd("ur5_limited", "tool0", _UR_HOME, _UR_NOTE),
        _erd("ur5_gripper", "tool0", _UR_HOME, _UR_NOTE),
        _erd("ur10", "tool0", _UR_HOME, _UR_NOTE),
        _erd("ur10_limited", "tool0", _UR_HOME, _UR_NOTE),
        _erd("panda", "panda_link8", None, "two prismatic fingers (tree): --lock-fingers makes it a 7-joint chain"),
        _erd(
            "panda_collision",
            "panda_link8",
            _PANDA_HOME,
            "Panda's home (zero is outside joint 4's limits); fingers as for panda",
        ),
        _erd("z1", "link06", None, "last joint is the gripper (--lock-fingers)"),
        _erd("xarm7", "link_eef"),
        _erd("kinova", "j2s6s200_link_6", None, "3 continuous joints, simulated as unbounded revolute joints"),
        _erd("talos_arm", "arm_left_7_link", None, "last joint is the gripper (--lock-fingers)"),
        _erd("so100", "gripper", None, "loader marks it free-flyer; fixed base here; last joint is the jaw"),
        _erd("so101", "gripper_link", None, "loader marks it free-flyer; fixed base here; last joint is the jaw"),
        _erd(
            "bravo7_no_ee",
            "force_torque_sensor",
            None,
            "3 continuous joints (unbounded revolute); no effort limit on them",
        ),
        _erd(
            "bravo7_gripper",
            "force_torque_sensor",
            None,
            "massless fingers: needs --lock-fingers; continuous joints as bravo7_no_ee",
        ),
        _erd("asr_twodof", "Tip", None, "planar 2-joint arm"),
        _erd("double_pendulum", "link2", None, _PENDULUM_NOTE, placeholder_limits=True),
        _erd("double_pendulum_simple", "link2", None, _PENDULUM_NOTE, placeholder_limits=True),
        _erd("double_pendulum_continuous", "link2", None, "continuous joints (unbounded revolute); no limits"),
    )
}


def entry_for(name: str) -> ArmEntry | None:
    """The registry entry of a name, or None for a name the registry does not hold."""
    return REGISTRY.get(str(name))

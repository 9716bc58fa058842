"""Arm helpers on top of the loader: the flange, payloads at it, gripper locking, the listing
that ``pidrobust robots`` prints."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from pidrobust.model.loader import finger_joints, finger_locks, load_source, unwrap_continuous
from pidrobust.model.registry import REGISTRY
from pidrobust.model.robot import Robot

__all__ = ["ArmInfo", "flange_frame", "is_serial_chain", "list_arms", "lock_fingers", "with_flange_payload"]


def is_serial_chain(robot: Robot) -> bool:
    """True when every joint's parent is the previous joint (one chain from the base)."""
    m = robot.model
    return all(m.parents[j] == j - 1 for j in range(1, m.njoints))


def lock_fingers(robot: Robot, value: float | None = None) -> Robot:
    """``robot`` with its finger joints locked (`pidrobust.model.loader.finger_joints`: Panda's
    fingers, z1's gripper, ...), as ``load_robot(..., lock_fingers=True)`` loads it.

    Args:
        robot: the arm.
        value: the lock value [rad or m] of every finger joint; default each joint's home value
            clipped into its limits (Panda: fingers closed, 0 m).

    Raises:
        ParameterError: the robot has no finger joint (the joints are listed).
    """
    return robot.with_locked_joints(finger_locks(robot, value))


def lock_grippers(robot: Robot, value: float | None = None) -> Robot:
    """The former name of `lock_fingers` (deprecated, for one release)."""
    import warnings

    warnings.warn("lock_grippers is deprecated: use lock_fingers", DeprecationWarning, stacklevel=2)
    return lock_fingers(robot, value)


# ---------------------------------------------------------------------------------- helpers
def flange_frame(robot: Robot) -> str:
    """The frame where a payload is mounted: the registered flange of a known arm, else the last
    frame attached to the last non-gripper joint of the chain (``tool0`` on a UR URDF)."""
    entry = robot.entry
    if entry is not None and robot.model.existFrame(entry.flange):
        return entry.flange
    fingers = set(finger_joints(robot))
    joints = [  # moving joints (mimic joints have nv = 0: the paper arm's rotor is not its tip)
        j for j in range(1, robot.model.njoints) if robot.model.joints[j].nv > 0 and robot.model.names[j] not in fingers
    ]
    last = max(joints) if joints else robot.model.njoints - 1
    frames = [f.name for f in robot.model.frames if f.parentJoint == last]
    return frames[-1] if frames else robot.end_effector_frame


def with_flange_payload(robot: Robot, mass: float, com=(0.0, 0.0, 0.0), inertia=None) -> Robot:
    """A copy with a payload [kg] at the flange (`flange_frame`); com [m] in its frame."""
    return robot.with_payload(flange_frame(robot), mass, com=com, inertia=inertia)


# ---------------------------------------------------------------------------------- listing
@dataclass(frozen=True)
class ArmInfo:
    """One simulable arm, as ``pidrobust robots`` lists it.

    Attributes:
        name: what ``--robot`` takes; source: ``"bundled"`` or ``"example-robot-data"``.
        nq, nv: as Pinocchio loads the URDF (continuous joints count 2 in nq).
        dof: joints controlled after `load_robot` (continuous joints unwrapped) and, with
            ``dof_locked``, after ``--lock-fingers``.
        serial: a single chain (after locking the fingers when it has them).
        effort_limits: the URDF gives a positive effort limit for every joint.
        flange: payload frame; note: remarks.
        armature: the largest rotor inertia reflected at a joint [kg m^2] as loaded (from the
            arm's SRDF rotor data where its package has it; 0: the URDF's link inertia only).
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
    armature: float = 0.0

    def to_dict(self) -> dict:
        return dict(self.__dict__)


def _info(name: str, source: str, robot: Robot, flange: str, note: str) -> ArmInfo:
    unwrapped = unwrap_continuous(robot)
    locked = lock_fingers(unwrapped) if finger_joints(unwrapped) else unwrapped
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
        armature=float(np.max(robot.armature, initial=0.0)),
    )


@lru_cache(maxsize=1)
def list_arms() -> tuple[ArmInfo, ...]:
    """Every arm of the registry (`pidrobust.model.registry.REGISTRY`), with its sizes (no mesh loaded)."""
    return tuple(
        _info(key, entry.origin, load_source(key, entry, None), entry.flange, entry.note)
        for key, entry in REGISTRY.items()
    )

"""The one loader: ``load_robot(source)`` for a registry name, an example-robot-data name, a URDF
file or URDF text, ready for joint-space tracking (see `load_robot`).

The URDF is read through yourdfpy (`pidrobust.model.urdf`) and its physics checked before
Pinocchio sees the file (`pidrobust.model.urdf_check`);
Pinocchio's own parse errors are captured from stderr into the `RobotLoadError` message.
"""

from __future__ import annotations

import contextlib
import functools
import os
import re
import tempfile
from dataclasses import replace
from importlib import resources
from pathlib import Path

import numpy as np
import pinocchio as pin

from pidrobust._checks import per_joint, scalar
from pidrobust.exceptions import ParameterError, RobotLoadError
from pidrobust.model.registry import FINGER_PATTERN, REGISTRY, ArmEntry, entry_for
from pidrobust.model.robot import Description, Robot, mass_problem
from pidrobust.model.trajectory import reference_home
from pidrobust.model.urdf import honours_mimic_by_default, read_urdf, urdf_name, with_revolute_joints, write_urdf
from pidrobust.model.urdf_check import check_urdf_physics

__all__ = [
    "bundled_urdf_path",
    "check_moving_mass",
    "check_position_limits",
    "example_robot_names",
    "finger_locks",
    "finger_joints",
    "home_value",
    "load_robot",
    "load_rotor_parameters",
    "load_source",
    "unwrap_continuous",
]


def bundled_urdf_path(name: str) -> Path:
    """Path of a URDF bundled with pidrobust (works for editable and plain installs)."""
    packaged = resources.files("pidrobust") / "urdf" / name
    if packaged.is_file():
        return Path(str(packaged))
    in_repo = Path(__file__).resolve().parents[3] / "urdf" / name
    if in_repo.is_file():
        return in_repo
    raise RobotLoadError(f"bundled URDF {name!r} not found; reinstall pidrobust (pip install .)")


@contextlib.contextmanager
def _captured_stderr():
    """Capture what C++ code writes to file descriptor 2; yields a callable returning the text."""
    saved = os.dup(2)
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        os.dup2(tmp.fileno(), 2)
        text: list[str] = []
        try:
            yield lambda: "".join(text)
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            text.append(tmp.read().decode(errors="replace").strip())


def _build_model(urdf_xml: str, origin: str, mimic: bool | None) -> pin.Model:
    return _read_and_build(urdf_xml, origin, mimic)[0]


@functools.lru_cache(maxsize=64)
def _checked(urdf_xml: str, origin: str) -> tuple[str, bool]:
    """(robot name, mimic honoured by default) of URDF text read by yourdfpy and checked; cached, as
    yourdfpy takes ~5 ms for a UR5 and batches load the same arm many times (errors are not cached)."""
    urdf = read_urdf(urdf_xml, origin)
    check_urdf_physics(urdf)
    return urdf_name(urdf), honours_mimic_by_default(urdf)


def _read_and_build(urdf_xml: str, origin: str, mimic: bool | None) -> tuple[pin.Model, str]:
    """(Pinocchio model, robot name) of checked URDF text."""
    name, mimic_default = _checked(urdf_xml, origin)
    mimic = mimic_default if mimic is None else bool(mimic)
    reason = ""
    try:
        with _captured_stderr() as stderr_text:
            model = pin.buildModelFromXML(urdf_xml, mimic=mimic)
    except (ValueError, RuntimeError) as exc:
        reason = _one_reason(stderr_text() or str(exc))
        raise RobotLoadError(f"{origin}: Pinocchio could not build a model: {reason}") from None
    if model.nv == 0:
        raise RobotLoadError(f"{origin}: the URDF has no moving joint; nothing to control")
    return model, name


def _one_reason(text: str) -> str:
    """Pinocchio's / urdfdom's parse errors on one line, without their C++ source locations."""
    text = re.sub(r"\s*at line \d+ in \S+\.(?:cpp|hpp|hxx|h)\b", "", text)
    lines = [re.sub(r"^(Error:\s*)+", "", line.strip()) for line in text.splitlines()]
    return "; ".join(dict.fromkeys(line for line in lines if line)) or "no reason given"


def example_robot_names() -> list[str]:
    """Names example-robot-data knows (not all are fixed-base arms)."""
    import example_robot_data

    return sorted(example_robot_data.robots_loader.ROBOTS)


def _example_robot_files(name: str):
    """(URDF path, SRDF path or None, loader class) of an example-robot-data robot, without
    building the loader (which loads every mesh)."""
    import example_robot_data
    from example_robot_data.utils import getModelPath

    cls = example_robot_data.robots_loader.ROBOTS[name]
    sub = os.path.join(cls.path, cls.urdf_subpath, cls.urdf_filename)
    model_path = getModelPath(sub)
    urdf = Path(model_path) / sub
    srdf = Path(model_path) / cls.path / cls.srdf_subpath / cls.srdf_filename if cls.srdf_filename else None
    return urdf, srdf, cls


def _load_example_robot(name: str, mimic: bool | None) -> Robot:
    """An example-robot-data robot built straight from its URDF text and SRDF reference posture:
    no mesh is loaded (about 20x faster than the loader). Loaders with their own post-processing
    (panda_collision) go through `_load_example_robot_with_loader`."""
    from example_robot_data.utils import RobotLoader

    urdf, srdf, cls = _example_robot_files(name)
    if cls.__init__ is not RobotLoader.__init__:
        return _load_example_robot_with_loader(name, mimic)
    text = urdf.read_text(encoding="utf-8")
    model = _build_model(text, f"example-robot-data {name!r} ({urdf.name})", mimic)
    q_home = None
    if srdf is not None and not cls.free_flyer:  # the loader drops free-flyer postures (wrong size)
        pin.loadReferenceConfigurations(model, str(srdf), False)
        if cls.ref_posture is not None and cls.ref_posture in model.referenceConfigurations:
            q_home = pin.normalize(model, model.referenceConfigurations[cls.ref_posture].copy())
        elif cls.ref_posture is None:
            q_home = pin.neutral(model)
    if srdf is not None:
        load_rotor_parameters(model, srdf)
    model_path = urdf.parents[len(Path(cls.path, cls.urdf_subpath).parts)]
    package_dirs = (str(model_path), str(model_path.parent))
    return Robot(model, Description(name, name, text, str(urdf), package_dirs), q_home)


def load_rotor_parameters(model: pin.Model, srdf: str | os.PathLike) -> bool:
    """Fill ``model.armature`` [kg m^2] from an SRDF's ``<rotor_params>`` (rotor inertia times the
    gear ratio squared, Pinocchio's ``loadRotorParameters``); returns whether the SRDF had any.
    A file without rotor data (most example-robot-data SRDFs; TALOS's has it) leaves the model as it is."""
    path = Path(srdf)
    try:
        if "rotor_params" not in path.read_text(encoding="utf-8"):
            return False
    except OSError:
        return False
    try:
        with _captured_stderr():
            return bool(pin.loadRotorParameters(model, str(path), False))
    except (RuntimeError, ValueError):
        return False


def _load_example_robot_with_loader(name: str, mimic: bool | None) -> Robot:
    """The same robot through example-robot-data's own loader (it loads every mesh)."""
    import example_robot_data

    loader_cls = example_robot_data.robots_loader.ROBOTS[name]
    loader = loader_cls()  # pidrobust always builds a fixed-base model from the loader's URDF
    path = Path(loader.df_path)
    text = path.read_text(encoding="utf-8")
    model = _build_model(text, f"example-robot-data {name!r} ({path.name})", mimic)
    package_dirs = (str(Path(loader.model_path)), str(Path(loader.model_path).parent))
    q_home = None
    if getattr(loader, "robot", None) is not None and getattr(loader.robot, "q0", None) is not None:
        q0 = np.asarray(loader.robot.q0, dtype=float)
        if q0.shape == (model.nq,):
            q_home = q0
    robot = Robot(model, Description(name, name, text, str(path), package_dirs), q_home)
    return robot


def load_source(source: str | os.PathLike, entry: ArmEntry | None, mimic: bool | None) -> Robot:
    """The robot as Pinocchio builds it from a source (no unwrapping, home, locks or checks)."""
    text_source = isinstance(source, str) and source.lstrip().startswith("<")
    if text_source:
        model, name = _read_and_build(source, "URDF text", mimic)
        return Robot(model, Description(name, "URDF text", source))
    if entry is not None and entry.origin == "bundled":
        path = bundled_urdf_path(entry.urdf)
        text = path.read_text(encoding="utf-8")
        return Robot(
            _build_model(text, path.name, mimic), Description(entry.key, entry.key, text, str(path), entry=entry)
        )
    path = Path(source)
    looks_like_path = path.suffix.lower() in (".urdf", ".xml") or os.sep in str(source)
    if entry is None and path.is_file():
        try:
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise RobotLoadError(f"cannot read URDF file {str(path)!r}: {exc}") from None
        model, name = _read_and_build(text, str(path), mimic)
        return Robot(model, Description(name, str(source), text, str(path.resolve()), (str(path.resolve().parent),)))
    if entry is None and path.is_dir():
        raise RobotLoadError(
            f"{str(source)!r} is a directory; give the URDF file in it, URDF text or a registered name"
        )
    if entry is None and looks_like_path:
        raise RobotLoadError(f"URDF file {str(source)!r} does not exist; check the path")
    names = example_robot_names()
    if str(source) not in names:
        raise RobotLoadError(
            f"unknown robot {str(source)!r}: give a URDF path, URDF text or a registered name: "
            f"{', '.join(sorted(REGISTRY))} (`pidrobust robots` lists them), or another example-robot-data name: "
            f"{', '.join(n for n in names if n not in REGISTRY)}"
        )
    robot = _load_example_robot(str(source), mimic)
    if entry is not None:
        robot.description = replace(robot.description, entry=entry)
    return robot


def load_robot(
    source: str | os.PathLike,
    *,
    lock: dict[str, float] | None = None,
    lock_fingers: bool = False,
    gravity: float | None = None,
    home=None,
    mimic: bool | None = None,
    armature=None,
    model: str | os.PathLike | None = None,
) -> Robot:
    """Load a robot, ready for joint-space tracking: the one loader every command uses.

    What it does beyond Pinocchio's URDF parser:

    - a name of the registry (`pidrobust.model.registry.REGISTRY`: ``"paper"``, ``"ur5"``,
      ``"panda"``, ...) takes that entry's gravity and home posture, and the robot carries the entry
      (``robot.entry``: its flange, default friction, reference and preset gains);
    - continuous joints (stored by Pinocchio as cos/sin, nq > nv) become unbounded revolute joints,
      so that ``q`` is a vector of angles and ``e = q_ref - q`` is meaningful (Kinova, Bravo 7);
    - joints locked at a value (Pinocchio's reduced model), fingers with ``lock_fingers``;
    - rotor inertia (armature) read from the arm's SRDF where its package has rotor data
      (example-robot-data's TALOS), or given with ``armature``;
    - a check that every controlled joint moves some mass (a massless finger makes M(q) singular).

    Args:
        source: a registry name, another example-robot-data name, a URDF file path, or URDF text
            (a string starting with ``<``).
        lock: joints to lock, name -> value [rad or m] (angles for continuous joints).
        lock_fingers: also lock the finger / gripper joints at their home value.
        gravity: gravity magnitude [m/s^2] along -z; default the entry's (9.8 for the paper arm,
            whose constants are round with it), else Pinocchio's 9.81.
        home: a home configuration [rad] of the loaded (unwrapped, unlocked) model, shape (nq,).
        armature: rotor inertia reflected at the joints [kg m^2] of the loaded (locked) model, as
            `Robot.with_armature` takes it: a number for every joint, one per joint, or
            joint name -> value; replaces the SRDF's values of the joints it names. None: the
            SRDF's (or none).
        model: an identified model file (``DIR/model.toml`` of ``pidrobust identify``): its inertias,
            armature and payload replace the URDF's (before ``armature``, which still overrides), and
            the robot carries its friction (``--friction identified``, `pidrobust.model.identified`).
        mimic: honour URDF ``<mimic>`` joints (the paper arm's geared rotor is one). Default:
            honour them unless one is prismatic, where they become independent joints as in
            example-robot-data's loaders: Pinocchio 4.1's Coriolis matrix is wrong for prismatic
            mimic joints such as Panda's fingers (checked by the test suite).

    Returns:
        A `Robot` with nq == nv.

    Raises:
        RobotLoadError: missing file, malformed XML, unknown name (the message lists the valid
            names), a physically invalid link or joint (named in the message), a joint that moves
            no mass.
        ParameterError: an unknown joint to lock, a value outside its limits, a bad home or gravity.
    """
    if not isinstance(source, str | os.PathLike):
        raise RobotLoadError(
            f"robot source must be a name, a URDF path or URDF text (a string), got {type(source).__name__}"
        )
    text_source = isinstance(source, str) and source.lstrip().startswith("<")
    entry = None if text_source else entry_for(str(source))
    robot = load_source(source, entry, mimic)
    gravity = entry.gravity if gravity is None and entry is not None else gravity
    if gravity is not None:
        gravity = scalar(gravity, "gravity [m/s^2]")
        robot.model.gravity.linear = np.array([0.0, 0.0, -gravity])
        robot.data = robot.model.createData()
    robot = unwrap_continuous(robot)
    if entry is not None and entry.placeholder_limits:
        robot = _without_placeholder_limits(robot)
    chosen = home if home is not None else (entry.home if entry is not None else None)
    if chosen is not None:
        chosen = per_joint(chosen, "home [rad or m]").copy()
        if chosen.shape != (robot.nq,):
            raise ParameterError(f"home must have shape ({robot.nq},) for {robot.name!r}, got {chosen.shape}")
        robot.q_home = chosen
    locks: dict[str, float] = {}
    if lock_fingers:
        locks.update(finger_locks(robot))
    locks.update(lock or {})
    if locks:
        robot = robot.with_locked_joints(locks)
    if model is not None:
        from pidrobust.model.identified import apply_identified, read_identified

        robot = apply_identified(robot, read_identified(model))
    if armature is not None:
        robot = robot.with_armature(armature)
    check_position_limits(robot)
    check_moving_mass(robot)
    return robot


def _equal_limits(robot: Robot) -> list[tuple[str, float]]:
    """(joint name, value) of the 1-DoF joints whose position limits are equal and finite."""
    model, out = robot.model, []
    for j in range(1, model.njoints):
        if model.joints[j].nq == 1:
            i = model.joints[j].idx_q
            lo, hi = float(model.lowerPositionLimit[i]), float(model.upperPositionLimit[i])
            if lo == hi and np.isfinite(lo):
                out.append((model.names[j], lo))
    return out


def _without_placeholder_limits(robot: Robot) -> Robot:
    """The robot with its equal position limits (a registry arm's placeholders) made unbounded."""
    for name, _ in _equal_limits(robot):
        i = robot.model.joints[robot.model.getJointId(name)].idx_q
        robot.model.lowerPositionLimit[i], robot.model.upperPositionLimit[i] = -np.inf, np.inf
    return robot


def check_position_limits(robot: Robot) -> None:
    """Refuse a controlled joint whose URDF position limits are equal: read literally, ``lower =
    upper`` holds the joint in place (a ``<limit>`` without ``lower`` and ``upper`` gives 0 for
    both, as the URDF specification says), which no tracking reference can move; it is never
    reinterpreted as unlimited. (``lower > upper`` is refused when the URDF is read; an effort or
    velocity limit of 0 is read as none given: ``torque_limit="urdf"`` refuses such a joint, and the
    default reference's speed is not bounded by it.)

    Raises:
        RobotLoadError: naming the joints and what to do (lock them, make them fixed, give
            limits lower < upper, or a continuous joint for a revolute one without limits).
    """
    equal = _equal_limits(robot)
    if equal:
        name, value = equal[0]
        listed = ", ".join(f"{n!r} (lower = upper = {v:g})" for n, v in equal)
        raise RobotLoadError(
            f"robot {robot.name!r}: joints {listed} have equal position limits, which hold a joint in place "
            "(a <limit> without lower and upper gives 0 for both); lock them there "
            f'(lock {name}={value:g}), make them type="fixed" in the URDF, or give limits lower < upper '
            '(type="continuous" for a revolute joint without limits)'
        )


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


def unwrap_continuous(robot: Robot) -> Robot:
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
    origin = f"{robot.name} (continuous joints made revolute)"
    text = _revolute_text(robot.description.urdf_xml, origin, tuple(continuous))
    new = _build_model(text, origin, robot.has_mimic or None)
    for name in continuous:
        i = new.joints[new.getJointId(name)].idx_q
        new.lowerPositionLimit[i] = -np.inf
        new.upperPositionLimit[i] = np.inf
    new.gravity = robot.model.gravity
    for j in range(1, model.njoints):  # rotor inertia (from an SRDF) survives the rebuild
        if model.joints[j].nv and new.existJointName(model.names[j]):
            joint = new.joints[new.getJointId(model.names[j])]
            new.armature[joint.idx_v : joint.idx_v + joint.nv] = model.armature[
                model.joints[j].idx_v : model.joints[j].idx_v + joint.nv
            ]
    q_home = np.array(_angles(model, np.asarray(robot.q_home)))
    desc = replace(robot.description, urdf_xml=text, urdf_path=None)
    return Robot(new, desc, q_home)


@functools.lru_cache(maxsize=16)
def _revolute_text(urdf_xml: str, origin: str, names: tuple[str, ...]) -> str:
    """The URDF text with the continuous joints ``names`` made revolute (through yourdfpy; cached)."""
    return write_urdf(with_revolute_joints(read_urdf(urdf_xml, origin), names))


def finger_joints(robot: Robot) -> list[str]:
    """Names of the robot's finger joints: those matching `pidrobust.model.registry.FINGER_PATTERN`
    (fingers, grippers, jaws: what ``lock_fingers`` locks)."""
    return [n for n in robot.joint_names if FINGER_PATTERN.search(n)]


def gripper_joints(robot: Robot) -> list[str]:
    """The former name of `finger_joints` (deprecated, for one release)."""
    import warnings

    warnings.warn("gripper_joints is deprecated: use finger_joints", DeprecationWarning, stacklevel=2)
    return finger_joints(robot)


def home_value(robot: Robot, name: str) -> float:
    """Joint ``name``'s home value [rad or m], clipped into its position limits."""
    joint = robot.model.joints[robot.model.getJointId(name)]
    i = joint.idx_q
    lo, hi = robot.model.lowerPositionLimit[i], robot.model.upperPositionLimit[i]
    value = float(robot.q_home[i])
    return float(np.clip(value, lo, hi)) if hi >= lo else value


def finger_locks(robot: Robot, value: float | None = None) -> dict[str, float]:
    """The locks that hold every finger joint (`finger_joints`): name -> value [rad or m].

    Args:
        value: one lock value for every finger joint; default each joint's home value clipped
            into its limits (Panda: fingers closed, 0 m).

    Raises:
        ParameterError: the robot has no finger joint (its joints are listed).
    """
    names = finger_joints(robot)
    if not names:
        raise ParameterError(
            f"robot {robot.name!r} has no finger or gripper joint (names matching {FINGER_PATTERN.pattern!r}); "
            f"its joints: {robot.joint_names}; lock joints by name instead"
        )
    return {n: home_value(robot, n) if value is None else float(value) for n in names}


def check_moving_mass(robot: Robot) -> None:
    """Raise when M(q) is unusable at the reference's start: a controlled joint that moves no mass
    (M singular: a massless finger, say), a body so heavy that M is ill-conditioned, or non-finite
    entries (`pidrobust.model.robot.mass_problem` says which, as its cause).

    Raises:
        RobotLoadError: naming the joints and what to do (lock massless ones; check a heavy body's mass).
    """
    q = reference_home(robot, 0.0)
    problem = mass_problem(robot, q)
    if problem is not None:
        raise RobotLoadError(problem)
    M = robot.mass_matrix(q)
    try:
        np.linalg.cholesky(M)
    except np.linalg.LinAlgError:
        raise RobotLoadError(f"robot {robot.name!r}: M(q) is not positive definite at its home configuration") from None

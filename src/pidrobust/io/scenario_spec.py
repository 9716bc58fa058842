"""A Scenario from plain data: the dictionary form used by sweeps, TOML files and the CLI.

Keys (all optional; defaults in ``DEFAULTS``):

    robot        "paper", an example-robot-data name or a URDF path (loaded with
                 pidrobust.load_robot; grippers locked with lock_fingers = true); from
                 Python also a Robot object (copied, used as it is; not with lock_fingers,
                 and not JSON: a sweep with ``out`` needs a source string)
    lock_fingers lock gripper / finger joints (Panda's fingers, ...)
    controller   a name of pidrobust.control.laws.CONTROLLERS
    kp, kv, gamma, m_hat, Kp, Ki, Kd     controller gains (number or list per joint); for the
                 robust PID on an arm other than the paper's, gamma and m_hat not given are
                 designed along the reference for the control period (pidrobust.control.design)
    friction     "none|static|stribeck|dahl|lugre[:key=values,...]"  (see pidrobust.io.spec_text)
    disturbance  a spec string or a list of them (summed), e.g. "constant:-10,20"
    payload      "LINK:+10%", "LINK:KG" or "LINK:KG@x,y,z" (plant only), or null
    payload_kg   a point mass [kg] at the arm's flange (plant only), convenient for sampling
    lock         joints to lock, {"joint": value} or "joint=value,..." (Pinocchio's reduced model)
    model        an identified model file (DIR/model.toml of ``pidrobust identify``): its inertias,
                 armature and payload for the plant and the controllers' model, and its friction
                 (the default friction becomes "identified" when the spec gives none)
    armature     rotor inertia reflected at the joints [kg m^2], plant and controllers' model: a
                 number, a list per joint, {"joint": value} or "joint=value,..."; null keeps
                 the arm's own (SRDF rotor data, or none)
    trajectory   a CSV file of t, q1..qn (cubic spline); duration defaults to its length
    reference    "sines" or "quintic": the arm's default reference shape (the paper arm: Eq. 9)
    auto_gains   design robust-pid gains from the arm's M(q) (always on arms other than the
                 paper's unless gamma and m_hat are both given)
    mass_scale   a factor > 0 on every body's mass and rotational inertia (plant only, applied
                 before the payloads), or null
    duration, dt, control_period, log_every [s, s, s, steps]; duration defaults to 20 s; the
                 control period (`Scenario.control_period`, a multiple of dt) defaults to dt
                 (``control_dt`` is its deprecated spelling, accepted for this release with a
                 DeprecationWarning; both at once are refused)
    seed         seed of random disturbances and of the measurement noise
    noise, resolution   measurement noise std [rad] and encoder resolution [rad]
    torque_limit "urdf", a number or a list per joint, or null
    delay, stability_check   booleans
    bumpless     start the robust PID's / PID's integral at the torque holding q(0) against
                 gravity, G(q0) / Ki, from the arm's model (not the plant with its payload);
                 CHOICE: off by default, the paper's law as published (and the paper's study)
    tolerance    [rad]: designed joints whose predicted worst error exceeds it are flagged
                 (default pidrobust.control.design.DEFAULT_TOLERANCE, 1 mrad)
    confidence   with a ``model`` whose file gives standard errors: the half-width of the box of
                 the identified friction, armature and payload mass, in standard errors (default 3);
                 the design predicts its error at the worst corner too and flags by it
    ros_distro, antiwindup_strategy   the ROS 2 release ("humble", "jazzy" (default), "kilted",
                 "rolling") and anti-windup strategy of the ros2-pid law (pid_controller as that
                 release runs it); without Kp, Ki, Kd it takes the robust PID's gains (designed
                 as above) and clamps at torque_limit, as ``pidrobust export`` writes them

Robots are loaded once per process and kept as templates, keyed by what `load_robot` is given
(the source, ``lock_fingers``, ``lock``, ``armature``) and by what it reads: a URDF file by its
content now (`pidrobust._files.content_key`: a file edited, truncated or deleted since is read
again), a Robot object given as the source by its content. No Scenario ever holds a template (they are only read: copied, perturbed, their
names and limits looked up, never their ``Data`` used), so threads share them safely; every
Scenario gets copies of its own (plant, nominal model), and a batch still groups the dynamics
calls of equal plants (the simulator groups rows by content).
"""

from __future__ import annotations

import sys
import warnings
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from pidrobust._checks import MAX_SEED, flag, integer, known_keys, per_joint, run_steps, scalar
from pidrobust._files import content_key
from pidrobust.control.gains import ALL_GAINS, DEFAULT_KP, DEFAULT_KV, foreign_gains, foreign_gains_message
from pidrobust.exceptions import ParameterError

DEFAULTS = {
    "robot": "paper",
    "lock": None,
    "lock_fingers": False,
    "armature": None,
    "model": None,
    "trajectory": None,
    "reference": None,
    "auto_gains": False,
    "controller": "robust-pid",
    "friction": "none",
    "disturbance": None,
    "payload": None,
    "payload_kg": None,
    "mass_scale": None,
    "duration": None,
    "dt": 1e-4,
    "control_period": None,
    "log_every": None,
    "seed": 0,
    "noise": 0.0,
    "resolution": 0.0,
    "torque_limit": None,
    "delay": False,
    "stability_check": True,
    "tolerance": None,
    "confidence": None,
    "bumpless": False,
    "ros_distro": "jazzy",
    "antiwindup_strategy": None,
}


#: Spec keys renamed: the old spelling -> the new one. The old one is accepted for one release
#: with a DeprecationWarning naming the new one; a spec giving both is refused.
RENAMED_KEYS = {"control_dt": "control_period"}


def renamed_keys(spec: dict, renamed: dict = RENAMED_KEYS, what: str = "scenario key") -> dict:
    """``spec`` with each deprecated key of ``renamed`` (old -> new) spelled the new way.

    Warns (DeprecationWarning, at the first caller outside pidrobust) for each old spelling used.

    Raises:
        ParameterError: a spec giving both spellings of one key (the message names both).
    """
    old = [key for key in renamed if key in spec]
    if not old:
        return spec
    out = dict(spec)
    for key in old:
        new = renamed[key]
        if new in spec:
            raise ParameterError(
                f"{what}s {key!r} and {new!r} are the same setting ({key!r} is its deprecated spelling): give {new!r} only"
            )
        warnings.warn(
            f"{what} {key!r} is deprecated and will be removed; use {new!r}",
            DeprecationWarning,
            stacklevel=_outside_stacklevel(),
        )
        out = {(new if k == key else k): v for k, v in out.items()}
    return out


def _outside_stacklevel() -> int:
    """The ``stacklevel`` of `warnings.warn` (called by the caller of this function) that points at
    the first frame outside the pidrobust package: the user's line, which default filters show."""
    frame, level = sys._getframe(2), 2
    while frame is not None and frame.f_globals.get("__name__", "").partition(".")[0] == "pidrobust":
        frame, level = frame.f_back, level + 1
    return level


@dataclass(frozen=True)
class _Load:
    """What `load_robot` is given for a spec, as a hashable cache key: the source (a string, or a
    `_RobotSource`), ``lock_fingers``, ``lock`` (``((joint, value), ...)``), ``armature`` (as
    `_armature_key` makes it), ``content``: what a URDF file named by the source holds now
    (`pidrobust._files.content_key`), so that a file changed since is loaded again, and ``model``: the
    identified model file, keyed by its content the same way (None: none)."""

    source: object
    lock_fingers: bool = False
    lock: tuple = ()
    armature: object = None
    content: tuple = ()
    model: tuple | None = None


def _new_load(robot, lock_fingers: bool, lock: tuple, armature, model=None) -> _Load:
    """The `_Load` of a robot source (a string or a Robot), its checked lock keys and an identified
    model file, read now."""
    source = _source(robot)
    content = content_key(source) if isinstance(source, str) else ()
    return _Load(source, lock_fingers, lock, armature, content, None if model is None else content_key(str(model)))


def _load(s: dict) -> _Load:
    """The `_Load` of a checked spec (`check_spec`)."""
    return _new_load(s["robot"], s["lock_fingers"], s["lock"], s["armature"], s["model"])


@lru_cache(maxsize=16)
def _robot(load: _Load):
    """The template robot of ``load`` (a source string loaded, a Robot object copied); callers copy
    or perturb it, never hand it out."""
    from pidrobust.model.loader import load_robot

    armature = _armature_value(load.armature)
    model = None if load.model is None else load.model[0]  # the path as given (content_key's first entry)
    if isinstance(load.source, _RobotSource):
        if load.lock_fingers or load.lock or model is not None:
            raise ParameterError(
                "lock / lock_fingers / model apply to a robot loaded from a source string, not a Robot object"
            )
        robot = load.source.robot
        return robot.copy() if armature is None else robot.with_armature(armature)
    return load_robot(
        load.source, lock=dict(load.lock) or None, lock_fingers=load.lock_fingers, armature=armature, model=model
    )


def _armature_value(key):
    """The armature as `Robot.with_armature` takes it, from its `_armature_key` form."""
    if isinstance(key, tuple):  # ("named", ((joint, value), ...)) or ("per-joint", (v1, v2, ...))
        return dict(key[1]) if key[0] == "named" else np.array(key[1])
    return key


def _armature_key(value):
    """The spec's ``armature`` as a hashable value: None, a float, ``("per-joint", (v1, ...))`` or
    ``("named", ((joint, value), ...))``."""
    from pidrobust.io.spec_text import parse_armature

    value = parse_armature(value)
    if isinstance(value, dict):
        return ("named", tuple(sorted(value.items())))
    if isinstance(value, np.ndarray):
        return ("per-joint", tuple(float(v) for v in value))
    return value


@lru_cache(maxsize=256)
def _plant(load: _Load, payload, payload_kg, mass_scale):
    """The template plant: the robot perturbed by the mass scale, then the payloads."""
    from pidrobust.io.spec_text import apply_payload

    plant = _robot(load)
    if mass_scale is not None:
        plant = plant.with_mass_scale(_number(mass_scale, "mass_scale"))
    plant = apply_payload(plant, payload)
    if payload_kg:
        plant = apply_payload(plant, f"flange:{_number(payload_kg, 'payload_kg')!r}")
    return plant


def spec_robot(robot, lock_fingers: bool = False, *, lock=None, armature=None, model=None):
    """The Robot a spec's ``robot``, ``lock_fingers``, ``lock`` and ``armature`` keys name, loaded as
    `build_scenario` loads it (a copy of its own).

    ``lock_fingers`` as a tuple ``(lock_fingers, ((joint, value), ...)[, armature])`` is the
    deprecated form of the three keys, accepted for this release with a DeprecationWarning.
    """
    if isinstance(lock_fingers, tuple):
        warnings.warn(
            "spec_robot's lock_fingers as a tuple (lock_fingers, locks, armature) is deprecated and will be "
            "removed; pass lock_fingers=, lock= and armature=",
            DeprecationWarning,
            stacklevel=_outside_stacklevel(),
        )
        if lock is not None or armature is not None:
            raise ParameterError("give lock and armature either in the lock_fingers tuple (deprecated) or by name")
        lock_fingers, locks, armature = (lock_fingers + (None,))[:3]
        lock, armature = (dict(locks) if locks else None), _armature_value(armature)
    load = _new_load(robot, _flag(lock_fingers, "lock_fingers"), _locks(lock), _armature_key(armature), model)
    return _robot(load).copy()


def _source(robot):
    from pidrobust.model.robot import Robot

    return _RobotSource(robot) if isinstance(robot, Robot) else str(robot)


class _RobotSource:
    """A Robot object as a cache key: equal by content (its fingerprint, read now), never by the
    object's identity, so that a robot changed in place is not answered by a copy of its old self."""

    def __init__(self, robot):
        self.robot, self.key = robot, robot.fingerprint()

    def __hash__(self) -> int:
        return hash(self.key)

    def __eq__(self, other) -> bool:
        return isinstance(other, _RobotSource) and other.key == self.key


def _number(value, key: str, **checks) -> float:
    """A single finite number (``positive`` / ``nonnegative`` as in `pidrobust._checks.scalar`)."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | float | np.integer | np.floating):
        raise ParameterError(f"scenario key {key!r} must be a number, got {value!r}")
    return scalar(value, f"scenario key {key!r}", **checks)


def _integer(value, key: str, **bounds) -> int:
    """An integer key: a whole number (bools and fractions are refused, not truncated)."""
    return integer(value, f"scenario key {key!r}", **bounds)


def _flag(value, key: str) -> bool:
    """A boolean key: true / false (or 0 / 1); text such as "false" is refused, never read as True."""
    return flag(value, f"scenario key {key!r}")


def _text(value, key: str, *, optional: bool = True, choices: tuple[str, ...] | None = None):
    """A text key (None allowed when ``optional``), one of ``choices`` if given."""
    import os

    if value is None and optional:
        return None
    if isinstance(value, os.PathLike):
        value = os.fspath(value)
    if not isinstance(value, str):
        raise ParameterError(f"scenario key {key!r} must be text, got {value!r}")
    if choices is not None and value not in choices:
        raise ParameterError(f"unknown {key} {value!r}; valid names: {', '.join(choices)}")
    return value


def _torque_limit_value(value):
    """None (no limit), "urdf", or positive finite limits [N m] (a number or a list per joint)."""
    from pidrobust.plant.limits import torque_limit_setting

    return torque_limit_setting(value, "scenario key 'torque_limit'")


def check_spec(spec: dict) -> dict:
    """The spec with every default filled in and every value checked, before anything is loaded.

    Checks the keys (unknown ones refused with the valid ones listed), the types and ranges of
    every value (numbers finite, periods > 0, integers whole, seeds in [0, 2**64), booleans real
    booleans, names among the valid ones) and the size of the run (at most
    `pidrobust._checks.MAX_STEPS` physics steps). Needs no robot: what depends on one (joint
    counts, link names, friction parameters) is checked by `build_scenario`.

    Returns:
        The normalized spec: ``DEFAULTS`` overridden by ``spec``, with typed values.

    Raises:
        ParameterError: the first problem, naming the key.
    """
    if not isinstance(spec, dict):
        raise ParameterError(f"a scenario spec must be a table of keys (a dict), got {spec!r}")
    spec = renamed_keys(spec)
    known_keys(spec, set(DEFAULTS) | set(ALL_GAINS), "scenario key")
    s = {**DEFAULTS, **spec}
    if s["model"] is not None and spec.get("friction") is None:
        s["friction"] = "identified"  # the identified model's friction, unless the spec names one
    _check_names(s)
    _check_numbers(s)
    _check_gains(spec, s["controller"])
    if s["auto_gains"]:
        check_auto_gains(s["controller"])
    if s["duration"] is not None:
        run_steps(s["duration"], s["dt"])
    return s


#: The laws whose gains ``auto_gains`` designs: the robust PID's (ros2-pid runs them as exported).
AUTO_GAINS_LAWS = ("robust-pid", "ros2-pid")


def check_auto_gains(controller: str, what: str = "auto_gains") -> None:
    """Refuse ``auto_gains`` (spelled ``what``) for a law whose gains it does not design: the one rule
    of the spec and the command line."""
    if controller not in AUTO_GAINS_LAWS:
        raise ParameterError(f"{what} designs robust-pid gains; controller {controller!r} takes its own")


def _check_names(s: dict) -> None:
    """Check (in place) the flags and the text keys: robot, controller, ROS release, friction, ..."""
    from pidrobust.control.laws import CONTROLLERS, ROS_DISTROS, release_strategy
    from pidrobust.model.robot import Robot

    if not isinstance(s["robot"], Robot):
        s["robot"] = _text(s["robot"], "robot", optional=False)
    for key in FLAG_KEYS:
        s[key] = _flag(s[key], key)
    s["controller"] = _text(s["controller"], "controller", optional=False, choices=CONTROLLERS)
    s["ros_distro"] = _text(s["ros_distro"], "ros_distro", optional=False, choices=ROS_DISTROS)
    strategy = _text(s["antiwindup_strategy"], "antiwindup_strategy")
    release_strategy(s["ros_distro"], strategy)  # the release's strategies, one check
    s["antiwindup_strategy"] = strategy
    s["trajectory"] = _text(s["trajectory"], "trajectory")
    s["model"] = _text(s["model"], "model")
    s["reference"] = _text(s["reference"], "reference", choices=("sines", "quintic"))
    s["friction"] = _text(s["friction"], "friction") or "none"
    s["payload"] = _text(s["payload"], "payload")
    disturbance = s["disturbance"]
    if disturbance is not None:
        texts = disturbance if isinstance(disturbance, list | tuple) else [disturbance]
        s["disturbance"] = [_text(d, "disturbance", optional=False) for d in texts]


#: The spec's single-number keys -> their range (`pidrobust._checks.scalar`'s checks): finite, and
#: ``positive`` (> 0) or ``nonnegative`` (>= 0) where so marked; None only where the default is None.
NUMBER_KEYS: dict[str, dict] = {
    "payload_kg": {},  # [kg]; a negative one removes mass, while the body stays physical (the Robot says)
    "mass_scale": {"positive": True},
    "dt": {"positive": True},
    "duration": {"positive": True},
    "control_period": {"positive": True},
    "noise": {"nonnegative": True},
    "resolution": {"nonnegative": True},
    "tolerance": {"positive": True},
    "confidence": {"positive": True},
}
#: The spec's integer keys -> their bounds (`pidrobust._checks.integer`).
INTEGER_KEYS: dict[str, dict] = {"log_every": {"minimum": 1}, "seed": {"minimum": 0, "maximum": MAX_SEED}}
#: The spec's boolean keys (`pidrobust._checks.flag`).
FLAG_KEYS = ("delay", "stability_check", "auto_gains", "lock_fingers", "bumpless")


def _check_numbers(s: dict) -> None:
    """Check (in place) the numbers: `NUMBER_KEYS`, `INTEGER_KEYS`, limits, locks, armature."""
    for key, checks in NUMBER_KEYS.items():  # None only where it is the default (not given)
        s[key] = None if s[key] is None and DEFAULTS[key] is None else _number(s[key], key, **checks)
    for key, bounds in INTEGER_KEYS.items():
        s[key] = None if s[key] is None and DEFAULTS[key] is None else _integer(s[key], key, **bounds)
    s["torque_limit"] = _torque_limit_value(s["torque_limit"])
    s["lock"] = _locks(s["lock"])
    s["armature"] = _armature_key(s["armature"])


def _check_gains(spec: dict, controller: str) -> None:
    """The given gains: numbers or flat lists, and only those of the controller's schema."""
    for key in ALL_GAINS:
        if spec.get(key) is not None:
            if isinstance(spec[key], bool | str):
                raise ParameterError(f"scenario key {key!r} must be a number or a list of numbers, got {spec[key]!r}")
            if per_joint(spec[key], f"scenario key {key!r}").ndim > 1:  # ranges: the law's (a sweep's error row)
                raise ParameterError(
                    f"scenario key {key!r} must be a number or a flat list, one per joint, got {spec[key]!r}"
                )
    wrong = foreign_gains(controller, [k for k in ALL_GAINS if spec.get(k) is not None])
    if wrong:
        raise ParameterError(foreign_gains_message(controller, wrong))
    pid_gains = {k for k in ("Kp", "Ki", "Kd") if spec.get(k) is not None}
    if controller == "ros2-pid" and pid_gains and len(pid_gains) < 3:
        raise ParameterError(
            f"controller 'ros2-pid' takes Kp, Ki and Kd together (or none: the robust PID's), got {sorted(pid_gains)}"
        )


def _gain(value):
    if isinstance(value, list | tuple):
        return np.array(value, dtype=float)
    return value


def _locks(value) -> tuple:
    """``lock`` as a hashable tuple of (joint, value) pairs, from a dict or ``"J=V,..."`` text."""
    if value is None:
        return ()
    if isinstance(value, str):
        from pidrobust.io.spec_text import parse_locks

        value = parse_locks([value])
    if not isinstance(value, dict):
        raise ParameterError(f"scenario key 'lock' must map joint names to values, got {value!r}")
    return tuple(sorted((str(k), _number(v, f"lock {k}")) for k, v in value.items()))


def _reference(s: dict, robot):
    """(trajectory, duration [s]): a CSV file, the paper's Eq. 9 on the paper arm, else the arm's default."""
    from pidrobust.model.trajectory import default_reference, load_trajectory_csv, registry_reference

    if s["trajectory"] is not None:
        trajectory = load_trajectory_csv(s["trajectory"], robot)
        duration = trajectory.duration if s["duration"] is None else _number(s["duration"], "duration")
        return trajectory, duration
    duration = 20.0 if s["duration"] is None else _number(s["duration"], "duration")
    preset = registry_reference(robot.entry)
    if preset is not None and s["reference"] is None and preset.nq == robot.nq:
        return preset, duration
    return default_reference(robot, duration, shape=s["reference"] or "sines"), duration


def build_scenario(spec: dict, *, with_design: bool = False):
    """The `Scenario` described by ``spec`` (see the module doc).

    With ``with_design``, returns ``(scenario, design)`` where ``design`` is the
    `RobustPIDDesign` of designed gains (None when none were designed).
    Robust-PID gains are designed with ``auto_gains``, or on any arm but the paper's unless both
    ``gamma`` and ``m_hat`` are given.

    Raises:
        ParameterError: an unknown key (the message lists the valid ones) or an invalid value.
    """
    from pidrobust.io.spec_text import parse_disturbance
    from pidrobust.sim.simulate import Scenario

    s = check_spec(spec)
    load = _load(s)
    # every Scenario gets robots of its own (copies of the cached, never handed-out templates)
    robot = _robot(load).copy()
    plant = _plant(load, s["payload"], s["payload_kg"], s["mass_scale"]).copy()
    trajectory, duration = _reference(s, robot)
    dt = s["dt"]
    friction = _friction(s["friction"], load)
    disturbance = parse_disturbance(s["disturbance"], robot.nv, s["seed"])
    limit = s["torque_limit"]
    if isinstance(limit, list | tuple):
        limit = np.array(limit, dtype=float)
    context = _Context(s, load, robot, plant, trajectory, duration, friction, disturbance, limit)
    controller, design = _controller(spec, context)
    integral0 = None
    if s["bumpless"]:
        from pidrobust.control.laws import bumpless_integral

        integral0 = bumpless_integral(controller, robot, trajectory.sample(np.zeros(1))[0][0])
    scenario = Scenario(
        plant,
        controller,
        trajectory,
        duration=duration,
        dt=dt,
        control_period=s["control_period"],
        friction=friction,
        disturbance=disturbance,
        integral0=integral0,
        delay=s["delay"],
        measurement=_measurement(s),
        torque_limit=limit,
        log_every=_log_every(s, duration),
        stability_check=s["stability_check"],
        label=str(spec),
    )
    return (scenario, design) if with_design else scenario


@dataclass(frozen=True)
class _Context:
    """What `build_scenario` has resolved before it makes the controller: the checked spec, the
    robot's load key, the arm's model and the plant (copies of their own), the reference and its
    duration [s], friction, disturbance and the torque limit."""

    s: dict
    load: _Load
    robot: object
    plant: object
    trajectory: object
    duration: float
    friction: object
    disturbance: object
    limit: object


def _controller(spec: dict, c: _Context):
    """(controller, design): the law with the spec's gains over the arm's preset ones, or designed
    robust-PID gains (design None when none were designed); ros2-pid as `pidrobust export` writes it."""
    from pidrobust.control.laws import make_controller

    s = c.s
    name = s["controller"]
    given = {k: _gain(spec[k]) for k in ALL_GAINS if spec.get(k) is not None}
    exported = name == "ros2-pid"
    if exported and not given:
        name = "robust-pid"  # pid_controller with the robust PID's gains, as `pidrobust export` writes them
    preset = (c.robot.entry.gains if c.robot.entry is not None else {}).get(name)
    if preset is not None and not s["auto_gains"]:
        given = {**preset, **given}  # the arm's published gains (the paper arm's Eq. 8), overridden by the spec's
    design = None
    if name == "robust-pid" and (s["auto_gains"] or (preset is None and not {"gamma", "m_hat"} <= set(given))):
        design = _design(c, given)
        given = design.gains()
    controller = make_controller(name, nominal=_robot(c.load).copy(), **given)
    if exported:
        controller = _as_exported(controller, c.plant, c.limit, s["ros_distro"], s["antiwindup_strategy"])
    return controller, design


def _design(c: _Context, given: dict):
    """The robust PID designed for the control period along the reference (`design_for`), with the
    gains ``given`` held, predicted at the worst corner of an identified model's box (`_identified_box`)."""
    s = c.s
    design = design_for(
        c.robot,
        s["dt"] if s["control_period"] is None else s["control_period"],
        given,
        plant=c.plant,
        trajectory=c.trajectory,
        duration=c.duration,
        friction=c.friction,
        disturbance=c.disturbance,
        torque_limit=c.limit,
        delay=s["delay"],
        tolerance=s["tolerance"],
        bumpless=s["bumpless"],
    )
    return _identified_box(c, design)


def design_for(
    robot,
    period: float,
    gains: dict,
    *,
    plant,
    trajectory,
    duration: float,
    friction,
    disturbance,
    torque_limit,
    delay: bool = False,
    tolerance: float | None = None,
    bumpless: bool = False,
):
    """The robust PID of `pidrobust.control.design.design_robust_pid` for a scenario's parts: the one
    design call of the spec grammar and the tuner.

    Args:
        robot: the controller's model; period: the control period [s]; gains: the gains held (kp,
            kv default to the paper's; gamma, m_hat None: designed).
        plant, trajectory, duration [s], friction, disturbance, delay: the scenario's; torque_limit:
            its setting (checked against the reference as `design_torque_limit` resolves it);
            tolerance [rad]: None for the design's default; bumpless: the run starts bumpless.
    """
    from pidrobust.control.design import DEFAULT_TOLERANCE, design_robust_pid
    from pidrobust.plant.limits import design_torque_limit

    nv = robot.nv
    return design_robust_pid(
        robot,
        period,
        kp=gains.get("kp", DEFAULT_KP),
        kv=gains.get("kv", DEFAULT_KV),
        gamma=gains.get("gamma"),
        m_hat=gains.get("m_hat"),
        delay=delay,
        trajectory=trajectory,
        duration=duration,
        friction_level=np.broadcast_to(friction.level(), (nv,)),
        disturbance_level=np.broadcast_to(np.asarray(disturbance.bound(), dtype=float), (nv,)),
        torque_limit=design_torque_limit(torque_limit, robot),
        tolerance=DEFAULT_TOLERANCE if tolerance is None else tolerance,
        friction=friction,
        disturbance=disturbance,
        bumpless=bumpless,
        simulated=plant,
    )


def _identified_box(c: _Context, design):
    """``design`` with its prediction at the worst corner of the identified parameters' box
    (`pidrobust.control.design.box_prediction`) when the robot comes from a model file that gives
    standard errors; else ``design``."""
    from pidrobust.control.design import DEFAULT_CONFIDENCE, box_prediction
    from pidrobust.control.laws import bumpless_integral

    s, identified = c.s, getattr(c.robot.description, "identified", None)
    if identified is None or not identified.se:
        if s["confidence"] is not None:
            raise ParameterError("confidence is the box of an identified model's standard errors: give a model file")
        return design
    return box_prediction(
        design,
        c.plant,
        c.trajectory,
        c.duration,
        c.friction,
        identified.se,
        DEFAULT_CONFIDENCE if s["confidence"] is None else s["confidence"],
        payload=identified.payload,
        control_period=s["dt"] if s["control_period"] is None else s["control_period"],
        delay=s["delay"],
        disturbance=c.disturbance,
        integral0=bumpless_integral(design.controller(), c.robot, c.trajectory.sample(np.zeros(1))[0][0])
        if s["bumpless"]
        else None,
    )


def _measurement(s: dict):
    """The measurement model of the spec's noise and resolution (None: exact measurements)."""
    from pidrobust.plant.measurement import Measurement

    if not (s["noise"] or s["resolution"]):
        return None
    return Measurement(q_noise=s["noise"], q_resolution=s["resolution"], seed=s["seed"])


def _log_every(s: dict, duration: float) -> int:
    """The spec's ``log_every`` (refused when it would log the initial state only), else every 10 ms."""
    steps = run_steps(duration, s["dt"])  # a trajectory's length is known only now
    if s["log_every"] is not None and 1 < steps <= s["log_every"]:
        raise ParameterError(
            f"log_every {s['log_every']} >= the run's {steps} steps would log the initial state only; "
            f"use log_every < {steps}"
        )
    return s["log_every"] if s["log_every"] is not None else max(1, round(0.01 / s["dt"]))


def _as_exported(controller, plant, limit, distro: str, strategy):
    """``controller`` as the ros2-pid law that ``pidrobust export`` writes (its per-joint gains,
    clamped at the torque limit) for the release ``distro``."""
    from pidrobust.control.export import ros2_pid_law
    from pidrobust.plant.limits import parse_torque_limit

    P, Ki, D = (np.diagonal(np.asarray(x, dtype=float)) for x in controller.linear_feedback(plant.q_home))
    clamp = parse_torque_limit(
        limit, plant.nv, plant.effort_limit, robot_name=plant.name, no_effort_limit_is_unlimited=True
    )
    return ros2_pid_law(P, Ki, D, clamp, distro, strategy)


@lru_cache(maxsize=256)
def _friction(text, load: _Load):
    """Friction models are immutable: scenarios with the same spec share one."""
    from pidrobust.io.spec_text import parse_friction

    return parse_friction(str(text), _robot(load))

"""Shared pieces of the analysis studies: robots, controllers, base scenarios, the reference error.

Conventions: ``e = q_ref - q`` [rad], ``de = v_ref - v`` [rad/s], the integral ``I`` [rad s] is the
controllers' rectangle rule including the current sample, and the reference error is
``s = de + kv e + kp I`` [rad/s], shape (T, nv). The disturbance torque ``w`` [N m] is everything
the plant feels besides the control torque: ``w = tau_disturbance + tau_friction`` (the paper's
``M a + C v + G + F + Td = tau``).
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from pidrobust._checks import per_joint, work_size
from pidrobust._files import content_key
from pidrobust.control.laws import Controller, ReferenceErrorLaw, RobustPID, make_controller
from pidrobust.exceptions import ParameterError
from pidrobust.model.robot import Robot
from pidrobust.studies import paper

#: Controllers with the reference-error structure ``tau = M^ qdd_r + C^ qd_r + G^ + k s``.
REFERENCE_ERROR_LAWS = ("robust-pid", "nonlinear-hinf")
#: Controllers whose gains include gamma.
GAMMA_LAWS = REFERENCE_ERROR_LAWS


@functools.lru_cache(maxsize=8)
def _cached_robot(key: tuple) -> Robot:
    """The robot of ``key``, a `pidrobust._files.content_key` (its first item the source string)."""
    from pidrobust.model.loader import load_robot

    return load_robot(key[0])  # as sweeps and `pidrobust simulate` load arms (UR home, continuous joints)


def resolve_robot(robot: str | Robot) -> Robot:
    """An independent Robot (own Model and Data, safe in a thread) from a source string or a Robot.

    Source strings are parsed once per process (cached by what they read: a URDF file by its
    content now, `pidrobust._files.content_key`) and copied on each call.
    """
    if isinstance(robot, Robot):
        return robot.copy()
    if not isinstance(robot, str):
        raise ParameterError(f"robot must be a source string or a pidrobust Robot, got {type(robot).__name__}")
    return _cached_robot(content_key(robot)).copy()


def robot_source(robot: str | Robot) -> str | Robot:
    """What a worker process needs to rebuild the robot: the source string, or the Robot itself.

    Raises:
        ParameterError: a Robot with mimic joints; Pinocchio 4.1 pickles such models but the copy
            crashes the interpreter when used (checked), so it cannot go to a worker process.
    """
    if isinstance(robot, str):
        return robot
    if robot.has_mimic:
        raise ParameterError(
            f"robot {robot.name!r} has mimic joints: Pinocchio cannot send its model to worker processes "
            "(the unpickled model crashes); pass the robot's source string (e.g. 'paper') or run without an executor"
        )
    return robot


def reference_for(robot: Robot):
    """The study reference: the arm's registry reference (the paper arm's Eq. 9), else ``default_reference(robot)``."""
    from pidrobust.model.trajectory import default_reference, registry_reference

    preset = registry_reference(robot.entry)
    return preset if preset is not None and preset.nq == robot.nq else default_reference(robot)


def study_gains(
    name: str, *, gamma: float | None = None, kp: float | None = None, kv: float | None = None, m_hat=None
) -> dict:
    """Every gain of a study controller, the paper's unless given (see `build_controller`).

    Raises:
        ParameterError: a gain the controller does not take, or a controller the studies do not use.
    """
    gains: dict = {"kp": paper.KP if kp is None else kp, "kv": paper.KV if kv is None else kv}
    if name in GAMMA_LAWS:
        gains["gamma"] = paper.GAMMA if gamma is None else gamma
    elif gamma is not None:
        raise ParameterError(f"controller {name!r} has no gamma; gamma applies to {', '.join(GAMMA_LAWS)}")
    if name == "robust-pid":
        gains["m_hat"] = 1.0 if m_hat is None else m_hat
    elif m_hat is not None:
        raise ParameterError(f"m_hat applies to robust-pid only, not {name!r}")
    if name in ("pid", "pd-gravity"):
        raise ParameterError(f"the analysis studies use kp/kv/gamma laws; {name!r} is not one of them")
    return gains


def build_controller(
    name: str,
    robot: Robot,
    *,
    gamma: float | None = None,
    kp: float | None = None,
    kv: float | None = None,
    m_hat=None,
) -> Controller:
    """A controller with the paper's gains unless given; model-based laws get a copy of ``robot``.

    Args:
        name: a controller name (see ``pidrobust.control.laws.CONTROLLERS``).
        robot: the nominal model (copied: the controller never shares the plant's Data).
        gamma: the L2-gain parameter (robust-pid, nonlinear-hinf); default the paper's 0.0275.
        kp [1/s^2], kv [1/s]: reference-error gains, default the paper's 100 and 20.
        m_hat: robust PID nominal inertias [kg m^2], scalar or (nv,), default 1.
    """
    gains = study_gains(name, gamma=gamma, kp=kp, kv=kv, m_hat=m_hat)
    return make_controller(name, nominal=robot.copy(), **gains)


def reference_gains(controller: Controller) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(kp, kv, k) of a reference-error law, each (nv,) or scalar arrays; k = 1/gamma^2 [N m s/rad].

    Raises:
        ParameterError: the controller has no reference-error structure.
    """
    if isinstance(controller, RobustPID) or (
        isinstance(controller, ReferenceErrorLaw) and controller.gamma is not None
    ):
        return np.asarray(controller.kp), np.asarray(controller.kv), np.asarray(controller.k)
    raise ParameterError(
        f"controller {controller.name!r} has no reference error s with a gain k = 1/gamma^2; "
        f"use one of {', '.join(REFERENCE_ERROR_LAWS)}"
    )


def base_scenario(
    robot: Robot,
    controller: Controller,
    *,
    case: str | None = "case1",
    duration: float,
    dt: float,
    log_every: int = 1,
    friction=None,
    disturbance=None,
    **options,
):
    """The scenario a study starts from.

    On the paper arm with a ``case`` key: the paper's setting of that case (its friction, Td and,
    for Case 3, payload and random torque) with ``controller``; ``friction`` / ``disturbance``
    replace the case's. Elsewhere: the robot tracking `reference_for`, no friction and no
    disturbance unless given. ``options`` are further `Scenario` fields.
    """
    from pidrobust.plant.disturbance import NoDisturbance
    from pidrobust.plant.friction import NoFriction
    from pidrobust.sim.simulate import Scenario

    if paper.is_paper_arm(robot) and case is not None:
        s = paper.scenario(case, "robust-pid", robot=robot, duration=duration, dt=dt, log_interval=dt * log_every)
        changes = {"controller": controller, "label": f"{case}/{controller.name}", **options}
        options = {}
        if friction is not None:
            changes["friction"] = friction
        if disturbance is not None:
            changes["disturbance"] = disturbance
        return dataclasses.replace(s, **changes)
    return Scenario(
        robot,
        controller,
        reference_for(robot),
        duration=duration,
        dt=dt,
        friction=NoFriction() if friction is None else friction,
        disturbance=NoDisturbance() if disturbance is None else disturbance,
        log_every=log_every,
        **{"label": f"{robot.name}/{controller.name}", **options},
    )


def stable_step(limit: float, log_interval: float, fraction: float = 0.5, dt_max: float = 1e-4) -> float:
    """The largest step ``log_interval / n`` (integer n) at most ``min(dt_max, fraction * limit)`` [s]."""
    bound = min(dt_max, fraction * limit)
    if not (bound > 0 and math.isfinite(bound)):
        raise ParameterError(f"no positive step fits the stability limit {limit!r} s")
    return log_interval / math.ceil(log_interval / bound * (1 - 1e-12))


def reference_error(result, kp, kv) -> np.ndarray:
    """s = de + kv e + kp I [rad/s], shape (T, nv), from a result logged at every control step.

    ``I`` is the controllers' rectangle rule ``sum(e) * period`` including the current sample; with
    ``log_interval`` equal to the control period this is exactly the controller's own ``s``.
    """
    e = result.error
    de = result.v_ref - result.v
    integral = np.cumsum(e, axis=0) * result.log_interval
    return de + kv * e + kp * integral


def l2(x: np.ndarray, dt: float) -> float:
    """sqrt(sum over samples and joints of x^2 * dt): the L2 norm of a (T, nv) signal sampled every dt [s]."""
    return float(np.sqrt(np.sum(np.square(x)) * dt))


#: Most gammas one study simulates.
MAX_GAMMAS = 10**4


def check_gammas(gammas: Sequence[float]) -> np.ndarray:
    """Sorted unique gammas, all finite and > 0."""
    message = f"gammas must be one or more finite numbers > 0, got {gammas!r:.80}"
    try:
        arr = per_joint(gammas, "gammas", positive=True).reshape(-1)
    except ParameterError:
        raise ParameterError(message) from None
    if arr.size == 0:
        raise ParameterError(message)
    work_size(arr.size, MAX_GAMMAS, "the number of gammas", "each gamma is a simulation")
    return np.unique(arr)


def jsonable(obj):
    """Numbers, arrays, dataclasses, tuples and dicts as JSON-friendly values (inf / nan -> None)."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: jsonable(getattr(obj, f.name)) for f in dataclasses.fields(obj) if not f.name.startswith("_")}
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        return jsonable(obj.item())
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    return obj


def write_table(path: str | Path, rows: list[dict]) -> Path:
    """Write rows (dicts with the same keys; list values become one column per entry) as CSV, atomically."""
    import csv

    from pidrobust._files import atomic_write

    flat = [_flatten(r) for r in rows]
    header: list[str] = []
    for r in flat:
        header.extend(k for k in r if k not in header)

    def write(f):
        writer = csv.DictWriter(f, fieldnames=header)
        writer.writeheader()
        for r in flat:
            writer.writerow({k: ("" if v is None else v) for k, v in r.items()})

    atomic_write(path, write)
    return Path(path)


def _flatten(row: dict) -> dict:
    out = {}
    for key, value in row.items():
        value = jsonable(value)
        if isinstance(value, list) and all(not isinstance(v, list | dict) for v in value):
            for i, v in enumerate(value):
                out[f"{key}[{i}]"] = v
        elif isinstance(value, list | dict):
            out[key] = json.dumps(value)
        else:
            out[key] = value
    return out


def write_json(path: str | Path, data) -> Path:
    """Write JSON atomically."""
    from pidrobust._files import atomic_write

    atomic_write(path, lambda f: f.write(json.dumps(jsonable(data), indent=1)))
    return Path(path)


def write_figure(path: str | Path, fig) -> Path:
    """Save a matplotlib Figure as PNG at print resolution (``PRINT_DPI``), atomically."""
    from pidrobust._files import atomic_write
    from pidrobust.viz.plots import PRINT_DPI

    atomic_write(path, lambda f: fig.savefig(f, format="png", dpi=PRINT_DPI), binary=True)
    return Path(path)


def prepare_out(out: str | Path) -> Path:
    """The output directory, created if needed.

    Raises:
        ParameterError: ``out`` is a file or cannot be created.
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ParameterError(f"--out {str(out)!r} is a file; give a directory")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ParameterError(f"cannot create output directory {str(out)!r}: {exc.strerror or exc}") from None
    return out

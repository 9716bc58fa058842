"""A Scenario from plain data: the dictionary form used by sweeps, TOML files and the CLI.

Keys (all optional; defaults in ``DEFAULTS``):

    robot        "paper", an example-robot-data name or a URDF path
    controller   a name of pidrobust.controllers.CONTROLLERS
    kp, kv, gamma, m_hat, Kp, Ki, Kd     controller gains (number or list per joint)
    friction     "none|static|stribeck|dahl|lugre[:key=values,...]"  (see pidrobust.specs)
    disturbance  a spec string or a list of them (summed), e.g. "constant:-10,20"
    payload      "LINK:+10%", "LINK:KG" or "LINK:KG@x,y,z" (plant only), or null
    payload_kg   a point mass [kg] at the end-effector frame (plant only), convenient for sampling
    duration, dt, control_dt, log_every [s, s, s, steps]
    seed         seed of random disturbances and of the measurement noise
    noise, resolution   measurement noise std [rad] and encoder resolution [rad]
    torque_limit "urdf", a number or a list per joint, or null
    delay, stability_check   booleans

Robots are loaded once per process and plants with the same payload are shared, so a batch of
scenarios on one plant groups its dynamics calls.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from .exceptions import ParameterError

DEFAULTS = {
    "robot": "paper",
    "controller": "robust-pid",
    "friction": "none",
    "disturbance": None,
    "payload": None,
    "payload_kg": None,
    "duration": 20.0,
    "dt": 1e-4,
    "control_dt": None,
    "log_every": None,
    "seed": 0,
    "noise": 0.0,
    "resolution": 0.0,
    "torque_limit": None,
    "delay": False,
    "stability_check": True,
}
GAINS = {
    "robust-pid": ("kp", "kv", "gamma", "m_hat"),
    "computed-torque": ("kp", "kv"),
    "paper-eq5": ("kp", "kv"),
    "nonlinear-hinf": ("kp", "kv", "gamma"),
    "pid": ("Kp", "Ki", "Kd"),
    "pd-gravity": ("Kp", "Kd"),
}
ALL_GAINS = sorted({g for names in GAINS.values() for g in names})


@lru_cache(maxsize=16)
def _robot(source: str):
    from .robot import load_robot

    return load_robot(source)


@lru_cache(maxsize=16)
def _nominal(source: str):
    """The controllers' model: a copy with its own Data, never the plant object."""
    return _robot(source).copy()


@lru_cache(maxsize=256)
def _plant(source: str, payload: str | None, payload_kg: float | None):
    from .specs import apply_payload

    robot = _robot(source)
    plant = apply_payload(robot, payload)
    if payload_kg:
        plant = plant.with_payload(plant.end_effector_frame, float(payload_kg))
    return plant


def _gain(value):
    if isinstance(value, list | tuple):
        return np.array(value, dtype=float)
    return value


def build_scenario(spec: dict):
    """The :class:`~pidrobust.simulate.Scenario` described by ``spec`` (see the module doc).

    Raises:
        ParameterError: an unknown key (the message lists the valid ones) or an invalid value.
    """
    from . import paper
    from .controllers import make_controller
    from .simulate import Measurement, Scenario
    from .specs import parse_disturbance
    from .trajectory import default_reference

    unknown = set(spec) - set(DEFAULTS) - set(ALL_GAINS)
    if unknown:
        raise ParameterError(
            f"unknown scenario key(s) {sorted(unknown)}; valid: {sorted(set(DEFAULTS) | set(ALL_GAINS))}"
        )
    s = {**DEFAULTS, **spec}
    robot = _robot(str(s["robot"]))
    plant = _plant(str(s["robot"]), s["payload"], s["payload_kg"])
    name = s["controller"]
    if name not in GAINS:
        from .controllers import CONTROLLERS

        raise ParameterError(f"unknown controller {name!r}; valid names: {', '.join(CONTROLLERS)}")
    given = {k: _gain(spec[k]) for k in ALL_GAINS if spec.get(k) is not None}
    wrong = set(given) - set(GAINS[name])
    if wrong:
        raise ParameterError(f"controller {name!r} takes gains {list(GAINS[name])}, got {sorted(wrong)}")
    controller = make_controller(name, nominal=_nominal(str(s["robot"])), **given)
    trajectory = paper.trajectory() if robot.name == "paper" else default_reference(robot)
    measurement = None
    if s["noise"] or s["resolution"]:
        measurement = Measurement(q_noise=float(s["noise"]), q_resolution=float(s["resolution"]), seed=int(s["seed"]))
    limit = s["torque_limit"]
    if isinstance(limit, list | tuple):
        limit = np.array(limit, dtype=float)
    dt = float(s["dt"])
    log_every = int(s["log_every"]) if s["log_every"] else max(1, round(0.01 / dt))
    disturbance = s["disturbance"]
    return Scenario(
        plant,
        controller,
        trajectory,
        duration=float(s["duration"]),
        dt=dt,
        control_period=None if s["control_dt"] is None else float(s["control_dt"]),
        friction=_friction(s["friction"], robot),
        disturbance=parse_disturbance(disturbance, robot.nv, int(s["seed"])),
        delay=bool(s["delay"]),
        measurement=measurement,
        torque_limit=limit,
        log_every=log_every,
        stability_check=bool(s["stability_check"]),
        label=str(spec),
    )


@lru_cache(maxsize=256)
def _friction_cached(text: str, source: str):
    from .specs import parse_friction

    return parse_friction(text, _robot(source))


def _friction(text, robot):
    return _friction_cached(str(text), robot.description.source if robot.name != "paper" else "paper")

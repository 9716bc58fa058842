"""Designed gains as a per-joint PID a robot controller can run (ros2_controllers' ``pid_controller``).

A target such as ros2_controllers' ``pid_controller`` runs, per joint and at a fixed period,
``u = p e + i sum(e) dt + d de`` with ``e = q_ref - q`` [rad], ``de = v_ref - v`` [rad/s] (its
``reference_and_state_interfaces: [position, velocity]``), clamps ``u`` and freezes the integral
while clamped (``antiwindup_strategy: conditional_integration``, the simulator's anti-windup).
`gain_export` gives a controller's gains in that form, with what the form cannot hold:

- ``robust-pid`` (Eq. 8) and ``pid``: p = Kp, i = Ki, d = Kd exactly; the robust PID's
  acceleration feed-forward ``m_hat a_ref`` has no place in ``pid_controller`` (its
  ``feedforward_gain`` multiplies the position reference), so it is listed as not expressed;
- ``pd-gravity``: p, d exactly, the gravity term ``G^(q)`` is not expressed;
- the model-based laws (``computed-torque``, ``paper-eq5``, ``nonlinear-hinf``): their linear
  feedback ``(P, Ki, D)`` depends on ``M^(q)``; CHOICE: the diagonal at the home configuration
  is exported and the model terms (``M^(q) a_ref``, ``C^ v + G^``, the coupling and the
  configuration dependence of ``M^``) are listed as not expressed.

Units: p [N m/rad], i [N m/(rad s)], d [N m s/rad], effort limits [N m] (N and m for a
prismatic joint), periods [s].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pidrobust._checks import as_list, scalar
from pidrobust.control.laws import Controller
from pidrobust.exceptions import ParameterError, UnstableSettingsError
from pidrobust.model.robot import Robot

__all__ = ["NOT_EXPRESSED", "ROS_DISTROS", "UNITS", "GainExport", "gain_export"]

#: The units of every per-joint quantity of an export.
UNITS: dict[str, str] = {
    "p": "N m/rad",
    "i": "N m/(rad s)",
    "d": "N m s/rad",
    "effort_limit": "N m",
    "control_period": "s",
    "max_stable_period": "s",
    "update_rate": "Hz",
    "kp": "1/s^2",
    "kv": "1/s",
    "gamma": "1 (L2-gain parameter; k = 1/gamma^2 in N m s/rad)",
    "m_hat": "kg m^2",
    "k": "N m s/rad",
    "Kp": "N m/rad",
    "Ki": "N m/(rad s)",
    "Kd": "N m s/rad",
    "M_jj": "kg m^2",
}

_MODEL_TERMS = (
    "the model terms M^(q) a_ref and n^(q, v) = C^(q, v) v + G^(q) of the nominal model",
    "the coupling and configuration dependence of M^(q): p, i, d are the diagonal of the linear feedback "
    "at the home configuration",
)

#: Law name -> the terms of its torque that a per-joint PID cannot express (empty: exact).
NOT_EXPRESSED: dict[str, tuple[str, ...]] = {
    "robust-pid": (
        "the acceleration feed-forward m_hat * a_ref [N m] (Eq. 8's first term; pid_controller's "
        "feedforward_gain multiplies the position reference, not its acceleration): add it on the effort "
        "command from the trajectory source, or expect a larger tracking error while the arm accelerates",
    ),
    "pid": (),
    "pd-gravity": ("the gravity compensation G^(q) of the nominal model",),
    "computed-torque": _MODEL_TERMS,
    "paper-eq5": _MODEL_TERMS,
    "nonlinear-hinf": _MODEL_TERMS,
}

#: ROS 2 distributions whose pid_controller parameters `GainExport.ros2_control` knows:
#: ``humble`` (boolean ``antiwindup`` and the integral clamps), ``jazzy`` and newer
#: (``antiwindup_strategy``, output clamps ``u_clamp_*``).
ROS_DISTROS: tuple[str, ...] = ("humble", "jazzy", "kilted", "rolling")


@dataclass(frozen=True)
class GainExport:
    """One controller's gains as a per-joint PID for a robot; arrays have shape (nv,).

    Attributes:
        robot: the robot's name; joint_names: its nv joints.
        controller: the law's name (``pidrobust.control.laws.CONTROLLERS``).
        p [N m/rad], i [N m/(rad s)], d [N m s/rad]: the per-joint PID gains.
        control_period: the period the gains were designed or checked for [s].
        max_stable_period: the largest stable control period of these gains [s] (the
            simulator's rule ``period * lambda_max(M^-1 D) < 2``, ``< 1`` with ``delay``).
        effort_limit: the output clamp [N m], inf where unlimited, or None (no clamp).
        feedforward: the acceleration feed-forward gain ``m_hat`` [kg m^2] of the robust PID
            (not expressed by ``pid_controller``), or None.
        not_expressed: the law's terms a per-joint PID cannot hold (one sentence each).
        parameters: the law's own gains (``Controller.gains()``).
        design: the design's ``to_dict()`` when the gains were designed, else None.
        delay: whether the gains were checked for a one-period torque delay.
    """

    robot: str
    joint_names: tuple[str, ...]
    controller: str
    p: np.ndarray
    i: np.ndarray
    d: np.ndarray
    control_period: float
    max_stable_period: float
    effort_limit: np.ndarray | None
    feedforward: np.ndarray | None
    not_expressed: tuple[str, ...]
    parameters: dict
    design: dict | None = None
    delay: bool = False

    @property
    def exact(self) -> bool:
        """True when a per-joint PID runs this law exactly."""
        return not self.not_expressed

    @property
    def update_rate(self) -> int:
        """The controller manager's ``update_rate`` [Hz]: ``1 / control_period`` rounded."""
        return max(1, round(1.0 / self.control_period))

    def notes(self) -> list[str]:
        """Sentences about the export: the period, the stability margin and what is not expressed."""
        lines = [
            f"designed for a control period of {self.control_period * 1e3:.4g} ms (update_rate "
            f"{self.update_rate} Hz); stable up to {self.max_stable_period * 1e3:.4g} ms"
            + (" with a one-period delay" if self.delay else "")
        ]
        if not math.isclose(1.0 / self.update_rate, self.control_period, rel_tol=1e-9):
            lines.append(
                f"update_rate is an integer: {self.update_rate} Hz runs at {1e3 / self.update_rate:.4g} ms, "
                f"not {self.control_period * 1e3:.4g} ms"
            )
        lines += [f"not expressed: {term}" for term in self.not_expressed]
        return lines

    def to_dict(self) -> dict:
        """The whole export as plain data (JSON / YAML), with a ``units`` table."""
        return {
            "robot": self.robot,
            "controller": self.controller,
            "joint_names": list(self.joint_names),
            "control_period": self.control_period,
            "update_rate": self.update_rate,
            "max_stable_period": self.max_stable_period,
            "delay": self.delay,
            "pid": {"p": as_list(self.p), "i": as_list(self.i), "d": as_list(self.d)},
            "effort_limit": None
            if self.effort_limit is None
            else [float(x) if np.isfinite(x) else None for x in self.effort_limit],
            "acceleration_feedforward_m_hat": None if self.feedforward is None else as_list(self.feedforward),
            "exact": self.exact,
            "not_expressed": list(self.not_expressed),
            "parameters": self.parameters,
            "design": self.design,
            "units": {**UNITS, "effort_limit": "N m (null: unlimited)"},
        }

    def ros2_control(self, controller_name: str = "pid_controller", distro: str = "jazzy") -> dict:
        """Parameters of ros2_controllers' ``pid_controller`` (and the controller manager's
        ``update_rate``) as a dict to write as YAML.

        Args:
            controller_name: the controller's name in the controller manager.
            distro: one of `ROS_DISTROS` (the anti-windup parameters changed after Humble).
        """
        if distro not in ROS_DISTROS:
            raise ParameterError(f"unknown ROS 2 distribution {distro!r}; valid: {', '.join(ROS_DISTROS)}")
        if not controller_name or not str(controller_name).replace("_", "").isalnum():
            raise ParameterError(f"controller_name must be letters, digits and '_', got {controller_name!r}")
        limit = None if self.effort_limit is None else np.asarray(self.effort_limit, dtype=float)
        gains = {}
        for j, name in enumerate(self.joint_names):
            g = {"p": float(self.p[j]), "i": float(self.i[j]), "d": float(self.d[j]), "feedforward_gain": 0.0}
            u = math.inf if limit is None else float(limit[j])
            if distro == "humble":
                g.update(antiwindup=limit is not None, i_clamp_max=u, i_clamp_min=-u)
            else:
                g.update(
                    antiwindup_strategy="none" if limit is None else "conditional_integration",
                    u_clamp_max=u,
                    u_clamp_min=-u,
                    i_clamp_max=u,
                    i_clamp_min=-u,
                )
            gains[name] = g
        return {
            "controller_manager": {
                "ros__parameters": {
                    "update_rate": self.update_rate,
                    controller_name: {"type": "pid_controller/PidController"},
                }
            },
            controller_name: {
                "ros__parameters": {
                    "dof_names": list(self.joint_names),
                    "command_interface": "effort",
                    "reference_and_state_interfaces": ["position", "velocity"],
                    "gains": gains,
                }
            },
        }


def gain_export(
    controller: Controller,
    robot: Robot,
    control_period: float,
    *,
    max_stable_period: float,
    torque_limit: np.ndarray | None = None,
    design=None,
    delay: bool = False,
    configuration=None,
) -> GainExport:
    """The per-joint PID of ``controller`` on ``robot`` (see the module notes).

    Args:
        controller: a built-in law with its gains.
        robot: the arm the gains are for (its name, joint names and home configuration).
        control_period: the period the gains are for [s] > 0.
        max_stable_period: their largest stable period [s] (from the design or the simulator's
            stability rule); the export is refused when ``control_period`` is not below it.
        torque_limit: the output clamp per joint [N m], shape (nv,), or None.
        design: the `RobustPIDDesign` the gains came from, if any.
        delay: the gains were checked for a one-period delay.
        configuration: where model-based laws' linear feedback is taken [rad], shape (nq,)
            (default the robot's home).

    Raises:
        UnstableSettingsError: ``control_period >= max_stable_period``.
        ParameterError: a law this module does not know (a user subclass).
    """
    h = scalar(control_period, "control_period [s]", positive=True)
    limit = scalar(max_stable_period, "max_stable_period [s]", positive=True)
    if controller.name not in NOT_EXPRESSED:
        raise ParameterError(f"cannot export controller {controller.name!r}: known laws are {', '.join(NOT_EXPRESSED)}")
    if h >= limit:
        raise UnstableSettingsError(
            f"{controller.name} with these gains is stable only below {limit * 1e3:.4g} ms, not at a control "
            f"period of {h * 1e3:.4g} ms; export for a shorter period, or design softer gains (--auto-gains)",
            limit,
        )
    nv = robot.nv
    controller.check_joints(nv)
    q = robot.q_home if configuration is None else np.asarray(configuration, dtype=float)
    P, Ki, D = (np.diagonal(np.asarray(x, dtype=float)).copy() for x in controller.linear_feedback(q))
    effort = None
    if torque_limit is not None:
        effort = np.broadcast_to(np.asarray(torque_limit, dtype=float), (nv,)).copy()
    m_hat = getattr(controller, "m_hat", None) if controller.name == "robust-pid" else None
    return GainExport(
        robot=robot.name,
        joint_names=tuple(robot.joint_names),
        controller=controller.name,
        p=P,
        i=Ki,
        d=D,
        control_period=h,
        max_stable_period=limit,
        effort_limit=effort,
        feedforward=None if m_hat is None else np.broadcast_to(np.asarray(m_hat, dtype=float), (nv,)).copy(),
        not_expressed=NOT_EXPRESSED[controller.name],
        parameters=controller.gains(),
        design=None if design is None else design.to_dict(),
        delay=bool(delay),
    )

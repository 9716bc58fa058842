"""Designed gains as the per-joint PID a robot controller runs (ros2_controllers' ``pid_controller``).

``pid_controller`` with ``reference_and_state_interfaces: [position, velocity]`` and
``command_interface: effort`` sends, per joint at each update, ``ff + pid(e, de)`` with
``e = q_ref - q`` [rad or m] and the derivative on the velocity error ``de = v_ref - v``; its
``feedforward_gain`` multiplies the *velocity* reference (``values_dot``), once feed-forward is
switched on. How each ROS 2 release integrates, clamps and winds up is
`ROS2PID` (the ``ros2-pid`` law, which the simulator runs).
`gain_export` gives a controller's gains in that form, with what the form cannot hold:

- ``robust-pid`` (Eq. 8) and ``pid``: p = Kp, i = Ki, d = Kd exactly; the robust PID's
  acceleration feed-forward ``m_hat a_ref`` has no place in ``pid_controller`` (it has no
  acceleration feed-forward, and the joints' effort command interfaces it claims cannot be
  claimed by a second controller that would add it), so it is listed as not expressed;
- ``pd-gravity``: p, d exactly, the gravity term ``G^(q)`` is not expressed;
- the model-based laws (``computed-torque``, ``paper-eq5``, ``nonlinear-hinf``): their linear
  feedback ``(P, Ki, D)`` depends on ``M^(q)``; CHOICE: the diagonal at the home configuration
  is exported and the model terms (``M^(q) a_ref``, ``C^ v + G^``, the coupling and the
  configuration dependence of ``M^``) are listed as not expressed;
- ``ros2-pid``: itself, exactly.

Units: revolute joints p [N m/rad], i [N m/(rad s)], d [N m s/rad], clamps [N m]; prismatic
joints p [N/m], i [N/(m s)], d [N s/m], clamps [N]; periods [s].
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from pidrobust._checks import as_list, scalar
from pidrobust.control.gains import softer_gains
from pidrobust.control.laws import ROS2PID, ROS_DISTROS, Controller, release_strategy
from pidrobust.control.records import DROPPED, NOT_EXPRESSED
from pidrobust.exceptions import ParameterError, UnstableSettingsError
from pidrobust.model.robot import Robot

__all__ = [
    "NOT_EXPRESSED",
    "RELEASE_LIMITS",
    "ROS_DISTROS",
    "UNITS",
    "GainExport",
    "gain_export",
    "joint_kinds",
    "ros2_pid_law",
]

#: The units of the export's quantities (revolute joints; `PRISMATIC_UNITS` for prismatic ones).
UNITS: dict[str, str] = {
    "p": "N m/rad",
    "i": "N m/(rad s)",
    "d": "N m s/rad",
    "effort_limit": "N m",
    "max_abs_error": "rad",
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
#: The per-joint units of a prismatic joint.
PRISMATIC_UNITS: dict[str, str] = {
    "p": "N/m",
    "i": "N/(m s)",
    "d": "N s/m",
    "effort_limit": "N",
    "max_abs_error": "m",
    "m_hat": "kg",
}

#: Release -> what its pid_controller cannot express of an export, and what to do instead.
RELEASE_LIMITS: dict[str, tuple[str, ...]] = {
    "humble": (
        "Humble's pid_controller has no output clamp (control_toolbox 3.7 declares no u_clamp_max / "
        "u_clamp_min and no antiwindup_strategy; an undeclared key would be accepted silently and ignored): "
        "the effort command is not limited by the controller. Limit it in the hardware (the robot's driver or "
        "its ros2_control hardware component) to the joints' effort limits; this file clamps the integral "
        "term there (i_clamp_max / i_clamp_min with antiwindup: true). Jazzy and later clamp the output themselves",
    ),
    "jazzy": (),
    "kilted": (),
    "rolling": (),
}


def joint_kinds(robot: Robot) -> tuple[str, ...]:
    """``"prismatic"`` or ``"revolute"`` for each of the robot's nv joints (velocity order)."""
    kinds = ["revolute"] * robot.nv
    model = robot.model
    for j in range(1, model.njoints):
        joint = model.joints[j]
        if joint.shortname().startswith("JointModelP") and joint.nv == 1 and 0 <= joint.idx_v < robot.nv:
            kinds[joint.idx_v] = "prismatic"
    return tuple(kinds)


def ros2_pid_law(p, i, d, effort_limit=None, distro: str = "jazzy", antiwindup_strategy: str | None = None) -> ROS2PID:
    """The ``ros2-pid`` law of an exported file: gains p [N m/rad], i [N m/(rad s)], d [N m s/rad]
    (N/m, ... for prismatic joints), shape (nv,) or scalars, clamped at ``effort_limit`` [N m]
    (None or inf: unlimited) as `GainExport.ros2_control` writes it for ``distro``:
    ``u_clamp`` = ``i_clamp`` = the limit (Humble: ``i_clamp`` with ``antiwindup: true`` and no
    output clamp), feed-forward gain 0, the anti-windup ``antiwindup_strategy`` (default
    ``conditional_integration``)."""
    limit = np.inf if effort_limit is None else np.asarray(effort_limit, dtype=float)
    if release_strategy(distro, antiwindup_strategy) is None:  # Humble
        return ROS2PID(Kp=p, Ki=i, Kd=d, distro=distro, i_clamp=limit, antiwindup=True)
    return ROS2PID(
        Kp=p, Ki=i, Kd=d, distro=distro, u_clamp=limit, i_clamp=limit, antiwindup_strategy=antiwindup_strategy
    )


def _digits(a: float, b: float) -> tuple[str, str]:
    """``a`` and ``b`` with as few significant digits (>= 4) as tell them apart."""
    for n in range(4, 18):
        x, y = f"{a:.{n}g}", f"{b:.{n}g}"
        if x != y:
            return x, y
    return f"{a!r}", f"{b!r}"


@dataclass(frozen=True)
class GainExport:
    """One controller's gains as a per-joint PID for a robot; arrays have shape (nv,).

    Attributes:
        robot: the robot's name; joint_names: its nv joints; joint_kinds: "revolute" or
            "prismatic" per joint (units: see the module notes).
        controller: the law's name (``pidrobust.control.laws.CONTROLLERS``).
        p [N m/rad], i [N m/(rad s)], d [N m s/rad]: the per-joint PID gains.
        control_period: the period the gains were designed or checked for [s].
        max_stable_period: the largest stable control period of these gains [s] (the
            simulator's rule ``period * lambda_max(M^-1 D) < 2``, ``< 1`` with ``delay``).
        effort_limit: the output clamp [N m], inf where unlimited, or None (no clamp).
        acceleration_feedforward: the acceleration feed-forward gain ``m_hat`` [kg m^2] of the robust PID
            (not expressed by ``pid_controller``), or None.
        not_expressed: the law's terms a per-joint PID cannot hold (one sentence each).
        parameters: the law's own gains (``Controller.gains()``).
        design: the design's ``to_dict()`` when the gains were designed, else None.
        delay: whether the gains were checked for a one-period delay.
        distro: the ROS 2 release the file and the ``as_exported`` run are for.
        antiwindup_strategy: the strategy written (Jazzy on; None: ``conditional_integration``).
        left_out: joints of the robot not in the export (finger / gripper joints, locked).
        as_exported, full_law: max |e| per joint [rad or m] of the scenario run with the exported
            controller (the ``ros2-pid`` law of ``distro``) and with the full designed law, or None
            (not simulated; inf: the run diverged).
        simulation: how those runs were made (duration, dt, reference, ...), or None.
        tolerance: [rad] the cost of what is not expressed beyond which the export warns.
        flags: the design's ``FLAG <joint>: ...`` lines (`RobustPIDDesign.flag_lines`, what
            ``pidrobust simulate`` prints under its design table).
        run_warnings: settings of the scenario that do nothing on some joints, and where a
            reference file leaves the joint limits (`pidrobust.sim.no_effect.run_warnings`, what
            ``pidrobust simulate`` warns with).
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
    acceleration_feedforward: np.ndarray | None
    not_expressed: tuple[str, ...]
    parameters: dict
    design: dict | None = None
    delay: bool = False
    joint_kinds: tuple[str, ...] = ()
    distro: str = "jazzy"
    antiwindup_strategy: str | None = None
    left_out: tuple[str, ...] = ()
    as_exported: np.ndarray | None = None
    full_law: np.ndarray | None = None
    simulation: dict | None = None
    tolerance: float | None = None
    flags: tuple[str, ...] = ()
    run_warnings: tuple[str, ...] = ()

    @property
    def feedforward(self) -> np.ndarray | None:
        """The former name of `acceleration_feedforward` (deprecated, for one release: ``feedforward``
        is `ROS2PID`'s switch of pid_controller's velocity feed-forward)."""
        warnings.warn(
            "GainExport.feedforward is deprecated: use GainExport.acceleration_feedforward (m_hat [kg m^2])",
            DeprecationWarning,
            stacklevel=2,
        )
        return self.acceleration_feedforward

    @property
    def exact(self) -> bool:
        """True when a per-joint PID runs this law exactly."""
        return not self.not_expressed

    @property
    def update_rate(self) -> int:
        """The controller manager's ``update_rate`` [Hz]: ``1 / control_period`` rounded."""
        return max(1, round(1.0 / self.control_period))

    def kind(self, j: int) -> str:
        """Joint j's kind, "revolute" or "prismatic"."""
        return self.joint_kinds[j] if self.joint_kinds else "revolute"

    def unit(self, key: str, j: int) -> str:
        """The unit of the per-joint quantity ``key`` (p, i, d, effort_limit, max_abs_error) of joint j."""
        return (PRISMATIC_UNITS if self.kind(j) == "prismatic" else UNITS)[key]

    def ros2_law(self) -> ROS2PID:
        """The ``ros2-pid`` law the exported file describes (what ``as_exported`` simulates)."""
        return ros2_pid_law(self.p, self.i, self.d, self.effort_limit, self.distro, self.antiwindup_strategy)

    def release_notes(self) -> list[str]:
        """What the release cannot express, and what to do instead (one sentence each)."""
        return list(RELEASE_LIMITS[self.distro])

    def warnings(self) -> list[str]:
        """What ``pidrobust simulate`` warns with for these settings (`run_warnings`, then the
        design's `flags`), then the joints whose exported controller tracks worse than the full law
        by more than the tolerance."""
        out = [*self.run_warnings, *self.flags]
        if self.as_exported is None or self.full_law is None or self.tolerance is None:
            return out
        for j, name in enumerate(self.joint_names):
            a, f = float(self.as_exported[j]), float(self.full_law[j])
            if not a - f > self.tolerance:
                continue
            unit = self.unit("max_abs_error", j)
            what = DROPPED.get(self.controller, "pid_controller's integral and anti-windup rules")
            out.append(
                f"{name}: the exported controller (without {what}) tracks to max|e| = {a:.3g} {unit}, the full "
                f"{self.controller} law to {f:.3g} {unit}: {a - f:.3g} {unit} more, beyond the tolerance "
                f"{self.tolerance:.3g}"
            )
        return out

    def notes(self) -> list[str]:
        """Sentences about the export: the period, the stability margin, the joints left out,
        what the release and the form cannot express, and the simulated errors."""
        lines = [
            f"designed for a control period of {self.control_period * 1e3:.4g} ms (update_rate "
            f"{self.update_rate} Hz); stable up to {self.max_stable_period * 1e3:.4g} ms"
            + (" with a one-period delay" if self.delay else "")
        ]
        if not math.isclose(1.0 / self.update_rate, self.control_period, rel_tol=1e-9):
            runs, asked = _digits(1e3 / self.update_rate, self.control_period * 1e3)
            lines.append(f"update_rate is an integer: {self.update_rate} Hz runs at {runs} ms, not {asked} ms")
        if self.left_out:
            lines.append(
                f"left out: {', '.join(self.left_out)} (finger / gripper joints, held at their home value in the "
                "design and the runs; they belong to a gripper controller; --include-fingers exports them)"
            )
        lines += self.release_notes()
        lines += [f"not expressed: {term}" for term in self.not_expressed]
        if self.as_exported is not None and self.full_law is not None:
            sim = self.simulation or {}
            lines.append(
                f"simulated ({sim.get('duration', float('nan')):g} s of the reference at dt = "
                f"{sim.get('dt', float('nan')):g} s, max|e| per joint [rad; m for prismatic joints]): as exported "
                f"(pid_controller as {self.distro} runs it) {_figures(self.as_exported)}; full {self.controller} "
                f"law {_figures(self.full_law)}"
            )
        return lines

    def to_dict(self) -> dict:
        """The whole export as plain data (JSON / YAML), with a ``units`` table."""
        return {
            "robot": self.robot,
            "controller": self.controller,
            "joint_names": list(self.joint_names),
            "joint_kinds": [self.kind(j) for j in range(len(self.joint_names))],
            "left_out_joints": list(self.left_out),
            "ros_distro": self.distro,
            "control_period": self.control_period,
            "update_rate": self.update_rate,
            "max_stable_period": self.max_stable_period,
            "delay": self.delay,
            "pid": {"p": as_list(self.p), "i": as_list(self.i), "d": as_list(self.d)},
            "effort_limit": None
            if self.effort_limit is None
            else [float(x) if np.isfinite(x) else None for x in self.effort_limit],
            "acceleration_feedforward_m_hat": None
            if self.acceleration_feedforward is None
            else as_list(self.acceleration_feedforward),
            "exact": self.exact,
            "not_expressed": list(self.not_expressed),
            "release_limits": self.release_notes(),
            "as_exported": {"max_abs_error": _json_errors(self.as_exported)},
            "full_law": {"max_abs_error": _json_errors(self.full_law)},
            "simulation": self.simulation,
            "warnings": self.warnings(),
            "parameters": self.parameters,
            "design": self.design,
            "units": {
                **UNITS,
                "effort_limit": "N m (null: unlimited)",
                "max_abs_error": "rad (null: not simulated or diverged)",
                "prismatic joints": PRISMATIC_UNITS,
            },
        }

    def ros2_control(self, controller_name: str = "pid_controller", distro: str | None = None) -> dict:
        """Parameters of ros2_controllers' ``pid_controller`` (and the controller manager's
        ``update_rate``) as a dict to write as YAML: only keys the release declares.

        Args:
            controller_name: the controller's name in the controller manager.
            distro: one of `ROS_DISTROS` (default the export's; another one is refused when
                the export holds simulated errors, which are the release's).
        """
        distro = self.distro if distro is None else distro
        strategy = release_strategy(distro, None if distro == "humble" else self.antiwindup_strategy)
        if distro != self.distro and self.as_exported is not None:
            raise ParameterError(
                f"this export was simulated for {self.distro}, not {distro}: export again with that distribution"
            )
        if not controller_name or not str(controller_name).replace("_", "").isalnum():
            raise ParameterError(f"controller_name must be letters, digits and '_', got {controller_name!r}")
        limit = None if self.effort_limit is None else np.asarray(self.effort_limit, dtype=float)
        gains = {}
        for j, name in enumerate(self.joint_names):
            g = {"p": float(self.p[j]), "i": float(self.i[j]), "d": float(self.d[j])}
            u = math.inf if limit is None else float(limit[j])
            if distro == "humble":
                g.update(i_clamp_max=u, i_clamp_min=-u, antiwindup=True)
            else:
                g.update(u_clamp_max=u, u_clamp_min=-u, i_clamp_max=u, i_clamp_min=-u, antiwindup_strategy=strategy)
                if strategy == "legacy":
                    g["antiwindup"] = True
            g["feedforward_gain"] = 0.0
            gains[name] = g
        params = {
            "dof_names": list(self.joint_names),
            "command_interface": "effort",
            "reference_and_state_interfaces": ["position", "velocity"],
        }
        if distro == "jazzy":
            params["enable_feedforward"] = False
        params["gains"] = gains
        return {
            "controller_manager": {
                "ros__parameters": {
                    "update_rate": self.update_rate,
                    controller_name: {"type": "pid_controller/PidController"},
                }
            },
            controller_name: {"ros__parameters": params},
        }


def _figures(x) -> str:
    return "[" + ", ".join("diverged" if not np.isfinite(v) else f"{v:.3g}" for v in np.asarray(x, dtype=float)) + "]"


def _json_errors(x) -> list | None:
    if x is None:
        return None
    return [float(v) if np.isfinite(v) else None for v in np.asarray(x, dtype=float)]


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
    distro: str = "jazzy",
    antiwindup_strategy: str | None = None,
    left_out: tuple[str, ...] = (),
) -> GainExport:
    """The per-joint PID of ``controller`` on ``robot`` (see the module notes).

    Args:
        controller: a built-in law with its gains.
        robot: the arm the gains are for (its name, joint names and kinds, home configuration).
        control_period: the period the gains are for [s] > 0.
        max_stable_period: their largest stable period [s] (from the design or the simulator's
            stability rule); the export is refused when ``control_period`` is not below it.
        torque_limit: the output clamp per joint [N m], shape (nv,), or None.
        design: the `RobustPIDDesign` the gains came from, if any.
        delay: the gains were checked for a one-period delay.
        configuration: where model-based laws' linear feedback is taken [rad], shape (nq,)
            (default the robot's home).
        distro: the ROS 2 release (`ROS_DISTROS`); antiwindup_strategy: its strategy
            (Jazzy on; default ``conditional_integration``).
        left_out: joints of the full robot that are not exported (locked fingers).

    Raises:
        UnstableSettingsError: ``control_period >= max_stable_period``.
        ParameterError: a law this module does not know (a user subclass), an unknown release or
            a strategy the release does not have.
    """
    h = scalar(control_period, "control_period [s]", positive=True)
    limit = scalar(max_stable_period, "max_stable_period [s]", positive=True)
    if controller.name not in NOT_EXPRESSED:
        raise ParameterError(f"cannot export controller {controller.name!r}: known laws are {', '.join(NOT_EXPRESSED)}")
    release_strategy(distro, antiwindup_strategy)
    if h >= limit:
        raise UnstableSettingsError(
            f"{controller.name} with these gains is stable only below {limit * 1e3:.4g} ms, not at a control "
            f"period of {h * 1e3:.4g} ms; export for a shorter period, or softer gains ({softer_gains(controller.name)})",
            limit,
        )
    nv = robot.nv
    controller.check_joints(nv)
    q = robot.q_home if configuration is None else np.asarray(configuration, dtype=float)
    P, Ki, D = (
        np.broadcast_to(np.diagonal(np.asarray(x, dtype=float)), (nv,)).copy() for x in controller.linear_feedback(q)
    )
    effort = None if torque_limit is None else np.broadcast_to(np.asarray(torque_limit, dtype=float), (nv,)).copy()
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
        acceleration_feedforward=None
        if m_hat is None
        else np.broadcast_to(np.asarray(m_hat, dtype=float), (nv,)).copy(),
        not_expressed=NOT_EXPRESSED[controller.name],
        parameters=controller.gains(),
        design=None if design is None else design.to_dict(),
        flags=() if design is None else tuple(design.flag_lines()),
        delay=bool(delay),
        joint_kinds=joint_kinds(robot),
        distro=distro,
        antiwindup_strategy=antiwindup_strategy,
        left_out=tuple(left_out),
    )

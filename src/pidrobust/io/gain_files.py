"""Gain files: a design exported for a robot controller (ros2_control) or as data (JSON, YAML).

`export_from_spec` builds the scenario of a spec exactly as ``pidrobust simulate`` would
(the same robot, locks, reference, preset or designed gains) and turns its controller into a
`GainExport`; `render` writes it as text and
`write_gains` to a file (atomic).

Formats (`FORMATS`):
- ``ros2-control``: a parameter file for ros2_controllers' ``pid_controller`` of one ROS 2
  release (``controller_manager.ros__parameters.update_rate`` and ``<name>.ros__parameters``:
  dof_names, command_interface ``effort``, ``reference_and_state_interfaces: [position,
  velocity]``, per joint ``p, i, d``, the clamps and anti-windup keys that release declares),
  with a comment header saying what it was designed for, how that release computes the effort,
  what it and the per-joint form cannot express, and the simulated max |e| with the exported
  controller and with the full law;
- ``json`` / ``yaml``: the whole export (gains, design, notes, units).
"""

from __future__ import annotations

import dataclasses
import json
import os
import textwrap
from pathlib import Path

import numpy as np
import yaml

from pidrobust._files import atomic_write
from pidrobust.control.export import GainExport, gain_export
from pidrobust.exceptions import ParameterError

__all__ = ["FORMATS", "export_from_spec", "render", "write_gains"]

#: The formats of `render`; the file suffix of each.
FORMATS: dict[str, str] = {"ros2-control": ".yaml", "json": ".json", "yaml": ".yaml"}


def export_from_spec(
    spec: dict,
    *,
    distro: str = "jazzy",
    antiwindup_strategy: str | None = None,
    include_fingers: bool = False,
    simulate: bool = True,
) -> GainExport:
    """The gains of the controller a scenario spec describes (``build_scenario``'s keys), for
    ros2_controllers' ``pid_controller`` of the ROS 2 release ``distro``.

    The control period is the spec's ``control_period`` (else its ``dt``) [s]; ``torque_limit``
    becomes the output clamp. The stable period is the design's (designed gains) or the
    simulator's rule along the spec's reference. Finger / gripper joints are locked at their home
    value and left out (they belong to a gripper controller) unless ``include_fingers``.

    With ``simulate``, the spec's scenario runs twice, logging every step (unless the spec sets
    ``log_every``): with the exported controller (the ``ros2-pid`` law of ``distro``, see
    `GainExport.ros2_law`; equal to ``simulate`` of the spec with ``controller="ros2-pid"``,
    the exported ``Kp, Ki, Kd`` and ``ros_distro``) and with the full law; their max |e| per joint
    are the export's ``as_exported`` and ``full_law`` (inf where a run diverged).

    Raises:
        UnstableSettingsError: the gains are not stable at the control period.
        ParameterError: a bad spec (as `build_scenario`).
    """
    from pidrobust.control.design import DEFAULT_TOLERANCE
    from pidrobust.dynamics.stability import stability_limit
    from pidrobust.io.scenario_spec import build_scenario
    from pidrobust.plant.limits import parse_torque_limit
    from pidrobust.sim.no_effect import run_warnings

    spec, left_out = _fingers(spec, include_fingers)
    run_spec = {**spec, "stability_check": False}
    if run_spec.get("log_every") is None:
        run_spec["log_every"] = 1
    scenario, design = build_scenario(run_spec, with_design=True)
    robot = scenario.plant
    period = scenario.control_period if scenario.control_period is not None else scenario.dt
    if design is not None:
        stable = design.max_stable_period
    else:
        stable = stability_limit(robot, scenario.controller, scenario.trajectory, scenario.duration, scenario.delay)
    limit = parse_torque_limit(
        scenario.torque_limit, robot.nv, robot.effort_limit, robot_name=robot.name, no_effort_limit_is_unlimited=True
    )
    if isinstance(scenario.torque_limit, str):  # "urdf": the runs as exported: unlimited where the URDF gives no limit
        unlimited = limit is None or not np.any(np.isfinite(limit))
        scenario = dataclasses.replace(scenario, torque_limit=None if unlimited else limit)
    export = gain_export(
        scenario.controller,
        robot,
        period,
        max_stable_period=stable,
        torque_limit=limit,
        design=design,
        delay=scenario.delay,
        distro=distro,
        antiwindup_strategy=antiwindup_strategy,
        left_out=left_out,
    )
    export = dataclasses.replace(export, run_warnings=run_warnings(scenario, spec.get("trajectory")))
    if not simulate:
        return export
    tolerance = spec.get("tolerance")
    full = _max_error(scenario)
    exported = _max_error(dataclasses.replace(scenario, controller=export.ros2_law()))
    return dataclasses.replace(
        export,
        as_exported=exported,
        full_law=full,
        tolerance=DEFAULT_TOLERANCE if tolerance is None else float(tolerance),
        simulation={
            "duration": scenario.duration,
            "dt": scenario.dt,
            "control_period": period,
            "log_every": scenario.log_every,
            "reference": scenario.trajectory.describe(),
            "torque_limit": None if limit is None else [float(x) if np.isfinite(x) else None for x in limit],
            "as_exported": f"controller ros2-pid (pid_controller, {distro}) with the exported gains and clamps",
            "full_law": f"controller {scenario.controller.name} as designed",
        },
    )


def _fingers(spec: dict, include: bool) -> tuple[dict, tuple[str, ...]]:
    """The spec with the finger / gripper joints locked (unless ``include``) and their names."""
    from pidrobust.io import scenario_spec
    from pidrobust.model.loader import gripper_joints

    s = scenario_spec.check_spec(spec)
    if include:
        return {**spec, "lock_fingers": False}, ()
    robot = scenario_spec.spec_robot(s["robot"], lock=spec.get("lock"), armature=spec.get("armature"))
    fingers = tuple(name for name in gripper_joints(robot) if name not in dict(s["lock"]))
    if not fingers:
        return spec, ()
    if isinstance(s["robot"], str):
        return {**spec, "lock_fingers": True}, fingers
    raise ParameterError(
        f"robot {robot.name!r} has finger / gripper joints {list(fingers)}: pass its source (a name or URDF path) to "
        "lock them, or include_fingers=True"
    )


def _max_error(scenario) -> np.ndarray:
    """max |e| per joint [rad or m] of a run of ``scenario``; inf on every joint when it diverges."""
    from pidrobust.exceptions import SimulationDiverged
    from pidrobust.sim.simulate import simulate

    try:
        return np.asarray(simulate(scenario).metrics().max_abs_error, dtype=float)
    except SimulationDiverged:
        return np.full(scenario.plant.nv, np.inf)


#: Release -> how its pid_controller forms the effort (the header's formula lines).
_FORMULA: dict[str, tuple[str, ...]] = {
    "humble": (
        "humble (control_toolbox 3.7): I += dt e first (this update's error included), i_term = i I with I held "
        "within +-i_clamp / i (antiwindup: true); effort = p e + i_term + d de, not clamped",
        "feed-forward (feedforward_gain * v_ref, the velocity reference values_dot) only after the "
        "~/set_feedforward_control service switches it on; feedforward_gain 0 here",
    ),
    "jazzy": (
        "jazzy (control_toolbox >= 4.5): effort = clamp(p e + i_term + d de, +-u_clamp), i_term = sum of dt i e "
        "over the errors up to the previous update, held within +-i_clamp; conditional_integration skips an error "
        "only while the output is clamped and the error pushes further into saturation",
        "feed-forward (feedforward_gain * v_ref, the velocity reference values_dot, added after the clamp) only "
        "with enable_feedforward: true; feedforward_gain 0 here",
    ),
}
_FORMULA["kilted"] = _FORMULA["rolling"] = (
    _FORMULA["jazzy"][0].replace("jazzy (control_toolbox >= 4.5)", "kilted and rolling (control_toolbox 5, 6)"),
    "feed-forward: feedforward_gain * v_ref (the velocity reference values_dot, added after the clamp) whenever "
    "the gain is non-zero; feedforward_gain 0 here",
)


def _header(export: GainExport, fmt: str, distro: str) -> str:
    lines = [
        f"pidrobust export --format {fmt}: {export.controller} gains for {export.robot!r} "
        f"({len(export.joint_names)} joints), pid_controller of ROS 2 {distro}",
        *export.notes(),
        *export.warnings(),
    ]
    if fmt == "ros2-control":
        prismatic = [n for j, n in enumerate(export.joint_names) if export.kind(j) == "prismatic"]
        lines += [
            "e = q_ref - q [rad or m], de = v_ref - v (the D term acts on the velocity error: "
            "reference_and_state_interfaces [position, velocity])",
            *_FORMULA[distro],
            "units: revolute joints p [N m/rad], i [N m/(rad s)], d [N m s/rad], clamps [N m]"
            + (
                f"; prismatic joints ({', '.join(prismatic)}) p [N/m], i [N/(m s)], d [N s/m], clamps [N]"
                if prismatic
                else ""
            )
            + "; .inf: unlimited",
            "pid_controller claims the effort command interface of every joint in dof_names: no other controller "
            "can claim them while it runs",
        ]
    return "".join(f"# {part}\n" for line in lines for part in textwrap.wrap(line, 98, subsequent_indent="  "))


def render(export: GainExport, fmt: str, *, controller_name: str = "pid_controller", distro: str | None = None) -> str:
    """``export`` as the text of format ``fmt`` (one of `FORMATS`).

    Args:
        controller_name, distro: for ``ros2-control`` (see
            `ros2_control`; default the export's release).
    """
    if fmt not in FORMATS:
        raise ParameterError(f"unknown export format {fmt!r}; valid: {', '.join(FORMATS)}")
    if fmt == "json":
        return json.dumps(export.to_dict(), indent=2, allow_nan=False) + "\n"
    distro = export.distro if distro is None else distro
    if fmt == "ros2-control" and distro != export.distro:
        export.ros2_control(controller_name, distro)  # refused when the export was simulated for its own release
        export = dataclasses.replace(export, distro=distro)
    data = export.ros2_control(controller_name, distro) if fmt == "ros2-control" else export.to_dict()
    return _header(export, fmt, distro) + yaml.safe_dump(data, sort_keys=False, default_flow_style=False, width=100)


def write_gains(export: GainExport, path: str | os.PathLike, fmt: str, **options) -> Path:
    """Write `render` of ``export`` to ``path`` atomically; returns the path."""
    text = render(export, fmt, **options)
    path = Path(path)
    atomic_write(path, lambda f: f.write(text))
    return path

"""Gain files: a design exported for a robot controller (ros2_control) or as data (JSON, YAML).

`export_from_spec` builds the scenario of a spec exactly as ``pidrobust simulate`` would
(the same robot, locks, reference, preset or designed gains) and turns its controller into a
`GainExport`; `render` writes it as text and
`write_gains` to a file (atomic).

Formats (`FORMATS`):
- ``ros2-control``: a parameter file for ros2_controllers' ``pid_controller``
  (``controller_manager.ros__parameters.update_rate`` and ``<name>.ros__parameters``: dof_names,
  command_interface ``effort``, ``reference_and_state_interfaces: [position, velocity]``, per
  joint ``p, i, d``, clamps and anti-windup), with a comment header saying what it was designed
  for and which terms of the law it does not express;
- ``json`` / ``yaml``: the whole export (gains, design, notes, units).
"""

from __future__ import annotations

import json
import os
import textwrap
from pathlib import Path

import yaml

from pidrobust._files import atomic_write
from pidrobust.control.export import GainExport, gain_export
from pidrobust.exceptions import ParameterError

__all__ = ["FORMATS", "export_from_spec", "render", "write_gains"]

#: The formats of `render`; the file suffix of each.
FORMATS: dict[str, str] = {"ros2-control": ".yaml", "json": ".json", "yaml": ".yaml"}


def export_from_spec(spec: dict) -> GainExport:
    """The gains of the controller a scenario spec describes (``build_scenario``'s keys).

    The control period is the spec's ``control_dt`` (else its ``dt``) [s]; ``torque_limit``
    becomes the output clamp. The stable period is the design's (designed gains) or the
    simulator's rule along the spec's reference.

    Raises:
        UnstableSettingsError: the gains are not stable at the control period.
        ParameterError: a bad spec (as `build_scenario`).
    """
    from pidrobust.dynamics.stability import stability_limit
    from pidrobust.io.scenario_spec import build_scenario
    from pidrobust.plant.limits import parse_torque_limit

    scenario, design = build_scenario({**spec, "stability_check": False}, with_design=True)
    robot = scenario.plant
    period = scenario.control_period if scenario.control_period is not None else scenario.dt
    if design is not None:
        stable = design.max_stable_period
    else:
        stable = stability_limit(robot, scenario.controller, scenario.trajectory, scenario.duration, scenario.delay)
    limit = parse_torque_limit(
        scenario.torque_limit, robot.nv, robot.effort_limit, robot_name=robot.name, no_effort_limit_is_unlimited=True
    )
    return gain_export(
        scenario.controller,
        robot,
        period,
        max_stable_period=stable,
        torque_limit=limit,
        design=design,
        delay=scenario.delay,
    )


def _header(export: GainExport, fmt: str) -> str:
    lines = [
        f"pidrobust export --format {fmt}: {export.controller} gains for {export.robot!r} "
        f"({len(export.joint_names)} joints)",
        *export.notes(),
    ]
    if fmt == "ros2-control":
        lines += [
            "e = q_ref - q [rad], de = v_ref - v [rad/s]; effort = p e + i sum(e dt) + d de [N m]",
            "units: p [N m/rad], i [N m/(rad s)], d [N m s/rad], clamps [N m]; .inf: unlimited",
        ]
    return "".join(f"# {part}\n" for line in lines for part in textwrap.wrap(line, 98, subsequent_indent="  "))


def render(export: GainExport, fmt: str, *, controller_name: str = "pid_controller", distro: str = "jazzy") -> str:
    """``export`` as the text of format ``fmt`` (one of `FORMATS`).

    Args:
        controller_name, distro: for ``ros2-control`` (see
            `ros2_control`).
    """
    if fmt not in FORMATS:
        raise ParameterError(f"unknown export format {fmt!r}; valid: {', '.join(FORMATS)}")
    if fmt == "json":
        return json.dumps(export.to_dict(), indent=2, allow_nan=False) + "\n"
    data = export.ros2_control(controller_name, distro) if fmt == "ros2-control" else export.to_dict()
    return _header(export, fmt) + yaml.safe_dump(data, sort_keys=False, default_flow_style=False, width=100)


def write_gains(export: GainExport, path: str | os.PathLike, fmt: str, **options) -> Path:
    """Write `render` of ``export`` to ``path`` atomically; returns the path."""
    text = render(export, fmt, **options)
    path = Path(path)
    atomic_write(path, lambda f: f.write(text))
    return path

"""Write an identification's ``model.toml`` (read back by `pidrobust.model.identified`) and its URDF."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from pidrobust.identify import friction_fit
from pidrobust.model.identified import FORMAT

__all__ = ["model_toml", "identified_urdf"]


def _value(x) -> str:
    """A TOML value: a number, text, or a (nested) list of them."""
    if isinstance(x, str):
        return '"' + x.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, np.ndarray | list | tuple):
        return "[" + ", ".join(_value(v) for v in x) + "]"
    x = float(x)
    if math.isnan(x):
        return "nan"
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return repr(x)


def _table(name: str, items: dict) -> list[str]:
    return [f"\n[{name}]"] + [f"{k} = {_value(v)}" for k, v in items.items()]


def model_toml(identification) -> str:
    """The TOML text of an `pidrobust.identify.Identification` (format in `pidrobust.model.identified`)."""
    f, robot = identification.fitted, identification.robot
    nv = robot.nv
    lines = [
        "# pidrobust identified model: load with load_robot(SRC, model=...) or --model",
        f"format = {_value(FORMAT)}",
        f"robot = {_value(robot.description.source)}",
        f"joints = {_value(list(robot.joint_names))}",
        f"friction_form = {_value(f.settings.friction)}",
        f"constrained = {_value(f.settings.constrained)}",
        f"weighted = {_value(f.settings.weighted)}",
        f"dead_band = {_value(f.settings.dead_band)}",
        f"regularization = {_value(f.settings.regularization)}",
        f"condition_number = {_value(f.condition_number)}",
        f"active_constraints = {_value(list(f.active))}",
    ]
    for path, digest, role in identification.sources:
        lines += ["\n[[data]]", f"path = {_value(path)}", f"sha256 = {_value(digest)}", f"role = {_value(role)}"]
    lines += _table(
        "armature",
        {
            "values": f.armature if f.layout.armature else robot.armature,
            "se": f.parameter_se[f.layout.block("armature")] if f.layout.armature else np.zeros(nv),
            "fitted": f.layout.armature,
        },
    )
    lines += _table("offset", {"values": f.offset, "se": f.parameter_se[f.layout.block("offset")]})
    lines += _friction_tables(f) + _body_tables(identification)
    if f.payload is not None:
        p = f.payload
        lines += _table(
            "payload", {"link": p["link"], "mass": p["mass"], "com": p["com"], "inertia": p["inertia"], "se": p["se"]}
        )
    for name, res in identification.residuals.items():
        lines += _table(f"residuals.{name}", res)
    lines += ["\n# base parameters: the combinations the data identify"]
    for name, value, se in zip(f.base.names if f.base else (), f.base_values, f.base_se, strict=False):
        lines += ["\n[[base]]", f"name = {_value(name)}", f"value = {_value(value)}", f"se = {_value(se)}"]
    return "\n".join(lines) + "\n"


def _friction_tables(f) -> list[str]:
    """The TOML lines of the fitted friction: the linear table always, the fitted form's too."""
    lines = []
    linear = {"viscous": f.block("viscous"), "coulomb": f.block("coulomb")}
    if f.settings.friction == "viscous-coulomb":
        linear |= {"se_viscous": f.friction_se[:, 0], "se_coulomb": f.friction_se[:, 1]}
    lines += _table("friction.viscous-coulomb", linear)
    if f.settings.friction != "viscous-coulomb":
        names = friction_fit.PARAMETERS[f.settings.friction]
        table = {n: f.friction[:, k] for k, n in enumerate(names)}
        table |= {f"se_{n}": f.friction_se[:, k] for k, n in enumerate(names)}
        lines += _table(f"friction.{f.settings.friction}", table)
    return lines


def _body_tables(identification) -> list[str]:
    """The TOML lines of each body's identified inertial parameters (and readable copies)."""
    f, robot, lines = identification.fitted, identification.robot, []
    arm = identification.arm_inertias
    for b, link in enumerate(f.layout.bodies):
        Y = pin.Inertia.FromDynamicParameters(arm[b])
        se = f.parameter_se[10 * b : 10 * b + 10] if f.payload is None else np.full(10, np.nan)
        lines += _table(
            f'bodies."{link}"',
            {
                "joint": robot.model.names[b + 1],
                "parameters": arm[b],
                "se": se,
                "mass": Y.mass,
                "com": np.array(Y.lever),
                "inertia": np.array(Y.inertia),
            },
        )
    return lines


def identified_urdf(identification) -> str:
    """The robot's URDF text with the identified inertias: each body's change from the loaded model
    (payload included) goes to the body's first link, whose ``<inertial>`` becomes its own plus that
    change (a body of several links, fingers locked onto a hand, keeps its other links as they were)."""
    from pidrobust.identify.regressor import inertial_parameters
    from pidrobust.model.urdf import read_urdf, write_urdf

    robot = identification.robot
    urdf = read_urdf(robot.description.urdf_xml, robot.name)
    change = identification.fitted.inertias - inertial_parameters(robot).reshape(-1, 10)
    for b, link in enumerate(identification.fitted.layout.bodies):
        inertial = urdf.link_map[link].inertial if link in urdf.link_map else None
        if inertial is None:
            continue
        frame = robot.model.frames[robot.model.getFrameId(link)]
        R, c = inertial.origin[:3, :3], inertial.origin[:3, 3]
        own = frame.placement.act(pin.Inertia(float(inertial.mass), c, R @ inertial.inertia @ R.T))
        Y = frame.placement.actInv(pin.Inertia.FromDynamicParameters(own.toDynamicParameters() + change[b]))
        inertial.mass = float(Y.mass)
        inertial.origin = np.eye(4)
        inertial.origin[:3, 3] = Y.lever
        inertial.inertia = np.array(Y.inertia)
    return write_urdf(urdf)

"""URDF structure through yourdfpy's object model: the one place that reads and writes URDF.

Links, joints, inertials, limits, mimic and dynamics are read with ``yourdfpy`` (its
``URDF.robot`` dataclasses); the physical checks on top of them live in
`pidrobust.model.urdf_check`, Pinocchio builds the model from the same text.

What yourdfpy cannot do, and is done here with lxml (the XML library yourdfpy itself parses with):

- refuse a malformed or truncated file: ``yourdfpy.URDF.load`` silently "recovers" it, so the text
  is first parsed strictly;
- say where a non-numeric value is: yourdfpy raises a bare ``could not convert string to float``,
  so on that error the elements of each link and joint are searched for the attribute to name it.

yourdfpy 0.0.60 does not write ``<mimic>`` (its ``_write_joint`` leaves it out); `write_urdf`
adds it back with yourdfpy's own ``_write_mimic``, so a geared rotor survives a rewrite.
"""

from __future__ import annotations

import copy
import io
from typing import TYPE_CHECKING

from lxml import etree

from pidrobust.exceptions import RobotLoadError

if TYPE_CHECKING:  # yourdfpy imports trimesh (~0.6 s): imported when a URDF is first read, not with pidrobust
    import yourdfpy

__all__ = ["honours_mimic_by_default", "read_urdf", "robot_urdf", "urdf_name", "with_revolute_joints", "write_urdf"]

# Numeric attributes of the elements inside a <link> or <joint> that yourdfpy converts to floats.
_NUMERIC = {
    "mass": ("value",),
    "inertia": ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"),
    "origin": ("xyz", "rpy"),
    "axis": ("xyz",),
    "limit": ("effort", "velocity", "lower", "upper"),
    "mimic": ("multiplier", "offset"),
    "safety_controller": ("soft_lower_limit", "soft_upper_limit", "k_position", "k_velocity"),
    "calibration": ("rising", "falling"),
    "box": ("size",),
    "cylinder": ("radius", "length"),
    "sphere": ("radius",),
    "mesh": ("scale",),
}


def _strict_root(data: bytes, origin: str):
    try:
        root = etree.fromstring(data, parser=etree.XMLParser(remove_blank_text=True))
    except etree.XMLSyntaxError as exc:
        raise RobotLoadError(f"{origin}: malformed XML ({exc}); fix the file so it is valid XML") from None
    if root.tag != "robot":
        raise RobotLoadError(f"{origin}: the root element is <{root.tag}>, expected <robot>; is this a URDF file?")
    return root


def _locate_bad_value(root) -> str | None:
    """``"link 'l2' <mass>: value='abc' is not a number"`` for the first non-numeric value, or None."""
    for owner in root.iterchildren("link", "joint"):
        for element in owner.iter(*_NUMERIC):
            for attribute in _NUMERIC[element.tag]:
                raw = element.get(attribute)
                if raw is None:
                    continue
                try:
                    [float(x) for x in raw.split()]
                except ValueError:
                    where = f"{owner.tag} {owner.get('name', '?')!r} <{element.tag}>"
                    return f"{where}: {attribute}={raw!r} is not a number"
    return None


def read_urdf(text: str, origin: str) -> yourdfpy.URDF:
    """Parse URDF text into yourdfpy's object model (no scene graph, no mesh loaded).

    Args:
        text: the URDF XML.
        origin: where it came from (file name or "URDF text"), used in messages.

    Returns:
        A ``yourdfpy.URDF``; ``.robot.links`` and ``.robot.joints`` in file order, mesh file names as
        written in the file (``package://`` kept).

    Raises:
        RobotLoadError: malformed or truncated XML, a root element that is not ``<robot>``, a value
            that is not a number (naming the link or joint), or a structure yourdfpy cannot read.
    """
    import yourdfpy

    data = text.encode()
    root = _strict_root(data, origin)
    try:
        return yourdfpy.URDF.load(
            io.BytesIO(data),
            build_scene_graph=False,
            build_collision_scene_graph=False,
            load_meshes=False,
            load_collision_meshes=False,
            filename_handler=lambda name: name,
        )
    except (ValueError, KeyError, AttributeError, TypeError, IndexError) as exc:
        if isinstance(exc, ValueError):
            reason = _locate_bad_value(root) or f"yourdfpy cannot read it: {exc}"
        elif isinstance(exc, KeyError):
            reason = f"an element (<robot>, <link> or <joint>) has no {exc.args[0]!r} attribute"
        elif isinstance(exc, AttributeError):
            reason = "a required element is missing (each <joint> needs a <parent link=...> and a <child link=...>)"
        else:
            reason = f"yourdfpy cannot read its structure ({type(exc).__name__}: {exc})"
        raise RobotLoadError(f"{origin}: {reason}") from None


def urdf_name(urdf: yourdfpy.URDF) -> str:
    """The ``<robot name>`` of a parsed URDF (``"urdf"`` when empty)."""
    return urdf.robot.name or "urdf"


def honours_mimic_by_default(urdf: yourdfpy.URDF) -> bool:
    """True unless a ``<mimic>`` joint is prismatic (see `pidrobust.model.loader.load_robot`'s ``mimic``)."""
    return all(j.type in ("revolute", "continuous") for j in urdf.robot.joints if j.mimic is not None)


def with_revolute_joints(urdf: yourdfpy.URDF, names, lower: float = -1e9, upper: float = 1e9) -> yourdfpy.URDF:
    """A copy in which the continuous joints ``names`` are revolute joints with limits [lower, upper].

    URDF needs finite limits; the caller widens the model's limits to +-inf after building it. A
    joint without ``<limit>`` gets effort = velocity = 0 (none given), as Pinocchio reads it.
    """
    import yourdfpy

    out = copy.deepcopy(urdf)
    wanted = set(names)
    for joint in out.robot.joints:
        if joint.name in wanted and joint.type == "continuous":
            joint.type = "revolute"
            if joint.limit is None:
                joint.limit = yourdfpy.Limit(effort=0.0, velocity=0.0)
            joint.limit.lower, joint.limit.upper = float(lower), float(upper)
    return out


def write_urdf(urdf: yourdfpy.URDF) -> str:
    """URDF text of a yourdfpy model, ``<mimic>`` included.

    yourdfpy drops ``<transmission>`` and ``<gazebo>`` (neither changes the dynamics) and writes
    each origin from its 4x4 matrix (rpy re-derived: equal to ~1e-16).
    """
    tree = urdf.write_xml()
    elements = {el.get("name"): el for el in tree.getroot().iterchildren("joint")}
    for joint in urdf.robot.joints:
        if joint.mimic is not None:
            urdf._write_mimic(elements[joint.name], joint.mimic)  # yourdfpy's writer, which _write_joint skips
    return etree.tostring(tree, encoding="unicode", pretty_print=True)


def _joint_motion(joint, value: float):
    """The 4x4 motion of a revolute / prismatic joint at ``value`` [rad or m] about / along its axis."""
    import numpy as np
    import pinocchio as pin

    axis = np.asarray(joint.axis, dtype=float)
    axis = axis / np.linalg.norm(axis)
    out = np.eye(4)
    if joint.type == "prismatic":
        out[:3, 3] = axis * value
    else:
        out[:3, :3] = pin.exp3(axis * value)
    return out


def robot_urdf(robot) -> str:
    """URDF text of a `Robot` as it is now, written through yourdfpy.

    The robot's own URDF with every moving body replaced by the model's (so a payload, a mass scale
    or any other change of ``model.inertias`` is written) and its locked joints made fixed at their
    lock values. Each body goes on the child link of its joint (inertia about the centre of mass,
    in the joint frame); the links Pinocchio merged into that body through fixed joints become
    massless, so the file builds the same M(q), C(q, v) and G(q).

    Not written, because URDF has no element for them: gravity (Pinocchio's default is 9.81 m/s^2;
    the paper arm's is 9.8: pass ``gravity=`` when loading), rotor armature (``model.armature``) and
    the unbounded limits of unwrapped continuous joints (written as +-1e9).

    Raises:
        ParameterError: a joint mimics a locked joint (it cannot be written as fixed).
    """
    import numpy as np
    import yourdfpy

    from pidrobust.exceptions import ParameterError

    urdf = read_urdf(robot.description.urdf_xml, robot.name)
    joints = {j.name: j for j in urdf.robot.joints}
    locked = dict(robot.description.locked_joints)
    for joint in urdf.robot.joints:
        if joint.mimic is not None and joint.mimic.joint in locked and joint.name not in locked:
            raise ParameterError(
                f"joint {joint.name!r} mimics the locked joint {joint.mimic.joint!r}: lock both or neither "
                "to write this robot as a URDF"
            )
    for name, value in locked.items():
        joint = joints[name]
        origin = np.eye(4) if joint.origin is None else np.asarray(joint.origin, dtype=float)
        joint.origin = origin @ _joint_motion(joint, float(value))
        joint.type, joint.mimic = "fixed", None
    links = {link.name: link for link in urdf.robot.links}
    fixed_children: dict[str, list[str]] = {}
    for joint in urdf.robot.joints:
        if joint.type == "fixed":
            fixed_children.setdefault(joint.parent, []).append(joint.child)
    model = robot.model
    for k in range(1, model.njoints):
        child = joints[model.names[k]].child
        merged, stack = [], [child]
        while stack:
            name = stack.pop()
            merged.append(name)
            stack.extend(fixed_children.get(name, []))
        for name in merged:
            links[name].inertial = None
        body = model.inertias[k]
        if body.mass > 0.0 or np.any(body.inertia):
            origin = np.eye(4)
            origin[:3, 3] = body.lever
            links[child].inertial = yourdfpy.Inertial(
                origin=origin, mass=float(body.mass), inertia=np.array(body.inertia, dtype=float)
            )
    return write_urdf(urdf)

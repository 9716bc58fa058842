"""Physical sanity checks of a URDF, done before Pinocchio sees it.

Pinocchio's URDF parser accepts negative masses, non-positive-definite inertias and zero
joint axes, turns ``mass="abc"`` into a massless link, and reports its own failures with a
generic ``ValueError`` (the reason goes to stderr). These checks turn each of those into a
:class:`~pidrobust.exceptions.RobotLoadError` naming the link or joint and the problem.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np

from pidrobust.exceptions import RobotLoadError

_MOVING_JOINTS = ("revolute", "continuous", "prismatic")


def parse_urdf_xml(text: str, origin: str) -> ET.Element:
    """Parse URDF text and return its ``<robot>`` element.

    Args:
        text: the URDF XML.
        origin: where it came from (file name or "URDF text"), used in messages.

    Raises:
        RobotLoadError: malformed XML or a root element that is not ``<robot>``.
    """
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise RobotLoadError(f"{origin}: malformed XML ({exc}); fix the file so it is valid XML") from None
    if root.tag != "robot":
        raise RobotLoadError(f"{origin}: the root element is <{root.tag}>, expected <robot>; is this a URDF file?")
    return root


def _number(element: ET.Element, attribute: str, where: str) -> float:
    raw = element.get(attribute)
    if raw is None:
        raise RobotLoadError(f"{where}: attribute {attribute!r} is missing")
    try:
        value = float(raw)
    except ValueError:
        raise RobotLoadError(f"{where}: {attribute}={raw!r} is not a number") from None
    if not math.isfinite(value):
        raise RobotLoadError(f"{where}: {attribute}={raw!r} is not finite")
    return value


def _vector(raw: str, where: str, what: str) -> np.ndarray:
    try:
        values = np.array([float(x) for x in raw.split()])
    except ValueError:
        raise RobotLoadError(f"{where}: {what}={raw!r} is not a list of numbers") from None
    if values.shape != (3,) or not np.all(np.isfinite(values)):
        raise RobotLoadError(f"{where}: {what}={raw!r} must be three finite numbers")
    return values


def check_link_inertial(link: ET.Element) -> None:
    """Check one ``<link>``'s mass and inertia; links without ``<inertial>`` are massless and fine.

    Raises:
        RobotLoadError: mass not a positive finite number, or an inertia that is not
            symmetric positive definite or violates the triangle inequality.
    """
    name = link.get("name", "?")
    inertial = link.find("inertial")
    if inertial is None:
        return
    where = f"link {name!r}"
    mass_el = inertial.find("mass")
    if mass_el is None:
        raise RobotLoadError(f"{where}: <inertial> has no <mass>; add <mass value='...'/> in kg")
    mass = _number(mass_el, "value", f"{where} <mass>")
    inertia_el = inertial.find("inertia")
    if inertia_el is None:
        raise RobotLoadError(f"{where}: <inertial> has no <inertia>; give ixx, ixy, ixz, iyy, iyz, izz in kg m^2")
    c = {k: _number(inertia_el, k, f"{where} <inertia>") for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
    if mass == 0.0 and not any(c.values()):
        return  # an explicitly massless placeholder link (mass 0, inertia 0), common in real URDFs
    if mass <= 0.0:
        raise RobotLoadError(
            f"{where}: mass {mass:g} kg is not positive; a physical link has mass > 0 "
            "(for a massless link remove <inertial> or set the inertia to zero as well)"
        )
    inertia = np.array([[c["ixx"], c["ixy"], c["ixz"]], [c["ixy"], c["iyy"], c["iyz"]], [c["ixz"], c["iyz"], c["izz"]]])
    if mass > 0.0 and not inertia.any():
        return  # a point mass: the zero-size limit of a physical body (real URDFs use it)
    principal = np.linalg.eigvalsh(inertia)
    if principal[0] <= 0.0:
        raise RobotLoadError(
            f"{where}: inertia is not positive definite (principal moments {np.round(principal, 9).tolist()} "
            "kg m^2); every principal moment must be > 0"
        )
    tol = 1e-9 * principal.sum()
    if principal[0] + principal[1] < principal[2] - tol:
        raise RobotLoadError(
            f"{where}: inertia violates the triangle inequality (principal moments "
            f"{np.round(principal, 9).tolist()} kg m^2: the two smallest must sum to at least the largest)"
        )


def check_joint(joint: ET.Element) -> None:
    """Check one ``<joint>``: a moving joint needs a non-zero, finite axis.

    Raises:
        RobotLoadError: zero or malformed axis.
    """
    if joint.get("type") not in _MOVING_JOINTS:
        return
    name = joint.get("name", "?")
    limit = joint.find("limit")
    if limit is not None and joint.get("type") != "continuous":
        lo, hi = (limit.get(k) for k in ("lower", "upper"))
        if lo is not None and hi is not None:
            lower, upper = (
                _number(limit, "lower", f"joint {name!r} <limit>"),
                _number(limit, "upper", f"joint {name!r} <limit>"),
            )
            if lower > upper:
                raise RobotLoadError(
                    f"joint {name!r}: <limit> lower={lower:g} is above upper={upper:g}; swap them or fix the limits"
                )
        for key in ("effort", "velocity"):
            if limit.get(key) is not None and _number(limit, key, f"joint {name!r} <limit>") < 0:
                raise RobotLoadError(f"joint {name!r}: <limit> {key}={limit.get(key)!r} is negative; limits are >= 0")
    axis_el = joint.find("axis")
    if axis_el is None:  # URDF default axis is (1, 0, 0)
        return
    axis = _vector(axis_el.get("xyz", "1 0 0"), f"joint {name!r}", "axis xyz")
    if np.linalg.norm(axis) < 1e-12:
        raise RobotLoadError(f"joint {name!r}: axis xyz={axis_el.get('xyz')!r} is zero; give a non-zero direction")


def check_urdf_physics(root: ET.Element) -> None:
    """Run every link and joint check on a parsed ``<robot>`` element.

    Raises:
        RobotLoadError: the first problem found, naming the link or joint.
    """
    for link in root.iter("link"):
        check_link_inertial(link)
    for joint in root.iter("joint"):
        check_joint(joint)
    check_tree(root)


def check_tree(root: ET.Element) -> None:
    """Check that the joints make a tree: each link the child of at most one joint, no loop, one
    root link (Pinocchio reports these as a missing body). Missing links are left to Pinocchio.

    Raises:
        RobotLoadError: a link with two parents, a loop, several roots.
    """
    links = [link.get("name") for link in root.findall("link")]
    parent_link: dict[str, str] = {}
    parent_joint: dict[str, str] = {}
    for joint in root.findall("joint"):
        name = joint.get("name", "?")
        parent_el, child_el = joint.find("parent"), joint.find("child")
        if parent_el is None or child_el is None or not set(links) >= {parent_el.get("link"), child_el.get("link")}:
            return  # a missing link: Pinocchio's parser names it
        child = child_el.get("link")
        if child in parent_joint:
            raise RobotLoadError(
                f"link {child!r} is the child of two joints ({parent_joint[child]!r} and {name!r}); a URDF is a tree"
            )
        parent_joint[child], parent_link[child] = name, parent_el.get("link")
    for start in parent_link:
        seen, link = {start}, start
        while link in parent_link:
            link = parent_link[link]
            if link in seen:
                raise RobotLoadError(f"the joints form a loop through link {link!r}; a URDF is a tree")
            seen.add(link)
    roots = [link for link in links if link not in parent_link]
    if len(roots) > 1:
        raise RobotLoadError(f"links {roots} have no parent joint; a URDF has exactly one root link")

"""Physical sanity checks of a URDF, done on yourdfpy's object model before Pinocchio sees it.

Pinocchio's URDF parser accepts negative masses, non-positive-definite inertias and zero
joint axes, and reports its own failures with a generic ``ValueError`` (the reason goes to
stderr); yourdfpy accepts them too. These checks turn each of those into a
`RobotLoadError` naming the link or joint and the problem. The URDF
is read in one place, `pidrobust.model.urdf.read_urdf` (which also names a value that is not
a number, e.g. ``mass="abc"``, and refuses a truncated file).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from pidrobust.exceptions import RobotLoadError

if TYPE_CHECKING:
    import yourdfpy

__all__ = ["check_joint", "check_link_inertial", "check_tree", "check_urdf_physics"]

_MOVING_JOINTS = ("revolute", "continuous", "prismatic")


def check_link_inertial(link: yourdfpy.Link) -> None:
    """Check one link's mass [kg] and inertia [kg m^2]; links without ``<inertial>`` are massless and fine.

    Raises:
        RobotLoadError: mass not a positive finite number, or an inertia that is not
            symmetric positive definite or violates the triangle inequality.
    """
    inertial = link.inertial
    if inertial is None:
        return
    where = f"link {link.name!r}"
    if inertial.mass is None:
        raise RobotLoadError(f"{where}: <inertial> has no <mass>; add <mass value='...'/> in kg")
    mass = float(inertial.mass)
    if not np.isfinite(mass):
        raise RobotLoadError(f"{where} <mass>: value={mass!r} is not finite")
    if inertial.inertia is None:
        raise RobotLoadError(f"{where}: <inertial> has no <inertia>; give ixx, ixy, ixz, iyy, iyz, izz in kg m^2")
    inertia = np.asarray(inertial.inertia, dtype=float)
    if not np.all(np.isfinite(inertia)):
        raise RobotLoadError(f"{where} <inertia>: {inertia.tolist()} has a value that is not finite")
    if mass == 0.0 and not inertia.any():
        return  # an explicitly massless placeholder link (mass 0, inertia 0), common in real URDFs
    if mass <= 0.0:
        raise RobotLoadError(
            f"{where}: mass {mass:g} kg is not positive; a physical link has mass > 0 "
            "(for a massless link remove <inertial> or set the inertia to zero as well)"
        )
    if not inertia.any():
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


def check_joint(joint: yourdfpy.Joint) -> None:
    """Check one joint: a moving joint needs a non-zero, finite axis of three numbers, limits
    with lower <= upper and effort, velocity >= 0, and ``<dynamics>`` damping and friction >= 0.

    Raises:
        RobotLoadError: zero or malformed axis, lower > upper, a negative limit, damping or friction.
    """
    if joint.type not in _MOVING_JOINTS:
        return
    limit = joint.limit
    if limit is not None and joint.type != "continuous":
        if limit.lower is not None and limit.upper is not None and limit.lower > limit.upper:
            raise RobotLoadError(
                f"joint {joint.name!r}: <limit> lower={limit.lower:g} is above upper={limit.upper:g}; "
                "swap them or fix the limits"
            )
        for key in ("effort", "velocity"):
            value = getattr(limit, key)
            if value is not None and value < 0:
                raise RobotLoadError(f"joint {joint.name!r}: <limit> {key}={value:g} is negative; limits are >= 0")
    dynamics = joint.dynamics
    for key in ("damping", "friction"):
        value = None if dynamics is None else getattr(dynamics, key, None)
        if value is not None and not float(value) >= 0:  # negative damping or friction would drive the joint
            raise RobotLoadError(
                f"joint {joint.name!r}: <dynamics> {key}={float(value):g} is not >= 0; a passive {key} takes "
                "energy out of a joint, never puts it in: give a value >= 0 or leave it out"
            )
    axis = np.asarray(joint.axis, dtype=float)  # yourdfpy: (1, 0, 0) when <axis> is absent, as URDF says
    written = " ".join(f"{x:g}" for x in axis.ravel())
    if axis.shape != (3,) or not np.all(np.isfinite(axis)):
        raise RobotLoadError(f"joint {joint.name!r}: axis xyz={written!r} must be three finite numbers")
    if np.linalg.norm(axis) < 1e-12:
        raise RobotLoadError(f"joint {joint.name!r}: axis xyz={written!r} is zero; give a non-zero direction")


def check_urdf_physics(urdf: yourdfpy.URDF) -> None:
    """Run every link and joint check on a URDF read by `pidrobust.model.urdf.read_urdf`.

    Raises:
        RobotLoadError: the first problem found, naming the link or joint.
    """
    for link in urdf.robot.links:
        check_link_inertial(link)
    for joint in urdf.robot.joints:
        check_joint(joint)
    check_tree(urdf)


def check_tree(urdf: yourdfpy.URDF) -> None:
    """Check that the joints make a tree: each link the child of at most one joint, no loop, one
    root link (Pinocchio reports these as a missing body). Missing links are left to Pinocchio.

    Raises:
        RobotLoadError: a link with two parents, a loop, several roots.
    """
    links = [link.name for link in urdf.robot.links]
    parent_link: dict[str, str] = {}
    parent_joint: dict[str, str] = {}
    for joint in urdf.robot.joints:
        if not set(links) >= {joint.parent, joint.child}:
            return  # a missing link: Pinocchio's parser names it
        if joint.child in parent_joint:
            raise RobotLoadError(
                f"link {joint.child!r} is the child of two joints ({parent_joint[joint.child]!r} and "
                f"{joint.name!r}); a URDF is a tree"
            )
        parent_joint[joint.child], parent_link[joint.child] = joint.name, joint.parent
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

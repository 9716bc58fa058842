"""URDF text of small serial arms for tests: one home for the links and joints that test files write.

`chain_urdf` writes revolute joints j1 .. jn, each moving link l1 .. ln from the link before (the
first from ``base``); a test swaps a placeholder in the text (a mass, a ``<limit>`` tag) for what it
checks.
"""

from __future__ import annotations

from typing import NamedTuple


class Link(NamedTuple):
    """One revolute joint and the link it moves: the joint's ``axis``, its ``origin`` in the link
    before (None: at that link's frame) and its ``limit`` (a ``<limit>`` tag, or a placeholder in its
    place); the link's ``mass`` [kg] (text: a placeholder works), centre of mass ``com`` [m] and
    inertia diagonal [kg m^2]."""

    axis: str
    limit: str
    mass: str
    com: str
    inertia: tuple[float, float, float]
    origin: str | None = None


def limit_tag(lower: float, upper: float, effort: float, velocity: float = 3.0) -> str:
    """``<limit lower= upper= effort= velocity=/>`` [rad, N m, rad/s]."""
    return f'<limit lower="{lower:g}" upper="{upper:g}" effort="{effort:g}" velocity="{velocity:g}"/>'


def chain_urdf(name: str, links: list[Link]) -> str:
    """The URDF text of robot ``name``: ``base`` and the revolute chain of ``links``."""
    parts = ['<?xml version="1.0"?>', f'<robot name="{name}">', '  <link name="base"/>']
    for i, link in enumerate(links, start=1):
        parent = "base" if i == 1 else f"l{i - 1}"
        origin = "" if link.origin is None else f'<origin xyz="{link.origin}"/>'
        ixx, iyy, izz = link.inertia
        parts += [
            f'  <joint name="j{i}" type="revolute">',
            f'    <parent link="{parent}"/><child link="l{i}"/>{origin}<axis xyz="{link.axis}"/>',
            f"    {link.limit}",
            "  </joint>",
            f'  <link name="l{i}">',
            f'    <inertial><origin xyz="{link.com}"/><mass value="{link.mass}"/>',
            f'      <inertia ixx="{ixx:g}" ixy="0" ixz="0" iyy="{iyy:g}" iyz="0" izz="{izz:g}"/></inertial>',
            "  </link>",
        ]
    return "\n".join([*parts, "</robot>", ""])

"""An identified model file (``model.toml``, written by ``pidrobust identify``): read it, and give a
robot its identified inertias, armature and payload (`apply_identified`).

The file's tables (all arrays per joint in the robot's joint order, SI units):

    format = "pidrobust-identified-1"
    joints = [...]                      the robot's joint names, in v order
    friction_form = "viscous-coulomb" | "stribeck" | "sigmoid"
    [armature]  values = [...] [kg m^2], se = [...]
    [offset]    values = [...] [N m] (a torque sensor's bias; not simulated)
    [friction.<form>]  <parameter> = [...], se_<parameter> = [...]   (viscous-coulomb always)
    [bodies.<link>]  joint = "...", parameters = [10]   (Pinocchio's order, in the joint frame:
                     m, m c, I about the joint origin), se = [10], mass, com, inertia (readable copies)
    [payload]   link, mass [kg], com [m] (3), inertia [kg m^2] (3x3, about the com, link frame)
    [[data]]    path, sha256, role ("fit" | "validation")
"""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pinocchio as pin

from pidrobust.exceptions import ParameterError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["FORMAT", "IdentifiedModel", "apply_identified", "read_identified"]

FORMAT = "pidrobust-identified-1"


@dataclass(frozen=True, eq=False)
class IdentifiedModel:
    """What a ``model.toml`` holds (see the module doc).

    Attributes:
        path: the file.
        joints: joint names (nv).
        armature: [kg m^2], shape (nv,).
        offset: [N m], shape (nv,).
        friction_form: the fitted friction form.
        friction: form -> parameter name -> values per joint (nv,).
        bodies: joint name -> its body's 10 inertial parameters (Pinocchio's order, joint frame).
        payload: None or {"link", "mass", "com" (3,), "inertia" (3, 3)}.
        se: the standard errors the file gives, of ``"armature"``, ``"viscous"``, ``"coulomb"``
            (each (nv,)) and ``"payload_mass"`` [kg] (a float), where it gives them.
    """

    path: str
    joints: tuple[str, ...]
    armature: np.ndarray
    offset: np.ndarray
    friction_form: str
    friction: dict
    bodies: dict
    payload: dict | None
    se: dict = field(default_factory=dict)


def _array(table: dict, key: str, where: str, shape=None) -> np.ndarray:
    try:
        value = np.asarray(table[key], dtype=float)
    except KeyError:
        raise ParameterError(f"{where}: missing {key!r}") from None
    except (TypeError, ValueError):
        raise ParameterError(f"{where}: {key!r} must be numbers") from None
    if (shape is not None and value.shape != shape) or not np.all(np.isfinite(value)):
        raise ParameterError(f"{where}: {key!r} must be finite numbers of shape {shape}, got {value.tolist()}")
    return value


def read_identified(path: str | os.PathLike) -> IdentifiedModel:
    """Read a ``model.toml``.

    Raises:
        ParameterError: a missing or unreadable file, another format, a missing or malformed table
            (named, with the file).
    """
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ParameterError(
            f"model file {str(path)!r} does not exist; give the model.toml `pidrobust identify` wrote"
        ) from None
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ParameterError(f"cannot read model file {str(path)!r}: {exc}") from None
    where = f"model file {str(path)!r}"
    if data.get("format") != FORMAT:
        raise ParameterError(
            f"{where} is not a pidrobust identified model (format {data.get('format')!r}, expected {FORMAT!r})"
        )
    joints = tuple(str(j) for j in data.get("joints", ()))
    nv = len(joints)
    if not nv:
        raise ParameterError(f"{where}: no joints")
    friction = {}
    for form, table in data.get("friction", {}).items():
        friction[form] = {
            k: _array(table, k, f"{where} [friction.{form}]", (nv,)) for k in table if not k.startswith("se_")
        }
    bodies = {}
    for link, table in data.get("bodies", {}).items():
        bodies[str(table.get("joint", ""))] = _array(table, "parameters", f"{where} [bodies.{link}]", (10,))
    payload = data.get("payload")
    if payload is not None:
        payload = {
            "link": str(payload.get("link", "")),
            "mass": float(_array(payload, "mass", f"{where} [payload]", ())),
            "com": _array(payload, "com", f"{where} [payload]", (3,)),
            "inertia": _array(payload, "inertia", f"{where} [payload]", (3, 3)),
        }
    return IdentifiedModel(
        str(path.resolve()),
        joints,
        _array(data.get("armature", {}), "values", f"{where} [armature]", (nv,)),
        _array(data.get("offset", {"values": [0.0] * nv}), "values", f"{where} [offset]", (nv,)),
        str(data.get("friction_form", "viscous-coulomb")),
        friction,
        bodies,
        payload,
        _standard_errors(data, nv, where),
    )


def _standard_errors(data: dict, nv: int, where: str) -> dict:
    """The ``se`` entries of a model file's armature, linear friction and payload tables (non-finite
    entries, e.g. a parameter the data did not see, become 0: they give no box)."""
    out = {}
    linear = data.get("friction", {}).get("viscous-coulomb", {})
    for key, table, name in (
        ("armature", data.get("armature", {}), "se"),
        ("viscous", linear, "se_viscous"),
        ("coulomb", linear, "se_coulomb"),
    ):
        if name in table:
            values = np.asarray(table[name], dtype=float)
            if values.shape != (nv,):
                raise ParameterError(f"{where}: {name!r} of {key} must have {nv} entries, got {values.tolist()}")
            out[key] = np.where(np.isfinite(values), np.abs(values), 0.0)
    payload = data.get("payload") or {}
    if "se" in payload:
        se = np.atleast_1d(np.asarray(payload["se"], dtype=float))
        out["payload_mass"] = float(abs(se[0])) if se.size and np.isfinite(se[0]) else 0.0
    return out


def apply_identified(robot, model: IdentifiedModel):
    """A copy of ``robot`` with the identified inertias, armature and payload; the robot carries the
    model (``robot.description.identified``), from which ``--friction identified`` builds its friction.

    Raises:
        ParameterError: the file's joints are not the robot's (both lists named: load the robot the
            model was identified on, with the same locks).
    """
    if tuple(robot.joint_names) != model.joints:
        raise ParameterError(
            f"model file {model.path!r} was identified on joints {list(model.joints)}, robot {robot.name!r} has "
            f"{robot.joint_names}; load the robot it was identified on (same locks: --lock-fingers)"
        )
    out = robot.copy()
    for name, params in model.bodies.items():
        if not out.model.existJointName(name):
            raise ParameterError(f"model file {model.path!r}: robot {robot.name!r} has no joint {name!r}")
        out.model.inertias[out.model.getJointId(name)] = pin.Inertia.FromDynamicParameters(np.asarray(params))
    out.model.armature[: out.nv] = model.armature
    out.data = out.model.createData()
    if model.payload is not None:
        p = model.payload
        out = out.with_payload(p["link"], p["mass"], p["com"], p["inertia"])
    out.description = replace(out.description, identified=model)
    return out

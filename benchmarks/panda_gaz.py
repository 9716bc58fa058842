"""The published Panda model of Gaz et al. (2019, RA-L 4(4)) evaluated on a log: its modified-DH
kinematics and feasible inertial parameters (supplementary Tables VIII-IX) as a Pinocchio model, and
its sigmoid friction (Table I), from ``../shared/data/panda-gaz-2019/published_model.json`` (read
there, never copied into the project)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pinocchio as pin

from pidrobust.identify.friction_fit import curve


def published_model(path: str | Path) -> tuple[pin.Model, np.ndarray]:
    """(Pinocchio model of the DH chain with the published inertias, sigmoid parameters (7, 3))."""
    data = json.loads(Path(path).read_text())
    dh = data["kinematics_modified_dh"]
    model = pin.Model()
    model.gravity.linear = np.array([0.0, 0.0, -data["gravity_m_s2"]])
    parent = 0
    for i, link in enumerate(data["links"]):
        rx = pin.SE3(pin.utils.rotate("x", dh["alpha"][i]), np.zeros(3))
        placement = rx * pin.SE3(np.eye(3), np.array([dh["a"][i], 0.0, dh["d"][i]]))
        parent = model.addJoint(parent, pin.JointModelRZ(), placement, f"joint{i + 1}")
        xx, xy, xz, yy, yz, zz = link["inertia_about_com_kg_m2_xx_xy_xz_yy_yz_zz"]
        inertia = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
        model.appendBodyToJoint(
            parent, pin.Inertia(link["mass_kg"], np.array(link["com_m"]), inertia), pin.SE3.Identity()
        )
    f = data["friction_sigmoid"]
    return model, np.column_stack([f["phi1"], f["phi2"], f["phi3"]])


def published_torque(path, samples) -> np.ndarray:
    """The published model's joint torque [N m] on prepared samples (q, v, a), shape (N, 7)."""
    model, sigmoid = published_model(path)
    data = model.createData()
    tau = np.array([pin.rnea(model, data, q, v, a) for q, v, a in zip(samples.q, samples.v, samples.a, strict=True)])
    return tau + np.stack([curve("sigmoid", sigmoid[j], samples.v[:, j]) for j in range(7)], axis=1)

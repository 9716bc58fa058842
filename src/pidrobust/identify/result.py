"""`Identification`: what ``pidrobust.identify(...)`` returns: the fit, the identified robot, the
residuals on the fitted and the validation data, and the data files it came from."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import pinocchio as pin

from pidrobust.identify import friction_fit
from pidrobust.identify.fit import Fitted

__all__ = ["Identification", "residuals"]


def residuals(fitted: Fitted, robot, samples, dead_band: float) -> dict:
    """Per joint [N m]: the RMS of ``tau_raw - predicted`` over every sample (``rms``) and over the
    samples outside the dead band (``rms_moving``), and both relative to the RMS measured torque."""
    res, raw, moving = [], [], []
    for s in samples:
        res.append(s.tau_raw - fitted.predict(robot, s))
        raw.append(s.tau_raw)
        moving.append(np.abs(s.v) > dead_band)
    res, raw, moving = np.vstack(res), np.vstack(raw), np.vstack(moving)
    rms = np.sqrt(np.mean(res**2, axis=0))
    rms_moving = np.array(
        [np.sqrt(np.mean(res[moving[:, j], j] ** 2)) if moving[:, j].any() else np.nan for j in range(res.shape[1])]
    )
    scale = np.sqrt(np.mean(raw**2, axis=0))
    return {
        "rms": rms,
        "relative": rms / scale,
        "rms_moving": rms_moving,
        "relative_moving": rms_moving / scale,
        "samples": int(res.shape[0]),
    }


@dataclass(frozen=True, eq=False)
class Identification:
    """An identified arm.

    Attributes:
        robot: the robot as it was given (the prior: URDF / CAD values).
        fitted: the `pidrobust.identify.fit.Fitted` (parameters, standard errors, constraints).
        residuals: ``{"fit": ..., "validation": ...}`` (`residuals`; validation only with data).
        sources: (path or description, SHA-256, "fit" | "validation") per log.
        notes: how the data were read and prepared, one line each.
        samples: ``{"fit": [Samples, ...], "validation": [...]}``, the prepared data (for the report).
        refinement: the closed-loop refinement's account (`pidrobust.identify.closed_loop.Refinement`)
            when ``fitted`` came from it, else None.
    """

    robot: object
    fitted: Fitted
    residuals: dict
    sources: tuple
    notes: tuple = ()
    samples: dict = field(default_factory=dict, repr=False)
    refinement: object = None

    @property
    def parameters(self) -> dict:
        """Name -> value: armature [kg m^2], friction per joint (the fitted form's), offset [N m],
        payload (``payload.mass`` ...), and the base parameters by their combination's name."""
        return self._named(self.fitted.theta, self.fitted.friction, self.fitted.base_values, payload=True)

    @property
    def standard_errors(self) -> dict:
        """Name -> standard error, the names of `parameters` (NaN where not identifiable alone)."""
        return self._named(self.fitted.parameter_se, self.fitted.friction_se, self.fitted.base_se, payload=False)

    def _named(self, theta, friction, base, payload: bool) -> dict:
        f, out = self.fitted, {}
        joints = f.layout.joints
        for what in ("armature", "offset"):
            sl = f.layout.block(what)
            out |= {f"{j}.{what}": float(x) for j, x in zip(joints, theta[sl], strict=False)}
        names = friction_fit.PARAMETERS[f.settings.friction]
        for j, joint in enumerate(joints):
            out |= {f"{joint}.{n}": float(friction[j, k]) for k, n in enumerate(names)}
        if f.payload is not None:
            if payload:
                out |= {"payload.mass": f.payload["mass"]} | {
                    f"payload.com{a}": float(c) for a, c in zip("xyz", f.payload["com"], strict=True)
                }
            else:
                out |= {"payload.mass": float(f.payload["se"][0])}
        if f.base is not None:
            out |= {name: float(x) for name, x in zip(f.base.names, base, strict=True)}
        return out

    @cached_property
    def arm_inertias(self) -> np.ndarray:
        """The arm's bodies without the payload: 10 parameters each, joint frame, shape (nb, 10)."""
        if self.fitted.payload is None:
            return self.fitted.inertias
        from pidrobust.identify.regressor import inertial_parameters

        return inertial_parameters(self.robot).reshape(-1, 10)

    @cached_property
    def identified_robot(self):
        """A copy of the robot with the identified inertias (payload included) and armature."""
        out = self.robot.copy()
        for b, params in enumerate(self.fitted.inertias):
            out.model.inertias[b + 1] = pin.Inertia.FromDynamicParameters(params)
        if self.fitted.layout.armature:
            out.model.armature[: out.nv] = self.fitted.armature
        out.data = out.model.createData()
        return out

    def to_dict(self) -> dict:
        """JSON-friendly summary: settings, per-joint residuals, friction, armature, payload, condition number."""
        f = self.fitted

        def plain(x):
            if isinstance(x, dict):
                return {k: plain(v) for k, v in x.items()}
            if isinstance(x, np.ndarray):
                return [None if not np.isfinite(v) else float(v) for v in x.ravel()] if x.ndim else float(x)
            if isinstance(x, tuple | list):
                return [plain(v) for v in x]
            return x

        return plain(
            {
                "joints": list(f.layout.joints),
                "settings": {
                    "friction": f.settings.friction,
                    "armature": f.settings.armature,
                    "payload": f.settings.payload,
                    "constrained": f.settings.constrained,
                    "weighted": f.settings.weighted,
                    "regularization": f.settings.regularization,
                    "dead_band": f.settings.dead_band,
                },
                "residuals": self.residuals,
                "friction": {n: f.friction[:, k] for k, n in enumerate(friction_fit.PARAMETERS[f.settings.friction])},
                "armature": f.armature if f.layout.armature else None,
                "offset": f.offset,
                "payload": None if f.payload is None else {k: v for k, v in f.payload.items()},
                "condition_number": f.condition_number,
                "active_constraints": list(f.active),
                "dead_band_rows": f.excluded,
                "sources": [list(s) for s in self.sources],
                "notes": list(self.notes),
                "refinement": None if self.refinement is None else self.refinement.to_dict(),
            }
        )

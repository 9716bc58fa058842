"""The design on an identified model: its predicted error at the worst corner of the identified
friction, armature and payload +- k standard errors, and flags by it (issue 35)."""

from __future__ import annotations

import numpy as np
import pytest

from pidrobust.exceptions import ParameterError
from pidrobust.io.scenario_spec import build_scenario

JOINTS = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint", "wrist_3_joint"]


def _model(path, se_scale: float) -> str:
    """A hand-written UR5 model.toml: viscous + Coulomb friction, armature, a flange payload, with
    standard errors ``se_scale`` times 10 % of the values."""
    fv = np.array([1.5, 1.5, 1.2, 0.3, 0.3, 0.3])
    fc = np.array([3.0, 3.0, 2.5, 0.6, 0.6, 0.6])
    arm = np.array([0.05, 0.05, 0.03, 0.02, 0.02, 0.01])

    def arr(x):
        return "[" + ", ".join(repr(float(v)) for v in x) + "]"

    text = f"""format = "pidrobust-identified-1"
robot = "ur5"
joints = {arr([]).replace("[]", "[" + ", ".join(f'"{j}"' for j in JOINTS) + "]")}
friction_form = "viscous-coulomb"
[armature]
values = {arr(arm)}
se = {arr(0.1 * se_scale * arm)}
[offset]
values = {arr(np.zeros(6))}
[friction.viscous-coulomb]
viscous = {arr(fv)}
coulomb = {arr(fc)}
se_viscous = {arr(0.1 * se_scale * fv)}
se_coulomb = {arr(0.1 * se_scale * fc)}
[payload]
link = "tool0"
mass = 1.0
com = [0.0, 0.0, 0.05]
inertia = [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]
se = [{0.1 * se_scale!r}, 0, 0, 0, 0, 0, 0, 0, 0, 0]
"""
    path.write_text(text)
    return str(path)


def _design(tmp_path, se_scale, **spec):
    model = _model(tmp_path / f"model{se_scale}.toml", se_scale)
    base = {"robot": "ur5", "model": model, "duration": 3.0, "control_period": 1e-3}
    _, design = build_scenario({**base, **spec}, with_design=True)
    return design


def test_worst_corner_is_at_least_the_nominal_and_grows_with_the_box(tmp_path):
    """The worst corner's prediction is >= the nominal one on every joint, grows with the
    confidence, and equals the nominal one when the file's standard errors are 0."""
    d3 = _design(tmp_path, 1.0)
    assert d3.confidence == 3.0
    assert np.all(d3.predicted_error_box >= d3.predicted_error)
    assert np.any(d3.predicted_error_box > 1.05 * d3.predicted_error)
    d6 = _design(tmp_path, 1.0, confidence=6.0)
    np.testing.assert_allclose(d6.predicted_error, d3.predicted_error)
    assert np.all(d6.predicted_error_box >= d3.predicted_error_box - 1e-12)
    d0 = _design(tmp_path, 0.0)
    np.testing.assert_allclose(d0.predicted_error_box, d0.predicted_error, rtol=1e-9)
    assert "sigma" in d3.table()


def test_flagged_uses_the_worst_corner(tmp_path):
    """With the tolerance between the nominal and the worst-corner prediction of a joint, that joint
    is flagged (it would not be on the nominal prediction)."""
    d = _design(tmp_path, 2.0)
    j = int(np.argmax(d.predicted_error_box / d.predicted_error))
    tolerance = float(np.sqrt(d.predicted_error[j] * d.predicted_error_box[j]))
    flagged = _design(tmp_path, 2.0, tolerance=tolerance)
    assert flagged.flagged[j] and flagged.predicted_error[j] < tolerance
    assert "worst corner" in flagged.table()


def test_confidence_without_a_model_is_refused():
    """A confidence box needs a model file's standard errors."""
    with pytest.raises(ParameterError, match="confidence"):
        build_scenario({"robot": "ur5", "duration": 1.0, "confidence": 3.0}, with_design=True)

"""The design on an identified model: its predicted error at the worst corner of the identified
friction, armature and payload +- k standard errors, and flags by it (issue 35)."""

from __future__ import annotations

import numpy as np
import pytest

from pidrobust.exceptions import ParameterError
from pidrobust.io.scenario_spec import build_scenario

JOINTS = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint", "wrist_3_joint"]


def _model(path, se_scale: float, armature=(0.05, 0.05, 0.03, 0.02, 0.02, 0.01)) -> str:
    """A hand-written UR5 model.toml: viscous + Coulomb friction, armature [kg m^2], a flange
    payload, with standard errors ``se_scale`` times 10 % of the values."""
    fv = np.array([1.5, 1.5, 1.2, 0.3, 0.3, 0.3])
    fc = np.array([3.0, 3.0, 2.5, 0.6, 0.6, 0.6])
    arm = np.asarray(armature, dtype=float)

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


def _design(tmp_path, se_scale, armature=None, **spec):
    name = f"model{se_scale}{'' if armature is None else '-' + '-'.join(map(str, armature))}.toml"
    model = _model(tmp_path / name, se_scale, *(() if armature is None else (armature,)))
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


#: Rotor inertia that dominates the wrist joints' inertia [kg m^2]: at its box's lower edge the
#: wrist's M_jj falls about 50x.
HEAVY_ROTORS = (0.05, 0.05, 0.03, 1.0, 1.0, 1.0)


def test_a_corner_unstable_at_the_period_makes_the_box_unbounded_and_says_why(tmp_path):
    """Gains designed on wrist armature of 1 kg m^2 whose +-3 sigma box reaches 0 (sigma 34 %): on that corner the
    loop is unstable at the control period, so the worst-corner prediction is unbounded on every
    joint, all are flagged and each FLAG line names the corner's stable period; a box that keeps
    most of the armature (+-3 sigma = 30 %) stays stable and says nothing of it."""
    d = _design(tmp_path, 3.4, HEAVY_ROTORS)
    assert d.max_stable_period_box < d.control_period <= d.max_stable_period
    assert np.all(np.isinf(d.predicted_error_box)) and np.all(d.flagged)
    lines = d.flag_lines()
    assert len(lines) == 6 and all("stable there only below" in x and "not at 1 ms" in x for x in lines)
    quiet = _design(tmp_path, 1.0, HEAVY_ROTORS)
    assert quiet.max_stable_period_box > quiet.control_period and quiet.box_unstable_line() == ""
    assert np.all(np.isfinite(quiet.predicted_error_box))
    assert not any("stable there only below" in x for x in quiet.flag_lines())

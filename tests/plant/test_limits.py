"""Torque limits have one home (plant/limits.py): the setting's grammar and what it resolves to for a plant."""

import numpy as np
import pytest

from pidrobust import DimensionError, ParameterError
from pidrobust.plant.limits import design_torque_limit, parse_torque_limit, torque_limit_setting


def test_settings_are_checked_where_they_enter():
    """None / 'none' -> None, 'urdf' in any case, numbers > 0; other text, booleans and non-positive values are refused."""
    assert torque_limit_setting(None) is None and torque_limit_setting(" None ") is None
    assert torque_limit_setting("URDF") == "urdf"
    assert torque_limit_setting(5) == 5.0
    np.testing.assert_array_equal(torque_limit_setting([1, 2]), [1.0, 2.0])
    for bad in ("max", True, -1.0, [1, 0]):
        with pytest.raises(ParameterError, match=r"spec key .* must be|spec key"):
            torque_limit_setting(bad, "spec key")


def test_urdf_resolves_to_the_effort_limits_and_refuses_a_missing_one(ur5):
    """'urdf' is the plant's effort limits; without a positive one on every joint it is refused (or inf where asked)."""
    np.testing.assert_array_equal(parse_torque_limit("urdf", ur5.nv, ur5.effort_limit), ur5.effort_limit)
    with pytest.raises(ParameterError, match="no positive effort limit"):
        parse_torque_limit("urdf", 2, [1.0, 0.0])
    np.testing.assert_array_equal(
        parse_torque_limit("urdf", 2, [1.0, 0.0], no_effort_limit_is_unlimited=True), [1.0, np.inf]
    )
    with pytest.raises(DimensionError):
        parse_torque_limit([1.0, 2.0, 3.0], 2, [1.0, 1.0])


def test_the_design_limit_is_none_for_what_the_run_will_refuse(ur5):
    """The design checks against the resolved limit, or none when the setting is absent or invalid (the run refuses it)."""
    np.testing.assert_array_equal(design_torque_limit("urdf", ur5), ur5.effort_limit)
    np.testing.assert_array_equal(design_torque_limit(7.0, ur5), np.full(ur5.nv, 7.0))
    assert design_torque_limit(None, ur5) is None
    assert design_torque_limit([1.0, 2.0], ur5) is None


@pytest.mark.parametrize("text", ["none", " None ", "urdf", "URDF "])
def test_the_two_parsers_read_the_text_forms_alike(text):
    """torque_limit_setting and parse_torque_limit share one grammar of "none" / "urdf" (any case)."""
    setting = torque_limit_setting(text)
    resolved = parse_torque_limit(text, 2, [10.0, 5.0])
    assert (setting is None) == (resolved is None)
    assert setting is None or (setting == "urdf" and resolved.tolist() == [10.0, 5.0])
    with pytest.raises(ParameterError, match="'urdf', 'none' or numbers"):
        parse_torque_limit("off", 2, [10.0, 5.0])

"""Renamed friction names (issue 25): the kernel kind of viscous + Coulomb is "viscous-coulomb", the
Stribeck level Fs of Stribeck and LuGre is ``breakaway``; ``static=`` still works one release, warning."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from pidrobust.exceptions import ParameterError
from pidrobust.io.spec_text import friction_help, parse_friction
from pidrobust.plant.friction import LuGre, Stribeck, ViscousCoulomb, friction_from_name
from pidrobust.sim import kernel
from pidrobust.studies import paper


@pytest.fixture
def no_warning():
    """Any warning in the block is an error."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        yield


def test_the_kernel_kind_of_viscous_coulomb_says_what_it_is():
    """ViscousCoulomb's kernel kind is "viscous-coulomb" (no kind "static"); its spec name stays the paper's "static"."""
    kind, values = ViscousCoulomb(viscous=1.0, coulomb=2.0).kernel_parameters()
    assert kind == "viscous-coulomb" and kind in kernel.FRICTION_KINDS and "static" not in kernel.FRICTION_KINDS
    assert len(kernel.slot_values(kernel.FRICTION_SLOTS, (kind, values))) == 3
    assert ViscousCoulomb().name == "static" == paper.static_friction().describe()["type"]
    assert "breakaway" in kernel.FRICTION_SLOTS["stribeck"] and "breakaway" in kernel.FRICTION_SLOTS["lugre"]
    assert all("static" not in slots for slots in kernel.FRICTION_SLOTS.values())


@pytest.mark.parametrize("cls", [Stribeck, LuGre])
def test_breakaway_is_the_new_name_and_does_not_warn(cls, no_warning):
    """cls(breakaway=...) sets the Stribeck level Fs read by the model (describe, level, torque near rest)."""
    model = cls(coulomb=1.0, breakaway=[2.0, 3.0])
    np.testing.assert_array_equal(model.breakaway, [2.0, 3.0])
    np.testing.assert_array_equal(model.level(), [2.0, 3.0])
    assert model.describe()["breakaway"] == [2.0, 3.0] and "static" not in model.describe()
    assert model.kernel_parameters()[1]["breakaway"] is model.breakaway


@pytest.mark.parametrize("cls", [Stribeck, LuGre])
def test_static_still_works_and_warns_naming_breakaway(cls):
    """cls(static=...) and model.static give the same model and value as breakaway, with a DeprecationWarning naming it."""
    with pytest.warns(
        DeprecationWarning, match=f"{cls.__name__}\\(static=...\\).*use {cls.__name__}\\(breakaway=...\\)"
    ):
        old = cls(coulomb=1.0, static=2.5)
    new = cls(coulomb=1.0, breakaway=2.5)
    assert old.describe() == new.describe()
    v = np.linspace(-1, 1, 7)
    np.testing.assert_array_equal(old.torque(v, old.steady_state(v)), new.torque(v, new.steady_state(v)))
    with pytest.warns(DeprecationWarning, match=f"{cls.__name__}.static is deprecated.*use {cls.__name__}.breakaway"):
        assert old.static == 2.5
    with pytest.raises(ParameterError, match="give breakaway only"):
        cls(coulomb=1.0, static=2.0, breakaway=2.0)
    with pytest.warns(DeprecationWarning, match="breakaway"):
        assert friction_from_name(cls.name, coulomb=1.0, static=2.5).describe() == new.describe()


def test_the_spec_grammar_reads_the_old_key_with_a_warning(paper_robot):
    """stribeck:static= / lugre:static= parse as breakaway= with a DeprecationWarning; both at once are refused."""
    for name in ("stribeck", "lugre"):
        with pytest.warns(DeprecationWarning, match=f"{name}:static= is deprecated.*use {name}:breakaway="):
            old = parse_friction(f"{name}:coulomb=1,2,static=2,3", paper_robot)
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            new = parse_friction(f"{name}:coulomb=1,2,breakaway=2,3", paper_robot)
        assert old.describe() == new.describe()
        with pytest.raises(ParameterError, match="give breakaway= only"):
            parse_friction(f"{name}:coulomb=1,static=2,breakaway=2", paper_robot)
    with pytest.raises(ParameterError, match="unknown static friction key.*'breakaway'"):
        parse_friction("static:breakaway=2", paper_robot)  # static (viscous + Coulomb) has no breakaway level


def test_viscous_coulomb_is_a_synonym_of_the_papers_static(paper_robot, cartesian_robot, no_warning):
    """--friction viscous-coulomb is the model "static" (the paper's defaults on its arm, the URDF's elsewhere)."""
    for robot in (paper_robot, cartesian_robot):
        assert parse_friction("viscous-coulomb", robot).describe() == parse_friction("static", robot).describe()
    model = parse_friction("viscous-coulomb:viscous=1,coulomb=2", cartesian_robot)
    assert isinstance(model, ViscousCoulomb) and model.describe()["coulomb"] == 2.0
    assert isinstance(friction_from_name("viscous-coulomb"), ViscousCoulomb)
    assert "static: viscous + Coulomb" in friction_help() and "viscous-coulomb = static" in friction_help()
    assert "breakaway=" in friction_help() and "static=" not in friction_help()

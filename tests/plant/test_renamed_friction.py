"""Renamed friction names (issues 25, 36): the kernel kind of viscous + Coulomb is "viscous-coulomb", the
Stribeck level Fs of Stribeck and LuGre is ``breakaway``, the torque that holds a joint at rest is the
holding level (``Friction.holding_level``); ``static=`` and ``static_level`` still work one release, warning."""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest

from pidrobust import Scenario, make_controller, simulate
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


def test_the_holding_level_is_the_one_name_and_static_level_still_works(no_warning):
    """holding_level() is Fc (viscous + Coulomb), Fs (Stribeck) with the exact sign and 0 otherwise; the former
    static_level() gives the same value for one release, with a DeprecationWarning naming holding_level."""
    models = {
        ViscousCoulomb(coulomb=[1.0, 2.0]): [1.0, 2.0],
        Stribeck(coulomb=1.0, breakaway=[2.0, 3.0]): [2.0, 3.0],
        ViscousCoulomb(coulomb=1.0, smoothing=0.01): 0.0,
        LuGre(): 0.0,
    }
    for model, level in models.items():
        np.testing.assert_array_equal(model.holding_level(), level)
        old_name = rf"{type(model).__name__}\.static_level\(\) is deprecated.*use {type(model).__name__}\.holding_level"
        with pytest.warns(DeprecationWarning, match=old_name):
            np.testing.assert_array_equal(model.static_level(), level)
    assert not hasattr(kernel, "_static_level") and hasattr(kernel, "_holding_level")


def test_a_users_override_of_static_level_is_still_honoured(paper_robot, paper_reference):
    """A subclass that overrides the former static_level (calling super() too) holds joints exactly as one that
    overrides holding_level: the same run bit for bit, another than the built-in level's; defining it warns."""
    with pytest.warns(DeprecationWarning, match="OldStyle overrides Friction.static_level.*override holding_level"):

        class OldStyle(ViscousCoulomb):
            def static_level(self):
                return 0.25 * super().static_level()

    class NewStyle(ViscousCoulomb):
        def holding_level(self):
            return 0.25 * super().holding_level()

    params = dict(viscous=0.5, coulomb=[20.0, 8.0])
    with pytest.warns(DeprecationWarning, match="holding_level"):
        np.testing.assert_array_equal(OldStyle(**params).holding_level(), [5.0, 2.0])
    base = Scenario(paper_robot, make_controller("pid", Kp=50.0, Ki=0.0, Kd=10.0), paper_reference, duration=0.3)
    runs = {}
    for name, model in (
        ("old", OldStyle(**params)),
        ("new", NewStyle(**params)),
        ("builtin", ViscousCoulomb(**params)),
    ):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)
            runs[name] = simulate(dataclasses.replace(base, friction=model))
    np.testing.assert_array_equal(runs["old"].q, runs["new"].q)
    assert not np.array_equal(runs["old"].q, runs["builtin"].q)

"""A law and a friction model added by their records alone, in this file: the factory, the spec
grammar, the compiled step and the generic path, batches and the gain schema all know them, and
nothing else had to change."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

import pidrobust
from pidrobust._checks import as_list, per_joint
from pidrobust.control.gains import ALL_GAINS, GAINS, MODEL_FREE, foreign_gains
from pidrobust.control.laws import CONTROLLERS, Controller, make_controller
from pidrobust.control.records import KERNEL_SLOTS, LAWS, Gain, Law, register_law
from pidrobust.exceptions import ParameterError
from pidrobust.io.scenario_spec import build_scenario
from pidrobust.plant.friction import (
    FRICTION_MODELS,
    FRICTIONS,
    Friction,
    FrictionModel,
    friction_from_name,
    register_friction,
)
from pidrobust.sim.simulate import Scenario, simulate, simulate_batch
from pidrobust.studies.paper import cases


class ToyPD(Controller):
    """A PD law with gains of its own names: ``tau = stiffness e + damping de``, run by the kernel's PID kind."""

    name = "toy-pd"
    uses_integral = False
    constant_damping = True

    def __init__(self, stiffness=400.0, damping=40.0):
        super().__init__()
        self.Kp = per_joint(stiffness, "stiffness", positive=True)
        self.Kd = per_joint(damping, "damping", positive=True)
        self.Ki = 0.0

    def torque(self, q, v, e, de, integral, q_ref, v_ref, a_ref):
        return self.Kp * e + self.Ki * integral + self.Kd * de

    def linear_feedback(self, q):
        eye = np.eye(q.shape[-1])
        return eye * self.Kp, np.zeros_like(eye), eye * self.Kd

    def gains(self):
        return {"stiffness": as_list(self.Kp), "damping": as_list(self.Kd)}


class GenericToyPD(ToyPD):
    """The same law as a subclass: the kernel does not run it (the generic Python path)."""


@dataclass(frozen=True, eq=False)
class ToyDamper(Friction):
    """A pure damper ``F = viscous v``, run by the kernel's viscous + Coulomb kind (no Coulomb term)."""

    viscous: float = 0.0
    name = "toy-damper"
    coulomb = 0.0
    smoothing = 0.0

    def torque(self, v, z):
        return self.viscous * v

    def damping(self):
        return np.asarray(self.viscous)

    def describe(self):
        return {"type": self.name, "viscous": self.viscous}


class GenericToyDamper(ToyDamper):
    """The same model through the generic path."""


@pytest.fixture
def toys():
    """The toy law and friction model registered for one test, then removed (the tables as found)."""
    law = register_law(
        Law(
            "toy-pd",
            lambda nominal, **gains: ToyPD(**gains),
            {"stiffness": Gain("N m/rad"), "damping": Gain("N m s/rad")},
            kernel="pid",
            cls=ToyPD,
            slots=(None, "Kd", "Kp", "Ki"),
            not_expressed=(),
        )
    )
    model = register_friction(
        FrictionModel("toy-damper", ToyDamper, "viscous-coulomb", ("viscous", "coulomb", "smoothing"))
    )
    try:
        yield law, model
    finally:
        LAWS.remove("toy-pd")
        FRICTIONS.remove("toy-damper")


def _scenario(robot, law, friction, **options):
    return Scenario(robot, law, cases.trajectory(), duration=0.2, friction=friction, **options)


def test_the_tables_follow_the_records(toys):
    """The gain schema, the controller names and the friction names know the toys while registered, and not after."""
    assert "toy-pd" in CONTROLLERS and "toy-pd" in MODEL_FREE and GAINS["toy-pd"] == ("stiffness", "damping")
    assert {"stiffness", "damping"} <= set(ALL_GAINS) and foreign_gains("toy-pd", ["stiffness", "kp"]) == ["kp"]
    assert KERNEL_SLOTS["pid"] == (None, "Kd", "Kp", "Ki") and FRICTION_MODELS["toy-damper"] is ToyDamper
    assert pidrobust.CONTROLLERS == CONTROLLERS


def test_the_tables_forget_a_removed_record():
    """Without the fixture the toys are unknown: a removed record leaves no trace in any view."""
    assert "toy-pd" not in CONTROLLERS and "stiffness" not in ALL_GAINS and "toy-damper" not in FRICTION_MODELS
    with pytest.raises(ParameterError, match="unknown controller 'toy-pd'"):
        make_controller("toy-pd")


def test_the_toys_run_compiled_and_generic_alike(toys, paper_robot):
    """make_controller / friction_from_name build them; the compiled step (their kernel kinds) and the
    generic path (subclasses) give the same run to round-off."""
    law = make_controller("toy-pd", stiffness=500.0, damping=[50.0, 30.0])
    friction = friction_from_name("toy-damper", viscous=0.4)
    assert law.kernel_parameters() == ("pid", {"Kd": law.Kd, "Kp": law.Kp, "Ki": 0.0})
    assert friction.kernel_parameters() == ("viscous-coulomb", {"viscous": 0.4, "coulomb": 0.0, "smoothing": 0.0})
    generic_law, generic_friction = GenericToyPD(500.0, [50.0, 30.0]), GenericToyDamper(viscous=0.4)
    assert generic_law.kernel_parameters() is None and generic_friction.kernel_parameters() is None
    compiled = simulate(_scenario(paper_robot, law, friction))
    generic = simulate(_scenario(paper_robot, generic_law, generic_friction))
    assert np.abs(compiled.q).max() > 0.1  # the run moves
    for name in ("q", "v", "tau", "tau_friction"):
        np.testing.assert_allclose(getattr(generic, name), getattr(compiled, name), rtol=1e-12, atol=1e-12)


def test_a_batch_of_toys_equals_each_alone(toys, paper_robot):
    """simulate_batch of toy scenarios with different gains and dampers gives each run alone, bit for bit."""
    scenarios = [
        _scenario(paper_robot, ToyPD(400.0 + 100 * i, 40.0), ToyDamper(viscous=0.1 * i), torque_limit=[60.0, 20.0])
        for i in range(3)
    ]
    for s, r in zip(scenarios, simulate_batch(scenarios), strict=True):
        alone = simulate(s)
        for name in ("q", "v", "tau", "tau_friction"):
            np.testing.assert_array_equal(getattr(r, name), getattr(alone, name))


def test_the_spec_grammar_builds_the_toys(toys):
    """A spec names the toy law with its own gains and the toy friction with its own key; a gain of
    another law is refused naming it."""
    s = build_scenario({"controller": "toy-pd", "stiffness": 450, "damping": 45, "friction": "toy-damper:viscous=0.2"})
    assert isinstance(s.controller, ToyPD) and s.controller.gains() == {"stiffness": 450.0, "damping": 45.0}
    assert isinstance(s.friction, ToyDamper) and s.friction.viscous == 0.2
    with pytest.raises(ParameterError, match=r"toy-pd.*got 'kp'"):
        build_scenario({"controller": "toy-pd", "kp": 10})


def test_a_record_that_contradicts_its_kernel_kind_is_refused(toys):
    """A record giving a kernel kind other slots than its other laws, a taken name, or a kind without a class is refused."""
    with pytest.raises(ParameterError, match="slots"):
        register_law(Law("toy-2", ToyPD, {}, kernel="pid", cls=ToyPD, slots=("Kd", "Kp", "Ki", None)))
    with pytest.raises(ParameterError, match="exists already"):
        register_law(Law("toy-pd", ToyPD, {}))
    with pytest.raises(ParameterError, match="cls="):
        register_law(Law("toy-3", ToyPD, {}, kernel="pid", slots=(None, "Kd", "Kp", "Ki")))
    with pytest.raises(ParameterError, match="has it as"):
        register_law(Law("toy-4", ToyPD, {"stiffness": Gain("N/m")}))
    other = type("OtherDamper", (ToyDamper,), {"name": "toy-x"})
    with pytest.raises(ParameterError, match="slots"):
        register_friction(FrictionModel("toy-x", other, "viscous-coulomb", ("coulomb", "viscous", "smoothing")))
    assert "toy-2" not in LAWS and "toy-x" not in FRICTIONS

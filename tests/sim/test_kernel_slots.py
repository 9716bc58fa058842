"""The kernel's named tables of slots: every built-in law and friction model names its parameters as its kind's table does, and packing refuses a missing, extra or surplus parameter."""

import numpy as np
import pytest

from pidrobust import ParameterError
from pidrobust.control.laws import make_controller
from pidrobust.plant.friction import Dahl, LuGre, Stribeck, ViscousCoulomb
from pidrobust.sim import kernel


@pytest.mark.parametrize("name", ["robust-pid", "pid", "pd-gravity", "computed-torque", "paper-eq5"])
def test_each_law_names_exactly_its_kinds_slots(name, paper_robot):
    """A built-in law's kernel_parameters() is (kind, {name: value}) with the names of LAW_SLOTS[kind]."""
    kind, values = make_controller(name, nominal=paper_robot).kernel_parameters()
    assert sorted(values) == sorted(n for n in kernel.LAW_SLOTS[kind] if n is not None)
    packed = kernel.slot_values(kernel.LAW_SLOTS, (kind, values))
    assert len(packed) == 4
    for slot_name, value in zip(kernel.LAW_SLOTS[kind], packed, strict=True):
        np.testing.assert_array_equal(value, values[slot_name] if slot_name else 0.0)


@pytest.mark.parametrize("model", [ViscousCoulomb(1.0, 2.0), Stribeck(), Dahl(), LuGre()], ids=lambda m: m.name)
def test_each_friction_model_fills_its_kinds_slot_count(model):
    """A built-in friction model gives one value per slot of FRICTION_SLOTS[kind]."""
    kind, values = model.kernel_parameters()
    assert len(kernel.slot_values(kernel.FRICTION_SLOTS, (kind, values))) == len(kernel.FRICTION_SLOTS[kind])


def test_a_missing_or_extra_named_parameter_is_refused():
    """Packing names what is missing and what is extra; nothing is dropped silently."""
    with pytest.raises(ParameterError, match=r"missing \['Ki'\], extra \[\]"):
        kernel.slot_values(kernel.LAW_SLOTS, ("robust-pid", {"m_hat": 1, "Kd": 2, "Kp": 3}))
    with pytest.raises(ParameterError, match=r"missing \[\], extra \['Kx'\]"):
        kernel.slot_values(kernel.LAW_SLOTS, ("pid", {"Kd": 1, "Kp": 2, "Ki": 3, "Kx": 4}))


def test_a_seventh_friction_value_is_refused_not_dropped():
    """A value sequence longer (or shorter) than the kind's table raises with the count and the names."""
    with pytest.raises(ParameterError, match=r"take 6 values .* got 7"):
        kernel.slot_values(kernel.FRICTION_SLOTS, ("lugre", (1, 2, 3, 4, 5, 6, 7)))
    with pytest.raises(ParameterError, match=r"take 3 values .* got 2"):
        kernel.slot_values(kernel.FRICTION_SLOTS, ("dahl", (1, 2)))
    with pytest.raises(ParameterError, match="unknown kernel kind 'wet'"):
        kernel.slot_values(kernel.FRICTION_SLOTS, ("wet", ()))


def test_a_scenario_whose_law_packs_a_wrong_count_is_refused_before_running(paper_robot):
    """A law subclass that claims a kernel kind but gives a wrong parameter count is refused by simulate."""
    from pidrobust.control.laws import PID
    from pidrobust.sim.simulate import Scenario, simulate
    from pidrobust.studies import paper

    class ShortPID(PID):
        def kernel_parameters(self):
            return ("pid", (self.Kd, self.Kp))

    with pytest.raises(ParameterError, match="take 4 values"):
        simulate(Scenario(paper_robot, ShortPID(), paper.cases.trajectory(), duration=0.01, dt=1e-4))

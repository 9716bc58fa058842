"""The compiled step's kinds carry the names users know (issue 25): Eq. 5's law is "paper-eq5", and
every table keyed by kind (model terms, the adaptive solver's lists) names kinds the kernel has."""

from __future__ import annotations

import numpy as np
import pytest

from pidrobust.control.laws import make_controller
from pidrobust.sim import adaptive, kernel, loop


@pytest.mark.parametrize("name, k_is_zero", [("paper-eq5", True), ("nonlinear-hinf", False)])
def test_the_eq5_laws_are_of_kind_paper_eq5(name, k_is_zero, paper_robot):
    """paper-eq5 (k = 0) and nonlinear-hinf (Eq. 5 + 7, k = 1/gamma^2) run as the kernel's kind "paper-eq5"."""
    kind, values = make_controller(name, nominal=paper_robot).kernel_parameters()
    assert kind == "paper-eq5" and kind in kernel.LAW_KINDS and kind in kernel.LAW_SLOTS
    assert bool(np.all(values["k"] == 0)) == k_is_zero
    assert "reference-error" not in kernel.LAW_KINDS and "reference-error" not in kernel.LAW_SLOTS


def test_every_table_keyed_by_kind_names_kernel_kinds():
    """The loop's model terms and the adaptive solver's supported laws / friction name kinds of LAW_KINDS / FRICTION_KINDS."""
    assert set(loop.MODEL_TERMS) <= set(kernel.LAW_KINDS) and set(kernel.LAW_SLOTS) <= set(kernel.LAW_KINDS)
    assert set(adaptive._SUPPORTED_LAWS) <= set(kernel.LAW_KINDS)
    assert set(adaptive._SUPPORTED_FRICTION) <= set(kernel.FRICTION_KINDS)
    assert set(kernel.FRICTION_SLOTS) <= set(kernel.FRICTION_KINDS)


def test_the_adaptive_solver_runs_eq5_and_viscous_coulomb(paper_robot):
    """The adaptive solver accepts the renamed kinds: Eq. 5 with viscous + Coulomb friction runs."""
    from pidrobust.studies import paper

    s = paper.scenario("case2-static", "paper-eq5", duration=0.05)
    run = adaptive.simulate_adaptive(s, rtol=1e-4, atol=1e-7, sample_interval=1e-3)
    assert run.result.t.shape == (50,) and np.isfinite(run.result.q).all()
    assert np.abs(run.result.tau_friction).max() > 0  # the viscous + Coulomb torque acted

"""simulate_batch: what a batch must share (refused with 'split') and what may differ (each row == its single run)."""

import dataclasses

import numpy as np
import pytest

from pidrobust.control.design import design_robust_pid
from pidrobust.control.laws import ComputedTorque, RobustPID
from pidrobust.exceptions import ParameterError
from pidrobust.model.trajectory import default_reference
from pidrobust.plant.disturbance import ConstantDisturbance, RandomDisturbance
from pidrobust.plant.friction import Dahl, LuGre, ViscousCoulomb
from pidrobust.plant.measurement import Measurement
from pidrobust.sim.result import ARRAYS
from pidrobust.sim.simulate import Scenario, simulate, simulate_batch
from pidrobust.studies import paper

DURATION, DT = 0.05, 1e-4


def _paper(plant, **changes) -> Scenario:
    """A short paper-arm scenario (robust PID, Eq. 9, Dahl friction, Td = (-10, 20) N m) with ``changes``."""
    base = Scenario(
        plant,
        RobustPID(),
        paper.trajectory(),
        duration=DURATION,
        dt=DT,
        friction=Dahl(sigma0=[1.0, 1.2], sigma1=1.0, coulomb=[5.0, 1.0]),
        disturbance=ConstantDisturbance([-10.0, 20.0]),
        log_every=5,
    )
    return dataclasses.replace(base, **changes)


def _assert_each_equals_its_single_run(scenarios):
    """Every row of the batch has exactly the arrays of its own single run."""
    batch = simulate_batch(scenarios)
    assert len(batch) == len(scenarios)
    for s, b in zip(scenarios, batch, strict=True):
        alone = simulate(s)
        for name in ARRAYS:
            x, y = getattr(alone, name), getattr(b, name)
            if x is None or y is None:
                assert x is None and y is None, name
            else:
                np.testing.assert_array_equal(x, y, err_msg=name)
    return batch


# ------------------------------------------------------------------------------- refused batches
@pytest.mark.parametrize(
    "changes",
    [
        {"dt": 2 * DT},
        {"duration": 2 * DURATION},
        {"control_period": 2 * DT},
        {"delay": True},
        {"log_every": 10},
    ],
    ids=["dt", "duration", "control_period", "delay", "log_every"],
)
def test_batch_refuses_different_timing(paper_robot, changes):
    """Scenarios differing in dt, duration, control period, delay or log_every raise ParameterError saying to split."""
    a, b = _paper(paper_robot), _paper(paper_robot, **changes)
    for scenarios in ([a, b], [b, a]):
        with pytest.raises(ParameterError, match=r"scenario 1 differs.*split it into batches"):
            simulate_batch(scenarios)
    simulate_batch([b, b])  # each one is fine on its own


def test_batch_refuses_different_joint_counts(paper_robot, ur5):
    """A 2-joint and a 6-joint scenario cannot share a batch: ParameterError saying to split."""
    design = design_robust_pid(ur5, DT)
    six = Scenario(ur5, design.controller(), default_reference(ur5, DURATION), duration=DURATION, dt=DT, log_every=5)
    two = _paper(paper_robot, friction=ViscousCoulomb(1.0, [5.0, 1.0]))
    six = dataclasses.replace(six, friction=ViscousCoulomb(1.0, 1.0))
    with pytest.raises(ParameterError, match=r"joint count.*split it into batches"):
        simulate_batch([two, six])


def test_refusal_holds_with_on_error_return(paper_robot):
    """on_error='return' does not turn an incompatible batch into per-row errors: it still raises."""
    with pytest.raises(ParameterError, match="split"):
        simulate_batch([_paper(paper_robot), _paper(paper_robot, dt=2 * DT)], on_error="return")


def test_batch_refuses_different_law_or_friction_kinds(paper_robot):
    """A robust PID row with a computed-torque row, or Dahl with LuGre friction, cannot share a batch: 'split'."""
    with pytest.raises(ParameterError, match="split"):
        simulate_batch([_paper(paper_robot), _paper(paper_robot, controller=ComputedTorque(paper_robot.copy()))])
    with pytest.raises(ParameterError, match="split"):
        simulate_batch([_paper(paper_robot), _paper(paper_robot, friction=LuGre())])


# ------------------------------------------------------------------------- batches that may run
def test_rows_differing_in_gains_run_together(paper_robot):
    """Rows with different gamma, kp, kv, m_hat equal their single runs bit for bit."""
    controllers = [
        RobustPID(),
        RobustPID(gamma=0.03),
        RobustPID(kp=80.0, kv=18.0, gamma=[0.03, 0.04], m_hat=[1.2, 0.8]),
    ]
    _assert_each_equals_its_single_run([_paper(paper_robot, controller=c) for c in controllers])


def test_rows_differing_in_payload_run_together(paper_robot):
    """Rows on the bare arm, with a point payload and with a heavier link 2 equal their single runs bit for bit."""
    plants = [paper_robot, paper_robot.with_payload("link2", 0.5), paper_robot.with_mass_scale(1.1, ["link2"])]
    batch = _assert_each_equals_its_single_run([_paper(p) for p in plants])
    assert not np.array_equal(batch[0].q, batch[1].q)


def test_rows_differing_in_friction_parameters_run_together(paper_robot):
    """Rows with different Dahl sigma0 / Fc (one friction class) equal their single runs bit for bit."""
    frictions = [
        Dahl(sigma0=[1.0, 1.2], sigma1=1.0, coulomb=[5.0, 1.0]),
        Dahl(sigma0=[2.0, 0.6], sigma1=1.0, coulomb=[5.0, 1.0]),
        Dahl(sigma0=[1.0, 1.2], sigma1=[0.5, 2.0], coulomb=[3.0, 2.0]),
    ]
    batch = _assert_each_equals_its_single_run([_paper(paper_robot, friction=f) for f in frictions])
    assert not np.array_equal(batch[0].tau_friction, batch[2].tau_friction)


def test_rows_differing_in_disturbance_and_noise_seeds_run_together(paper_robot):
    """Rows with different random-disturbance and measurement-noise seeds equal their single runs bit for bit."""
    scenarios = [
        _paper(
            paper_robot,
            disturbance=ConstantDisturbance([-10.0, 20.0]) + RandomDisturbance([1.0, 2.0], nv=2, hold=0.01, seed=seed),
            measurement=Measurement(q_noise=1e-4, seed=seed),
        )
        for seed in (0, 1, 2)
    ]
    batch = _assert_each_equals_its_single_run(scenarios)
    assert not np.array_equal(batch[0].tau_disturbance, batch[1].tau_disturbance)


def test_rows_differing_in_everything_allowed_run_together(paper_robot):
    """Gains, payload, friction parameters and seeds all differing at once: each row equals its single run."""
    scenarios = [
        _paper(
            plant,
            controller=RobustPID(gamma=0.0275 * (1 + 0.1 * i)),
            friction=Dahl(sigma0=[1.0, 1.2 + 0.1 * i], sigma1=1.0, coulomb=[5.0, 1.0]),
            disturbance=RandomDisturbance([1.0, 2.0], nv=2, hold=0.01, seed=10 + i),
        )
        for i, plant in enumerate([paper_robot.with_payload("link2", 0.2), paper_robot, paper_robot])
    ]
    _assert_each_equals_its_single_run(scenarios)


def test_aba_rows_differing_in_gains_payload_and_friction_run_together(ur5):
    """On UR5 (ABA plants) rows with different kp, payloads and viscous friction equal their single runs."""
    reference = default_reference(ur5, 0.05)
    heavy = ur5.with_payload("tool0", 1.0)
    scenarios = [
        Scenario(
            plant,
            ComputedTorque(ur5.copy(), kp=kp, kv=20.0),
            reference,
            duration=0.05,
            dt=1e-3,
            friction=ViscousCoulomb(viscous, 0.5),
            disturbance=RandomDisturbance(0.5, nv=6, hold=0.01, seed=seed),
        )
        for plant, kp, viscous, seed in [(ur5, 100.0, 0.1, 0), (heavy, 80.0, 0.2, 1), (ur5, 120.0, 0.1, 2)]
    ]
    _assert_each_equals_its_single_run(scenarios)


def test_rows_differing_in_limits_reference_start_and_noise_level_run_together(paper_robot):
    """Torque limits, references, initial states and noise amplitudes may differ per row: each equals its single run."""
    noisy = Measurement(q_noise=1e-4, seed=3)
    scenarios = [
        _paper(paper_robot, measurement=noisy),
        _paper(paper_robot, measurement=Measurement(q_noise=3e-4, v_noise=1e-3, seed=3), torque_limit=[300.0, 100.0]),
        _paper(
            paper_robot, measurement=noisy, torque_limit="urdf", trajectory=default_reference(paper_robot, DURATION)
        ),
        _paper(paper_robot, measurement=noisy, q0=np.array([0.6, 1.0]), v0=np.zeros(2)),
    ]
    _assert_each_equals_its_single_run(scenarios)


def test_model_based_rows_with_different_nominal_models_run_together(paper_robot):
    """Computed-torque rows whose nominal models differ (payload known or not) equal their single runs."""
    heavy = paper_robot.with_payload("link2", 0.5)
    scenarios = [
        _paper(plant, controller=ComputedTorque(nominal, kp=100.0, kv=20.0))
        for plant, nominal in [(heavy, paper_robot.copy()), (heavy, heavy.copy()), (paper_robot, paper_robot.copy())]
    ]
    batch = _assert_each_equals_its_single_run(scenarios)
    assert not np.array_equal(batch[0].tau, batch[1].tau)


@pytest.mark.parametrize("arm", ["paper", "ur5"])
def test_rows_each_on_a_plant_of_its_own_run_together(paper_robot, ur5, arm):
    """A Monte Carlo study's shape, every row its own payload (more rows than one segment holds, so the
    rows are advanced in several segments one after the other): each row equals its single run."""
    from pidrobust.dynamics.forward import LONE_ROWS_PER_SEGMENT

    rows = LONE_ROWS_PER_SEGMENT + 3
    if arm == "paper":
        scenarios = [_paper(paper_robot.with_payload("link2", 0.01 * (i + 1)), duration=0.005) for i in range(rows)]
    else:
        reference = default_reference(ur5, 0.02)
        scenarios = [
            Scenario(
                ur5.with_payload("tool0", 0.05 * (i + 1)),
                RobustPID(kp=100, kv=20, gamma=1.0, m_hat=0.1),
                reference,
                duration=0.02,
                dt=1e-3,
                friction=ViscousCoulomb(0.1, 0.5),
            )
            for i in range(rows)
        ]
    batch = _assert_each_equals_its_single_run(scenarios)
    assert not np.array_equal(batch[0].q, batch[-1].q)

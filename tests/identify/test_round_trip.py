"""Round trip: simulate UR5 and Panda with known friction, armature and a payload, log them as a real
arm would (1 % torque noise, 2^-16 rad encoders), identify, and find the values again."""

import numpy as np
import pytest

import pidrobust
from pidrobust.identify.preprocess import split_by_time
from pidrobust.identify.regressor import inertial_parameters
from pidrobust.identify.solve import pseudo_inertia

from ._logs import DEAD_BAND, known_friction, simulated_log

#: Filter cut-off [Hz] of the simulated logs: their velocity is the simulator's (no noise to remove);
#: the default 10 Hz would smear the acceleration step of each velocity reversal over +-50 ms (40 Hz: still
#: 1.35x the noise on UR5 joint 1 with the true parameters, through the other joints' reversals).
CUTOFF = 100.0
ARMS = {"ur5": {}, "panda": {"lock_fingers": True}}


def round_trip(name: str, logs, payload_duration: float = 8.0) -> dict:
    """The round trip on arm ``name``: the arm (URDF, plus 0.05-0.01 kg m^2 armature and `known_friction`)
    identified from a fitted log validated on another, and a 1 kg flange payload identified with the arm
    frozen. ``logs(prior, truth, friction) -> (fit log, validation log, noise sigma [N m], payload
    reference or None: the multi-sine)`` makes the logs."""
    prior = pidrobust.load_robot(name, **ARMS[name])  # what the identification is given: the URDF alone
    armature = np.linspace(0.05, 0.01, prior.nv)
    truth = prior.with_armature(armature)
    friction = known_friction(truth)
    fit, check, sigma, payload_reference = logs(prior, truth, friction)
    ident = pidrobust.identify(fit, prior, validate=check, armature=True, dead_band=DEAD_BAND, cutoff=CUTOFF)
    flange = truth.entry.flange
    loaded = truth.with_payload(flange, 1.0, com=(0.01, 0.0, 0.05))
    payload_log, _ = simulated_log(
        loaded, friction, duration=payload_duration, dt=1e-4, seed=4, reference=payload_reference
    )
    payload = pidrobust.identify(payload_log, truth, payload=flange, armature=False, dead_band=DEAD_BAND, cutoff=CUTOFF)
    return {
        "name": name,
        "prior": prior,
        "armature": armature,
        "friction": friction,
        "sigma": sigma,
        "ident": ident,
        "payload": payload,
    }


def _multisine_logs(prior, truth, friction):
    """18 s of the multi-sine: the first two thirds fitted, the last third held out."""
    log, sigma = simulated_log(truth, friction, duration=18.0, dt=1e-4)
    fit_log, check_log = split_by_time(log, 2 / 3)
    return fit_log, check_log, sigma, None


@pytest.fixture(scope="module", params=list(ARMS))
def trip(request):
    return round_trip(request.param, _multisine_logs)


def test_viscous_and_coulomb_within_5_percent(trip):
    """Every joint's identified Fv and Fc are within 5 % of the simulated ones."""
    f = trip["ident"].fitted.friction
    np.testing.assert_allclose(f[:, 0], trip["friction"].viscous, rtol=0.05)
    np.testing.assert_allclose(f[:, 1], trip["friction"].coulomb, rtol=0.05)


def test_armature_within_10_percent(trip):
    """Each joint's armature, where the data see it alone, is within 10 % of the simulated 0.05-0.01
    kg m^2; where it regroups with link inertias about the same axis (UR5's and Panda's first joints:
    the base parameter names it), that combination is within 2 % (the split is the prior's)."""
    f = trip["ident"].fitted
    truth = np.concatenate(
        [
            inertial_parameters(trip["prior"]),
            trip["armature"],
            trip["friction"].viscous,
            trip["friction"].coulomb,
            np.zeros(trip["prior"].nv),
        ]
    )
    expected, found = f.base.base_parameters(truth), f.base_values
    alone = 0
    for j, joint in enumerate(f.layout.joints):
        (k,) = [i for i, name in enumerate(f.base.names) if name.startswith(f"{joint}.armature")]
        if f.base.names[k] == f"{joint}.armature":
            alone += 1
            assert abs(f.armature[j] / trip["armature"][j] - 1) < 0.10, (joint, f.armature[j])
        else:
            assert abs(found[k] / expected[k] - 1) < 0.02, (f.base.names[k], found[k], expected[k])
    assert alone >= trip["prior"].nv - 2


def test_payload_mass_within_3_percent(trip):
    """1 kg at the flange, the arm frozen: the identified mass is within 3 %, its centre of mass within 5 mm."""
    p = trip["payload"].fitted.payload
    assert abs(p["mass"] - 1.0) < 0.03
    assert np.linalg.norm(p["com"] - [0.01, 0.0, 0.05]) < 5e-3


def test_held_out_torque_within_1_2x_noise(trip):
    """On the last third (not fitted), the torque residual per joint outside the dead band is within
    1.2x the injected noise (inside it stiction makes the torque no function of the velocity)."""
    res = trip["ident"].residuals["validation"]["rms_moving"]
    assert np.all(res <= 1.2 * trip["sigma"]), res / trip["sigma"]


def test_identified_arm_is_physically_consistent(trip):
    """Every body's pseudo-inertia is positive definite, friction levels and armature are >= 0."""
    f = trip["ident"].fitted
    for body in f.inertias:
        assert np.linalg.eigvalsh(pseudo_inertia(body))[0] > 0
    assert np.all(f.friction >= 0) and np.all(f.armature >= 0)

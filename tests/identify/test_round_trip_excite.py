"""Issue 35: the identification round trip of issue 34 (tests/identify/test_round_trip.py) fitted on
a ``pidrobust excite`` trajectory of half its duration (9 s instead of 18 s, all of it fitted),
held out on another motion (6 s of the multi-sine), with the same tolerances: the friction and
payload tests are that module's, run on this module's ``trip``."""

import numpy as np
import pytest

import pidrobust
from pidrobust.identify.excitation import design_excitation

from ._logs import DEAD_BAND, known_friction, simulated_log
from .test_round_trip import ARMS, CUTOFF
from .test_round_trip import test_payload_mass_within_3_percent as test_payload_mass_within_3_percent  # noqa: F401
from .test_round_trip import test_viscous_and_coulomb_within_5_percent as test_viscous_and_coulomb_within_5_percent  # noqa: F401

#: Half the 18 s of the multi-sine round trip; the payload's 8 s log likewise becomes 4 s.
DURATION, PAYLOAD_DURATION = 9.0, 4.0


@pytest.fixture(scope="module", params=list(ARMS))
def trip(request):
    name = request.param
    prior = pidrobust.load_robot(name, **ARMS[name])
    armature = np.linspace(0.05, 0.01, prior.nv)
    truth = prior.with_armature(armature)
    friction = known_friction(truth)
    # designed on what the identification is given (the URDF), converged (no time cut: reproducible)
    excite = design_excitation(prior, duration=DURATION, seed=0, time_limit=600)
    log, _ = simulated_log(truth, friction, duration=DURATION, dt=1e-4, reference=excite.trajectory)
    check, sigma = simulated_log(truth, friction, duration=6.0, dt=1e-4, seed=2)
    ident = pidrobust.identify(log, prior, validate=check, armature=True, dead_band=DEAD_BAND, cutoff=CUTOFF)
    flange = truth.entry.flange
    loaded = truth.with_payload(flange, 1.0, com=(0.01, 0.0, 0.05))
    short = design_excitation(prior, duration=PAYLOAD_DURATION, seed=1, time_limit=600)
    payload_log, _ = simulated_log(
        loaded, friction, duration=PAYLOAD_DURATION, dt=1e-4, seed=4, reference=short.trajectory
    )
    payload = pidrobust.identify(payload_log, truth, payload=flange, armature=False, dead_band=DEAD_BAND, cutoff=CUTOFF)
    return {
        "name": name,
        "armature": armature,
        "friction": friction,
        "sigma": sigma,
        "ident": ident,
        "payload": payload,
    }


def test_armature_within_10_percent_where_seen_alone(trip):
    """Each armature the data see alone (not regrouped with link inertias) is within 10 %."""
    f = trip["ident"].fitted
    alone = [j for j, joint in enumerate(f.layout.joints) if f"{joint}.armature" in f.base.names]
    assert len(alone) >= len(f.layout.joints) - 2
    np.testing.assert_allclose(f.armature[alone], trip["armature"][alone], rtol=0.10)


def test_held_out_torque_within_1_2x_noise(trip):
    """On the held-out motion the torque residual per joint outside the dead band is within 1.2x
    the injected noise."""
    res = trip["ident"].residuals["validation"]["rms_moving"]
    assert np.all(res <= 1.2 * trip["sigma"]), res / trip["sigma"]

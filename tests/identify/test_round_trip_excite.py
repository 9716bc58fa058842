"""Issue 35: the identification round trip of issue 34 (tests/identify/test_round_trip.py) fitted on
a ``pidrobust excite`` trajectory of half its duration (9 s instead of 18 s, all of it fitted),
held out on another motion (6 s of the multi-sine), with the same tolerances: the friction and
payload tests are that module's, run on this module's ``trip``."""

import numpy as np
import pytest

from pidrobust.identify.excitation import design_excitation

from ._logs import simulated_log
from .test_round_trip import ARMS, round_trip
from .test_round_trip import test_payload_mass_within_3_percent as test_payload_mass_within_3_percent  # noqa: F401
from .test_round_trip import test_viscous_and_coulomb_within_5_percent as test_viscous_and_coulomb_within_5_percent  # noqa: F401

#: Half the 18 s of the multi-sine round trip; the payload's 8 s log likewise becomes 4 s.
DURATION, PAYLOAD_DURATION = 9.0, 4.0


def _excitation_logs(prior, truth, friction):
    """The fitted log on an excitation designed on what the identification is given (the URDF),
    converged (no time cut: reproducible); 6 s of the multi-sine held out; a shorter excitation for the payload."""
    excite = design_excitation(prior, duration=DURATION, seed=0, time_limit=600)
    log, _ = simulated_log(truth, friction, duration=DURATION, dt=1e-4, reference=excite.trajectory)
    check, sigma = simulated_log(truth, friction, duration=6.0, dt=1e-4, seed=2)
    short = design_excitation(prior, duration=PAYLOAD_DURATION, seed=1, time_limit=600)
    return log, check, sigma, short.trajectory


@pytest.fixture(scope="module", params=list(ARMS))
def trip(request):
    return round_trip(request.param, _excitation_logs, payload_duration=PAYLOAD_DURATION)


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

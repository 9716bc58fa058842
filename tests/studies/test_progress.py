"""The long analyses report their progress: ``progress(done, total[, label])`` climbs to done == total."""

import pytest

from pidrobust.studies.analysis.attenuation import attenuation_study
from pidrobust.studies.analysis.gamma import gamma_sweep
from pidrobust.studies.analysis.sampling import sampling_study


class Calls:
    """A progress callback that records its calls (done, total)."""

    def __init__(self):
        self.seen = []

    def __call__(self, done, total, label=None):
        self.seen.append((done, total))


def _climbs_to_the_end(calls):
    seen = calls.seen
    assert seen, "progress was never called"
    dones = [d for d, _ in seen]
    assert dones == sorted(dones) and seen[-1][0] == seen[-1][1]


def test_attenuation_reports_each_signal():
    """One call per measured signal plus the worst signal's replay, ending at total."""
    calls = Calls()
    study = attenuation_study(
        "paper",
        "nonlinear-hinf",
        signals=2,
        search_starts=1,
        search_steps=1,
        power_iterations=1,
        duration=0.2,
        progress=calls,
    )
    _climbs_to_the_end(calls)
    assert len(calls.seen) == len(study.samples) + 1


@pytest.mark.parametrize("gammas", [None, (0.05, 0.1)])
def test_sampling_reports_each_limit(gammas):
    """The given gains' limit first, then one call per gamma of the curve."""
    calls = Calls()
    study = sampling_study("paper", "robust-pid", gammas=gammas, duration=0.3, rtol=0.2, progress=calls)
    _climbs_to_the_end(calls)
    assert len(calls.seen) == (1 if study.curve is None else len(study.curve.points))


def test_gamma_sweep_reports_its_runs():
    """The sweep's runs are reported when their chunk finishes."""
    calls = Calls()
    gamma_sweep("paper", [0.05, 0.1], duration=0.1, progress=calls)
    _climbs_to_the_end(calls)
    assert calls.seen[-1] == (2, 2)

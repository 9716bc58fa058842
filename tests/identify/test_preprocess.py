"""prepare: stale rows out, a uniform grid, zero-phase filtering, derivatives that match the
analytic ones; split_by_time; the real Panda log prepared by the protocol of its README."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

import pidrobust
from pidrobust.exceptions import ParameterError
from pidrobust.identify.preprocess import Samples, prepare, split_by_time
from pidrobust.io.logs import JointLog, read_log
from tests.identify.panda_data import panda_log

AMPLITUDE, FREQUENCY = 0.4, 0.5  # [rad], [Hz]
W = 2 * np.pi * FREQUENCY


def sine_log(duration=4.0, step=1e-3, jitter=0.3, with_v=True, seed=0) -> JointLog:
    """Two joints moving as A sin(w t) and A cos(w t), sampled with jittering steps (+-30 %)."""
    rng = np.random.default_rng(seed)
    t = np.concatenate([[0.0], np.cumsum(step * (1 + jitter * rng.uniform(-1, 1, int(duration / step))))])
    q = AMPLITUDE * np.column_stack([np.sin(W * t), np.cos(W * t)])
    v = AMPLITUDE * W * np.column_stack([np.cos(W * t), -np.sin(W * t)])
    tau = 3.0 * np.column_stack([np.sin(W * t), np.cos(W * t)]) + [1.0, -2.0]
    return JointLog(t, q, v if with_v else None, tau, ("a", "b"), "sine", "0" * 64, (), rate=1 / step)


def analytic(t):
    a = -AMPLITUDE * W**2 * np.column_stack([np.sin(W * t), np.cos(W * t)])
    v = AMPLITUDE * W * np.column_stack([np.cos(W * t), -np.sin(W * t)])
    return v, a


def interior(s: Samples, margin=0.5):
    return (s.t > s.t[0] + margin) & (s.t < s.t[-1] - margin)


@pytest.mark.parametrize("with_v", [True, False])
def test_derivatives_match_the_analytic_ones_away_from_the_ends(with_v):
    """A sine's v and a by the pipeline (from the logged v, or from q twice) match the analytic ones."""
    s = prepare(sine_log(with_v=with_v))
    v, a = analytic(s.t)
    inside = interior(s)
    np.testing.assert_allclose(s.v[inside], v[inside], rtol=0, atol=1e-4 * AMPLITUDE * W)
    np.testing.assert_allclose(s.a[inside], a[inside], rtol=0, atol=1e-3 * AMPLITUDE * W**2)
    assert np.abs(s.a[inside] - a[inside]).max() > 0  # really computed, not copied


def test_stale_rows_are_dropped_and_counted():
    """Rows that repeat the previous q (with a new time stamp) change nothing once dropped."""
    clean = sine_log()
    stale_at = np.arange(10, len(clean.t) - 10, 17)
    t = np.insert(clean.t, stale_at, 0.5 * (clean.t[stale_at - 1] + clean.t[stale_at]))
    rows = np.insert(np.arange(len(clean.t)), stale_at, stale_at - 1)  # each stale row repeats its predecessor
    stale = JointLog(t, clean.q[rows], clean.v[rows], clean.tau[rows], clean.joint_names, "stale", "", (), rate=1e3)
    a, b = prepare(clean, rate=1e3), prepare(stale, rate=1e3)
    for name in ("t", "q", "v", "a", "tau", "tau_raw"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert f"{len(stale_at)} stale rows dropped" in "\n".join(b.notes)
    kept = prepare(stale, rate=1e3, drop_stale=False)
    assert not np.array_equal(kept.q, a.q)


def test_grid_is_uniform_and_the_rate_is_the_logs():
    """The samples lie on a uniform grid at the log's rate, from its first time stamp."""
    log = sine_log()
    s = prepare(log)
    assert s.rate == 1e3 and s.t[0] == log.t[0] and s.t[-1] <= log.t[-1]
    np.testing.assert_allclose(np.diff(s.t), 1e-3, rtol=0, atol=1e-12)
    assert prepare(log, rate=250.0).t.size == pytest.approx(s.t.size / 4, abs=1)


def test_filter_is_zero_phase():
    """A slow sine passes the filter with no lag (a causal filter of the same order lags by ~40 ms)."""
    s = prepare(sine_log(), cutoff=10.0)
    inside = interior(s)
    assert np.abs(s.tau - s.tau_raw)[inside].max() < 1e-4 * 3.0
    sos = signal.butter(4, 10.0, fs=s.rate, output="sos")
    causal = signal.sosfilt(sos, s.tau_raw - s.tau_raw[0], axis=0) + s.tau_raw[0]
    assert np.abs(causal - s.tau_raw)[inside].max() > 0.1  # the check could fail: a lag would show


def test_filter_removes_what_is_above_the_cutoff():
    """Noise at 100 Hz on tau is attenuated by the 10 Hz filter (forward and backward: 1e-8)."""
    log = sine_log(jitter=0.0)
    noisy = JointLog(log.t, log.q, log.v, log.tau + 0.5 * np.sin(2 * np.pi * 100 * log.t)[:, None], log.joint_names,
                     "noisy", "", (), rate=1e3)  # fmt: skip
    s, ref = prepare(noisy), prepare(log)
    inside = interior(s)
    assert np.abs(s.tau - ref.tau)[inside].max() < 1e-3
    assert np.abs(s.tau_raw - ref.tau_raw)[inside].max() > 0.4


def test_same_input_same_output():
    """Two runs on the same log give identical arrays."""
    a, b = prepare(sine_log()), prepare(sine_log())
    for name in ("t", "q", "v", "a", "tau", "tau_raw"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert a.notes == b.notes


def test_decimate_and_settings():
    """decimate keeps every k-th sample; a cut-off at the decimated Nyquist rate and bad settings are refused."""
    log = sine_log()
    full, half = prepare(log), prepare(log, decimate=2)
    np.testing.assert_array_equal(half.t, full.t[::2])
    np.testing.assert_array_equal(half.a, full.a[::2])
    assert half.rate == 500.0 and "decimated by 2 to 500 Hz" in half.notes[-1]
    with pytest.raises(ParameterError, match=r"cutoff 300 Hz is not below the Nyquist rate 250 Hz.*decimate 2"):
        prepare(log, cutoff=300.0, decimate=2)
    for bad, match in (({"cutoff": -1.0}, "cutoff"), ({"order": 0}, "order"), ({"decimate": 1.5}, "decimate"),
                       ({"rate": np.nan}, "rate")):  # fmt: skip
        with pytest.raises(ParameterError, match=match):
            prepare(log, **bad)


def test_too_few_samples_for_the_filter():
    """A log shorter than the filter's padding, or than min_samples, is refused, saying how many are needed."""
    with pytest.raises(ParameterError, match=r"sine: 9 samples at 1000 Hz \(the order-4 filter\), at least 16"):
        prepare(sine_log(duration=0.008, jitter=0.0))
    with pytest.raises(ParameterError, match=r"sine: 4001 samples after decimation, at least 5000"):
        prepare(sine_log(jitter=0.0), min_samples=5000)


def test_split_by_time():
    """The two parts hold the rows before and from 60 % of the duration, keep the log's rate, and say so."""
    log = sine_log()
    first, last = split_by_time(log, 0.6)
    cut = 0.6 * log.duration
    assert first.t[-1] < cut <= last.t[0]
    np.testing.assert_array_equal(np.concatenate([first.q, last.q]), log.q)
    assert first.rate == last.rate == log.rate
    assert first.notes[-1].startswith("the first 60 % of the log by time") and "last 40 %" in last.notes[-1]
    for fraction in (0.0, 1.0, 1.2, "x"):
        with pytest.raises(ParameterError, match="fraction"):
            split_by_time(log, fraction)


def test_real_panda_log_by_the_protocol():
    """Gaz et al.'s Panda log: split 60 / 40 by time, each part resampled to 1 kHz without its stale
    rows and filtered at 10 Hz (4th order) on its own."""
    robot = pidrobust.load_robot("panda", lock_fingers=True)
    log = read_log(panda_log(), robot=robot)
    parts = [prepare(p, cutoff=10.0, order=4) for p in split_by_time(log, 0.6)]
    for s in parts:
        assert s.rate == pytest.approx(1000.0, rel=1e-9)
        np.testing.assert_allclose(np.diff(s.t), 1e-3, rtol=0, atol=1e-9)
        assert np.isfinite(s.a).all() and s.tau.shape == s.tau_raw.shape == (len(s.t), 7)
    dropped = [int(next(n for n in s.notes if "stale rows dropped" in n).split()[0]) for s in parts]
    assert sum(dropped) == 1255
    assert parts[0].t.size + parts[1].t.size == pytest.approx(21000, abs=3)
    # the filter keeps the torque's motion: what it removes is a fraction of the signal on every joint
    removed = np.sqrt(np.mean((parts[1].tau - parts[1].tau_raw) ** 2, axis=0))
    assert np.all(removed < 0.2 * np.sqrt(np.mean(parts[1].tau_raw ** 2, axis=0)))

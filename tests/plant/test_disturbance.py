"""Disturbance torques: seeded reproducibility, amplitude bounds, prefix stability, sums, bad input."""

import numpy as np
import pytest

from pidrobust import DimensionError, ParameterError
from pidrobust.plant.disturbance import (
    ConstantDisturbance,
    NoDisturbance,
    RandomDisturbance,
    SinusoidDisturbance,
    StepDisturbance,
    Sum,
)
from pidrobust.studies import paper

T = np.arange(20000) * 1e-3  # 20 s at 1 ms, built as the simulator builds its times (n dt) [s]


def _random(kind, seed=11, **kwargs):
    if kind == "piecewise":
        return RandomDisturbance([1.0, 2.0], nv=2, hold=0.05, seed=seed, **kwargs)
    return RandomDisturbance([1.0, 2.0], nv=2, bandwidth=5.0, components=8, seed=seed, **kwargs)


KINDS = ["piecewise", "band-limited"]


@pytest.mark.parametrize("kind", KINDS)
def test_same_seed_same_signal(kind):
    """Two disturbances built with the same seed give identical values; another seed differs."""
    a, b, c = _random(kind, 3).values(T), _random(kind, 3).values(T), _random(kind, 4).values(T)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


@pytest.mark.parametrize("kind", KINDS)
def test_injected_generator_is_reproducible(kind):
    """A seed drawn from an injected Generator reproduces with the same Generator seed; describe() keeps that seed."""
    a = _random(kind, seed=None, rng=np.random.default_rng(9))
    b = _random(kind, seed=None, rng=np.random.default_rng(9))
    np.testing.assert_array_equal(a.values(T), b.values(T))
    np.testing.assert_array_equal(_random(kind, seed=a.describe()["seed"]).values(T), a.values(T))


@pytest.mark.parametrize("kind", KINDS)
def test_amplitude_bound_is_respected_and_approached(kind):
    """|Td_j| <= amplitude_j at all times, and the signal does use its range (max > half the bound)."""
    d = _random(kind)
    values = d.values(T)
    assert values.shape == (len(T), 2)
    np.testing.assert_array_equal(d.bound(), [1.0, 2.0])
    assert np.all(np.abs(values) <= d.bound())
    assert np.all(np.abs(values).max(axis=0) > 0.5 * d.bound())
    assert np.all(np.abs(values.mean(axis=0)) < 0.25 * d.bound())  # zero-mean-ish, not a constant


def test_piecewise_random_holds_each_value():
    """The piecewise-constant signal changes only at multiples of the hold time."""
    d = _random("piecewise")
    values = d.values(T)
    changes = np.flatnonzero(np.any(np.diff(values, axis=0) != 0, axis=1)) + 1
    np.testing.assert_allclose(T[changes] / 0.05, np.round(T[changes] / 0.05), atol=1e-9)
    assert len(changes) > 0.9 * (T[-1] / 0.05)


def test_band_limited_random_has_no_content_above_bandwidth():
    """The band-limited signal's spectrum is negligible above its bandwidth."""
    d = RandomDisturbance(1.0, nv=1, bandwidth=5.0, components=16, seed=2)
    t = np.arange(0, 200.0, 1e-2)
    spectrum = np.abs(np.fft.rfft(d.values(t)[:, 0] * np.hanning(len(t))))
    freq = np.fft.rfftfreq(len(t), 1e-2)
    assert spectrum[freq > 6.0].max() < 1e-2 * spectrum.max()


@pytest.mark.parametrize("kind", KINDS)
def test_prefix_stable_across_horizons(kind):
    """The values on [0, 2 s] are the same whether the horizon is 2 s or 20 s (or sampled in pieces)."""
    d = _random(kind)
    short = T[T < 2.0]
    np.testing.assert_array_equal(d.values(short), d.values(T)[: len(short)])
    np.testing.assert_array_equal(d.values(T[5000:7000]), d.values(T)[5000:7000])


def test_sum_adds_values_and_bounds():
    """Sum((a, b, c)) and a + b + c give the sum of the values and of the bounds, flattened into one Sum."""
    a = ConstantDisturbance(paper.TD)
    b = SinusoidDisturbance([1.0, 0.5], frequency=[0.5, 2.0], phase=[0.0, 1.0])
    c = _random("piecewise")
    total = a + b + c
    assert isinstance(total, Sum) and len(total.terms) == 3
    expected = a.values(T) + b.values(T) + c.values(T)
    np.testing.assert_allclose(total.values(T), expected, rtol=1e-15, atol=1e-15)
    np.testing.assert_array_equal(Sum((a, b, c)).values(T), total.values(T))
    np.testing.assert_array_equal(total.bound(), [10 + 1 + 1, 20 + 0.5 + 2])
    assert [term["type"] for term in total.describe()["terms"]] == ["constant", "sinusoid", "random"]


def test_deterministic_signals_have_their_formulas():
    """Constant, step and sinusoid give their closed forms; none gives zero."""
    np.testing.assert_array_equal(ConstantDisturbance(paper.TD).values(T[:3]), [[-10, 20]] * 3)
    step = StepDisturbance([1.0, -2.0], start=0.5).values(np.array([0.0, 0.4999, 0.5, 3.0]))
    np.testing.assert_array_equal(step, [[0, 0], [0, 0], [1, -2], [1, -2]])
    sine = SinusoidDisturbance([2.0, 1.0], frequency=[0.5, 1.0], phase=[0.0, np.pi / 2])
    np.testing.assert_allclose(
        sine.values(T), np.column_stack([2 * np.sin(np.pi * T), np.sin(2 * np.pi * T + np.pi / 2)]), atol=1e-12
    )
    np.testing.assert_array_equal(NoDisturbance().values(T[:4]), np.zeros((4, 1)))


def test_paper_random_disturbance_is_case3_choice():
    """paper.random_disturbance() is piecewise constant, amplitude (1, 2) N m, hold 0.05 s, seed 2024."""
    d = paper.random_disturbance()
    assert d.describe() == {
        "type": "random",
        "amplitude": [1.0, 2.0],
        "hold": 0.05,
        "bandwidth": None,
        "components": 16,
        "seed": 2024,
    }


# ---------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    "build, error, pattern",
    [
        (lambda: ConstantDisturbance([np.nan, 1.0]), ParameterError, "constant disturbance value must be finite"),
        (lambda: ConstantDisturbance(np.ones((2, 2, 2))), DimensionError, "constant disturbance value"),
        (lambda: StepDisturbance(1.0, start=-1.0), ParameterError, "step start must be >= 0"),
        (lambda: StepDisturbance(np.inf), ParameterError, "step disturbance value must be finite"),
        (lambda: StepDisturbance(1.0, start=[0.0, 1.0]), (ParameterError, DimensionError), "step start"),
        (lambda: SinusoidDisturbance(1.0, frequency=-1.0), ParameterError, "sinusoid frequency must be >= 0"),
        (lambda: SinusoidDisturbance([1.0, np.inf]), ParameterError, "sinusoid amplitude must be finite"),
        (lambda: SinusoidDisturbance(1.0, phase=np.nan), ParameterError, "sinusoid phase must be finite"),
        (lambda: RandomDisturbance(-1.0, nv=2, seed=0), ParameterError, "random amplitude must be >= 0"),
        (lambda: RandomDisturbance(np.nan, nv=2, seed=0), ParameterError, "random amplitude must be finite"),
        (lambda: RandomDisturbance([1, 2, 3], nv=2, seed=0), DimensionError, "random amplitude"),
        (lambda: RandomDisturbance(1.0, nv=2, hold=0.0, seed=0), ParameterError, "random hold must be > 0"),
        (lambda: RandomDisturbance(1.0, nv=2, hold=[0.1, 0.2], seed=0), (ParameterError, DimensionError), "hold"),
        (lambda: RandomDisturbance(1.0, nv=2, bandwidth=-5.0, seed=0), ParameterError, "random bandwidth must be > 0"),
        (lambda: RandomDisturbance(1.0, nv=2, bandwidth=np.inf, seed=0), ParameterError, "random bandwidth"),
        (lambda: RandomDisturbance(1.0, nv=2, components=0, seed=0), ParameterError, "components must be >= 1"),
        (lambda: RandomDisturbance(1.0, nv=2), ParameterError, "needs seed=<int> or rng="),
        (lambda: Sum((ConstantDisturbance(1.0), 3.0)), ParameterError, "takes Disturbance objects, got float"),
    ],
    ids=lambda x: None,
)
def test_bad_disturbance_input_is_clear(build, error, pattern):
    """Negative or non-finite parameters and wrong shapes raise ParameterError / DimensionError naming the parameter."""
    with pytest.raises(error, match=pattern):
        build()


def test_adding_a_non_disturbance_is_a_type_error():
    """disturbance + number is not defined (TypeError), so a typo cannot silently add a scalar."""
    with pytest.raises(TypeError):
        ConstantDisturbance(1.0) + 3.0


def test_random_disturbance_accepts_a_seed_sequence():
    """A numpy SeedSequence seeds the signal like an int does: same sequence, same signal."""
    from pidrobust.plant.disturbance import RandomDisturbance

    t = np.linspace(0, 1, 50)
    a = RandomDisturbance(1.0, nv=2, seed=np.random.SeedSequence(5)).values(t)
    b = RandomDisturbance(1.0, nv=2, seed=np.random.SeedSequence(5)).values(t)
    np.testing.assert_array_equal(a, b)
    assert np.abs(a).max() <= 1.0


def test_random_hold_far_below_the_step_draws_only_the_levels_sampled():
    """hold = 1e-12 s: the levels at the sampled times are the same rows of the same stream as a
    dense draw gives, and no 1e12-row array is drawn (issue 23: it asked for 2.9 TiB)."""
    from pidrobust.plant.disturbance import RandomDisturbance

    d = RandomDisturbance(amplitude=[1.0, 2.0], nv=2, hold=1e-6, seed=7)
    t = np.arange(0, 200) * 1e-4  # 100 levels between samples: the sparse path
    dense = np.vstack([d.values(t[k : k + 1]) for k in range(t.size)])  # one sample at a time: dense draws
    assert np.array_equal(d.values(t), dense)
    tiny = RandomDisturbance(amplitude=[1.0, 2.0], nv=2, hold=1e-12, seed=7).values(np.arange(0, 2048) * 1e-4)
    assert tiny.shape == (2048, 2) and np.all(np.abs(tiny) <= [1.0, 2.0])
    assert len(np.unique(tiny[:, 0])) == 2048  # a fresh level at every sample


def test_memory_check_names_the_size():
    """What would not fit in memory is refused before allocating, with the size in the message."""
    from pidrobust._checks import memory

    memory(1024, "a small array")
    with pytest.raises(ParameterError, match="a huge array would need 7.28 TiB of memory, more than this machine"):
        memory(8 * 10**12, "a huge array")

"""Disturbance torques Td [N m] (the paper's Eq. 1: ``M a = tau - C v - G - F - Td``).

A disturbance is a function of time, ``values(t) -> (T, nv)`` for times ``t`` of shape (T,); the
simulator samples it for the whole run before stepping. Randomness comes only from a seed or
an injected ``numpy.random.Generator``: the same seed gives the same signal, whatever the horizon.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pidrobust._checks import as_list, integer, per_joint, scalar
from pidrobust.exceptions import DimensionError, ParameterError


class Disturbance:
    """Base class: zero disturbance. Subclasses implement `values` and `describe`."""

    name = "none"

    def values(self, t) -> np.ndarray:
        """Disturbance torque at times ``t`` (T,) [s] for ``nv`` joints: shape (T, nv) (or (T, 1))."""
        t = np.asarray(t, dtype=float).reshape(-1)
        return np.zeros((t.shape[0], 1))

    def bound(self) -> np.ndarray:
        """An upper bound of |Td| per joint [N m]."""
        return np.zeros(1)

    def describe(self) -> dict:
        return {"type": self.name}

    def __add__(self, other: Disturbance) -> Disturbance:
        if not isinstance(other, Disturbance):
            return NotImplemented
        return Sum((self, other))


class NoDisturbance(Disturbance):
    """Zero torque."""


@dataclass(frozen=True, eq=False)
class ConstantDisturbance(Disturbance):
    """A constant torque, e.g. the paper's bounded ``Td = [-10, 20]`` N m."""

    value: np.ndarray
    name = "constant"

    def __post_init__(self):
        object.__setattr__(self, "value", np.atleast_1d(per_joint(self.value, "constant disturbance value")))

    def values(self, t):
        n = np.asarray(t).reshape(-1).shape[0]
        return np.broadcast_to(self.value, (n, self.value.shape[-1])).copy()

    def bound(self):
        return np.abs(self.value)

    def describe(self):
        return {"type": self.name, "value": as_list(self.value)}


@dataclass(frozen=True, eq=False)
class StepDisturbance(Disturbance):
    """``value`` from time ``start`` [s] on (zero before)."""

    value: np.ndarray
    start: float = 0.0
    name = "step"

    def __post_init__(self):
        object.__setattr__(self, "value", np.atleast_1d(per_joint(self.value, "step disturbance value")))
        object.__setattr__(self, "start", scalar(self.start, "step start", nonnegative=True))

    def values(self, t):
        t = np.asarray(t, dtype=float).reshape(-1, 1)
        return np.where(t >= self.start, self.value, 0.0)

    def bound(self):
        return np.abs(self.value)

    def describe(self):
        return {"type": self.name, "value": as_list(self.value), "start": self.start}


@dataclass(frozen=True, eq=False)
class SinusoidDisturbance(Disturbance):
    """``amplitude sin(2 pi frequency t + phase)`` per joint; frequency [Hz] >= 0."""

    amplitude: np.ndarray
    frequency: np.ndarray = 1.0
    phase: np.ndarray = 0.0
    name = "sinusoid"

    def __post_init__(self):
        object.__setattr__(self, "amplitude", np.atleast_1d(per_joint(self.amplitude, "sinusoid amplitude")))
        object.__setattr__(self, "frequency", per_joint(self.frequency, "sinusoid frequency", nonnegative=True))
        object.__setattr__(self, "phase", per_joint(self.phase, "sinusoid phase"))

    def values(self, t):
        t = np.asarray(t, dtype=float).reshape(-1, 1)
        return self.amplitude * np.sin(2 * np.pi * self.frequency * t + self.phase)

    def bound(self):
        return np.abs(self.amplitude)

    def describe(self):
        return {
            "type": self.name,
            "amplitude": as_list(self.amplitude),
            "frequency": as_list(self.frequency),
            "phase": as_list(self.phase),
        }


@dataclass(frozen=True, eq=False)
class RandomDisturbance(Disturbance):
    """Pseudo-random torque bounded by ``amplitude`` per joint.

    Piecewise constant (default): a new value uniform in [-amplitude, amplitude] every ``hold``
    seconds. Band-limited (``bandwidth`` [Hz] given): a sum of ``components`` sinusoids with
    random frequencies in (0, bandwidth] and random phases, weighted so that the sum of the
    weights is ``amplitude`` (hence |Td| <= amplitude at all times). Both are generated from
    ``seed`` (an int or a ``numpy.random.SeedSequence``; pass ``rng`` to draw the seed from an
    injected Generator): the same seed gives the same signal for any horizon.

    Attributes:
        amplitude: bound [N m], >= 0, scalar or (nv,). nv: number of joints.
        hold: hold time [s] > 0 of the piecewise-constant signal.
        bandwidth: None, or the highest frequency [Hz] of the band-limited signal.
        components: number of sinusoids of the band-limited signal.
        seed: the seed.
    """

    amplitude: np.ndarray
    nv: int
    hold: float = 0.1
    bandwidth: float | None = None
    components: int = 16
    seed: int | None = None
    rng: np.random.Generator | None = field(default=None, repr=False)
    name = "random"

    def __post_init__(self):
        amp = per_joint(self.amplitude, "random amplitude", nonnegative=True)
        if amp.ndim > 1 or amp.size not in (1, int(self.nv)):
            raise DimensionError(f"random amplitude must be one value or nv = {self.nv} values, got shape {amp.shape}")
        amp = np.broadcast_to(amp, (int(self.nv),))
        object.__setattr__(self, "amplitude", np.array(amp))
        object.__setattr__(self, "hold", scalar(self.hold, "random hold", positive=True))
        if self.bandwidth is not None:
            object.__setattr__(self, "bandwidth", scalar(self.bandwidth, "random bandwidth", positive=True))
        # each component is a sinusoid drawn and evaluated at every step: a bounded number
        object.__setattr__(self, "components", integer(self.components, "random components", minimum=1, maximum=10**4))
        seed = self.seed
        if seed is None:
            if self.rng is None:
                raise ParameterError(
                    "a RandomDisturbance needs seed=<int> or rng=<numpy Generator> (no hidden randomness)"
                )
            seed = int(self.rng.integers(0, 2**63 - 1))
        object.__setattr__(self, "seed", seed)
        object.__setattr__(self, "rng", None)

    def _generator(self, stream: int, skip: int = 0) -> np.random.Generator:
        """The stream's generator, advanced by ``skip`` draws (each uniform double is one draw)."""
        if isinstance(self.seed, np.random.SeedSequence):
            seq = np.random.SeedSequence(self.seed.entropy, spawn_key=(*self.seed.spawn_key, stream))
        else:
            seq = np.random.SeedSequence(self.seed, spawn_key=(stream,))
        bits = np.random.PCG64(seq)  # what default_rng uses
        if skip:
            bits.advance(skip)
        return np.random.Generator(bits)

    def _sparse_levels(self, unique: np.ndarray, nv: int) -> np.ndarray:
        """Levels ``unique`` (sorted indices), shape (len(unique), nv): the same rows of the same
        stream as the dense draw, the stream advanced over the levels no sample falls in (a hold
        of 1e-12 s costs one row per sample, not 1e12 rows per second)."""
        g = self._generator(0, skip=int(unique[0]) * nv)
        rows = np.empty((unique.size, nv))
        position = int(unique[0])
        for r, k in enumerate(unique.tolist()):
            if k > position:
                g.bit_generator.advance((k - position) * nv)
            rows[r] = g.uniform(-1.0, 1.0, size=nv)
            position = k + 1
        return rows

    def values(self, t):
        t = np.asarray(t, dtype=float).reshape(-1)
        nv = self.amplitude.shape[0]
        if self.bandwidth is None:
            index = np.clip(np.floor(t / self.hold + 1e-9).astype(np.int64), 0, None)  # n dt rounding: no late switch
            if index.size == 0:
                return np.zeros((0, nv))
            first, last = int(index.min()), int(index.max())
            unique = np.unique(index)
            if last - first + 1 > 4 * unique.size + 64:  # a hold far below the sampling: skip the unused levels
                return self.amplitude * self._sparse_levels(unique, nv)[np.searchsorted(unique, index)]
            # level k is row k of one row-major stream of draws: draw only the rows this window needs
            levels = self._generator(0, skip=first * nv).uniform(-1.0, 1.0, size=(last - first + 1, nv))
            return self.amplitude * levels[index - first]
        g = self._generator(1)
        freq = g.uniform(0.0, self.bandwidth, size=(self.components, nv))
        freq = np.where(freq == 0.0, self.bandwidth, freq)
        phase = g.uniform(0.0, 2 * np.pi, size=(self.components, nv))
        weight = g.uniform(0.0, 1.0, size=(self.components, nv))
        weight = weight / weight.sum(axis=0)
        out = np.zeros((t.shape[0], nv))
        for k in range(self.components):
            out += weight[k] * np.sin(2 * np.pi * freq[k] * t[:, None] + phase[k])
        return self.amplitude * out

    def bound(self):
        return self.amplitude

    def describe(self):
        return {
            "type": self.name,
            "amplitude": as_list(self.amplitude),
            "hold": self.hold,
            "bandwidth": self.bandwidth,
            "components": int(self.components),
            "seed": self.seed if isinstance(self.seed, int) else str(self.seed),
        }


@dataclass(frozen=True, eq=False)
class Sum(Disturbance):
    """The sum of several disturbances (``a + b`` builds one)."""

    terms: tuple[Disturbance, ...]
    name = "sum"

    def __post_init__(self):
        flat: list[Disturbance] = []
        for term in self.terms:
            if not isinstance(term, Disturbance):
                raise ParameterError(f"a disturbance sum takes Disturbance objects, got {type(term).__name__}")
            flat.extend(term.terms if isinstance(term, Sum) else (term,))
        object.__setattr__(self, "terms", tuple(flat))

    def values(self, t):
        total = 0.0
        for term in self.terms:
            total = total + term.values(t)
        return np.asarray(total)

    def bound(self):
        total = 0.0
        for term in self.terms:
            total = total + term.bound()
        return np.asarray(total)

    def describe(self):
        return {"type": self.name, "terms": [term.describe() for term in self.terms]}

"""Disturbance signals of the attenuation check: seeded random families, a tabulated signal, the
multi-sine search family. Torques [N m], shapes (T, nv).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pidrobust.exceptions import DimensionError, ParameterError
from pidrobust.plant.disturbance import (
    ConstantDisturbance,
    Disturbance,
    RandomDisturbance,
    SinusoidDisturbance,
    StepDisturbance,
)

#: Random signal families.
FAMILIES = ("constant", "step", "sinusoid", "piecewise", "bandlimited")
#: Frequency range [Hz] of the random and searched sinusoids.
FREQUENCY_RANGE = (0.05, 50.0)


@dataclass(frozen=True, eq=False)
class TabulatedDisturbance(Disturbance):
    """A torque given on a uniform time grid, held between samples (zero after the table).

    Attributes:
        values: torque [N m], shape (N, nv); sample i applies on [i dt, (i + 1) dt).
        dt: grid step [s] > 0.
    """

    values_table: np.ndarray
    dt: float
    name = "tabulated"

    def __post_init__(self):
        table = np.asarray(self.values_table, dtype=float)
        if table.ndim != 2 or not np.all(np.isfinite(table)):
            raise DimensionError(f"a tabulated disturbance needs a finite (N, nv) table, got shape {table.shape}")
        if not (float(self.dt) > 0):
            raise ParameterError(f"tabulated disturbance dt must be > 0 [s], got {self.dt!r}")
        object.__setattr__(self, "values_table", table)
        object.__setattr__(self, "dt", float(self.dt))

    def values(self, t):
        t = np.asarray(t, dtype=float).reshape(-1)
        index = np.floor(t / self.dt + 1e-9).astype(np.int64)
        inside = (index >= 0) & (index < self.values_table.shape[0])
        out = np.zeros((t.shape[0], self.values_table.shape[1]))
        out[inside] = self.values_table[index[inside]]
        return out

    def bound(self):
        return np.abs(self.values_table).max(axis=0)

    def describe(self):
        return {"type": self.name, "dt": self.dt, "samples": int(self.values_table.shape[0])}


def _direction(rng: np.random.Generator, nv: int) -> np.ndarray:
    u = rng.normal(size=nv)
    return u / np.linalg.norm(u)


def _log_uniform(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(math.exp(rng.uniform(math.log(lo), math.log(hi))))


def random_signal(
    rng: np.random.Generator, nv: int, duration: float, family: str, amplitude_range=(0.1, 50.0)
) -> Disturbance:
    """One seeded random disturbance of a family (see `FAMILIES`); amplitude [N m] log-uniform."""
    if family not in FAMILIES:
        raise ParameterError(f"unknown signal family {family!r}; valid: {', '.join(FAMILIES)}")
    amplitude = _log_uniform(rng, *amplitude_range)
    u = _direction(rng, nv)
    if family == "constant":
        return ConstantDisturbance(amplitude * u)
    if family == "step":
        return StepDisturbance(amplitude * u, start=float(rng.uniform(0.0, duration / 2)))
    if family == "sinusoid":
        frequency = _log_uniform(rng, *FREQUENCY_RANGE)
        return SinusoidDisturbance(amplitude * u, frequency, rng.uniform(0.0, 2 * np.pi, nv))
    seed = int(rng.integers(0, 2**62))
    if family == "piecewise":
        return RandomDisturbance(amplitude * np.abs(u), nv, hold=_log_uniform(rng, 1e-3, 0.3), seed=seed)
    return RandomDisturbance(amplitude * np.abs(u), nv, bandwidth=_log_uniform(rng, 0.1, 50.0), seed=seed)


class MultiSine:
    """The search family: ``w(t) = A (d + sum_k a_k sin(2 pi f_k t + phi_k)) / rms`` per joint.

    A point is a flat vector ``x``: [log A, d (nv), then per component a_k (nv), log10 f_k, phi_k (nv)];
    ``rms = sqrt(|d|^2 + sum_k |a_k|^2 / 2)`` makes A the signal's RMS torque [N m].
    """

    def __init__(self, nv: int, components: int = 2, amplitude_range=(0.1, 50.0)):
        self.nv, self.components = int(nv), int(components)
        self.amplitude_range = tuple(float(a) for a in amplitude_range)
        self.size = 1 + self.nv + self.components * (2 * self.nv + 1)
        per = [0.3] + [0.5] * self.nv
        for _ in range(self.components):
            per += [0.5] * self.nv + [0.3] + [0.6] * self.nv
        self.scale = np.array(per)

    def random(self, rng: np.random.Generator) -> np.ndarray:
        x = [math.log(_log_uniform(rng, *self.amplitude_range))]
        x += list(rng.normal(size=self.nv) * rng.choice([0.0, 1.0]))
        for _ in range(self.components):
            x += list(rng.normal(size=self.nv))
            x += [rng.uniform(*np.log10(FREQUENCY_RANGE))]
            x += list(rng.uniform(0.0, 2 * np.pi, self.nv))
        return np.array(x)

    def clip(self, x: np.ndarray) -> np.ndarray:
        x = x.copy()
        x[0] = np.clip(x[0], *np.log(self.amplitude_range))
        i = 1 + self.nv
        for _ in range(self.components):
            i += self.nv
            x[i] = np.clip(x[i], *np.log10(FREQUENCY_RANGE))
            i += 1 + self.nv
        return x

    def signal(self, x: np.ndarray) -> Disturbance:
        nv = self.nv
        dc = x[1 : 1 + nv]
        parts, energy, i = [], float(dc @ dc), 1 + nv
        for _ in range(self.components):
            a, f, phi = x[i : i + nv], 10.0 ** x[i + nv], x[i + nv + 1 : i + 2 * nv + 1]
            parts.append((a, f, phi))
            energy += float(a @ a) / 2
            i += 2 * nv + 1
        scale = math.exp(x[0]) / math.sqrt(max(energy, 1e-300))
        total: Disturbance = ConstantDisturbance(scale * dc)
        for a, f, phi in parts:
            total = total + SinusoidDisturbance(scale * a, f, phi)
        return total

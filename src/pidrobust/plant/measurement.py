"""What the controller sees: measurement noise and encoder quantization."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pidrobust._checks import scalar
from pidrobust._checks import seed as check_seed

__all__ = ["Measurement"]


@dataclass(frozen=True)
class Measurement:
    """What the controller sees: ``q + noise`` rounded to ``q_resolution``, same for ``v``.

    Attributes:
        q_noise: standard deviation of the position noise [rad] (>= 0).
        v_noise: standard deviation of the velocity noise [rad/s] (>= 0).
        q_resolution: encoder step [rad] (0: none); v_resolution: velocity step [rad/s].
        seed: seed of the noise (the same seed gives the same noise).
    """

    q_noise: float = 0.0
    v_noise: float = 0.0
    q_resolution: float = 0.0
    v_resolution: float = 0.0
    seed: int = 0

    def __post_init__(self):
        for name in ("q_noise", "v_noise", "q_resolution", "v_resolution"):
            object.__setattr__(self, name, scalar(getattr(self, name), f"measurement {name}", nonnegative=True))
        object.__setattr__(self, "seed", check_seed(self.seed, "measurement seed"))

    def draw(self, rng: np.random.Generator, n: int, nq: int, nv: int) -> tuple[np.ndarray, np.ndarray]:
        """Noise of ``n`` consecutive control samples: (n, nq) and (n, nv) arrays."""
        q_noise = rng.normal(0.0, self.q_noise, (n, nq)) if self.q_noise else np.zeros((n, nq))
        v_noise = rng.normal(0.0, self.v_noise, (n, nv)) if self.v_noise else np.zeros((n, nv))
        return q_noise, v_noise

    def quantize(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Round (noisy) q and v to the encoder and velocity resolutions."""
        if self.q_resolution:
            q = np.round(q / self.q_resolution) * self.q_resolution
        if self.v_resolution:
            v = np.round(v / self.v_resolution) * self.v_resolution
        return q, v

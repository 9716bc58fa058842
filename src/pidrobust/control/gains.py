"""The gain schema: which gains each law takes, and their defaults.

Which keyword gains a law accepts is its record's (`pidrobust.control.records.Law.gains`); the
tables here are views of the records (`GAINS`, `ALL_GAINS`, `GAIN_RANGES`, `MODEL_FREE`,
`SOFTER_GAINS`, `foreign_gains`, `foreign_gains_message`, `softer_gains`), which the factory, the spec grammar, the CLI and
the studies read.

The defaults are the design of the paper's Case 1 (kp = 100 1/s^2, kv = 20 1/s, gamma = 0.0275),
a sane starting point on any arm whose joints carry a few kg m^2; `pidrobust.studies.paper`
checks that they equal the paper's values.
"""

from __future__ import annotations

from pidrobust.control.records import (
    ALL_GAINS,
    GAIN_RANGES,
    GAINS,
    MODEL_FREE,
    SOFTER_GAINS,
    foreign_gains,
    foreign_gains_message,
    softer_gains,
)

__all__ = [
    "ALL_GAINS",
    "DEFAULT_GAMMA",
    "DEFAULT_KP",
    "DEFAULT_KV",
    "GAINS",
    "GAIN_RANGES",
    "MODEL_FREE",
    "SOFTER_GAINS",
    "foreign_gains",
    "foreign_gains_message",
    "softer_gains",
]

#: Reference-error gains kp [1/s^2], kv [1/s] and the L2-gain parameter gamma (> 0).
DEFAULT_KP, DEFAULT_KV, DEFAULT_GAMMA = 100.0, 20.0, 0.0275

"""The gain schema: which gains each built-in law takes, and their defaults.

This is the one place that says which keyword gains a law accepts; the factory, the spec
grammar, the CLI and the studies all read it.

The defaults are the design of the paper's Case 1 (kp = 100 1/s^2, kv = 20 1/s, gamma = 0.0275),
a sane starting point on any arm whose joints carry a few kg m^2; `pidrobust.studies.paper`
checks that they equal the paper's values.
"""

from __future__ import annotations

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
    "softer_gains",
]

#: Reference-error gains kp [1/s^2], kv [1/s] and the L2-gain parameter gamma (> 0).
DEFAULT_KP, DEFAULT_KV, DEFAULT_GAMMA = 100.0, 20.0, 0.0275

#: Law name -> the keyword gains it takes (``make_controller(name, **gains)``).
GAINS: dict[str, tuple[str, ...]] = {
    "robust-pid": ("kp", "kv", "gamma", "m_hat"),
    "computed-torque": ("kp", "kv"),
    "paper-eq5": ("kp", "kv"),
    "nonlinear-hinf": ("kp", "kv", "gamma"),
    "pid": ("Kp", "Ki", "Kd"),
    "pd-gravity": ("Kp", "Kd"),
    "ros2-pid": ("Kp", "Ki", "Kd"),
}
#: Each gain's range, as the laws check it: ``"positive"`` (> 0) or ``"nonnegative"`` (>= 0), finite.
GAIN_RANGES: dict[str, str] = {
    "kp": "positive",
    "kv": "positive",
    "gamma": "positive",
    "m_hat": "positive",
    "Kp": "nonnegative",
    "Ki": "nonnegative",
    "Kd": "nonnegative",
}
#: Every gain name of any law.
ALL_GAINS: list[str] = sorted({g for names in GAINS.values() for g in names})
#: Laws that use no robot model (no ``nominal`` needed).
MODEL_FREE: tuple[str, ...] = ("robust-pid", "pid", "ros2-pid")


def foreign_gains(controller: str, given) -> list[str]:
    """The names in ``given`` that ``controller`` does not take (sorted): the one rule behind the
    spec's and the CLI's refusal of a gain that belongs to another law (each names it its own way)."""
    return sorted(set(given) - set(GAINS.get(controller, ())))


#: Law name -> the settings that soften its velocity feedback D (what limits the stable period),
#: as a message suggests them: only gains that law takes (auto_gains: the laws it designs).
SOFTER_GAINS: dict[str, str] = {
    "robust-pid": "a larger gamma, or auto_gains to design them for the period",
    "ros2-pid": "a lower Kd, or auto_gains without Kp, Ki, Kd (the robust PID's, designed for the period)",
    "computed-torque": "a lower kv",
    "paper-eq5": "a lower kv",
    "nonlinear-hinf": "a larger gamma or a lower kv",
    "pid": "a lower Kd",
    "pd-gravity": "a lower Kd",
}


def softer_gains(controller: str) -> str:
    """How to soften ``controller``'s gains, naming only settings that law takes (`SOFTER_GAINS`);
    a law this schema does not know (a user's subclass): its velocity gain, in words."""
    return SOFTER_GAINS.get(controller, "a lower velocity gain")

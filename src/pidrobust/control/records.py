"""One record per control law: every fact about it in one place.

A `Law` says its name (the spelling of ``make_controller``, the spec's ``controller`` and
``--controller``), how it is built, its keyword gains and their units, whether it needs a robot
model, what the compiled step runs it as (a kernel kind and the names of its parameter slots, the
nominal model terms it reads each control tick) and what a ``pid_controller`` export cannot
express of it. The built-in laws are registered by `pidrobust.control.laws` (next to their
classes; ``import pidrobust.control`` loads it). Every table elsewhere is a view of these records,
kept current (`pidrobust._records`): the gain schema (`GAINS`, `ALL_GAINS`, `MODEL_FREE`,
`CONTROLLERS`), the compiled step's slots and model terms (`KERNEL_SLOTS`, `KERNEL_MODEL_TERMS`),
the export's notes (`NOT_EXPRESSED`, `DROPPED`). A law added with `register_law` (a user's, a
test's toy law) is known to all of them at once; `LAWS.remove(name)` takes it out again.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

from pidrobust._records import Records
from pidrobust.dynamics.forward import NOMINAL_TERMS
from pidrobust.exceptions import ParameterError

__all__ = [
    "ALL_GAINS",
    "CONTROLLERS",
    "DROPPED",
    "GAINS",
    "GAIN_RANGES",
    "GAIN_UNITS",
    "KERNEL_MODEL_TERMS",
    "KERNEL_SLOTS",
    "LAWS",
    "MODEL_FREE",
    "NOT_EXPRESSED",
    "SOFTER_GAINS",
    "Gain",
    "Law",
    "foreign_gains",
    "foreign_gains_message",
    "register_law",
    "softer_gains",
]

#: The compiled step's parameter slots of a law (L0 .. L3).
KERNEL_SLOT_COUNT = 4
#: What a gain's range may be: > 0 or >= 0, finite either way (as the laws check it).
RANGES = ("positive", "nonnegative")


class Gain(NamedTuple):
    """A keyword gain's unit, range (`RANGES`) and what it is in words (``"PID proportional gain"``,
    for messages); one per gain name across the laws."""

    unit: str
    range: str = "positive"
    what: str = "gain"


@dataclass(frozen=True)
class Law:
    """Every fact about one control law.

    Attributes:
        name: its spelling in ``make_controller``, specs and ``--controller``.
        build: ``build(nominal, **gains) -> Controller`` (``nominal``: a Robot or None).
        gains: keyword gain -> its `Gain` (unit, range, what it is), in the order the law takes them.
        needs_model: True when the law needs a nominal robot model.
        kernel: the compiled step's kind that runs it (`pidrobust.sim.kernel.LAW_KINDS`), or None:
            the generic (Python) path.
        cls: the class whose own instances that kind runs (``Controller.kernel_parameters``; a
            subclass, which may change the torque, takes the generic path).
        slots: the names of its kernel parameter slots L0 .. L3 in order (None: a slot the kind does
            not read), each an attribute of the law object (``kernel_parameters()`` reads them);
            laws of one kernel kind share them.
        model_terms: the nominal model terms the kind reads each control tick
            (`pidrobust.dynamics.forward.NOMINAL_TERMS`), or None.
        not_expressed: what a per-joint ``pid_controller`` export cannot express of it (empty: exact),
            one sentence each; None: not exportable.
        dropped: the same in a few words (the export's warnings), or None.
        softer: the settings that soften its velocity feedback D (what limits the stable period),
            as a message suggests them: only gains the law takes.
    """

    name: str
    build: Callable
    gains: dict[str, Gain]
    needs_model: bool = False
    kernel: str | None = None
    cls: type | None = None
    slots: tuple[str | None, ...] = ()
    model_terms: str | None = None
    not_expressed: tuple[str, ...] | None = None
    dropped: str | None = None
    softer: str = "a lower velocity gain"


def _check(law: Law, records: Records) -> None:
    """A record that agrees with itself and with the records of its kernel kind."""
    if not isinstance(law.name, str) or not law.name:
        raise ParameterError(f"a law's name must be a non-empty string, got {law.name!r}")
    if not callable(law.build):
        raise ParameterError(f"law {law.name!r}: build must be callable (nominal, **gains) -> Controller")
    if not isinstance(law.gains, dict) or not all(
        isinstance(k, str) and isinstance(g, Gain) and g.range in RANGES for k, g in law.gains.items()
    ):
        raise ParameterError(
            f"law {law.name!r}: gains must map each gain name to a Gain(unit, range, what), got {law.gains!r}"
        )
    if law.model_terms is not None and law.model_terms not in NOMINAL_TERMS:
        raise ParameterError(f"law {law.name!r}: model_terms {law.model_terms!r} is not one of {NOMINAL_TERMS}")
    for other in records.values():  # one unit and range per gain name across the laws
        for name, gain in law.gains.items():
            if other.gains.get(name, gain) != gain:
                raise ParameterError(
                    f"law {law.name!r}: gain {name!r} is {gain}, but {other.name!r} has it as {other.gains[name]}"
                )
    if law.kernel is None:
        if law.slots or law.model_terms:
            raise ParameterError(f"law {law.name!r}: slots and model_terms belong to a kernel kind; give kernel=")
        return
    if not isinstance(law.cls, type):
        raise ParameterError(f"law {law.name!r}: kernel={law.kernel!r} needs cls=, the class whose instances it runs")
    if len(law.slots) != KERNEL_SLOT_COUNT:
        raise ParameterError(
            f"law {law.name!r}: slots names the {KERNEL_SLOT_COUNT} kernel slots L0 .. L3 (None where unread), "
            f"got {law.slots!r}"
        )
    for other in records.values():
        if other.kernel == law.kernel and (other.slots, other.model_terms) != (law.slots, law.model_terms):
            raise ParameterError(
                f"law {law.name!r} runs as kernel kind {law.kernel!r} with slots {law.slots} and model terms "
                f"{law.model_terms!r}, but {other.name!r} gives that kind {other.slots} and {other.model_terms!r}"
            )


#: name -> `Law`, in registration order (the built-in laws first).
LAWS = Records("control law")


def register_law(law: Law) -> Law:
    """Add ``law`` to `LAWS` (and so to every view below); returns it.

    Raises:
        ParameterError: a name taken, a record that contradicts itself or another of its kernel kind."""
    return LAWS.add(law, _check)


#: Controller names accepted by ``make_controller`` and ``--controller``.
CONTROLLERS = LAWS.names()
#: Law name -> the keyword gains it takes (``make_controller(name, **gains)``).
GAINS = LAWS.table(lambda laws: {n: tuple(law.gains) for n, law in laws.items()})
#: Every gain name of any law, sorted.
ALL_GAINS = LAWS.sequence(lambda laws: tuple(sorted({g for law in laws.values() for g in law.gains})))
#: Gain name -> its unit.
GAIN_UNITS = LAWS.table(lambda laws: {n: g.unit for law in laws.values() for n, g in law.gains.items()})
#: Gain name -> its range, as the laws check it: ``"positive"`` (> 0) or ``"nonnegative"`` (>= 0), finite.
GAIN_RANGES = LAWS.table(lambda laws: {n: g.range for law in laws.values() for n, g in law.gains.items()})
#: Law name -> the settings that soften its velocity feedback (`Law.softer`).
SOFTER_GAINS = LAWS.table(lambda laws: {n: law.softer for n, law in laws.items()})
#: Laws that use no robot model (no ``nominal`` needed).
MODEL_FREE = LAWS.names(lambda law: not law.needs_model)
#: Kernel kind -> the names of its slots L0 .. L3 (what ``Controller.kernel_parameters()`` names).
KERNEL_SLOTS = LAWS.table(lambda laws: {law.kernel: law.slots for law in laws.values() if law.kernel})
#: Kernel kind -> the nominal model terms it reads each control tick.
KERNEL_MODEL_TERMS = LAWS.table(
    lambda laws: {law.kernel: law.model_terms for law in laws.values() if law.kernel and law.model_terms}
)
#: Law name -> the terms of its torque that a per-joint PID cannot express (empty: exact); exportable laws only.
NOT_EXPRESSED = LAWS.table(
    lambda laws: {n: law.not_expressed for n, law in laws.items() if law.not_expressed is not None}
)
#: Law name -> what its export drops, in a few words (the warnings').
DROPPED = LAWS.table(lambda laws: {n: law.dropped for n, law in laws.items() if law.dropped})


def foreign_gains(controller: str, given) -> list[str]:
    """The names in ``given`` that ``controller`` does not take (sorted): the one rule behind the
    spec's and the CLI's refusal of a gain that belongs to another law (`foreign_gains_message`)."""
    return sorted(set(given) - set(GAINS.get(controller, ())))


def foreign_gains_message(controller: str, foreign, spell=repr) -> str:
    """The refusal of the ``foreign`` gains (`foreign_gains`) for ``controller``: the gains it takes
    and the ones given, each as ``spell(name)`` (the spec: ``'Kp'``; the CLI: ``--pid-kp``). A gain
    given where its case twin is meant (the paper's kp [1/s^2] of Eq. 5 and the PID's Kp [N m/rad]
    differ by case only) is named with its twin, each with what it is and its unit."""
    takes = GAINS.get(controller, ())
    text = f"controller {controller!r} takes gains {', '.join(map(spell, takes))}; got {', '.join(map(spell, foreign))}"
    for name in foreign:
        for twin in (t for t in takes if t.lower() == name.lower()):
            text += f"; {spell(name)} is {gain_text(name)}, {spell(twin)} {gain_text(twin)}"
    return text


def gain_text(name: str) -> str:
    """A gain in words with its unit: ``"the PID proportional gain Kp [N m/rad]"``."""
    gain = next(law.gains[name] for law in LAWS.values() if name in law.gains)
    return f"the {gain.what} {name} [{gain.unit}]"


def softer_gains(controller: str) -> str:
    """How to soften ``controller``'s gains, naming only settings that law takes (`Law.softer`);
    a law without a record (a user's class): its velocity gain, in words."""
    return SOFTER_GAINS.get(controller, Law.softer)

"""The paper's study (section IV): its cases, their scenarios and runs.

"Tracking control of robots using decentralized robust PID control for friction and
uncertainty compensation". Numbers and choices: `pidrobust.studies.paper.constants`;
closed-form dynamics: `pidrobust.studies.paper.closed_form`.
"""

from __future__ import annotations

from dataclasses import dataclass

from pidrobust.control.gains import GAINS
from pidrobust.control.laws import make_controller
from pidrobust.exceptions import ParameterError
from pidrobust.model.loader import load_robot
from pidrobust.model.registry import PAPER_ARM
from pidrobust.model.trajectory import registry_reference
from pidrobust.plant.disturbance import ConstantDisturbance, RandomDisturbance
from pidrobust.plant.friction import Dahl, NoFriction, ViscousCoulomb
from pidrobust.sim.simulate import Scenario, simulate
from pidrobust.studies.paper.closed_form import coriolis_matrix, gravity, mass_matrix
from pidrobust.studies.paper.constants import (
    DT,
    DURATION,
    GAMMA,
    KP,
    KV,
    LOG_INTERVAL,
    PAYLOAD_FRACTION,
    PAYLOAD_LINK,
    RANDOM_AMPLITUDE,
    RANDOM_HOLD,
    RANDOM_SEED,
    TD,
)

__all__ = [
    "CASES",
    "CONTROLLERS",
    "Case",
    "case",
    "coriolis_matrix",
    "dahl_friction",
    "gravity",
    "is_paper_arm",
    "mass_matrix",
    "perturbed_plant",
    "random_disturbance",
    "run_case",
    "scenario",
    "static_friction",
    "trajectory",
]


def is_paper_arm(robot) -> bool:
    """True for a robot loaded from the paper arm's registry entry (not for a URDF that is merely named so)."""
    return robot.entry is PAPER_ARM


def trajectory():
    """The desired trajectory of Eq. 9 [rad]:

    q1d = 0.3 sin(0.7 t - pi/2) + 0.3 sin(0.1 t - pi/2) + 0.7
    q2d = 0.5 sin(0.9 t - pi/2) + 0.5 sin(0.1 t - pi/2) + 1.1
    """
    return registry_reference(PAPER_ARM)


def static_friction():
    """The paper's Eq. 2 with Fv = sigma1 = diag(1, 1), Fc = diag(5, 1) (the registry entry's)."""
    return ViscousCoulomb(**PAPER_ARM.friction["static"])


def dahl_friction():
    """The paper's Dahl model with sigma0 = diag(1, 1.2), sigma1 = diag(1, 1), Fc = diag(5, 1)."""
    return Dahl(**PAPER_ARM.friction["dahl"])


def random_disturbance(seed: int = RANDOM_SEED):
    """Case 3's pseudo-random torque (see RANDOM_AMPLITUDE)."""
    return RandomDisturbance(RANDOM_AMPLITUDE, nv=2, hold=RANDOM_HOLD, seed=seed)


def perturbed_plant(robot):
    """The Case 3 plant: link 2's body 10 % heavier (mass and inertia), as PAYLOAD_* states."""
    return robot.with_mass_scale(1.0 + PAYLOAD_FRACTION, links=[PAYLOAD_LINK])


@dataclass(frozen=True)
class Case:
    """One row group of the paper's tables.

    Attributes:
        key: e.g. ``"case2-dahl"``; table: 1, 2 or 3; friction: ``"none" | "static" | "dahl"``;
        payload: m2 perturbed; random: pseudo-random torque added to Td.
    """

    key: str
    table: int
    friction: str
    payload: bool
    random: bool

    @property
    def title(self) -> str:
        parts = {"none": "no friction", "static": "static friction", "dahl": "dynamic (Dahl) friction"}[self.friction]
        extra = ", m2 + 10 %, pseudo-random torque" if self.payload else ""
        return f"Case {self.table}: {parts}{extra}"


CASES = (
    Case("case1", 1, "none", False, False),
    Case("case2-static", 2, "static", False, False),
    Case("case2-dahl", 2, "dahl", False, False),
    Case("case3-none", 3, "none", True, True),
    Case("case3-static", 3, "static", True, True),
    Case("case3-dahl", 3, "dahl", True, True),
)

#: Controllers of the study: the paper's "computed torque law" (Eq. 5, u = 0), the classical
#: computed torque (what most readers mean by the name), and the robust PID (Eq. 8).
CONTROLLERS = ("paper-eq5", "computed-torque", "robust-pid")


def case(key: str) -> Case:
    """The case with this key; unknown keys raise with the list of valid ones."""
    for c in CASES:
        if c.key == key:
            return c
    raise ParameterError(f"unknown paper case {key!r}; valid: {', '.join(c.key for c in CASES)}")


def scenario(
    case_key: str,
    controller: str,
    *,
    robot=None,
    duration: float = DURATION,
    dt: float = DT,
    log_interval: float = LOG_INTERVAL,
    seed: int = RANDOM_SEED,
    **options,
):
    """The Scenario of one case and controller, with the paper's settings.

    Args:
        case_key: a key of `CASES`; controller: a name of `CONTROLLERS` (or any
            controller name of `pidrobust.control.laws.make_controller`).
        robot: the paper arm (loaded when None); duration, dt [s]; log_interval [s]: the "2 norm"
            sampling (a multiple of dt); seed: of Case 3's random torque; options: more
            `Scenario` fields.
    """
    c = case(case_key)
    robot = load_robot("paper") if robot is None else robot
    plant = perturbed_plant(robot) if c.payload else robot
    paper_gains = {"kp": KP, "kv": KV, "gamma": GAMMA}
    gains = {k: v for k, v in paper_gains.items() if k in GAINS.get(controller, ())}
    ctrl = make_controller(controller, nominal=robot.copy(), **gains)
    disturbance = ConstantDisturbance(TD)
    if c.random:
        disturbance = disturbance + random_disturbance(seed)
    friction = {"none": NoFriction, "static": static_friction, "dahl": dahl_friction}[c.friction]()
    log_every = max(1, round(log_interval / dt))
    return Scenario(
        plant,
        ctrl,
        trajectory(),
        duration=duration,
        dt=dt,
        friction=friction,
        disturbance=disturbance,
        log_every=log_every,
        label=f"{c.key}/{controller}",
        **options,
    )


def run_case(case_key: str, controller: str = "robust-pid", **kwargs):
    """Simulate one case with one controller; returns the Result (see `scenario`)."""
    return simulate(scenario(case_key, controller, **kwargs))

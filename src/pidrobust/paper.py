"""Everything specific to the paper (section IV): closed-form dynamics of its two-link arm.

"Tracking control of robots using decentralized robust PID control for friction and
uncertainty compensation". The closed forms below are exactly as printed, fixing only the
evident typo in V (the printed V has q2 and q1 + q2 where dq2 and dq1 + dq2 are meant:
Mdot - 2V is skew-symmetric only with the velocities).

All functions accept a leading batch axis: q and v of shape (..., 2).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Gravity [m/s^2] the paper's constants imply (74.48 = 7.6 * 9.8, 6.174 = 0.63 * 9.8).
GRAVITY = 9.8


def mass_matrix(q) -> np.ndarray:
    """The paper's M(q) [kg m^2], shape (..., 2, 2)."""
    q = np.asarray(q, dtype=float)
    c2 = np.cos(q[..., 1])
    M = np.empty(q.shape[:-1] + (2, 2))
    M[..., 0, 0] = 8.77 + 1.02 * c2
    M[..., 0, 1] = M[..., 1, 0] = 0.76 + 0.51 * c2
    M[..., 1, 1] = 0.62
    return M


def coriolis_matrix(q, v) -> np.ndarray:
    """The paper's V(q, dq) [kg m^2/s], shape (..., 2, 2) (velocities where the print has angles)."""
    q, v = np.asarray(q, dtype=float), np.asarray(v, dtype=float)
    s2 = np.sin(q[..., 1])
    V = np.empty(q.shape[:-1] + (2, 2))
    V[..., 0, 0] = -0.51 * s2 * v[..., 1]
    V[..., 0, 1] = -0.51 * s2 * (v[..., 0] + v[..., 1])
    V[..., 1, 0] = 0.51 * s2 * v[..., 0]
    V[..., 1, 1] = 0.0
    return V


def gravity(q) -> np.ndarray:
    """The paper's G(q) [N m], shape (..., 2)."""
    q = np.asarray(q, dtype=float)
    s12 = np.sin(q[..., 0] + q[..., 1])
    return np.stack([74.48 * np.sin(q[..., 0]) + 6.174 * s12, 6.174 * s12], axis=-1)


def trajectory():
    """The desired trajectory of Eq. 9 [rad]:

    q1d = 0.3 sin(0.7 t - pi/2) + 0.3 sin(0.1 t - pi/2) + 0.7
    q2d = 0.5 sin(0.9 t - pi/2) + 0.5 sin(0.1 t - pi/2) + 1.1
    """
    from .trajectory import SumOfSines

    return SumOfSines(
        amplitude=[[0.3, 0.5], [0.3, 0.5]],
        omega=[[0.7, 0.9], [0.1, 0.1]],
        phase=[[-np.pi / 2, -np.pi / 2], [-np.pi / 2, -np.pi / 2]],
        offset=[0.7, 1.1],
    )


# ----------------------------------------------------------------------------- the study
# Every number the paper gives, and every choice where it is silent (each a parameter below).

#: Reference-error gains of Case 1 (kp [1/s^2], kv [1/s]) and the L2-gain parameter gamma.
KP, KV, GAMMA = 100.0, 20.0, 0.0275
#: The bounded disturbance torque Td [N m].
TD = (-10.0, 20.0)
#: Friction parameters of section IV: Dahl stiffness sigma0 [N m/rad], viscous sigma1 [N m s/rad],
#: Coulomb Fc [N m]. The paper gives no Fv for the static model; we use sigma1 (its viscous term).
SIGMA0, SIGMA1, FC = (1.0, 1.2), (1.0, 1.0), (5.0, 1.0)
#: Case 3: m2 -> m2 + dm2, dm2 = 10 % of m2. CHOICE: applied to the plant's link-2 body as a mass
#: scale (mass and rotational inertia x 1.1, centre of mass unchanged), through Pinocchio's
#: inertia; the controllers' nominal model keeps m2.
PAYLOAD_LINK, PAYLOAD_FRACTION = "link2", 0.10
#: Case 3's pseudo-random torque. CHOICE (the paper gives none): piecewise constant, uniform in
#: [-amplitude, amplitude] [N m], a new value every `hold` [s], seed 2024, added to Td.
RANDOM_AMPLITUDE, RANDOM_HOLD, RANDOM_SEED = (1.0, 2.0), 0.05, 2024
#: CHOICE: horizon [s], physics step [s] and the sampling of the "2 norm" (sqrt of the sum of e^2
#: over samples taken every LOG_INTERVAL [s]). The robust PID's gains are unstable above 0.667 ms;
#: at 0.2 ms (dt * lambda = 0.6) the tables are converged: they change by < 0.5 % against 5e-5 s
#: (checked by tests/test_reproduce.py::test_default_step_is_converged).
DURATION, DT, LOG_INTERVAL = 20.0, 2e-4, 0.01


def static_friction():
    """The paper's Eq. 2 with Fv = sigma1 = diag(1, 1), Fc = diag(5, 1)."""
    from .friction import ViscousCoulomb

    return ViscousCoulomb(viscous=SIGMA1, coulomb=FC)


def dahl_friction():
    """The paper's Dahl model with sigma0 = diag(1, 1.2), sigma1 = diag(1, 1), Fc = diag(5, 1)."""
    from .friction import Dahl

    return Dahl(sigma0=SIGMA0, sigma1=SIGMA1, coulomb=FC)


def random_disturbance(seed: int = RANDOM_SEED):
    """Case 3's pseudo-random torque (see RANDOM_AMPLITUDE)."""
    from .disturbance import RandomDisturbance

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

#: The published values: (case key, controller) -> (max |e| per joint, 2-norm per joint).
#: The paper's "Computed torque law" rows are listed under "paper-eq5".
PUBLISHED = {
    ("case1", "paper-eq5"): ((0.2549, 0.7927), (8.3983, 20.4356)),
    ("case1", "robust-pid"): ((0.0172, 0.0053), (0.3241, 0.1296)),
    ("case2-static", "paper-eq5"): ((0.3263, 0.8704), (8.5634, 21.6851)),
    ("case2-dahl", "paper-eq5"): ((0.3978, 0.7), (9.623, 17.2601)),
    ("case2-static", "robust-pid"): ((0.0170, 0.0063), (0.3136, 0.1345)),
    ("case2-dahl", "robust-pid"): ((0.0172, 0.0053), (0.3241, 0.1296)),
    ("case3-none", "paper-eq5"): ((0.2588, 0.8038), (8.5484, 20.703)),
    ("case3-static", "paper-eq5"): ((0.3293, 0.9006), (8.6243, 22.320)),
    ("case3-dahl", "paper-eq5"): ((0.4048, 0.7280), (9.7650, 17.78)),
    ("case3-none", "robust-pid"): ((0.0188, 0.0059), (0.3513, 0.1428)),
}


def case(key: str) -> Case:
    """The case with this key; unknown keys raise with the list of valid ones."""
    from .exceptions import ParameterError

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
        case_key: a key of :data:`CASES`; controller: a name of :data:`CONTROLLERS` (or any
            controller name of :func:`pidrobust.controllers.make_controller`).
        robot: the paper arm (loaded when None); duration, dt [s]; log_interval [s]: the "2 norm"
            sampling (a multiple of dt); seed: of Case 3's random torque; options: more
            :class:`~pidrobust.simulate.Scenario` fields.
    """
    from .controllers import make_controller
    from .disturbance import ConstantDisturbance
    from .friction import NoFriction
    from .robot import load_robot
    from .simulate import Scenario

    c = case(case_key)
    robot = load_robot("paper") if robot is None else robot
    plant = perturbed_plant(robot) if c.payload else robot
    from .scenario_spec import GAINS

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
    """Simulate one case with one controller; returns the Result (see :func:`scenario`)."""
    from .simulate import simulate

    return simulate(scenario(case_key, controller, **kwargs))

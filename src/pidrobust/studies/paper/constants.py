"""Every number the paper gives, and every choice where it is silent (each a named parameter).

The arm's own data (gravity, friction of section IV, the gains of Case 1, Eq. 9) is the paper
arm's registry entry (`pidrobust.model.registry.PAPER_ARM`); this module names it and adds
the study's settings.
"""

from __future__ import annotations

from pidrobust.model.registry import PAPER_ARM

__all__ = [
    "DT",
    "DURATION",
    "FC",
    "GAMMA",
    "GRAVITY",
    "KP",
    "KV",
    "LOG_INTERVAL",
    "PAYLOAD_FRACTION",
    "PAYLOAD_LINK",
    "PUBLISHED",
    "RANDOM_AMPLITUDE",
    "RANDOM_HOLD",
    "RANDOM_SEED",
    "SIGMA0",
    "SIGMA1",
    "TD",
]

#: Gravity [m/s^2] the paper's constants imply (74.48 = 7.6 * 9.8, 6.174 = 0.63 * 9.8).
GRAVITY = PAPER_ARM.gravity

# Every number the paper gives, and every choice where it is silent (each a parameter below).

#: Reference-error gains of Case 1 (kp [1/s^2], kv [1/s]) and the L2-gain parameter gamma.
KP, KV, GAMMA = (PAPER_ARM.gains["robust-pid"][k] for k in ("kp", "kv", "gamma"))
#: The bounded disturbance torque Td [N m].
TD = (-10.0, 20.0)  # also the registry entry's typical disturbance
#: Friction parameters of section IV: Dahl stiffness sigma0 [N m/rad], viscous sigma1 [N m s/rad],
#: Coulomb Fc [N m]. The paper gives no Fv for the static model; we use sigma1 (its viscous term).
SIGMA0, SIGMA1, FC = (PAPER_ARM.friction["dahl"][k] for k in ("sigma0", "sigma1", "coulomb"))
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

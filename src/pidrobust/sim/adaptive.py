"""The closed loop as a continuous-time ODE for scipy's adaptive solvers (``solve_ivp``).

The fixed-step simulator (`pidrobust.sim.simulate`) samples the law every control period
and holds its torque; here the law is evaluated inside the solver at every stage, as a
continuous-time law would be, and the integral of the error is a state:

    y = (q, v, I, z), each (2,):   dq = v,  M(q) dv = tau - C(q, v) v - G(q) - F(v, z) - Td(t),
                                   dI = e = q_ref - q,  dz = Dahl's sigma0 (v - |v| z / Fc)

Scope: planar two-joint arms (the paper's, any 2R arm whose joint axes are parallel). The plant's
and the nominal model's M, C, G are taken from Pinocchio as the coefficients of the general 2R
form (M11 = a + 2 (bc cos q2 + bs sin q2), M12 = c + bc cos q2 + bs sin q2, M22 = d,
G = gravity terms in q1 and q1 + q2; C from M's Christoffel symbols) and checked against
Pinocchio at random states to 1e-9 before any run; an arm that does not fit is refused. The
laws and friction models come from their ``kernel_parameters()`` (the compiled step's
parameters: one home for the gains), the reference must be a sum of sines (Eq. 9's form) and the
disturbance piecewise constant on a grid of ``DIST_GRID`` seconds (constant, the seeded
piecewise-constant random torque, their sums); torque limits, delays, measurement models and
control periods are refused (a continuous-time law has none of them).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pidrobust._jit import njit
from pidrobust.exceptions import ParameterError
from pidrobust.model.solve import solve_2x2
from pidrobust.model.trajectory import SumOfSines
from pidrobust.sim import kernel
from pidrobust.sim.kernel import (
    FRICTION_KINDS,
    LAW_KINDS,
    _sign,  # the kernel's sgn / tanh smoothing: one definition
)
from pidrobust.sim.result import Result

__all__ = ["DIST_GRID", "AdaptiveRun", "arm_coefficients", "simulate_adaptive"]

#: Grid [s] on which the disturbance is tabulated (it must be piecewise constant on it).
DIST_GRID = 1e-3
_N_THETA = 9  # a, bc, bs, c, d, g1s, g1c, g2s, g2c
_SUPPORTED_LAWS = ("robust-pid", "pid", "pd-gravity", "computed-torque", "paper-eq5")
_SUPPORTED_FRICTION = ("none", "viscous-coulomb", "dahl")


def arm_coefficients(robot, tol: float = 1e-9, samples: int = 24, seed: int = 0) -> np.ndarray:
    """The 2R coefficients (a, bc, bs, c, d, g1s, g1c, g2s, g2c) of ``robot``'s M, C, G, shape (9,).

    Fitted by least squares to Pinocchio's M(q) and G(q) at seeded random configurations, then
    checked (M, C(q, v) v, G) at fresh random states.

    Raises:
        ParameterError: the robot does not have two joints, or its dynamics do not fit the 2R form
            within ``tol`` (relative to the largest entry).
    """
    if robot.nq != 2 or robot.nv != 2:
        raise ParameterError(f"the adaptive solver handles planar two-joint arms; {robot.name!r} has nv = {robot.nv}")
    rng = np.random.default_rng(seed)
    qs = rng.uniform(-np.pi, np.pi, size=(samples, 2))
    rows, rhs = [], []
    for q in qs:
        M, G = robot.mass_matrix(q), robot.gravity(q)
        c2, s2 = math.cos(q[1]), math.sin(q[1])
        s1, c1, s12, c12 = math.sin(q[0]), math.cos(q[0]), math.sin(q[0] + q[1]), math.cos(q[0] + q[1])
        rows += [
            [1, 2 * c2, 2 * s2, 0, 0, 0, 0, 0, 0],
            [0, c2, s2, 1, 0, 0, 0, 0, 0],
            [0, 0, 0, 0, 1, 0, 0, 0, 0],
            [0, 0, 0, 0, 0, s1, c1, s12, c12],
            [0, 0, 0, 0, 0, 0, 0, s12, c12],
        ]
        rhs += [M[0, 0], M[0, 1], M[1, 1], G[0], G[1]]
    theta = np.linalg.lstsq(np.array(rows, dtype=float), np.array(rhs), rcond=None)[0]
    worst = 0.0
    scale = 1.0
    for q, v in zip(rng.uniform(-np.pi, np.pi, (8, 2)), rng.uniform(-3, 3, (8, 2)), strict=True):
        M, h = robot.mass_matrix(q), robot.coriolis_matrix(q, v) @ v + robot.gravity(q)
        m11, m12, m22 = _mass(theta, q[1])
        c1, c2 = _coriolis_times(theta, q[1], v[0], v[1], v[0], v[1])
        g1, g2 = _gravity(theta, q[0], q[1])
        ours = np.array([m11, m12, m22, c1 + g1, c2 + g2])
        theirs = np.array([M[0, 0], M[0, 1], M[1, 1], h[0], h[1]])
        scale = max(scale, float(np.abs(theirs).max()))
        worst = max(worst, float(np.abs(ours - theirs).max()))
    if worst > tol * scale or not np.all(np.isfinite(theta)):
        raise ParameterError(
            f"{robot.name!r}: its dynamics do not fit a planar two-joint arm (worst mismatch {worst:.3g} against "
            f"Pinocchio); the adaptive solver handles planar 2R arms only"
        )
    return theta


@njit(cache=True, error_model="numpy")
def _mass(th, q2):
    c2, s2 = math.cos(q2), math.sin(q2)
    m12 = th[3] + th[1] * c2 + th[2] * s2
    return th[0] + 2.0 * (th[1] * c2 + th[2] * s2), m12, th[4]


@njit(cache=True, error_model="numpy")
def _coriolis_times(th, q2, v1, v2, x1, x2):
    """C(q, v) x for the 2R form (Christoffel symbols of M), two values."""
    h = -th[1] * math.sin(q2) + th[2] * math.cos(q2)  # dM12/dq2
    return h * v2 * x1 + h * (v1 + v2) * x2, -h * v1 * x1


@njit(cache=True, error_model="numpy")
def _gravity(th, q1, q2):
    s12, c12 = math.sin(q1 + q2), math.cos(q1 + q2)
    g2 = th[7] * s12 + th[8] * c12
    return th[5] * math.sin(q1) + th[6] * math.cos(q1) + g2, g2


@njit(cache=True, error_model="numpy", inline="always")
def _errors(t, y, amp, omega, phase, offset, e, de, ar):
    """The reference errors e, de and a_ref (2,) at t [s] (the sum of sines), written in place."""
    for j in range(2):
        qr, vr, a = offset[j], 0.0, 0.0
        for k in range(amp.shape[0]):
            arg = omega[k, j] * t + phase[k, j]
            s, c = math.sin(arg), math.cos(arg)
            qr += amp[k, j] * s
            vr += amp[k, j] * omega[k, j] * c
            a -= amp[k, j] * omega[k, j] ** 2 * s
        e[j] = qr - y[j]
        de[j] = vr - y[2 + j]
        ar[j] = a


@njit(cache=True, error_model="numpy", inline="always")
def _law_torque(law, L, thn, y, e, de, ar, tau):
    """The law's torque tau (2,) [N m] (kinds and slots as the compiled step's), written in place."""
    q1, q2, v1, v2 = y[0], y[1], y[2], y[3]
    if law == 0:  # robust-pid: m_hat a_ref + Kd de + Kp e + Ki I
        for j in range(2):
            tau[j] = L[0, j] * ar[j] + L[1, j] * de[j] + L[2, j] * e[j] + L[3, j] * y[4 + j]
    elif law == 1:  # pid
        for j in range(2):
            tau[j] = L[2, j] * e[j] + L[3, j] * y[4 + j] + L[1, j] * de[j]
    else:
        g1, g2 = _gravity(thn, q1, q2)
        if law == 2:  # pd-gravity
            tau[0] = L[2, 0] * e[0] + L[1, 0] * de[0] + g1
            tau[1] = L[2, 1] * e[1] + L[1, 1] * de[1] + g2
        else:
            m11, m12, m22 = _mass(thn, q2)
            x1 = ar[0] + L[1, 0] * de[0] + L[0, 0] * e[0]
            x2 = ar[1] + L[1, 1] * de[1] + L[0, 1] * e[1]
            if law == 3:  # computed torque: M^ (a_ref + kv de + kp e) + C^(q, v) v + G^
                c1, c2 = _coriolis_times(thn, q2, v1, v2, v1, v2)
                tau[0] = m11 * x1 + m12 * x2 + c1 + g1
                tau[1] = m12 * x1 + m22 * x2 + c2 + g2
            else:  # Eq. 5 (+ 7): M^ qdd_r + C^(q, v) (v + s) + G^ + k s
                s1 = de[0] + L[1, 0] * e[0] + L[0, 0] * y[4]
                s2 = de[1] + L[1, 1] * e[1] + L[0, 1] * y[5]
                c1, c2 = _coriolis_times(thn, q2, v1, v2, v1 + s1, v2 + s2)
                tau[0] = m11 * x1 + m12 * x2 + c1 + g1 + L[2, 0] * s1
                tau[1] = m12 * x1 + m22 * x2 + c2 + g2 + L[2, 1] * s2


@njit(cache=True, error_model="numpy", inline="always")
def _friction(fkind, FP, y, fr, dy):
    """The friction torque fr (2,) [N m] and the state's rate dy[6:8], written in place."""
    for j in range(2):
        v = y[2 + j]
        if fkind == 1:  # viscous-coulomb: viscous v + coulomb sgn(v)
            fr[j] = FP[0, j] * v + FP[1, j] * _sign(v, FP[2, j])
            dy[6 + j] = 0.0
        elif fkind == 3:  # dahl: sigma1 v + z
            fr[j] = FP[1, j] * v + y[6 + j]
            dy[6 + j] = FP[0, j] * (v - abs(v) * y[6 + j] / FP[2, j])
        else:
            fr[j] = 0.0
            dy[6 + j] = 0.0


@njit(cache=True, error_model="numpy")
def _loop(t, y, law, L, fkind, FP, th, thn, amp, omega, phase, offset, dist, ddt, dy, out):
    """The closed loop at (t, y): dy (8,) and out (6,) = tau, friction torque, disturbance."""
    idx = int(t / ddt + 1e-9)
    if idx < 0:
        idx = 0
    if idx >= dist.shape[0]:
        idx = dist.shape[0] - 1
    tau = np.empty(2)
    fr = np.empty(2)
    e = np.empty(2)
    de = np.empty(2)
    ar = np.empty(2)
    _errors(t, y, amp, omega, phase, offset, e, de, ar)
    _law_torque(law, L, thn, y, e, de, ar, tau)
    _friction(fkind, FP, y, fr, dy)
    q2, v1, v2 = y[1], y[2], y[3]
    m11, m12, m22 = _mass(th, q2)
    c1, c2 = _coriolis_times(th, q2, v1, v2, v1, v2)
    g1, g2 = _gravity(th, y[0], q2)
    r1 = tau[0] - c1 - g1 - fr[0] - dist[idx, 0]
    r2 = tau[1] - c2 - g2 - fr[1] - dist[idx, 1]
    dy[0] = v1
    dy[1] = v2
    dy[2], dy[3] = solve_2x2(m11, m12, m22, r1, r2)
    dy[4] = e[0]
    dy[5] = e[1]
    for j in range(2):
        out[j] = tau[j]
        out[2 + j] = fr[j]
        out[4 + j] = dist[idx, j]


@njit(cache=True, error_model="numpy")
def _outputs(ts, ys, law, L, fkind, FP, th, thn, amp, omega, phase, offset, dist, ddt):
    """tau, friction torque and disturbance at the states ys (8, T), shape (T, 6)."""
    out = np.empty((ts.shape[0], 6))
    dy = np.empty(8)
    for i in range(ts.shape[0]):
        _loop(ts[i], ys[:, i].copy(), law, L, fkind, FP, th, thn, amp, omega, phase, offset, dist, ddt, dy, out[i])
    return out


@dataclass(frozen=True)
class AdaptiveRun:
    """An adaptive run: the Result on a uniform grid and the solver's own steps.

    Attributes:
        result: the run sampled every ``sample_interval`` [s] on [0, duration) (dense output),
            with tau, friction and disturbance torques evaluated at those states.
        step_t: the solver's accepted step times [s], shape (S,) (t = 0 included).
        step_error: the tracking error e = q_ref - q at those times [rad], shape (S, 2).
        nfev: right-hand-side evaluations; method, rtol, atol: the solver's settings.
    """

    result: Result
    step_t: np.ndarray
    step_error: np.ndarray
    nfev: int
    method: str
    rtol: float
    atol: float


def _ode_parameters(s) -> tuple:
    """The compiled right-hand side's arguments for Scenario ``s`` (everything checked)."""
    if s.torque_limit is not None or s.delay or s.measurement is not None or s.control_period is not None:
        raise ParameterError(
            f"{s.label or 'scenario'}: the adaptive solver runs a continuous-time law: no torque limit, delay, "
            "measurement model or control period"
        )
    if not isinstance(s.trajectory, SumOfSines):
        raise ParameterError(f"the adaptive solver needs a sum-of-sines reference, got {type(s.trajectory).__name__}")
    law = s.controller.kernel_parameters()
    fr = s.friction.kernel_parameters()
    if law is None or law[0] not in _SUPPORTED_LAWS:
        raise ParameterError(
            f"the adaptive solver runs the built-in laws {', '.join(_SUPPORTED_LAWS)}, got {s.controller.name!r}"
        )
    if fr is None or fr[0] not in _SUPPORTED_FRICTION:
        raise ParameterError(
            f"the adaptive solver runs the friction models {', '.join(_SUPPORTED_FRICTION)}, got {s.friction.name!r}"
        )
    L = np.zeros((4, 2))
    for i, value in enumerate(kernel.slot_values(kernel.LAW_SLOTS, law, "controller parameters")):
        L[i] = np.broadcast_to(np.asarray(value, dtype=float), (2,))
    FP = np.zeros((3, 2))
    for i, value in enumerate(kernel.slot_values(kernel.FRICTION_SLOTS, fr, "friction parameters")):
        FP[i] = np.broadcast_to(np.asarray(value, dtype=float), (2,))
    th = arm_coefficients(s.plant)
    nominal = getattr(s.controller, "nominal", None)
    thn = arm_coefficients(nominal) if nominal is not None else np.zeros(_N_THETA)
    grid = np.arange(int(math.ceil(s.duration / DIST_GRID)) + 2) * DIST_GRID
    dist = np.ascontiguousarray(np.broadcast_to(s.disturbance.values(grid), (grid.size, 2)), dtype=float)
    probe = np.random.default_rng(1).uniform(0.0, s.duration, 64)
    looked_up = dist[np.clip(np.floor(probe / DIST_GRID + 1e-9).astype(int), 0, grid.size - 1)]
    if not np.array_equal(looked_up, np.broadcast_to(s.disturbance.values(probe), (64, 2))):
        raise ParameterError(
            f"the adaptive solver needs a disturbance piecewise constant on a {DIST_GRID:g} s grid "
            f"(constant, piecewise-constant random, their sums); got {s.disturbance.describe()}"
        )
    tr = s.trajectory
    return (
        LAW_KINDS.index(law[0]),
        L,
        FRICTION_KINDS.index(fr[0]),
        FP,
        th,
        thn,
        tr.amplitude,
        tr.omega,
        tr.phase,
        tr.offset,
        dist,
        DIST_GRID,
    )


def simulate_adaptive(
    s, *, method: str = "RK45", rtol: float = 1e-3, atol: float = 1e-6, sample_interval: float | None = None
) -> AdaptiveRun:
    """Run Scenario ``s`` through ``scipy.integrate.solve_ivp`` with the law inside the solver.

    Args:
        s: a Scenario (see the module notes for what it may hold); its ``duration`` [s], ``q0`` /
            ``v0`` (default: on the reference) are used, ``dt`` is not (the solver picks its steps).
        method, rtol, atol: solve_ivp's (the defaults are scipy's).
        sample_interval: spacing [s] of the Result's samples (default ``s.dt * s.log_every``).

    Raises:
        ParameterError: a scenario this solver cannot run (module notes).
        SimulationDiverged: the solver failed (its message and the time reached).
    """
    from scipy.integrate import solve_ivp

    from pidrobust.exceptions import SimulationDiverged

    args = _ode_parameters(s)
    law, L, fkind, FP, th, thn, amp, omega, phase, offset, dist, ddt = args
    q_ref0, v_ref0, _ = s.trajectory.sample(np.zeros(1))
    q0 = q_ref0[0] if s.q0 is None else np.asarray(s.q0, dtype=float)
    v0 = v_ref0[0] if s.v0 is None else np.asarray(s.v0, dtype=float)
    z0 = np.zeros(2)
    y0 = np.concatenate([q0, v0, np.zeros(2), z0])
    dy = np.empty(8)
    out = np.empty(6)

    def fun(t, y):
        d = np.empty(8)
        _loop(t, y, law, L, fkind, FP, th, thn, amp, omega, phase, offset, dist, ddt, d, out)
        return d

    fun(0.0, y0)  # compile before the clock matters
    del dy
    sol = solve_ivp(fun, (0.0, float(s.duration)), y0, method=method, rtol=rtol, atol=atol, dense_output=True)
    if sol.status != 0:
        t_fail = float(sol.t[-1])
        raise SimulationDiverged(t_fail, len(sol.t), f"solve_ivp failed: {sol.message}", sol.y[:2, -1], sol.y[2:4, -1])
    interval = float(s.dt * s.log_every if sample_interval is None else sample_interval)
    n = int(math.ceil(s.duration / interval - 1e-9))
    t = np.arange(n) * interval
    ys = _dense(sol, t)
    q_ref, v_ref, a_ref = s.trajectory.sample(t)
    extra = _outputs(t, ys, *args)
    result = Result(
        t=t,
        q=ys[:2].T.copy(),
        v=ys[2:4].T.copy(),
        q_ref=q_ref,
        v_ref=v_ref,
        a_ref=a_ref,
        tau=extra[:, 0:2].copy(),
        tau_friction=extra[:, 2:4].copy(),
        tau_disturbance=extra[:, 4:6].copy(),
        torque_limit=np.full(2, np.inf),
        joint_names=tuple(s.plant.joint_names),
        settings={**s.describe(), "integrator": {"method": method, "rtol": rtol, "atol": atol}},
        log_interval=interval,
    )
    step_ref = s.trajectory.sample(sol.t)[0]
    return AdaptiveRun(result, sol.t.copy(), step_ref - sol.y[:2].T, int(sol.nfev), method, float(rtol), float(atol))


def _dense(sol, t: np.ndarray) -> np.ndarray:
    """The dense output at times t (T,), shape (8, T): RK45's interpolants evaluated at once
    (scipy's ``OdeSolution`` would call them one segment at a time)."""
    pieces = sol.sol.interpolants
    if not pieces or not all(hasattr(p, "Q") and hasattr(p, "y_old") for p in pieces):
        return sol.sol(t)
    ts = sol.sol.ts
    seg = np.clip(np.searchsorted(ts, t, side="right") - 1, 0, len(pieces) - 1)
    Q = np.stack([p.Q for p in pieces])  # (S, n, order)
    y_old = np.stack([p.y_old for p in pieces])  # (S, n)
    h = np.diff(ts)
    x = (t - ts[seg]) / h[seg]
    order = Q.shape[2]
    powers = np.cumprod(np.repeat(x[:, None], order, axis=1), axis=1)  # x, x^2, ...
    return (y_old[seg] + h[seg, None] * np.einsum("tno,to->tn", Q[seg], powers)).T

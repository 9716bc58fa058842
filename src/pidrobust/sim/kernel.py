"""The compiled step: every built-in law, friction model, measurement, saturation with anti-windup,
the delay, semi-implicit Euler, the divergence check and the logging, written once as
numba-compiled functions over stacked (B, nv) arrays.

A run's whole state is one array ``S`` of shape (N_STATE, B, nv) (slots below); its parameters are
one array ``P`` of shape (N_PARAM, B, nv), the integer settings ``K`` and the float settings
``FS``; with the chunk's references ``R``, noise ``NZ``, disturbances ``DIST`` and the log ``LOG``
they are views of the two buffers of a :class:`Workspace`, so that a compiled call takes four
arrays and the plant's outputs (numba's dispatcher costs about 0.1 us per array argument).
Nothing here touches a Python object. Per physics step n the loop in :mod:`pidrobust.sim.simulate`
calls

    start(...)    finish step n - 1 from the plant's Pinocchio outputs (accelerations, friction
                  state, v, q, divergence), then on a control tick measure and form the law's
                  pre-terms
    finish(...)   on a control tick the law, saturation, anti-windup and delay; then the friction
                  torque, the log and the torque the plant receives (S[TOTAL])

or :func:`step` (both in one call) when the law needs no Pinocchio term between them (robust
PID, PID). Between the calls Python makes the Pinocchio calls the plant and the model-based laws
need. ``NUMBA_DISABLE_JIT=1`` runs the same code as plain Python; compiled functions are cached
on disk (numba's ``cache=True``).

The plant's Pinocchio outputs arrive as three 2-D arrays ``D0, D1, D2``, by ``K[K_DYN]``:
``DYN_ACC``: D0 holds the accelerations, shape (nv, B) (ABA); ``DYN_RNEA3``: D0, D1, D2 hold
``RNEA(q, v, 0)``, ``RNEA(q, v, e_1)``, ``RNEA(q, v, e_2)`` of one row, each (2, 1) (a 2-joint
mimic model alone); ``DYN_RNEA_COLUMNS``: D0 holds, for every row b, ``h`` in column b and the
mass-matrix column j + h in column (j + 1) B + b, shape (nv, (nv + 1) B) (mimic models).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from pidrobust.dynamics.forward import OUT_ACC, OUT_RNEA3, OUT_RNEA_COLUMNS, solve_rnea_row

__all__ = ["FRICTION_KINDS", "LAW_KINDS", "N_INT", "N_PARAM", "N_STATE", "Workspace", "finish", "start", "step"]

# -- state slots S[slot, row, joint]
Q, V, Z, INTEGRAL, TAU, HELD, TOTAL, FRICTION, QM, VM, PRE, SREF, MODEL, ACC = range(14)
N_STATE = 14
# -- parameter slots P[slot, row, joint]
L0, L1, L2, L3, F0, F1, F2, F3, F4, F5, LIMIT, BOUND = range(12)
N_PARAM = 12
# -- integer settings K[...]
K_LAW, K_FRICTION, K_DYN, K_RATIO, K_LOG_EVERY, K_DELAY, K_LIMITED, K_MEASURING, K_USES_INTEGRAL, K_STICKING = range(10)
N_INT = 10
# -- float settings FS[...]: physics step [s], control period [s], encoder / velocity resolution
FS_DT, FS_PERIOD, FS_QRES, FS_VRES = range(4)

#: Law kinds. The robust PID (L0 = m_hat, L1 = Kd, L2 = Kp, L3 = Ki): m_hat a_ref + Kd de + Kp e + Ki I;
#: PID (L1 = Kd, L2 = Kp, L3 = Ki); PD + gravity (L1 = Kd, L2 = Kp, model term G^); computed torque
#: (L0 = kp, L1 = kv; model term RNEA^(q, v, a_ref + kv de + kp e)); Eq. 5 (+ 7) (L0 = kp, L1 = kv,
#: L2 = k; model term M^ qdd_r + C^ qd_r + G^); a Python controller (its torque is the model term).
LAW_ROBUST_PID, LAW_PID, LAW_PD_GRAVITY, LAW_COMPUTED_TORQUE, LAW_REFERENCE_ERROR, LAW_PYTHON = range(6)
LAW_KINDS = ("robust-pid", "pid", "pd-gravity", "computed-torque", "reference-error", "python")
#: Friction kinds (parameters F0.. as in :func:`_friction_torque`).
#: A user's Friction subclass ("python") has its torque written into S[FRICTION] by the loop (and
#: its state advanced there), the generic path.
FR_NONE, FR_VISCOUS_COULOMB, FR_STRIBECK, FR_DAHL, FR_LUGRE, FR_PYTHON = range(6)
FRICTION_KINDS = ("none", "static", "stribeck", "dahl", "lugre", "python")
#: How friction stops a joint within a step (:func:`_stick`; ``Friction.sticking`` of plant/friction.py):
#: not at all (Dahl, none), or "no-reversal" (viscous + Coulomb, Stribeck, LuGre).
STICK_NONE, STICK_NO_REVERSAL = range(2)
STICKING_KINDS = ("none", "no-reversal")
#: Plant output layouts (module notes).
DYN_ACC, DYN_RNEA3, DYN_RNEA_COLUMNS = OUT_ACC, OUT_RNEA3, OUT_RNEA_COLUMNS
#: Log channels of ``LOG`` (5, samples, B, nv).
LOG_Q, LOG_V, LOG_TAU, LOG_FRICTION, LOG_DISTURBANCE = range(5)


@njit(cache=True, error_model="numpy")
def _sign(x, smoothing):
    """sgn(x) (sgn(0) = 0), or tanh(x / smoothing) for smoothing > 0."""
    if smoothing > 0.0:
        return math.tanh(x / smoothing)
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    return x  # 0 (or nan)


@njit(cache=True, error_model="numpy")
def _stribeck(v, fc, fs, vs):
    """The Stribeck curve g(v) = Fc + (Fs - Fc) exp(-(v / vs)^2) [N m]."""
    return fc + (fs - fc) * math.exp(-((v / vs) ** 2))


@njit(cache=True, error_model="numpy")
def _friction_torque(kind, P, S, b, j):
    """Friction torque [N m] of row b, joint j at the plant's v and z (Eq. 1's sign convention)."""
    v = S[V, b, j]
    if kind == FR_VISCOUS_COULOMB:  # F0 viscous, F1 coulomb, F2 smoothing
        return P[F0, b, j] * v + P[F1, b, j] * _sign(v, P[F2, b, j])
    if kind == FR_STRIBECK:  # F0 coulomb, F1 static, F2 stribeck velocity, F3 viscous, F4 smoothing
        return _stribeck(v, P[F0, b, j], P[F1, b, j], P[F2, b, j]) * _sign(v, P[F4, b, j]) + P[F3, b, j] * v
    if kind == FR_DAHL:  # F0 sigma0, F1 sigma1, F2 coulomb
        return P[F1, b, j] * v + S[Z, b, j]
    if kind == FR_PYTHON:  # computed by the loop
        return S[FRICTION, b, j]
    if kind == FR_LUGRE:  # F0 sigma0, F1 sigma1, F2 sigma2, F3 coulomb, F4 static, F5 stribeck velocity
        g = _stribeck(v, P[F3, b, j], P[F4, b, j], P[F5, b, j])
        z = S[Z, b, j]
        dz = v - P[F0, b, j] * abs(v) * z / g
        return P[F0, b, j] * z + P[F1, b, j] * dz + P[F2, b, j] * v
    return 0.0


@njit(cache=True, error_model="numpy")
def _stick(sticking, S, b, j, v_new):
    """The velocity [rad/s] of row b, joint j after the step: friction may bring the joint to rest
    within the step but never reverse its velocity (the stick-slip rule of MuJoCo's frictionloss
    and most fixed-step simulators).

    ``v = S[V]`` and ``F = S[FRICTION]`` are the step's velocity and friction torque (opposing the
    motion where ``F v > 0``), ``v_new`` the velocity the step would reach: a reversal against
    friction (``v_new v < 0`` and ``F v > 0``) ends the step at rest (``v_new = 0``). A joint at
    rest feels no Coulomb term (sgn(0) = 0) and moves off freely in the next step.
    """
    if sticking == STICK_NONE:
        return v_new
    v = S[V, b, j]
    if v_new * v < 0.0 and S[FRICTION, b, j] * v > 0.0:
        return 0.0
    return v_new


@njit(cache=True, error_model="numpy")
def _advance_friction_state(kind, P, S, b, j, dt):
    """The exact solution of Dahl's / LuGre's state equation for v held over dt (stable at any dt)."""
    v = S[V, b, j]
    if kind == FR_DAHL:
        z_ss = P[F2, b, j] * _sign(v, 0.0)
        S[Z, b, j] = z_ss + (S[Z, b, j] - z_ss) * math.exp((-(P[F0, b, j] / P[F2, b, j]) * dt) * abs(v))
    elif kind == FR_LUGRE:
        g = _stribeck(v, P[F3, b, j], P[F4, b, j], P[F5, b, j])
        z_ss = _sign(v, 0.0) * g / P[F0, b, j]
        S[Z, b, j] = z_ss + (S[Z, b, j] - z_ss) * math.exp(-(P[F0, b, j] / g) * abs(v) * dt)


@njit(cache=True, error_model="numpy")
def _quantize(x, resolution):
    if resolution > 0.0:
        return np.round(x / resolution) * resolution
    return x


@njit(cache=True, error_model="numpy")
def _accelerations(K, S, D0, D1, D2, b, a):
    """Row b's joint accelerations [rad/s^2] into a (nv,) from the plant's Pinocchio outputs."""
    if K[K_DYN] == DYN_ACC:
        for j in range(S.shape[2]):
            a[j] = D0[j, b]
    else:
        solve_rnea_row(D0, D1, D2, K[K_DYN], S.shape[1], b, S[TOTAL, b], a)


@njit(cache=True, error_model="numpy")
def _start(n, n0, K, FS, S, P, R, NZ, D0, D1, D2, alive, died, tick_allowed):
    """Finish physics step n - 1 (n >= 1), then, on a control tick, measure and form pre-terms.

    Finishing: the accelerations from the Pinocchio outputs D0..D2, the friction state, then
    ``v += dt a`` and ``q += dt v``; a live row whose state is non-finite or beyond P[BOUND] is
    marked ``alive[b] = False``, ``died[b] = n`` (the caller reports its state and parks it).
    On a tick (``(n - n0) % ratio == 0``): S[QM], S[VM] = the state + noise NZ[:, k], quantized;
    computed torque's acceleration or Eq. 5's qdd_r into S[PRE] and its s into S[SREF].

    Args:
        n: the physics step to start; n0: the first step of this chunk; tick_allowed: False for
            the call that only finishes the last step.
        R: the chunk's references at control rate, (3, T_ctrl, B, nv): q_ref, v_ref, a_ref.
        NZ: the chunk's measurement noise, (2, T_ctrl, B, nv) (q, v), or any array when not measuring.
    Returns:
        the number of rows that diverged at this step.
    """
    B, nv = S.shape[1], S.shape[2]
    dt = FS[FS_DT]
    local = n - n0
    k = local // K[K_RATIO]
    newly = 0
    if n > 0:
        fkind = K[K_FRICTION]
        sticking = K[K_STICKING]
        for b in range(B):
            if not alive[b]:
                continue
            a = S[ACC, b]
            _accelerations(K, S, D0, D1, D2, b, a)
            bound = P[BOUND, b, 0]
            ok = True
            for j in range(nv):
                if fkind == FR_DAHL or fkind == FR_LUGRE:
                    _advance_friction_state(fkind, P, S, b, j, dt)
                vj = _stick(sticking, S, b, j, S[V, b, j] + dt * a[j])
                qj = S[Q, b, j] + dt * vj
                S[V, b, j] = vj
                S[Q, b, j] = qj
                if not (abs(vj) < bound and abs(qj) < bound):
                    ok = False
            if not ok:  # the caller reads the bad state, then parks the row at rest (its log ends here)
                alive[b] = 0
                died[b] = n
                newly += 1
    if not tick_allowed or local % K[K_RATIO] != 0:
        return newly
    law = K[K_LAW]
    measuring = K[K_MEASURING] != 0
    period = FS[FS_PERIOD]
    for b in range(B):
        for j in range(nv):
            if measuring:
                qm = _quantize(S[Q, b, j] + NZ[0, k, b, j], FS[FS_QRES])
                vm = _quantize(S[V, b, j] + NZ[1, k, b, j], FS[FS_VRES])
            else:
                qm = S[Q, b, j]
                vm = S[V, b, j]
            S[QM, b, j] = qm
            S[VM, b, j] = vm
            if law == LAW_COMPUTED_TORQUE or law == LAW_REFERENCE_ERROR:
                e = R[0, k, b, j] - qm
                de = R[1, k, b, j] - vm
                kp, kv = P[L0, b, j], P[L1, b, j]
                S[PRE, b, j] = R[2, k, b, j] + kv * de + kp * e
                if law == LAW_REFERENCE_ERROR:
                    S[SREF, b, j] = de + kv * e + kp * (S[INTEGRAL, b, j] + e * period)
    return newly


@njit(cache=True, error_model="numpy")
def _finish(n, n0, K, FS, S, P, R, DIST, LOG):
    """The law on a control tick (from S[QM], S[VM], S[MODEL]), then friction, logging, S[TOTAL].

    The integral is ``I + e period`` (rectangle rule, the current sample included) and is frozen
    on joints whose torque is clipped to P[LIMIT] (conditional-integration anti-windup); with the
    delay the command made now is applied over the next period (the first period applies the
    first command). The friction torque is that of the plant's true v and z; logged every
    ``log_every`` steps: q, v, tau, friction, disturbance.

    Args:
        DIST: the chunk's disturbance torques [N m], (T, B, nv).
        LOG: the run's log, (5, samples, B, nv).
    """
    B, nv = S.shape[1], S.shape[2]
    local = n - n0
    ratio = K[K_RATIO]
    if local % ratio == 0:
        k = local // ratio
        law = K[K_LAW]
        period = FS[FS_PERIOD]
        integrate = K[K_USES_INTEGRAL] != 0
        limited = K[K_LIMITED] != 0
        delay = K[K_DELAY] != 0
        for b in range(B):
            for j in range(nv):
                previous = S[INTEGRAL, b, j]
                if law == LAW_PYTHON:
                    command = S[MODEL, b, j]
                    integral = previous
                else:
                    e = R[0, k, b, j] - S[QM, b, j]
                    de = R[1, k, b, j] - S[VM, b, j]
                    integral = previous + e * period if integrate else previous
                    if law == LAW_ROBUST_PID:
                        command = (
                            P[L0, b, j] * R[2, k, b, j] + P[L1, b, j] * de + P[L2, b, j] * e + P[L3, b, j] * integral
                        )
                    elif law == LAW_PID:
                        command = P[L2, b, j] * e + P[L3, b, j] * integral + P[L1, b, j] * de
                    elif law == LAW_PD_GRAVITY:
                        command = P[L2, b, j] * e + P[L1, b, j] * de + S[MODEL, b, j]
                    elif law == LAW_COMPUTED_TORQUE:
                        command = S[MODEL, b, j]
                    else:  # LAW_REFERENCE_ERROR: model term + k s
                        command = S[MODEL, b, j] + P[L2, b, j] * S[SREF, b, j]
                    if limited:
                        limit = P[LIMIT, b, j]
                        clipped = min(max(command, -limit), limit)
                        if clipped != command:
                            integral = previous
                            command = clipped
                S[INTEGRAL, b, j] = integral
                if delay:
                    S[TAU, b, j] = command if n == 0 else S[HELD, b, j]
                    S[HELD, b, j] = command
                else:
                    S[TAU, b, j] = command
    fkind = K[K_FRICTION]
    log_every = K[K_LOG_EVERY]
    logging = n % log_every == 0
    i_log = n // log_every
    for b in range(B):
        for j in range(nv):
            f = _friction_torque(fkind, P, S, b, j)
            d = DIST[local, b, j]
            S[FRICTION, b, j] = f
            S[TOTAL, b, j] = S[TAU, b, j] - f - d
            if logging:
                LOG[LOG_Q, i_log, b, j] = S[Q, b, j]
                LOG[LOG_V, i_log, b, j] = S[V, b, j]
                LOG[LOG_TAU, i_log, b, j] = S[TAU, b, j]
                LOG[LOG_FRICTION, i_log, b, j] = f
                LOG[LOG_DISTURBANCE, i_log, b, j] = d


# -- the workspace: one int array KI and one float array F hold everything the step reads and writes,
# so that a compiled call takes few arguments (numba's dispatcher costs ~0.1 us per array argument)
H_B, H_NV, H_TC, H_TCN, H_T, H_SAMPLES, O_S, O_P, O_FS, O_R, O_NZ, O_DIST, O_LOG, O_END = range(N_INT, N_INT + 14)
N_HEADER = N_INT + 14


class Workspace:
    """The run's arrays as views of two buffers: ``KI`` (int64: settings, sizes, offsets, then alive
    and died per row) and ``F`` (float64: S, P, FS, R, NZ, DIST, LOG, see the module notes).

    Only the state, parameters, settings and noise start at zero; the chunk's references and
    disturbances are written before they are read, and the log as the run goes.

    Args:
        B, nv: rows and joints; tc, t: control samples and physics steps per chunk; samples: log
        length; measuring: the run has measurement noise (else NZ holds one sample, never read).
    """

    def __init__(self, B: int, nv: int, tc: int, t: int, samples: int, measuring: bool = True):
        tcn = tc if measuring else 1
        sizes = [
            N_STATE * B * nv,
            N_PARAM * B * nv,
            4,
            3 * tc * B * nv,
            2 * tcn * B * nv,
            t * B * nv,
            5 * samples * B * nv,
        ]
        offsets = np.concatenate([[0], np.cumsum(sizes)])
        self.KI = np.zeros(N_HEADER + 2 * B, dtype=np.int64)
        self.KI[[H_B, H_NV, H_TC, H_TCN, H_T, H_SAMPLES]] = B, nv, tc, tcn, t, samples
        self.KI[O_S : O_END + 1] = offsets
        self.F = np.empty(int(offsets[-1]))
        self.F[: offsets[3]] = 0.0  # state, parameters, settings
        self.F[offsets[4] : offsets[5]] = 0.0  # noise
        o = offsets
        self.S = self.F[o[0] : o[1]].reshape(N_STATE, B, nv)
        self.P = self.F[o[1] : o[2]].reshape(N_PARAM, B, nv)
        self.FS = self.F[o[2] : o[3]]
        self.R = self.F[o[3] : o[4]].reshape(3, tc, B, nv)
        self.NZ = self.F[o[4] : o[5]].reshape(2, tcn, B, nv)
        self.DIST = self.F[o[5] : o[6]].reshape(t, B, nv)
        self.LOG = self.F[o[6] : o[7]].reshape(5, samples, B, nv)
        self.K = self.KI[:N_INT]
        self.alive = self.KI[N_HEADER : N_HEADER + B]
        self.died = self.KI[N_HEADER + B :]
        self.alive[:] = 1
        self.died[:] = -1


@njit(cache=True, error_model="numpy")
def _unpack(KI, F):
    B, nv, tc, tcn, t, samples = KI[H_B], KI[H_NV], KI[H_TC], KI[H_TCN], KI[H_T], KI[H_SAMPLES]
    S = F[KI[O_S] : KI[O_P]].reshape((N_STATE, B, nv))
    P = F[KI[O_P] : KI[O_FS]].reshape((N_PARAM, B, nv))
    FS = F[KI[O_FS] : KI[O_R]]
    R = F[KI[O_R] : KI[O_NZ]].reshape((3, tc, B, nv))
    NZ = F[KI[O_NZ] : KI[O_DIST]].reshape((2, tcn, B, nv))
    DIST = F[KI[O_DIST] : KI[O_LOG]].reshape((t, B, nv))
    LOG = F[KI[O_LOG] : KI[O_END]].reshape((5, samples, B, nv))
    return S, P, FS, R, NZ, DIST, LOG, KI[N_HEADER : N_HEADER + B], KI[N_HEADER + B : N_HEADER + 2 * B]


@njit(cache=True, error_model="numpy")
def start(n, n0, KI, F, D0, D1, D2, tick_allowed):
    """:func:`_start` on a :class:`Workspace` (KI, F). Returns the rows that diverged at step n."""
    S, P, FS, R, NZ, DIST, LOG, alive, died = _unpack(KI, F)
    return _start(n, n0, KI, FS, S, P, R, NZ, D0, D1, D2, alive, died, tick_allowed)


@njit(cache=True, error_model="numpy")
def finish(n, n0, KI, F):
    """:func:`_finish` on a :class:`Workspace` (KI, F)."""
    S, P, FS, R, NZ, DIST, LOG, alive, died = _unpack(KI, F)
    _finish(n, n0, KI, FS, S, P, R, DIST, LOG)


@njit(cache=True, error_model="numpy")
def step(n, n0, KI, F, D0, D1, D2):
    """:func:`start` then :func:`finish`: one compiled call per physics step for laws that need no
    Pinocchio term in between. Returns the number of rows that diverged at step n."""
    S, P, FS, R, NZ, DIST, LOG, alive, died = _unpack(KI, F)
    newly = _start(n, n0, KI, FS, S, P, R, NZ, D0, D1, D2, alive, died, True)
    _finish(n, n0, KI, FS, S, P, R, DIST, LOG)
    return newly

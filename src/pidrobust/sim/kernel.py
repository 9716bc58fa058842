"""The compiled step: every built-in law, friction model, measurement, saturation with anti-windup,
the delay, semi-implicit Euler, the divergence check and the logging, written once as
numba-compiled functions over stacked (B, nv) arrays.

Everything a run reads and writes is one float array ``G`` of shape (rows, B, nv), each row a
(B, nv) table: the state slots (``Q`` .. ``ACC``), the parameter slots (``L0`` .. ``BOUND``), the
settings (``DT`` .. ``VRES``, the same value in every cell), then the chunk's references (q_ref,
v_ref, a_ref at control rate), measurement noise (q, v), disturbances, and the log (5 channels);
the integer settings, sizes, row offsets and the rows' alive / died flags are one int array ``KI``
(`Workspace`). A compiled call thus takes two arrays and the plant's outputs, and makes no
view of them (numba's dispatcher costs about 0.05-0.1 us per array argument).
Nothing here touches a Python object. Per physics step n the loop in `pidrobust.sim.simulate`
calls

    start(...)    finish step n - 1 from the plant's Pinocchio outputs (accelerations, friction
                  state, v, q, divergence), then on a control tick measure and form the law's
                  pre-terms
    finish(...)   on a control tick the law (with the model terms of the nominal model or a
                  Python law), saturation, anti-windup and delay; then the friction
                  torque, the log and the torque the plant receives (G[TOTAL])

or `step` (both in one call) when the law needs no Pinocchio term between them (robust
PID, PID). Between the calls Python makes the Pinocchio calls the plant and the model-based laws
need. ``NUMBA_DISABLE_JIT=1`` runs the same code as plain Python; compiled functions are cached
on disk (numba's ``cache=True``).

The plant's Pinocchio outputs arrive as ``MS, HS``, read by row (``MS[b]``, ``HS[b]``), by
``K[K_DYN]``: ``DYN_ACC``: ``HS[b]`` holds row b's accelerations (nv,) (ABA; MS unused);
``DYN_MASS`` (mimic models): ``MS[b]`` holds ``M(q_b)`` (nv, nv) and ``HS[b]`` ``h(q_b, v_b)`` (nv,)
(CRBA and ``nonLinearEffects``). Each is a 3-D / 2-D array (one row; HS of ABA groups that are
all contiguous and parallel), or a numba typed list of the rows' arrays (see
`pidrobust.dynamics.forward.PlantOutputs`): a 2-D array is read without the list's per-row lookup.
"""

from __future__ import annotations

import math

import numpy as np

from pidrobust._jit import njit
from pidrobust.control.records import KERNEL_SLOTS as KERNEL_LAW_SLOTS
from pidrobust.dynamics.forward import OUT_ACC, OUT_MASS, solve_mass_row
from pidrobust.exceptions import ParameterError
from pidrobust.plant.friction import KERNEL_SLOTS as KERNEL_FRICTION_SLOTS
from pidrobust.plant.friction import STOP_SWEEPS, STOP_TOLERANCE  # the stopped joints' sweeps, one home
from pidrobust.sim import memory

__all__ = [
    "FRICTION_KINDS",
    "FRICTION_SLOTS",
    "LAW_SLOTS",
    "LAW_KINDS",
    "N_FIXED",
    "N_INT",
    "N_PARAM",
    "N_STATE",
    "Workspace",
    "finish",
    "pack_parameters",
    "slot_values",
    "start",
    "step",
]

# -- state slots G[slot, row, joint]
Q, V, Z, INTEGRAL, TAU, HELD, TOTAL, FRICTION, QM, VM, PRE, SREF, MODEL, ACC, FSTICK, UNSTOPPED, HOLD = range(17)
N_STATE = (
    17  # UNSTOPPED, HOLD: the sticking rule's scratch rows (the end velocities before any stop; the stops' impulses)
)
# -- parameter slots G[slot, row, joint] (after the state's)
L0, L1, L2, L3, F0, F1, F2, F3, F4, F5, LIMIT, BOUND = range(N_STATE, N_STATE + 12)
N_PARAM = 12
# -- float settings, read at G[slot, 0, 0]: physics step [s], control period [s], encoder / velocity resolution
DT, PERIOD, QRES, VRES = range(N_STATE + N_PARAM, N_STATE + N_PARAM + 4)
N_FIXED = N_STATE + N_PARAM + 4
# -- integer settings K[...]
K_LAW, K_FRICTION, K_DYN, K_RATIO, K_LOG_EVERY, K_DELAY, K_LIMITED, K_MEASURING, K_USES_INTEGRAL, K_STICKING = range(10)
N_INT = 10

#: Law kinds. The robust PID (L0 = m_hat, L1 = Kd, L2 = Kp, L3 = Ki): m_hat a_ref + Kd de + Kp e + Ki I;
#: PID (L1 = Kd, L2 = Kp, L3 = Ki); PD + gravity (L1 = Kd, L2 = Kp, model term G^); computed torque
#: (L0 = kp, L1 = kv; model term RNEA^(q, v, a_ref + kv de + kp e)); Eq. 5 (+ 7) (L0 = kp, L1 = kv,
#: L2 = k; model term M^ qdd_r + C^ qd_r + G^); a Python controller (its torque is the model term).
LAW_ROBUST_PID, LAW_PID, LAW_PD_GRAVITY, LAW_COMPUTED_TORQUE, LAW_PAPER_EQ5, LAW_PYTHON = range(6)
LAW_KINDS = ("robust-pid", "pid", "pd-gravity", "computed-torque", "paper-eq5", "python")
#: Friction kinds (parameters F0.. as in `_friction_parts`).
#: A user's Friction subclass ("python") has its torque written into G[FRICTION] by the loop (and
#: its state advanced there), the generic path.
FR_NONE, FR_VISCOUS_COULOMB, FR_STRIBECK, FR_DAHL, FR_LUGRE, FR_PYTHON = range(6)
FRICTION_KINDS = ("none", "viscous-coulomb", "stribeck", "dahl", "lugre", "python")
#: How friction stops a joint within a step (`_stick`; ``Friction.sticking`` of plant/friction.py):
#: not at all (Dahl, none), or "no-reversal" (viscous + Coulomb, Stribeck, LuGre): a reversal that
#: the friction's sticking part (G[FSTICK], `_sticking_torque`) made ends the step at rest,
#: judged with the row's M(q)^-1 (the workspace's MINV rows, refreshed by the loop every 2048 steps).
STICK_NONE, STICK_NO_REVERSAL = range(2)
STICKING_KINDS = ("none", "no-reversal")
#: The parameter slots of each law kind by name, in slot order L0 .. L3 (None: a slot the law does
#: not read, packed as 0): what ``Controller.kernel_parameters()`` names. A view of the laws'
#: records (`pidrobust.control.records.Law.slots`).
LAW_SLOTS = KERNEL_LAW_SLOTS
#: The parameter slots of each friction kind by name, in slot order F0 .. F5 (as `_friction_parts`
#: reads them): what ``Friction.kernel_parameters()`` names. A view of the friction models' records
#: (`pidrobust.plant.friction.FrictionModel.slots`).
FRICTION_SLOTS = KERNEL_FRICTION_SLOTS


def slot_values(table: dict, parameters, what: str = "parameters") -> tuple:
    """The values of ``parameters = (kind, values)`` in the slot order of ``table`` (`LAW_SLOTS`
    or `FRICTION_SLOTS`), 0.0 in the slots the kind does not read.

    ``values`` is a mapping name -> value (its names must be exactly the kind's) or a sequence
    with one value per slot. A missing, extra or unknown parameter, a wrong count or an unknown
    kind raises ParameterError naming them: nothing is dropped silently."""
    kind, values = parameters
    if kind not in table:
        raise ParameterError(f"{what}: unknown kernel kind {kind!r}; valid: {sorted(table)}")
    names = table[kind]
    if isinstance(values, dict):
        expected = [n for n in names if n is not None]
        missing = [n for n in expected if n not in values]
        extra = [n for n in values if n not in expected]
        if missing or extra:
            raise ParameterError(f"{what} of kind {kind!r} take {expected}; missing {missing}, extra {extra}")
        return tuple(0.0 if n is None else values[n] for n in names)
    values = tuple(values)
    if len(values) != len(names):
        raise ParameterError(f"{what} of kind {kind!r} take {len(names)} values {list(names)}, got {len(values)}")
    return values


def pack_parameters(controllers, frictions, P: np.ndarray) -> tuple[str, str]:
    """Write each row's law and friction parameters into their slots of P (rows L0 .. F5, shape
    (B, nv) each), checked by `slot_values`. Returns (law kind, friction kind); "python" for
    a law or friction model the kernel does not know (the generic path)."""
    laws = [c.kernel_parameters() for c in controllers]
    kinds = [f.kernel_parameters() for f in frictions]
    for b, (law, friction) in enumerate(zip(laws, kinds, strict=True)):
        if law is not None:  # a scalar or (nv,) value (checked by the models' check_joints), broadcast
            for slot, value in enumerate(slot_values(LAW_SLOTS, law, "controller parameters"), start=L0):
                P[slot, b] = value
        if friction is not None:
            for slot, value in enumerate(slot_values(FRICTION_SLOTS, friction, "friction parameters"), start=F0):
                P[slot, b] = value
    law = "python" if laws[0] is None else laws[0][0]
    friction = "python" if kinds[0] is None else kinds[0][0]
    for kind, compiled, what in ((law, LAW_KINDS, "law"), (friction, FRICTION_KINDS, "friction")):
        if kind not in compiled:  # a record's kind that no compiled branch runs
            raise ParameterError(
                f"{what} kernel kind {kind!r} is not one the compiled step runs: {', '.join(compiled)}"
            )
    return law, friction


#: Plant output layouts (module notes).
DYN_ACC, DYN_MASS = OUT_ACC, OUT_MASS
#: Log channels of ``LOG`` (5, samples, B, nv).
LOG_Q, LOG_V, LOG_TAU, LOG_FRICTION, LOG_DISTURBANCE = range(5)


@njit(cache=True, error_model="numpy", inline="always")
def _sign(x, smoothing):
    """sgn(x) (sgn(0) = 0), or tanh(x / smoothing) for smoothing > 0."""
    if smoothing > 0.0:
        return math.tanh(x / smoothing)
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    return x  # 0 (or nan)


@njit(cache=True, error_model="numpy", inline="always")
def _stribeck(v, fc, fs, vs):
    """The Stribeck curve g(v) = Fc + (Fs - Fc) exp(-(v / vs)^2) [N m]."""
    return fc + (fs - fc) * math.exp(-((v / vs) ** 2))


@njit(cache=True, error_model="numpy", inline="always")
def _friction_parts(kind, G, b, j):
    """(friction torque, its sticking part) [N m] of row b, joint j at the plant's v and z (Eq. 1's
    sign convention), from the workspace G (its state and parameter slots): each model's formula,
    written once, the sign worked out once.

    The sticking part can stop the joint: the Coulomb / Stribeck term (of sgn(v)) or LuGre's bristle
    force, not the viscous term (a damper, linear in v, slows a joint but never stops it); a user's
    model's own (its ``sticking_torque``, written by the loop into G[FSTICK], its torque into G[FRICTION])."""
    v = G[V, b, j]
    if kind == FR_VISCOUS_COULOMB:  # F0 viscous, F1 coulomb, F2 smoothing
        stick = G[F1, b, j] * _sign(v, G[F2, b, j])
        return G[F0, b, j] * v + stick, stick
    if kind == FR_STRIBECK:  # F0 coulomb, F1 breakaway, F2 stribeck velocity, F3 viscous, F4 smoothing
        stick = _stribeck(v, G[F0, b, j], G[F1, b, j], G[F2, b, j]) * _sign(v, G[F4, b, j])
        return stick + G[F3, b, j] * v, stick
    if kind == FR_DAHL:  # F0 sigma0, F1 sigma1, F2 coulomb
        return G[F1, b, j] * v + G[Z, b, j], 0.0
    if kind == FR_PYTHON:  # computed by the loop
        return G[FRICTION, b, j], G[FSTICK, b, j]
    if kind == FR_LUGRE:  # F0 sigma0, F1 sigma1, F2 sigma2, F3 coulomb, F4 breakaway, F5 stribeck velocity
        g = _stribeck(v, G[F3, b, j], G[F4, b, j], G[F5, b, j])
        z = G[Z, b, j]
        dz = v - G[F0, b, j] * abs(v) * z / g
        f = G[F0, b, j] * z + G[F1, b, j] * dz + G[F2, b, j] * v
        return f, f - G[F2, b, j] * v
    return 0.0, 0.0


@njit(cache=True, error_model="numpy", inline="always")
def _friction_torque(kind, G, b, j):
    """The friction torque [N m] of row b, joint j (`_friction_parts`)."""
    return _friction_parts(kind, G, b, j)[0]


@njit(cache=True, error_model="numpy", inline="always")
def _sticking_torque(kind, G, b, j):
    """The sticking part [N m] of row b, joint j's friction torque (`_friction_parts`)."""
    return _friction_parts(kind, G, b, j)[1]


#: (`_friction_torque`, `_sticking_torque`) at once (the former name of `_friction_parts`).
_friction_and_sticking = _friction_parts


@njit(cache=True, error_model="numpy", inline="always")
def _holding_level(kind, G, b, j):
    """The holding level [N m]: the largest friction torque that holds a joint at rest (stiction), Fc
    of viscous + Coulomb, Fs of Stribeck (exact sign only; the tanh variants and the other models hold
    nothing); a user's model's ``holding_level()``, packed in F0."""
    if kind == FR_VISCOUS_COULOMB and G[F2, b, j] == 0.0:
        return G[F1, b, j]
    if kind == FR_STRIBECK and G[F4, b, j] == 0.0:
        return G[F1, b, j]
    if kind == FR_PYTHON:  # packed from the model's holding_level()
        return G[F0, b, j]
    return 0.0


@njit(cache=True, error_model="numpy", inline="always")
def _stops(fkind, S, o_minv, b, j, v_new, dt):
    """True where row b, joint j must end the step at rest: friction, not the drive, reversed or
    would start it.

    ``v = S[V]`` is the step's velocity, ``S[FSTICK]`` the friction's sticking parts of all joints
    (`_sticking_torque`; joint j's opposes the motion where ``Fs_j v > 0``), ``v_new`` the
    velocity the step reaches with all torques and ``v_free = v_new + dt (M^-1 Fs)_j`` the one it
    would reach without the sticking parts (``M^-1`` of the row at ``S[o_minv + i, b, j]``). A moving
    joint stops only where friction reversed it: ``v_new`` reverses while ``v_free`` keeps v's sign; a
    reversal the drive makes passes through zero, and a damper alone stops nothing. A joint at rest
    (sgn(0) = 0: no friction acts) stays at rest while the torque that would hold it,
    ``|v_new| / (dt (M^-1)_jj)``, is within the holding level (`_holding_level`): Coulomb stiction.
    """
    v = S[V, b, j]
    if v == 0.0:
        level = _holding_level(fkind, S, b, j)
        return level > 0.0 and abs(v_new) <= dt * S[o_minv + j, b, j] * level
    if v_new * v < 0.0 and S[FSTICK, b, j] * v > 0.0:
        v_free = v_new
        for i in range(S.shape[2]):
            v_free += dt * S[o_minv + i, b, j] * S[FSTICK, b, i]
        return v_free * v > 0.0
    return False


@njit(cache=True, error_model="numpy", inline="always")
def _hold_bound(fkind, S, b, j, dt):
    """The largest stop impulse [N m s] that friction can give joint j of row b: ``dt`` times its holding
    level for a joint at rest (joints held together share their loads through M^-1, and one whose share
    exceeds its level slips); unbounded for a moving joint, which stops only where its own friction
    reversed it (`_stops`)."""
    if S[V, b, j] != 0.0:
        return math.inf
    return dt * _holding_level(fkind, S, b, j)


@njit(cache=True, error_model="numpy")
def _stick_row(fkind, S, o_minv, b, v_new, dt):
    """Row b's end velocities v_new (nv,) [rad/s], in place, with friction's stops (`_stops`).

    The joints that stop get the friction impulses that bring them to rest, and those act on the
    other joints through M^-1 as any joint torque does: ``v_new -= M^-1[:, S] lambda`` with
    ``M^-1[S, S] lambda = v_new[S]`` (Gauss-Seidel sweeps: M-orthogonal projections, exact for one
    joint), the velocity-level constraint of joints held by their friction. Each joint's impulse is
    bounded by what its friction can give (`_hold_bound`; projected Gauss-Seidel): a joint whose
    share exceeds it slips with its bound's impulse, not at rest. A joint that these impulses
    reverse (moving) or leave within its holding level (at rest) stops too, and the set is solved again.
    """
    nv = S.shape[2]
    stopped = 0
    count = 0
    for j in range(nv):
        if _stops(fkind, S, o_minv, b, j, v_new[j], dt):
            stopped |= 1 << j
            count += 1
    if count == 0:
        return
    before = S[UNSTOPPED, b]  # the workspace's scratch rows: no allocation in the step
    held = S[HOLD, b]
    for j in range(nv):
        before[j] = v_new[j]
        held[j] = 0.0
    slipping = 0
    while True:
        for _sweep in range(1 if count == 1 else STOP_SWEEPS):
            change = 0.0
            for j in range(nv):
                if stopped & (1 << j):
                    lam = v_new[j] / S[o_minv + j, b, j]
                    bound = _hold_bound(fkind, S, b, j, dt)
                    total = held[j] + lam
                    slipping &= ~(1 << j)
                    if abs(total) > bound:  # more than its friction gives: the joint slips
                        total = bound if total > 0.0 else -bound
                        lam = total - held[j]
                        slipping |= 1 << j
                    held[j] = total
                    change = max(change, abs(lam) - STOP_TOLERANCE * abs(total))
                    for i in range(nv):
                        v_new[i] -= S[o_minv + j, b, i] * lam
            if change <= 0.0:  # converged: the sweep moved no impulse by more than its round-off
                break
        for j in range(nv):  # the sweeps' residuals close at rest where the friction still holds them
            if stopped & (1 << j) and not slipping & (1 << j):
                if abs(held[j] + v_new[j] / S[o_minv + j, b, j]) > _hold_bound(fkind, S, b, j, dt):
                    slipping |= 1 << j
                else:
                    v_new[j] = 0.0
        added = 0
        for j in range(nv):
            if stopped & (1 << j):
                continue
            v = S[V, b, j]
            if v != 0.0:
                hit = v_new[j] * v < 0.0 and before[j] * v >= 0.0  # reversed by the stops' impulses
            else:
                level = _holding_level(fkind, S, b, j)
                hit = level > 0.0 and abs(v_new[j]) <= dt * S[o_minv + j, b, j] * level
            if hit:
                stopped |= 1 << j
                count += 1
                added += 1
        if added == 0:
            return


@njit(cache=True, error_model="numpy", inline="always")
def _advance_friction_state(kind, G, b, j, dt):
    """The exact solution of Dahl's / LuGre's state equation for v held over dt (stable at any dt)."""
    v = G[V, b, j]
    if kind == FR_DAHL:
        z_ss = G[F2, b, j] * _sign(v, 0.0)
        G[Z, b, j] = z_ss + (G[Z, b, j] - z_ss) * math.exp((-(G[F0, b, j] / G[F2, b, j]) * dt) * abs(v))
    elif kind == FR_LUGRE:
        g = _stribeck(v, G[F3, b, j], G[F4, b, j], G[F5, b, j])
        z_ss = _sign(v, 0.0) * g / G[F0, b, j]
        G[Z, b, j] = z_ss + (G[Z, b, j] - z_ss) * math.exp(-(G[F0, b, j] / g) * abs(v) * dt)


@njit(cache=True, error_model="numpy", inline="always")
def _quantize(x, resolution):
    if resolution > 0.0:
        return np.round(x / resolution) * resolution
    return x


@njit(cache=True, error_model="numpy", inline="always")
def _accelerations(K, G, MS, HS, b, a):
    """Row b's joint accelerations [rad/s^2] into a (nv,) from the plant's Pinocchio outputs."""
    if K[K_DYN] == DYN_ACC:
        acc = HS[b]
        for j in range(G.shape[2]):
            a[j] = acc[j]
    else:
        solve_mass_row(MS[b], HS[b], G[TOTAL, b], a)


@njit(cache=True, error_model="numpy", inline="always")
def _reads_state(KI):
    """True when the law sees the plant's state as it is (no measurement) and no Python code or
    model term reads the measured slots: the robust PID and PID read G[Q], G[V] in place."""
    law = KI[K_LAW]
    return KI[K_MEASURING] == 0 and (law == LAW_ROBUST_PID or law == LAW_PID)


@njit(cache=True, error_model="numpy", inline="always")
def _measured_slots(KI):
    """The slots (q, v) that hold what the law sees: G[Q], G[V] (`_reads_state`), else G[QM], G[VM]."""
    if _reads_state(KI):
        return Q, V
    return QM, VM


@njit(cache=True, error_model="numpy")
def start(n, n0, b0, b1, KI, G, MS, HS, tick_allowed):
    """Finish physics step n - 1 (n >= 1), then, on a control tick, measure and form pre-terms.

    Finishing: the accelerations from the Pinocchio outputs MS, HS, the friction state, then
    ``v += dt a`` and ``q += dt v``; a live row whose state is non-finite or beyond G[BOUND] is
    marked alive = 0, died = n in KI (the caller reports its state and parks it).
    On a tick (``(n - n0) % ratio == 0``): G[QM], G[VM] = the state + the chunk's noise, quantized
    (nothing when the law reads the state in place, `_reads_state`); computed torque's acceleration
    or Eq. 5's qdd_r into G[PRE] and its s into G[SREF].

    Args:
        n: the physics step to start; n0: the first step of this chunk; b0, b1: the rows to advance
            (``b0 <= b < b1``; rows are independent, so a batch may advance its plant groups one
            after the other); KI, G: a `Workspace`'s arrays; MS, HS: the plant's outputs (module
            notes); tick_allowed: False for the call that only finishes the last step.
    Returns:
        the number of rows that diverged at this step.
    """
    B, nv = G.shape[1], G.shape[2]
    dt = G[DT, 0, 0]
    ratio = KI[K_RATIO]
    local = n - n0
    k = local // ratio
    newly = 0
    if n > 0:
        fkind = KI[K_FRICTION]
        sticking = KI[K_STICKING]
        o_minv = KI[O_MINV]
        o_alive = KI[O_ALIVE]
        for b in range(b0, b1):
            if KI[o_alive + b] == 0:
                continue
            a = G[ACC, b]
            _accelerations(KI, G, MS, HS, b, a)
            bound = G[BOUND, b, 0]
            ok = True
            if sticking != STICK_NONE:  # a becomes the end velocities, friction's stops applied
                may_stop = False  # only a joint at rest or reversing can stop (`_stops`)
                for j in range(nv):
                    v = G[V, b, j]
                    a[j] = v + dt * a[j]
                    if v == 0.0 or a[j] * v < 0.0:
                        may_stop = True
                if may_stop:  # a call, not inlined: the common step stays small
                    _stick_row(fkind, G, o_minv, b, a, dt)
            for j in range(nv):
                if fkind == FR_DAHL or fkind == FR_LUGRE:
                    _advance_friction_state(fkind, G, b, j, dt)
                vj = a[j] if sticking != STICK_NONE else G[V, b, j] + dt * a[j]
                qj = G[Q, b, j] + dt * vj
                G[V, b, j] = vj
                G[Q, b, j] = qj
                if not (abs(vj) < bound and abs(qj) < bound):
                    ok = False
            if not ok:  # the caller reads the bad state, then parks the row at rest (its log ends here)
                KI[o_alive + b] = 0
                KI[o_alive + B + b] = n
                newly += 1
    if not tick_allowed or local % ratio != 0:
        return newly
    law = KI[K_LAW]
    measuring = KI[K_MEASURING] != 0
    if _reads_state(KI):  # the law reads G[Q], G[V] themselves (`_measured_slots`): nothing to form
        return newly
    period = G[PERIOD, 0, 0]
    q_res, v_res = G[QRES, 0, 0], G[VRES, 0, 0]
    tc, tcn = KI[H_TC], KI[H_TCN]
    r_q, r_v, r_a = KI[O_R] + k, KI[O_R] + tc + k, KI[O_R] + 2 * tc + k
    z_q, z_v = KI[O_NZ] + k, KI[O_NZ] + tcn + k
    o_refcol = KI[O_REFCOL]
    for b in range(b0, b1):
        rc = KI[o_refcol + b]  # the column of the row's reference (rows on one reference share it)
        for j in range(nv):
            if measuring:
                qm = _quantize(G[Q, b, j] + G[z_q, b, j], q_res)
                vm = _quantize(G[V, b, j] + G[z_v, b, j], v_res)
            else:
                qm = G[Q, b, j]
                vm = G[V, b, j]
            G[QM, b, j] = qm
            G[VM, b, j] = vm
            if law == LAW_COMPUTED_TORQUE or law == LAW_PAPER_EQ5:
                e = G[r_q, rc, j] - qm
                de = G[r_v, rc, j] - vm
                kp, kv = G[L0, b, j], G[L1, b, j]
                G[PRE, b, j] = G[r_a, rc, j] + kv * de + kp * e
                if law == LAW_PAPER_EQ5:
                    G[SREF, b, j] = de + kv * e + kp * (G[INTEGRAL, b, j] + e * period)
    return newly


@njit(cache=True, error_model="numpy")
def finish(n, n0, b0, b1, KI, G, MT, MC):
    """The law on a control tick (from what it sees, `_measured_slots`, and the model terms), then
    friction, logging, G[TOTAL].

    The integral is ``I + e period`` (rectangle rule, the current sample included) and is frozen
    on joints whose torque is clipped to G[LIMIT] (conditional-integration anti-windup); with the
    delay the command made now is applied over the next period (the first period applies the
    first command). The friction torque is that of the plant's true v and z; logged every
    ``log_every`` steps: q, v, tau, friction, disturbance.

    Args:
        n, n0, b0, b1, KI, G: as `start`.
        MT, MC: the model terms, read by row: ``MT[b]`` (nv,) the nominal RNEA term (or a Python
            law's torque) [N m], ``MC[b]`` (nv, nv) the nominal Coriolis matrix (Eq. 5's C^ s);
            unused by the laws that need none (see `pidrobust.dynamics.forward.NominalTerms`).
    """
    nv = G.shape[2]
    local = n - n0
    ratio = KI[K_RATIO]
    if local % ratio == 0:
        k = local // ratio
        tc = KI[H_TC]
        r_q, r_v, r_a = KI[O_R] + k, KI[O_R] + tc + k, KI[O_R] + 2 * tc + k
        law = KI[K_LAW]
        period = G[PERIOD, 0, 0]
        integrate = KI[K_USES_INTEGRAL] != 0
        limited = KI[K_LIMITED] != 0
        delay = KI[K_DELAY] != 0
        o_refcol = KI[O_REFCOL]
        sq, sv = _measured_slots(KI)
        for b in range(b0, b1):
            rc = KI[o_refcol + b]
            for j in range(nv):
                previous = G[INTEGRAL, b, j]
                if law == LAW_PYTHON:
                    command = MT[b, j]
                    integral = previous
                else:
                    e = G[r_q, rc, j] - G[sq, b, j]
                    de = G[r_v, rc, j] - G[sv, b, j]
                    integral = previous + e * period if integrate else previous
                    if law == LAW_ROBUST_PID:
                        command = (
                            G[L0, b, j] * G[r_a, rc, j] + G[L1, b, j] * de + G[L2, b, j] * e + G[L3, b, j] * integral
                        )
                    elif law == LAW_PID:
                        command = G[L2, b, j] * e + G[L3, b, j] * integral + G[L1, b, j] * de
                    elif law == LAW_PD_GRAVITY:
                        command = G[L2, b, j] * e + G[L1, b, j] * de + MT[b, j]
                    elif law == LAW_COMPUTED_TORQUE:
                        command = MT[b, j]
                    else:  # LAW_PAPER_EQ5: RNEA^(q, v, qdd_r) + C^ s + k s
                        C = MC[b]
                        cs = 0.0
                        for i in range(nv):
                            cs += C[j, i] * G[SREF, b, i]
                        command = MT[b, j] + cs + G[L2, b, j] * G[SREF, b, j]
                    if limited:
                        limit = G[LIMIT, b, j]
                        clipped = min(max(command, -limit), limit)
                        if clipped != command:
                            integral = previous
                            command = clipped
                G[INTEGRAL, b, j] = integral
                if delay:
                    G[TAU, b, j] = command if n == 0 else G[HELD, b, j]
                    G[HELD, b, j] = command
                else:
                    G[TAU, b, j] = command
    fkind = KI[K_FRICTION]
    sticking = KI[K_STICKING] != STICK_NONE
    log_every = KI[K_LOG_EVERY]
    logging = n % log_every == 0
    samples = KI[H_SAMPLES]
    i_log = KI[O_LOG] + n // log_every
    d_row = KI[O_DIST] + local
    o_distcol = KI[O_DISTCOL]
    for b in range(b0, b1):
        dc = KI[o_distcol + b]  # the column of the row's disturbance (rows on one disturbance share it)
        for j in range(nv):
            if sticking:
                f, G[FSTICK, b, j] = _friction_parts(fkind, G, b, j)
            else:
                f = _friction_torque(fkind, G, b, j)
            d = G[d_row, dc, j]  # (G[FRICTION] is the loop's, for a user's model: the log keeps f)
            G[TOTAL, b, j] = G[TAU, b, j] - f - d
            if logging:
                G[i_log + LOG_Q * samples, b, j] = G[Q, b, j]
                G[i_log + LOG_V * samples, b, j] = G[V, b, j]
                G[i_log + LOG_TAU * samples, b, j] = G[TAU, b, j]
                G[i_log + LOG_FRICTION * samples, b, j] = f
                G[i_log + LOG_DISTURBANCE * samples, b, j] = d


@njit(cache=True, error_model="numpy")
def step(n, n0, b0, b1, KI, G, MS, HS):
    """`start` then `finish` of rows b0 .. b1 - 1: one compiled call per physics step (and plant
    group) for laws that need no Pinocchio term in between. Returns the number of rows that
    diverged at step n."""
    newly = start(n, n0, b0, b1, KI, G, MS, HS, True)
    finish(n, n0, b0, b1, KI, G, G[MODEL], MS)  # the laws of this fused call read no model term
    return newly


# -- the workspace's int array KI: the settings K_*, then sizes and row offsets into G, then the rows'
# alive flags, the steps they died at, and the columns of R and DIST that hold their reference and
# disturbance (rows sharing one share its column: each shared signal is written and read once)
H_TC, H_TCN, H_SAMPLES, O_R, O_NZ, O_DIST, O_LOG, O_MINV, O_ALIVE, O_REFCOL, O_DISTCOL = range(N_INT, N_INT + 11)
N_HEADER = N_INT + 11


class Workspace:
    """A run's arrays: ``G`` (float64, (rows, B, nv): state, parameters, settings, then the chunk's
    references, noise and disturbances and the log) and ``KI`` (int64: settings, sizes, offsets,
    then alive, died, reference column and disturbance column per row); see the module notes.

    Views for the Python side: ``S`` = ``P`` = the state, parameter and settings rows (index them
    with the slot constants: ``S[Q]``, ``P[LIMIT]``), ``R`` (3, tc, B, nv: column ``ref_col[b]``
    holds row b's reference), ``NZ`` (2, tcn, B, nv), ``DIST`` (t, B, nv: column ``dist_col[b]``
    holds row b's disturbance), ``LOG`` (5, samples, B, nv), ``MINV`` (nv, B, nv: ``MINV[i, b, j]`` =
    ``(M(q_b)^-1)_ij`` for the sticking rule), ``K`` (the integer settings), ``alive``, ``died``,
    ``ref_col``, ``dist_col`` (B,) (the columns start at 0: every row on the first).
    Only the state, parameters, settings and noise start at zero; the chunk's references and
    disturbances are written before they are read, and the log as the run goes.

    Args:
        B, nv: rows and joints; tc, t: control samples and physics steps per chunk; samples: log
        length; measuring: the run has measurement noise (else NZ holds one sample, never read).
    """

    def __init__(self, B: int, nv: int, tc: int, t: int, samples: int, measuring: bool = True):
        tcn = tc if measuring else 1
        o_r = N_FIXED
        o_nz = o_r + 3 * tc
        o_dist = o_nz + 2 * tcn
        o_log = o_dist + t
        o_minv = o_log + 5 * samples
        rows = o_minv + nv
        self.G = memory.POOL.empty((rows, B, nv))  # a finished run's memory when one fits
        self.G[:N_FIXED] = 0.0  # state, parameters, settings
        self.G[o_nz:o_dist] = 0.0  # noise
        self.G[o_minv:] = 0.0  # M^-1 of the sticking rule
        self.KI = np.zeros(N_HEADER + 4 * B, dtype=np.int64)
        self.KI[[H_TC, H_TCN, H_SAMPLES, O_R, O_NZ, O_DIST, O_LOG, O_MINV, O_ALIVE, O_REFCOL, O_DISTCOL]] = (
            tc,
            tcn,
            samples,
            o_r,
            o_nz,
            o_dist,
            o_log,
            o_minv,
            N_HEADER,
            N_HEADER + 2 * B,
            N_HEADER + 3 * B,
        )
        self.S = self.P = self.G[:N_FIXED]
        self.R = self.G[o_r:o_nz].reshape(3, tc, B, nv)
        self.NZ = self.G[o_nz:o_dist].reshape(2, tcn, B, nv)
        self.DIST = self.G[o_dist:o_log]
        self.LOG = self.G[o_log:o_minv].reshape(5, samples, B, nv)
        self.MINV = self.G[o_minv:]
        self.K = self.KI[:N_INT]
        self.alive = self.KI[N_HEADER : N_HEADER + B]
        self.died = self.KI[N_HEADER + B : N_HEADER + 2 * B]
        self.ref_col = self.KI[N_HEADER + 2 * B : N_HEADER + 3 * B]
        self.dist_col = self.KI[N_HEADER + 3 * B :]
        self.alive[:] = 1
        self.died[:] = -1

    def set_settings(self, dt: float, period: float, q_resolution: float, v_resolution: float) -> None:
        """The float settings: physics step and control period [s], encoder and velocity resolution."""
        for slot, value in zip((DT, PERIOD, QRES, VRES), (dt, period, q_resolution, v_resolution), strict=True):
            self.G[slot] = value

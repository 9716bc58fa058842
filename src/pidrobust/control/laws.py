"""Joint-space tracking controllers.

Every controller follows one protocol: ``reset(shape, period, torque_limit)`` clears its
internal state before a run; ``__call__(t, q, v, q_ref, v_ref, a_ref) -> tau`` returns the joint
torque [N m]. Arrays have a trailing joint axis, shape (..., nv); the tracking error is
``e = q_ref - q``, ``de = v_ref - v``, and the integral ``I = sum(e) * period`` (rectangle rule,
including the current sample). Gains are scalars or shape (nv,).

With a ``torque_limit`` the torque is clipped to [-limit, limit] and the integral is frozen on
the saturated joints (conditional-integration anti-windup).

Names (``CONTROLLERS``; each law's facts are its record, `pidrobust.control.records.Law`, at the
end of this module):
- ``robust-pid``: the paper's decentralized robust H-infinity PID, Eq. 8 (no robot model).
- ``computed-torque``: the classical computed torque ``M^(q)(a_ref + Kv de + Kp e) + n^(q, v)``.
- ``paper-eq5``: the paper's Eq. 5 with u = 0, the law its tables call "computed torque law":
  ``M^ qdd_r + C^(q, v) qd_r + G^`` with ``qd_r = v_ref + kv e + kp I`` (a passivity-based law).
- ``nonlinear-hinf``: Eq. 5 + Eq. 7, the nonlinear H-infinity law with the full nominal model:
  paper-eq5 plus ``k s``, ``s = de + kv e + kp I``, ``k = 1/gamma^2``.
- ``pid``: independent joint PID; ``pd-gravity``: PD plus the nominal gravity.
- ``ros2-pid``: ros2_controllers' ``pid_controller`` as a ROS 2 release computes it
  (`ROS2PID`: its integral convention, anti-windup, clamps and feed-forward); what
  ``pidrobust export`` writes, as it will run. It runs through the generic (Python) path.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from pidrobust._checks import as_list, check_joint_count, flag, joint_vector, not_numbers, per_joint
from pidrobust.control.gains import DEFAULT_GAMMA as GAMMA
from pidrobust.control.gains import DEFAULT_KP as KP
from pidrobust.control.gains import DEFAULT_KV as KV
from pidrobust.control.records import CONTROLLERS, LAWS, Gain, Law, register_law
from pidrobust.exceptions import DimensionError, ParameterError


class Controller:
    """Base class: integral state handling, torque limits, validation and description."""

    name = "controller"
    uses_integral = True
    #: True when damping_matrix(q) does not depend on q (decentralized laws)
    constant_damping = False

    def __init__(self):
        self._integral = None
        self._period = None
        self._limit = None

    # -- protocol ----------------------------------------------------------------
    def reset(self, shape: tuple[int, ...], period: float, torque_limit=None) -> None:
        """Clear the state for a run of joint-array ``shape`` (..., nv) at control ``period`` [s]."""
        self.check_joints(shape[-1])
        self._integral = np.zeros(shape)
        self._period = float(period)
        self._limit = None if torque_limit is None else np.asarray(torque_limit, dtype=float)

    def __call__(self, t, q, v, q_ref, v_ref, a_ref) -> np.ndarray:
        """The torque [N m] at time t [s], advancing the integral this object keeps (`reset`)."""
        tau, self._integral = self.command(t, q, v, q_ref, v_ref, a_ref, self._integral)
        return tau

    def command(self, t, q, v, q_ref, v_ref, a_ref, integral):
        """``(tau [N m], the new integral [rad s])`` from the integral so far: the law without state
        of its own (the simulator keeps the integral in the run's State, as for the built-in laws).
        Saturated joints (the torque limit of `reset`) keep their previous integral. A non-finite
        torque (inf, nan) is the law's error, not a saturation: it is returned as it is, never
        clipped to the limit, for the caller to refuse (the simulator ends the run there, naming the
        law, the time and the step)."""
        e = q_ref - q
        de = v_ref - v
        previous = integral
        integral = previous + e * self._period if self.uses_integral else previous
        tau = self.torque(q, v, e, de, integral, q_ref, v_ref, a_ref)
        tau = _checked_torque(self, tau, np.shape(q))
        if self._limit is not None:
            clipped = np.clip(tau, -self._limit, self._limit)
            saturated = clipped != tau
            if np.any(saturated):
                saturated &= np.isfinite(tau)  # inf would clip to the limit, nan compares unequal
                integral = np.where(saturated, previous, integral)
                tau = np.where(saturated, clipped, tau)
        return tau, integral

    # -- to implement ------------------------------------------------------------
    def torque(self, q, v, e, de, integral, q_ref, v_ref, a_ref) -> np.ndarray:
        raise NotImplementedError

    def linear_feedback(self, q) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The linear feedback about the reference at configuration q: ``(P, Ki, D)``, each (nv, nv),
        such that the error-dependent torque is ``P e + Ki I + D de`` [N m] (velocity-product terms
        of the model-based laws, small near the reference, are left out)."""
        raise NotImplementedError

    def damping_matrix(self, q) -> np.ndarray:
        """The velocity-feedback gain D(q) [N m s/rad], shape (nv, nv): tau contains -D v.

        The simulator's stability check uses it: with a control period h the loop is stable
        only while ``h * lambda_max(M(q)^-1 D(q)) < 2``."""
        return self.linear_feedback(q)[2]

    def damping_matrices(self, q: np.ndarray, nominal_mass: np.ndarray | None = None) -> np.ndarray:
        """D(q) [N m s/rad] at configurations q (S, nq), shape (S, nv, nv) (see `damping_matrix`).

        Args:
            nominal_mass: a model-based law's nominal M(q) there (S, nv, nv) [kg m^2], when the
                caller already has it (the simulator caches it); ignored by the other laws.
        """
        return np.stack([self.damping_matrix(x) for x in q])

    def gains(self) -> dict:
        """The gains, JSON-friendly."""
        return {}

    def kernel_parameters(self) -> tuple[str, dict] | None:
        """``(kind, {name: value})`` for the compiled step, from the law's record
        (`pidrobust.control.records.Law`: its kernel kind and slot names, each an attribute of the
        law; packing refuses a missing or extra name), or None: a law the kernel does not run (a
        user's class, or a subclass of a built-in one) takes the generic Python path."""
        law = LAWS.get(self.name)
        if law is None or law.kernel is None or type(self) is not law.cls:
            return None
        return (law.kernel, {slot: getattr(self, slot) for slot in law.slots if slot is not None})

    def check_joints(self, nv: int) -> None:
        """Raise DimensionError when a gain does not fit ``nv`` joints."""
        for key, value in self.gains().items():
            check_joint_count(np.asarray(value), nv, f"{self.name} gain {key}")

    def describe(self) -> dict:
        return {"type": self.name, **self.gains()}

    @property
    def integral(self) -> np.ndarray | None:
        """The current integral of the error [rad s], shape (..., nv)."""
        return self._integral


def _checked_torque(law: Controller, tau, shape: tuple) -> np.ndarray:
    """``tau`` as a float array of ``shape`` (..., nv) [N m], or an error naming the law and the shapes."""
    try:
        if tau is None:  # np.asarray(None, float) is nan: a forgotten return, not a torque
            raise TypeError
        arr = np.asarray(tau, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(
            f"{type(law).__name__}.torque() must return joint torques [N m] (numbers), got {tau!r:.60}"
        ) from None
    try:
        broadcast = np.broadcast_shapes(arr.shape, shape)
    except ValueError:
        broadcast = None
    if broadcast != tuple(shape):
        raise DimensionError(
            f"{type(law).__name__}.torque() returned shape {arr.shape}; it must return one torque per joint, "
            f"shape {tuple(shape)} like q"
        )
    return arr


def _diag(x, nv: int) -> np.ndarray:
    return np.diag(joint_vector(x, nv))


class RobustPID(Controller):
    """The paper's decentralized robust H-infinity PID (Eq. 8); it uses no robot model.

    ``tau = m_hat a_ref + Kd de + Kp e + Ki I`` with ``k = 1/gamma^2``, ``Kd = kv m_hat + k``,
    ``Kp = kp m_hat + kv k``, ``Ki = kp k``.

    Args:
        kp [1/s^2], kv [1/s]: the reference-error design gains, ``kv^2 > 2 kp``.
        gamma: the L2-gain design parameter (> 0).
        m_hat: nominal inertias [kg m^2] (> 0), default 1 (the paper's M^ = I).
    """

    name = "robust-pid"
    constant_damping = True

    def __init__(self, kp=KP, kv=KV, gamma=GAMMA, m_hat=1.0):
        super().__init__()
        self.kp = per_joint(kp, "kp", positive=True)
        self.kv = per_joint(kv, "kv", positive=True)
        self.gamma = per_joint(gamma, "gamma", positive=True)
        self.m_hat = per_joint(m_hat, "m_hat", positive=True)
        _check_reference_error_gains(self.kp, self.kv)
        with np.errstate(over="ignore", divide="ignore"):  # a gain beyond a float: refused below, by name
            self.k = 1.0 / self.gamma**2
            self.Kd = self.kv * self.m_hat + self.k
            self.Kp = self.kp * self.m_hat + self.kv * self.k
            self.Ki = self.kp * self.k
        _finite_gains(self, "kp, kv, gamma, m_hat", Kd=self.Kd, Kp=self.Kp, Ki=self.Ki)

    def torque(self, q, v, e, de, integral, q_ref, v_ref, a_ref):
        return self.m_hat * a_ref + self.Kd * de + self.Kp * e + self.Ki * integral

    def linear_feedback(self, q):
        nv = q.shape[-1]
        return _diag(self.Kp, nv), _diag(self.Ki, nv), _diag(self.Kd, nv)

    def gains(self):
        return {
            "kp": as_list(self.kp),
            "kv": as_list(self.kv),
            "gamma": as_list(self.gamma),
            "m_hat": as_list(self.m_hat),
            "Kp": as_list(self.Kp),
            "Ki": as_list(self.Ki),
            "Kd": as_list(self.Kd),
        }


def _finite_gains(law: Controller, given: str, **derived) -> None:
    """Refuse gains worked out from the given ones (``given``: their names) that no float holds."""
    bad = [f"{name} = {as_list(value)}" for name, value in derived.items() if not np.all(np.isfinite(value))]
    if bad:
        raise ParameterError(
            f"{law.name}: the gains {given} give {', '.join(bad)}, beyond what a float holds; "
            "use gains within a few orders of magnitude of the paper's (kp 100, kv 20, gamma 0.0275, m_hat 1)"
        )


def _check_reference_error_gains(kp, kv) -> None:
    with np.errstate(over="ignore"):  # kv^2 or 2 kp beyond a float is inf (kv^2 = inf still > 2 kp)
        kv2, kp2 = kv**2, 2 * kp
    if np.any(kv2 <= kp2):
        raise ParameterError(
            f"the paper's condition kv^2 > 2 kp fails: kv = {as_list(kv)}, kp = {as_list(kp)} "
            f"(kv^2 = {as_list(kv2)}, 2 kp = {as_list(kp2)}); raise kv or lower kp"
        )


class _ModelBased(Controller):
    """A controller that holds a nominal ``Robot`` (never the plant object itself)."""

    def __init__(self, nominal):
        super().__init__()
        self.nominal = nominal

    def check_joints(self, nv):
        if self.nominal.nv != nv:
            from pidrobust.exceptions import DimensionError

            raise DimensionError(f"{self.name}: nominal model has nv = {self.nominal.nv}, the plant has nv = {nv}")
        super().check_joints(nv)

    def reset(self, shape, period, torque_limit=None):
        super().reset(shape, period, torque_limit)
        rows = shape[0] if len(shape) > 1 else 1
        nominals = getattr(self, "nominals", None) or [self.nominal] * rows
        self._row_models = [(r.model, r.data) for r in nominals]  # one (model, data) per batch row

    def _rows(self, fn, *arrays):
        """Apply ``fn(model, data, *row)`` (one Pinocchio call per state) to (nv,) arrays, or row by row
        to (batch, nv) arrays; a batch built by stacking controllers may hold one nominal per row."""
        if arrays[0].ndim == 1:
            return fn(self.nominal.model, self.nominal.data, *arrays)
        models = getattr(self, "_row_models", None) or [(self.nominal.model, self.nominal.data)] * arrays[0].shape[0]
        if len(models) == 1:
            return fn(*models[0], *(a[0] for a in arrays))[None, :]
        return np.stack([fn(model, data, *row) for (model, data), *row in zip(models, *arrays, strict=True)])

    def describe(self):
        return {**super().describe(), "nominal": self.nominal.name}

    def damping_matrices(self, q, nominal_mass=None):
        M = np.stack([self.nominal.mass_matrix(x) for x in q]) if nominal_mass is None else nominal_mass
        return self.damping_from_mass(M)

    def damping_from_mass(self, M: np.ndarray) -> np.ndarray:
        """D [N m s/rad] from the nominal mass matrices M (..., nv, nv) [kg m^2]."""
        raise NotImplementedError


class ComputedTorque(_ModelBased):
    """Classical computed torque: ``tau = M^(q) (a_ref + Kv de + Kp e) + C^(q, v) v + G^(q)``
    (one RNEA call on the nominal model).

    Args:
        nominal: the controller's model (a ``Robot``).
        kp [1/s^2], kv [1/s]: gains, > 0.
    """

    name = "computed-torque"
    uses_integral = False

    def __init__(self, nominal, kp=KP, kv=KV):
        super().__init__(nominal)
        self.kp = per_joint(kp, "kp", positive=True)
        self.kv = per_joint(kv, "kv", positive=True)

    def torque(self, q, v, e, de, integral, q_ref, v_ref, a_ref):
        acc = a_ref + self.kv * de + self.kp * e
        return self._rows(pin.rnea, q, v, acc)

    def linear_feedback(self, q):
        M, nv = self.nominal.mass_matrix(q), q.shape[-1]
        return M @ _diag(self.kp, nv), np.zeros((nv, nv)), self.damping_from_mass(M)

    def damping_from_mass(self, M):
        return M * np.broadcast_to(self.kv, M.shape[-1:])  # M^ Kv (columns scaled)

    def gains(self):
        return {"kp": as_list(self.kp), "kv": as_list(self.kv)}


def reference_torque(model, data, q, v, s, qdd_r) -> np.ndarray:
    """Eq. 5's model term ``M(q) qdd_r + C(q, v) qd_r + G(q)`` [N m], shape (nv,), with ``qd_r = v + s``.

    RNEA gives ``M qdd_r + C(q, v) v + G``; ``C(q, v) (qd_r - v) = C(q, v) s`` completes it.
    """
    return pin.rnea(model, data, q, v, qdd_r) + pin.computeCoriolisMatrix(model, data, q, v) @ s


class ReferenceErrorLaw(_ModelBased):
    """The paper's Eq. 5 (u = 0, ``paper-eq5``) or Eq. 5 + Eq. 7 (``nonlinear-hinf``, gamma given).

    ``tau = M^(q) qdd_r + C^(q, v) qd_r + G^(q) + k s`` with ``qd_r = v_ref + kv e + kp I``,
    ``qdd_r = a_ref + kv de + kp e``, ``s = de + kv e + kp I`` and ``k = 1/gamma^2`` (0 without gamma).

    Args:
        nominal: the controller's model; kp, kv: design gains (kv^2 > 2 kp); gamma: None for
        Eq. 5 alone, else the L2-gain parameter (> 0).
    """

    def __init__(self, nominal, kp=KP, kv=KV, gamma=None):
        super().__init__(nominal)
        self.kp = per_joint(kp, "kp", positive=True)
        self.kv = per_joint(kv, "kv", positive=True)
        _check_reference_error_gains(self.kp, self.kv)
        self.gamma = None if gamma is None else per_joint(gamma, "gamma", positive=True)
        self.k = 0.0 if gamma is None else 1.0 / self.gamma**2
        self.name = "paper-eq5" if gamma is None else "nonlinear-hinf"

    def torque(self, q, v, e, de, integral, q_ref, v_ref, a_ref):
        s = de + self.kv * e + self.kp * integral  # the reference error; qd_r = v + s
        qdd_r = a_ref + self.kv * de + self.kp * e

        tau = self._rows(reference_torque, q, v, s, qdd_r)
        return tau if self.gamma is None else tau + self.k * s

    def linear_feedback(self, q):
        M, nv = self.nominal.mass_matrix(q), q.shape[-1]
        kp, kv, k = _diag(self.kp, nv), _diag(self.kv, nv), _diag(self.k, nv)
        return M @ kp + k @ kv, k @ kp, self.damping_from_mass(M)

    def damping_from_mass(self, M):
        nv = M.shape[-1]
        return M * np.broadcast_to(self.kv, (nv,)) + _diag(self.k, nv)  # M^ Kv + k

    def gains(self):
        out = {"kp": as_list(self.kp), "kv": as_list(self.kv)}
        if self.gamma is not None:
            out["gamma"] = as_list(self.gamma)
        return out


class PID(Controller):
    """Independent joint PID: ``tau = Kp e + Ki I + Kd de``; gains [N m/rad], [N m/(rad s)], [N m s/rad]."""

    name = "pid"
    constant_damping = True

    def __init__(self, Kp=2000.0, Ki=1000.0, Kd=100.0):
        super().__init__()
        self.Kp = per_joint(Kp, "Kp", nonnegative=True)
        self.Ki = per_joint(Ki, "Ki", nonnegative=True)
        self.Kd = per_joint(Kd, "Kd", nonnegative=True)

    def torque(self, q, v, e, de, integral, q_ref, v_ref, a_ref):
        return self.Kp * e + self.Ki * integral + self.Kd * de

    def linear_feedback(self, q):
        nv = q.shape[-1]
        return _diag(self.Kp, nv), _diag(self.Ki, nv), _diag(self.Kd, nv)

    def gains(self):
        return {"Kp": as_list(self.Kp), "Ki": as_list(self.Ki), "Kd": as_list(self.Kd)}


class PDGravity(_ModelBased):
    """PD plus nominal gravity compensation: ``tau = Kp e + Kd de + G^(q)``."""

    name = "pd-gravity"
    uses_integral = False
    constant_damping = True

    def __init__(self, nominal, Kp=2000.0, Kd=100.0):
        super().__init__(nominal)
        self.Kp = per_joint(Kp, "Kp", nonnegative=True)
        self.Kd = per_joint(Kd, "Kd", nonnegative=True)

    def torque(self, q, v, e, de, integral, q_ref, v_ref, a_ref):
        g = self._rows(pin.computeGeneralizedGravity, q)
        return self.Kp * e + self.Kd * de + g

    def linear_feedback(self, q):
        nv = q.shape[-1]
        return _diag(self.Kp, nv), np.zeros((nv, nv)), _diag(self.Kd, nv)

    def gains(self):
        return {"Kp": as_list(self.Kp), "Kd": as_list(self.Kd)}


#: ROS 2 releases whose ``pid_controller`` (ros2_controllers) and PID (control_toolbox) the
#: ``ros2-pid`` law reproduces: ``humble`` (control_toolbox 3.7), ``jazzy`` (4.x, >= 4.5),
#: ``kilted`` (5.x) and ``rolling`` (upstream master, 6.x).
ROS_DISTROS: tuple[str, ...] = ("humble", "jazzy", "kilted", "rolling")

#: Release -> the anti-windup strategies its control_toolbox accepts (Humble: none, a boolean ``antiwindup``).
ANTIWINDUP_STRATEGIES: dict[str, tuple[str, ...]] = {
    "humble": (),
    "jazzy": ("back_calculation", "conditional_integration", "legacy", "none"),
    "kilted": ("back_calculation", "conditional_integration", "none"),
    "rolling": ("back_calculation", "conditional_integration", "none"),
}

_EPS = float(np.finfo(float).eps)  # control_toolbox's is_zero() tolerance


def release_strategy(distro: str, strategy: str | None = None) -> str | None:
    """The anti-windup strategy that ``distro``'s pid_controller runs for the setting ``strategy``:
    None on Humble (which has none; its boolean ``antiwindup`` instead), else the strategy, by
    default ``conditional_integration`` (what ``pidrobust export`` writes). The one check of a
    release and its strategy (the law, the export, the spec grammar).

    Raises:
        ParameterError: an unknown release (the valid ones listed), a strategy on Humble, or one the
            release does not have (its own listed)."""
    if distro not in ROS_DISTROS:
        raise ParameterError(f"unknown ROS 2 distribution {distro!r}; valid: {', '.join(ROS_DISTROS)}")
    strategies = ANTIWINDUP_STRATEGIES[distro]
    if not strategies:
        if strategy is not None:
            raise ParameterError(
                f"antiwindup_strategy: {distro}'s pid_controller has none (control_toolbox 3.7 takes the boolean "
                "antiwindup)"
            )
        return None
    strategy = "conditional_integration" if strategy is None else strategy
    if strategy not in strategies:
        raise ParameterError(f"antiwindup_strategy {strategy!r} is not one of {distro}'s: {', '.join(strategies)}")
    return strategy


class ROS2PID(Controller):
    """ros2_controllers' ``pid_controller`` as a ROS 2 release computes it, one PID per joint.

    With ``reference_and_state_interfaces: [position, velocity]`` and ``command_interface: effort``
    the controller sends, per joint at each update, ``tau = ff + pid(e, de)`` [N m] with
    ``e = q_ref - q`` [rad] and the derivative on the velocity error ``de = v_ref - v`` [rad/s];
    ``ff = feedforward_gain * v_ref`` (the velocity reference, ``values_dot``), added outside the
    PID's clamp, and only when feed-forward is on: Humble's ``~/set_feedforward_control`` service,
    Jazzy's ``enable_feedforward`` (both: ``feedforward``), always from Kilted on. ``pid`` is
    control_toolbox's ``Pid::compute_command``:

    - ``humble`` (3.7): ``I += dt e`` first (the current error included), ``i_term = i I``; with
      ``antiwindup`` ``I`` is clamped to ``[-i_clamp, i_clamp] / i``, without it ``i_term`` is; no
      output clamp (``u_clamp`` must stay inf: the hardware must limit the effort);
    - ``jazzy`` and later: ``i_term`` sums ``dt i e`` [N m]; with the strategies ``none``,
      ``conditional_integration`` and ``back_calculation`` the command uses the i_term of the
      errors up to the previous update, then the output is clamped to ``+-u_clamp`` and
      i_term updated: ``none`` always, ``conditional_integration`` unless the output is clamped
      *and* ``e`` has the sign of the unclamped command (the error pushes further into
      saturation), ``back_calculation`` adds ``dt (i e + (cmd - cmd_unsat) / T)`` (``T =
      tracking_time_constant``; 0 means ``sqrt(d / i)``, or ``p / i`` when d = 0); Jazzy's
      ``legacy`` integrates first, clamping i_term (``antiwindup``) or only its contribution;
      errors within ``error_deadband`` are not integrated; i_term is clamped to ``+-i_clamp``
      after every update.

    After the law, the scenario's ``torque_limit`` (the actuator) clips what reaches the plant,
    without the PID knowing: that is how an unclamped Humble controller meets its hardware.
    CHOICE: symmetric clamps (``u_clamp_max = u_clamp``, ``u_clamp_min = -u_clamp``; the same for
    i_clamp); the defaults are what ``pidrobust export`` writes (clamps inf, Jazzy and later
    ``conditional_integration``, Humble ``antiwindup: true``), not the releases' own defaults
    (Humble's i_clamp of 0 switches the integral off; Jazzy's strategy is ``legacy``, Kilted's ``none``).

    Runs through the simulator's generic (Python, slower) path, statelessly: its integral is the
    run's (``Scenario.integral0`` starts it), so one Scenario runs on several threads at once.

    Args:
        Kp [N m/rad], Ki [N m/(rad s)], Kd [N m s/rad]: ``p``, ``i``, ``d``, >= 0.
        distro: one of `ROS_DISTROS`.
        u_clamp: the output clamp [N m] > 0 (inf: none); Humble has none.
        i_clamp: the integral clamp [N m] >= 0 (inf: none).
        antiwindup_strategy: one of `ANTIWINDUP_STRATEGIES` of the release (Jazzy on).
        antiwindup: the boolean of Humble and of Jazzy's ``legacy`` strategy.
        feedforward_gain [N m s/rad]: multiplies v_ref; feedforward: switched on (Humble, Jazzy).
        tracking_time_constant [s] >= 0, error_deadband [rad] >= 0 (Jazzy on; default 1e-16,
            pid_controller's); angle_wraparound: the error is wrapped into [-pi, pi).
    """

    name = "ros2-pid"
    constant_damping = True

    def __init__(
        self,
        Kp=2000.0,
        Ki=1000.0,
        Kd=100.0,
        *,
        distro: str = "jazzy",
        u_clamp=np.inf,
        i_clamp=np.inf,
        antiwindup_strategy: str | None = None,
        antiwindup: bool | None = None,
        feedforward_gain=0.0,
        feedforward: bool = False,
        tracking_time_constant=0.0,
        error_deadband=1e-16,
        angle_wraparound: bool = False,
    ):
        super().__init__()
        strategy = release_strategy(distro, antiwindup_strategy)
        self.distro = distro
        self.Kp = per_joint(Kp, "Kp (p)", nonnegative=True)
        self.Ki = per_joint(Ki, "Ki (i)", nonnegative=True)
        self.Kd = per_joint(Kd, "Kd (d)", nonnegative=True)
        self.u_clamp = _clamp(u_clamp, "u_clamp", positive=True)
        self.i_clamp = _clamp(i_clamp, "i_clamp", positive=False)
        if strategy is None:  # Humble
            if np.any(np.isfinite(self.u_clamp)):
                raise ParameterError(
                    "Humble's control_toolbox (3.7) has no output clamp (u_clamp_max / u_clamp_min): leave u_clamp "
                    "inf and limit the effort in the hardware (the scenario's torque_limit)"
                )
            self.antiwindup = True if antiwindup is None else flag(antiwindup, "antiwindup")
            self.antiwindup_strategy = None
        else:
            self.antiwindup_strategy = strategy
            self.antiwindup = flag(antiwindup, "antiwindup") if antiwindup is not None else False
            if antiwindup is not None and strategy != "legacy":
                raise ParameterError(
                    f"antiwindup (a boolean) belongs to Humble and Jazzy's 'legacy' strategy, not {strategy!r}"
                )
        self.feedforward_gain = per_joint(feedforward_gain, "feedforward_gain")
        self.feedforward = flag(feedforward, "feedforward") or distro in ("kilted", "rolling")
        T = per_joint(tracking_time_constant, "tracking_time_constant [s]", nonnegative=True)
        with np.errstate(over="ignore"):  # a ratio beyond a float: inf, no back-calculation at that joint
            default_T = np.where(
                np.abs(self.Kd) > _EPS,
                np.sqrt(np.divide(self.Kd, self.Ki, out=np.ones_like(self.Kd * self.Ki), where=self.Ki != 0)),
                np.divide(self.Kp, self.Ki, out=np.ones_like(self.Kp * self.Ki), where=self.Ki != 0),
            )
        self.tracking_time_constant = np.where((np.abs(T) <= _EPS) & (np.abs(self.Ki) > _EPS), default_T, T)
        self.error_deadband = per_joint(error_deadband, "error_deadband [rad]", nonnegative=True)
        self.angle_wraparound = flag(angle_wraparound, "angle_wraparound")

    def command(self, t, q, v, q_ref, v_ref, a_ref, integral):
        """``(tau [N m], the new integral [rad s])``: one update of pid_controller (see the class notes).

        The state is the run's integral of the error [rad s] (the simulator's State): Humble's
        ``I`` itself; from Jazzy on control_toolbox keeps ``i_term = i I`` [N m], formed from it
        and returned as ``i_term / i`` (unchanged where i = 0)."""
        dt = self._period
        e = q_ref - q
        if self.angle_wraparound:  # angles::shortest_angular_distance(q, q_ref)
            e = np.mod(e + np.pi, 2 * np.pi) - np.pi
        de = v_ref - v
        p, i, d = self.Kp, self.Ki, self.Kd
        ic = self.i_clamp
        if self.distro == "humble":
            integral = integral + dt * e
            if self.antiwindup:  # the integral itself is held within +-i_clamp / i (where i != 0)
                bound = np.where(i != 0, ic / np.where(i != 0, i, 1.0), np.inf)
                integral = np.clip(integral, -bound, bound)
                i_term = i * integral
            else:
                i_term = np.clip(i * integral, -ic, ic)
            command = p * e + i_term + d * de
        else:
            i_term, command = self._compute(e, de, dt, p, i, d, ic, i * integral)
            integral = np.where(i != 0, i_term / np.where(i != 0, i, 1.0), integral)
        if self.feedforward:
            command = self.feedforward_gain * v_ref + command
        if self._limit is not None:  # the actuator: the PID does not see it
            command = np.clip(command, -self._limit, self._limit)
        return command, integral

    def _compute(self, e, de, dt, p, i, d, ic, it):
        """control_toolbox's compute_command from Jazzy (4.5) on: ``(the new i_term, the command)`` [N m]."""
        active = ~(np.abs(e) <= self.error_deadband)  # outside the error deadband: integrate
        strategy = self.antiwindup_strategy
        p_term, d_term = p * e, d * de
        if strategy == "legacy":
            if self.antiwindup:
                it = np.where(active, np.clip(it + i * dt * e, -ic, ic), it)
                unsat = p_term + it + d_term
            else:
                it = np.where(active, it + i * dt * e, it)
                unsat = p_term + np.clip(it, -ic, ic) + d_term
        else:
            unsat = p_term + it + d_term
        u = self.u_clamp
        command = np.clip(unsat, -u, u) if np.any(np.isfinite(u)) else unsat
        if strategy == "back_calculation":
            with np.errstate(divide="ignore", invalid="ignore"):  # T = 0 only where i = 0, which is not integrated
                step = dt * (i * e + 1 / self.tracking_time_constant * (command - unsat))
            it = np.where(active & (np.abs(i) > _EPS), it + step, it)
        elif strategy == "conditional_integration":
            frozen = ~(np.abs(unsat - command) <= _EPS) & (e * unsat > 0)
            it = np.where(active & ~frozen, it + dt * i * e, it)
        elif strategy == "none":
            it = np.where(active, it + dt * i * e, it)
        return np.clip(it, -ic, ic), command

    def linear_feedback(self, q):
        nv = q.shape[-1]
        return _diag(self.Kp, nv), _diag(self.Ki, nv), _diag(self.Kd, nv)

    def gains(self):
        return {"Kp": as_list(self.Kp), "Ki": as_list(self.Ki), "Kd": as_list(self.Kd)}

    def describe(self):
        settings = {
            "distro": self.distro,
            "u_clamp": _inf_list(self.u_clamp),
            "i_clamp": _inf_list(self.i_clamp),
            "antiwindup_strategy": self.antiwindup_strategy,
            "antiwindup": self.antiwindup,
            "feedforward_gain": as_list(self.feedforward_gain),
            "feedforward": self.feedforward,
        }
        return {**super().describe(), **settings}


def _clamp(value, name: str, *, positive: bool) -> np.ndarray:
    """A clamp [N m] per joint: > 0 (``positive``) or >= 0, inf allowed (no clamp)."""
    try:
        arr = None if not_numbers(value) else np.array(value, dtype=float)
    except (TypeError, ValueError):
        arr = None
    if arr is None:
        raise ParameterError(f"{name} must be a number or an array of numbers [N m], got {value!r:.80}")
    if arr.ndim > 2 or np.any(np.isnan(arr)) or np.any(arr <= 0 if positive else arr < 0):
        raise ParameterError(f"{name} must be {'> 0' if positive else '>= 0'} [N m] (inf: none), got {arr.tolist()}")
    return arr


def _inf_list(x) -> list | float | None:
    """A clamp as JSON: inf becomes None."""
    arr = np.asarray(x, dtype=float)
    if arr.ndim == 0:
        return float(arr) if np.isfinite(arr) else None
    return [float(v) if np.isfinite(v) else None for v in arr.ravel()]


# ------------------------------------------------------------------ the built-in laws' records
#: Units of the gains (`pidrobust.control.records.Law.gains`).
#: The paper's symbols are kept (Eq. 5's kp, kv; Eq. 8's Kp, Ki, Kd): kp and Kp differ by case only, so
#: the command line spells the PID's --pid-kp and a gain given to the wrong law is refused naming both.
_REFERENCE_ERROR_GAINS = {
    "kp": Gain("1/s^2", what="reference-error gain"),
    "kv": Gain("1/s", what="reference-error gain"),
}
_GAMMA = {"gamma": Gain("1 (L2-gain parameter; k = 1/gamma^2 in N m s/rad)", what="L2-gain parameter")}
_JOINT_GAINS = {
    "Kp": Gain("N m/rad", "nonnegative", "PID proportional gain"),
    "Ki": Gain("N m/(rad s)", "nonnegative", "PID integral gain"),
    "Kd": Gain("N m s/rad", "nonnegative", "PID derivative gain"),
}
_MODEL_TERMS_NOT_EXPRESSED = (
    "the model terms M^(q) a_ref and n^(q, v) = C^(q, v) v + G^(q) of the nominal model",
    "the coupling and configuration dependence of M^(q): p, i, d are the diagonal of the linear feedback "
    "at the home configuration",
)


def _eq5(name: str, build, more_gains: dict, softer: str) -> Law:
    """The record of a law of Eq. 5's kernel kind (`ReferenceErrorLaw`): paper-eq5, nonlinear-hinf."""
    return Law(
        name,
        build,
        {**_REFERENCE_ERROR_GAINS, **more_gains},
        needs_model=True,
        kernel="paper-eq5",
        cls=ReferenceErrorLaw,
        slots=("kp", "kv", "k", None),
        model_terms="rnea+coriolis",
        not_expressed=_MODEL_TERMS_NOT_EXPRESSED,
        dropped="the model terms",
        softer=softer,
    )


for _law in (
    Law(
        "robust-pid",
        lambda nominal, **gains: RobustPID(**gains),
        {**_REFERENCE_ERROR_GAINS, **_GAMMA, "m_hat": Gain("kg m^2", what="nominal inertia")},
        kernel="robust-pid",
        cls=RobustPID,
        slots=("m_hat", "Kd", "Kp", "Ki"),
        not_expressed=(
            "the acceleration feed-forward m_hat * a_ref [N m; N on a prismatic joint] (Eq. 8's first term): "
            "pid_controller has no acceleration feed-forward (its feedforward_gain multiplies the velocity reference "
            "values_dot), and the effort command interfaces it claims cannot be claimed by a second controller that "
            "would add it; the exported controller tracks as 'as exported' below says, or add the term in a "
            "controller or hardware interface of your own",
        ),
        dropped="the acceleration feed-forward m_hat a_ref",
        softer="a larger gamma, or auto_gains to design them for the period",
    ),
    Law(
        "computed-torque",
        lambda nominal, **gains: ComputedTorque(nominal, **gains),
        dict(_REFERENCE_ERROR_GAINS),
        needs_model=True,
        kernel="computed-torque",
        cls=ComputedTorque,
        slots=("kp", "kv", None, None),
        model_terms="rnea",
        not_expressed=_MODEL_TERMS_NOT_EXPRESSED,
        dropped="the model terms",
        softer="a lower kv",
    ),
    _eq5("paper-eq5", lambda nominal, **gains: ReferenceErrorLaw(nominal, **gains), {}, "a lower kv"),
    # Eq. 5 + 7: the same kernel kind with k = 1/gamma^2 > 0
    _eq5(
        "nonlinear-hinf",
        lambda nominal, **gains: ReferenceErrorLaw(nominal, **{"gamma": GAMMA, **gains}),
        _GAMMA,
        "a larger gamma or a lower kv",
    ),
    Law(
        "pid",
        lambda nominal, **gains: PID(**gains),
        dict(_JOINT_GAINS),
        kernel="pid",
        cls=PID,
        slots=(None, "Kd", "Kp", "Ki"),
        not_expressed=(),
        softer="a lower Kd",
    ),
    Law(
        "pd-gravity",
        lambda nominal, **gains: PDGravity(nominal, **gains),
        {"Kp": _JOINT_GAINS["Kp"], "Kd": _JOINT_GAINS["Kd"]},
        needs_model=True,
        kernel="pd-gravity",
        cls=PDGravity,
        slots=(None, "Kd", "Kp", None),
        model_terms="gravity",
        not_expressed=("the gravity compensation G^(q) of the nominal model",),
        dropped="the gravity compensation G^(q)",
        softer="a lower Kd",
    ),
    Law(
        "ros2-pid",
        lambda nominal, **gains: ROS2PID(**gains),
        dict(_JOINT_GAINS),
        not_expressed=(),
        softer="a lower Kd, or auto_gains without Kp, Ki, Kd (the robust PID's, designed for the period)",
    ),
):
    register_law(_law)


def make_controller(name: str, nominal=None, **gains) -> Controller:
    """Build a controller by name.

    Args:
        name: one of `CONTROLLERS` (a `pidrobust.control.records.Law`'s name).
        nominal: the controller's model (a ``Robot``), needed by the model-based laws.
        gains: keyword gains of that controller (``kp, kv, gamma, m_hat`` for robust-pid; ``kp, kv``
            for computed-torque and paper-eq5; plus ``gamma`` for nonlinear-hinf; ``Kp, Ki, Kd`` for
            pid; ``Kp, Kd`` for pd-gravity; ``Kp, Ki, Kd`` and the settings of `ROS2PID`
            (``distro``, ``u_clamp``, ...) for ros2-pid). Unset gains take the paper's values.
    """
    gains = {k: v for k, v in gains.items() if v is not None}
    if name not in LAWS:
        raise ParameterError(f"unknown controller {name!r}; valid names: {', '.join(CONTROLLERS)}")
    law = LAWS[name]
    if law.needs_model and nominal is None:
        raise ParameterError(f"controller {name!r} needs a nominal model (nominal=<Robot>)")
    try:
        controller = law.build(nominal, **gains)
    except TypeError as exc:
        raise ParameterError(f"controller {name!r}: {exc}") from None
    if nominal is not None:
        controller.check_joints(nominal.nv)  # per-joint gains: one value or one per joint of the model
    return controller


def bumpless_integral(controller: Controller, model, q0) -> np.ndarray:
    """The initial integral [rad s], shape (nv,), that makes an integrating law start with the
    torque holding ``q0`` against gravity: ``I(0) = G(q0) / Ki`` (a bumpless start).

    It uses a *model*: ``model``'s gravity torque G(q0) [N m] (the arm as the designer knows it,
    not the simulated plant with its payload), so the model-free robust PID and PID borrow one
    number from it at t = 0 and nothing after. Joints with ``Ki = 0`` start at 0.

    Raises:
        ParameterError: a law without an integral of the error (only the robust PID and PID have one).
    """
    if isinstance(controller, ROS2PID):
        raise ParameterError(
            "pid_controller starts its integral at 0 on activation (save_i_term keeps it only across a "
            "re-activation): a bumpless start is not something the exported controller can do"
        )
    Ki = getattr(controller, "Ki", None)
    if Ki is None or not getattr(controller, "uses_integral", True):
        raise ParameterError(
            f"a bumpless start sets the initial integral of the robust PID or PID, not of {type(controller).__name__}"
        )
    G = model.gravity(np.asarray(q0, dtype=float))
    Ki = np.broadcast_to(np.asarray(Ki, dtype=float), G.shape)
    return np.divide(G, Ki, out=np.zeros_like(G), where=Ki > 0)

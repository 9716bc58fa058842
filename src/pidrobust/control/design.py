"""Gain design for an n-joint arm: the robust PID (Eq. 8) and computed torque.

The robust PID needs no model to *run*, but its gains need a scale: the paper's ``m_hat = 1`` and
``gamma = 0.0275`` suit its 2-link arm and nothing else (on a UR5 wrist they would need a step
below 25 us). `design_robust_pid` takes the scale from the arm's own mass matrix:

- ``m_hat_j``: the middle of the range of ``M_jj(q)`` over the joint ranges (seeded sampling),
  which minimizes the worst ``|M_jj - m_hat_j|`` the H-infinity design treats as disturbance;
  CHOICE: capped so that ``kv_j m_hat_j`` takes at most half of the stable ``Kd_j`` (the rest,
  ``k_j = 1/gamma_j^2``, is the robust part). The cap binds on strongly coupled joints such as
  Panda's first joint, whose effective inertia falls to 1 % of ``M_11`` with the arm folded;
- ``gamma_j``: the smallest (stiffest) value the control period ``h`` allows with a safety
  ``margin``. A zero-order-hold / explicit loop with velocity gain ``D = diag(Kd)`` is stable
  only while ``h * lambda_max(M(q)^-1 D) < 2``; ``Kd_j`` is taken proportional to the joint's
  *effective* inertia ``1 / (M^-1)_jj`` (what it feels when the other joints move freely), the
  common factor is the largest with ``margin * h * lambda_max(M(q)^-1 D) <= 2`` at every sampled
  configuration, and ``gamma_j = 1 / sqrt(Kd_j - kv_j m_hat_j)``.

Then Eq. 8: ``k = 1/gamma^2``, ``Kd = kv m_hat + k``, ``Kp = kp m_hat + kv k``, ``Ki = kp k``.

What the design then says per joint (`RobustPIDDesign`'s ``limiting``, ``predicted_error``,
``flagged``, ``remedies``):

- what limits the gain: ``"control period"`` (designed gamma: Kd at the budget
  ``2 / (margin h)`` against the joint's effective inertia), ``"given gamma"``, or
  ``"torque limit"`` (the reference's torque G + M a_ref exceeds it somewhere);
- a predicted worst error [rad] of the run (`pidrobust.control.prediction`): along the
  reference, the model mismatch the decentralized law must reject (the simulated arm's RNEA minus
  ``m_hat a_ref``: gravity, the inertia the feed-forward misses, Coriolis), the friction model's
  torque at the reference velocity and the disturbance, from the initial integral (0, or bumpless),
  through the law's linear error dynamics, with the lag of the control period and the delay; the
  table says which term dominates each joint (``start-up``, ``model``, ``friction``,
  ``disturbance``). Without a reference, the friction and disturbance levels reversing through
  ``Kp``. Measured on six arms (tests/control/test_prediction.py) within 0.5-1.25x of the run
  where it is above 1e-5 rad;
- joints above the ``tolerance`` (default 1 mrad) are flagged with what would lift the limit:
  the gains must grow by ``r = predicted / tolerance``, i.e. a control period ``h / r`` or about
  ``(r - 1)`` times the joint's effective inertia added as rotor inertia (armature). Every
  term of the prediction scales as ``1 / k``, so stiffer gains lower it in proportion;
- the conditioning of M(q) over the region (its largest condition number and smallest eigenvalue):
  the default reference keeps within 3x of home's condition number or warns
  (`pidrobust.model.trajectory.default_reference`); where it stays poor (xArm7's wrist,
  lambda_min ~1e-4 kg m^2) it is the link inertia, which only rotor inertia lifts: the design
  prints it rather than pretending.

Units: inertias [kg m^2] for revolute joints ([kg] for prismatic ones), ``kp`` [1/s^2],
``kv`` [1/s], ``Kp`` [N m/rad], ``Ki`` [N m/(rad s)], ``Kd`` [N m s/rad], periods [s].
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np

from pidrobust._checks import as_list, integer, per_joint, scalar
from pidrobust._checks import seed as check_seed
from pidrobust._text import format_table
from pidrobust.control.gains import DEFAULT_KP as KP
from pidrobust.control.gains import DEFAULT_KV as KV
from pidrobust.control.laws import ComputedTorque, RobustPID
from pidrobust.dynamics.stability import (
    diagonal_lambda_max,
    inverse_dynamics_along,
    mass_matrices,
    max_stable_period,
    stability_limit,
)
from pidrobust.dynamics.stability import rule as stability_rule
from pidrobust.exceptions import DimensionError, ParameterError
from pidrobust.model.robot import Robot
from pidrobust.model.trajectory import Trajectory

#: CHOICE: the designed gains are stable up to this multiple of the requested control period.
DEFAULT_MARGIN = 2.0
#: CHOICE: number of seeded joint-space samples (plus the home configuration).
DEFAULT_SAMPLES = 256
#: CHOICE: joints whose predicted worst error exceeds this [rad] are flagged by the design.
DEFAULT_TOLERANCE = 1e-3


def _need_vector_space(robot) -> None:
    if robot.nq != robot.nv:
        raise DimensionError(
            f"robot {robot.name!r} has nq = {robot.nq} != nv = {robot.nv} (continuous joints); load it with "
            "pidrobust.load_robot, which makes them unbounded revolute joints"
        )


def sample_configurations(robot: Robot, samples: int = DEFAULT_SAMPLES, seed: int = 0) -> np.ndarray:
    """Seeded configurations spread over the joint ranges, shape (samples + 1, nq).

    Row 0 is the reference home (`pidrobust.model.trajectory.reference_home`); the others are
    uniform within each joint's limits, or within home +- pi [rad] (+- 0.5 m for a prismatic
    joint) where the joint has no limits. The same seed gives the same configurations.
    """
    from pidrobust.model.trajectory import _finite_limits, reference_home

    _need_vector_space(robot)
    if not isinstance(samples, int | np.integer) or samples < 1:
        raise ParameterError(f"samples must be an integer >= 1, got {samples!r}")
    home = reference_home(robot, 0.0)
    lo, hi, bounded = _finite_limits(robot)
    prismatic = np.array(
        [robot.model.joints[j].shortname().startswith("JointModelP") for j in range(1, robot.model.njoints)]
        if robot.model.njoints - 1 == robot.nq
        else [False] * robot.nq
    )
    half = np.where(prismatic, 0.5, np.pi)
    low = np.where(bounded, lo, home - half)
    high = np.where(bounded, hi, home + half)
    rng = np.random.default_rng(seed)
    return np.vstack([home, rng.uniform(low, high, size=(int(samples), robot.nq))])


@dataclass(frozen=True)
class InertiaBounds:
    """The joint-space inertia of an arm over sampled configurations.

    Attributes:
        lower, upper: min and max of the diagonal ``M_jj(q)`` [kg m^2, or kg for prismatic
            joints], shape (nv,).
        effective: min of ``1 / (M(q)^-1)_jj``, the inertia joint j feels when the other joints
            are free [kg m^2 or kg], shape (nv,); it sets the stable derivative gain.
        samples: number of configurations used; seed: their seed.
    """

    lower: np.ndarray
    upper: np.ndarray
    effective: np.ndarray
    samples: int
    seed: int

    @property
    def middle(self) -> np.ndarray:
        """(lower + upper) / 2, shape (nv,)."""
        return 0.5 * (self.lower + self.upper)

    def to_dict(self) -> dict:
        return {
            "lower": as_list(self.lower),
            "upper": as_list(self.upper),
            "effective": as_list(self.effective),
            "samples": self.samples,
            "seed": self.seed,
        }


def inertia_bounds(robot: Robot, samples: int = DEFAULT_SAMPLES, seed: int = 0, configurations=None) -> InertiaBounds:
    """Bounds of diag M(q) and of the effective inertias over the joint ranges (seeded sampling).

    Args:
        robot: the arm (nq == nv).
        samples, seed: for `sample_configurations` when ``configurations`` is None.
        configurations: explicit configurations [rad], shape (S, nq).
    """
    Q = sample_configurations(robot, samples, seed) if configurations is None else configurations
    M = mass_matrices(robot, Q)
    diag = np.diagonal(M, axis1=1, axis2=2)
    inv_diag = np.diagonal(np.linalg.inv(M), axis1=1, axis2=2)
    if not (np.all(diag > 0) and np.all(inv_diag > 0)):
        raise ParameterError(f"robot {robot.name!r}: M(q) is not positive definite at some sampled configuration")
    return InertiaBounds(diag.min(axis=0), diag.max(axis=0), (1.0 / inv_diag).min(axis=0), len(Q), int(seed))


def _wrap(text: str, width: int | None) -> str:
    """Each line of ``text`` wrapped to ``width`` columns (continuations indented), or as it is for None."""
    if width is None:
        return text
    import textwrap

    return "\n".join(textwrap.fill(line, width, subsequent_indent="  ") if line else line for line in text.split("\n"))


def _joint_table(names, columns: dict[str, object], width: int | None = None) -> str:
    """One row per joint; numeric columns as 4 significant digits, text columns as they are."""
    rows = [("joint", *columns)]
    for j, name in enumerate(names):
        rows.append((name, *(c if isinstance(c := col[j], str) else f"{c:.4g}" for col in columns.values())))
    return format_table(rows, align="lr", width=width)


@dataclass(frozen=True)
class RobustPIDDesign:
    """Designed gains of the robust PID (Eq. 8) for one arm; arrays have shape (nv,).

    Attributes:
        kp: reference-error gain [1/s^2]; kv: [1/s] (kv^2 > 2 kp).
        gamma: L2-gain parameter per joint (> 0); k = 1/gamma^2 [N m s/rad].
        m_hat: nominal inertias [kg m^2].
        Kp [N m/rad], Ki [N m/(rad s)], Kd [N m s/rad]: the PID gains of Eq. 8.
        control_period: the period the design is for [s].
        max_stable_period: the largest stable control period of these gains over the design
            region [s] (``margin * control_period`` when gamma was designed).
        margin: requested max_stable_period / control_period.
        inertia: the `InertiaBounds` the design used.
        limiting: per joint, what limits its gain: ``"control period"``, ``"given gamma"`` or
            ``"torque limit"`` (module notes).
        predicted_error: per joint, the predicted worst tracking error of the run [rad], shape
            (nv,) (`pidrobust.control.prediction.predict_error`).
        stick_slip: per joint, True where friction dominates: the friction holds the joint at rest
            while its reference moves, and its figure comes from the stick-slip model
            (`pidrobust.control.prediction.friction_along`), bool (nv,).
        dominant: per joint, the term that dominates it (``start-up``, ``model``, ``friction``,
            ``disturbance``).
        tolerance: the error [rad] above which a joint is flagged (`flagged`).
        remedies: per joint, what would bring a flagged joint within the tolerance ('' if none
            is needed).
        conditioning: ``(max cond M(q), min lambda_min M(q) [kg m^2])`` over the design region
            (along the reference when there is one), against the joint ranges' worst in the table.
        m_hat_capped: joints whose ``m_hat`` was lowered below the middle of M_jj's range to keep
            ``kv m_hat <= Kd / 2`` (bool, (nv,)).
        region: where the stability budget holds: ``"joint ranges"`` or ``"reference"``.
        max_stable_period_ranges: the largest stable period anywhere in the joint ranges [s].
        joint_names: the nv joints.
    """

    kp: np.ndarray
    kv: np.ndarray
    gamma: np.ndarray
    m_hat: np.ndarray
    k: np.ndarray
    Kp: np.ndarray
    Ki: np.ndarray
    Kd: np.ndarray
    control_period: float
    max_stable_period: float
    margin: float
    inertia: InertiaBounds
    joint_names: tuple[str, ...]
    m_hat_capped: np.ndarray | None = None
    region: str = "joint ranges"
    max_stable_period_ranges: float | None = None
    limiting: tuple[str, ...] = ()
    predicted_error: np.ndarray | None = None
    tolerance: float = DEFAULT_TOLERANCE
    remedies: tuple[str, ...] = ()
    conditioning: tuple[float, float] | None = None
    dominant: tuple[str, ...] = ()
    stick_slip: np.ndarray | None = None
    predicted_error_box: np.ndarray | None = None
    confidence: float | None = None
    max_stable_period_box: float | None = None

    @property
    def flagged(self) -> np.ndarray:
        """Joints whose predicted worst error exceeds the tolerance (at the worst corner of the
        identified parameters' box when there is one, `box_prediction`), or whose reference needs
        more than the torque limit (bool, (nv,))."""
        if self.predicted_error is None:
            return np.zeros(len(self.joint_names), dtype=bool)
        error = self.predicted_error if self.predicted_error_box is None else self.predicted_error_box
        return (error > self.tolerance) | np.array([x == "torque limit" for x in self.limiting])

    def controller(self) -> RobustPID:
        """A `RobustPID` with these gains."""
        return RobustPID(kp=self.kp, kv=self.kv, gamma=self.gamma, m_hat=self.m_hat)

    def gains(self) -> dict:
        """``kp, kv, gamma, m_hat`` for `pidrobust.control.laws.make_controller`."""
        return {"kp": self.kp, "kv": self.kv, "gamma": self.gamma, "m_hat": self.m_hat}

    def to_dict(self) -> dict:
        out = {k: as_list(getattr(self, k)) for k in ("kp", "kv", "gamma", "m_hat", "k", "Kp", "Ki", "Kd")}
        out.update(
            control_period=self.control_period,
            max_stable_period=self.max_stable_period,
            margin=self.margin,
            inertia=self.inertia.to_dict(),
            joint_names=list(self.joint_names),
            m_hat_capped=None if self.m_hat_capped is None else self.m_hat_capped.tolist(),
            region=self.region,
            max_stable_period_ranges=self.max_stable_period_ranges,
            limiting=list(self.limiting),
            predicted_error=None if self.predicted_error is None else as_list(self.predicted_error),
            dominant=list(self.dominant),
            stick_slip=None if self.stick_slip is None else self.stick_slip.tolist(),
            tolerance=self.tolerance,
            flagged=self.flagged.tolist(),
            remedies=list(self.remedies),
            conditioning=None if self.conditioning is None else list(self.conditioning),
            predicted_error_box=None if self.predicted_error_box is None else as_list(self.predicted_error_box),
            confidence=self.confidence,
            max_stable_period_box=self.max_stable_period_box,
        )
        return out

    def table(self, width: int | None = None) -> str:
        """A per-joint text table of the design and its stability line; ``width``: split its columns
        into blocks that fit (a terminal's width), None never splits."""
        body = _joint_table(
            self.joint_names,
            {
                "M_jj min": self.inertia.lower,
                "M_jj max": self.inertia.upper,
                "m_hat": self.m_hat,
                "gamma": self.gamma,
                "Kp [N m/rad]": self.Kp,
                "Ki [N m/(rad s)]": self.Ki,
                "Kd [N m s/rad]": self.Kd,
                **({} if self.predicted_error is None else {"pred. max|e| [rad]": self.predicted_error}),
                **(
                    {}
                    if self.predicted_error_box is None
                    else {f"at +-{self.confidence:g} sigma [rad]": self.predicted_error_box}
                ),
                **({"mostly from": self._sources()} if self.dominant else {}),
                **({"limited by": list(self.limiting)} if self.limiting else {}),
            },
            width,
        )
        note = ""
        if self.m_hat_capped is not None and np.any(self.m_hat_capped):
            capped = [n for n, c in zip(self.joint_names, self.m_hat_capped, strict=True) if c]
            note = f"\nm_hat capped at Kd / (2 kv) on {', '.join(capped)} (stability budget)"
        anywhere = ""
        if self.region != "joint ranges" and self.max_stable_period_ranges is not None:
            anywhere = f" ({self.max_stable_period_ranges * 1e3:.4g} ms anywhere in the joint ranges)"
        return (
            f"robust PID design (kp = {_short(self.kp)} 1/s^2, kv = {_short(self.kv)} 1/s) for a control period "
            f"of {self.control_period * 1e3:.4g} ms: stable up to {self.max_stable_period * 1e3:.4g} ms over the "
            f"{self.region}{anywhere}\n{body}{_wrap(note + self._flag_lines(), width)}"
        )

    def _sources(self) -> list[str]:
        """Per joint, the dominant term, marked where the joint is friction-dominated (stick-slip)."""
        marks = np.zeros(len(self.dominant), dtype=bool) if self.stick_slip is None else self.stick_slip
        return [f"{d} (stick-slip)" if m else d for d, m in zip(self.dominant, marks, strict=True)]

    def _stick_slip_line(self) -> str:
        if self.stick_slip is None or not np.any(self.stick_slip):
            return ""
        names = [n for n, m in zip(self.joint_names, self.stick_slip, strict=True) if m]
        return (
            f"\nfriction-dominated (stick-slip): {', '.join(names)}: friction holds them at rest while the "
            "reference moves; their figures come from a stick-slip model of each joint alone, and where such "
            "joints are strongly coupled (xArm7's aligned joints 1 and 3) runs have measured up to 2.1x the figure"
        )

    def _flag_lines(self) -> str:
        if self.predicted_error is None:
            return ""
        cond = ""
        if self.conditioning is not None:
            cond = (
                f"\nM(q) over the {self.region}: condition number up to {self.conditioning[0]:.3g}, "
                f"lambda_min down to {self.conditioning[1]:.3g} kg m^2 (the stiffest mode a control period must resolve)"
            )
        box = "" if self.predicted_error_box is None else f" at the worst corner of the +-{self.confidence:g} sigma box"
        lines = self.flag_lines()
        if not lines:
            return (
                f"{cond}{self._stick_slip_line()}\nevery joint is predicted within the tolerance of "
                f"{self.tolerance:.3g} rad{box}"
            )
        return cond + self._stick_slip_line() + "".join("\n" + line for line in lines)

    def flag_lines(self) -> list[str]:
        """One ``FLAG <joint>: ...`` line per flagged joint (`flagged`), with what would help: the
        lines `table` ends with, and what ``pidrobust export`` warns with (at the worst corner of the
        identified parameters' box when there is one)."""
        if self.predicted_error is None:
            return []
        box = "" if self.predicted_error_box is None else f" at the worst corner of the +-{self.confidence:g} sigma box"
        error = self.predicted_error if self.predicted_error_box is None else self.predicted_error_box
        unstable = self.box_unstable_line()
        return [
            f"FLAG {self.joint_names[j]}: "
            + (
                unstable
                if unstable and not np.isfinite(error[j])
                else f"predicted {error[j]:.3g} rad{box} {'>' if error[j] > self.tolerance else '<='} tolerance "
                f"{self.tolerance:.3g} rad ({self.limiting[j]}); {self.remedies[j]}"
            )
            for j in range(len(self.joint_names))
            if self.flagged[j]
        ]

    def box_unstable_line(self) -> str:
        """'' or why the worst-corner prediction is unbounded: a corner of the identified parameters'
        box (the armature at its lower edge, a lighter payload) on which these gains are unstable at
        the control period (`box_prediction`)."""
        limit = self.max_stable_period_box
        if limit is None or self.control_period < limit:
            return ""
        return (
            f"unbounded at a corner of the +-{self.confidence:g} sigma box: these gains are stable there only "
            f"below {limit * 1e3:.4g} ms, not at {self.control_period * 1e3:.4g} ms (less armature or payload "
            "than identified); shorten the control period, soften the gains (a larger gamma, a smaller kv) or "
            "narrow the box (a longer or richer excitation, a smaller --confidence)"
        )


def _short(x: np.ndarray) -> str:
    x = np.asarray(x)
    return f"{float(x.flat[0]):g}" if np.all(x == x.flat[0]) else ",".join(f"{v:g}" for v in x)


def design_configurations(
    robot: Robot,
    trajectory: Trajectory | None = None,
    duration: float | None = None,
    samples: int = DEFAULT_SAMPLES,
    seed: int = 0,
) -> tuple[np.ndarray, str]:
    """The configurations a design holds on, shape (S, nq), and the region's name.

    With a ``trajectory``: ``samples + 1`` points along it for 0 <= t <= duration [s] (the simulator's
    stability check looks there too); without: `sample_configurations` over the joint ranges.
    """
    if trajectory is None:
        return sample_configurations(robot, samples, seed), "joint ranges"
    duration = 10.0 if duration is None else float(duration)
    if not (math.isfinite(duration) and duration > 0):
        raise ParameterError(f"duration must be a finite number > 0 [s], got {duration!r}")
    if trajectory.nq != robot.nq:
        raise DimensionError(f"the trajectory has {trajectory.nq} joints, robot {robot.name!r} has nq = {robot.nq}")
    q, _, _ = trajectory.sample(np.linspace(0.0, duration, int(samples) + 1))
    return q, "reference"


def design_robust_pid(
    robot: Robot,
    control_period: float = 1e-3,
    *,
    kp=KP,
    kv=KV,
    gamma=None,
    m_hat=None,
    margin: float = DEFAULT_MARGIN,
    delay: bool = False,
    trajectory: Trajectory | None = None,
    duration: float | None = None,
    samples: int = DEFAULT_SAMPLES,
    seed: int = 0,
    plant: Robot | None = None,
    friction_level=0.0,
    disturbance_level=0.0,
    torque_limit=None,
    tolerance: float = DEFAULT_TOLERANCE,
    friction=None,
    disturbance=None,
    bumpless: bool = False,
    simulated: Robot | None = None,
) -> RobustPIDDesign:
    """Robust PID gains for ``robot`` at ``control_period`` (see the module notes).

    ``m_hat`` always comes from M's diagonal over the joint ranges. The stability budget that
    sets ``gamma`` holds over the joint ranges by default, or, with a ``trajectory``, along it
    (stiffer gains, e.g. Panda's joint 3 is 4x stiffer along its default reference than in the
    worst folded configuration); the design reports the stable period over both.

    Args:
        robot: the arm the designer knows (nq == nv); its M(q) gives ``m_hat`` and ``gamma``.
        control_period: controller period h [s] > 0 (the simulation step when they are equal).
        kp [1/s^2], kv [1/s]: reference-error gains, scalars or (nv,); kv^2 > 2 kp.
        gamma: given L2-gain parameters (scalar or (nv,)); None designs them.
        m_hat: given nominal inertias [kg m^2] (scalar or (nv,)); None: the middle of M_jj's range
            (capped, see the module notes).
        margin: designed gains are stable up to ``margin * control_period`` (> 1).
        delay: design for a one-period torque delay (stability needs ``h lambda < 1``).
        trajectory, duration: design for the configurations along this reference on
            0 <= t <= duration [s] instead of the whole joint ranges.
        samples, seed: the configuration sampling (`design_configurations`).
        plant: the robot whose M(q) the stability is evaluated on (default ``robot``).
        friction_level: the scenario's friction level per joint (Coulomb, or the breakaway level Fs)
            [N m], scalar or (nv,), for the predicted error.
        disturbance_level: a bound of the scenario's disturbance per joint [N m], scalar or (nv,).
        torque_limit: the applied torque limit [N m], scalar or (nv,), or None.
        tolerance: joints whose predicted worst error exceeds it [rad] are flagged.
        friction, disturbance: the scenario's friction model and disturbance, which the prediction
            evaluates along the reference (then ``friction_level`` / ``disturbance_level`` are not used).
        bumpless: the run starts its integral at ``G(q0) / Ki`` of ``robot`` (else at 0).
        simulated: the arm the run simulates, e.g. with a payload (default ``plant``, else ``robot``):
            the prediction's model mismatch is computed on it.

    Raises:
        ParameterError: bad gains, or a control period too long for kv m_hat alone (the message
            names the joint and says what to change).
    """
    _need_vector_space(robot)
    h, duration, samples, seed, margin = _design_settings(control_period, duration, samples, seed, margin)
    nv = robot.nv
    kp_arr = np.broadcast_to(per_joint(kp, "kp", positive=True), (nv,)).copy()
    kv_arr = np.broadcast_to(per_joint(kv, "kv", positive=True), (nv,)).copy()
    stable = _stable_gains(
        robot, robot if plant is None else plant, h, kp_arr, kv_arr, m_hat, gamma, margin, delay,
        trajectory, duration, samples, seed,
    )  # fmt: skip
    ctrl, M, bounds, region, m, capped, gamma_arr, limit, limit_ranges, region_name = stable  # _StableGains
    tolerance = scalar(tolerance, "tolerance [rad]", positive=True)
    levels = [
        np.broadcast_to(per_joint(x, name, nonnegative=True), (nv,))
        for x, name in ((friction_level, "friction_level [N m]"), (disturbance_level, "disturbance_level [N m]"))
    ]
    limit_arr = None if torque_limit is None else np.broadcast_to(per_joint(torque_limit, "torque_limit [N m]"), (nv,))
    predicted, dominant, stick_slip, needed = _predicted_error(
        robot if simulated is None else simulated,
        ctrl,
        trajectory,
        duration,
        samples,
        *levels,
        control_period=h,
        delay=delay,
        friction=friction,
        disturbance=disturbance,
        integral0=_bumpless_integral(robot, ctrl, trajectory) if bumpless and trajectory is not None else None,
    )
    limiting, remedies = _limits_and_remedies(
        predicted / tolerance, needed, limit_arr, gamma is not None, h, region.effective
    )
    return RobustPIDDesign(
        kp=kp_arr,
        kv=kv_arr,
        gamma=gamma_arr,
        m_hat=np.array(m, dtype=float),
        k=np.broadcast_to(ctrl.k, (nv,)).copy(),
        Kp=np.broadcast_to(ctrl.Kp, (nv,)).copy(),
        Ki=np.broadcast_to(ctrl.Ki, (nv,)).copy(),
        Kd=np.broadcast_to(ctrl.Kd, (nv,)).copy(),
        control_period=h,
        max_stable_period=float(limit),
        margin=margin,
        inertia=bounds,
        joint_names=tuple(robot.joint_names),
        m_hat_capped=capped,
        region=region_name,
        max_stable_period_ranges=float(limit_ranges),
        limiting=tuple(limiting),
        predicted_error=predicted,
        dominant=dominant,
        stick_slip=stick_slip,
        tolerance=tolerance,
        remedies=tuple(remedies),
        conditioning=_conditioning(M),
    )


def _design_settings(control_period, duration, samples, seed, margin) -> tuple:
    """The design's settings checked: (period [s] > 0, duration [s] > 0 or None, samples >= 1, seed, margin > 1)."""
    h = scalar(control_period, "control_period [s]", positive=True)
    duration = None if duration is None else scalar(duration, "duration [s]", positive=True)
    samples = integer(samples, "samples (configurations the design checks)", minimum=1)
    seed = check_seed(seed)
    margin = scalar(margin, "margin")
    if not margin > 1.0:
        raise ParameterError(f"margin must be a finite number > 1, got {margin!r}")
    return h, duration, samples, seed, margin


class _StableGains(NamedTuple):
    """The design's stability part (`_stable_gains`)."""

    controller: RobustPID
    M: np.ndarray  # mass matrices over the design region [kg m^2], (S, nv, nv)
    bounds: object  # inertia bounds over the joint ranges
    region: object  # inertia bounds over the design region
    m_hat: np.ndarray  # [kg m^2], (nv,)
    capped: np.ndarray  # m_hat capped by the budget, (nv,) bool
    gamma: np.ndarray  # (nv,)
    limit: float  # largest stable period over the region [s]
    limit_ranges: float  # ... over the joint ranges [s]
    region_name: str


def _stable_gains(robot, stability_robot, h, kp, kv, m_hat, gamma, margin, delay, trajectory, duration, samples, seed):
    """The gains the stability budget ``rule / (margin h)`` on ``lambda_max(M^-1 Kd)`` over the
    design region allows (`_nominal_and_gamma`), and the stable periods they give (`_StableGains`)."""
    Q_ranges = sample_configurations(robot, samples, seed)
    bounds = inertia_bounds(robot, configurations=Q_ranges)
    Q, region_name = design_configurations(robot, trajectory, duration, samples, seed)
    region = bounds if trajectory is None else inertia_bounds(robot, configurations=Q)
    M = mass_matrices(stability_robot, Q)
    rule = stability_rule(delay)
    budget = rule / (margin * h)  # allowed lambda_max(M^-1 Kd)
    shape = region.effective
    Kd_budget = shape * (budget / diagonal_lambda_max(M, shape))
    names = tuple(robot.joint_names)
    m, capped, gamma_arr = _nominal_and_gamma(bounds.middle, Kd_budget, kv, m_hat, gamma, names, h, margin)
    ctrl = RobustPID(kp=kp, kv=kv, gamma=gamma_arr, m_hat=m)
    Kd = np.broadcast_to(ctrl.Kd, (robot.nv,))
    limit = rule / diagonal_lambda_max(M, Kd)
    limit_ranges = (
        limit if trajectory is None else rule / diagonal_lambda_max(mass_matrices(stability_robot, Q_ranges), Kd)
    )
    return _StableGains(ctrl, M, bounds, region, m, capped, gamma_arr, limit, limit_ranges, region_name)


def _nominal_and_gamma(middle, Kd_budget, kv, m_hat, gamma, names, h, margin):
    """(m_hat (nv,), capped (nv,) bool, gamma (nv,)): the given values, or m_hat the middle of M_jj's
    range capped at ``Kd_budget / (2 kv)`` and gamma the stiffest the budget allows (module notes)."""
    nv = len(names)
    capped = np.zeros(nv, dtype=bool)
    if m_hat is None:
        m = middle
        if gamma is None:
            cap = 0.5 * Kd_budget / kv
            capped = m > cap
            m = np.minimum(m, cap)
    else:
        m = np.broadcast_to(per_joint(m_hat, "m_hat", positive=True), (nv,)).copy()
    if gamma is not None:
        return m, capped, np.broadcast_to(per_joint(gamma, "gamma", positive=True), (nv,)).copy()
    k = Kd_budget - kv * m
    if np.any(k <= 0):
        j = int(np.argmin(k))
        raise ParameterError(
            f"joint {names[j]!r}: a control period of {h * 1e3:.4g} ms (margin {margin:g}) allows "
            f"Kd <= {Kd_budget[j]:.4g} N m s/rad, but kv m_hat = {kv[j] * m[j]:.4g} already; lower kv "
            "or m_hat, or shorten the control period"
        )
    return m, capped, 1.0 / np.sqrt(k)


def _limits_and_remedies(ratio, needed, limit, given_gamma: bool, h: float, effective):
    """Per joint, what limits the gain and what would bring it within the tolerance (module notes).

    ``ratio``: predicted error / tolerance (nv,); ``needed``: the reference's peak torque [N m];
    ``limit``: the torque limit [N m] or None; ``effective``: effective inertias [kg m^2]."""
    limiting, remedies = [], []
    for j, r in enumerate(ratio):
        factor = "given gamma" if given_gamma else "control period"
        if limit is not None and needed[j] > limit[j]:
            factor = "torque limit"
        limiting.append(factor)
        if factor == "torque limit":
            remedies.append(
                f"the reference needs {needed[j]:.3g} N m, above the limit {limit[j]:.3g} N m: a slower or "
                "smaller reference, or a stronger actuator"
            )
        elif r <= 1.0:
            remedies.append("")
        elif factor == "given gamma":
            remedies.append(f"a gamma about {1 / math.sqrt(r):.2g} times the given one (stiffer), if the period allows")
        else:
            remedies.append(
                f"gains {r:.2g}x stiffer: a control period <= {h / r * 1e3:.3g} ms, or about "
                f"{(r - 1.0) * effective[j]:.3g} kg m^2 of rotor inertia (armature) at the joint"
            )
    return limiting, remedies


def _conditioning(M: np.ndarray) -> tuple[float, float]:
    """(max condition number, min smallest eigenvalue [kg m^2]) of a stack of mass matrices (S, nv, nv)."""
    ev = np.linalg.eigvalsh(M)
    return float((ev[:, -1] / ev[:, 0]).max()), float(ev[:, 0].min())


def _predicted_error(
    simulated, ctrl, trajectory, duration, samples, friction_level, disturbance_level, **scenario
) -> tuple[np.ndarray, tuple[str, ...], np.ndarray]:
    """(predicted worst error [rad], its dominant term per joint, the friction-dominated joints (bool),
    peak reference torque |G + M a_ref|
    [N m]) per joint. Along a reference: `pidrobust.control.prediction.predict_error` on the
    simulated arm; without one, the friction and disturbance levels reversing through ``Kp``."""
    from pidrobust.control.prediction import predict_error

    nv = simulated.nv
    if trajectory is None:
        w = 2.0 * friction_level + 2.0 * disturbance_level
        dominant = tuple(
            "friction" if f >= d else "disturbance" for f, d in zip(friction_level, disturbance_level, strict=True)
        )
        return w / np.broadcast_to(ctrl.Kp, (nv,)), dominant, np.zeros(nv, dtype=bool), np.zeros(nv)
    duration = 10.0 if duration is None else float(duration)
    prediction = predict_error(
        simulated,
        trajectory,
        duration,
        kp=ctrl.kp,
        kv=ctrl.kv,
        m_hat=ctrl.m_hat,
        k=ctrl.k,
        friction_level=friction_level,
        disturbance_level=disturbance_level,
        **scenario,
    )
    times = np.linspace(0.0, duration, int(samples) + 1)
    needed = np.abs(inverse_dynamics_along(simulated, trajectory, times, at_rest=True))  # G + M a_ref, cached
    return prediction.worst, prediction.dominant, prediction.stick_slip, needed.max(axis=0)


def _bumpless_integral(robot, ctrl, trajectory) -> np.ndarray:
    """The bumpless initial integral G(q_ref(0)) / Ki [rad s] of ``robot`` (`bumpless_integral`)."""
    from pidrobust.control.laws import bumpless_integral

    return bumpless_integral(ctrl, robot, trajectory.sample(np.zeros(1))[0][0])


#: The default half-width of the identified parameters' confidence box, in standard errors.
DEFAULT_CONFIDENCE = 3.0


def box_prediction(
    design: RobustPIDDesign,
    simulated: Robot,
    trajectory: Trajectory,
    duration: float,
    friction,
    se: dict,
    confidence: float = DEFAULT_CONFIDENCE,
    payload: dict | None = None,
    **scenario,
) -> RobustPIDDesign:
    """``design`` with its predicted error at the worst corner of the identified parameters' box
    (``predicted_error_box``, per joint the largest over the corners; `RobustPIDDesign.flagged`
    then uses it).

    The box is the identified values +- ``confidence`` standard errors (``se``: `IdentifiedModel.se`).
    CHOICE, the corners evaluated: viscous and Coulomb friction at their upper edge (the predicted
    error grows with the friction level), armature (every joint together) and payload mass each at
    both edges (the model mismatch may grow either way): four corners, two without a payload.
    Each corner's loop is checked for stability at the control period (the simulator's rule along the
    reference, `pidrobust.dynamics.stability.stability_limit`): less armature or payload than
    identified lowers the stable period. Where a corner is unstable the worst-corner prediction is
    unbounded (inf on every joint: all flagged, `RobustPIDDesign.box_unstable_line` says why);
    ``max_stable_period_box`` is the smallest stable period over the corners [s].

    Args:
        design: the design on the identified model (its gains are kept).
        simulated: the identified arm the run simulates (armature and payload included).
        trajectory, duration: the reference on 0 <= t <= duration [s].
        friction: the identified `ViscousCoulomb` friction (another form: its box is not taken).
        se: standard errors: ``"armature"``, ``"viscous"``, ``"coulomb"`` (nv,), ``"payload_mass"`` [kg].
        confidence: the box's half-width in standard errors, > 0.
        payload: the identified payload ``{"link", "mass", "com"}`` (None: no payload box).
        scenario: `predict_error`'s other keywords (control_period, delay, disturbance, integral0).
    """
    from pidrobust.control.prediction import predict_error

    k = scalar(confidence, "confidence [standard errors]", positive=True)
    nv = simulated.nv
    zero = np.zeros(nv)
    upper = friction
    if {"viscous", "coulomb"} <= set(getattr(friction, "__dataclass_fields__", {})):  # viscous + Coulomb
        upper = replace(
            friction,
            viscous=np.asarray(friction.viscous) + k * se.get("viscous", zero),
            coulomb=np.asarray(friction.coulomb) + k * se.get("coulomb", zero),
        )
    dm = k * se.get("payload_mass", 0.0) if payload is not None else 0.0
    worst, limit, controller = np.zeros(nv), math.inf, design.controller()
    for sa in (-1.0, 1.0):
        arm = simulated.with_armature(np.maximum(simulated.armature + sa * k * se.get("armature", zero), 0.0))
        for sp in (-1.0, 1.0) if dm else (0.0,):
            corner = arm.with_payload(payload["link"], sp * dm, payload["com"]) if sp else arm
            limit = min(limit, stability_limit(corner, controller, trajectory, duration, bool(scenario.get("delay"))))
            e = predict_error(
                corner, trajectory, duration, kp=design.kp, kv=design.kv, m_hat=design.m_hat, k=design.k,
                friction=upper, **scenario,
            ).worst  # fmt: skip
            worst = np.maximum(worst, e)
    if design.control_period >= limit:  # a corner's loop is unstable: no bound holds there
        worst = np.full(nv, math.inf)
    return replace(
        design,
        predicted_error_box=np.maximum(worst, design.predicted_error),
        confidence=k,
        max_stable_period_box=float(limit),
    )


@dataclass(frozen=True)
class ComputedTorqueDesign:
    """Computed-torque gains from a natural frequency and damping ratio; arrays (nv,).

    ``kp = wn^2`` [1/s^2], ``kv = 2 zeta wn`` [1/s]: with an exact model each joint's error obeys
    ``e'' + kv e' + kp e = 0``.

    Attributes:
        wn: natural frequency [rad/s]; zeta: damping ratio; kp, kv: the gains.
        control_period: the period the design is checked for [s].
        max_stable_period: largest stable control period over the sampled configurations [s]
            (``2 / kv`` with an exact model).
        joint_names: the nv joints.
    """

    wn: np.ndarray
    zeta: np.ndarray
    kp: np.ndarray
    kv: np.ndarray
    control_period: float
    max_stable_period: float
    joint_names: tuple[str, ...]

    def controller(self, nominal) -> ComputedTorque:
        """A `ComputedTorque` on ``nominal`` with these gains."""
        return ComputedTorque(nominal, kp=self.kp, kv=self.kv)

    def gains(self) -> dict:
        """``kp, kv`` for `pidrobust.control.laws.make_controller`."""
        return {"kp": self.kp, "kv": self.kv}

    def to_dict(self) -> dict:
        out = {k: as_list(getattr(self, k)) for k in ("wn", "zeta", "kp", "kv")}
        out.update(
            control_period=self.control_period,
            max_stable_period=self.max_stable_period,
            joint_names=list(self.joint_names),
        )
        return out

    def table(self, width: int | None = None) -> str:
        """A per-joint text table of the gains and the stable period (``width`` as for the robust PID's)."""
        body = _joint_table(
            self.joint_names, {"wn [rad/s]": self.wn, "zeta": self.zeta, "kp": self.kp, "kv": self.kv}, width
        )
        return (
            f"computed-torque design for a control period of {self.control_period * 1e3:.4g} ms: stable up to "
            f"{self.max_stable_period * 1e3:.4g} ms\n{body}"
        )


def design_computed_torque(
    robot: Robot,
    wn=10.0,
    zeta=1.0,
    control_period: float = 1e-3,
    *,
    delay: bool = False,
    samples: int = DEFAULT_SAMPLES,
    seed: int = 0,
    plant: Robot | None = None,
) -> ComputedTorqueDesign:
    """Computed-torque gains ``kp = wn^2``, ``kv = 2 zeta wn`` and their stable control period.

    Args:
        robot: the controller's nominal model (nq == nv).
        wn: natural frequency [rad/s] > 0, scalar or (nv,); zeta: damping ratio > 0.
        control_period: the period to check [s]; delay: with a one-period torque delay.
        samples, seed: configuration sampling; plant: robot the stability is evaluated on
            (default ``robot``: an exact model).

    Raises:
        UnstableSettingsError: ``control_period`` is not below the stable period.
    """
    from pidrobust.exceptions import UnstableSettingsError

    _need_vector_space(robot)
    nv = robot.nv
    wn_arr = np.broadcast_to(per_joint(wn, "wn", positive=True), (nv,)).copy()
    zeta_arr = np.broadcast_to(per_joint(zeta, "zeta", positive=True), (nv,)).copy()
    h = scalar(control_period, "control_period [s]", positive=True)
    kp, kv = wn_arr**2, 2.0 * zeta_arr * wn_arr
    ctrl = ComputedTorque(robot, kp=kp, kv=kv)
    Q = sample_configurations(robot, samples, seed)
    limit = max_stable_period(robot if plant is None else plant, ctrl, Q, delay)
    if h >= limit:
        raise UnstableSettingsError(
            f"computed torque with wn = {_short(wn_arr)} rad/s, zeta = {_short(zeta_arr)} is stable only below "
            f"{limit * 1e3:.4g} ms, not at {h * 1e3:.4g} ms; lower wn or zeta, or the period",
            limit,
        )
    return ComputedTorqueDesign(wn_arr, zeta_arr, kp, kv, h, float(limit), tuple(robot.joint_names))

"""The largest stable control period (zero-order hold): predicted, refined, and found by simulation.

Three numbers for one plant, controller and reference:

- **predicted** (the lambda rule, `pidrobust.dynamics.stability.stability_limit`):
  ``h < 2 / max_t lambda_max(M(q_ref(t))^-1 D)`` with D the controller's velocity gain
  (``< 1 / ...`` with a one-period delay). For the robust PID, D = Kd I and the rule reads
  ``h < 2 lambda_min(M) / Kd``: the lightest inertia direction along the reference sets the rate.
- **refined**: the exact spectral radius of the sampled linear loop ``M e'' = -(P e + D e' + Ki I)``
  (proportional, derivative and integral terms, the controller's rectangle-rule integral, the
  simulator's semi-implicit Euler sub-steps, the optional delay), frozen at configurations along
  the reference; the largest h with radius < 1, minimised over the configurations.
- **simulated**: bisection on the period with the full nonlinear simulator, physics step
  ``dt = h / substeps``; a period is unstable when the run raises ``SimulationDiverged`` (|q| or
  |v| beyond ``divergence_bound``) within the horizon. The result is a bracket
  ``[simulated_period_s, simulated_unstable_period_s)`` whose relative width is at most ``rtol``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from pidrobust._checks import flag, integer, run_steps, scalar
from pidrobust.control.laws import Controller
from pidrobust.dynamics.stability import stability_limit
from pidrobust.exceptions import ParameterError, SimulationDiverged
from pidrobust.model.robot import Robot
from pidrobust.studies import paper
from pidrobust.studies.analysis import _common


# ----------------------------------------------------------------------------- predictions
def inertia_eigenvalue_min(plant: Robot, trajectory, duration: float, samples: int = 200) -> tuple[float, float]:
    """(min over the reference of lambda_min(M(q)) [kg m^2], the time [s] where it occurs)."""
    t = np.linspace(0.0, float(duration), int(samples))
    q_ref, _, _ = trajectory.sample(t)
    lam = np.array([np.linalg.eigvalsh(plant.mass_matrix(q))[0] for q in q_ref])
    i = int(np.argmin(lam))
    return float(lam[i]), float(t[i])


def linear_feedback(controller: Controller, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The controller's linear feedback about the reference at configuration q: (P, Ki, D), each (nv, nv).

    The torque's error-dependent part is ``P e + Ki I + D de`` [N m] (velocity-product terms of the
    model-based laws, small near the reference, are left out).

    Raises:
        ParameterError: a controller type this function does not know.
    """
    try:
        return controller.linear_feedback(q)
    except NotImplementedError:
        raise ParameterError(f"no linear feedback model for controller {controller.name!r}") from None


def sampled_loop_matrix(
    h: float, M: np.ndarray, P: np.ndarray, Ki: np.ndarray, D: np.ndarray, substeps: int = 1, delay: bool = False
) -> np.ndarray:
    """The one-period transition matrix of the sampled error loop.

    State ``[e, de, I_prev]`` (the integral is left out when Ki = 0; the held acceleration is
    appended with ``delay``), so the shape is (3 nv, 3 nv), (2 nv, 2 nv) without integral, plus nv
    with the delay. Per period h: the controller sets ``I = I_prev + h e`` and
    ``a = -M^-1 (P e + D de + Ki I)``; the plant integrates a held for ``substeps`` semi-implicit
    Euler steps of h / substeps: ``de += h a``, ``e += h de + h^2 a (N + 1) / (2 N)``.
    """
    nv = M.shape[0]
    Minv = np.linalg.inv(M)
    Ke, Kd, Ki_ = -Minv @ (P + h * Ki), -Minv @ D, -Minv @ Ki
    c = h * h * (substeps + 1) / (2.0 * substeps)
    eye, zero = np.eye(nv), np.zeros((nv, nv))
    if not delay:
        A = np.block(
            [
                [eye + c * Ke, h * eye + c * Kd, c * Ki_],
                [h * Ke, eye + h * Kd, h * Ki_],
                [h * eye, zero, eye],
            ]
        )
    else:
        A = np.block(
            [
                [eye, h * eye, zero, c * eye],
                [zero, eye, zero, h * eye],
                [h * eye, zero, eye, zero],
                [Ke, Kd, Ki_, zero],
            ]
        )
    if not np.any(Ki):  # no integral action: the I state is a disconnected integrator, drop it
        keep = np.r_[0 : 2 * nv, 3 * nv : A.shape[0]]
        A = A[np.ix_(keep, keep)]
    return A


def continuous_loop_stable(M: np.ndarray, P: np.ndarray, Ki: np.ndarray, D: np.ndarray) -> bool:
    """True when the continuous loop ``M e'' + D e' + P e + Ki I = 0, I' = e`` (frozen M) is asymptotically stable."""
    nv = M.shape[0]
    Minv = np.linalg.inv(M)
    eye, zero = np.eye(nv), np.zeros((nv, nv))
    A = np.block([[zero, eye, zero], [-Minv @ P, -Minv @ D, -Minv @ Ki], [eye, zero, zero]])
    if not np.any(Ki):
        A = A[: 2 * nv, : 2 * nv]
    return bool(np.max(np.linalg.eigvals(A).real) < 0)


def _radius(A: np.ndarray) -> float:
    return float(np.max(np.abs(np.linalg.eigvals(A))))


def _config_limit(M, P, Ki, D, substeps, delay, guess: float) -> float:
    """Largest h with spectral radius < 1 at one configuration whose continuous loop is stable."""

    def stable(h):
        return _radius(sampled_loop_matrix(h, M, P, Ki, D, substeps, delay)) < 1.0

    h = guess / 20.0
    for _ in range(30):
        if stable(h):
            break
        h /= 2.0
    else:
        return 0.0
    while stable(h * 1.1):
        h *= 1.1
        if h > 100 * guess:
            return math.inf
    lo, hi = h, h * 1.1
    for _ in range(40):
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if stable(mid) else (lo, mid)
    return lo


@dataclass(frozen=True)
class RefinedLimit:
    """The sampled-linear-loop limit.

    Attributes:
        period_s: the largest stable period [s], minimised over the configurations whose frozen
            continuous loop is stable (nan if none is).
        unstable_fraction: fraction of the sampled configurations whose frozen continuous loop is
            unstable at any period (e.g. the robust PID with m_hat = 1 and a large gamma on a heavy
            joint, where the Routh condition m Ki < Kd Kp fails).
    """

    period_s: float
    unstable_fraction: float


def refined_period_limit(
    plant: Robot,
    controller: Controller,
    trajectory,
    duration: float,
    *,
    substeps: int = 10,
    delay: bool = False,
    samples: int = 60,
) -> RefinedLimit:
    """The largest stable period [s] of the sampled linear loop (see the module doc), minimised along the reference."""
    guess = stability_limit(plant, controller, trajectory, duration, delay)
    if not math.isfinite(guess):
        return RefinedLimit(math.inf, 0.0)
    q_ref, _, _ = trajectory.sample(np.linspace(0.0, float(duration), int(samples)))
    best, unstable = math.inf, 0
    for q in q_ref:
        P, Ki, D = linear_feedback(controller, q)
        M = plant.mass_matrix(q)
        if not continuous_loop_stable(M, P, Ki, D):
            unstable += 1
            continue
        best = min(best, _config_limit(M, P, Ki, D, substeps, delay, guess))
    if unstable == len(q_ref):
        best = math.nan
    return RefinedLimit(best, unstable / len(q_ref))


# ----------------------------------------------------------------------------- simulation
@dataclass(frozen=True)
class Trial:
    """One simulated period: h [s], stable or not, and the divergence time [s] (None if stable)."""

    period_s: float
    stable: bool
    diverged_at_s: float | None = None


def _trial(make_scenario, h: float) -> Trial:
    from pidrobust.sim.simulate import simulate

    try:
        simulate(make_scenario(h))
    except SimulationDiverged as exc:
        return Trial(h, False, exc.time)
    return Trial(h, True)


#: Finest bisection tolerance (relative bracket width): each halving is a simulation.
MIN_RTOL = 1e-6


def bisect_period(make_scenario, guess: float, rtol: float = 0.01, max_expand: int = 8) -> tuple[float, float, list]:
    """Bracket the largest stable period by simulation.

    Args:
        make_scenario: ``h -> Scenario`` with control period h (and stability_check=False).
        guess: a first estimate [s] (the prediction); the bracket starts at [guess / 2, 1.5 guess].
        rtol: stop when ``hi / lo - 1 <= rtol``.

    Returns:
        (lo, hi, trials): lo stable, hi unstable (``inf`` if no divergence up to
        ``guess * 1.5^(max_expand + 1)``), and every trial in order.
    """
    if not (MIN_RTOL <= rtol < 1):
        raise ParameterError(
            f"rtol must be in [{MIN_RTOL:g}, 1) (a finer bracket is below what the simulated periods resolve), got {rtol!r}"
        )
    trials: list[Trial] = []

    def run(h):
        trial = _trial(make_scenario, h)
        trials.append(trial)
        return trial.stable

    lo, hi = guess / 2.0, guess * 1.5
    hi_checked = False
    for _ in range(max_expand):
        if run(lo):
            break
        hi, lo, hi_checked = lo, lo / 2.0, True
    else:
        raise ParameterError(f"the loop diverges even at a period of {lo:.3g} s; check the gains and the plant")
    if not hi_checked:
        for _ in range(max_expand):
            if not run(hi):
                break
            lo, hi = hi, hi * 1.5
        else:
            return lo, math.inf, trials
    while hi / lo - 1.0 > rtol:
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if run(mid) else (lo, mid)
    return lo, hi, trials


# ----------------------------------------------------------------------------- the study
@dataclass(frozen=True)
class SamplingLimit:
    """The largest stable control period of one controller on one plant and reference.

    Attributes:
        controller: its name; gamma: its gamma (None for laws without one).
        predicted_period_s: the lambda rule [s]; refined_period_s: the sampled linear loop [s].
        simulated_period_s: the largest period found stable [s]; simulated_unstable_period_s: the
            smallest found unstable [s] (the limit lies in between; ``inf`` if none diverged).
        rtol: bisection tolerance (relative width of the bracket).
        lambda_min_M: min over the reference of lambda_min(M) [kg m^2], at time lambda_min_t_s [s].
        lambda_max_MinvD: max over the reference of lambda_max(M^-1 D) [1/s].
        horizon_s: simulated horizon [s]; substeps: physics steps per control period.
        delay: one-period delay; trials: every simulated (period, stable) pair.
    """

    controller: str
    gamma: float | None
    predicted_period_s: float
    refined_period_s: float
    frozen_unstable_fraction: float
    simulated_period_s: float
    simulated_unstable_period_s: float
    rtol: float
    lambda_min_M: float
    lambda_min_t_s: float
    lambda_max_MinvD: float
    horizon_s: float
    substeps: int
    delay: bool
    trials: tuple[Trial, ...] = field(default_factory=tuple)

    @property
    def relative_difference(self) -> float:
        """(simulated - predicted) / predicted, with the simulated limit at the bracket's midpoint."""
        hi = self.simulated_unstable_period_s
        mid = self.simulated_period_s if not math.isfinite(hi) else math.sqrt(self.simulated_period_s * hi)
        return mid / self.predicted_period_s - 1.0

    def summary(self) -> dict:
        """JSON-friendly summary (the CLI's ``--json``)."""
        return _common.jsonable(
            {
                "controller": self.controller,
                "gamma": self.gamma,
                "predicted_period_s": self.predicted_period_s,
                "refined_period_s": self.refined_period_s,
                "frozen_unstable_fraction": self.frozen_unstable_fraction,
                "simulated_period_s": self.simulated_period_s,
                "simulated_unstable_period_s": self.simulated_unstable_period_s,
                "relative_difference": self.relative_difference,
                "rtol": self.rtol,
                "lambda_min_M": self.lambda_min_M,
                "lambda_min_t_s": self.lambda_min_t_s,
                "lambda_max_MinvD": self.lambda_max_MinvD,
                "horizon_s": self.horizon_s,
                "substeps": self.substeps,
                "delay": self.delay,
                "trials": [[t.period_s, t.stable] for t in self.trials],
            }
        )


@dataclass(frozen=True)
class _PeriodScenario:
    """Picklable ``h -> Scenario`` for the bisection (built where it runs)."""

    robot: object
    controller: str
    gamma: float | None
    kp: float | None
    kv: float | None
    m_hat: object
    case: str | None
    horizon: float
    substeps: int
    delay: bool
    divergence_bound: float

    def controller_object(self, robot):
        return _common.build_controller(
            self.controller, robot, gamma=self.gamma, kp=self.kp, kv=self.kv, m_hat=self.m_hat
        )

    def __call__(self, h: float):
        robot = _common.resolve_robot(self.robot)
        dt = h / self.substeps
        return _common.base_scenario(
            robot,
            self.controller_object(robot),
            case=self.case,
            duration=self.horizon,
            dt=dt,
            log_every=self.substeps,
            control_period=dt * self.substeps,
            delay=self.delay,
            stability_check=False,
            divergence_bound=self.divergence_bound,
        )


def sampling_limit(
    robot: str | Robot = "paper",
    controller: str = "robust-pid",
    *,
    gamma: float | None = None,
    kp: float | None = None,
    kv: float | None = None,
    m_hat=None,
    case: str | None = "case1",
    duration: float = 1.0,
    periods: int = 2000,
    substeps: int = 10,
    rtol: float = 0.01,
    delay: bool = False,
    divergence_bound: float = 100.0,
) -> SamplingLimit:
    """Predict and simulate the largest stable control period.

    Args:
        robot: a source string (``"paper"``, ``"ur5"``, a URDF path) or a Robot.
        controller, gamma, kp, kv, m_hat: the law and its gains (paper's by default).
        case: the paper case whose friction and Td the runs use (paper arm only; None: no
            disturbance); elsewhere no friction and no disturbance.
        duration: shortest simulated horizon [s]; the horizon is at least ``periods`` predicted
            periods so slow divergence near the limit shows (both prediction and simulation use it).
        substeps: physics steps per control period (dt = h / substeps), >= 1.
        rtol: relative width of the final bracket (the bisection tolerance).
        delay: apply each torque one period late.
        divergence_bound: |q| [rad] or |v| [rad/s] above which a run has diverged.
    """
    substeps = integer(substeps, "substeps (physics steps per control period)", minimum=1)
    periods = integer(periods, "periods (the horizon in predicted periods)", minimum=1)
    duration = scalar(duration, "duration [s]", positive=True)
    rtol = scalar(rtol, "rtol (relative bracket width)", positive=True)
    delay = flag(delay, "delay")
    divergence_bound = scalar(divergence_bound, "divergence_bound [rad, rad/s]", positive=True)
    plant = _common.resolve_robot(robot)
    make = _PeriodScenario(
        robot,
        controller,
        gamma,
        kp,
        kv,
        m_hat,
        case if paper.is_paper_arm(plant) else None,
        duration,
        int(substeps),
        bool(delay),
        float(divergence_bound),
    )
    ctrl = make.controller_object(plant)
    trajectory = _common.reference_for(plant)
    predicted = stability_limit(plant, ctrl, trajectory, duration, delay)
    horizon = max(duration, int(periods) * predicted)
    if horizon > duration:
        predicted = stability_limit(plant, ctrl, trajectory, horizon, delay)
    make = _replace(make, horizon=horizon)
    # the runs near the predicted limit: horizon / (h / substeps) steps each, refused up front
    run_steps(
        horizon, predicted / int(substeps), "a sampling run near the predicted limit", "use fewer periods or substeps"
    )
    refined = refined_period_limit(plant, ctrl, trajectory, horizon, substeps=int(substeps), delay=delay)
    lo, hi, trials = bisect_period(make, predicted, rtol)
    lam, t_lam = inertia_eigenvalue_min(plant, trajectory, horizon)
    gamma_value = None
    if controller in _common.GAMMA_LAWS:
        gamma_value = float(np.max(ctrl.gamma))
    return SamplingLimit(
        controller=controller,
        gamma=gamma_value,
        predicted_period_s=predicted,
        refined_period_s=refined.period_s,
        frozen_unstable_fraction=refined.unstable_fraction,
        simulated_period_s=lo,
        simulated_unstable_period_s=hi,
        rtol=float(rtol),
        lambda_min_M=lam,
        lambda_min_t_s=t_lam,
        lambda_max_MinvD=(1.0 if delay else 2.0) / predicted,
        horizon_s=horizon,
        substeps=int(substeps),
        delay=bool(delay),
        trials=tuple(trials),
    )


def _replace(obj, **changes):
    import dataclasses

    return dataclasses.replace(obj, **changes)


@dataclass(frozen=True)
class SamplingCurve:
    """Largest stable period against gamma: one `SamplingLimit` per gamma (ascending)."""

    robot: str
    points: tuple[SamplingLimit, ...]

    def rows(self) -> list[dict]:
        """One table row per gamma."""
        return [{k: v for k, v in p.summary().items() if k != "trials"} for p in self.points]

    def summary(self) -> dict:
        return {"robot": self.robot, "points": self.rows()}


@dataclass(frozen=True)
class SamplingStudy:
    """The limit for the chosen gains (``point``) and, for gamma laws, the curve against gamma."""

    robot: str
    point: SamplingLimit
    curve: SamplingCurve | None = None

    def rows(self) -> list[dict]:
        if self.curve is None:
            return [{k: v for k, v in self.point.summary().items() if k != "trials"}]
        return self.curve.rows()

    def summary(self) -> dict:
        """The point's numbers at the top level (``predicted_period_s``, ``simulated_period_s``, ...) and the curve."""
        out = {"robot": self.robot, **self.point.summary()}
        if self.curve is not None:
            out["curve"] = self.curve.rows()
        return out

    def figure(self):
        from pidrobust.studies.analysis.figures import sampling_figure

        return sampling_figure(self)

    def write(self, out) -> list:
        """Write ``sampling.csv``, ``sampling.json`` and ``sampling.png`` into directory ``out``."""
        out = _common.prepare_out(out)
        return [
            _common.write_table(out / "sampling.csv", self.rows()),
            _common.write_json(out / "sampling.json", self.summary()),
            _common.write_figure(out / "sampling.png", self.figure()),
        ]


def _curve_point(args: dict) -> SamplingLimit:
    return sampling_limit(**args)


def sampling_curve(
    robot: str | Robot = "paper",
    gammas: Sequence[float] = (0.01, 0.0275, 0.05, 0.1, 0.2),
    controller: str = "robust-pid",
    *,
    executor=None,
    known: Sequence[SamplingLimit] = (),
    progress=None,
    **options,
) -> SamplingCurve:
    """`sampling_limit` for each gamma (a gamma law is required).

    Args:
        gammas: values > 0; executor: optional ``concurrent.futures.Executor`` (then ``robot``
            must be a source string for robots with mimic joints); known: limits already
            computed (reused for their gamma); progress: ``progress(done, total, label)`` after each
            gamma; options: as `sampling_limit`.
    """
    if controller not in _common.GAMMA_LAWS:
        raise ParameterError(f"a curve against gamma needs one of {', '.join(_common.GAMMA_LAWS)}, got {controller!r}")
    gammas = _common.check_gammas(gammas)
    reuse = {p.gamma: p for p in known}
    name = robot if isinstance(robot, str) else robot.name
    source = _common.robot_source(robot) if executor is not None else robot
    todo = [float(g) for g in gammas if float(g) not in reuse]
    tasks = [dict(robot=source, controller=controller, gamma=g, **options) for g in todo]
    computed = []
    points = map(_curve_point, tasks) if executor is None else executor.map(_curve_point, tasks)
    for i, p in enumerate(points, 1):
        computed.append(p)
        if progress:
            progress(i, len(tasks), f"gamma {p.gamma:g}")
    reuse.update({p.gamma: p for p in computed})
    return SamplingCurve(str(name), tuple(reuse[float(g)] for g in gammas))


def sampling_study(
    robot: str | Robot = "paper",
    controller: str = "robust-pid",
    *,
    gamma: float | None = None,
    gammas: Sequence[float] | None = (0.01, 0.05, 0.1, 0.2),
    executor=None,
    progress=None,
    **options,
) -> SamplingStudy:
    """The limit for the given gains and, for gamma laws with ``gammas``, the curve (which includes ``gamma``).

    Options are those of `sampling_limit` (kp, kv, m_hat, case, duration, periods, substeps,
    rtol, delay, divergence_bound); ``progress(done, total, label)`` is called after each limit found.
    """
    point = sampling_limit(robot, controller, gamma=gamma, **options)
    name = robot if isinstance(robot, str) else robot.name
    curve = None
    all_gammas = []
    if gammas is not None and controller in _common.GAMMA_LAWS:
        all_gammas = sorted({*(float(g) for g in _common.check_gammas(gammas)), point.gamma})
    total = 1 + sum(g != point.gamma for g in all_gammas)
    if progress:
        progress(1, total, "the given gains")
    if all_gammas:
        step = None if progress is None else (lambda done, _n, label: progress(1 + done, total, label))
        curve = sampling_curve(
            robot, all_gammas, controller, executor=executor, known=[point], progress=step, **options
        )
    return SamplingStudy(str(name), point, curve)

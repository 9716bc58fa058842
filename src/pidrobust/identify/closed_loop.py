"""Closed-loop output-error refinement of an identification (DIDIM, Gautier, Janot and Vandanjon,
IEEE TCST 21(2), 2013).

A log recorded while the arm's own controller tracked a reference has torques that react to
what the controller measured; the least-squares fit (`pidrobust.identify.fit`) builds its
regressor from the logged motion. The refinement replaces that motion by a simulated one: it
runs the closed loop the log was recorded in (the same law, gains, reference and timing, from a
scenario spec: the log records t, q, v and tau only) on the identified model, noise-free, and
refits the logged torque on the regressor of the *simulated* q, v, a, prepared (filtered) as the
logged ones were: the simulated motion holds none of the measurement noise, so the regressor is
not correlated with the torque's reaction to it (an instrumental variable). Each fit gives a model,
each model a simulation; it stops when the torque output error (the logged torque against the
simulated loop's command, both low-passed as the fit's torque is) stops decreasing, decreases by
less than ``tolerance`` (relative), or the base parameters change by less than ``tolerance``
(relative), and keeps the model of the smallest error.

The simulated plant is the identified robot (inertias, payload, armature) with the identified
friction as a plant friction model (`friction_model`); the spec's plant, friction, disturbance and
measurement noise are not used (they are what the identification does not know). The log's time
0 is the reference's time 0.
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass

import numpy as np

from pidrobust._checks import integer, scalar
from pidrobust.exceptions import ParameterError, SimulationDiverged, UnstableSettingsError

__all__ = ["REFINEMENTS", "Refinement", "closed_loop_scenario", "design_model", "friction_model", "refine_closed_loop"]

#: The refinements `pidrobust.identify.identify` offers (``refine=``, ``--refine``).
REFINEMENTS = ("closed-loop",)
#: A model whose loop the simulator refuses (unstable for the spec's period) or that diverges.
_UNSIMULATED = (UnstableSettingsError, SimulationDiverged)


@dataclass(frozen=True)
class Refinement:
    """What the closed-loop refinement did.

    Attributes:
        iterations: the fits on simulated motion whose model was kept (0: none improved on the
            least-squares fit).
        torque_error: the total RMS torque output error [N m] of each simulated model, the
            least-squares fit's first, shape (k,).
        torque_error_before, torque_error_after: per joint [N m], shape (nv,): the RMS of the logged
            torque minus the simulated loop's command (and the identified offset), both low-passed as
            the fit's torque is (`pidrobust.identify.preprocess.prepare`), of the least-squares fit's
            model and of the kept one.
        position_error_before, position_error_after: per joint [rad], shape (nv,): the RMS of the
            logged q minus the simulated q.
        stopped: why it stopped (one line).
        notes: what the simulation took from the spec and what it left out.
    """

    iterations: int
    torque_error: np.ndarray
    torque_error_before: np.ndarray
    torque_error_after: np.ndarray
    position_error_before: np.ndarray
    position_error_after: np.ndarray
    stopped: str
    notes: tuple[str, ...] = ()

    def to_dict(self) -> dict:
        """JSON-friendly: the method's name, the iterations, the errors [N m, rad] and why it stopped."""
        arrays = ("torque_error", "torque_error_before", "torque_error_after", "position_error_before")
        out = {k: np.asarray(getattr(self, k)).tolist() for k in (*arrays, "position_error_after")}
        method = {"method": "closed-loop output error (DIDIM)", "iterations": self.iterations}
        return {**method, **out, "stopped": self.stopped, "notes": list(self.notes)}


def friction_model(fitted):
    """The identified friction of a `pidrobust.identify.fit.Fitted` as a plant friction model
    (`pidrobust.plant.friction`): viscous-coulomb, stribeck or sigmoid with the fitted values per joint."""
    from pidrobust.identify.friction_fit import PARAMETERS
    from pidrobust.plant.friction import Sigmoid, friction_from_name

    form = fitted.settings.friction
    params = {
        name: np.maximum(fitted.friction[:, k], 0.0) if name != "phi3" else fitted.friction[:, k]
        for k, name in enumerate(PARAMETERS[form])
    }
    if form == "sigmoid":
        return Sigmoid(**params)
    if form == "stribeck":
        params["breakaway"] = np.maximum(params["breakaway"], params["coulomb"])
        params["stribeck_velocity"] = np.maximum(params["stribeck_velocity"], 1e-6)
    return friction_from_name("static" if form == "viscous-coulomb" else form, **params)


def closed_loop_scenario(spec):
    """The `pidrobust.sim.simulate.Scenario` of a spec: a Scenario as it is, a spec dict
    (`pidrobust.io.scenario_spec.build_scenario`) or a spec file (TOML, `load_scenario_spec`).

    Raises:
        ParameterError: no spec (the law, gains and reference are not in a log), or a bad one.
    """
    from pidrobust.sim.simulate import Scenario

    if spec is None:
        raise ParameterError(
            "the closed-loop refinement simulates the loop the log was recorded in, and a log records t, q, v "
            "and tau only: give its law, gains and reference as a scenario spec (spec= a dict, a TOML file or "
            "a Scenario; on the command line --spec FILE)"
        )
    if isinstance(spec, Scenario):
        return spec
    from pidrobust.io.scenario_spec import build_scenario

    if isinstance(spec, str | os.PathLike):
        from pidrobust.io.spec_file import load_scenario_spec

        spec = load_scenario_spec(spec)
    if not isinstance(spec, dict):
        raise ParameterError(f"spec must be a scenario spec dict, a TOML file or a Scenario, got {type(spec).__name__}")
    return build_scenario(spec)


def design_model(spec, scenario):
    """The arm model the spec's law was designed on (its robot, locks, armature and model file, as
    `pidrobust.io.scenario_spec.build_scenario` loads it for the controller), or the law's own
    nominal model, or None (a Scenario whose law holds none)."""
    if isinstance(spec, str | os.PathLike):
        from pidrobust.io.spec_file import load_scenario_spec

        spec = load_scenario_spec(spec)
    if isinstance(spec, dict):
        from pidrobust.io.scenario_spec import spec_robot

        keys = ("lock", "armature", "model")
        return spec_robot(spec.get("robot", "paper"), spec.get("lock_fingers", False), **{k: spec.get(k) for k in keys})
    return getattr(scenario.controller, "nominal", None)


def _simulate(scenario, ident_robot, fitted, log):
    """The noise-free closed loop of the model ``fitted`` (on ``ident_robot``) over the log's time:
    (q, v, tau) at the log's time stamps, each (N, nv)."""
    from pidrobust.plant.disturbance import NoDisturbance
    from pidrobust.sim.simulate import simulate

    duration = float(log.t[-1])
    step = float(np.median(np.diff(log.t))) if len(log.t) > 1 else scenario.dt
    run = dataclasses.replace(
        scenario,
        plant=ident_robot,
        friction=friction_model(fitted),
        disturbance=NoDisturbance(),
        measurement=None,
        duration=duration + step,
    )
    result = simulate(run)
    t = np.asarray(result.t)
    if t[-1] < duration - 1e-9 * max(duration, 1.0):  # the result's last log row falls short of the log's last stamp
        raise ParameterError(f"the simulated run ends at {t[-1]:g} s, before the log's last stamp {duration:g} s")

    def at(x):
        x = np.asarray(x)
        return np.column_stack([np.interp(log.t, t, x[:, j]) for j in range(x.shape[1])])

    return at(result.q), at(result.v), at(result.tau)


def _check_robot(scenario, robot, log) -> None:
    if scenario.plant.nv != robot.nv or tuple(scenario.plant.joint_names) != tuple(robot.joint_names):
        raise ParameterError(
            f"the spec's arm has joints {list(scenario.plant.joint_names)}, the identified robot "
            f"{list(robot.joint_names)}: give the spec of the run the log was recorded in"
        )
    if log.nv != robot.nv:
        raise ParameterError(f"the log has {log.nv} joints, the robot {robot.nv}")


def refine_closed_loop(
    ident,
    log,
    spec,
    *,
    prepare_settings: dict,
    iterations: int = 10,
    tolerance: float = 1e-3,
    scenario=None,
):
    """The closed-loop output-error refinement (see the module doc) of ``ident`` fitted on ``log``.

    Args:
        ident: the least-squares `pidrobust.identify.result.Identification` of ``log``.
        log: the `pidrobust.io.logs.JointLog` it was fitted on (t starting at the reference's 0).
        spec: the run the log was recorded in (`closed_loop_scenario`): its law, gains, reference,
            dt, control period, delay and torque limit are used.
        prepare_settings: the keywords of `pidrobust.identify.preprocess.prepare` the fit used.
        iterations: fits on simulated motion at most (>= 1).
        tolerance: relative decrease of the torque output error, and relative change of the base
            parameters, below which it stops [-].
        scenario: the `Scenario` of ``spec`` when already built (`closed_loop_scenario`).

    Returns:
        (the kept `Fitted`, a `Refinement`).

    Raises:
        ParameterError: no spec, a spec of another arm, bad settings.
    """
    iterations = integer(iterations, "refine iterations", minimum=1)
    tolerance = scalar(tolerance, "refine tolerance", positive=True)
    scenario = closed_loop_scenario(spec) if scenario is None else scenario
    robot, fitted = ident.robot, ident.fitted
    _check_robot(scenario, robot, log)
    loop = _Loop(scenario, ident, log, prepare_settings)
    notes = [
        f"closed-loop refinement: {scenario.controller.name} with the spec's gains and reference, dt {scenario.dt:g} s, "
        f"control period {scenario.control_period or scenario.dt:g} s, on the identified model without measurement "
        "noise or disturbance"
    ]
    try:
        start = loop.output(fitted)
    except _UNSIMULATED as exc:
        prior = design_model(spec, scenario) or robot
        notes.append(
            f"the least-squares model's closed loop cannot be simulated ({_first_line(exc)}): the refinement starts "
            f"from the inertias and armature of {'the model the law was designed on' if prior is not robot else 'the robot'}"
            ", without friction"
        )
        try:
            start = loop.output(_prior(prior, fitted))
        except _UNSIMULATED as again:
            raise ParameterError(
                f"the closed-loop refinement cannot simulate the spec's loop on the least-squares model nor on the "
                f"model its law was designed on ({_first_line(again)}): check that the spec is the run's"
            ) from None
    kept, errors, stopped = _iterate(loop, start, iterations, tolerance)
    if kept[-1].fitted is not fitted and len(kept) == 1:
        raise ParameterError(f"the closed-loop refinement found no model it can simulate: {stopped}")
    refinement = Refinement(
        iterations=len(kept) - 1,
        torque_error=np.array(errors),
        torque_error_before=kept[0].torque,
        torque_error_after=kept[-1].torque,
        position_error_before=kept[0].position,
        position_error_after=kept[-1].position,
        stopped=stopped,
        notes=tuple(notes),
    )
    return kept[-1].fitted, refinement


def _iterate(loop, start, iterations: int, tolerance: float):
    """The DIDIM iterations from the simulated loop ``start`` (an `_Output`): (the outputs kept, the
    first one ``start``; every simulated model's total torque error [N m]; why it stopped)."""
    from pidrobust.identify.fit import fit
    from pidrobust.identify.preprocess import prepare

    robot, settings = loop.ident.robot, loop.ident.fitted.settings
    kept, errors = [start], [start.error]
    stopped = f"the {iterations} iterations ran out"
    for _ in range(iterations):
        candidate = fit(robot, [prepare(kept[-1].simulated, **loop.settings)], settings)
        try:
            out = loop.output(candidate)
        except _UNSIMULATED as exc:
            return kept, errors, f"the refined model's closed loop cannot be simulated ({_first_line(exc)})"
        errors.append(out.error)
        if out.error >= kept[-1].error:
            return (
                kept,
                errors,
                f"the torque output error stopped decreasing ({out.error:.4g} N m against {kept[-1].error:.4g})",
            )
        change = _change(kept[-1].fitted, candidate)
        kept.append(out)
        if change < tolerance:
            return kept, errors, f"the base parameters changed by {change:.2g} (relative), less than {tolerance:g}"
        if out.error > kept[-2].error * (1 - tolerance):
            return (
                kept,
                errors,
                (f"the torque output error decreased by less than {tolerance:g} (relative) to {out.error:.4g} N m"),
            )
    return kept, errors, stopped


def _first_line(exc: Exception) -> str:
    return str(exc).split(". ")[0].splitlines()[0]


def _prior(robot, fitted):
    """A `Fitted` holding ``robot``'s inertias and armature (the same arm as the fit's), no friction,
    the fit's offset: where the refinement starts when the least-squares model's loop cannot be
    simulated."""
    from pidrobust.identify.regressor import inertial_parameters

    theta = fitted.theta.copy()
    theta[fitted.layout.block("inertial")] = inertial_parameters(robot)
    theta[fitted.layout.block("armature")] = robot.armature[: len(fitted.layout.joints)]
    return dataclasses.replace(fitted, theta=theta, friction=np.zeros_like(fitted.friction))


@dataclass(frozen=True, eq=False)
class _Output:
    """One model's simulated loop: the model, the log with its simulated q and v (the logged tau),
    the low-passed torque error (nv,) [N m], the position error (nv,) [rad] and the total torque error."""

    fitted: object
    simulated: object
    torque: np.ndarray
    position: np.ndarray

    @property
    def error(self) -> float:
        return float(np.sqrt(np.mean(self.torque**2)))


class _Loop:
    """The run to simulate and the measured torque, low-passed as the fit's."""

    def __init__(self, scenario, ident, log, prepare_settings: dict):
        from pidrobust.identify.preprocess import prepare

        self.scenario, self.ident, self.log, self.settings = scenario, ident, log, prepare_settings
        self.measured = prepare(log, **prepare_settings).tau

    def output(self, fitted) -> _Output:
        from pidrobust.identify.preprocess import prepare

        model = dataclasses.replace(self.ident, fitted=fitted).identified_robot
        q, v, tau = _simulate(self.scenario, model, fitted, self.log)
        simulated = dataclasses.replace(self.log, q=q, v=v, notes=())
        command = prepare(dataclasses.replace(simulated, tau=tau), **self.settings).tau
        torque = np.sqrt(np.mean((self.measured - command - fitted.offset) ** 2, axis=0))
        return _Output(fitted, simulated, torque, np.sqrt(np.mean((self.log.q - q) ** 2, axis=0)))


def _change(old, new) -> float:
    """The relative change of the base parameters (or of every fitted column without a base)."""
    a, b = (f.base_values if f.base is not None else f.theta for f in (old, new))
    return float(np.linalg.norm(b - a) / max(np.linalg.norm(a), 1e-300))

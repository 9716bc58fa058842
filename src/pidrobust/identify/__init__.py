"""Identification of a real arm from its logs: inertial parameters, armature, friction, payload.

``identify(logs, robot, ...)`` reads and prepares the logs, fits ``tau = Y(q, v, a) theta +
armature a + friction(v) + offset`` (physically consistent by default) and returns an
`Identification` (parameters, standard errors, residuals on the fitted and the validation data).

- `pidrobust.identify.regressor`: the regressor and its base parameters (`base_regressor`);
- `pidrobust.identify.fit`: the fits; `pidrobust.identify.solve`: the least-squares solves;
- `pidrobust.identify.closed_loop`: the closed-loop output-error refinement (``refine="closed-loop"``);
- `pidrobust.identify.friction_fit`: the friction curves; `pidrobust.identify.model_file`: model.toml
  and the URDF; `pidrobust.identify.report`: report.html.
"""

from __future__ import annotations

import os

from pidrobust.exceptions import ParameterError
from pidrobust.identify.fit import IdentificationError, Settings, fit
from pidrobust.identify.result import Identification, residuals

__all__ = ["Identification", "IdentificationError", "Settings", "identify"]


def _samples(item, robot, cutoff, rate, decimate, role, read=None):
    """(Samples, (source, sha256, role), notes) of a path, a JointLog or Samples; ``read``: the
    keywords of `read_log` (columns, drive gains)."""
    from pidrobust.identify.preprocess import Samples, prepare
    from pidrobust.io.logs import JointLog, read_log

    if isinstance(item, Samples):
        return item, ("samples", "", role), tuple(item.notes)
    log = (
        item
        if isinstance(item, JointLog)
        else read_log(item, robot=robot, **(read or {}))
        if isinstance(item, str | os.PathLike)
        else None
    )
    if log is None:
        raise ParameterError(f"a log must be a file path, a JointLog or Samples, got {type(item).__name__}")
    samples = prepare(log, cutoff=cutoff, rate=rate, decimate=decimate)
    return samples, (log.source, log.sha256, role), tuple(log.notes) + tuple(samples.notes)


def identify(
    logs,
    robot,
    *,
    friction: str = "viscous-coulomb",
    armature: bool = False,
    payload: str | None = None,
    validate=(),
    constrained: bool = True,
    weighted: bool = True,
    regularization: float = 1e-6,
    dead_band: float = 0.01,
    cutoff: float = 10.0,
    rate: float | None = None,
    decimate: int = 1,
    columns=None,
    drive_gains=None,
    progress=None,
    refine: str | None = None,
    spec=None,
    refine_iterations: int = 10,
) -> Identification:
    """Identify ``robot`` from its logs.

    Args:
        logs: log files (any format `pidrobust.io.logs.read_log` reads), `JointLog` or prepared
            `Samples`, one or a list; fitted together.
        robot: a `pidrobust.model.robot.Robot` (the prior: its URDF / CAD inertias) or a source
            string for `pidrobust.load_robot`.
        friction: ``"viscous-coulomb"``, ``"stribeck"`` or ``"sigmoid"``.
        armature: fit one rotor inertia per joint [kg m^2].
        payload: a link: fit a payload there with the arm's inertial parameters frozen at the robot's
            (load it with ``model=`` to freeze an identified arm).
        validate: logs to check on (not fitted).
        constrained: physically consistent (default) or plain least squares.
        weighted: weight each joint's rows by the inverse of its equation-error std (default;
            `pidrobust.identify.fit`), or every row alike.
        regularization: the pull towards the robot's inertial parameters (`Settings`).
        dead_band: |v| [rad/s] at or below which a joint's rows are left out of the fit.
        cutoff, rate, decimate: the preparation (`pidrobust.identify.preprocess.prepare`) [Hz, Hz, -].
        columns, drive_gains: how log files are read (`pidrobust.io.logs.read_log`).
        progress: called as ``progress(done, total)`` [samples] while the regressor is built.
        refine: None, or ``"closed-loop"``: refine the fit by the closed-loop output error
            (`pidrobust.identify.closed_loop`, DIDIM) on one log recorded under a known controller.
        spec: with ``refine``: the run the log was recorded in (a scenario spec dict, a TOML spec
            file or a `Scenario`): its law, gains, reference and timing (a log holds none of them).
        refine_iterations: with ``refine``: fits on simulated motion at most.

    Returns:
        An `Identification` (``refinement``: what the refinement did, or None).

    Raises:
        IdentificationError: the motion does not excite some parameter (named, with what would).
        ParameterError: bad settings, unreadable logs (the readers' errors).
    """
    if isinstance(robot, str | os.PathLike):
        from pidrobust.model.loader import load_robot

        robot = load_robot(robot)
    logs = list(logs) if isinstance(logs, list | tuple) else [logs]
    validate = list(validate) if isinstance(validate, list | tuple) else [validate]
    if not logs:
        raise ParameterError("identify needs at least one log to fit")
    settings = Settings(friction, armature, payload, constrained, regularization, dead_band, weighted=weighted)
    read = {"columns": columns, "drive_gains": drive_gains}
    scenario = _refine_scenario(refine, spec, logs)
    if scenario is not None:
        logs = [_joint_log(logs[0], robot, read)]
    fitted_in = [_samples(x, robot, cutoff, rate, decimate, "fit", read) for x in logs]
    checked_in = [_samples(x, robot, cutoff, rate, decimate, "validation", read) for x in validate]
    from threadpoolctl import threadpool_limits

    # one BLAS thread: the products here are small (p ~ 100 columns); OpenBLAS's threads spin and cost
    # 6x the CPU (20 000 Panda samples: 4.4 s CPU, 20 s wall with threads, 0.7 s and 4.3 s without,
    # on a loaded two-core VM)
    with threadpool_limits(1, user_api="blas"):
        fitted = fit(robot, [s for s, _, _ in fitted_in], settings, progress=progress)
        res = {"fit": residuals(fitted, robot, [s for s, _, _ in fitted_in], dead_band)}
        if checked_in:
            res["validation"] = residuals(fitted, robot, [s for s, _, _ in checked_in], dead_band)
    everything = fitted_in + checked_in
    notes = tuple(dict.fromkeys(n for _, _, ns in everything for n in ns))
    samples = {"fit": [s for s, _, _ in fitted_in], "validation": [s for s, _, _ in checked_in]}
    ident = Identification(robot, fitted, res, tuple(src for _, src, _ in everything), notes, samples)
    if scenario is None:
        return ident
    with threadpool_limits(1, user_api="blas"):
        prepared = {"cutoff": cutoff, "rate": rate, "decimate": decimate}
        return _refined(ident, logs[0], (spec, scenario), prepared, refine_iterations)


def _refined(ident: Identification, log, run: tuple, prepared: dict, iterations: int) -> Identification:
    """``ident`` refined on ``log`` by the closed-loop output error of ``run`` (the spec as given, its
    Scenario), its residuals recomputed."""
    from pidrobust.identify.closed_loop import refine_closed_loop

    spec, scenario = run
    fitted, refinement = refine_closed_loop(
        ident, log, spec, prepare_settings=prepared, iterations=iterations, scenario=scenario
    )
    dead_band = fitted.settings.dead_band
    samples = ident.samples
    res = {k: residuals(fitted, ident.robot, samples[k], dead_band) for k in samples if samples[k]}
    return Identification(ident.robot, fitted, res, ident.sources, ident.notes + refinement.notes, samples, refinement)


def _refine_scenario(refine, spec, logs):
    """The Scenario the refinement simulates (None without ``refine``); refuses what it cannot do."""
    if refine is None:
        if spec is not None:
            raise ParameterError(
                "spec (--spec) is the run the closed-loop refinement simulates: give refine='closed-loop' "
                "(--refine closed-loop) too"
            )
        return None
    from pidrobust.identify.closed_loop import REFINEMENTS, closed_loop_scenario

    if refine not in REFINEMENTS:
        raise ParameterError(f"unknown refinement {refine!r}; valid: {', '.join(REFINEMENTS)}")
    if len(logs) != 1:
        raise ParameterError(
            f"the closed-loop refinement simulates the one run a spec describes: give one log, got {len(logs)}"
        )
    return closed_loop_scenario(spec)


def _joint_log(item, robot, read):
    """The `JointLog` of a path or a JointLog (the refinement needs the log, not prepared Samples)."""
    from pidrobust.io.logs import JointLog, read_log

    if isinstance(item, JointLog):
        return item
    if isinstance(item, str | os.PathLike):
        return read_log(item, robot=robot, **read)
    raise ParameterError(
        f"the closed-loop refinement needs the log (a file path or a JointLog), got {type(item).__name__}"
    )


class _CallableModule(type(os)):
    """This package, callable: ``pidrobust.identify(logs, robot, ...)`` is `identify`."""

    def __call__(self, *args, **kwargs) -> Identification:
        return identify(*args, **kwargs)


import sys as _sys  # noqa: E402

_sys.modules[__name__].__class__ = _CallableModule

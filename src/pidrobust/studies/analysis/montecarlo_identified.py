"""Monte Carlo over an identified model's uncertainty (``analyze montecarlo --model DIR/model.toml``).

Each draw takes the identified armature [kg m^2], viscous [N m s/rad] and Coulomb [N m] friction
(the linear ``viscous-coulomb`` form the standard errors belong to) and payload mass [kg] from
independent normals about the identified values with the file's standard errors: a DIAGONAL
covariance, because a ``model.toml`` stores standard errors only, no covariance matrix. Draws
are clipped at 0 (physical values); the inertias of the bodies stay the identified ones, and the
payload keeps its identified centre of mass (a drawn mass changes the point mass only). Every
draw is a plant run under the robust PID gains designed on the nominal identified model
(`pidrobust.control.design`), through the same sweep as `monte_carlo`; the study reports per
joint the largest max|e| over the finished draws and the share of ALL draws whose max|e| / the
design's worst-corner prediction (the +-``confidence`` sigma box) is <= 1.5 (a draw that diverged
or that the stability check refused, e.g. a smaller drawn armature at a fixed ``dt``, counts as
not covered).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pidrobust._checks import MAX_RUNS, integer, scalar, work_size
from pidrobust._checks import seed as check_seed
from pidrobust.batch.runner import RunRecord
from pidrobust.exceptions import ParameterError
from pidrobust.model.identified import IdentifiedModel, read_identified
from pidrobust.studies.analysis import _common

#: Drawn parameters (per joint) and the model file's standard-error keys.
PARAMETERS = ("armature", "viscous", "coulomb")
#: max|e| / worst-corner prediction counted as covered (the identification issue's criterion).
RATIO = 1.5
#: Joints whose max|e| [rad] is below this are not counted against the ratio.
FLOOR = 1e-5


@dataclass(frozen=True)
class IdentifiedSample:
    """One drawn plant: armature [kg m^2], viscous [N m s/rad], coulomb [N m] (each (nv,)) and the
    payload mass [kg] (None: the model has no payload)."""

    index: int
    armature: tuple[float, ...]
    viscous: tuple[float, ...]
    coulomb: tuple[float, ...]
    payload_mass: float | None

    def row(self) -> dict:
        return _common.jsonable({k: getattr(self, k) for k in self.__dataclass_fields__})

    def spec(self, model: IdentifiedModel) -> dict:
        """The plant keys of this draw's scenario spec (the ``payload`` key adds the drawn mass minus
        the identified one, at the identified centre of mass)."""
        values = ",".join
        out = {
            "armature": list(self.armature),
            "friction": f"static:viscous={values(map(repr, self.viscous))},coulomb={values(map(repr, self.coulomb))}",
        }
        if self.payload_mass is not None and self.payload_mass != model.payload["mass"]:
            com = ",".join(repr(float(x)) for x in model.payload["com"])
            out["payload"] = f"{model.payload['link']}:{self.payload_mass - model.payload['mass']!r}@{com}"
        return out


def nominal(model: IdentifiedModel) -> dict:
    """The identified values the draws centre on: armature, viscous, coulomb (nv,), payload_mass."""
    linear = model.friction.get("viscous-coulomb", {})
    nv = len(model.joints)
    return {
        "armature": np.asarray(model.armature, dtype=float),
        "viscous": np.asarray(linear.get("viscous", np.zeros(nv)), dtype=float),
        "coulomb": np.asarray(linear.get("coulomb", np.zeros(nv)), dtype=float),
        "payload_mass": None if model.payload is None else float(model.payload["mass"]),
    }


def draw_identified(model: IdentifiedModel, n: int, seed: int = 0) -> list[IdentifiedSample]:
    """``n`` seeded draws (the same seed gives the same draws) from the diagonal normal of the
    model's standard errors, clipped at 0.

    Raises:
        ParameterError: the model file gives no standard errors (named, in one line).
    """
    n = integer(n, "samples", minimum=1)
    if not any(k in model.se for k in (*PARAMETERS, "payload_mass")):
        raise ParameterError(
            f"model file {model.path!r} gives no standard errors (se); --model of analyze montecarlo needs "
            "them: write it again with pidrobust identify"
        )
    centre = nominal(model)
    nv = len(model.joints)
    rng = np.random.default_rng(np.random.SeedSequence(check_seed(seed), spawn_key=(35,)))
    out = []
    for i in range(n):
        drawn = {
            k: np.maximum(centre[k] + model.se.get(k, np.zeros(nv)) * rng.standard_normal(nv), 0.0) for k in PARAMETERS
        }
        z = float(rng.standard_normal())
        mass = None
        if centre["payload_mass"] is not None:
            mass = max(centre["payload_mass"] + model.se.get("payload_mass", 0.0) * z, 0.0)
        out.append(IdentifiedSample(i, *(tuple(float(x) for x in drawn[k]) for k in PARAMETERS), mass))
    return out


def identified_monte_carlo(
    robot: str,
    model_path: str,
    samples: int = 8,
    *,
    duration: float = 2.0,
    dt: float | None = None,
    confidence: float = 3.0,
    torque_limit="urdf",
    seed: int = 0,
    executor=None,
    progress=None,
    **spec_keys,
):
    """The robust PID designed on the identified model, run on ``samples`` plants drawn from the
    identification's standard errors (see the module doc).

    Args:
        robot: the robot source the model was identified on; model_path: its ``model.toml``;
        duration [s]; dt [s] (None: the spec's default); confidence: the design box half-width
        [standard errors]; torque_limit: as the spec's; seed; executor, progress: as `monte_carlo`'s;
        spec_keys: further scenario-spec keys of the design and every run (``lock_fingers``,
            ``lock``, ``trajectory``, ...; the drawn keys ``armature``, ``friction`` and ``payload``
            are the draws').

    Returns:
        A `MonteCarloStudy` (controller ``robust-pid``) whose ``settings["model"]`` holds the
        nominal values, standard errors, the draws, the predictions [rad] (nv,) and per joint the
        largest max|e| [rad] over the finished draws and the share of all draws with max|e| / worst
        corner <= 1.5 (unfinished draws not covered), and the count of each run status.
    """
    from pidrobust.batch.sweep import run_sweep
    from pidrobust.io.scenario_spec import build_scenario
    from pidrobust.studies.analysis.montecarlo import MonteCarloStudy

    model = read_identified(model_path)
    samples = integer(samples, "samples", minimum=1)
    work_size(samples, MAX_RUNS, "the Monte Carlo runs (samples)", "use fewer samples")
    drawn = draw_identified(model, samples, seed)
    base = {"robot": robot, **spec_keys, "model": str(model_path), "duration": scalar(duration, "duration [s]")}
    base.update(torque_limit=torque_limit, confidence=scalar(confidence, "confidence", positive=True))
    if dt is not None:
        base["dt"] = scalar(dt, "dt [s]", positive=True)
    _, design = build_scenario(base, with_design=True)
    if design is None or design.predicted_error_box is None:
        raise ParameterError(f"model file {model.path!r}: the design gives no worst-corner prediction")
    gains = _common.jsonable(design.gains())
    points = [{**base, "controller": "robust-pid", **gains, **s.spec(model)} for s in drawn]
    rows = run_sweep(points, executor=executor, progress=progress).rows
    records = [RunRecord.from_row(row, i) for i, row in enumerate(rows)]
    settings = {
        "robot": robot,
        "samples": samples,
        "duration_s": float(duration),
        "seed": int(seed),
        "gains": {"robust-pid": gains},
        "model": _model_report(model, drawn, records, design),
    }
    return MonteCarloStudy(tuple(drawn), ("robust-pid",), {"robust-pid": records}, settings=settings)


def _model_report(model: IdentifiedModel, drawn, records, design) -> dict:
    """Settings' ``model`` entry: what was drawn and how the runs compare with the predictions."""
    box = np.asarray(design.predicted_error_box, dtype=float)
    ok = np.array([r.ok for r in records])
    actual = np.array([r.metrics.max_abs_error if r.ok else np.full(box.size, np.nan) for r in records])
    with np.errstate(invalid="ignore"):  # a run that did not finish (nan) is not covered
        covered = ok[:, None] & ((actual / box <= RATIO) | (actual <= FLOOR))
    statuses = [r.status for r in records]
    return _common.jsonable(
        {
            "file": model.path,
            "covariance": "diagonal (the model file stores standard errors only)",
            "nominal": nominal(model),
            "se": model.se,
            "draws": [s.row() for s in drawn],
            "confidence": design.confidence,
            "predicted_error": design.predicted_error,
            "predicted_error_box": box,
            "finished": int(ok.sum()),
            "statuses": {k: statuses.count(k) for k in sorted(set(statuses))},
            "actual_max_abs_error": np.nanmax(actual[ok], axis=0) if ok.any() else None,
            "worst_ratio": np.nanmax(actual[ok] / box, axis=0) if ok.any() else None,
            "share_within_1_5": covered.mean(axis=0),
            "draws_within_1_5_every_joint": int(np.all(covered, axis=1).sum()),
        }
    )

"""Choosing gamma: the largest gamma of a sweep whose error meets a target within the torque limit.

The error grows with gamma and the (noise-driven) torque need shrinks, so the feasible gammas form
an interval; `select_gamma` returns its upper end (the softest gains: the most sampling and
noise margin), refined by bisection between grid points, or says that no gamma meets both.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pidrobust._checks import integer, scalar
from pidrobust.exceptions import ParameterError
from pidrobust.studies.analysis import _common
from pidrobust.studies.analysis.gamma import ERROR_METRICS, GammaPoint, GammaSweep, gamma_sweep


@dataclass(frozen=True)
class GammaSelection:
    """The answer to "which gamma meets my error target within the torque limit?".

    Attributes:
        found: a gamma meets both; gamma: the largest such gamma found (the softest gains: the
            most sampling and noise margin), refined by bisection between grid points; None if
            none does.
        point: the simulated point of ``gamma`` (None if not found).
        closest: when none meets both, the point nearest to meeting them (smallest worst ratio
            of error / target and peak torque / limit over the joints); else None.
        feasible: the grid gammas that meet both.
        tried: the points simulated between grid gammas by the refinement.
        target_error [rad or rad s^0.5], metric, torque_limit [N m] (nv,): the request.
        message: one sentence saying what was found.
    """

    found: bool
    gamma: float | None
    point: GammaPoint | None
    closest: GammaPoint | None
    feasible: tuple[float, ...]
    target_error: float
    metric: str
    torque_limit: np.ndarray
    message: str
    tried: tuple[GammaPoint, ...] = ()

    def summary(self) -> dict:
        return _common.jsonable(
            {
                "found": self.found,
                "gamma": self.gamma,
                "point": None if self.point is None else self.point.row(),
                "closest": None if self.closest is None else self.closest.row(),
                "feasible_grid_gammas": list(self.feasible),
                "tried": [p.row() for p in self.tried],
                "target_error": self.target_error,
                "metric": self.metric,
                "torque_limit": self.torque_limit,
                "message": self.message,
            }
        )


def _meets(p: GammaPoint, target: float, metric: str, limit: np.ndarray) -> bool:
    return p.status == "ok" and p.error(metric) <= target and bool(np.all(p.peak_torque <= limit))


def _violation(p: GammaPoint, target: float, metric: str, limit: np.ndarray) -> float:
    if p.status != "ok":
        return math.inf
    return max(p.error(metric) / target, float(np.max(p.peak_torque / limit)))


def select_gamma(
    target_error: float,
    torque_limit="urdf",
    *,
    sweep: GammaSweep | None = None,
    metric: str = "max_abs_error",
    refine: int = 4,
    **sweep_options,
) -> GammaSelection:
    """The largest gamma whose simulated error meets ``target_error`` with peak torque within ``torque_limit``.

    Args:
        target_error: the bound on the worst joint's ``metric`` (> 0) [rad for max_abs_error and
            norm2, rad s^0.5 for l2].
        torque_limit: ``"urdf"``, values [N m] or None (no torque limit).
        sweep: a `gamma_sweep` result to choose from (else one is run with ``sweep_options``).
        metric: one of `ERROR_METRICS`.
        refine: bisection steps (in log gamma) between the largest feasible grid gamma and the
            next, infeasible one; each step is one more simulation with the sweep's settings.

    Returns:
        A `GammaSelection`; ``found`` is False with a message and the closest point when
        no gamma of the sweep meets both.
    """
    if metric not in ERROR_METRICS:
        raise ParameterError(f"unknown error metric {metric!r}; valid: {', '.join(ERROR_METRICS)}")
    target = scalar(target_error, "target_error", positive=True)
    refine = integer(refine, "refine (bisection steps)", minimum=0)
    if sweep is None:
        sweep = gamma_sweep(torque_limit=torque_limit, **sweep_options)
    elif sweep_options:
        raise ParameterError(f"give either sweep= or sweep options, not both (got {sorted(sweep_options)})")
    limit = _as_limit(torque_limit, sweep)
    points = list(sweep.points)
    sweeper = sweep.sweeper
    steps = refine if sweeper is not None else 0
    feasible = [p for p in points if _meets(p, target, metric, limit)]
    unit = "rad s^0.5" if metric == "l2" else "rad"
    best = max(feasible, key=lambda p: p.gamma) if feasible else None
    tried: list[GammaPoint] = []
    if best is None and steps:
        # the error grows with gamma and the torque need shrinks: between a grid point that only
        # misses the torque limit and its neighbour that only misses the error target, a gamma
        # may meet both
        best, steps = _search_between(points, target, metric, limit, sweeper, steps, tried)
    if best is None:
        closest = min(points + tried, key=lambda p: _violation(p, target, metric, limit))
        reason = _why(closest, target, metric, limit, unit)
        between = f" (and {len(tried)} gammas between grid points)" if tried else ""
        message = (
            f"no gamma in [{points[0].gamma:.4g}, {points[-1].gamma:.4g}]{between} meets {metric} <= {target:.4g} "
            f"{unit} with |tau| <= {_fmt(limit)} N m; the closest is gamma = {closest.gamma:.4g} ({reason})"
        )
        return GammaSelection(False, None, None, closest, (), target, metric, limit, message, tuple(tried))
    above = [p for p in points if p.gamma > best.gamma]
    if above and steps > 0:
        lo, hi = best, above[0]
        for _ in range(steps):
            mid = sweeper.run([math.sqrt(lo.gamma * hi.gamma)])[0]
            tried.append(mid)
            lo, hi = (mid, hi) if _meets(mid, target, metric, limit) else (lo, mid)
        best = lo
    grid = ", ".join(f"{p.gamma:.4g}" for p in feasible) or "none (found between grid points)"
    message = (
        f"gamma = {best.gamma:.4g} meets {metric} <= {target:.4g} {unit} ({best.error(metric):.3g}) with peak torque "
        f"{_fmt(best.peak_torque)} <= {_fmt(limit)} N m; grid gammas meeting both: {grid}"
    )
    return GammaSelection(
        True, best.gamma, best, None, tuple(p.gamma for p in feasible), target, metric, limit, message, tuple(tried)
    )


def _search_between(points, target, metric, limit, sweeper, steps, tried) -> tuple[GammaPoint | None, int]:
    """Bisect the first adjacent pair (torque-only miss, error-only miss); returns (meeting point or None, steps left).

    Every simulated point is appended to ``tried``."""
    for a, b in zip(points, points[1:], strict=False):
        if a.status != "ok" or b.status != "ok":
            continue
        a_error_ok = a.error(metric) <= target
        b_torque_ok = bool(np.all(b.peak_torque <= limit))
        if not (a_error_ok and b_torque_ok):
            continue
        lo, hi = a, b  # lo misses the torque limit, hi misses the error target
        while steps > 0:
            steps -= 1
            mid = sweeper.run([math.sqrt(lo.gamma * hi.gamma)])[0]
            tried.append(mid)
            if _meets(mid, target, metric, limit):
                return mid, steps
            error_ok = mid.status == "ok" and mid.error(metric) <= target
            torque_ok = mid.status == "ok" and bool(np.all(mid.peak_torque <= limit))
            if error_ok and not torque_ok:
                lo = mid
            elif torque_ok and not error_ok:
                hi = mid
            else:
                return None, steps  # misses both: the two requirements do not overlap here
        return None, steps
    return None, steps


def _as_limit(torque_limit, sweep: GammaSweep) -> np.ndarray:
    """Per-joint limits [N m] (inf where none), as the simulator parses them."""
    from pidrobust.plant.limits import parse_torque_limit

    nv = len(sweep.joint_names)
    limit = parse_torque_limit(torque_limit, nv, sweep.effort_limit, no_effort_limit_is_unlimited=True)
    return np.full(nv, np.inf) if limit is None else limit


def _why(p: GammaPoint, target, metric, limit, unit) -> str:
    if p.status != "ok":
        return f"{p.status}: {p.message}"
    parts = [f"{metric} = {p.error(metric):.3g} {unit} vs target {target:.3g}"]
    parts.append(f"peak torque {_fmt(p.peak_torque)} vs limit {_fmt(limit)} N m")
    return "; ".join(parts)


def _fmt(x) -> str:
    return "[" + ", ".join(f"{v:.3g}" for v in np.asarray(x, dtype=float)) + "]"

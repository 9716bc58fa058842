"""`Result` of a simulation, its `TrackingMetrics`, and lossless save / load.

Arrays are time-first: ``t`` is (T,) [s]; ``q``, ``v``, ``q_ref``, ``v_ref``, ``a_ref``, ``tau``,
``tau_friction``, ``tau_disturbance`` are (T, nv). Sample i holds the state at ``t[i]`` and the
torques applied from ``t[i]`` for one physics step. A simulated Result's arrays are read-only
views of the run's log (the rows of a batch share one time axis per log length); ``np.array(x)``
gives a copy to edit.
"""

from __future__ import annotations

import csv
import json
import math
import os
import zipfile
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from pidrobust._files import atomic_write, input_file
from pidrobust.exceptions import ParameterError, ResultFileError

ARRAYS = ("t", "q", "v", "q_ref", "v_ref", "a_ref", "tau", "tau_friction", "tau_disturbance", "torque_limit")
_FORMAT = "pidrobust-result-1"


@dataclass(frozen=True)
class TrackingMetrics:
    """Per-joint tracking metrics, each shape (nv,).

    Attributes:
        max_abs_error: max |e| over the logged samples [rad].
        norm2: the paper's "2 norm": sqrt(sum of e^2 over the logged samples) [rad]; it depends on
            the log interval (``log_interval``).
        l2: sqrt(integral of e^2 dt) [rad s^0.5], independent of the sampling (rectangle rule).
        rms_error: sqrt(mean e^2) [rad].
        peak_torque: max |tau| [N m]; rms_torque: sqrt(mean tau^2) [N m].
        saturated_fraction: fraction of samples at the torque limit (0 without a limit).
        log_interval: spacing of the samples [s].
        diverged: None for a run that ran to its end; for the partial run of one that diverged
            (`Result.diverged`) ``{"time": [s], "step": int, "reason": str}``: the metrics cover
            the log up to there only.
    """

    max_abs_error: np.ndarray
    norm2: np.ndarray
    l2: np.ndarray
    rms_error: np.ndarray
    peak_torque: np.ndarray
    rms_torque: np.ndarray
    saturated_fraction: np.ndarray
    log_interval: float
    diverged: dict | None = None

    def to_dict(self) -> dict:
        """Plain data (lists of floats); ``diverged`` only when the run diverged."""
        out = {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in asdict(self).items()}
        if out["diverged"] is None:
            del out["diverged"]
        return out

    def __str__(self) -> str:
        """Per joint max |e| [rad] and peak torque [N m], and the divergence when the run diverged."""
        line = f"max|e| {np.round(self.max_abs_error, 6).tolist()} rad, peak tau {np.round(self.peak_torque, 4).tolist()} N m"
        return line if self.diverged is None else f"{divergence_note(self.diverged)}; {line}"

    @classmethod
    def from_dict(cls, data: dict) -> TrackingMetrics:
        """The inverse of `to_dict` (lists become float arrays)."""
        return cls(**{k: (np.array(v, dtype=float) if isinstance(v, list) else v) for k, v in data.items()})

    def to_json(self, **kwargs) -> str:
        return json.dumps(self.to_dict(), **kwargs)


@dataclass(frozen=True, eq=False)
class Result:
    """The logged run of one scenario.

    Attributes:
        t, q, v, q_ref, v_ref, a_ref, tau, tau_friction, tau_disturbance: see the module doc.
        torque_limit: the applied torque limit [N m], shape (nv,), ``inf`` where none.
        joint_names: names of the nv joints.
        settings: the scenario's settings (JSON-friendly dict).
        log_interval: spacing of the samples [s].
        warnings: settings of the scenario that did nothing on some joints, one line each
            (`pidrobust.sim.no_effect.scenario_warnings`).
        diverged: None for a run that reached its end; the partial Result a `SimulationDiverged`
            carries (``partial_result``) holds ``{"time": [s], "step": int, "reason": str}``:
            saved in its file, read back by `load`, passed to its `metrics`.
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    q_ref: np.ndarray
    v_ref: np.ndarray
    a_ref: np.ndarray
    tau: np.ndarray
    tau_friction: np.ndarray
    tau_disturbance: np.ndarray
    torque_limit: np.ndarray
    joint_names: tuple[str, ...]
    settings: dict = field(default_factory=dict)
    log_interval: float = 0.0
    warnings: tuple[str, ...] = ()
    diverged: dict | None = None

    @property
    def status(self) -> str:
        """``"diverged"`` for the partial log of a run that diverged (`diverged`), else ``"ok"``."""
        return "ok" if self.diverged is None else "diverged"

    def with_divergence(self, time: float, step: int, reason: str) -> Result:
        """This Result marked as the partial log of a run that diverged at ``time`` [s], physics step
        ``step``, for ``reason`` (what `SimulationDiverged` says)."""
        return replace(self, diverged={"time": float(time), "step": int(step), "reason": str(reason)})

    @property
    def error(self) -> np.ndarray:
        """Tracking error e = q_ref - q [rad], shape (T, nv)."""
        return self.q_ref - self.q

    @property
    def nv(self) -> int:
        return self.q.shape[1]

    def metrics(self, after: float = 0.0) -> TrackingMetrics:
        """Per-joint metrics of the logged run (see `TrackingMetrics`).

        Args:
            after: a start-up window [s] >= 0: only the samples at ``t >= after`` count (the robust
                PID's start-up sag while its integral builds up gravity stays out of the figures).
        """
        after = float(after)
        if not (math.isfinite(after) and after >= 0.0):
            raise ParameterError(f"metrics 'after' must be a start-up window [s] >= 0, got {after!r}")
        keep = self.t >= after - 1e-12
        if after > 0.0 and not keep.any():
            last = float(self.t[-1]) if len(self.t) else 0.0
            raise ParameterError(
                f"metrics 'after' = {after:g} s leaves no sample: the log ends at t = {last:g} s; "
                "give a start-up window shorter than the run"
            )
        e = self.error[keep]
        tau = self.tau[keep]
        n = max(e.shape[0], 1)
        at_limit = np.abs(tau) >= self.torque_limit * (1 - 1e-12)
        return TrackingMetrics(
            max_abs_error=np.abs(e).max(axis=0, initial=0.0),
            norm2=np.sqrt((e**2).sum(axis=0)),
            l2=np.sqrt((e**2).sum(axis=0) * self.log_interval),
            rms_error=np.sqrt((e**2).sum(axis=0) / n),
            peak_torque=np.abs(tau).max(axis=0, initial=0.0),
            rms_torque=np.sqrt((tau**2).sum(axis=0) / n),
            saturated_fraction=at_limit.sum(axis=0) / n,
            log_interval=float(self.log_interval),
            diverged=None if self.diverged is None else dict(self.diverged),
        )

    # ------------------------------------------------------------------ files
    def save(self, path: str | os.PathLike) -> Path:
        """Write a lossless ``.npz`` (atomically: temporary file, then rename). Returns the path."""
        path = Path(path)
        if path.is_dir():
            raise ResultFileError(f"{str(path)!r} is a directory; give a file name, e.g. {str(path / 'run.npz')!r}")
        if path.suffix != ".npz":
            path = path.with_suffix(path.suffix + ".npz") if path.suffix else path.with_suffix(".npz")
        meta = {
            "format": _FORMAT,
            "joint_names": list(self.joint_names),
            "settings": self.settings,
            "log_interval": self.log_interval,
            "warnings": list(self.warnings),
            "diverged": self.diverged,
        }
        arrays = {name: getattr(self, name) for name in ARRAYS}

        def write(f):
            np.savez(f, meta=np.array(json.dumps(meta, default=_json_numpy)), **arrays)

        atomic_write(path, write, binary=True)
        return path

    @classmethod
    def load(cls, path: str | os.PathLike) -> Result:
        """Read a file written by `save`."""
        path = input_file(path, "result file", "a .npz file written by Result.save", ResultFileError)
        try:
            with np.load(path, allow_pickle=False) as data:
                meta = json.loads(str(data["meta"]))
                arrays = {name: np.array(data[name]) for name in ARRAYS}
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as exc:  # a truncated or foreign file
            raise ResultFileError(
                f"{str(path)!r} is not a pidrobust result file ({exc}); write one with Result.save"
            ) from None
        if meta.get("format") != _FORMAT:
            raise ResultFileError(f"{str(path)!r} has format {meta.get('format')!r}, expected {_FORMAT!r}")
        return cls(
            **arrays,
            joint_names=tuple(meta["joint_names"]),
            settings=meta["settings"],
            log_interval=float(meta["log_interval"]),
            warnings=tuple(meta.get("warnings", ())),
            diverged=meta.get("diverged"),
        )

    def to_csv(self, path: str | os.PathLike) -> Path:
        """Write one row per sample: t, then q, v, q_ref, v_ref, tau, tau_friction, tau_disturbance per joint."""
        path = Path(path)
        groups = ("q", "v", "q_ref", "v_ref", "a_ref", "tau", "tau_friction", "tau_disturbance")
        header = ["t"] + [f"{g}[{name}]" for g in groups for name in self.joint_names]
        table = np.column_stack([self.t] + [getattr(self, g) for g in groups])

        def write(f):
            writer = csv.writer(f)
            writer.writerow(header)
            writer.writerows(table.tolist())

        atomic_write(path, write)
        return path


def divergence_note(diverged: dict) -> str:
    """``DIVERGED at t = ... s (step ...): reason; the log ends there`` of a `Result.diverged`."""
    return (
        f"DIVERGED at t = {diverged['time']:.6g} s (step {diverged['step']}): {diverged['reason']}; "
        "the log and its metrics end there"
    )


def _json_numpy(obj):
    """NumPy scalars / arrays in the settings (e.g. ``log_every=np.int64(10)`` from a sweep grid) as JSON values."""
    if isinstance(obj, np.generic | np.ndarray):
        return obj.tolist()
    raise TypeError(f"setting {obj!r} of type {type(obj).__name__} cannot be saved as JSON")

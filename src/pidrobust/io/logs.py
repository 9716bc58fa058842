"""A robot's log as a `JointLog`: the one entry `read_log` for every format.

Formats, chosen by the path (then by the content):

- a **CSV** file (``.csv``, ``.tsv``, ``.txt``, or any text): a header matched by joint name, or a
  ``columns`` layout / map (`pidrobust.io.log_columns`);
- an **.npz** of arrays ``t, q, dq`` (or ``v``), ``tau`` (or ``effort`` / ``current``), optional
  ``joint_names`` (`pidrobust.io.log_readers.read_npz`);
- a **result file** of the toolkit (``Result.save``): a simulated run is a log;
- a **ROS 2 bag**: a rosbag2 folder (sqlite3 or MCAP, with ``metadata.yaml``), a file in one, or
  a bare ``.mcap``; or a ROS 1 ``.bag`` file (`pidrobust.io.log_bags`).

Then, whatever the format: motor current becomes torque with the drive gains; the joints are
matched to the robot's by name (any order; joints the robot does not have are left out) or, for
columns that do not name them, taken in the robot's order; the rows pass the checks of
`pidrobust.io.log_checks` (NaN / inf, time going back, repeated stamps, too few rows, gaps,
degrees); time starts at 0. Every repair is said in ``notes``.
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pidrobust._checks import per_joint
from pidrobust.exceptions import DimensionError, LogFileError, ParameterError
from pidrobust.io import log_checks
from pidrobust.io.log_bags import bag_files, read_bag
from pidrobust.io.log_columns import RawLog
from pidrobust.io.log_readers import is_result, read_csv, read_npz, read_result

__all__ = ["JointLog", "read_log"]

_TEXT = (".csv", ".tsv", ".txt", ".dat")


@dataclass(frozen=True, eq=False)
class JointLog:
    """A log of one motion of an arm, checked and in the robot's joint order.

    Attributes:
        t: time [s], shape (N,), strictly increasing, starting at 0 (as logged: not uniform).
        q: joint positions [rad] (or [m]), shape (N, nv).
        v: joint velocities [rad/s], shape (N, nv), or None when the log has none.
        tau: joint torques [N m], shape (N, nv) (drive gain x current for a current log).
        joint_names: the nv joint names (the robot's, in its order, when a robot was given).
        source: the file (or bag folder) read.
        sha256: SHA-256 of the file's bytes (a bag folder: of its metadata and storage files).
        notes: what was done, one line each: the format and column mapping, units, rows dropped,
            stale rows and time jitter.
        rate: the file's median sample rate [Hz] (1 / the median time step), kept by the parts
            of `pidrobust.identify.preprocess.split_by_time`: the default rate of its grid.
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray | None
    tau: np.ndarray
    joint_names: tuple[str, ...]
    source: str = ""
    sha256: str = ""
    notes: tuple[str, ...] = ()
    rate: float = 0.0

    def __post_init__(self):
        n = np.shape(self.t)
        shapes = {"q": np.shape(self.q), "tau": np.shape(self.tau), "v": None if self.v is None else np.shape(self.v)}
        if len(n) != 1 or len(shapes["q"]) != 2 or shapes["q"][0] != n[0]:
            raise DimensionError(f"JointLog: t must be (N,) and q (N, nv), got {n} and {shapes['q']}")
        bad = {k: x for k, x in shapes.items() if x is not None and x != shapes["q"]}
        if bad or len(self.joint_names) != shapes["q"][1]:
            raise DimensionError(
                f"JointLog: q is {shapes['q']}, {bad or ''} {len(self.joint_names)} joint names: all must match (N, nv)"
            )

    @property
    def nv(self) -> int:
        return self.q.shape[1]

    @property
    def duration(self) -> float:
        """The time the log spans [s]: the last time stamp minus the first."""
        return float(self.t[-1] - self.t[0])


def _sha256(files: list[Path]) -> str:
    digest = hashlib.sha256()
    for f in files:
        with open(f, "rb") as handle:
            for block in iter(lambda h=handle: h.read(1 << 20), b""):
                digest.update(block)
    return digest.hexdigest()


def _is_bag(path: Path) -> bool:
    if path.is_dir():
        return (path / "metadata.yaml").is_file()
    return path.suffix in (".mcap", ".db3", ".bag")


def _read_raw(path: Path, names, columns) -> tuple[RawLog, list[Path]]:
    """Dispatch on the path: a bag, an npz (result file or arrays), else CSV text."""
    if _is_bag(path):
        folder = path.parent if path.suffix == ".db3" else path
        if path.suffix == ".db3" and not (folder / "metadata.yaml").is_file():
            raise LogFileError(f"{path}: a .db3 file without the bag's metadata.yaml beside it; give the bag folder")
        return read_bag(folder, names=names, columns=columns), bag_files(folder)
    if path.is_dir():
        raise LogFileError(
            f"{path} is a folder but not a ROS 2 bag (no metadata.yaml); give a log file or a bag folder"
        )
    with open(path, "rb") as f:
        zipped = f.read(4) == b"PK\x03\x04"
    if zipped or path.suffix == ".npz":
        if is_result(path):
            return read_result(path), [path]
        return read_npz(path, columns=columns), [path]
    return read_csv(path, names=names, columns=columns), [path]


def _torque(raw: RawLog, source: str, drive_gains) -> tuple[np.ndarray, list[str], str]:
    """The torque [N m] (N, k): the logged one, or drive gain x current; its column labels and a note."""
    sig = raw.signals
    if drive_gains is None:
        if "tau" in sig:
            return sig["tau"], raw.labels["tau"], ""
        if "current" in sig:
            raise LogFileError(
                f"{source}: the log has motor current ({raw.labels['current'][0]}, ...) but no torque: give the "
                "drive gains [N m/A] per joint (drive_gains, --drive-gains 1,2,...) to turn it into torque"
            )
        found = ", ".join(sorted(sig)) or "none"
        raise LogFileError(
            f"{source}: no torque or current column (roles found: {found}); name them tau_<joint> / <joint>_effort / "
            "current_<joint>, or give columns (e.g. 't,q:6,dq:6,tau:6')"
        )
    role = "current" if "current" in sig else "tau" if "tau" in sig else None
    if role is None:
        raise LogFileError(f"{source}: drive gains given but no current (or effort) column; roles found: {sorted(sig)}")
    k = sig[role].shape[1]
    if isinstance(drive_gains, str):  # the command line's --drive-gains 1,2,...
        try:
            drive_gains = [float(x) for x in drive_gains.split(",")]
        except ValueError:
            raise LogFileError(f"--drive-gains {drive_gains!r}: give numbers [N m/A] separated by commas") from None
    gains = per_joint(drive_gains, "drive_gains [N m/A]", positive=True).reshape(-1)
    if gains.size not in (1, k):
        raise LogFileError(f"{source}: {gains.size} drive gains for {k} joints; give one gain [N m/A] per joint")
    note = f"torque = drive gain x {'current' if role == 'current' else 'effort (read as current [A])'} "
    note += f"({', '.join(f'{g:g}' for g in np.broadcast_to(gains, (k,)))} N m/A)"
    if role == "current" and "tau" in sig:
        note += "; the torque columns are not used"
    return sig[role] * gains, raw.labels[role], note


def _match(raw: RawLog, source: str, robot) -> tuple[list[int] | None, tuple[str, ...], list[str]]:
    """Columns of each of the robot's joints (None: as they are) and the joint names."""
    k = raw.signals["q"].shape[1]
    if robot is None:
        return None, raw.names or tuple(f"joint{j + 1}" for j in range(k)), []
    names = tuple(robot.joint_names)
    if raw.names is None:
        if k != len(names):
            raise LogFileError(
                f"{source}: {k} position columns, the robot {robot.name!r} has {len(names)} joints "
                f"({', '.join(names)}); give one column per joint, in this order, or name them"
            )
        return None, names, []
    missing = [n for n in names if n not in raw.names]
    if missing:
        raise LogFileError(
            f"{source}: the log's joints {list(raw.names)} lack the robot {robot.name!r}'s joints {missing} "
            f"(its joints: {list(names)}); rename the columns or lock the joints the log does not have"
        )
    cols = [raw.names.index(n) for n in names]
    notes = []
    extra = [n for n in raw.names if n not in names]
    if extra:
        notes.append(f"joints not in the robot left out: {', '.join(extra)}")
    if cols != sorted(cols):
        notes.append(f"columns reordered to the robot's joint order ({', '.join(names)})")
    return cols, names, notes


def _finish(raw: RawLog, source: str, robot, drive_gains, max_gap: float) -> dict:
    if "q" not in raw.signals:
        raise LogFileError(
            f"{source}: no joint position column (roles found: {sorted(raw.signals) or 'none'}); "
            "name them q_<joint> / <joint>_pos, or give columns"
        )
    tau, tau_labels, note = _torque(raw, source, drive_gains)
    raw.signals = {"q": raw.signals["q"], "tau": tau, **({"v": raw.signals["v"]} if "v" in raw.signals else {})}
    raw.labels = {"q": raw.labels["q"], "tau": tau_labels, **({"v": raw.labels["v"]} if "v" in raw.signals else {})}
    raw.notes += [note] if note else []
    shapes = {role: x.shape[1] for role, x in raw.signals.items()}
    if len(set(shapes.values())) != 1:
        raise LogFileError(
            f"{source}: columns per joint differ between roles: {shapes}; give one column per joint each"
        )
    cols, names, notes = _match(raw, source, robot)
    if cols is not None:
        raw.signals = {role: x[:, cols] for role, x in raw.signals.items()}
        raw.labels = {role: [x[c] for c in cols] for role, x in raw.labels.items()}
    raw.notes += notes
    log_checks.check_rows(len(raw.t), source)
    log_checks.drop_nonfinite(raw, source)
    log_checks.check_time(raw, source)
    log_checks.check_rows(len(raw.t), source, what="rows left after the checks")
    raw.notes += log_checks.time_steps(raw.t, source, max_gap)
    q, v = raw.signals["q"], raw.signals.get("v")
    limits = (
        (robot.lower_position_limit[: len(names)], robot.upper_position_limit[: len(names)]) if robot else (None, None)
    )
    raw.notes += log_checks.check_units(raw.t, q, v, names, source, *limits)
    if v is None:
        raw.notes.append("no velocity column: v = None (prepare differentiates q)")
    stale = int(log_checks.stale_rows(q).sum())
    if stale:
        raw.notes.append(
            f"{stale} rows ({100 * stale / len(q):.1f} %) repeat the previous row's q exactly (stale samples; prepare drops them)"
        )
    if raw.t[0] != 0.0:
        raw.notes.append(f"time shifted by {-raw.t[0]:.9g} s to start at 0")
    rate = float(f"{1.0 / float(np.median(np.diff(raw.t))):.12g}")  # 1000.0, not 1000.0000000005542
    return {"t": raw.t - raw.t[0], "q": q, "v": v, "tau": raw.signals["tau"], "joint_names": names, "rate": rate}


def read_log(
    path: str | os.PathLike,
    *,
    robot=None,
    columns=None,
    drive_gains=None,
    max_gap: float = log_checks.MAX_GAP,
) -> JointLog:
    """Read a log of an arm's motion (see the module doc for the formats and checks).

    Args:
        path: a CSV / npz / result file, a ROS 2 bag (folder or ``.mcap``) or a ROS 1 ``.bag``.
        robot: the `Robot` the log is of: its joint names order the columns and its position
            limits catch degrees; None: the log's own names and order, no range check.
        columns: a layout (``"t,q:6,dq:6,tau:6"``) or a map (``"t=stamp,q=pos_{joint}"`` or a
            dict), see `pidrobust.io.log_columns`; None: the header's spellings.
        drive_gains: per joint [N m/A], shape (nv,) in the robot's order (or one number):
            tau = gain x current (the current column, else the effort / torque column read as current).
        max_gap: the largest time step accepted, in median steps.

    Raises:
        LogFileError (a ParameterError): a missing or unreadable file, and every refusal of
            `pidrobust.io.log_checks`; the message names the file, the column or joint, and what to do.
    """
    path = Path(path)
    source = str(path)
    if not path.exists():
        raise LogFileError(f"log file {source!r} does not exist")
    try:
        max_gap = float(max_gap)
    except (TypeError, ValueError):
        raise ParameterError(f"max_gap must be a number of median time steps, got {max_gap!r}") from None
    names = tuple(robot.joint_names) if robot is not None else None
    try:
        raw, files = _read_raw(path, names, columns)
    except OSError as exc:
        raise LogFileError(f"cannot read log file {source!r}: {exc.strerror or exc}") from None
    fields = _finish(raw, source, robot, drive_gains, max_gap)
    return JointLog(**fields, source=source, sha256=_sha256(files), notes=tuple(raw.notes))

"""ROS bags as logs: rosbag2 folders (sqlite3 ``.db3`` or MCAP, with ``metadata.yaml``), bare
``.mcap`` files and ROS 1 ``.bag`` files, read with the `rosbags` package (no ROS installation
needed).

The log is the ``sensor_msgs/msg/JointState`` topic (``topic=...`` in ``columns`` picks one when a
bag has several): ``position`` [rad], ``velocity`` [rad/s] (absent when every message leaves it
empty), ``effort`` [N m] (or the motor current [A] with drive gains). Each message names its joints:
they are matched to the robot's by name, in any order; messages that lack one of the robot's
joints (a gripper's own messages) are skipped and counted. Time is the messages' header stamp
(messages recorded out of the order of their stamps are sorted by stamp, and counted), or the time
the bag recorded them when the stamps are zero.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pidrobust.exceptions import LogFileError
from pidrobust.io.log_columns import RawLog, parse_columns

__all__ = ["JOINT_STATE", "bag_files", "read_bag"]

JOINT_STATE = "sensor_msgs/msg/JointState"
_FIELDS = {"q": "position", "v": "velocity", "tau": "effort"}


def bag_files(path: Path) -> list[Path]:
    """The files that hold a bag's data (hashed for the log's SHA-256): its metadata and storage files."""
    if path.is_dir():
        return sorted(p for p in path.iterdir() if p.is_file() and p.suffix in (".yaml", ".db3", ".mcap"))
    return [path]


def _reader(path: Path):
    try:
        from rosbags.highlevel import AnyReader
    except ImportError as exc:
        raise LogFileError(
            f"{path}: reading a ROS 2 bag needs the rosbags package ({exc}); install it with: pip install rosbags (or pip install 'pidrobust[identify]')"
        ) from None
    return AnyReader([path])


def _topic(reader, source: str, wanted: str | None):
    found = {c.topic: c for c in reader.connections}
    if wanted is not None:
        if wanted not in found or found[wanted].msgtype != JOINT_STATE:
            raise LogFileError(
                f"{source}: no {JOINT_STATE} topic {wanted!r}; topics: "
                + ", ".join(f"{t} ({c.msgtype})" for t, c in sorted(found.items()))
            )
        return [c for c in reader.connections if c.topic == wanted]
    topics = sorted({c.topic for c in reader.connections if c.msgtype == JOINT_STATE})
    if not topics:
        listed = ", ".join(f"{t} ({c.msgtype})" for t, c in sorted(found.items())) or "none"
        raise LogFileError(f"{source}: no {JOINT_STATE} topic in the bag; topics: {listed}")
    if len(topics) > 1:
        raise LogFileError(f"{source}: {len(topics)} JointState topics {topics}; pick one with columns='topic=<name>'")
    return [c for c in reader.connections if c.topic == topics[0]]


def _messages(reader, connections):
    for connection, stamp, raw in reader.messages(connections=connections):
        yield stamp, reader.deserialize(raw, connection.msgtype)


def _collect(reader, connections, names, source):
    """Per message: receive time [ns], header stamp [ns], and per field the values in ``names``' order."""
    rows: dict[str, list] = {"recv": [], "stamp": [], "q": [], "v": [], "tau": []}
    seen, skipped, index, extra = None, 0, [], set()
    for i, (stamp, msg) in enumerate(_messages(reader, connections)):
        listed = list(msg.name)
        if names is None:
            names = tuple(listed)
        seen = seen or listed
        if not set(names) <= set(listed):
            skipped += 1
            continue
        pick = [listed.index(n) for n in names]
        extra.update(set(listed) - set(names))
        rows["recv"].append(stamp)
        rows["stamp"].append(int(msg.header.stamp.sec) * 10**9 + int(msg.header.stamp.nanosec))
        for role, attr in _FIELDS.items():
            values = np.asarray(getattr(msg, attr), dtype=float)
            rows[role].append(values[pick] if values.size == len(listed) else None)
        index.append(i + 1)
    if not rows["recv"]:
        missing = sorted(set(names or ()) - set(seen or ()))
        raise LogFileError(
            f"{source}: topic {connections[0].topic} has no message with all the robot's joints: "
            f"its messages name {seen}, the robot's joints {list(names or ())} (missing {missing})"
        )
    return rows, tuple(names), skipped, np.array(index), sorted(extra)


def _column(values: list, nv: int) -> np.ndarray | None:
    if all(v is None for v in values):
        return None
    return np.array([np.full(nv, np.nan) if v is None else v for v in values])


def read_bag(path: Path, *, names=None, columns=None) -> RawLog:
    """The JointState topic of a rosbag2 folder (sqlite3 or MCAP), a bare ``.mcap`` or a ROS 1 ``.bag``.

    Args:
        path: the bag folder (or a file in it, or a bare ``.mcap``); names: the robot's joint
            names (None: those of the first message); columns: ``topic=<name>`` picks the topic.

    Raises:
        LogFileError: rosbags missing, an unreadable bag, no (or several) JointState topics, no
            message naming all of the robot's joints.
    """
    source = str(path)
    spec = parse_columns(columns, source, None)
    if spec is not None and (spec[0] == "layout" or set(spec[1]) - {"topic"}):
        raise LogFileError(
            f"{source}: a bag names its fields (position, velocity, effort); columns can only pick the topic: "
            "'topic=<name>'"
        )
    wanted = spec[1].get("topic") if spec else None
    try:
        with _reader(path) as reader:
            connections = _topic(reader, source, wanted)
            rows, names, skipped, index, extra = _collect(reader, connections, names, source)
    except LogFileError:
        raise
    except Exception as exc:  # rosbags' own errors (a truncated or foreign file) have no common base
        raise LogFileError(f"{source}: not a readable ROS 2 bag ({type(exc).__name__}: {exc})") from None
    stamps = np.array(rows["stamp"], dtype=np.int64)
    use_header = bool(np.all(stamps > 0))
    ns = stamps if use_header else np.array(rows["recv"], dtype=np.int64)
    topic = connections[0].topic
    notes = [
        f"topic {topic}: {len(ns)} JointState messages, time from the "
        + ("header stamps" if use_header else "bag's receive time (header stamps are zero)")
    ]
    if np.any(np.diff(ns) < 0):  # recorded in the order they arrived: put them in the order they were stamped
        order = np.argsort(ns, kind="stable")
        moved = int(np.count_nonzero(order != np.arange(len(ns))))
        notes.append(f"{moved} messages recorded out of the order of their stamps: sorted by stamp")
        ns, index = ns[order], index[order]
        rows = {role: [rows[role][i] for i in order] for role in _FIELDS}
    if skipped:
        notes.append(f"{skipped} messages on {topic} skipped: they do not name all of the joints {list(names)}")
    if extra:
        notes.append(f"joints not in the robot left out: {', '.join(extra)}")
    signals = {role: col for role in _FIELDS if (col := _column(rows[role], len(names))) is not None}
    return RawLog(
        t=(ns - ns[0]).astype(float) * 1e-9,
        signals=signals,
        names=names,
        labels={role: [f"{topic} {_FIELDS[role]}[{n}]" for n in names] for role in signals},
        notes=notes,
        kind="message",
        rows=index,
    )

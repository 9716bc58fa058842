"""Which columns of a logged table are time, joint positions, velocities, torques or currents.

A log's table (a CSV file, the arrays of an ``.npz``) becomes a `RawLog`: the time column and,
per *role*, one column per joint. The roles (`ROLES`) and the words that name them:

| role | meaning, unit | words |
|---|---|---|
| ``q`` | joint position [rad] (or [m]) | q, pos, position |
| ``v`` | joint velocity [rad/s] | v, dq, qd, qdot, vel, velocity |
| ``tau`` | joint torque [N m] | tau, effort, torque, eff |
| ``current`` | motor current [A] (needs drive gains) | current, cur, motor_current |

A header cell names a joint's column by one of these spellings (`SPELLINGS`; the word is
case-insensitive, the joint name exact): ``<word>_<joint>``, ``<joint>_<word>``,
``<word>.<joint>``, ``<joint>.<word>``, ``<word>/<joint>``, ``<joint>/<word>``,
``<word>[<joint>]`` (what `Result.to_csv` writes), or by the joint's index in the robot's order:
``<word><n>``, ``<word>_<n>``, ``<word>[<n>]`` (``q1 .. q7``, 1-based, or 0-based when a
``0`` appears). The time column is ``t``, ``time``, ``timestamp``, ``stamp`` or ``__time``,
optionally with a unit: ``t_ms``, ``time [us]``, ``stamp_ns`` (seconds when none is given).

A ``columns`` argument overrides the matching. It is either

- a **layout** for a table without a header (or to ignore one): the columns in order, e.g.
  ``"t,q:6,dq:6,tau:6"``: each field a role (or ``t``, or ``skip``) and a count of columns
  (default: the robot's nv for a joint role, 1 for ``t`` and ``skip``); the joints are in the
  robot's order;
- a **map** role -> column: ``"t=stamp,q=pos_{joint},tau=eff_{joint}"`` (text) or
  ``{"t": "stamp", "q": "pos_{joint}", "tau": ["e1", "e2", ...]}``: a pattern with
  ``{joint}`` (the joint's name) or ``{index}`` (its 1-based index in the robot's order), or a
  list of one column per joint in the robot's order. For an ``.npz`` the map names its arrays
  (``{"q": "positions"}``); for a ROS 2 bag ``topic=/my/joint_states`` picks the topic.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np

from pidrobust.exceptions import LogFileError

__all__ = ["ROLES", "SPELLINGS", "RawLog", "match_header", "parse_columns"]

#: Per-joint roles and the words that name them in a header (case-insensitive).
ROLES: dict[str, tuple[str, ...]] = {
    "q": ("q", "pos", "position"),
    "v": ("v", "dq", "qd", "qdot", "vel", "velocity"),
    "tau": ("tau", "effort", "torque", "eff"),
    "current": ("current", "cur", "motor_current"),
}
#: Other names accepted for a role in a ``columns`` argument.
ALIASES = {"dq": "v", "qd": "v", "effort": "tau", "torque": "tau", "position": "q", "velocity": "v"}
#: How a header cell names joint ``J``'s column of a role's word ``W``.
SPELLINGS = ("W_J", "J_W", "W.J", "J.W", "W/J", "J/W", "W[J]")
_INDEXED = ("W_N", "W[N]", "WN")
_TIME = re.compile(r"^(?:t|time|timestamp|stamp|__time)(?:\s*[_\[(]?\s*(s|ms|us|ns)\s*[\])]?)?$", re.I)
_TIME_SCALE = {None: 1.0, "s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}


@dataclass
class RawLog:
    """A log as read, before the checks: what every reader hands to `pidrobust.io.logs`.

    Attributes:
        t: time [s], shape (N,), as logged (possibly offset, unordered, non-finite).
        signals: role -> values, shape (N, k), one column per joint in ``names``' order.
        names: the joint names of the columns, or None when the log does not name them (then the
            columns are in the robot's joint order).
        labels: role -> the file's label of each column (for messages), k entries.
        notes: what the reader did (column mapping, units).
        kind: what a row is called in messages ("line" of a CSV file, "row", "message").
        rows: per row its number in the file (CSV line, message index), shape (N,).
    """

    t: np.ndarray
    signals: dict[str, np.ndarray]
    names: tuple[str, ...] | None
    labels: dict[str, list[str]]
    notes: list[str] = field(default_factory=list)
    kind: str = "row"
    rows: np.ndarray | None = None

    def row(self, i: int) -> str:
        """Row ``i`` as the file numbers it, e.g. ``"line 12"``."""
        number = int(self.rows[i]) if self.rows is not None else i + 1
        return f"{self.kind} {number}"


def _role(word: str, source: str) -> str:
    role = ALIASES.get(word.strip().lower(), word.strip().lower())
    if role not in ROLES and role != "t":
        raise LogFileError(
            f"{source}: unknown column role {word!r} in columns; valid: t, {', '.join(ROLES)} (or dq, effort), skip"
        )
    return role


def parse_columns(columns, source: str, nv: int | None) -> tuple[str, object] | None:
    """The ``columns`` argument as ``("layout", [(role, count), ...])`` or ``("map", {role: spec})``.

    Args:
        columns: None, a layout or map text, or a dict (see the module doc).
        source: the file, for messages; nv: the robot's joint count (None: no robot).

    Raises:
        LogFileError: an unknown role, a bad count, a joint role without a count and no robot.
    """
    if columns is None:
        return None
    if isinstance(columns, dict):
        return "map", {(k if k == "topic" else _role(k, source)): v for k, v in columns.items()}
    if not isinstance(columns, str) or not columns.strip():
        raise LogFileError(f"{source}: columns must be a layout such as 't,q:6,dq:6,tau:6' or a map, got {columns!r}")
    fields = [f.strip() for f in columns.split(",") if f.strip()]
    if "=" in columns:
        pairs = [f.partition("=") for f in fields]
        bad = [f for f, (_, eq, value) in zip(fields, pairs, strict=True) if not eq or not value.strip()]
        if bad:
            raise LogFileError(f"{source}: columns map entry {bad[0]!r} is not role=column (e.g. 'q=pos_{{joint}}')")
        return "map", {(k.strip() if k.strip() == "topic" else _role(k, source)): v.strip() for k, _, v in pairs}
    layout = []
    for f in fields:
        word, _, count = f.partition(":")
        role = "skip" if word.strip().lower() in ("skip", "_") else _role(word, source)
        if count:
            if not count.strip().isdigit() or int(count) < 1:
                raise LogFileError(f"{source}: columns field {f!r}: the count must be a whole number >= 1")
            n = int(count)
        elif role in ROLES:
            if nv is None:
                raise LogFileError(f"{source}: columns field {f!r} needs a count (e.g. '{word}:6') without a robot")
            n = nv
        else:
            n = 1
        layout.append((role, n))
    return "layout", layout


def _cell_regexes(role: str, joint: str | None):
    words = "|".join(re.escape(w) for w in sorted(ROLES[role], key=len, reverse=True))
    j = re.escape(joint) if joint is not None else r"(?P<j>[A-Za-z0-9_\-]*[A-Za-z_\-][A-Za-z0-9_\-]*)"
    for s in SPELLINGS:
        body = re.escape(s).replace("W", f"(?i:{words})").replace("J", j)
        yield re.compile(f"^{body}$")


def _index_regexes(role: str):
    words = "|".join(re.escape(w) for w in sorted(ROLES[role], key=len, reverse=True))
    for s in _INDEXED:
        yield re.compile("^" + re.escape(s).replace("W", f"(?i:{words})").replace("N", r"(?P<n>\d+)") + "$")


def _by_name(header: list[str], names) -> dict[str, dict[str, int]]:
    """role -> {joint: column} for cells spelled with a joint name (``names``: the robot's, or None)."""
    found: dict[str, dict[str, int]] = {}
    taken: set[int] = set()
    for role in ROLES:
        patterns = (
            [(n, r) for n in names for r in _cell_regexes(role, n)]
            if names
            else [(None, r) for r in _cell_regexes(role, None)]
        )
        for col, cell in enumerate(header):
            if col in taken:
                continue
            for name, regex in patterns:
                m = regex.match(cell)
                if m:
                    found.setdefault(role, {}).setdefault(name or m["j"], col)
                    taken.add(col)
                    break
    return found


def _by_index(header: list[str]) -> dict[str, dict[int, int]]:
    found: dict[str, dict[int, int]] = {}
    for role in ROLES:
        for col, cell in enumerate(header):
            for regex in _index_regexes(role):
                m = regex.match(cell)
                if m:
                    found.setdefault(role, {})[int(m["n"])] = col
                    break
    return found


def _time_column(header: list[str], source: str, given: str | None) -> tuple[int, float]:
    if given is not None:
        if given not in header:
            raise LogFileError(f"{source}: time column {given!r} (columns t=...) is not in the header {header}")
        m = _TIME.match(given)
        return header.index(given), _TIME_SCALE[m[1].lower() if m and m[1] else None]
    for col, cell in enumerate(header):
        m = _TIME.match(cell.strip())
        if m:
            return col, _TIME_SCALE[m[1].lower() if m[1] else None]
    raise LogFileError(
        f"{source}: no time column in the header {header}; name it t, time, timestamp or stamp "
        "(optionally with a unit: t_ms, stamp_ns), or give columns='t=<name>,...'"
    )


def _indexed(found: dict[str, dict[int, int]], header, source) -> dict[str, list[int]]:
    out = {}
    for role, cols in found.items():
        idx = sorted(cols)
        base = 0 if idx[0] == 0 else 1
        if idx != list(range(base, base + len(idx))):
            raise LogFileError(
                f"{source}: the {role} columns {[header[cols[i]] for i in idx]} are not numbered "
                f"{base}..{base + len(idx) - 1} without a hole; name them by joint or give columns"
            )
        out[role] = [cols[i] for i in idx]
    return out


def match_header(header: list[str], source: str, names=None, spec=None) -> tuple[int, float, dict, tuple | None, list]:
    """Find the time column and each role's per-joint columns in ``header``.

    Args:
        header: the column labels; source: the file, for messages.
        names: the robot's joint names, or None.
        spec: a parsed ``columns`` map (`parse_columns`), or None to match the spellings.

    Returns:
        (time column, time scale to seconds, role -> list of columns, joint names or None
        (columns in the robot's order), notes).

    Raises:
        LogFileError: no time column, a map's column not in the header, numbered columns with a hole.
    """
    header = [h.strip() for h in header]
    spec = dict(spec or {})
    tcol, scale = _time_column(header, source, spec.pop("t", None))
    spec.pop("topic", None)
    if spec:
        return (tcol, scale, *_mapped(header, source, names, spec))
    found = _by_name(header, names) or (_by_name(header, None) if names else {})  # other names: refused later
    notes = []
    if found:
        joints = list(found.get("q", next(iter(found.values()))))
        cols = {role: [got[j] for j in joints if j in got] for role, got in found.items()}
        short = {role: [j for j in joints if j not in got] for role, got in found.items()}
        for role, missing in short.items():
            if missing:
                raise LogFileError(
                    f"{source}: no {role} column for joints {missing} (the q columns name {joints}); "
                    f"columns found: {header}"
                )
        return tcol, scale, cols, tuple(joints), notes
    cols = _indexed(_by_index(header), header, source)
    if cols:
        notes.append(
            "columns numbered by joint (" + ", ".join(header[c[0]] for c in cols.values()) + ", ...): "
            "taken in the robot's joint order"
        )
    return tcol, scale, cols, None, notes


def _fill(pattern: str, joint: str, index: int) -> str:
    return pattern.replace("{joint}", joint).replace("{index}", str(index))


def _pattern(pattern: str, joint: str = r".+") -> re.Pattern:
    return re.compile(
        "^" + re.escape(pattern).replace(r"\{joint\}", f"(?P<j>{joint})").replace(r"\{index\}", r"\d+") + "$"
    )


def _mapped(header, source, names, spec) -> tuple[dict, tuple | None, list]:
    """A ``columns`` map's columns: role -> indices, and the joints its ``{joint}`` patterns name."""
    cols: dict[str, list[int]] = {}
    joints = tuple(names) if names is not None and any("{joint}" in str(v) for v in spec.values()) else None
    for role, value in spec.items():
        if isinstance(value, list | tuple):
            labels = [str(x) for x in value]
        elif isinstance(value, str) and ("{joint}" in value or "{index}" in value):
            if "{joint}" in value and joints is None:  # no robot: the joints are those the header has
                joints = tuple(m["j"] for c in header if (m := _pattern(value).match(c)))
            known = joints or (tuple(names) if names is not None else None)
            if known is None:  # {index} alone and no robot: as many as the header has
                known = ("",) * sum(bool(_pattern(value).match(c)) for c in header)
            labels = [_fill(value, j, i + 1) for i, j in enumerate(known)]
        else:
            raise LogFileError(
                f"{source}: columns {role}={value!r} must be a pattern with {{joint}} or {{index}}, or a list of columns"
            )
        missing = [x for x in labels if x not in header]
        if missing or not labels:
            raise LogFileError(
                f"{source}: columns {role}={value!r}: no column {missing or value!r} in the header {header}"
            )
        cols[role] = [header.index(x) for x in labels]
    return cols, joints, [f"columns as given: {', '.join(f'{k}={v}' for k, v in spec.items())}"]


def layout_columns(layout, width: int, source: str) -> tuple[int, dict[str, list[int]]]:
    """Column indices of a layout (`parse_columns`) over a table ``width`` columns wide.

    Returns:
        (time column, role -> its columns).

    Raises:
        LogFileError: the layout's total differs from the table's width, or it has no ``t``.
    """
    total = sum(n for _, n in layout)
    if total != width:
        text = ",".join(f"{r}:{n}" for r, n in layout)
        raise LogFileError(f"{source}: columns layout {text!r} describes {total} columns, the table has {width}")
    cols: dict[str, list[int]] = {}
    start = 0
    for role, n in layout:
        if role != "skip":
            if role in cols:
                raise LogFileError(f"{source}: columns layout names {role!r} twice")
            cols[role] = list(range(start, start + n))
        start += n
    if "t" not in cols or len(cols["t"]) != 1:
        raise LogFileError(f"{source}: columns layout needs one 't' (time) column, e.g. 't,q:6,dq:6,tau:6'")
    return cols.pop("t")[0], cols

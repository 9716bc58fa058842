"""Readers of logged tables: CSV text (with or without a header), ``.npz`` arrays, and the
toolkit's own result files (a simulated run is a log). Each returns a `RawLog`; the checks and
the robot's joint order come after (`pidrobust.io.logs.read_log`)."""

from __future__ import annotations

import json
import re
import zipfile
from pathlib import Path

import numpy as np

from pidrobust.exceptions import LogFileError, ResultFileError
from pidrobust.io.log_columns import ALIASES, ROLES, RawLog, layout_columns, match_header, parse_columns
from pidrobust.sim.result import Result

__all__ = ["read_csv", "read_npz", "read_result"]

_NUMBER = re.compile(r"^\s*[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?\s*$|^\s*[-+]?(nan|inf|infinity)\s*$", re.I)


def _split(text: str, source: str) -> tuple[list[tuple[int, str]], str | None]:
    """The file's non-empty, non-comment lines (number, text) and their delimiter: comma, tab,
    semicolon or white space (None), as the first data line has it."""
    lines = [(n, s) for n, s in enumerate(text.splitlines(), start=1) if s.strip() and not s.lstrip().startswith("#")]
    if not lines:
        raise LogFileError(f"{source}: no rows; write one sample per line (t, then the joints' columns)")
    sample = lines[min(1, len(lines) - 1)][1]
    return lines, next((d for d in (",", "\t", ";") if d in sample), None)


def _numbers(lines: list[tuple[int, str]], delimiter: str | None, source: str) -> tuple[np.ndarray, np.ndarray]:
    """The rows as numbers, shape (N, width); an empty cell is a missing value (NaN)."""
    numbers = np.array([n for n, _ in lines])
    try:  # numpy's C parser; on any problem the loop below finds it and names its line
        table = np.loadtxt([s for _, s in lines], delimiter=delimiter, ndmin=2, comments=None)
        return table, numbers
    except ValueError:
        pass
    rows = [(n, s.split(delimiter)) for n, s in lines]
    width = len(rows[0][1])
    table = np.empty((len(rows), width))
    for i, (line, cells) in enumerate(rows):
        if len(cells) != width:
            raise LogFileError(f"{source}, line {line}: {len(cells)} columns, expected {width} as on line {rows[0][0]}")
        try:
            table[i] = [float(c) if c.strip() else np.nan for c in cells]
        except ValueError:
            bad = next(c for c in cells if c.strip() and not _NUMBER.match(c))
            raise LogFileError(f"{source}, line {line}: {bad.strip()!r} is not a number") from None
    return table, numbers


def read_csv(path: Path, *, names=None, columns=None) -> RawLog:
    """A CSV (or TSV / white-space) table: a header matched by the spellings of
    `pidrobust.io.log_columns`, or a ``columns`` layout / map.

    Args:
        path: the file; names: the robot's joint names (None: no robot); columns: see
            `pidrobust.io.log_columns`.

    Raises:
        LogFileError: unreadable text, a row of another width or with a non-number (its line
            named), no time column, columns that match nothing.
    """
    source = str(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise LogFileError(f"cannot read log file {source!r}: {exc}") from None
    rows, delimiter = _split(text, source)
    first = rows[0][1].split(delimiter)
    header = None if all(_NUMBER.match(c) or not c.strip() for c in first) else [c.strip() for c in first]
    body = rows[1:] if header is not None else rows
    if not body:
        raise LogFileError(f"{source}: a header and no samples")
    table, lines = _numbers(body, delimiter, source)
    spec = parse_columns(columns, source, None if names is None else len(names))
    notes = []
    if spec is not None and spec[0] == "layout":
        tcol, cols = layout_columns(spec[1], table.shape[1], source)
        scale, joints = 1.0, None
        labels = {role: [f"column {c + 1}" for c in cs] for role, cs in cols.items()}
        notes.append(f"columns by layout {columns!r}" + (" (header ignored)" if header else ""))
    elif header is None:
        raise LogFileError(
            f"{source}: no header row; give the column layout, e.g. columns='t,q:6,dq:6,tau:6' (--columns), "
            "or a header naming the columns (t, q_<joint>, dq_<joint>, tau_<joint>)"
        )
    else:
        tcol, scale, cols, joints, found = match_header(header, source, names, spec[1] if spec else None)
        labels = {role: [header[c] for c in cs] for role, cs in cols.items()}
        notes += found or [
            "columns by header: " + "; ".join(f"{role} {', '.join(labels[role][:2])}, ..." for role in labels)
        ]
        used = {tcol, *(c for cs in cols.values() for c in cs)}
        unused = [h for c, h in enumerate(header) if c not in used]
        if unused:
            notes.append(f"{len(unused)} columns not used: {', '.join(unused[:6])}{', ...' if len(unused) > 6 else ''}")
    if scale != 1.0:
        notes.append(f"time column in units of {scale:g} s, converted to s")
    return RawLog(
        t=table[:, tcol] * scale,
        signals={role: table[:, cs] for role, cs in cols.items()},
        names=joints,
        labels=labels,
        notes=notes,
        kind="line",
        rows=lines,
    )


def _npz_key(data, role: str, spec: dict | None, source: str) -> str | None:
    if spec is not None and role in spec:
        key = spec[role]
        if key not in data:
            raise LogFileError(f"{source}: columns {role}={key!r}: no array {key!r}; arrays: {sorted(data)}")
        return key
    words = ("t", "time") if role == "t" else (role, *[a for a, r in ALIASES.items() if r == role], *ROLES[role])
    return next((w for w in words if w in data), None)


def read_npz(path: Path, *, columns=None) -> RawLog:
    """An ``.npz`` of arrays: ``t`` (N,), ``q`` (N, nv), ``dq`` or ``v`` (N, nv), ``tau`` or
    ``effort`` (N, nv) (or ``current``), optional ``joint_names`` (nv,); a ``columns`` map names
    other keys. Read without pickle.

    Raises:
        LogFileError: not a readable npz, no ``t`` array, arrays of mismatched shapes.
    """
    source = str(path)
    spec = parse_columns(columns, source, None)
    if spec is not None and spec[0] == "layout":
        raise LogFileError(
            f"{source}: an .npz names its arrays; give columns as a map (e.g. 'q=positions'), not a layout"
        )
    spec = spec[1] if spec else None
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: np.array(data[k]) for k in data.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise LogFileError(f"{source}: not a readable .npz file ({exc})") from None
    tkey = _npz_key(arrays, "t", spec, source)
    if tkey is None:
        raise LogFileError(f"{source}: no time array 't'; arrays: {sorted(arrays)} (name them with columns='t=<key>')")
    t = np.asarray(arrays[tkey], dtype=float).reshape(-1)
    signals, labels = {}, {}
    for role in ROLES:
        key = _npz_key(arrays, role, spec, source)
        if key is None:
            continue
        value = np.asarray(arrays[key], dtype=float)
        value = value.reshape(-1, 1) if value.ndim == 1 else value
        if value.ndim != 2 or value.shape[0] != t.shape[0]:
            raise LogFileError(f"{source}: array {key!r} has shape {value.shape}, expected ({t.shape[0]}, nv) like 't'")
        signals[role] = value
        labels[role] = [f"{key}[:, {j}]" for j in range(value.shape[1])]
    names = tuple(str(n) for n in arrays["joint_names"].reshape(-1)) if "joint_names" in arrays else None
    return RawLog(t=t, signals=signals, names=names, labels=labels, notes=[f"arrays {sorted(arrays)}"])


def is_result(path: Path) -> bool:
    """Whether ``path`` is an ``.npz`` written by `pidrobust.sim.result.Result.save`."""
    try:
        with np.load(path, allow_pickle=False) as data:
            return "meta" in data.files and json.loads(str(data["meta"])).get("format", "").startswith(
                "pidrobust-result"
            )
    except (OSError, ValueError, EOFError, zipfile.BadZipFile):
        return False


def read_result(path: Path) -> RawLog:
    """A simulated run saved by `Result.save`: its t, q, v and applied torque ``tau``."""
    try:
        result = Result.load(path)
    except ResultFileError as exc:
        raise LogFileError(str(exc)) from None
    names = tuple(result.joint_names)
    return RawLog(
        t=np.array(result.t, dtype=float),
        signals={"q": np.array(result.q), "v": np.array(result.v), "tau": np.array(result.tau)},
        names=names,
        labels={role: [f"{role}[{n}]" for n in names] for role in ("q", "v", "tau")},
        notes=["a pidrobust result file: q, v and the applied torque tau of a simulated run"],
    )

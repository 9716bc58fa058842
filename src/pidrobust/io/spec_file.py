"""A scenario spec as a TOML file: what `Tuner.save_spec` writes and ``pidrobust simulate --spec``
reads, in the form of a sweep file's ``[base]`` table (`pidrobust.batch.sweep.load_spec`).

    # pidrobust scenario spec
    [base]
    robot = "paper"
    gamma = [0.02, 0.02]
    friction = "dahl:coulomb=4.0,0.5"

The keys are `pidrobust.io.scenario_spec`'s; a key whose value is None (the default) is left
out, since TOML has no null. Numbers are written with ``repr`` so that they read back exactly
(the run from the file is the run of the spec, bit for bit).
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np

from pidrobust._files import atomic_write, input_file
from pidrobust.exceptions import ParameterError

__all__ = ["load_scenario_spec", "read_toml", "save_scenario_spec", "spec_toml"]

#: The top-level keys of a sweep file beside its tables (a spec file may carry them: it is a sweep of one point).
SWEEP_TOP_LEVEL = ("n_samples", "seed", "chunk_size")


def read_toml(path: str | os.PathLike, what: str = "spec file") -> dict:
    """The TOML file ``path`` as a dict.

    Raises:
        ParameterError: no such file, a directory, or not valid TOML (naming the file and ``what`` it is).
    """
    try:
        import tomllib
    except ImportError:  # Python 3.10
        import tomli as tomllib
    path = input_file(path, what, f"the {what.split()[0]}'s TOML file")
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"{str(path)!r} is not valid TOML: {exc}") from None
    except UnicodeDecodeError as exc:
        raise ParameterError(f"{str(path)!r} is not a text file: {exc}") from None


def load_scenario_spec(path: str | os.PathLike) -> dict:
    """The scenario spec of a spec file: its ``[base]`` table, or its top-level keys when it has none.

    Raises:
        ParameterError: not a spec file (a sweep with ``[grid]`` / ``[samples]``: run it with
            ``pidrobust sweep``), or a key or value the spec grammar refuses (naming the file).
    """
    from pidrobust.io.scenario_spec import check_spec

    data = read_toml(path)
    sweep = [key for key in ("grid", "samples") if key in data]
    if sweep:
        raise ParameterError(
            f"{str(path)!r} is a sweep file (it has [{'], ['.join(sweep)}]): run it with pidrobust sweep, or keep "
            "its [base] only"
        )
    if "base" in data:
        extra = set(data) - {"base", *SWEEP_TOP_LEVEL}
        if extra:
            raise ParameterError(
                f"{str(path)!r}: keys {sorted(extra)} outside [base]; put the scenario's keys in [base]"
            )
        spec = data["base"]
    else:
        spec = data
    try:
        check_spec(spec)
    except ParameterError as exc:
        raise ParameterError(f"{str(path)!r}: {exc}") from None
    return dict(spec)


def _value(value, key: str) -> str:
    """One TOML value (numbers exactly, via repr)."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    elif isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        return ("inf" if value > 0 else "-inf") if math.isinf(value) else repr(value)
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)  # a TOML basic string: JSON's escapes are TOML's
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_value(x, key) for x in value) + "]"
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{json.dumps(str(k))} = {_value(v, key)}" for k, v in value.items()) + " }"
    raise ParameterError(
        f"scenario key {key!r} = {value!r} ({type(value).__name__}) cannot be written to a file; "
        "give a robot by its source (a name or a URDF path), numbers, text or lists"
    )


def spec_toml(spec: dict) -> str:
    """The TOML text of a scenario spec: a comment line and its ``[base]`` table.

    Raises:
        ParameterError: a spec the grammar refuses, or a value TOML cannot hold (a Robot object).
    """
    from pidrobust.io.scenario_spec import DEFAULTS, check_spec

    check_spec(spec)
    lines = ["# pidrobust scenario spec: pidrobust simulate --spec FILE runs it; it is a sweep's [base]", "[base]"]
    for key, value in spec.items():
        if value is None:
            if DEFAULTS.get(key) is not None:
                raise ParameterError(f"scenario key {key!r} is None, which a file cannot say; leave it out")
            continue
        lines.append(f"{key} = {_value(value, key)}")
    return "\n".join(lines) + "\n"


def save_scenario_spec(spec: dict, path: str | os.PathLike) -> Path:
    """Write `spec_toml` of ``spec`` to ``path`` atomically; returns the path."""
    text = spec_toml(spec)
    path = Path(path)
    atomic_write(path, lambda f: f.write(text))
    return path

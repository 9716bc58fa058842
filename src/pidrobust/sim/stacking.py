"""Stack B model objects of one class (controllers, friction models) into one whose numeric
parameters have shape (B, nv), so the same class advances a whole batch.

Parameters equal across the batch keep their original value (hence the same arithmetic as a
single run); others are stacked row by row. Private attributes (state, caches) are dropped:
``reset()`` and the models recompute them. Non-numeric attributes must be the same object in
every member, except a controller's ``nominal`` model, which may differ per row (kept as
``nominals``).
"""

from __future__ import annotations

import copy

import numpy as np

from pidrobust.exceptions import ParameterError


def _numeric(value) -> bool:
    return isinstance(value, np.ndarray | float | int | np.floating) and not isinstance(value, bool)


def stack(objects: list, nv: int, what: str, own: bool = False):
    """One object of the members' class whose numeric attributes are (B, nv) where they differ.

    ``own``: a single member is copied too (``copy.copy``), so that what the run writes on it
    (``reset``'s period and limit) never lands on the caller's object; without it a single run uses
    the caller's object (a law that keeps its own state, overriding ``__call__``, keeps it there)."""
    first = objects[0]
    if len(objects) == 1:
        return copy.copy(first) if own else first
    kinds = {type(o) for o in objects}
    if len(kinds) > 1:
        raise ParameterError(
            f"a batch needs one {what} class for all scenarios, got {sorted(k.__name__ for k in kinds)}; "
            "split the batch by class"
        )
    out = copy.copy(first)
    for name in [n for n in vars(first) if n.startswith("_")]:
        object.__delattr__(out, name)  # private state and caches: reset / recomputed for the batch
    for name, value in vars(first).items():
        if name.startswith("_"):
            continue
        values = [vars(o)[name] for o in objects]
        if _numeric(value):
            arrays = [np.asarray(x, dtype=float) for x in values]
            if all(a.shape == arrays[0].shape and np.array_equal(a, arrays[0]) for a in arrays):
                continue
            try:
                stacked = np.stack([np.broadcast_to(a, a.shape[:-1] + (nv,) if a.ndim else (nv,)) for a in arrays])
            except ValueError:
                raise ParameterError(f"{what} parameter {name!r} has incompatible shapes across the batch") from None
            object.__setattr__(out, name, stacked)
        elif name == "nominal":
            if any(x is not value for x in values):
                object.__setattr__(out, "nominals", values)
        elif value is None or isinstance(value, str | bool):
            if any(x != value for x in values if isinstance(x, str | bool)):
                raise ParameterError(f"{what} setting {name!r} differs across the batch; split the batch")
        elif any(x is not value for x in values):
            raise ParameterError(f"{what} attribute {name!r} differs across the batch; split the batch")
    return out

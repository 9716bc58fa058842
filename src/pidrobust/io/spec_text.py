"""Text specifications of models, as written on the command line and in sweep files.

Grammar: ``NAME[:ARGS]``; ARGS is a comma-separated list where a token ``key=value`` starts a
keyword and plain tokens add values to the current keyword (or to the positional list), so
per-joint values read naturally:

    constant:-10,20                    positional values (one per joint)
    random:amp=1,2,hold=0.05,seed=3    amp = [1, 2], hold = 0.05, seed = 3
    dahl:sigma0=1,1.2,coulomb=5,1      Dahl friction with overrides
    constant:-10,20+random:amp=1       a sum of disturbances ('+' or a repeated option)

Values are floats, except integers beyond 2**53 (64-bit seeds), which are kept exact.

Friction also takes ``typical[:coulomb=F,viscous=F]`` (fractions of each joint's effort limit).
Payloads: ``LINK:+10%`` (the link body's mass and inertia scaled by 1.1), ``LINK:2`` (a 2 kg point
mass at the link frame's origin), ``LINK:2@0,0,0.05`` (at that point of the link frame [m]).
"""

from __future__ import annotations

import re

import numpy as np

from pidrobust._checks import integer, known_keys, scalar
from pidrobust._checks import seed as check_seed
from pidrobust.exceptions import ParameterError


def parse_spec(text: str) -> tuple[str, list[float], dict[str, list[float]]]:
    """Split ``NAME[:ARGS]`` into (name, positional values, keyword values)."""
    text = text.strip()
    if not text:
        raise ParameterError("empty specification; write NAME or NAME:ARGS, e.g. constant:-10,20")
    name, _, args = text.partition(":")
    positional: list[float] = []
    keywords: dict[str, list[float]] = {}
    current = positional
    for token in filter(None, (t.strip() for t in args.split(","))):
        if "=" in token:
            key, _, token = token.partition("=")
            key = key.strip()
            if not key or key in keywords:
                raise ParameterError(f"{text!r}: keyword {key!r} is empty or repeated")
            current = keywords.setdefault(key, [])
        current.append(_number(token, text))
    return name.strip().lower(), positional, keywords


def _number(token: str, text: str) -> float | int:
    """A float; an integer too large for a float to hold exactly (a 64-bit seed) stays an int."""
    try:
        value = float(token)
    except ValueError:
        raise ParameterError(f"{text!r}: {token!r} is not a number") from None
    if abs(value) > 2**53 and re.fullmatch(r"[+-]?\d+", token.strip()):
        return int(token)
    return value


def _value(values: list[float]):
    return values[0] if len(values) == 1 else np.array(values)


DISTURBANCE_NAMES = ("none", "constant", "step", "sinusoid", "random")
#: Each disturbance's keywords in a spec -> the parameter of its class they set.
DISTURBANCE_KEYWORDS: dict[str, dict[str, str]] = {
    "constant": {},
    "step": {"start": "start"},
    "sinusoid": {"amp": "amplitude", "freq": "frequency", "phase": "phase"},
    "random": {
        "amp": "amplitude",
        "hold": "hold",
        "bandwidth": "bandwidth",
        "seed": "seed",
        "components": "components",
    },
}


def parse_disturbance(texts: list[str] | str | None, nv: int, seed: int = 0):
    """A Disturbance from one or more specs (summed); ``seed`` feeds ``random`` without its own seed.

    ``constant:V..``; ``step:V..,start=S``; ``sinusoid:amp=A..,freq=HZ..,phase=P..``;
    ``random:amp=A..,hold=S,bandwidth=HZ,seed=N``.
    """
    from pidrobust.plant.disturbance import (
        ConstantDisturbance,
        NoDisturbance,
        RandomDisturbance,
        SinusoidDisturbance,
        StepDisturbance,
    )

    if texts is None:
        return NoDisturbance()
    if isinstance(texts, str):
        texts = [texts]
    parts = [p for text in texts for p in re.split(r"\+(?=\s*[A-Za-z])", text) if p.strip()]  # not 1e+3, +5
    terms = []
    for i, part in enumerate(parts):
        name, pos, kw = parse_spec(part)
        try:
            if name == "none":
                continue
            if name not in DISTURBANCE_KEYWORDS:
                raise ParameterError(f"unknown disturbance {name!r} in {part!r}; valid: {', '.join(DISTURBANCE_NAMES)}")
            args = _kw(kw, part, **DISTURBANCE_KEYWORDS[name])
            if pos and name in ("sinusoid", "random"):  # values without a key would be silently dropped
                raise ParameterError(
                    f"{part!r}: {name} takes key=values only ({', '.join(DISTURBANCE_KEYWORDS[name])}), "
                    f"e.g. {name}:amp=1,2"
                )
            if name == "constant":
                terms.append(ConstantDisturbance(_need(pos, part, "one value per joint"), **args))
            elif name == "step":
                terms.append(StepDisturbance(_need(pos, part, "one value per joint"), **args))
            elif name == "sinusoid":
                terms.append(SinusoidDisturbance(**args))
            else:  # random
                args.setdefault("seed", seed + i)
                args["seed"] = check_seed(args["seed"], f"disturbance {part!r}: seed")
                if "components" in args:
                    args["components"] = integer(args["components"], f"disturbance {part!r}: components", minimum=1)
                terms.append(RandomDisturbance(nv=nv, **args))
        except TypeError as exc:
            raise ParameterError(f"disturbance {part!r}: {exc}") from None
    for term in terms:
        value = np.asarray(term.bound())
        if value.ndim and value.shape[-1] not in (1, nv):
            raise ParameterError(
                f"disturbance {term.describe()['type']!r} has {value.shape[-1]} values, the robot has {nv} joints"
            )
    if not terms:
        return NoDisturbance()
    total = terms[0]
    for term in terms[1:]:
        total = total + term
    return total


def _need(values, part, what):
    if not values:
        raise ParameterError(f"{part!r} needs {what}, e.g. constant:-10,20")
    return np.array(values)


def _kw(kw: dict, part: str, **names) -> dict:
    unknown = set(kw) - set(names)
    if unknown:
        raise ParameterError(f"{part!r}: unknown keyword(s) {sorted(unknown)}; valid: {sorted(names)}")
    return {names[k]: _value(v) for k, v in kw.items()}


def friction_keys() -> dict[str, tuple[str, ...]]:
    """Each friction model's name -> the keys its spec takes (``dahl:sigma0=1,1.2,...``), read from
    the models' constructors, plus ``typical`` (fractions of each joint's effort limit)."""
    import inspect

    from pidrobust.plant.friction import FRICTION_MODELS

    keys = {}
    for name, cls in FRICTION_MODELS.items():
        params = inspect.signature(cls).parameters.values()
        keys[name] = tuple(
            p.name for p in params if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY) and p.name != "sticking"
        )
    keys["typical"] = ("coulomb", "viscous")
    return keys


def friction_help() -> str:
    """One line listing every friction model with its keys, for ``--help``."""
    from pidrobust.plant.friction import FRICTION_SYNONYMS

    also = ", ".join(f"{other} = {name}" for other, name in FRICTION_SYNONYMS.items())
    listed = "; ".join(f"{name}[:{'=..,'.join(k)}=..]" if k else name for name, k in friction_keys().items())
    return (
        f"{listed}; identified (the friction of --model DIR/model.toml, its default there) "
        f"(static: viscous + Coulomb, the paper's 'static friction', Eq. 2; {also})"
    )


def parse_friction(text: str | None, robot):
    """A Friction model from ``none|static|stribeck|dahl|lugre[:key=values,...]``.

    ``static`` is viscous + Coulomb, the paper's "static friction" (Eq. 2; ``viscous-coulomb`` is
    a synonym). Defaults: the paper's parameters on the paper arm; elsewhere ``static`` reads the
    URDF ``<dynamics damping friction>`` and the other models need their parameters. A renamed key
    (``stribeck:static=`` for ``breakaway=``) is read as the new one with a DeprecationWarning, for
    one release.
    """
    from pidrobust.plant.friction import FRICTION_MODELS, FRICTION_SYNONYMS, ViscousCoulomb, friction_from_name

    if text is None:
        text = "none"
    name, pos, kw = parse_spec(text)
    name = FRICTION_SYNONYMS.get(name, name)
    identified = getattr(robot.description, "identified", None)
    if name == "identified" or (identified is not None and name in ("static", "stribeck", "sigmoid")):
        return _identified_friction(text, name, pos, kw, robot, identified)
    if name == "typical":
        from pidrobust.plant.friction import typical_friction

        if pos or set(kw) - {"coulomb", "viscous"} or any(len(v) != 1 for v in kw.values()):
            raise ParameterError(
                f"friction {text!r}: write typical[:coulomb=FRACTION,viscous=FRACTION], e.g. "
                "typical:coulomb=0.02,viscous=0.01 (fractions of each joint's URDF effort limit)"
            )
        return typical_friction(robot, **{k: v[0] for k, v in kw.items()})
    if pos:
        raise ParameterError(f"friction {text!r}: give parameters as key=values, e.g. dahl:sigma0=1,1.2")
    if name not in FRICTION_MODELS:
        valid = ", ".join([*friction_keys(), *FRICTION_SYNONYMS])
        raise ParameterError(f"unknown friction model {name!r}; valid names: {valid}")
    kw = _renamed_friction_keys(kw, name)
    known_keys(kw, friction_keys()[name], f"{name} friction key")
    params = {k: _value(v) for k, v in kw.items()}
    defaults = robot.entry.friction.get(name) if robot.entry is not None else None
    if defaults is not None:  # the arm's own parameters (the paper arm's section IV values)
        params = {**defaults, **params}
    elif name == "static" and not params:
        return ViscousCoulomb.from_urdf(robot)
    model = friction_from_name(name, **params)
    model.check_joints(robot.nv)
    return model


def _identified_friction(text, name, pos, kw, robot, identified):
    """The friction an identified model carries (``identified``: its fitted form; ``static``,
    ``stribeck``, ``sigmoid``: that form, where the file holds it), keys given overriding its values."""
    from pidrobust.plant.friction import identified_friction

    if identified is None:
        raise ParameterError(
            f"friction {text!r}: robot {robot.name!r} has no identified model; load it with "
            "--model DIR/model.toml (load_robot(..., model=...))"
        )
    if pos:
        raise ParameterError(f"friction {text!r}: give parameters as key=values")
    model = identified_friction(identified, name, **{k: _value(v) for k, v in kw.items()})
    model.check_joints(robot.nv)
    return model


def _renamed_friction_keys(kw: dict, name: str) -> dict:
    """``kw`` with the old names of renamed parameters (`RENAMED_PARAMETERS`) replaced by the new
    ones, each with a DeprecationWarning naming the new spelling; a key given under both names is refused."""
    import warnings

    from pidrobust.plant.friction import RENAMED_PARAMETERS

    out = dict(kw)
    for old, new in RENAMED_PARAMETERS.items():
        if old in out and new in friction_keys()[name]:
            if new in out:
                raise ParameterError(f"{name} friction: give {new}= only ({old}= is its deprecated name)")
            warnings.warn(
                f"friction key {name}:{old}= is deprecated and will be removed: use {name}:{new}=",
                DeprecationWarning,
                stacklevel=3,
            )
            out[new] = out.pop(old)
    return out


def apply_payload(robot, text: str | None):
    """The plant with a payload spec applied (``None``: the robot unchanged). The link name
    ``flange`` (and no link at all) means the arm's flange (`pidrobust.model.arms.flange_frame`)."""
    from pidrobust.model.arms import flange_frame

    if text is None:
        return robot
    link, sep, amount = text.partition(":")
    if not sep:
        link, amount = "flange", text
    if link.strip() == "flange":
        link = flange_frame(robot)
    amount = amount.strip()
    try:  # only the syntax is checked here; the robot's own errors (an unknown link, ...) pass through
        if amount.endswith("%"):
            fraction = float(amount[:-1]) / 100.0
        else:
            mass_text, _, com = amount.partition("@")
            mass = float(mass_text)
            com_xyz = [float(x) for x in com.split(",")] if com else [0.0, 0.0, 0.0]
            if len(com_xyz) != 3:
                raise ValueError("com needs x,y,z")
    except ValueError:
        raise ParameterError(
            f"payload {text!r}: write LINK:+10% (mass scale), LINK:KG or LINK:KG@x,y,z (point mass [kg] at [m])"
        ) from None
    if amount.endswith("%"):
        return robot.with_mass_scale(1.0 + fraction, links=[link])
    return robot.with_payload(link, mass, com=com_xyz)


def parse_armature(value):
    """Rotor inertia at the joints [kg m^2] as `Robot.with_armature` takes it, from a spec
    value: a number (every joint), a list (one per joint), a mapping joint -> value, or text
    ``"0.02"``, ``"0.02,0.01,..."`` or ``"JOINT=VALUE,..."``; None stays None (the arm's own).

    Raises:
        ParameterError: a value that is not a number, negative or not finite, or text mixing
            plain values and ``JOINT=VALUE`` tokens.
    """
    if value is None:
        return None
    if isinstance(value, str):
        tokens = [t.strip() for t in value.split(",") if t.strip()]
        named = ["=" in t for t in tokens]
        if (
            not tokens
            or (any(named) and not all(named))
            or any(t.partition("=")[0].strip() == "" for t in tokens if "=" in t)
        ):
            raise ParameterError(
                f"armature {value!r}: write VALUE (every joint), V1,V2,... (one per joint) or JOINT=VALUE,... [kg m^2]"
            )
        if all(named):
            value = {t.partition("=")[0].strip(): _number(t.partition("=")[2], f"armature {t}") for t in tokens}
        else:
            numbers = [_number(t, f"armature {value}") for t in tokens]
            value = numbers if len(numbers) > 1 else numbers[0]
    if isinstance(value, dict):
        return {str(k): _armature_number(v, f"armature {k}") for k, v in value.items()}
    if isinstance(value, list | tuple | np.ndarray):
        return np.array([_armature_number(v, "armature") for v in value])
    return _armature_number(value, "armature")


def _armature_number(value, what: str) -> float:
    """A rotor inertia [kg m^2]: a finite number >= 0 (text only as the text forms above, read there)."""
    return scalar(value, f"{what} [kg m^2]", nonnegative=True)


def parse_locks(texts: list[str] | None) -> dict[str, float]:
    """Joint locks ``["a=0.1,b=0", "c=2"]`` -> ``{"a": 0.1, "b": 0.0, "c": 2.0}`` [rad or m]."""
    out: dict[str, float] = {}
    for text in texts or []:
        for token in filter(None, (t.strip() for t in text.split(","))):
            name, sep, value = token.partition("=")
            if not sep or not name.strip():
                raise ParameterError(f"lock {text!r}: write JOINT=VALUE[,JOINT=VALUE...], e.g. panda_finger_joint1=0")
            try:
                number = float(value)
            except ValueError:
                raise ParameterError(f"lock {token}: {value.strip()!r} is not a number [rad or m]") from None
            out[name.strip()] = scalar(number, f"lock {token} [rad or m]")
    return out

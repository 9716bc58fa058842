"""Joint friction models.

Sign convention (the paper's Eq. 1): the friction torque ``F`` [N m] enters the plant as
``M(q) a = tau - C(q, v) v - G(q) - F - Td``, so a dissipative model has ``v . F >= 0``.

Every model works on arrays with a trailing joint axis (shape (..., nv)); parameters are
scalars, shape (nv,) or (batch, nv). Stateful models (Dahl, LuGre) expose their state:
``state_size`` (per joint, 0 or 1), ``initial_state(shape)``, ``state_derivative(z, v)``, and
``advance(z, v, dt)``, which the simulator calls once per physics step. ``advance`` is the exact
solution of the state equation for a velocity held over the step: both Dahl's and LuGre's
state equations are linear in the state at fixed velocity, ``dz/dt = rate (z_ss - z)``, so
``z <- z_ss + (z - z_ss) exp(-rate dt)`` is stable at any step and never overshoots ``z_ss``.

Sticking (``sticking``, `Friction.stick`; ``"no-reversal"`` by default for viscous + Coulomb,
Stribeck and LuGre, ``"none"`` switches it off; Dahl, the paper's dynamic model, has none): within a
physics step friction may bring a joint to rest but never reverse it, the stick-slip treatment of
MuJoCo's ``frictionloss``. Without it the explicit step makes the Coulomb term reverse a light
joint's velocity every step once ``dt Fc / M_jj`` exceeds the velocity (Kinova's wrist, 1.2e-4 kg
m^2 at 0.5 ms: 198 sign changes in 200 steps, a smaller step no cure). The rule asks who reversed
the joint: the velocity the step would reach without the friction's sticking part
(`Friction.sticking_torque`: the Coulomb / Stribeck term, LuGre's bristle force, never a
viscous term) is ``v_new + dt (M^-1 Fs)_j``; if it keeps the sign while ``v_new`` reverses,
friction did it and the step ends at rest, otherwise the drive did and the joint passes through
zero. A damper alone therefore never stops a joint (a viscous-only run equals the run without
the rule). ``M^-1`` is refreshed from the current configuration every 2048 steps (rounded up to
a multiple of the control ratio: the same schedule alone and in a batch of any size). A joint at rest feels no Coulomb term (``sgn(0) = 0``); with an exact sign, it stays at
rest while the step's other torques, ``|v_new| / (dt (M^-1)_jj)``, are within the holding level
(`Friction.holding_level`: Fc, or Stribeck's breakaway level Fs): Coulomb stiction, and then moves off
without friction for that one step. The logged friction torque of a held step is 0 (the hold is a
constraint, not a logged torque).

Names: ``static`` (`ViscousCoulomb`) is the paper's "static friction", viscous + Coulomb (Eq. 2;
``viscous-coulomb`` is a synonym, and the compiled step's kind), and only that. The Stribeck level
Fs of `Stribeck` and `LuGre` is ``breakaway``; its former name ``static`` is accepted, with a
DeprecationWarning, for one release. The *holding level* (`Friction.holding_level`) is the largest
friction torque that holds a joint at rest; its former name ``static_level`` is accepted for one
release (calling it warns; a subclass that overrides it is honoured, with a DeprecationWarning when
the class is defined).
"""

from __future__ import annotations

import functools
import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from pidrobust._checks import as_list, per_joint, scalar
from pidrobust._records import Records
from pidrobust.exceptions import ParameterError

if TYPE_CHECKING:
    from pidrobust.model.robot import Robot


class Friction:
    """Base class: no friction, no state."""

    name = "none"
    state_size = 0
    #: How friction stops a joint within a step: "none" or "no-reversal" (module notes, `stick`).
    sticking = "none"

    def initial_state(self, shape: tuple[int, ...]) -> np.ndarray:
        """Initial internal state, shape ``shape`` (..., nv) (empty for stateless models)."""
        return np.zeros(shape[:-1] + (0,)) if self.state_size == 0 else np.zeros(shape)

    def torque(self, v: np.ndarray, z: np.ndarray) -> np.ndarray:
        """Friction torque [N m] at joint velocity ``v`` [rad/s] and state ``z``, shape of ``v``."""
        return np.zeros_like(v)

    def state_derivative(self, v: np.ndarray, z: np.ndarray) -> np.ndarray:
        """dz/dt, shape of ``z``."""
        return np.zeros_like(z)

    def advance(self, v: np.ndarray, z: np.ndarray, dt: float) -> np.ndarray:
        """State after ``dt`` [s] at velocity ``v`` held constant."""
        return z

    def sticking_torque(self, v: np.ndarray, z: np.ndarray) -> np.ndarray:
        """The part [N m] of the friction torque that can stop a joint (the Coulomb / Stribeck term,
        LuGre's bristle force; not a viscous term), shape of ``v``; the whole torque for a model
        that does not say (`pidrobust.sim.kernel`'s ``_sticking_torque``)."""
        return self.torque(v, z)

    def damping(self) -> np.ndarray:
        """The model's viscous coefficient [N m s/rad], scalar or (nv,): the part linear in v (Fv;
        Dahl's sigma1; LuGre's sigma2, its bristle damping being a sticking torque), which an explicit step of ``dt``
        holds only while ``dt lambda_max(M^-1 diag(damping)) < 2`` (the simulator checks it)."""
        return np.zeros(1)

    def holding_level(self) -> np.ndarray:
        """The holding level: the largest friction torque [N m] that holds a joint at rest (stiction),
        scalar or (nv,); 0: none (Dahl, LuGre, whose bristles model it, and the tanh variants)."""
        return np.zeros(1)

    def static_level(self) -> np.ndarray:
        """Deprecated: `holding_level` (kept for one release, with a DeprecationWarning)."""
        _warn_renamed(f"{type(self).__name__}.static_level()", f"{type(self).__name__}.holding_level()")
        return _inherited_holding_level(self)

    def __init_subclass__(cls, **kwargs):
        """A subclass that overrides the former ``static_level`` (and not `holding_level`) keeps
        working for one release: its method is the class's holding level, with a DeprecationWarning
        when the class is defined."""
        super().__init_subclass__(**kwargs)
        if "static_level" in cls.__dict__ and "holding_level" not in cls.__dict__:
            warnings.warn(
                f"{cls.__name__} overrides Friction.static_level, which is deprecated and will be removed: "
                "override holding_level",
                DeprecationWarning,
                stacklevel=2,
            )
            cls.holding_level = _from_static_level(cls.__dict__["static_level"])

    def stick(self, v, v_new, sticking_torque, inverse_inertia, dt: float) -> np.ndarray:
        """The step's end velocities [rad/s]: friction, not the drive, may stop or hold a joint.

        Args:
            v: the velocity during the step [rad/s], shape (..., nv); v_new: the velocity the step
                reaches with every torque; sticking_torque: the step's `sticking_torque` [N m];
                inverse_inertia: ``M(q)^-1`` [1/(kg m^2)], shape (..., nv, nv); dt: the step [s].

        Returns:
            ``v_new`` where a joint stops: a moving joint whose reversal is the sticking torques'
            doing (without them, ``v_new + dt M^-1 Fs``, the velocity keeps its sign), a joint at rest
            whose holding torque ``|v_new| / (dt (M^-1)_jj)`` is within `holding_level`
            (``sticking == "no-reversal"``). The impulses that stop them act on the other joints
            through M^-1 (the compiled step's ``_stick_row``, held equal by the tests).
        """
        if self.sticking == "none":
            return np.asarray(v_new)
        v, fs = np.asarray(v, dtype=float), np.asarray(sticking_torque, dtype=float)
        out = np.array(v_new, dtype=float)
        Minv = np.broadcast_to(inverse_inertia, out.shape + out.shape[-1:])
        v_free = out + dt * np.einsum("...ji,...i->...j", Minv, fs)
        level = self.holding_level()
        held = (v == 0) & (level > 0) & (np.abs(out) <= dt * np.diagonal(Minv, axis1=-2, axis2=-1) * level)
        stops = held | ((v != 0) & (out * v < 0) & (fs * v > 0) & (v_free * v > 0))
        rows = list(zip(*np.nonzero(stops.any(axis=-1)), strict=True)) if out.ndim > 1 else [()] * bool(stops.any())
        for row in rows:
            _stop_joints(out[row], stops[row], Minv[row], v[row], level, dt)
        return out

    def steady_state(self, v: np.ndarray) -> np.ndarray:
        """The state the model settles to at a constant velocity ``v`` [rad/s] (empty when stateless)."""
        return self.initial_state(np.shape(v))

    def steady_torque(self, v: np.ndarray) -> np.ndarray:
        """The friction torque [N m] at a constant velocity ``v`` [rad/s] once the state has settled,
        shape of ``v``: what a joint following a slow reference meets (the design's prediction)."""
        v = np.asarray(v, dtype=float)
        return self.torque(v, self.steady_state(v))

    def level(self) -> np.ndarray:
        """The friction torque a joint meets at low speed [N m] (Coulomb, or the breakaway level
        of Stribeck / LuGre), scalar or (nv,): what a gain design treats as a disturbance."""
        for key in ("breakaway", "coulomb"):
            if hasattr(self, key):
                return np.asarray(getattr(self, key), dtype=float)
        return np.zeros(1)

    def check_joints(self, nv: int) -> None:
        """Raise DimensionError when a parameter does not fit ``nv`` joints."""
        from pidrobust._checks import check_joint_count

        for key, value in self.describe().items():
            if key not in ("type", "sticking"):
                check_joint_count(np.asarray(value), nv, f"friction {key}")

    def describe(self) -> dict:
        """JSON-friendly settings."""
        return {"type": self.name}

    def kernel_parameters(self) -> tuple[str, dict] | None:
        """``(kind, {slot name: value})`` for the compiled step (`pidrobust.sim.kernel`), from the
        model's record (`FrictionModel`: its kernel kind and slot names, each an attribute), or None:
        a model the kernel does not know (a user's subclass, even of a built-in class) runs through
        the generic Python path."""
        model = FRICTIONS.get(self.name)
        cls = NoFriction if type(self) is Friction else type(self)
        if model is None or model.kernel is None or cls is not model.cls:
            return None
        return (model.kernel, {slot: getattr(self, slot) for slot in model.slots})


def _from_static_level(static_level):
    """A subclass's override of the former ``static_level`` as its `Friction.holding_level`."""

    def holding_level(self):
        return static_level(self)

    holding_level.__doc__ = "The holding level: this class's override of the deprecated static_level."
    holding_level.from_static_level = True
    return holding_level


def _inherited_holding_level(model) -> np.ndarray:
    """The holding level of ``model``'s class chain without the ``static_level`` overrides (what the
    deprecated `Friction.static_level` returns, also to an override calling ``super().static_level()``)."""
    for cls in type(model).__mro__:
        method = cls.__dict__.get("holding_level")
        if method is not None and not getattr(method, "from_static_level", False):
            return method(model)
    raise AssertionError("Friction defines holding_level")  # pragma: no cover


def _stop_joints(v_new, stops, Minv, v, level, dt) -> None:
    """One row's stops (`Friction.stick`), in place: the friction impulses bring the stopped joints
    to rest through M^-1, a joint at rest's within ``dt`` times its holding level (one whose share of
    the load needs more slips with that impulse), and a joint those impulses reverse or leave within
    its holding level stops too (the compiled step's ``_stick_row``, held equal by the tests)."""
    before = v_new.copy()
    stops = stops.copy()
    level = np.broadcast_to(level, v_new.shape)
    bound = np.where(v == 0, dt * level, np.inf)
    held = np.zeros_like(v_new)
    slipping = np.zeros(v_new.shape, dtype=bool)
    while True:
        joints = np.flatnonzero(stops)
        for _ in range(1 if len(joints) == 1 else STOP_SWEEPS):
            change = 0.0
            for j in joints:
                lam = v_new[j] / Minv[j, j]
                total = held[j] + lam
                slipping[j] = abs(total) > bound[j]
                if slipping[j]:
                    total = bound[j] if total > 0 else -bound[j]
                    lam = total - held[j]
                held[j] = total
                change = max(change, abs(lam) - STOP_TOLERANCE * abs(total))
                v_new -= Minv[j] * lam
            if change <= 0.0:
                break
        slipping |= stops & (np.abs(held + v_new / np.diag(Minv)) > bound)  # residuals the friction cannot close
        v_new[stops & ~slipping] = 0.0
        moving = v != 0
        hit = ~stops & np.where(
            moving, (v_new * v < 0) & (before * v >= 0), (level > 0) & (np.abs(v_new) <= dt * np.diag(Minv) * level)
        )
        if not hit.any():
            return
        stops |= hit


def _sign(v, smoothing):
    """sgn(v), or tanh(v / smoothing) where smoothing > 0 (a float, or per row in a batch)."""
    if isinstance(smoothing, float):
        return np.tanh(v / smoothing) if smoothing > 0 else np.sign(v)
    smooth = smoothing > 0
    return np.where(smooth, np.tanh(v / np.where(smooth, smoothing, 1.0)), np.sign(v))


class NoFriction(Friction):
    """No friction."""


@dataclass(frozen=True, eq=False)
class ViscousCoulomb(Friction):
    """Viscous + Coulomb, the paper's "static friction" (Eq. 2): ``F = Fv v + Fc sgn(v)``.

    Its name in specs and on the command line is the paper's, ``static`` (``viscous-coulomb`` also
    works); the compiled step's kind is ``viscous-coulomb``.

    At exactly zero velocity the Coulomb term is zero (``sgn(0) = 0``): the model has no stiction
    and a joint at rest feels no friction. With ``smoothing`` > 0 [rad/s] the sign is replaced by
    ``tanh(v / smoothing)`` (a smooth variant, within 1 - tanh(3) = 0.5 % of Fc for
    |v| > 3 smoothing).

    Attributes:
        viscous: Fv [N m s/rad], >= 0.
        coulomb: Fc [N m], >= 0.
        smoothing: velocity scale [rad/s] of the tanh variant, 0 for the exact sign.
    """

    viscous: np.ndarray = 0.0
    coulomb: np.ndarray = 0.0
    smoothing: float = 0.0
    sticking: str = "no-reversal"
    name = "static"

    def __post_init__(self):
        object.__setattr__(self, "viscous", per_joint(self.viscous, "viscous (Fv)", nonnegative=True))
        object.__setattr__(self, "coulomb", per_joint(self.coulomb, "coulomb (Fc)", nonnegative=True))
        object.__setattr__(self, "smoothing", scalar(self.smoothing, "smoothing", nonnegative=True))
        _check_sticking(self)

    def sticking_torque(self, v, z):
        return self.coulomb * _sign(v, self.smoothing)

    def holding_level(self):
        return self.coulomb if self.smoothing == 0 else np.zeros(1)

    def damping(self):
        return self.viscous

    @classmethod
    def from_urdf(cls, robot, smoothing: float = 0.0) -> ViscousCoulomb:
        """Fv and Fc from the URDF's ``<dynamics damping friction>`` of each joint."""
        return cls(robot.urdf_damping, robot.urdf_friction, smoothing)

    def torque(self, v, z):
        return self.viscous * v + self.coulomb * _sign(v, self.smoothing)

    def describe(self):
        return {
            "type": self.name,
            "viscous": as_list(self.viscous),
            "coulomb": as_list(self.coulomb),
            "smoothing": self.smoothing,
            **_sticking_entry(self),
        }


#: Friction parameters renamed: the old name -> the new one (``static`` was the Stribeck level Fs).
#: The old names work for one release, with a DeprecationWarning (`_renamed`, the spec grammar).
RENAMED_PARAMETERS = {"static": "breakaway"}


def _renamed(cls):
    """Class decorator of a friction dataclass: its constructor takes each old name of
    `RENAMED_PARAMETERS` for the new one and ``model.<old>`` reads ``model.<new>``, each with a
    DeprecationWarning naming the new spelling (kept for one release)."""
    init = cls.__init__

    @functools.wraps(init)  # the signature (and the spec keys read from it) name the new parameters only
    def __init__(self, *args, **kwargs):
        for old, new in RENAMED_PARAMETERS.items():
            if old in kwargs:
                if new in kwargs:
                    raise ParameterError(f"{cls.__name__}: give {new} only ({old} is its deprecated name)")
                _warn_renamed(f"{cls.__name__}({old}=...)", f"{cls.__name__}({new}=...)")
                kwargs[new] = kwargs.pop(old)
        init(self, *args, **kwargs)

    cls.__init__ = __init__
    for old, new in RENAMED_PARAMETERS.items():
        setattr(cls, old, property(functools.partial(_read_renamed, old=old, new=new), doc=f"Deprecated: `{new}`."))
    return cls


def _read_renamed(model, old: str, new: str):
    _warn_renamed(f"{type(model).__name__}.{old}", f"{type(model).__name__}.{new}")
    return getattr(model, new)


def _warn_renamed(old: str, new: str) -> None:
    """The DeprecationWarning of a renamed friction parameter, pointing at the caller of its user."""
    warnings.warn(f"{old} is deprecated and will be removed: use {new}", DeprecationWarning, stacklevel=3)


@_renamed
@dataclass(frozen=True, eq=False)
class Stribeck(Friction):
    """Stribeck + viscous: ``F = (Fc + (Fs - Fc) exp(-(v/vs)^2)) sgn(v) + Fv v``.

    Attributes:
        coulomb: Fc [N m] >= 0; breakaway: Fs [N m] >= Fc, the breakaway level, the torque that
        sets a joint at rest moving (its holding level with the exact sign; ``static`` until this
        release, still accepted with a DeprecationWarning); stribeck_velocity: vs [rad/s] > 0; viscous: Fv [N m s/rad] >= 0;
        smoothing: as in `ViscousCoulomb`.
    """

    coulomb: np.ndarray = 1.0
    breakaway: np.ndarray = 1.5
    stribeck_velocity: np.ndarray = 0.1
    viscous: np.ndarray = 0.0
    smoothing: float = 0.0
    sticking: str = "no-reversal"
    name = "stribeck"

    def __post_init__(self):
        _stribeck_params(self)
        object.__setattr__(self, "viscous", per_joint(self.viscous, "viscous (Fv)", nonnegative=True))
        object.__setattr__(self, "smoothing", scalar(self.smoothing, "smoothing", nonnegative=True))
        _check_sticking(self)

    def sticking_torque(self, v, z):
        return self.curve(v) * _sign(v, self.smoothing)

    def holding_level(self):
        return self.breakaway if self.smoothing == 0 else np.zeros(1)

    def damping(self):
        return self.viscous

    def curve(self, v):
        """The Stribeck curve g(v) [N m] (positive), shape of ``v``."""
        return _stribeck_curve(self, v)

    def torque(self, v, z):
        return self.curve(v) * _sign(v, self.smoothing) + self.viscous * v

    def describe(self):
        return {
            "type": self.name,
            "coulomb": as_list(self.coulomb),
            "breakaway": as_list(self.breakaway),
            "stribeck_velocity": as_list(self.stribeck_velocity),
            "viscous": as_list(self.viscous),
            "smoothing": self.smoothing,
            **_sticking_entry(self),
        }


#: Gauss-Seidel sweeps of the stopped joints' impulses (`Friction.stick` and the compiled step's
#: `_stick_row`; exact for one joint): at most STOP_SWEEPS, ending at the first sweep that changes no
#: joint's impulse by more than STOP_TOLERANCE of it.
STOP_SWEEPS = 200
STOP_TOLERANCE = 1e-12

#: How a model may stop a joint within a step (`Friction.stick`).
STICKING = ("none", "no-reversal")


def _check_sticking(model) -> None:
    if model.sticking not in STICKING:
        raise ParameterError(f"sticking must be one of {', '.join(STICKING)}; got {model.sticking!r}")


def _stribeck_curve(model, v):
    """g(v) = Fc + (Fs - Fc) exp(-(v / vs)^2) [N m] of a model with coulomb, breakaway, stribeck_velocity."""
    return model.coulomb + (model.breakaway - model.coulomb) * np.exp(-((v / model.stribeck_velocity) ** 2))


def _stribeck_params(model) -> None:
    from pidrobust.exceptions import ParameterError

    object.__setattr__(model, "coulomb", per_joint(model.coulomb, "coulomb (Fc)", positive=True))
    object.__setattr__(model, "breakaway", per_joint(model.breakaway, "breakaway (Fs)", positive=True))
    object.__setattr__(
        model, "stribeck_velocity", per_joint(model.stribeck_velocity, "stribeck_velocity (vs)", positive=True)
    )
    if np.any(model.breakaway < model.coulomb):
        raise ParameterError(
            f"breakaway friction Fs {model.breakaway.tolist()} must be >= Coulomb friction Fc {model.coulomb.tolist()}"
        )


@dataclass(frozen=True, eq=False)
class Dahl(Friction):
    """Dahl dynamic friction as the paper uses it: ``F = sigma1 v + z``,
    ``dz/dt = sigma0 (v - |v| z / Fc)``.

    From ``z = 0``, ``|z| < Fc`` for ever: ``z`` relaxes towards ``Fc sgn(v)``.

    Attributes:
        sigma0: stiffness [N m/rad] > 0; sigma1: viscous [N m s/rad] >= 0; coulomb: Fc [N m] > 0.
    """

    sigma0: np.ndarray = 1.0
    sigma1: np.ndarray = 0.0
    coulomb: np.ndarray = 1.0
    name = "dahl"
    state_size = 1

    def __post_init__(self):
        object.__setattr__(self, "sigma0", per_joint(self.sigma0, "sigma0", positive=True))
        object.__setattr__(self, "sigma1", per_joint(self.sigma1, "sigma1", nonnegative=True))
        object.__setattr__(self, "coulomb", per_joint(self.coulomb, "coulomb (Fc)", positive=True))

    def torque(self, v, z):
        return self.sigma1 * v + z

    def state_derivative(self, v, z):
        return self.sigma0 * (v - np.abs(v) * z / self.coulomb)

    def advance(self, v, z, dt):
        # exact for v held over dt: z -> z_ss + (z - z_ss) exp(-sigma0 |v| dt / Fc), z_ss = Fc sgn(v)
        z_ss = self.steady_state(v)
        return z_ss + (z - z_ss) * np.exp((-(self.sigma0 / self.coulomb) * dt) * np.abs(v))

    def steady_state(self, v):
        return self.coulomb * np.sign(v)

    def damping(self):
        return self.sigma1

    def describe(self):
        return {
            "type": self.name,
            "sigma0": as_list(self.sigma0),
            "sigma1": as_list(self.sigma1),
            "coulomb": as_list(self.coulomb),
        }


@_renamed
@dataclass(frozen=True, eq=False)
class LuGre(Friction):
    """LuGre: bristle deflection z [rad], ``dz/dt = v - sigma0 |v| z / g(v)``,
    ``F = sigma0 z + sigma1 dz/dt + sigma2 v``, Stribeck curve ``g(v) = Fc + (Fs - Fc) exp(-(v/vs)^2)``.

    At constant velocity F converges to ``g(v) sgn(v) + sigma2 v``.

    Attributes:
        sigma0: bristle stiffness [N m/rad] > 0; sigma1: bristle damping [N m s/rad] >= 0;
        sigma2: viscous [N m s/rad] >= 0; coulomb: Fc [N m] > 0; breakaway: Fs >= Fc [N m], the
        Stribeck curve's level at rest (``static`` until this release, still accepted with a
        DeprecationWarning); stribeck_velocity: vs [rad/s] > 0.
    """

    sigma0: np.ndarray = 1e4
    sigma1: np.ndarray = 100.0
    sigma2: np.ndarray = 0.0
    coulomb: np.ndarray = 1.0
    breakaway: np.ndarray = 1.5
    stribeck_velocity: np.ndarray = 0.1
    sticking: str = "no-reversal"
    name = "lugre"
    state_size = 1

    def __post_init__(self):
        object.__setattr__(self, "sigma0", per_joint(self.sigma0, "sigma0", positive=True))
        object.__setattr__(self, "sigma1", per_joint(self.sigma1, "sigma1", nonnegative=True))
        object.__setattr__(self, "sigma2", per_joint(self.sigma2, "sigma2", nonnegative=True))
        _stribeck_params(self)
        _check_sticking(self)

    def sticking_torque(self, v, z):
        return self.torque(v, z) - self.sigma2 * v

    def damping(self):
        return self.sigma2  # the bristle damping sigma1 is part of the sticking torque, which the rule stops

    def curve(self, v):
        """The Stribeck curve g(v) [N m], shape of ``v``."""
        return _stribeck_curve(self, v)

    def state_derivative(self, v, z):
        return v - self.sigma0 * np.abs(v) * z / self.curve(v)

    def torque(self, v, z):
        return self.sigma0 * z + self.sigma1 * self.state_derivative(v, z) + self.sigma2 * v

    def advance(self, v, z, dt):
        g = self.curve(v)
        z_ss = np.sign(v) * g / self.sigma0
        return z_ss + (z - z_ss) * np.exp(-(self.sigma0 / g) * np.abs(v) * dt)

    def steady_state(self, v):
        return np.sign(v) * self.curve(v) / self.sigma0

    def describe(self):
        return {
            "type": self.name,
            "sigma0": as_list(self.sigma0),
            "sigma1": as_list(self.sigma1),
            "sigma2": as_list(self.sigma2),
            "coulomb": as_list(self.coulomb),
            "breakaway": as_list(self.breakaway),
            "stribeck_velocity": as_list(self.stribeck_velocity),
            **_sticking_entry(self),
        }


@dataclass(frozen=True, eq=False)
class Sigmoid(Friction):
    """The sigmoid friction of Gaz et al. (2019, RA-L 4(4), Eq. 9), as ``pidrobust identify`` fits it:
    ``F = phi1 / (1 + exp(-phi2 (v + phi3))) - phi1 / (1 + exp(-phi2 phi3))`` (zero at rest).

    Not a kind of the compiled step: it runs through the generic (Python) friction path
    (`Friction.kernel_parameters` is None), about two Python calls per step; it has no sticking rule.

    Attributes:
        phi1: the step's height [N m] >= 0; phi2: its steepness [s/rad] > 0; phi3: its shift [rad/s].
    """

    phi1: np.ndarray = 1.0
    phi2: np.ndarray = 10.0
    phi3: np.ndarray = 0.0
    name = "sigmoid"

    def __post_init__(self):
        object.__setattr__(self, "phi1", per_joint(self.phi1, "phi1", nonnegative=True))
        object.__setattr__(self, "phi2", per_joint(self.phi2, "phi2", positive=True))
        object.__setattr__(self, "phi3", per_joint(self.phi3, "phi3"))

    def torque(self, v, z):
        def logistic(x):
            return 0.5 * (1.0 + np.tanh(0.5 * x))

        return self.phi1 * (logistic(self.phi2 * (v + self.phi3)) - logistic(self.phi2 * self.phi3))

    def damping(self):
        return self.phi1 * self.phi2 / 4.0  # the steepest slope (at v = -phi3), for the explicit-step check

    def level(self):
        return self.phi1 / 2.0

    def describe(self):
        return {"type": self.name, "phi1": as_list(self.phi1), "phi2": as_list(self.phi2), "phi3": as_list(self.phi3)}


def identified_friction(model, form: str | None = None, **overrides) -> Friction:
    """The friction of an identified model (`pidrobust.model.identified.IdentifiedModel`): its fitted
    form (or ``form``: ``static``/``viscous-coulomb``, ``stribeck``, ``sigmoid``, where the file holds
    it), with ``overrides`` (parameter -> values) over the file's values. The offset is a sensor bias,
    not friction: it is not simulated.

    Raises:
        ParameterError: a form the file does not hold (the ones it holds are listed).
    """
    form = model.friction_form if form in (None, "identified") else FRICTION_SYNONYMS.get(form, form)
    key = "viscous-coulomb" if form == "static" else form
    if key not in model.friction:
        raise ParameterError(
            f"model file {model.path!r} holds no {form!r} friction; it holds {', '.join(model.friction)}"
        )
    params = {**{k: np.asarray(v) for k, v in model.friction[key].items()}, **overrides}
    cls = {"viscous-coulomb": ViscousCoulomb, "stribeck": Stribeck, "sigmoid": Sigmoid}[key]
    try:
        return cls(**params)
    except TypeError as exc:
        raise ParameterError(f"friction {form!r} of model file {model.path!r}: {exc}") from None


def _sticking_entry(model) -> dict:
    """``{"sticking": ...}`` where a model's sticking is not the default, else {}."""
    return {} if model.sticking == "no-reversal" else {"sticking": model.sticking}


@dataclass(frozen=True)
class FrictionModel:
    """Every fact about one friction model.

    Attributes:
        name: its spelling in specs, ``--friction`` and `friction_from_name` (the class's ``name``).
        cls: the class; ``cls(**params)`` builds it.
        kernel: the compiled step's kind (`pidrobust.sim.kernel.FRICTION_KINDS`) that runs the
            class's own instances (a subclass takes the generic path), or None: always the generic path.
        slots: the names of its kernel parameter slots F0 .. F5 in order, each an attribute of the model.
        synonyms: other spellings accepted for ``name``.
    """

    name: str
    cls: type
    kernel: str | None = None
    slots: tuple[str, ...] = ()
    synonyms: tuple[str, ...] = ()


#: The compiled step's friction parameter slots (F0 .. F5).
FRICTION_SLOT_COUNT = 6


def _check_model(model: FrictionModel, models: Records) -> None:
    if not (isinstance(model.cls, type) and issubclass(model.cls, Friction)):
        raise ParameterError(f"friction model {model.name!r}: cls must be a Friction subclass, got {model.cls!r}")
    if getattr(model.cls, "name", None) != model.name:
        raise ParameterError(f"friction model {model.name!r}: its class's name is {getattr(model.cls, 'name', None)!r}")
    if len(model.slots) > FRICTION_SLOT_COUNT or (model.slots and model.kernel is None):
        raise ParameterError(
            f"friction model {model.name!r}: slots name at most {FRICTION_SLOT_COUNT} kernel slots of its kernel kind"
        )
    taken = {n for m in models.values() for n in (m.name, *m.synonyms)}
    clash = [n for n in (model.name, *model.synonyms) if n in taken]
    if clash:
        raise ParameterError(f"friction model {model.name!r}: the names {clash} are taken")
    for other in models.values():  # a kernel kind reads its slots in one order
        if model.kernel is not None and other.kernel == model.kernel and other.slots != model.slots:
            raise ParameterError(
                f"friction model {model.name!r} runs as kernel kind {model.kernel!r} with slots {model.slots}, "
                f"but {other.name!r} gives that kind {other.slots}"
            )


#: name -> `FrictionModel`, in registration order.
FRICTIONS = Records("friction model")


def register_friction(model: FrictionModel) -> FrictionModel:
    """Add ``model`` to `FRICTIONS` (the spec grammar, `friction_from_name` and the compiled step's
    slot table read it); returns it. Raises ParameterError for a name, synonym or kernel kind taken."""
    return FRICTIONS.add(model, _check_model)


for _model in (
    FrictionModel("none", NoFriction, "none"),
    FrictionModel(
        "static", ViscousCoulomb, "viscous-coulomb", ("viscous", "coulomb", "smoothing"), ("viscous-coulomb",)
    ),
    FrictionModel(
        "stribeck", Stribeck, "stribeck", ("coulomb", "breakaway", "stribeck_velocity", "viscous", "smoothing")
    ),
    FrictionModel("dahl", Dahl, "dahl", ("sigma0", "sigma1", "coulomb")),
    FrictionModel("lugre", LuGre, "lugre", ("sigma0", "sigma1", "sigma2", "coulomb", "breakaway", "stribeck_velocity")),
):
    register_friction(_model)

#: Model names accepted by `friction_from_name` and ``--friction`` -> their classes; ``static`` is
#: viscous + Coulomb (the paper's "static friction", Eq. 2). A view of `FRICTIONS`.
FRICTION_MODELS = FRICTIONS.table(lambda models: {n: m.cls for n, m in models.items()})
#: Other names of the models: a synonym -> its name in `FRICTION_MODELS`.
FRICTION_SYNONYMS = FRICTIONS.table(lambda models: {o: n for n, m in models.items() for o in m.synonyms})
#: Kernel kind -> the names of its slots F0 .. (what ``Friction.kernel_parameters()`` names).
KERNEL_SLOTS = FRICTIONS.table(lambda models: {m.kernel: m.slots for m in models.values() if m.kernel})


def friction_from_name(name: str, **params) -> Friction:
    """Build a friction model from its name (``none|static|stribeck|dahl|lugre``, or a synonym of
    `FRICTION_SYNONYMS`) and parameters."""
    name = FRICTION_SYNONYMS.get(name, name)
    if name not in FRICTION_MODELS:
        raise ParameterError(f"unknown friction model {name!r}; valid names: {', '.join(FRICTION_MODELS)}")
    try:
        return FRICTION_MODELS[name](**params)
    except TypeError as exc:
        raise ParameterError(f"friction {name!r}: {exc}") from None


#: `typical_friction`'s default fractions of each joint's URDF effort limit: Coulomb [N m] and
#: viscous [N m s/rad, with a unit of 1 s/rad] per N m of effort.
TYPICAL_COULOMB, TYPICAL_VISCOUS = 0.02, 0.01


def typical_friction(
    robot: Robot, coulomb: float = TYPICAL_COULOMB, viscous: float = TYPICAL_VISCOUS, smoothing: float = 0.0
) -> ViscousCoulomb:
    """Viscous + Coulomb friction scaled to each joint's size by its URDF effort limit.

    CHOICE (URDFs rarely carry friction): ``Fc_j = coulomb * effort_j`` [N m] and
    ``Fv_j = viscous * effort_j`` [N m s/rad] with a unit of 1 s/rad. The defaults (2 %, 1 %)
    give UR5 Fc = 3 N m on the big joints and 0.56 N m on the wrists; Panda 1.74 and 0.24 N m
    (above the values identified for a real Panda, a conservative test).

    Raises:
        ParameterError: a joint without a positive effort limit (named): give Fv, Fc yourself.
    """
    effort = robot.effort_limit
    missing = [robot.joint_names[j] for j in np.flatnonzero(~(np.isfinite(effort) & (effort > 0)))]
    if missing:
        raise ParameterError(
            f"robot {robot.name!r}: joints {missing} have no effort limit to scale friction from; give the "
            "friction's values yourself (static:viscous=..,coulomb=.. [N m s/rad, N m]; in Python ViscousCoulomb)"
        )
    coulomb = scalar(coulomb, "typical friction's coulomb fraction", nonnegative=True)
    viscous = scalar(viscous, "typical friction's viscous fraction [s/rad]", nonnegative=True)
    return ViscousCoulomb(viscous=viscous * effort, coulomb=coulomb * effort, smoothing=smoothing)

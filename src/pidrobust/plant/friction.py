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

Sticking (``sticking``, :meth:`Friction.stick`): within a physics step friction may bring a joint
to rest but never reverse its velocity, the stick-slip treatment of MuJoCo's ``frictionloss`` and
most fixed-step simulators (``sticking = "no-reversal"``: viscous + Coulomb, Stribeck and
LuGre, whose bristle damping reverses a light joint in its sticking phase the same way; Dahl, the
paper's dynamic model, is left as it is). Without it the explicit step makes the Coulomb term
reverse a light joint's velocity every step once ``dt Fc / M_jj`` exceeds the velocity (Kinova's
wrist, 1.2e-4 kg m^2 at 0.5 ms: 198 sign changes in 200 steps, a smaller step no cure). The rule
decides per joint from the step's own velocity and friction torque, which is all a fixed step has
(no M^-1): a reversal that the drive, not friction, caused is stopped too and delayed by one
step, and a joint at rest feels no Coulomb term (sgn(0) = 0), so below the Coulomb level a joint
creeps at about ``dt |drive| / (2 M_jj)`` instead of holding (a true stiction hold needs the
joint's share of M^-1). The paper study's numbers move by less than 0.5 %.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from pidrobust._checks import as_list, per_joint, scalar
from pidrobust.exceptions import ParameterError

if TYPE_CHECKING:
    from pidrobust.model.robot import Robot


class Friction:
    """Base class: no friction, no state."""

    name = "none"
    state_size = 0
    #: How friction stops a joint within a step: "none" or "no-reversal" (module notes, :meth:`stick`).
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

    def stick(self, v: np.ndarray, v_new: np.ndarray, F: np.ndarray) -> np.ndarray:
        """The step's end velocity [rad/s]: friction may bring a joint to rest, never reverse it.

        Args:
            v: the velocity during the step [rad/s], shape (..., nv); v_new: the velocity the step
                would reach; F: the step's friction torque [N m] (opposing v where ``F v > 0``).

        Returns:
            ``v_new`` with 0 where it reverses v against friction (``sticking == "no-reversal"``);
            the compiled step's ``_stick`` (:mod:`pidrobust.sim.kernel`), held equal by the tests.
        """
        if self.sticking == "none":
            return v_new
        return np.where((v_new * v < 0) & (F * v > 0), 0.0, v_new)

    def level(self) -> np.ndarray:
        """The friction torque a joint meets at low speed [N m] (Coulomb, or the static peak of
        Stribeck / LuGre), scalar or (nv,): what a gain design treats as a disturbance."""
        for key in ("static", "coulomb"):
            if hasattr(self, key):
                return np.asarray(getattr(self, key), dtype=float)
        return np.zeros(1)

    def check_joints(self, nv: int) -> None:
        """Raise DimensionError when a parameter does not fit ``nv`` joints."""
        from pidrobust._checks import check_joint_count

        for key, value in self.describe().items():
            if key != "type":
                check_joint_count(np.asarray(value), nv, f"friction {key}")

    def describe(self) -> dict:
        """JSON-friendly settings."""
        return {"type": self.name}

    def kernel_parameters(self) -> tuple[str, tuple] | None:
        """``(kind, (F0, ..., F5))`` for the compiled step (:mod:`pidrobust.sim.kernel`), or None: a
        model the kernel does not know (a user's subclass) runs through the generic Python path."""
        return ("none", ()) if type(self) in (Friction, NoFriction) else None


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
    """The paper's static model, Eq. 2: ``F = Fv v + Fc sgn(v)``.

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
    name = "static"
    sticking = "no-reversal"

    def __post_init__(self):
        object.__setattr__(self, "viscous", per_joint(self.viscous, "viscous (Fv)", nonnegative=True))
        object.__setattr__(self, "coulomb", per_joint(self.coulomb, "coulomb (Fc)", nonnegative=True))
        object.__setattr__(self, "smoothing", scalar(self.smoothing, "smoothing", nonnegative=True))

    @classmethod
    def from_urdf(cls, robot, smoothing: float = 0.0) -> ViscousCoulomb:
        """Fv and Fc from the URDF's ``<dynamics damping friction>`` of each joint."""
        return cls(robot.urdf_damping, robot.urdf_friction, smoothing)

    def torque(self, v, z):
        return self.viscous * v + self.coulomb * _sign(v, self.smoothing)

    def kernel_parameters(self):
        return ("static", (self.viscous, self.coulomb, self.smoothing)) if type(self) is ViscousCoulomb else None

    def describe(self):
        return {
            "type": self.name,
            "viscous": as_list(self.viscous),
            "coulomb": as_list(self.coulomb),
            "smoothing": self.smoothing,
        }


@dataclass(frozen=True, eq=False)
class Stribeck(Friction):
    """Static Stribeck + viscous: ``F = (Fc + (Fs - Fc) exp(-(v/vs)^2)) sgn(v) + Fv v``.

    Attributes:
        coulomb: Fc [N m] >= 0; static: Fs [N m] >= Fc; stribeck_velocity: vs [rad/s] > 0;
        viscous: Fv [N m s/rad] >= 0; smoothing: as in :class:`ViscousCoulomb`.
    """

    coulomb: np.ndarray = 1.0
    static: np.ndarray = 1.5
    stribeck_velocity: np.ndarray = 0.1
    viscous: np.ndarray = 0.0
    smoothing: float = 0.0
    name = "stribeck"
    sticking = "no-reversal"

    def __post_init__(self):
        _stribeck_params(self)
        object.__setattr__(self, "viscous", per_joint(self.viscous, "viscous (Fv)", nonnegative=True))
        object.__setattr__(self, "smoothing", scalar(self.smoothing, "smoothing", nonnegative=True))

    def curve(self, v):
        """The Stribeck curve g(v) [N m] (positive), shape of ``v``."""
        return _stribeck_curve(self, v)

    def torque(self, v, z):
        return self.curve(v) * _sign(v, self.smoothing) + self.viscous * v

    def kernel_parameters(self):
        return (
            ("stribeck", (self.coulomb, self.static, self.stribeck_velocity, self.viscous, self.smoothing))
            if type(self) is Stribeck
            else None
        )

    def describe(self):
        return {
            "type": self.name,
            "coulomb": as_list(self.coulomb),
            "static": as_list(self.static),
            "stribeck_velocity": as_list(self.stribeck_velocity),
            "viscous": as_list(self.viscous),
            "smoothing": self.smoothing,
        }


def _stribeck_curve(model, v):
    """g(v) = Fc + (Fs - Fc) exp(-(v / vs)^2) [N m] of a model with coulomb, static, stribeck_velocity."""
    return model.coulomb + (model.static - model.coulomb) * np.exp(-((v / model.stribeck_velocity) ** 2))


def _stribeck_params(model) -> None:
    from pidrobust.exceptions import ParameterError

    object.__setattr__(model, "coulomb", per_joint(model.coulomb, "coulomb (Fc)", positive=True))
    object.__setattr__(model, "static", per_joint(model.static, "static (Fs)", positive=True))
    object.__setattr__(
        model, "stribeck_velocity", per_joint(model.stribeck_velocity, "stribeck_velocity (vs)", positive=True)
    )
    if np.any(model.static < model.coulomb):
        raise ParameterError(
            f"static friction Fs {model.static.tolist()} must be >= Coulomb friction Fc {model.coulomb.tolist()}"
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

    def kernel_parameters(self):
        return ("dahl", (self.sigma0, self.sigma1, self.coulomb)) if type(self) is Dahl else None

    def state_derivative(self, v, z):
        return self.sigma0 * (v - np.abs(v) * z / self.coulomb)

    def advance(self, v, z, dt):
        # exact for v held over dt: z -> z_ss + (z - z_ss) exp(-sigma0 |v| dt / Fc), z_ss = Fc sgn(v)
        if dt != self._rate_dt:  # -sigma0 dt / Fc, computed once per step size
            object.__setattr__(self, "_rate", -(self.sigma0 / self.coulomb) * dt)
            object.__setattr__(self, "_rate_dt", dt)
        z_ss = self.coulomb * np.sign(v)
        return z_ss + (z - z_ss) * np.exp(self._rate * np.abs(v))

    _rate_dt = None

    def describe(self):
        return {
            "type": self.name,
            "sigma0": as_list(self.sigma0),
            "sigma1": as_list(self.sigma1),
            "coulomb": as_list(self.coulomb),
        }


@dataclass(frozen=True, eq=False)
class LuGre(Friction):
    """LuGre: bristle deflection z [rad], ``dz/dt = v - sigma0 |v| z / g(v)``,
    ``F = sigma0 z + sigma1 dz/dt + sigma2 v``, Stribeck curve ``g(v) = Fc + (Fs - Fc) exp(-(v/vs)^2)``.

    At constant velocity F converges to ``g(v) sgn(v) + sigma2 v``.

    Attributes:
        sigma0: bristle stiffness [N m/rad] > 0; sigma1: bristle damping [N m s/rad] >= 0;
        sigma2: viscous [N m s/rad] >= 0; coulomb: Fc [N m] > 0; static: Fs >= Fc [N m];
        stribeck_velocity: vs [rad/s] > 0.
    """

    sigma0: np.ndarray = 1e4
    sigma1: np.ndarray = 100.0
    sigma2: np.ndarray = 0.0
    coulomb: np.ndarray = 1.0
    static: np.ndarray = 1.5
    stribeck_velocity: np.ndarray = 0.1
    name = "lugre"
    state_size = 1
    sticking = "no-reversal"

    def __post_init__(self):
        object.__setattr__(self, "sigma0", per_joint(self.sigma0, "sigma0", positive=True))
        object.__setattr__(self, "sigma1", per_joint(self.sigma1, "sigma1", nonnegative=True))
        object.__setattr__(self, "sigma2", per_joint(self.sigma2, "sigma2", nonnegative=True))
        _stribeck_params(self)

    def curve(self, v):
        """The Stribeck curve g(v) [N m], shape of ``v``."""
        return _stribeck_curve(self, v)

    def state_derivative(self, v, z):
        return v - self.sigma0 * np.abs(v) * z / self.curve(v)

    def torque(self, v, z):
        return self.sigma0 * z + self.sigma1 * self.state_derivative(v, z) + self.sigma2 * v

    def kernel_parameters(self):
        return (
            ("lugre", (self.sigma0, self.sigma1, self.sigma2, self.coulomb, self.static, self.stribeck_velocity))
            if type(self) is LuGre
            else None
        )

    def advance(self, v, z, dt):
        g = self.curve(v)
        z_ss = np.sign(v) * g / self.sigma0
        return z_ss + (z - z_ss) * np.exp(-(self.sigma0 / g) * np.abs(v) * dt)

    def describe(self):
        return {
            "type": self.name,
            "sigma0": as_list(self.sigma0),
            "sigma1": as_list(self.sigma1),
            "sigma2": as_list(self.sigma2),
            "coulomb": as_list(self.coulomb),
            "static": as_list(self.static),
            "stribeck_velocity": as_list(self.stribeck_velocity),
        }


#: Model names accepted by :func:`friction_from_name` and ``--friction``.
FRICTION_MODELS = {"none": NoFriction, "static": ViscousCoulomb, "stribeck": Stribeck, "dahl": Dahl, "lugre": LuGre}


def friction_from_name(name: str, **params) -> Friction:
    """Build a friction model from its name (``none|static|stribeck|dahl|lugre``) and parameters."""
    from pidrobust.exceptions import ParameterError

    if name not in FRICTION_MODELS:
        raise ParameterError(f"unknown friction model {name!r}; valid names: {', '.join(FRICTION_MODELS)}")
    try:
        return FRICTION_MODELS[name](**params)
    except TypeError as exc:
        raise ParameterError(f"friction {name!r}: {exc}") from None


def typical_friction(
    robot: Robot, coulomb: float = 0.02, viscous: float = 0.01, smoothing: float = 0.0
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
            f"robot {robot.name!r}: joints {missing} have no effort limit to scale friction from; "
            "build ViscousCoulomb(viscous=..., coulomb=...) with your own values"
        )
    if coulomb < 0 or viscous < 0:
        raise ParameterError(f"coulomb and viscous fractions must be >= 0, got {coulomb!r} and {viscous!r}")
    return ViscousCoulomb(viscous=viscous * effort, coulomb=coulomb * effort, smoothing=smoothing)

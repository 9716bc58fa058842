"""`Robot`: a Pinocchio model with its own data, dynamics queries and perturbed copies.

Shapes: ``q`` is (nq,), ``v``, ``a`` and ``tau`` are (nv,); matrices are (nv, nv). Units are SI:
rad, rad/s, rad/s^2, N m, kg, m.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, replace

import numpy as np
import pinocchio as pin

from pidrobust._checks import not_numbers, per_joint, scalar
from pidrobust.exceptions import DimensionError, ParameterError
from pidrobust.model.registry import ArmEntry
from pidrobust.model.solve import mirror_upper, solve_mass_row


@dataclass(frozen=True)
class Description:
    """Where a robot came from: enough to rebuild its visual geometry.

    Attributes:
        name: robot name (``"paper"``, an example-robot-data name, or the URDF's name).
        source: the string passed to `load_robot`.
        urdf_xml: the URDF text.
        urdf_path: the URDF file, if there is one.
        package_dirs: directories that resolve ``package://`` mesh paths.
        locked_joints: ``(joint name, value)`` pairs removed by `Robot.with_locked_joints`
            (rebuild a geometry model from the URDF, then reduce it with the same locks).
        entry: the registry entry it was loaded by name from (None for a URDF file or text).
        identified: the identified model applied to it (`pidrobust.model.identified.IdentifiedModel`,
            ``load_robot(..., model=)``), or None.
    """

    name: str
    source: str
    urdf_xml: str
    urdf_path: str | None = None
    package_dirs: tuple[str, ...] = ()
    locked_joints: tuple[tuple[str, float], ...] = ()
    entry: ArmEntry | None = None
    identified: object = None


class Robot:
    """A rigid-body model (Pinocchio ``Model``) that owns its own ``Data``.

    Two ``Robot`` objects never share a ``Data``: the simulated plant and a controller's nominal
    model are separate objects (see `copy`, `with_payload`, `with_mass_scale`).

    Attributes:
        model: the ``pinocchio.Model``.
        data: its ``pinocchio.Data``.
        description: where it came from (`Description`).
        q_home: a home configuration, shape (nq,).
    """

    def __init__(self, model: pin.Model, description: Description, q_home: np.ndarray | None = None):
        self.model = model
        self.data = model.createData()
        self.description = description
        self.has_mimic = any(j.shortname() == "JointModelMimic" for j in model.joints)
        self.q_home = pin.neutral(model) if q_home is None else np.array(q_home, dtype=float)

    # ------------------------------------------------------------------ properties
    @property
    def name(self) -> str:
        return self.description.name

    @property
    def entry(self) -> ArmEntry | None:
        """The registry entry this robot was loaded from by name (None for a URDF file or text)."""
        return self.description.entry

    @property
    def nq(self) -> int:
        return self.model.nq

    @property
    def nv(self) -> int:
        return self.model.nv

    @property
    def joint_names(self) -> list[str]:
        """Names of the joints that carry a degree of freedom, in ``v`` order (mimic joints excluded)."""
        return [self.model.names[j] for j in range(1, self.model.njoints) if self.model.joints[j].nv > 0]

    @property
    def lower_position_limit(self) -> np.ndarray:
        """Lower joint limits [rad or m], shape (nq,)."""
        return np.array(self.model.lowerPositionLimit[: self.nq])

    @property
    def upper_position_limit(self) -> np.ndarray:
        """Upper joint limits [rad or m], shape (nq,)."""
        return np.array(self.model.upperPositionLimit[: self.nq])

    @property
    def velocity_limit(self) -> np.ndarray:
        """Joint velocity limits [rad/s], shape (nv,)."""
        return np.array(self.model.velocityLimit[: self.nv])

    @property
    def effort_limit(self) -> np.ndarray:
        """Joint effort (torque) limits [N m], shape (nv,)."""
        return np.array(self.model.effortLimit[: self.nv])

    @property
    def urdf_damping(self) -> np.ndarray:
        """URDF ``<dynamics damping>`` per joint [N m s/rad], shape (nv,)."""
        return np.array(self.model.damping[: self.nv])

    @property
    def urdf_friction(self) -> np.ndarray:
        """URDF ``<dynamics friction>`` per joint (Coulomb level) [N m], shape (nv,)."""
        return np.array(self.model.friction[: self.nv])

    @property
    def armature(self) -> np.ndarray:
        """Rotor inertia reflected at each joint [kg m^2] (Pinocchio's ``model.armature``), shape (nv,).

        CRBA, ABA and RNEA add it to the diagonal of M(q); a URDF carries none (zeros)."""
        return np.array(self.model.armature[: self.nv])

    @property
    def gravity_vector(self) -> np.ndarray:
        """Gravity acceleration in the world frame [m/s^2], shape (3,)."""
        return np.array(self.model.gravity.linear)

    def fingerprint(self) -> str:
        """A digest of what the dynamics depend on, read from the model now (hex text, 32 chars).

        It covers the joint structure (types, axes, parents, nq, nv), every body's inertia (mass,
        centre of mass, rotational inertia), the joint placements, the armature and gravity: two robots
        with equal fingerprints have the same M(q), C(q, v) and G(q). Caches of model-derived
        values key on it, so that a model changed in place (``robot.model.inertias[j] = ...``) is
        never answered from a stale entry. About 25 us for a 7-joint arm.
        """
        return self.fingerprints()[0]

    def kinematic_fingerprint(self) -> str:
        """A digest of the kinematics alone (joint structure, axes and placements; not the inertias,
        armature or gravity), hex text. Robots with equal kinematic fingerprints have the same body
        Jacobians J_i(q), so ``M(q) = sum_i J_i^T Y_i J_i + diag(armature)`` differs between them
        only through the body inertias Y_i (`spatial_inertias`) and the armature."""
        return self.fingerprints()[1]

    def fingerprints(self) -> tuple[str, str]:
        """(`fingerprint`, `kinematic_fingerprint`), read from the model in one pass."""
        m = self.model
        names = " ".join(j.shortname() for j in m.joints).encode()
        kinematics = [np.array([m.nq, m.nv, m.njoints, *m.parents], dtype=float)]
        kinematics += [X.homogeneous.ravel() for X in m.jointPlacements]
        kinematics += [np.asarray(j.extract().axis, dtype=float) for j in m.joints if "Unaligned" in j.shortname()]
        inertial = [Y.toDynamicParameters() for Y in m.inertias]
        inertial += [np.asarray(m.armature, dtype=float), np.asarray(m.gravity.vector, dtype=float)]
        kinematic = np.concatenate(kinematics)
        full = hashlib.blake2b(np.concatenate([kinematic, *inertial]).tobytes(), digest_size=16)
        full.update(names)
        kin = hashlib.blake2b(kinematic.tobytes(), digest_size=16)
        kin.update(names)
        return full.hexdigest(), kin.hexdigest()

    def spatial_inertias(self) -> np.ndarray:
        """Each body's spatial inertia Y_i [kg, kg m, kg m^2] in its joint frame, shape (njoints, 6, 6)
        (body 0: the universe), as ``M(q) = sum_i J_i^T Y_i J_i + diag(armature)`` weighs it."""
        return np.stack([Y.matrix() for Y in self.model.inertias])

    def __repr__(self) -> str:
        return f"Robot({self.name!r}, nq={self.nq}, nv={self.nv}, joints={self.joint_names})"

    # ------------------------------------------------------------------ checks
    def _vec(self, x, size: int, name: str) -> np.ndarray:
        arr = np.asarray(x, dtype=float)
        if arr.shape != (size,):
            raise DimensionError(f"{name} must have shape ({size},) for robot {self.name!r}, got {arr.shape}")
        return arr

    # ------------------------------------------------------------------ dynamics
    def mass_matrix(self, q) -> np.ndarray:
        """Joint-space inertia matrix M(q) [kg m^2] by CRBA, symmetric, shape (nv, nv)."""
        q = self._vec(q, self.nq, "q")
        return mirror_upper(pin.crba(self.model, self.data, q))

    def coriolis_matrix(self, q, v) -> np.ndarray:
        """Coriolis and centripetal matrix C(q, v) [kg m^2/s], shape (nv, nv); C(q, v) v is the
        velocity-product torque, and Mdot - 2C is skew-symmetric."""
        q, v = self._vec(q, self.nq, "q"), self._vec(v, self.nv, "v")
        return np.array(pin.computeCoriolisMatrix(self.model, self.data, q, v))

    def gravity(self, q) -> np.ndarray:
        """Generalized gravity torque G(q) [N m], shape (nv,)."""
        q = self._vec(q, self.nq, "q")
        return np.array(pin.computeGeneralizedGravity(self.model, self.data, q))

    def nonlinear_effects(self, q, v) -> np.ndarray:
        """C(q, v) v + G(q) [N m], shape (nv,)."""
        q, v = self._vec(q, self.nq, "q"), self._vec(v, self.nv, "v")
        return np.array(pin.nonLinearEffects(self.model, self.data, q, v))

    def inverse_dynamics(self, q, v, a) -> np.ndarray:
        """Joint torque tau = M(q) a + C(q, v) v + G(q) [N m] by RNEA, shape (nv,)."""
        q, v, a = self._vec(q, self.nq, "q"), self._vec(v, self.nv, "v"), self._vec(a, self.nv, "a")
        return np.array(pin.rnea(self.model, self.data, q, v, a))

    def forward_dynamics(self, q, v, tau) -> np.ndarray:
        """Joint acceleration a = M(q)^-1 (tau - C(q, v) v - G(q)) [rad/s^2], shape (nv,).

        ABA where Pinocchio supports it; for models with mimic joints (the paper arm's geared
        rotor) CRBA plus the simulator's solve (`pidrobust.model.solve.solve_mass_row`:
        closed form for two joints, Cholesky otherwise).
        """
        q, v, tau = self._vec(q, self.nq, "q"), self._vec(v, self.nv, "v"), self._vec(tau, self.nv, "tau")
        return self._forward_dynamics_unchecked(q, v, tau)

    def _forward_dynamics_unchecked(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        if not self.has_mimic:
            return pin.aba(self.model, self.data, q, v, tau)
        M = pin.crba(self.model, self.data, q)  # full and symmetric (Pinocchio >= 3); the solve reads the lower half
        h = pin.nonLinearEffects(self.model, self.data, q, v)
        a = np.empty(self.nv)
        solve_mass_row(M, h, np.ascontiguousarray(tau, dtype=float), a)  # the simulator's solve, bit for bit
        return a

    def integrate(self, q, v, dt: float) -> np.ndarray:
        """Configuration reached from q moving at velocity v [rad/s] for dt [s], shape (nq,)."""
        q, v = self._vec(q, self.nq, "q"), self._vec(v, self.nv, "v")
        return pin.integrate(self.model, q, v * float(dt))

    def kinetic_energy(self, q, v) -> float:
        """Kinetic energy 1/2 v^T M(q) v [J]."""
        v = self._vec(v, self.nv, "v")
        return 0.5 * float(v @ self.mass_matrix(q) @ v)

    def potential_energy(self, q) -> float:
        """Gravitational potential energy [J] (zero at the world origin height)."""
        q = self._vec(q, self.nq, "q")
        if self.has_mimic:  # computePotentialEnergy rejects mimic joints: -m_total g . c_com is the same
            com = pin.centerOfMass(self.model, self.data, q)
            return -float(self.data.mass[0] * self.model.gravity.linear @ com)
        return float(pin.computePotentialEnergy(self.model, self.data, q))

    def frame_position(self, q, frame: str) -> np.ndarray:
        """World position [m] of a frame (link or joint name), shape (3,)."""
        q = self._vec(q, self.nq, "q")
        fid = self.frame_id(frame)
        pin.framesForwardKinematics(self.model, self.data, q)
        return np.array(self.data.oMf[fid].translation)

    def frame_id(self, frame: str) -> int:
        """Index of a frame by name; unknown names raise with the list of valid ones.

        Where several frames share the name (a link and the fixed joint of the same name that
        locking leaves, SO-100's ``gripper``), the link (Pinocchio's ``BODY`` frame) is chosen,
        then a fixed joint, an operational frame, a joint: by type, never Pinocchio's "Several
        frames match the filter"."""
        if not self.model.existFrame(frame):
            names = sorted({f.name for f in self.model.frames})
            raise ParameterError(f"robot {self.name!r} has no link or frame {frame!r}; valid names: {names}")
        matches = [i for i, f in enumerate(self.model.frames) if f.name == frame]
        if len(matches) == 1:
            return matches[0]
        order = (pin.FrameType.BODY, pin.FrameType.FIXED_JOINT, pin.FrameType.OP_FRAME, pin.FrameType.JOINT)
        rank = {t: r for r, t in enumerate(order)}
        return min(matches, key=lambda i: (rank.get(self.model.frames[i].type, len(order)), i))

    @property
    def end_effector_frame(self) -> str:
        """Name of the last frame in the model not carried by a mimic joint (the tip of the chain), used for paths."""
        mimic = {j for j, joint in enumerate(self.model.joints) if joint.shortname() == "JointModelMimic"}
        return next(f.name for f in reversed(self.model.frames) if f.parentJoint not in mimic)

    # ------------------------------------------------------------------ copies
    def copy(self) -> Robot:
        """An independent copy (own ``Model`` and ``Data``)."""
        return Robot(pin.Model(self.model), self.description, self.q_home)

    def with_payload(self, link: str, mass: float, com=(0.0, 0.0, 0.0), inertia=None) -> Robot:
        """A copy with a rigid payload attached to ``link``.

        Args:
            link: name of the link (frame) that carries the payload.
            mass: payload mass [kg], > 0 (a negative value removes mass, allowed while the
                resulting body stays physical).
            com: payload centre of mass in the link frame [m], shape (3,).
            inertia: payload rotational inertia about its centre of mass [kg m^2], shape (3, 3);
                default zero (a point mass).

        Returns:
            A new ``Robot`` whose joint inertia is Pinocchio's sum of the body and the payload.
        """
        mass = scalar(mass, "payload mass [kg]")
        if mass == 0.0:
            raise ParameterError(f"payload mass must be finite and non-zero [kg], got {mass!r}")
        com = per_joint(com, "payload com [m]")
        if com.shape != (3,):
            raise DimensionError(f"payload com must be three finite numbers [m], got {com!r}")
        inertia = np.zeros((3, 3)) if inertia is None else per_joint(inertia, "payload inertia [kg m^2]")
        if inertia.shape != (3, 3):
            raise DimensionError(f"payload inertia must be a finite (3, 3) matrix [kg m^2], got shape {inertia.shape}")
        frame = self.model.frames[self.frame_id(link)]
        added = frame.placement.act(pin.Inertia(mass, com, inertia))
        out = self.copy()
        joint = frame.parentJoint
        total = out.model.inertias[joint] + added
        if not (np.isfinite(total.mass) and np.all(np.isfinite(total.inertia))):
            raise ParameterError(
                f"payload of {mass:g} kg at {com.tolist()} m on {link!r}: the body's inertia is too large for a float"
            )
        if total.mass <= 0.0 or np.linalg.eigvalsh(total.inertia)[0] < -1e-12:
            raise ParameterError(
                f"payload of {mass:g} kg on {link!r} leaves a body with mass {total.mass:g} kg or a "
                "non-positive inertia; use a smaller negative change"
            )
        out.model.inertias[joint] = total
        out.data = out.model.createData()
        return out._checked_mass(f"payload of {mass:g} kg on {link!r}")

    def _checked_mass(self, what: str) -> Robot:
        """``self``, or a ParameterError saying how ``what`` (a payload, a mass scale) made M(q)
        unusable at the home configuration (`mass_problem`)."""
        problem = mass_problem(self, self.q_home)
        if problem is not None:
            raise ParameterError(f"{what}: {problem}")
        return self

    def with_armature(self, values) -> Robot:
        """A copy whose joints carry rotor inertia (armature) reflected at the joint [kg m^2].

        A geared actuator adds ``J_rotor * ratio^2`` to the diagonal of M(q) (typically 0.01-0.1
        kg m^2 at an arm's joints); Pinocchio's CRBA, ABA and RNEA see it through
        ``model.armature``, so the design, the stability check, the simulation and the analyses do
        too. The given values replace the joints' armature (those not named keep theirs).

        Args:
            values: one value for every joint (a number), one per joint (shape (nv,)), or a
                mapping joint name -> value; each finite and >= 0 [kg m^2].

        Returns:
            A new ``Robot``; this one is unchanged.

        Raises:
            ParameterError: a negative or non-finite value, an unknown joint name (the valid ones
                are listed). DimensionError: a vector whose length is not nv.
        """
        names = self.joint_names
        armature = self.armature
        if isinstance(values, dict):
            unknown = [k for k in values if k not in names]
            if unknown:
                raise ParameterError(f"armature: robot {self.name!r} has no joint {unknown[0]!r}; valid: {names}")
            items = [(names.index(k), v) for k, v in values.items()]
        else:
            arr = None if not_numbers(values) else np.asarray(values, dtype=float)
            if arr is None or arr.ndim > 1:
                raise ParameterError(
                    f"armature must be a number, one per joint or a mapping joint -> value, got {values!r}"
                )
            if arr.ndim == 1 and arr.shape != (self.nv,):
                raise DimensionError(
                    f"armature has {arr.shape[0]} values, robot {self.name!r} has {self.nv} joints; "
                    "give one value for all or one per joint"
                )
            items = list(enumerate(np.broadcast_to(arr, (self.nv,))))
        for j, v in items:
            armature[j] = scalar(v, f"armature of joint {names[j]!r} [kg m^2]", nonnegative=True)
        out = self.copy()
        out.model.armature[: self.nv] = armature
        out.data = out.model.createData()
        return out

    def with_mass_scale(self, scale: float, links: list[str] | None = None) -> Robot:
        """A copy whose bodies' masses and rotational inertias are multiplied by ``scale`` (> 0).

        Args:
            scale: the factor, > 0 (1.1 is a 10 % heavier robot).
            links: names of the links to scale (their parent joints' bodies); default all.
        """
        scale = scalar(scale, "mass scale", positive=True)
        out = self.copy()
        if links is None:
            joints = range(1, out.model.njoints)
        else:
            joints = sorted({self.model.frames[self.frame_id(name)].parentJoint for name in links})
        for j in joints:
            Y = out.model.inertias[j]
            out.model.inertias[j] = pin.Inertia(Y.mass * scale, Y.lever, Y.inertia * scale)
        out.data = out.model.createData()
        return out._checked_mass(f"mass scale {scale:g}")

    def with_locked_joints(self, locks: dict[str, float]) -> Robot:
        """A copy with some joints locked (removed) at fixed values: Pinocchio's reduced model.

        The locked joints become rigid: their bodies ride on their parents at the given value,
        so the reduced M, C and G are the rows and columns of the full model's free joints at
        that value with zero velocity on the locked ones. Limits, damping and friction of the
        free joints are kept; ``q_home`` keeps the free joints' entries.

        Args:
            locks: joint name -> value [rad or m] (an angle [rad] for a continuous joint); each
                value must lie within the joint's position limits.

        Raises:
            ParameterError: unknown joint name (the message lists the valid ones), a value outside
                the joint's limits, a joint Pinocchio cannot lock, or every joint locked.
        """
        if not locks:
            return self.copy()
        q = np.array(self.q_home, dtype=float)
        ids = [self._set_lock(q, name, value) for name, value in locks.items()]
        if len(ids) == len(self.joint_names):
            raise ParameterError(f"locking every joint of {self.name!r} leaves nothing to control; keep at least one")
        model = self._reduced_model(ids, q, locks)
        q_home = np.concatenate(
            [
                q[self.model.joints[self.model.getJointId(model.names[j])].idx_q :][: model.joints[j].nq]
                for j in range(1, model.njoints)
            ]
        )
        locked = self.description.locked_joints + tuple((n, float(v)) for n, v in locks.items())
        return Robot(model, replace(self.description, locked_joints=locked), q_home)

    def _set_lock(self, q: np.ndarray, name: str, value) -> int:
        """Write joint ``name``'s lock ``value`` [rad or m] into the configuration q (nq,); its joint id.

        Raises:
            ParameterError: an unknown joint, a value not finite or outside the joint's limits, a
                joint that no single value locks."""
        if name not in self.joint_names:
            raise ParameterError(
                f"cannot lock joint {name!r}: robot {self.name!r} has no such joint; valid: {self.joint_names}"
            )
        value = scalar(value, f"lock value of joint {name!r} [rad or m]")
        jid = self.model.getJointId(name)
        joint = self.model.joints[jid]
        i = joint.idx_q
        if joint.nq == 1:
            lo, hi = self.model.lowerPositionLimit[i], self.model.upperPositionLimit[i]
            if hi >= lo and not (lo - 1e-9 <= value <= hi + 1e-9):
                raise ParameterError(
                    f"lock value {value:g} of joint {name!r} is outside its limits [{lo:g}, {hi:g}]; "
                    "give a value within them"
                )
            q[i] = value
        elif joint.nq == 2 and joint.nv == 1:  # continuous joint stored as (cos, sin)
            q[i : i + 2] = np.cos(value), np.sin(value)
        else:
            raise ParameterError(f"joint {name!r} ({joint.shortname()}) cannot be locked at one value")
        return jid

    def _reduced_model(self, ids: list[int], q: np.ndarray, locks: dict) -> pin.Model:
        """Pinocchio's reduced model with the joints ``ids`` locked at q (their frames keep their names).

        Pinocchio 4.1 refuses to lock a joint whose name is also a link's name (SO-100's
        "gripper"): renamed copies are locked, then the new fixed frames get their names back."""
        work = pin.Model(self.model)
        temporary = {}
        for jid in ids:
            name = work.names[jid]
            temporary[f"{name}__pidrobust_locked"] = name
            work.names[jid] = f"{name}__pidrobust_locked"
            for frame in work.frames:
                if frame.name == name and frame.type == pin.FrameType.JOINT:
                    frame.name = f"{name}__pidrobust_locked"
        try:
            model = pin.buildReducedModel(work, sorted(ids), q)
        except (RuntimeError, ValueError) as exc:
            if self.has_mimic and "mimic" in str(exc).lower():
                raise ParameterError(
                    f"cannot lock joints {sorted(locks)} of {self.name!r}: a <mimic> joint follows one of them "
                    "(Pinocchio cannot lock a joint that another joint mimics); lock other joints"
                ) from None
            raise ParameterError(f"Pinocchio cannot lock joints {sorted(locks)} of {self.name!r}: {exc}") from None
        for frame in model.frames:
            if frame.name in temporary:
                frame.name = temporary[frame.name]
        return model


#: Below this fraction of M(q)'s largest diagonal entry a joint's entry is lost to round-off (double
#: precision keeps about 16 digits; the step solves M a = tau with it).
CONDITION_FLOOR = 1e-12
#: A joint whose M(q) diagonal entry is at most this [kg m^2 or kg] moves no mass at all (a massless
#: finger: exactly 0, or round-off), whatever the rest of the arm weighs.
MASSLESS = 1e-12
#: CHOICE: the heaviest body [kg] an arm can mean (1000 t: the largest industrial arms and their
#: payloads weigh a few t); above it a mass is a typo or a unit slip (g for kg twice over).
MAX_BODY_MASS = 1e6


def mass_problem(robot: Robot, q) -> str | None:
    """What makes ``robot``'s M(q) unusable at ``q`` [rad], shape (nq,), said as its cause, or None.

    Non-finite entries (a mass or inertia too large for a float); a body heavier than
    `MAX_BODY_MASS`; joints that move no mass (their links massless: M singular); or joints whose
    entry is a round-off of the largest (below `CONDITION_FLOOR` of it) while they do move mass:
    M ill-conditioned, a mass or inertia absurdly large or small against the rest of the arm (the
    extreme joints and the heaviest body [kg] named).
    """
    M = robot.mass_matrix(q)
    names = robot.joint_names
    bodies = [(robot.model.inertias[j].mass, robot.model.names[j]) for j in range(1, robot.model.njoints)]
    mass, joint = max(bodies) if bodies else (0.0, "")
    if not np.all(np.isfinite(M)):
        return (
            f"robot {robot.name!r}: M(q) is not finite: the body on joint {joint!r} ({mass:.3g} kg) or its inertia "
            "is too large for a float; check its <mass> and <inertia> (and any payload or mass scale)"
        )
    if mass > MAX_BODY_MASS:
        return (
            f"robot {robot.name!r}: the body on joint {joint!r} weighs {mass:.3g} kg, absurdly large for an arm "
            f"(more than {MAX_BODY_MASS:g} kg); check its <mass> (and any payload or mass scale)"
        )
    diag = np.diag(M)
    scale = max(float(diag.max()), 1e-300)
    lost = diag <= CONDITION_FLOOR * scale
    dead = [names[j] for j in np.flatnonzero(lost & (diag <= MASSLESS))]
    if dead:
        return (
            f"robot {robot.name!r}: joints {dead} move no mass (their links have zero mass and inertia), so "
            f"M(q) is singular and the arm cannot be simulated; lock them (lock {dead[0]}=0 or lock_fingers; "
            "Robot.with_locked_joints) or give their links an <inertial>"
        )
    if np.any(lost):
        light, heavy = names[int(np.argmin(diag))], names[int(np.argmax(diag))]
        return (
            f"robot {robot.name!r}: M(q) is ill-conditioned: its diagonal spans {scale / diag.min():.3g} "
            f"({diag.min():.3g} at {light!r} to {scale:.3g} at {heavy!r}), beyond what double precision resolves: "
            f"a mass or inertia is absurdly large or small against the rest of the arm (the heaviest body: "
            f"{mass:.3g} kg on joint {joint!r}); check the <mass> and <inertia> of the links these joints move "
            "(and any payload or mass scale)"
        )
    return None

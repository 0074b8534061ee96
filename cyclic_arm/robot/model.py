"""The :class:`Robot`: a read-only wrapper around a Pinocchio model of a fixed-base arm.

It provides the terms of the equation of motion (1),

    B(q) q̈ + c(q̇, q) + d = f,

with B from CRBA (symmetrised), c from the nonlinear effects (Coriolis, centripetal
and gravity), and forward/inverse dynamics through ABA/RNEA.

Its coordinates are joint angles [rad] and displacements [m], nq = nv: a continuous joint
is carried as its unwrapped angle θ ∈ ℝ on a revolute joint without limits
(:mod:`.joints` says why), and :meth:`Robot.pinocchio_configuration` /
:meth:`Robot.joint_coordinates` convert to and from the model Pinocchio parsed.
"""

from __future__ import annotations

import functools
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..errors import ConfigError, RobotModelError, RobotNotFound
from .joints import joint_coordinates, mimic_joint_names, pinocchio_configuration, unbounded_joints, unwrap_continuous
from .meshes import MeshCopies, copy_meshes

__all__ = ["Robot"]


@functools.lru_cache(maxsize=64)
def _strict_lower(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Indices of the strictly lower triangle of an n×n matrix."""
    return np.tril_indices(n, -1)


@dataclass
class Robot:
    """A fixed-base arm: Pinocchio model plus the data derived from it.

    Build it with :func:`load_robot`. The wrapper never mutates the model it is given;
    simulation models with extra armature are copies (:meth:`simulation_model`). A model with
    continuous joints (unbounded revolute, nq = 2 per joint) is replaced by its rewrite with
    revolute joints without position limits (:func:`~cyclic_arm.robot.joints.unwrap_continuous`),
    so that ``model`` has nq = nv and its coordinates are the joint angles; the model as given
    stays available as :attr:`original_model`.

    Attributes:
        name: robot name or URDF stem.
        model: the (possibly reduced) Pinocchio model the arm runs on, nq = nv; treat as read-only.
        urdf_path: URDF the model was built from, if any.
        package_dirs: directories that ``package://`` URIs resolve against.
        locked_joints: names of the joints locked in the reduced model.
        mesh_roots: the only directories meshes may be read from (empty: ``package_dirs`` and
            the URDF's directory); :func:`load_robot` narrows it to example-robot-data's own
            package directory for its robots.
        continuous_joints: names of the joints that were continuous (unbounded revolute) in
            the model given, in joint order; set by the constructor.
    """

    name: str
    model: pin.Model
    urdf_path: Path | None = None
    package_dirs: tuple[str, ...] = ()
    locked_joints: tuple[str, ...] = ()
    mesh_roots: tuple[str, ...] = ()
    _full_model: pin.Model | None = field(default=None, repr=False)
    _lock_ids: tuple[int, ...] = field(default=(), repr=False)
    _q_lock: np.ndarray | None = field(default=None, repr=False)
    continuous_joints: tuple[str, ...] = field(default=(), init=False)
    _original_model: pin.Model | None = field(default=None, init=False, repr=False)
    _mesh_dir: tempfile.TemporaryDirectory | None = field(default=None, init=False, repr=False, compare=False)
    _mesh_copies: MeshCopies | None = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        mimics = mimic_joint_names(self.model)
        if mimics:
            # Pinocchio's ABA, which every simulation step integrates with, refuses mimic joints
            raise RobotModelError(
                f"robot {self.name!r}: joint {mimics[0]!r} is a mimic joint, which Pinocchio's ABA (used by "
                "every simulation step) does not support; lock it with its driver instead",
                field="robot",
            )
        continuous = unbounded_joints(self.model)
        if continuous:
            self._original_model = self.model
            self.continuous_joints = tuple(self.model.names[j] for j in continuous)
            self.model = unwrap_continuous(self.model)
        if self.model.nq != self.model.nv:
            raise RobotModelError(
                f"robot {self.name!r} has nq={self.model.nq} != nv={self.model.nv}; cyclic_arm "
                "supports revolute, continuous and prismatic joints only (lock or replace "
                "spherical, planar and free-flyer joints)",
                field="robot",
            )
        if self.model.nv == 0:
            raise RobotModelError(f"robot {self.name!r} has no movable joint", field="robot")
        self.data = self.model.createData()
        b = self.mass_matrix(pin.neutral(self.model))
        if not np.all(np.isfinite(b)) or np.linalg.eigvalsh(b)[0] <= 1e-12 * max(1.0, np.abs(b).max()):
            # a joint that moves no mass has a zero column of B: name it, since locking it is the fix
            tiny = 1e-12 * max(1.0, np.abs(b).max())
            idle = [self.joint_names[i] for i in np.flatnonzero(np.abs(np.diag(b)) <= tiny)]
            hint = f"joints that move no mass: {', '.join(idle)}; lock them" if idle else "zero mass or inertia?"
            raise RobotModelError(
                f"robot {self.name!r}: inertia matrix B(q) is singular at the neutral configuration ({hint})",
                field="robot",
            )

    # ----------------------------------------------------------------- structure
    @property
    def nv(self) -> int:
        """Number of joints (degrees of freedom) n."""
        return int(self.model.nv)

    @property
    def joint_names(self) -> list[str]:
        """Names of the movable joints, in velocity order."""
        return [self.model.names[j] for j in range(1, self.model.njoints)]

    @property
    def frame_names(self) -> list[str]:
        """Names of all frames of the model."""
        return [f.name for f in self.model.frames]

    @property
    def lower(self) -> np.ndarray:
        """Lower position limits [rad or m]."""
        return np.array(self.model.lowerPositionLimit, dtype=float)

    @property
    def upper(self) -> np.ndarray:
        """Upper position limits [rad or m]."""
        return np.array(self.model.upperPositionLimit, dtype=float)

    @property
    def velocity_limit(self) -> np.ndarray:
        """Velocity limits [rad/s or m/s]."""
        return np.array(self.model.velocityLimit, dtype=float)

    @property
    def effort_limit(self) -> np.ndarray:
        """Effort limits [N m or N]."""
        return np.array(self.model.effortLimit, dtype=float)

    def frame_id(self, frame: str) -> int:
        """Index of ``frame``; raises :class:`RobotNotFound` listing valid frames."""
        if not self.model.existFrame(frame):
            raise RobotNotFound(
                f"unknown frame {frame!r} on robot {self.name!r}; valid frames: " + ", ".join(self.frame_names),
                field="frame",
            )
        return int(self.model.getFrameId(frame))

    def joint_index(self, joint: str) -> int:
        """Velocity index of ``joint``; raises :class:`RobotNotFound` listing valid joints."""
        names = self.joint_names
        if joint not in names:
            raise RobotNotFound(
                f"unknown joint {joint!r} on robot {self.name!r}; valid joints: " + ", ".join(names),
                field="joint",
            )
        return int(self.model.joints[self.model.getJointId(joint)].idx_v)

    def neutral(self) -> np.ndarray:
        """Neutral configuration [rad or m]."""
        return np.array(pin.neutral(self.model))

    # ------------------------------------------------------- continuous joints
    @property
    def original_model(self) -> pin.Model:
        """The (possibly reduced) model as given, continuous joints as (cos θ, sin θ); treat as read-only.

        It is :attr:`model` itself when the arm has no continuous joint.
        """
        return self._original_model if self._original_model is not None else self.model

    def pinocchio_configuration(self, theta: np.ndarray) -> np.ndarray:
        """Configuration of :attr:`original_model` at the joint coordinates ``theta`` (nv,) [rad or m].

        q = integrate(neutral, θ): (cos θ, sin θ) on a continuous joint, θ itself on the others.
        """
        theta = np.asarray(theta, dtype=float)
        if theta.shape != (self.nv,):
            raise ConfigError(f"must be {self.nv} joint coordinates, got shape {theta.shape}", field="theta")
        return pinocchio_configuration(self.original_model, theta)

    def joint_coordinates(self, q: np.ndarray) -> np.ndarray:
        """Joint coordinates θ (nv,) of a configuration ``q`` of :attr:`original_model` [rad or m].

        The inverse of :meth:`pinocchio_configuration` up to whole turns: a continuous joint's
        angle comes back in (−π, π].
        """
        q = np.asarray(q, dtype=float)
        nq = self.original_model.nq
        if q.shape != (nq,):
            raise ConfigError(f"must be a configuration of {nq} values, got shape {q.shape}", field="q")
        return joint_coordinates(self.original_model, q)

    # ----------------------------------------------------------------- dynamics
    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Inertia matrix B(q) [kg m²], symmetric, from CRBA (upper triangle mirrored)."""
        m = np.array(pin.crba(self.model, self.data, np.asarray(q, dtype=float)))
        lower = _strict_lower(m.shape[0])
        m[lower] = m.T[lower]  # CRBA fills the upper triangle; one copy, a servo calls this every tick
        return m

    def nonlinear_effects(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """c(q̇, q) of (1): Coriolis, centripetal and gravity torques [N m]."""
        return np.array(pin.nonLinearEffects(self.model, self.data, q, v))

    def gravity_torque(self, q: np.ndarray) -> np.ndarray:
        """g(q): gravity torques [N m]."""
        return np.array(pin.computeGeneralizedGravity(self.model, self.data, q))

    def forward_dynamics(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Joint accelerations q̈ = B⁻¹(τ − c) [rad/s²], by ABA."""
        return np.array(pin.aba(self.model, self.data, q, v, tau))

    def inverse_dynamics(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """Joint torques τ = B q̈ + c [N m], by RNEA."""
        return np.array(pin.rnea(self.model, self.data, q, v, a))

    def inverse_dynamics_derivatives(
        self, q: np.ndarray, v: np.ndarray, a: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(∂τ/∂q [N m/rad], ∂τ/∂q̇ [N m s/rad], ∂τ/∂q̈ = B(q) [kg m²]) of RNEA at (q, q̇, q̈), analytic.

        Pinocchio's ``computeRNEADerivatives``; its ∂τ/∂q̈ holds the upper triangle only, mirrored here.
        """
        dq, dv, da = pin.computeRNEADerivatives(self.model, self.data, q, v, a)
        m = np.array(da)
        lower = _strict_lower(m.shape[0])
        m[lower] = m.T[lower]
        return np.array(dq), np.array(dv), m

    # ---------------------------------------------------------------- kinematics
    def frame_position(self, q: np.ndarray, frame: str) -> np.ndarray:
        """Position of ``frame`` in the base frame [m]."""
        fid = self.frame_id(frame)
        pin.framesForwardKinematics(self.model, self.data, q)
        return np.array(self.data.oMf[fid].translation)

    def frame_jacobian(self, q: np.ndarray, frame: str) -> np.ndarray:
        """6×n Jacobian of ``frame`` in LOCAL_WORLD_ALIGNED (linear rows first) [m/rad, 1]."""
        fid = self.frame_id(frame)
        return np.array(pin.computeFrameJacobian(self.model, self.data, q, fid, pin.LOCAL_WORLD_ALIGNED))

    # ---------------------------------------------------------------- derived
    def simulation_model(self, armature: np.ndarray | float = 0.0) -> pin.Model:
        """A copy of the model whose armature is raised by ``armature`` [kg m²].

        With ``armature = dt·D`` one ABA call solves (B + dt·D) Δv = dt (τ − c), i.e. the
        damping term −D q̇ treated implicitly (backward Euler) at no extra cost.
        """
        m = pin.Model(self.model)
        m.armature = np.array(m.armature) + np.broadcast_to(np.asarray(armature, float), (m.nv,))
        return m

    def __getstate__(self) -> dict:
        """The state to pickle or copy: the mesh copies stay with this object (a copy makes its own)."""
        state = dict(self.__dict__)
        state["_mesh_dir"] = state["_mesh_copies"] = None
        return state

    def locked_values(self) -> dict[str, float]:
        """Where each locked joint of one degree of freedom is held [rad or m], by name.

        Zero (the neutral value) but for a mimic joint, held at multiplier · q_driver + offset.
        """
        if self._full_model is None or self._q_lock is None:
            return {}
        full = self._full_model
        theta = joint_coordinates(full, self._q_lock)
        out = {}
        for name in self.locked_joints:
            if full.existJointName(name):
                joint = full.joints[full.getJointId(name)]
                if joint.nv == 1:
                    out[name] = float(theta[joint.idx_v])
        return out

    def mesh_copies(self) -> MeshCopies:
        """The URDF's meshes as the viewers load them: checked, and copied once into a private directory.

        Raises:
            MeshPathError: a mesh outside the directories meshes may be read from.
            RobotModelError: the robot has no URDF, or it cannot be read.
        """
        if self.urdf_path is None:
            raise RobotModelError(f"robot {self.name!r} has no URDF to read meshes from", field="robot")
        if self._mesh_copies is None:
            directory = tempfile.TemporaryDirectory(prefix="cyclic-arm-meshes-")  # mode 0700
            try:
                copies = copy_meshes(
                    self.urdf_path, self.package_dirs, Path(directory.name), roots=self.mesh_roots or None
                )
            except BaseException:
                directory.cleanup()
                raise
            self._mesh_dir, self._mesh_copies = directory, copies
        return self._mesh_copies

    def visual_model(self) -> pin.GeometryModel:
        """Visual geometry of the (reduced) model, loaded on demand from the URDF.

        When visual meshes are missing, or there is no URDF, it is a stand-in and a
        :class:`~cyclic_arm.robot.visuals.MeshFallbackWarning` says which: the URDF's collision
        geometry when all its meshes are found and it loads, else capsules and spheres built
        from the kinematic model (:func:`~cyclic_arm.robot.visuals.kinematic_shapes`).

        The meshes are read once per robot, from descriptors checked to lie inside the
        directories meshes may be read from, into a private directory that lives as long as the
        robot (:func:`~cyclic_arm.robot.meshes.copy_meshes`); the geometry loads those copies.

        Raises:
            MeshPathError: a mesh, found or not, outside the directories meshes may be read from,
                or one that changed while it was checked.
        """
        import warnings

        from .visuals import DRAWN, MeshFallbackWarning, kinematic_shapes, visual_geometry

        full = self._full_model if self._full_model is not None else self.model
        if self.urdf_path is None:
            geom = kinematic_shapes(full)
            fallback = MeshFallbackWarning(
                f"robot {self.name!r} has no URDF to load visuals from; drawing {DRAWN['shapes']} instead",
                robot=self.name,
                missing=None,
                drawn="shapes",
            )
        else:
            geom, fallback = visual_geometry(full, self.mesh_copies(), robot=self.name)
        if self._lock_ids:
            _, geom = pin.buildReducedModel(full, geom, list(self._lock_ids), self._q_lock)
        if fallback is not None:
            warnings.warn(fallback, stacklevel=2)
        return geom

r"""Drake as a plant: ``MultibodyPlant`` from the robot's own URDF, discrete at the run's dt.

The URDF is the one every engine loads (:func:`~.engine_model.engine_urdf`: locked joints fixed,
no geometry); its root link is welded to the world. The velocity loop −D q̇ is Drake's joint
damping (``RevoluteJoint.set_default_damping(D)``), which its discrete solvers treat implicitly,
as MuJoCo's ``implicitfast`` does, so the stiff loop D = I/ε is stable at dt = 1e-3 s; the
feed-forward and the disturbance enter through the applied generalized force port. Each tick is
the plant's own step (its unrestricted update, ``CalcForcedUnrestrictedUpdate``) taken by hand,
without a ``Simulator``. At load, B(q) (``CalcMassMatrix``) and g(q) (``−CalcGravityGeneralizedForces``)
are checked against Pinocchio. A payload is a welded point-mass body, as on MuJoCo.

Drake's time step is fixed when the plant is finalised: this plant runs the nominal tick only
(no jittered ticks; a missed tick is two steps under one torque). ``drake`` is the extra
``cyclic_arm[drake]``.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from typing import ClassVar

import numpy as np

from ...errors import ConfigError
from ...robot import Robot
from ...robot.payload import Payload, with_payload
from .base import Engine
from .contact import PlaneContact
from .engine_model import check_dynamics, engine_urdf
from .mujoco_payload import payload_body
from .ticked import TickPlant

__all__ = ["DrakeEngine", "DrakePlant"]


def _drake():
    try:
        from pydrake.math import RigidTransform, RotationMatrix
        from pydrake.multibody.parsing import Parser
        from pydrake.multibody.plant import MultibodyPlant
        from pydrake.multibody.tree import RotationalInertia, SpatialInertia
    except ImportError as exc:
        raise ConfigError("the Drake plant needs drake: pip install 'cyclic_arm[drake]'", field="plant.engine") from exc
    return MultibodyPlant, Parser, RigidTransform, RotationMatrix, SpatialInertia, RotationalInertia


class DrakeEngine(Engine):
    """The robot simulated by Drake's discrete ``MultibodyPlant``, its joint damping D as −D q̇.

    Args:
        robot: the robot (its URDF is loaded; its Pinocchio model is the reference of the load check).
        damping: D [N m s/rad], per joint or scalar.
        dt: the tick [s], Drake's time step.
        payload: a point mass on a frame the controller does not know, or None.

    Raises:
        ConfigError: Drake missing, or a URDF Drake cannot load.
        RobotModelError: Drake's B(q) or g(q) differs from Pinocchio's.
    """

    name = "drake"

    def __init__(self, robot: Robot, *, damping, dt: float, payload: Payload | None = None) -> None:
        multibody_plant, parser, rigid_transform, rotation, spatial_inertia, rotational = _drake()
        self.robot = robot if payload is None else with_payload(robot, payload)
        self.n, self.dt = robot.nv, float(dt)
        root = engine_urdf(robot, "Drake")
        text = ET.tostring(root, encoding="unicode")
        plant = self.plant = multibody_plant(time_step=self.dt)
        try:
            (instance,) = parser(plant).AddModelsFromString(text, "urdf")
        except Exception as exc:  # the binding raises RuntimeError with the parser's message
            raise ConfigError(f"Drake cannot load the URDF of {robot.name!r}: {' '.join(str(exc).split())}",
                              field="plant.engine") from exc
        children = {j.find("child").get("link") for j in root.iter("joint") if j.find("child") is not None}
        base = next(link.get("name") for link in root.iter("link") if link.get("name") not in children)
        if base != "world":  # a URDF without a world link is a floating base to Drake: fix it as Pinocchio does
            plant.WeldFrames(plant.world_frame(), plant.GetFrameByName(base, instance))
        if payload is not None:
            link, translation, rot = payload_body(robot, payload, text)
            com, none = np.array(payload.com), rotational(0.0, 0.0, 0.0)  # a point mass: no inertia of its own
            point = spatial_inertia.MakeFromCentralInertia(payload.mass, com, none)
            body = plant.AddRigidBody("cyclic_arm_payload", instance, point)
            plant.WeldFrames(plant.GetFrameByName(link, instance), body.body_frame(),
                             rigid_transform(rotation(rot), translation))
        d = np.broadcast_to(np.asarray(damping, float), (self.n,))
        joints = [plant.GetJointByName(name, instance) for name in robot.joint_names]
        for joint, di in zip(joints, d, strict=True):
            joint.set_default_damping(float(di))
        plant.mutable_gravity_field().set_gravity_vector(np.array(robot.model.gravity.linear))
        plant.Finalize()
        if plant.num_velocities() != self.n:
            raise ConfigError(f"Drake's model has {plant.num_velocities()} dofs; the robot has {self.n}",
                              field="plant.engine")
        self.qi = np.array([j.position_start() for j in joints])
        self.vi = np.array([j.velocity_start() for j in joints])
        self.context = plant.CreateDefaultContext()
        self._port = plant.get_applied_generalized_force_input_port()
        self._tau = np.zeros(self.n)
        self._x = np.zeros(plant.num_positions() + plant.num_velocities())
        self.q, self.v = np.zeros(self.n), np.zeros(self.n)
        self._port.FixValue(self.context, self._tau)
        self.check_model()

    def _set(self, q: np.ndarray, v: np.ndarray) -> None:
        nq = self.plant.num_positions()
        self._x[:] = 0.0
        self._x[self.qi], self._x[nq + self.vi] = q, v
        self.plant.SetPositionsAndVelocities(self.context, self._x)

    def check_model(self, samples: int = 3, seed: int = 0) -> float:
        """Compare B(q) and g(q) with Pinocchio's at ``samples`` configurations; return the worst mismatch."""
        plant, ctx = self.plant, self.context

        def mass_gravity(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            self._set(q, np.zeros(self.n))
            full = plant.CalcMassMatrix(ctx)
            return full[np.ix_(self.vi, self.vi)], -np.asarray(plant.CalcGravityGeneralizedForces(ctx))[self.vi]

        worst = check_dynamics(self.robot, "Drake", mass_gravity, samples=samples, seed=seed)
        self._set(self.q, self.v)
        return worst

    def reset(self, q: np.ndarray, v: np.ndarray) -> None:
        """Put the arm at (q, q̇)."""
        self.q[:], self.v[:] = q, v
        self._set(self.q, self.v)

    def step(self, tau: np.ndarray, dt: float) -> None:
        """Discrete updates of Drake's time step under ``tau`` [N m] and the implicit joint damping −D q̇.

        A tick of 2 dt (a missed tick) is two updates under the same torque; any other length is refused.
        """
        count = round(dt / self.dt)
        if count < 1 or abs(count * self.dt - dt) > 1e-9 * self.dt:
            raise ConfigError(f"Drake steps by its time step {self.dt:g} s, not {dt:g} s", field="plant.engine")
        self._tau[:] = tau
        self._port.FixValue(self.context, self._tau)
        state = self.context.get_mutable_state()
        for _ in range(count):  # the plant's step is its unrestricted update, as a Simulator would take it
            self.plant.CalcForcedUnrestrictedUpdate(self.context, state)
        x = self.plant.GetPositionsAndVelocities(self.context)
        self.q[:] = x[self.qi]
        self.v[:] = x[self.plant.num_positions() + self.vi]

    def holding_torque(self, q: np.ndarray) -> np.ndarray:
        """Drake's own c(q, 0) = g(q) [N m]: minus its gravity generalized forces at rest."""
        self._set(np.asarray(q, float), np.zeros(self.n))
        out = -np.asarray(self.plant.CalcGravityGeneralizedForces(self.context))[self.vi]
        self._set(self.q, self.v)
        return out


class DrakePlant(TickPlant):
    """Drake as a plant: free arms on its discrete ``MultibodyPlant``, through the servo, tick by tick.

    Its settings are those of :class:`~.ticked.TickPlant`; the tick is Drake's fixed time step, so
    jittered ticks are refused.
    """

    name = "drake"
    capabilities: ClassVar[frozenset[str]] = frozenset({"free", "payload"})
    keys: ClassVar[frozenset[str]] = frozenset({"payload"})

    def refusal(self, run) -> str | None:
        """As :meth:`TickPlant.refusal`, and jittered ticks (Drake's time step is fixed)."""
        if self.jitter:
            return "the drake plant steps by its fixed time step: it takes no jittered ticks"
        return super().refusal(run)

    def engine(self, robot: Robot, *, damping, dt: float, contact: PlaneContact | None = None) -> DrakeEngine:
        """Drake's model of ``robot``, joint damping D = ``damping`` [N m s/rad] (no contact yet)."""
        if contact is not None or self.contact is not None:
            raise ConfigError("the drake plant models no contact yet: run a constrained arm on pinocchio or mujoco",
                              field="plant")
        return DrakeEngine(robot, damping=damping, dt=dt, payload=self.payload)

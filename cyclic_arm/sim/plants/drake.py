r"""Drake as a plant: ``MultibodyPlant`` from the robot's own URDF, discrete at the run's dt.

The URDF is the one every engine loads (:func:`~.engine_model.engine_urdf`: locked joints fixed,
no geometry); its root link is welded to the world. The velocity loop −D q̇ is Drake's joint
damping (``RevoluteJoint.set_default_damping(D)``), which its discrete solvers treat implicitly,
as MuJoCo's ``implicitfast`` does, so the stiff loop D = I/ε is stable at dt = 1e-3 s; the
feed-forward and the disturbance enter through the applied generalized force port. Each tick is
the plant's own step (its unrestricted update, ``CalcForcedUnrestrictedUpdate``) taken by hand,
without a ``Simulator``. At load, B(q) (``CalcMassMatrix``) and g(q) (``−CalcGravityGeneralizedForces``)
are checked against Pinocchio. A payload is a welded point-mass body, as on MuJoCo.

With a :class:`~.contact.PlaneContact` the plant sits in a diagram with a ``SceneGraph``: a
``HalfSpace`` on the world at n'x = offset − r and a ``Sphere`` of radius r on the constrained
frame's link, centred on the frame, so that they touch exactly when the frame is on the surface,
v(q) = 0, as on MuJoCo. The contact is Drake's point contact (``ContactModel.kPoint``,
hydroelastic off) with the pair's stiffness, Hunt–Crossley dissipation and Coulomb coefficient
(each geometry gets twice the stiffness and the same dissipation and friction, which Drake's
combination rules turn into the pair's values), solved by the contact's ``approximation``. The
normal force χ is read from the contact results (``get_contact_results_output_port``) of the
step just taken: the results at the state the step starts from, under its torque, are the
impulse of that step, as MuJoCo's ``mj_contactForce`` after ``mj_step`` reads its solve.

Drake's time step is fixed when the plant is finalised: this plant runs the nominal tick only
(no jittered ticks; a missed tick is two steps under one torque). ``drake`` is the extra
``cyclic_arm[drake]``.
"""

from __future__ import annotations

import logging
import xml.etree.ElementTree as ET
from types import SimpleNamespace
from typing import ClassVar

import numpy as np

from ...errors import ConfigError
from ...results import Results
from ...robot import Robot
from ...robot.payload import Payload, with_payload
from .base import Engine
from .contact import PlaneContact
from .engine_model import check_dynamics, engine_urdf, record_repairs
from .mujoco_payload import payload_body
from .ticked import TickPlant

__all__ = ["DrakeEngine", "DrakePlant", "explicit_damping_bound"]


def _drake() -> SimpleNamespace:
    """The pydrake names the engine uses, or the one-line error naming the extra."""
    try:
        from pydrake.geometry import AddContactMaterial, HalfSpace, ProximityProperties, Sphere
        from pydrake.math import RigidTransform, RotationMatrix
        from pydrake.multibody.parsing import Parser
        from pydrake.multibody.plant import (
            AddMultibodyPlantSceneGraph,
            ContactModel,
            CoulombFriction,
            DiscreteContactApproximation,
            MultibodyPlant,
        )
        from pydrake.multibody.tree import JacobianWrtVariable, RotationalInertia, SpatialInertia
        from pydrake.systems.framework import DiagramBuilder
    except ImportError as exc:
        raise ConfigError("the Drake plant needs drake: pip install 'cyclic_arm[drake]'", field="plant.engine") from exc
    return SimpleNamespace(
        AddContactMaterial=AddContactMaterial, HalfSpace=HalfSpace, ProximityProperties=ProximityProperties,
        Sphere=Sphere, RigidTransform=RigidTransform, RotationMatrix=RotationMatrix, Parser=Parser,
        AddMultibodyPlantSceneGraph=AddMultibodyPlantSceneGraph, ContactModel=ContactModel,
        CoulombFriction=CoulombFriction, DiscreteContactApproximation=DiscreteContactApproximation,
        MultibodyPlant=MultibodyPlant, RotationalInertia=RotationalInertia, SpatialInertia=SpatialInertia,
        DiagramBuilder=DiagramBuilder, JacobianWrtVariable=JacobianWrtVariable)


#: ``[plant] approximation`` -> the name of Drake's ``DiscreteContactApproximation``.
_APPROXIMATION = {"tamsi": "kTamsi", "sap": "kSap", "similar": "kSimilar", "lagged": "kLagged"}


class DrakeEngine(Engine):
    """The robot simulated by Drake's discrete ``MultibodyPlant``, its joint damping D as −D q̇.

    Args:
        robot: the robot (its URDF is loaded; its Pinocchio model is the reference of the load check).
        damping: D [N m s/rad], per joint or scalar.
        dt: the tick [s], Drake's time step.
        contact: a plane for the constrained frame to touch (None: the free arm).
        payload: a point mass on a frame the controller does not know, or None.

    Raises:
        ConfigError: Drake missing, a URDF Drake cannot load, or a contact frame it cannot place.
        RobotModelError: Drake's B(q) or g(q) differs from Pinocchio's.
    """

    name = "drake"

    def __init__(self, robot: Robot, *, damping, dt: float, contact: PlaneContact | None = None,
                 payload: Payload | None = None) -> None:
        dk = _drake()
        self.robot = robot if payload is None else with_payload(robot, payload)
        self.n, self.dt, self.contact = robot.nv, float(dt), contact
        root = engine_urdf(robot, "Drake")
        text = ET.tostring(root, encoding="unicode")
        if contact is None:
            plant, diagram = dk.MultibodyPlant(time_step=self.dt), None
        else:  # the contact's geometry needs a SceneGraph, hence a diagram around the plant
            builder = dk.DiagramBuilder()
            plant, _ = dk.AddMultibodyPlantSceneGraph(builder, self.dt)
        self.plant = plant
        try:
            (instance,) = dk.Parser(plant).AddModelsFromString(text, "urdf")
        except Exception as exc:  # the binding raises RuntimeError with the parser's message
            raise ConfigError(f"Drake cannot load the URDF of {robot.name!r}: {' '.join(str(exc).split())}",
                              field="plant.engine") from exc
        children = {j.find("child").get("link") for j in root.iter("joint") if j.find("child") is not None}
        base = next(link.get("name") for link in root.iter("link") if link.get("name") not in children)
        if base != "world":  # a URDF without a world link is a floating base to Drake: fix it as Pinocchio does
            plant.WeldFrames(plant.world_frame(), plant.GetFrameByName(base, instance))
        if payload is not None:
            link, translation, rot = payload_body(robot, payload, text)
            com, none = np.array(payload.com), dk.RotationalInertia(0.0, 0.0, 0.0)  # a point mass: no inertia
            point = dk.SpatialInertia.MakeFromCentralInertia(payload.mass, com, none)
            body = plant.AddRigidBody("cyclic_arm_payload", instance, point)
            plant.WeldFrames(plant.GetFrameByName(link, instance), body.body_frame(),
                             dk.RigidTransform(dk.RotationMatrix(rot), translation))
        if contact is not None:
            self._tip = self._add_contact(dk, plant, instance, root, contact)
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
        if contact is None:
            self.context = plant.CreateDefaultContext()
        else:
            diagram = builder.Build()
            self._diagram_context = diagram.CreateDefaultContext()  # owns the plant's context
            self.context = plant.GetMyMutableContextFromRoot(self._diagram_context)
            self._results = plant.get_contact_results_output_port()
            self._diagram = diagram
        self._chi = np.zeros(1)
        # what the tangential reading r̂^t of the last step is formed from, when it is asked for:
        # the positions the step started from and each pair's (force on the tip, contact point)
        self._pairs: list[tuple[np.ndarray, np.ndarray]] = []
        self._q_read = None
        self._jac_context = None  # made at the first reading
        self._normal = None if contact is None else np.asarray(contact.normal, float)
        self._kv = dk.JacobianWrtVariable.kV
        self._port = plant.get_applied_generalized_force_input_port()
        self._tau = np.zeros(self.n)
        self._x = np.zeros(plant.num_positions() + plant.num_velocities())
        self.q, self.v = np.zeros(self.n), np.zeros(self.n)
        self._port.FixValue(self.context, self._tau)
        self.check_model()

    def _add_contact(self, dk: SimpleNamespace, plant, instance, root: ET.Element, contact: PlaneContact):
        """The sphere on the constrained frame's link and the half-space on the world; returns the sphere's body."""
        centre, link = contact.tip(self.robot, root)
        body = plant.GetBodyByName(link, instance)
        # each geometry twice the pair's stiffness: Drake combines them in series, k1 k2 / (k1 + k2); equal
        # stiffnesses average the dissipations, and equal coefficients are their own combination
        mu = contact.friction
        props = dk.ProximityProperties()
        dk.AddContactMaterial(contact.contact_dissipation, 2.0 * contact.contact_stiffness,
                              dk.CoulombFriction(mu, mu), props)
        n = np.asarray(contact.normal)
        plant.RegisterCollisionGeometry(body, dk.RigidTransform(centre),
                                        dk.Sphere(contact.radius), "cyclic_arm_tip", props)
        surface = dk.HalfSpace.MakePose(n, n * (contact.offset - contact.radius))  # its normal is n
        plant.RegisterCollisionGeometry(plant.world_body(), surface, dk.HalfSpace(), "cyclic_arm_surface", props)
        plant.set_contact_model(dk.ContactModel.kPoint)
        plant.set_stiction_tolerance(contact.stiction_tolerance)
        plant.set_discrete_contact_approximation(getattr(dk.DiscreteContactApproximation,
                                                         _APPROXIMATION[contact.approximation]))
        # Drake warns once that a rigid half-space takes no part in deformable contact: none is modelled here
        logging.getLogger("drake").setLevel(logging.ERROR)
        self._tip_frame = body.body_frame()
        return body.index()

    def force(self) -> np.ndarray:
        """The normal force χ (1,) [N] the surface exerts on the arm along n in the last step.

        χ > 0 is a push of the arm on the surface; zero when they did not touch.
        """
        if self.contact is None:
            raise ConfigError("the plant has no contact", field="plant")
        return self._chi.copy()

    def tangential(self) -> np.ndarray:
        r"""r̂^t (n,) [N m]: J_c(q)' (F − n n'F) of the last step, F the surface's force on the tip at the contact point.

        F is the contact result of the step (the force on the tip, world frame), J_c Drake's
        translational Jacobian of the contact point on the tip's body at the state the step
        started from (:meth:`~.base.Engine.tangential`). Zero without friction.
        """
        if self.contact is None:
            raise ConfigError("the plant has no contact", field="plant")
        out = np.zeros(self.n)
        if not self._pairs:
            return out
        # the Jacobians at the state the step started from, in a context of their own: formed only
        # when the reading is asked for, not on every step of a run that does not feed it forward
        plant = self.plant
        if self._jac_context is None:
            self._jac_context = plant.CreateDefaultContext()
        plant.SetPositions(self._jac_context, self._q_read)
        pose = plant.EvalBodyPoseInWorld(self._jac_context, plant.get_body(self._tip))
        for on_tip, at in self._pairs:
            tangent = on_tip - self._normal * float(self._normal @ on_tip)
            point = pose.inverse().multiply(at)  # in the tip body's frame
            jac = plant.CalcJacobianTranslationalVelocity(
                self._jac_context, self._kv, self._tip_frame, point, plant.world_frame(), plant.world_frame())
            out += jac[:, self.vi].T @ tangent
        return out

    def _read_force(self) -> None:
        """χ and r̂^t of the step about to be taken from the current state, under the fixed torque (Drake's results)."""
        results = self._results.Eval(self.context)
        chi = 0.0
        rubs = self.contact.friction > 0  # without friction the tangential part is zero: nothing to keep
        self._pairs.clear()
        if rubs:
            self._q_read = self.plant.GetPositions(self.context)
        for i in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(i)
            force = info.contact_force()  # the force on body B, in the world frame
            sign = 1.0 if info.bodyB_index() == self._tip else -1.0
            chi += sign * float(self._normal @ force)
            if rubs:
                self._pairs.append((sign * np.asarray(force), np.asarray(info.contact_point())))
        self._chi[0] = chi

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
        for _ in range(count):  # the plant's step is its unrestricted update, as a Simulator would take it
            state = self.context.get_mutable_state()
            if self.contact is not None:  # the results of this step, computed with it (the update reuses them)
                self._read_force()
            try:
                self.plant.CalcForcedUnrestrictedUpdate(self.context, state)
            except RuntimeError as exc:  # a diverged state: SceneGraph refuses a non-finite pose, or the solver
                if "non-finite" not in str(exc) and "failed to converge" not in str(exc):  # gives up; the servo
                    raise  # trips on the non-finite state
                self.q[:], self.v[:] = np.nan, np.nan
                return
        x = self.plant.GetPositionsAndVelocities(self.context)
        self.q[:] = x[self.qi]
        self.v[:] = x[self.plant.num_positions() + self.vi]

    def holding_torque(self, q: np.ndarray) -> np.ndarray:
        """Drake's own c(q, 0) = g(q) [N m]: minus its gravity generalized forces at rest."""
        self._set(np.asarray(q, float), np.zeros(self.n))
        out = -np.asarray(self.plant.CalcGravityGeneralizedForces(self.context))[self.vi]
        self._set(self.q, self.v)
        return out


def explicit_damping_bound(run) -> float:
    r"""dt·max eig(B(q)⁻¹ D), D = I/ε, over the start and the cycle's points: an explicit step of −D q̇ needs ≤ 2.

    TAMSI takes joint damping explicitly (measured: on the wall's two-link arm at dt = 1e-3 s it
    holds at D = 300 N m s/rad, where this bound is 1.5–1.9, and diverges within 25 steps at 500,
    2.5–3.2); Drake's convex approximations take it implicitly.
    """
    robot, dt = run.robot, run.options.dt
    points = [run.q0, *np.asarray(run.controller.joint_points)]
    return max(dt / run.options.eps * float(np.max(np.linalg.eigvals(np.linalg.inv(robot.mass_matrix(q))).real))
               for q in points)


class DrakePlant(TickPlant):
    """Drake as a plant: free arms, and arms on its point contact with a plane, through the servo, tick by tick.

    Its settings are those of :class:`~.ticked.TickPlant`; the contact's are Drake's fields of
    :class:`~.contact.PlaneContact` (``approximation``, ``contact_stiffness``,
    ``contact_dissipation``) with its ``friction`` and ``radius``. The tick is Drake's fixed time
    step, so jittered ticks are refused.
    """

    name = "drake"
    capabilities: ClassVar[frozenset[str]] = frozenset({"free", "plane-contact", "payload", "tangential-reading"})
    keys: ClassVar[frozenset[str]] = frozenset({"friction", "contact_radius", "approximation", "contact_stiffness",
                                                "contact_dissipation", "stiction_tolerance", "force_law", "force_gain",
                                                "payload"})

    def refusal(self, run) -> str | None:
        """As :meth:`TickPlant.refusal`, and jittered ticks (Drake's time step is fixed)."""
        if self.jitter:
            return "the drake plant steps by its fixed time step: it takes no jittered ticks"
        if run.constrained and self.contact_for(run).approximation == "tamsi":
            bound = explicit_damping_bound(run)
            if bound > 2.0:
                return (f"Drake's TAMSI takes the joint damping D = 1/eps explicitly: dt max eig(B^-1 D) = "
                        f"{bound:.3g} > 2 at the cycle's points, unstable; approximation = \"lagged\" (or "
                        "\"similar\", \"sap\") takes it implicitly")
        return super().refusal(run)

    def engine(self, robot: Robot, *, damping, dt: float, contact: PlaneContact | None = None) -> DrakeEngine:
        """Drake's model of ``robot``, joint damping D = ``damping`` [N m s/rad], the contact (default the plant's)."""
        return DrakeEngine(robot, damping=damping, dt=dt, contact=self.contact if contact is None else contact,
                           payload=self.payload)

    def run(self, run) -> Results:
        """The run (see :class:`~.ticked.TickPlant`), with the engine URDF's inertia repairs in ``meta``."""
        res = super().run(run)
        record_repairs(res.meta, run.robot)
        return res

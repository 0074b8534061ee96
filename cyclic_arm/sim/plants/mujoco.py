r"""MuJoCo as the plant: an engine we do not own, loaded from the robot's own URDF.

The URDF is read as Pinocchio read it (locked joints become fixed, at their neutral value);
its visual and collision meshes are left out, because the arm's own contacts are off
(``mjDSBL_CONTACT``: the imported meshes would collide) and so are joint-limit constraints
(the Pinocchio plant has none either). The velocity loop −D q̇ is MuJoCo's joint damping
(``dof_damping = D``), integrated implicitly by the ``implicitfast`` integrator, so the
stiff loop D = I/ε is stable at dt = 1e-3 s; the feed-forward and the disturbance enter
as an applied joint force (``qfrc_applied``).

At load, B(q) (``mj_fullM``) and g(q) (``qfrc_bias`` at rest) are checked against the
Pinocchio model at a few configurations within the limits: a mismatch above 1e-6 (relative
to the largest entry) refuses the plant, naming the worst joint pair.

MuJoCo's ``data.qacc`` after ``mj_step`` is the explicit acceleration, not the implicit step's
velocity increment; the servo measures q̈ from the velocities of the last ticks instead.

With a :class:`~.contact.PlaneContact` the scene gets the contact of a constrained arm: a
sphere on the constrained frame's link and a plane geom, the only geoms of the model, which
touch through one explicit contact pair (the geoms themselves collide with nothing) carrying
the contact's ``solref``, ``solimp``, friction and ``solreffriction``; ``cone`` and ``impratio``
are the model's options. :meth:`MuJoCoPlant.force` reads the normal force χ [N] after each step.
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from dataclasses import replace
from typing import ClassVar

import numpy as np

from ...errors import ConfigError
from ...inner import HighGainLoop
from ...native.mujoco_kernel import auto_mujoco_kernel
from ...results import Results
from ...robot import Robot
from ...robot.payload import Payload, with_payload
from ..run import Run
from ..servo import Watchdog
from .base import Engine
from .contact import PlaneContact
from .engine_model import check_dynamics, engine_urdf, record_repairs
from .mujoco_hybrid_ticks import run_constrained
from .mujoco_intervals import TickPathNeeded, interval_refusal, run_intervals
from .mujoco_payload import attach_payload, payload_body
from .ticked import TickPlant

__all__ = ["MuJoCoEngine", "MuJoCoPlant", "mujoco_xml"]



def _mujoco():
    try:
        import mujoco
    except ImportError as exc:
        raise ConfigError("the MuJoCo plant needs mujoco: pip install 'cyclic_arm[mujoco]'",
                          field="plant.engine") from exc
    return mujoco


def mujoco_xml(robot: Robot) -> str:
    """The robot's URDF as MuJoCo should import it (locked joints fixed, no geometry)."""
    root = engine_urdf(robot, "MuJoCo")
    for el in root.findall("mujoco"):
        root.remove(el)
    ext = ET.SubElement(root, "mujoco")
    ET.SubElement(ext, "compiler", {"discardvisual": "true", "fusestatic": "false", "balanceinertia": "false",
                                    "strippath": "false"})
    return ET.tostring(root, encoding="unicode")


class MuJoCoEngine(Engine):
    """The robot simulated by MuJoCo, with its joint damping D as the inner loop's −D q̇.

    Args:
        robot: the robot (its URDF is loaded by MuJoCo; its Pinocchio model is the reference
            the load check compares with).
        damping: D [N m s/rad], per joint or scalar.
        dt: the nominal tick [s] (MuJoCo's timestep; a jittered tick sets it for that step).
        contact: a plane for the constrained frame to touch (None: the free arm).

    Raises:
        ConfigError: MuJoCo missing, or a URDF MuJoCo cannot load.
        RobotModelError: MuJoCo's B(q) or g(q) differs from Pinocchio's.
    """

    name = "mujoco"

    def __init__(self, robot: Robot, *, damping, dt: float, contact: PlaneContact | None = None,
                 payload: Payload | None = None) -> None:
        mujoco = self.mj = _mujoco()
        # the reference of the load check is the arm as simulated: with its payload, when it carries one
        self.robot = robot if payload is None else with_payload(robot, payload)
        self.n, self.contact, self.payload = robot.nv, contact, payload
        xml = mujoco_xml(robot)
        try:
            model = self._model(xml, contact, payload)
        except ValueError as exc:
            message = re.sub(r"\s+", " ", str(exc)).strip()
            raise ConfigError(f"MuJoCo cannot load the URDF of {robot.name!r}: {message}",
                              field="plant.engine") from exc
        self.model, self.data = model, mujoco.MjData(model)
        names = robot.joint_names
        try:
            jids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in names]
        except Exception as exc:  # pragma: no cover - the binding raises on bad names
            raise ConfigError(f"MuJoCo's joints differ from the robot's: {exc}", field="plant.engine") from exc
        if min(jids) < 0 or model.nv != self.n:
            raise ConfigError(f"MuJoCo's model has {model.nv} dofs and joints "
                              f"{[model.joint(i).name for i in range(model.njnt)]}; the robot has {names}",
                              field="plant.engine")
        self.vi = np.array([model.jnt_dofadr[j] for j in jids])
        self.qi = np.array([model.jnt_qposadr[j] for j in jids])
        model.opt.timestep = float(dt)
        model.opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
        model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_LIMIT)
        if contact is None:
            model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
        model.opt.gravity[:] = np.array(robot.model.gravity.linear)
        d = np.broadcast_to(np.asarray(damping, float), (self.n,))
        model.dof_damping[self.vi] = d
        model.dof_armature[self.vi] = np.array(robot.model.armature)
        model.dof_frictionloss[:] = 0.0
        self.dt = float(dt)
        self.q, self.v = np.zeros(self.n), np.zeros(self.n)
        self._f6 = np.zeros(6)
        self.check_model()

    def _model(self, xml: str, contact: PlaneContact | None, payload: Payload | None):
        """The URDF's model, with the contact's sphere and plane and the payload's body when given."""
        mj = self.mj
        if contact is None and payload is None:
            return mj.MjModel.from_xml_string(xml)
        spec = mj.MjSpec.from_string(xml)
        if contact is not None:
            self._add_contact(spec, xml, contact)
        if payload is not None:
            attach_payload(spec, *payload_body(self.robot, payload, xml), payload)
        model = spec.compile()
        if contact is not None:
            self._tip_geom = mj.mj_name2id(model, mj.mjtObj.mjOBJ_GEOM, "cyclic_arm_tip")
            self._plane_geom = mj.mj_name2id(model, mj.mjtObj.mjOBJ_GEOM, "cyclic_arm_surface")
        return model

    def _add_contact(self, spec, xml: str, contact: PlaneContact) -> None:
        """The sphere on the constrained frame's link and the plane in the world, touching through one pair."""
        mj = self.mj
        centre, link = contact.tip(self.robot, ET.fromstring(xml))
        body = spec.body(link)
        if body is None:
            raise ConfigError(f"MuJoCo's model has no body {link!r}", field="constraint.frame")
        # the two geoms collide only through an explicit pair, which alone takes solreffriction
        quiet = {"contype": 0, "conaffinity": 0}
        self._sphere = body.add_geom(type=mj.mjtGeom.mjGEOM_SPHERE, size=[contact.radius, 0, 0],
                                     pos=centre, name="cyclic_arm_tip", **quiet)
        pos, quat = contact.plane_pose()
        spec.worldbody.add_geom(type=mj.mjtGeom.mjGEOM_PLANE, size=[0, 0, 1], pos=pos, quat=quat,
                                name="cyclic_arm_surface", **quiet)
        pair = spec.add_pair(geomname1="cyclic_arm_tip", geomname2="cyclic_arm_surface")
        pair.condim = 1 if contact.friction == 0 else 3
        pair.friction = [contact.friction, contact.friction, 0.005, 0.0001, 0.0001]  # MuJoCo's spin, roll
        pair.solref, pair.solimp = list(contact.solref), list(contact.solimp)
        pair.solreffriction = list(contact.solreffriction)
        spec.option.cone = mj.mjtCone.mjCONE_ELLIPTIC if contact.cone == "elliptic" else mj.mjtCone.mjCONE_PYRAMIDAL
        spec.option.impratio = contact.impratio

    def force(self) -> np.ndarray:
        """The normal force χ (1,) [N] the plane exerts on the arm along n, as read after the last step.

        χ > 0 is a push of the arm on the surface; zero when they do not touch.
        """
        if self.contact is None:
            raise ConfigError("the plant has no contact", field="plant")
        mj, data, f6 = self.mj, self.data, self._f6
        n = np.asarray(self.contact.normal)
        chi = 0.0
        for i in range(data.ncon):
            con = data.contact[i]
            pair = {int(con.geom1), int(con.geom2)}
            if pair != {self._tip_geom, self._plane_geom}:
                continue
            mj.mj_contactForce(self.model, data, i, f6)
            world = con.frame.reshape(3, 3).T @ f6[:3]  # on geom2, along the contact frame's axes
            chi += float(world @ n) * (1.0 if int(con.geom2) == self._tip_geom else -1.0)
        return np.array([chi])

    def tangential(self) -> np.ndarray:
        r"""r̂^t (n,) [N m]: J_c(q)' (F − n n'F) of the last step, F the plane's force on the tip at the contact point.

        F is ``mj_contactForce`` rotated from the contact frame to the world, J_c the translational
        Jacobian (``mj_jac``) of the contact point ``contact.pos`` on the tip's body, both from the
        state the step started from (``mj_step`` does not recompute them after integrating), as
        :meth:`~.base.Engine.tangential` asks. Zero without friction (``condim = 1``).
        """
        if self.contact is None:
            raise ConfigError("the plant has no contact", field="plant")
        mj, model, data, f6 = self.mj, self.model, self.data, self._f6
        n = np.asarray(self.contact.normal)
        out = np.zeros(self.n)
        if self.contact.friction == 0:
            return out
        jacp = np.zeros((3, model.nv))
        body = int(model.geom_bodyid[self._tip_geom])
        for i in range(data.ncon):
            con = data.contact[i]
            if {int(con.geom1), int(con.geom2)} != {self._tip_geom, self._plane_geom}:
                continue
            mj.mj_contactForce(model, data, i, f6)
            on_tip = (con.frame.reshape(3, 3).T @ f6[:3]) * (1.0 if int(con.geom2) == self._tip_geom else -1.0)
            tangent = on_tip - n * float(n @ on_tip)
            mj.mj_jac(model, data, jacp, None, np.array(con.pos), body)
            out += jacp[:, self.vi].T @ tangent
        return out

    def _set(self, q: np.ndarray, v: np.ndarray) -> None:
        self.data.qpos[self.qi], self.data.qvel[self.vi] = q, v

    def check_model(self, samples: int = 3, seed: int = 0) -> float:
        """Compare B(q) and g(q) with Pinocchio's at ``samples`` configurations; return the worst mismatch."""
        mj = self.mj
        full = np.zeros((self.model.nv, self.model.nv))

        def mass_gravity(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            self._set(q, np.zeros(self.n))
            mj.mj_forward(self.model, self.data)
            mj.mj_fullM(self.model, self.data, full)
            return full[np.ix_(self.vi, self.vi)], np.array(self.data.qfrc_bias[self.vi])

        worst = check_dynamics(self.robot, "MuJoCo", mass_gravity, samples=samples, seed=seed)
        self._set(self.q, self.v)
        return worst

    def reset(self, q: np.ndarray, v: np.ndarray) -> None:
        """Put the arm at (q, q̇)."""
        self.q[:], self.v[:] = q, v
        self.data.qpos[:] = 0.0
        self.data.qvel[:] = 0.0
        self._set(self.q, self.v)
        self.mj.mj_forward(self.model, self.data)

    def step(self, tau: np.ndarray, dt: float) -> None:
        """One ``mj_step`` of ``dt`` [s] under ``tau`` [N m] and MuJoCo's implicit −D q̇."""
        if dt != self.model.opt.timestep:
            self.model.opt.timestep = float(dt)
        self.data.qfrc_applied[self.vi] = tau
        self.mj.mj_step(self.model, self.data)
        self.q[:] = self.data.qpos[self.qi]
        self.v[:] = self.data.qvel[self.vi]

    def holding_torque(self, q: np.ndarray) -> np.ndarray:
        """MuJoCo's own c(q, 0): ``qfrc_bias`` at rest [N m]."""
        saved_q, saved_v = self.data.qpos.copy(), self.data.qvel.copy()
        self._set(np.asarray(q, float), np.zeros(self.n))
        self.mj.mj_forward(self.model, self.data)
        out = np.array(self.data.qfrc_bias[self.vi])
        self.data.qpos[:], self.data.qvel[:] = saved_q, saved_v
        self.mj.mj_forward(self.model, self.data)
        return out


class MuJoCoPlant(TickPlant):
    """MuJoCo as a plant: free arms, and arms on its soft, unilateral plane contact with a force reading.

    Its settings are those of :class:`~.ticked.TickPlant`; the contact's are MuJoCo's
    (:class:`~.contact.PlaneContact`). A free run goes an interval per call of a compiled loop
    of ``mj_step`` (:mod:`.mujoco_intervals`, ``meta["step"] == "native"``), equal to the tick
    path; the tick path (``"servo"``) runs what that loop cannot: jittered or missed ticks, a
    state-dependent disturbance, a run the watchdog ends inside an interval (run again on it
    from the start), no compiler or ``$CYCLIC_ARM_NATIVE=0``, or ``compiled=False``. A
    constrained run with the compliant law takes the usual ticks of each interval in compiled
    code and the others through its servo (:mod:`.mujoco_hybrid_ticks`, ``"native"``).

    Args:
        compiled: run free intervals, and a constrained run's usual ticks, in compiled code where
            that applies (False: every tick through the servo, the reference).
        **settings: those of :class:`~.ticked.TickPlant`.
    """

    name = "mujoco"
    capabilities: ClassVar[frozenset[str]] = TickPlant.capabilities | {"tangential-reading"}
    keys: ClassVar[frozenset[str]] = frozenset({"solref", "solimp", "friction", "contact_radius", "cone", "impratio",
                                                "solreffriction", "force_law", "force_gain", "payload"})

    def engine(self, robot: Robot, *, damping, dt: float, contact: PlaneContact | None = None) -> MuJoCoEngine:
        """MuJoCo's model of ``robot``, joint damping D = ``damping`` [N m s/rad], the contact (default the plant's)."""
        return MuJoCoEngine(robot, damping=damping, dt=dt, contact=self.contact if contact is None else contact,
                            payload=self.payload)

    def __init__(self, *, compiled: bool = True, **settings) -> None:
        super().__init__(**settings)
        if not isinstance(compiled, (bool, np.bool_)):
            raise ConfigError(f"must be True or False, got {compiled!r}", field="plant.compiled")
        self.compiled = bool(compiled)

    def run(self, run: Run) -> Results:
        """The run (see :class:`~.ticked.TickPlant`), with the engine URDF's inertia repairs in ``meta``."""
        res = super().run(run)
        record_repairs(res.meta, run.robot)
        return res

    def _constrained(self, run: Run) -> Results:
        """The constrained run with its usual ticks compiled (:mod:`.mujoco_hybrid_ticks`) where that applies."""
        _mujoco()
        return run_constrained(self, run, super()._constrained)

    def _free(self, run: Run) -> Results:
        """The free run in the compiled interval loop where it applies, else (or when it stops) on the tick path."""
        _mujoco()  # without mujoco, its one-line refusal comes first, not the kernel's build warning
        why = "compiled=False" if not self.compiled else interval_refusal(run, jitter=self.jitter,
                                                                           missed_every=self.missed_every)
        kernel = auto_mujoco_kernel() if why is None else None
        if why is None and kernel is None:
            why = "no MuJoCo kernel (native kernels disabled, or the build failed)"
        if why is None:
            opts = run.options
            inner = HighGainLoop(opts.eps, run.robot.nv)
            engine = self.engine(run.robot, damping=inner.damping, dt=opts.dt)
            dog = Watchdog.for_robot(run.robot, divergence=opts.divergence)
            reported = [0]
            progress = opts.progress

            def once(done: int, cycles: int) -> None:  # a run started again reports each cycle once
                if done > reported[0]:
                    reported[0] = done
                    progress(done, cycles)

            run = replace(run, options=replace(opts, progress=None if progress is None else once))
            try:
                return run_intervals(run, engine, inner, dog, kernel)
            except TickPathNeeded as stop:
                why = f"{stop} (the run went again on the tick path, whose watchdog handles it)"
        res = super()._free(run)
        if self.compiled:
            res.meta["tick_path"] = why
        return res

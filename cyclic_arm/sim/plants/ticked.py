r"""Plants advanced tick by tick: an :class:`~.base.Engine` driven by a servo, as a real arm's loop does.

:func:`run_ticks` is the loop a hardware user writes around a robot's SDK, with an engine in
the robot's place. Each tick: τ = servo.torque(t, q, q̇) (with the force the engine read after
the previous step, on a contact); the engine steps by the tick length under τ − d(t + dt) (the
disturbance enters as in (1), B q̈ + c + d = f); t advances. Ticks may be jittered (a uniform
±``jitter`` fraction of dt) and some missed (the engine steps two ticks under one torque), as
on a real loop. The run ends when the servo has completed the cycles or its watchdog acted. On a
contact, a run the watchdog stopped says in its ``stop_reason`` how often the tip was off the
surface (a force reading ≤ 0), in the failing interval and over the run, and, where the engine's
contact is the known cause, what works (:func:`~.contact.contact_advice`).

:class:`TickPlant` is the plant of every engine: it builds the engine and the servo for a
:class:`~cyclic_arm.sim.run.Run` and runs :func:`run_ticks`; an engine module adds only its
:meth:`TickPlant.engine`. On a contact, the arm first presses under the holding torque
c(q0, 0) + d(0) − J'χ₀ for ``settle`` seconds, so that the soft contact reaches χ₀, and the
cycle starts from the measured state and force.
"""

from __future__ import annotations

import time
from abc import abstractmethod
from collections.abc import Callable
from typing import Any, ClassVar

import numpy as np

from ...checks import count, number
from ...constraint.base import project
from ...errors import ConfigError
from ...inner import HighGainLoop
from ...inner.force_laws import TickLaw, check_force_law
from ...inner.hybrid import HybridHighGainLoop
from ...results import HybridTrajectory, Results, Trajectory
from ...robot import Robot
from ...robot.payload import Payload
from ..core import Recorder, Violations
from ..run import Run
from ..servo import Servo, Watchdog
from ..servo_hybrid import HybridServo
from .base import Engine, Plant
from .contact import PlaneContact, contact_advice

__all__ = ["SETTLE_TIME", "TickPlant", "run_ticks"]

#: How long the arm presses on the contact under the holding torque before the cycle starts [s].
SETTLE_TIME = 1.0


def run_ticks(servo: Servo, engine: Engine, run: Run, *, start: Callable[[], None] | None = None,
              jitter: float = 0.0, missed_every: int = 0, seed: int = 0,
              meta: dict[str, Any] | None = None) -> Results:
    """Run the cycles of ``run`` with ``servo`` on ``engine`` from rest at ``run.q0`` [rad].

    Args:
        servo: the servo (not started).
        engine: the engine.
        run: the checked run (cycles, disturbance, recording, progress, limits).
        start: puts the engine at q0 and starts the servo (default: at rest, holding c(q0, 0) + d(0)).
        jitter: each tick lasts dt·(1 + u), u uniform in [−jitter, jitter] [1].
        missed_every: every so many ticks one is missed: the engine steps 2 dt under one torque.
        seed: seed of the jitter.
        meta: extra facts for ``Results.meta``.
    """
    if not (0.0 <= jitter < 1.0):
        raise ConfigError(f"must be in [0, 1), got {jitter}", field="jitter")
    opts, disturbance = run.options, run.disturbance
    n, dt, cycles = engine.n, servo.dt, opts.cycles
    rng = np.random.default_rng(seed)
    if start is None:
        q0 = run.q0
        engine.reset(q0, np.zeros(n))
        hold = engine.holding_torque(q0) + run.rest_disturbance(q0) if opts.start_in_equilibrium else np.zeros(n)
        servo.start(engine.q, engine.v, hold, t=0.0)
    else:
        start()
    sensing = engine.contact is not None
    feeding = sensing and bool(getattr(servo, "tangential_gain", 0.0))
    # the motor torque f is the servo's command, less the −D q̇ the engine closes itself
    damping = servo.damping if servo.damping_in_plant else None
    viol = Violations(*run.limits)
    recorder = Recorder(opts.record)
    every = opts.record_every
    t, ticks, done, interrupted = 0.0, 0, 0, False
    contact = _ContactWatch() if sensing else None
    rows: list[tuple[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]] = []
    wall0 = time.perf_counter()
    try:
        while servo.done < cycles and servo.fault is None:
            chi = engine.force() if sensing else None
            if contact is not None:
                contact.tick(servo.cycle, servo.interval, chi[0] <= 0.0)
            if feeding:  # law (10)'s feed-forward of the tangential reaction, read after the last step
                command = servo.torque(t, engine.q, engine.v, force=chi, tangential=engine.tangential()).copy()
            else:
                command = servo.torque(t, engine.q, engine.v, force=chi).copy()
            step = dt * (1.0 + jitter * rng.uniform(-1.0, 1.0)) if jitter else dt
            if missed_every and ticks % missed_every == missed_every - 1:
                step += dt
            tau = command - disturbance.torque(t + step, engine.q, engine.v) if disturbance is not None else command
            # the effort limit is the actuators': the motor torque, not the feed-forward of a damping engine
            motor = command if damping is None else command - damping * engine.v
            viol.update(engine.q, engine.q, np.abs(engine.v), np.abs(motor))
            engine.step(tau, step)
            t += step
            ticks += 1
            if recorder.recording and ticks % every == 0:  # the state, the motor torque and the force at t
                motor = command if damping is None else command - damping * engine.v  # at t, after the step
                rows.append((t, engine.q.copy(), engine.v.copy(), motor, engine.force() if sensing else None))
                if len(rows) >= 1024:
                    recorder.add(_part(rows), t)
            if servo.done > done:
                done = servo.done
                if opts.progress is not None:
                    opts.progress(done, cycles)
    except KeyboardInterrupt:
        interrupted = True
    wall = time.perf_counter() - wall0
    if rows:
        recorder.add(_part(rows), t)
    trajectory, cut = recorder.trajectory(_trajectory)
    info = {"plant": engine.name, "step": "servo", **(meta or {})}
    if recorder.note is not None:
        info["trajectory_incomplete"] = recorder.note
    res = servo.results(robot=run.robot.name, interrupted=interrupted or cut, wall_time_s=wall, steps=ticks,
                        limit_violation=viol.worst, meta=info, trajectory=trajectory)
    if contact is not None and servo.fault is not None and not res.interrupted:
        res.stop_reason = contact.reason(servo.fault, engine)
    return res


class _ContactWatch:
    """How often the tip was off the surface (a force reading ≤ 0): over the run, and in the interval under way."""

    def __init__(self) -> None:
        self.run = [0, 0]  # [ticks, ticks off the surface]
        self.interval = [0, 0]
        self.key = (-1, -1)  # (cycle, interval) under way

    def tick(self, cycle: int, interval: int, off: bool) -> None:
        """Count one tick of ``cycle``'s ``interval``, off the surface or not."""
        if (cycle, interval) != self.key:
            self.key, self.interval = (cycle, interval), [0, 0]
        for tally in (self.run, self.interval):
            tally[0] += 1
            tally[1] += off

    def reason(self, fault: str, engine: Engine) -> str:
        """The servo's fault, the tip's share off the surface (the failing interval's, the run's), what would work."""
        n, off = self.interval
        run = self.run[1] / max(self.run[0], 1)
        text = (f"{fault}; the tip was off the surface on {100 * off / max(n, 1):.0f} % of the last interval's "
                f"ticks and {100 * run:.0f} % of the run's")
        if self.key[1] >= 0:
            text += f" (cycle {self.key[0] + 1}, interval {self.key[1] + 1})"
        advice = contact_advice(engine.name, engine.contact, run)
        return f"{text}; {advice}" if advice else text


def _part(rows: list) -> tuple[np.ndarray, ...]:
    """The recorded ticks as arrays (t, q, q̇, τ[, χ]); empties ``rows``."""
    cols = [np.array([r[0] for r in rows]), *(np.array([r[i] for r in rows]) for i in (1, 2, 3))]
    if rows[0][4] is not None:
        cols.append(np.array([r[4] for r in rows]))
    rows.clear()
    return tuple(cols)


def _trajectory(parts: list[tuple[np.ndarray, ...]]) -> Trajectory:
    """(t, q, q̇, f) of the recorded ticks, with χ on a contact."""
    cols = [np.concatenate([part[i] for part in parts]) for i in range(len(parts[0]))]
    if len(cols) == 5:
        return HybridTrajectory(*cols[:4], chi=cols[4])
    return Trajectory(*cols)


class TickPlant(Plant):
    """A plant whose engine a servo advances tick by tick (a physics engine we do not own, or hardware).

    Args:
        contact: the plane a constrained arm touches (default: a frictionless plane at the controller's
            surface, when that is a plane).
        payload: a point mass on a frame of the arm that the controller's model does not know, or None.
        force_law: the tick form of law (10) on the contact, ``"compliant"`` or ``"paper"``
            (:mod:`cyclic_arm.inner.force_laws`), or a :class:`~cyclic_arm.inner.force_laws.TickLaw`.
        force_gain: k in [0, 1) of the compliant law.
        settle: time [s] the arm presses under the holding torque before a constrained cycle starts.
        jitter: each tick lasts dt·(1 + u), u uniform in [−jitter, jitter] [1].
        missed_every: every so many ticks one is missed (0: none).
        seed: seed of the jitter.
    """

    capabilities: ClassVar[frozenset[str]] = frozenset({"free", "plane-contact", "ticks", "payload"})

    def __init__(self, *, contact: PlaneContact | None = None, payload: Payload | None = None,
                 force_law: str | TickLaw = "compliant",
                 force_gain: float = 0.0, settle: float = SETTLE_TIME, jitter: float = 0.0,
                 missed_every: int = 0, seed: int = 0) -> None:
        if contact is not None and not isinstance(contact, PlaneContact):
            raise ConfigError(f"must be a PlaneContact or None, got {type(contact).__name__}", field="contact")
        if payload is not None and not isinstance(payload, Payload):
            raise ConfigError(f"must be a Payload or None, got {type(payload).__name__}", field="plant.payload")
        self.contact, self.payload = contact, payload
        if isinstance(force_law, TickLaw):  # built by the caller, its gain with it
            self.force_law, self.force_gain = force_law, float(getattr(force_law, "k", 0.0))
        else:
            self.force_law, self.force_gain = check_force_law(force_law, force_gain)
        self.settle = number(settle, "settle")
        if self.settle < 0:
            raise ConfigError(f"must be >= 0 s, got {settle!r}", field="settle")
        self.jitter = number(jitter, "jitter")
        if not 0.0 <= self.jitter < 1.0:
            raise ConfigError(f"must be in [0, 1), got {jitter!r}", field="jitter")
        self.missed_every = count(missed_every, "missed_every", minimum=0)
        self.seed = count(seed, "seed", minimum=0)

    @abstractmethod
    def engine(self, robot: Robot, *, damping, dt: float, contact: PlaneContact | None = None) -> Engine:
        """The engine for ``robot``, −D q̇ in it (D = ``damping`` [N m s/rad]), ``contact`` (default the plant's)."""

    def contact_for(self, run: Run) -> PlaneContact:
        """The contact of a constrained run: the given one, or a frictionless plane at the controller's surface.

        Frictionless, as the ideal plant's surface is without a tangential reaction; the engine's
        own default friction is the user's to choose (``contact=``).
        """
        if self.contact is not None:
            return self.contact
        surface = run.controller.constraint  # a plane: refusal() refused any other surface
        return PlaneContact(surface.frame, tuple(np.asarray(surface.normal, float)), float(surface.offset),
                            friction=0.0)

    def refusal(self, run: Run) -> str | None:
        """As :meth:`Plant.refusal`; a contact for a free arm, or on another frame than the controller's surface."""
        if not run.constrained and self.contact is not None:
            return "a contact needs a constrained (hybrid) controller"
        if run.constrained:
            if not run.options.start_in_equilibrium:
                return "a constrained arm starts pressing on its surface in equilibrium"
            surface = run.controller.constraint
            frame = getattr(surface, "frame", None)
            if self.contact is not None and frame is not None and self.contact.frame != frame:
                return f"the contact is on frame {self.contact.frame!r}, the controller's surface on {frame!r}"
            if self.contact is None and getattr(surface, "normal", None) is None:
                return (f"the {self.name} plant models a plane contact, not a {type(surface).__name__}; "
                        "give it contact=PlaneContact(...)")
        return super().refusal(run)

    def run(self, run: Run) -> Results:
        """The run through a servo, tick by tick."""
        return self._constrained(run) if run.constrained else self._free(run)

    def _free(self, run: Run) -> Results:
        opts, robot = run.options, run.robot
        inner = HighGainLoop(opts.eps, robot.nv)
        engine = self.engine(robot, damping=inner.damping, dt=opts.dt)
        dog = Watchdog.for_robot(robot, divergence=opts.divergence)
        servo = Servo(run.controller, inner, dt=opts.dt, watchdog=dog, damping_in_plant=True, guard=opts.guard)
        return run_ticks(servo, engine, run, jitter=self.jitter, missed_every=self.missed_every, seed=self.seed)

    def _constrained(self, run: Run) -> Results:
        ctrl, opts, robot = run.controller, run.options, run.robot
        n, dt = robot.nv, opts.dt
        contact = self.contact_for(run)
        surface = contact.surface(robot)
        inner = HybridHighGainLoop(opts.eps, ctrl.chart.independent, n, ctrl.m)
        dog = Watchdog.for_robot(robot, divergence=opts.divergence)
        servo = HybridServo(ctrl, inner, dt=dt, watchdog=dog, force_law=self.force_law, force_gain=self.force_gain,
                            inertia=robot.mass_matrix if self.force_law == "compliant" else None, guard=opts.guard)
        damping = np.full(n, 1.0 / opts.eps) if servo.damping_in_plant else np.zeros(n)
        engine = self.engine(robot, damping=damping, dt=dt, contact=contact)
        q0 = project(surface, run.q0, field="simulation.q0")
        chi0 = run.initial_force

        def start() -> None:
            engine.reset(q0, np.zeros(n))
            d0 = run.rest_disturbance(q0)
            hold = engine.holding_torque(q0) + d0 - surface.jacobian(q0).T @ chi0
            for _ in range(round(self.settle / dt)):
                engine.step(hold - d0, dt)  # the engine's input is f − d, as in run_ticks
            servo.start(engine.q, engine.v, hold, t=0.0, force=engine.force())

        meta = {"contact": {**contact.settings(engine.name), "settle_s": float(self.settle),
                            "plant_damps": servo.damping_in_plant},
                "constraint": surface.name}
        return run_ticks(servo, engine, run, start=start, jitter=self.jitter, missed_every=self.missed_every,
                         seed=self.seed, meta=meta)

    def settings(self) -> dict[str, Any]:
        """The payload, and the servo loop's jitter and missed ticks when there are any."""
        out = super().settings()
        if self.jitter or self.missed_every:
            out.update(jitter=self.jitter, missed_every=self.missed_every)
        return out

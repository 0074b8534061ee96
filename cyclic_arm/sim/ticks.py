r"""The servo loop: a :class:`~.servo.Servo` driving a :class:`~.plants.Plant` tick by tick.

This is the loop a hardware user writes around a robot's SDK, with a simulated plant in the
robot's place. Each tick: τ = servo.torque(t, q, q̇); the plant steps by the tick length
under τ − d(t + dt) (the disturbance enters as in (1), B q̈ + c + d = f); t advances. Ticks
may be jittered (a uniform ±``jitter`` fraction of dt) and some may be missed (the plant
steps two ticks under one torque), as on a real loop. The run ends when the servo has
completed the cycles, or its watchdog has acted.

On a plant with a contact, the servo also gets the normal force χ the plant read after the
previous step, one tick late as from a force sensor (:func:`simulate_hybrid_on`).
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from ..constraint.base import Constraint
from ..control.cyclic import CyclicController
from ..control.hybrid import HybridCycleController
from ..disturbance import Disturbance, PeriodicTorque
from ..errors import ConfigError
from ..inner import HighGainLoop
from ..inner.force_laws import TickLaw
from ..inner.hybrid import HybridHighGainLoop
from ..results import Results, Trajectory
from ..robot import Robot
from .free import check_free_run
from .loop import check_type
from .plants import Plant
from .plants.contact import PlaneContact
from .servo import Servo
from .servo_hybrid import HybridServo

__all__ = ["run_ticks", "simulate_hybrid_on", "simulate_on"]


def run_ticks(
    servo: Servo,
    plant: Plant,
    *,
    cycles: int,
    q0: np.ndarray,
    disturbance: Disturbance | None = None,
    jitter: float = 0.0,
    missed_every: int = 0,
    seed: int = 0,
    robot_name: str = "robot",
    limits: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None,
    progress: Callable[[int, int], None] | None = None,
    meta: dict | None = None,
    record_every: int = 0,
    start: Callable[[], None] | None = None,
) -> Results:
    """Run ``cycles`` cycles of ``servo`` on ``plant`` from rest at ``q0`` [rad].

    Args:
        servo: the servo (not started).
        plant: the plant.
        cycles: cycles to complete.
        q0: the starting configuration, at rest [rad].
        disturbance: d of (1) [N m], or None.
        jitter: each tick lasts dt·(1 + u), u uniform in [−jitter, jitter] [1].
        missed_every: every so many ticks one is missed: the plant steps 2 dt under one torque.
        seed: seed of the jitter.
        robot_name: for the Results.
        limits: (lower, upper, velocity, effort) limits for the bookkeeping of violations.
        progress: called as ``progress(done, cycles)`` after each cycle.
        meta: extra facts for ``Results.meta``.
        record_every: keep (t, q, q̇, τ) every so many ticks (0: no trajectory).
        start: puts the plant at q0 and starts the servo (default: at rest, holding c(q0, 0) + d(0)).
    """
    if not (0.0 <= jitter < 1.0):
        raise ConfigError(f"must be in [0, 1), got {jitter}", field="jitter")
    n, dt = plant.n, servo.dt
    rng = np.random.default_rng(seed)
    q0 = np.asarray(q0, float)
    if start is None:
        plant.reset(q0, np.zeros(n))
        d0 = disturbance.torque(0.0, q0, np.zeros(n)) if disturbance is not None else np.zeros(n)
        servo.start(plant.q, plant.v, plant.holding_torque(q0) + d0, t=0.0)
    else:
        start()
    sensing = getattr(plant, "contact", None) is not None
    viol = {"position": 0.0, "velocity": 0.0, "effort": 0.0}
    t, ticks, done, interrupted = 0.0, 0, 0, False
    rec: list[tuple[float, np.ndarray, np.ndarray, np.ndarray]] = []
    wall0 = time.perf_counter()
    try:
        while servo.done < cycles and servo.fault is None:
            tau = servo.torque(t, plant.q, plant.v, force=plant.force() if sensing else None).copy()
            step = dt * (1.0 + jitter * rng.uniform(-1.0, 1.0)) if jitter else dt
            if missed_every and ticks % missed_every == missed_every - 1:
                step += dt
            if disturbance is not None:
                tau -= disturbance.torque(t + step, plant.q, plant.v)
            if limits is not None:
                lo, hi, vlim, elim = limits
                viol["position"] = max(viol["position"], float(np.max(np.maximum(plant.q - hi, lo - plant.q))))
                viol["velocity"] = max(viol["velocity"], float(np.max(np.abs(plant.v) - vlim, initial=0.0)))
                viol["effort"] = max(viol["effort"], float(np.max(np.abs(tau) - elim, initial=0.0)))
            plant.step(tau, step)
            t += step
            ticks += 1
            if record_every and ticks % record_every == 0:
                rec.append((t, plant.q.copy(), plant.v.copy(), tau))
            if progress is not None and servo.done > done:
                done = servo.done
                progress(done, cycles)
    except KeyboardInterrupt:
        interrupted = True
    wall = time.perf_counter() - wall0
    viol["position"] = max(viol["position"], 0.0)
    res = servo.results(robot=robot_name, interrupted=interrupted, wall_time_s=wall, steps=ticks,
                        limit_violation=viol, meta={"plant": plant.name, "step": "servo", **(meta or {})})
    if rec:
        res.trajectory = Trajectory(np.array([r[0] for r in rec]), *(np.array([r[i] for r in rec]) for i in (1, 2, 3)))
    return res


def simulate_on(
    engine: str,
    robot: Robot,
    controller: CyclicController,
    *,
    cycles: int = 40,
    eps: float = 1e-3,
    dt: float = 1e-3,
    disturbance: Disturbance | None = None,
    q0: np.ndarray | None = None,
    initial_offset: np.ndarray | None = None,
    record: bool = False,
    record_every: int = 10,
    divergence_bound: float = 50.0,
    divergence_growth: float = 10.0,
    jitter: float = 0.0,
    progress: Callable[[int, int], None] | None = None,
) -> Results:
    """:func:`cyclic_arm.simulate` on the plant ``engine`` (``"mujoco"``, ``"pinocchio"``) through the servo API.

    The inner loop is Section 2's high-gain loop of ε, its −D q̇ realised by the plant; the
    servo (:class:`~.servo.Servo`) drives the plant tick by tick (:func:`run_ticks`). The
    arguments are those of :func:`~cyclic_arm.simulate`, plus ``jitter`` (a uniform ±fraction
    of dt per tick). ``meta["plant"]`` names the engine.
    """
    from .plants import make_plant

    run = check_free_run(robot, controller, cycles=cycles, eps=eps, dt=dt, inner=None, disturbance=disturbance,
                         q0=q0, initial_offset=initial_offset, record=record, record_every=record_every,
                         divergence_bound=divergence_bound, divergence_growth=divergence_growth)
    inner = HighGainLoop(run.eps, robot.nv)
    plant = make_plant(engine, robot, damping=inner.damping, dt=dt)
    servo = Servo(controller, inner, dt=dt, damping_in_plant=True, divergence=run.rule,
                  position_limits=(robot.lower, robot.upper))
    return run_ticks(servo, plant, cycles=run.cycles, q0=run.q0, disturbance=run.disturbance, jitter=jitter,
                     robot_name=robot.name, progress=progress, record_every=run.record_every if record else 0,
                     limits=(robot.lower, robot.upper, robot.velocity_limit, robot.effort_limit))


#: How long the arm presses on the contact under the holding torque before the cycle starts [s].
SETTLE_TIME = 1.0


def simulate_hybrid_on(
    engine: str,
    robot: Robot,
    controller: HybridCycleController,
    constraint: Constraint,
    *,
    contact: PlaneContact,
    cycles: int = 40,
    eps: float = 1e-3,
    dt: float = 1e-3,
    disturbance: Disturbance | None = None,
    initial_offset: np.ndarray | None = None,
    initial_force: np.ndarray | None = None,
    divergence_bound: float = 50.0,
    divergence_growth: float = 10.0,
    settle: float = SETTLE_TIME,
    force_law: str | TickLaw = "compliant",
    force_gain: float = 0.0,
    damping_in_plant: bool | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> Results:
    """:func:`~cyclic_arm.simulate_hybrid` on a real contact (``engine = "mujoco"``), through the servo API.

    The arm starts on the surface at the last point (plus ``initial_offset``, projected) and
    presses under the holding torque c(q0, 0) + d(0) − J'χ₀ for ``settle`` seconds, so that the
    soft contact reaches χ₀; the cycle then starts from the measured state and force. Each tick
    the :class:`~.servo_hybrid.HybridServo` gets the force the plant read after the previous step.

    Args:
        engine: the plant (only ``"mujoco"`` models a contact).
        robot: the arm.
        controller: the hybrid cycle controller.
        constraint: the true surface, the plane of ``contact``.
        contact: the contact's geometry and soft-contact settings.
        cycles: cycles to complete.
        eps: ε of law (10).
        dt: the tick [s]; it must divide every δ_k.
        disturbance: d of (1) [N m], or None (a :class:`PeriodicTorque` without period gets T).
        initial_offset: offset of the start from the last point [rad], projected onto the surface.
        initial_force: χ₀ [N] the arm presses with at the start (default χ_r^d).
        divergence_bound: ``bound`` of the divergence rule on the ζ error [rad].
        divergence_growth: its ``growth``.
        settle: time [s] under the holding torque before the cycle starts.
        force_law: the tick form of law (10), ``"compliant"`` or ``"paper"``, or a
            :class:`~cyclic_arm.inner.force_laws.TickLaw` (:mod:`cyclic_arm.inner.force_laws`).
        force_gain: k in [0, 1) of the compliant law.
        damping_in_plant: the plant damps every joint by (1/ε) q̇ (None: as the law needs; see
            :mod:`.servo_hybrid`).
        progress: called as ``progress(done, cycles)`` after each cycle.
    """
    from ..constraint.base import project
    from .loop import DivergenceRule, check_cycles, positive_number, start_configuration
    from .plants import make_plant

    check_type(robot, Robot, "robot")
    check_type(controller, HybridCycleController, "controller")
    check_type(contact, PlaneContact, "contact")
    same = (np.allclose(getattr(constraint, "normal", np.nan), contact.normal, atol=1e-12)
            and abs(getattr(constraint, "offset", np.nan) - contact.offset) < 1e-12)
    if not same:
        raise ConfigError(f"the contact's plane (normal {list(contact.normal)}, offset {contact.offset:g} m) is not "
                          f"the constraint's ({getattr(constraint, 'name', type(constraint).__name__)})",
                          field="contact")
    eps = positive_number(eps, "controller.eps")
    cycles = check_cycles(cycles)
    n = robot.nv
    rule = DivergenceRule(bound=divergence_bound, growth=divergence_growth)
    inner = HybridHighGainLoop(eps, controller.chart.independent, n, controller.m)
    servo = HybridServo(controller, inner, dt=dt, force_law=force_law, force_gain=force_gain,
                        inertia=robot.mass_matrix if force_law == "compliant" else None,
                        damping_in_plant=damping_in_plant, divergence=rule,
                        position_limits=(robot.lower, robot.upper))
    damping = np.full(n, 1.0 / eps) if servo.damping_in_plant else np.zeros(n)
    plant = make_plant(engine, robot, damping=damping, dt=dt, contact=contact)
    q0 = project(constraint, start_configuration(None, initial_offset, controller.joint_points[-1]),
                 field="simulation.q0")
    chi0 = controller.forces[-1].copy() if initial_force is None else np.asarray(initial_force, float)
    if isinstance(disturbance, PeriodicTorque) and disturbance.period is None:
        disturbance = disturbance.with_period(float(np.sum(controller.durations)))

    def start() -> None:
        plant.reset(q0, np.zeros(n))
        d0 = disturbance.torque(0.0, q0, np.zeros(n)) if disturbance is not None else np.zeros(n)
        hold = plant.holding_torque(q0) + d0 - constraint.jacobian(q0).T @ chi0
        for _ in range(round(settle / dt)):
            plant.step(hold - d0, dt)  # the plant's input is f − d, as in run_ticks
        servo.start(plant.q, plant.v, hold, t=0.0, force=plant.force())

    res = run_ticks(servo, plant, cycles=cycles, q0=q0, disturbance=disturbance, robot_name=robot.name,
                    progress=progress, start=start,
                    limits=(robot.lower, robot.upper, robot.velocity_limit, robot.effort_limit),
                    meta={"contact": {"solref": list(contact.solref), "solimp": list(contact.solimp),
                                      "friction": contact.friction, "radius": contact.radius, "cone": contact.cone,
                                      "impratio": contact.impratio, "solreffriction": list(contact.solreffriction),
                                      "settle_s": float(settle), "plant_damps": servo.damping_in_plant},
                          "constraint": getattr(constraint, "name", type(constraint).__name__)})
    return res

r"""The servo loop: a :class:`~.servo.Servo` driving a :class:`~.plants.Plant` tick by tick.

This is the loop a hardware user writes around a robot's SDK, with a simulated plant in the
robot's place. Each tick: τ = servo.torque(t, q, q̇); the plant steps by the tick length
under τ − d(t + dt) (the disturbance enters as in (1), B q̈ + c + d = f); t advances. Ticks
may be jittered (a uniform ±``jitter`` fraction of dt) and some may be missed (the plant
steps two ticks under one torque), as on a real loop. The run ends when the servo has
completed the cycles, or its watchdog has acted.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from ..control.cyclic import CyclicController
from ..disturbance import Disturbance
from ..errors import ConfigError
from ..inner import HighGainLoop
from ..results import Results, Trajectory
from ..robot import Robot
from .free import check_free_run
from .plants import Plant
from .servo import Servo

__all__ = ["run_ticks", "simulate_on"]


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
    """
    if not (0.0 <= jitter < 1.0):
        raise ConfigError(f"must be in [0, 1), got {jitter}", field="jitter")
    n, dt = plant.n, servo.dt
    rng = np.random.default_rng(seed)
    q0 = np.asarray(q0, float)
    plant.reset(q0, np.zeros(n))
    d0 = disturbance.torque(0.0, q0, np.zeros(n)) if disturbance is not None else np.zeros(n)
    servo.start(plant.q, plant.v, plant.holding_torque(q0) + d0, t=0.0)
    viol = {"position": 0.0, "velocity": 0.0, "effort": 0.0}
    t, ticks, done, interrupted = 0.0, 0, 0, False
    rec: list[tuple[float, np.ndarray, np.ndarray, np.ndarray]] = []
    wall0 = time.perf_counter()
    try:
        while servo.done < cycles and servo.fault is None:
            tau = servo.torque(t, plant.q, plant.v).copy()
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

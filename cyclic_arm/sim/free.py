r"""A free arm on Pinocchio dynamics, under an inner loop: :func:`simulate`.

The plant is (1), B q̈ + c + d = f, with the inner loop f = −D q̇ + b(t) − K_p ⊙ q̂_s.
The loop is stiff (D = I/ε), so the damping is treated implicitly: one ABA call on a
model copy whose armature is raised by dt·D solves

    (B + dt·D) Δq̇ = dt (b − K_p ⊙ q̂_s − D q̇_n − c(q_n, q̇_n) − d),

then q̇_{n+1} = q̇_n + Δq̇ and q_{n+1} = q_n + dt q̇_{n+1} (semi-implicit Euler). This is
stable at dt = 1e-3 s for any ε > 0. Time-dependent terms are taken at t_{n+1}.

At each interval start the run loop (:mod:`.loop`) asks the controller for w; here the
inner loop turns w into b(t) for the whole interval, a step loop (:mod:`.steps`) runs it,
and the measured slow state goes back to the run loop.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..control.cyclic import CyclicController
from ..disturbance import Disturbance, PeriodicTorque
from ..errors import ConfigError
from ..inner import HighGainLoop, InnerLoop
from ..results import Results, Trajectory
from ..robot import Robot
from .budget import check_run, estimate
from .loop import (
    ClosedLoop,
    DivergenceRule,
    IntervalReport,
    check_cycles,
    check_record_every,
    check_type,
    interval_steps,
    positive_number,
    run_cycles,
    run_meta,
    start_configuration,
)
from .steps import FreeProblem, Grid, make_step

__all__ = ["FreeArm", "FreeRun", "check_free_run", "simulate"]


class FreeArm(ClosedLoop):
    """An inner loop closed around a free arm on Pinocchio dynamics.

    Args:
        robot: the plant.
        controller: supplies the basis, the points q_k^d and the slow blocks.
        inner: the inner loop.
        q0: initial configuration [rad] (at rest).
        dt: step [s]; steps: steps per interval.
        disturbance: d of (1) [N m], or None.
        start_in_equilibrium: start with the torque that holds the arm at rest.
        step: the step loop's name (:func:`~cyclic_arm.sim.steps.make_step`).
        record_every: decimation of the recorded trajectory [steps].
    """

    true_position = True

    def __init__(self, robot: Robot, controller: CyclicController, inner: InnerLoop, q0: np.ndarray, *,
                 dt: float, steps: list[int], disturbance: Disturbance | None, start_in_equilibrium: bool,
                 step: str, record_every: int = 10) -> None:
        n = robot.nv
        self.robot, self.inner, self.dt, self.n = robot, inner, float(dt), n
        self.basis, self.points, self.durations = controller.basis, controller.cycle.points, controller.cycle.durations
        self.blocks = controller.slow.blocks
        self.block_columns = {b: slice(i * n, (i + 1) * n) for i, b in enumerate(self.blocks)}
        self.position_columns = slice(0, n)
        self.q0, self.disturbance, self.start_in_equilibrium = q0, disturbance, start_in_equilibrium
        self.damping = np.asarray(inner.damping, float)
        per_step = disturbance if disturbance is not None and not disturbance.time_only else None
        self.sampled = disturbance is not None and per_step is None
        self.step = make_step(step, FreeProblem(robot.simulation_model(dt * self.damping), inner, dt, per_step))
        self.step_name = self.step.name
        self.steps, self.record_every = steps, int(record_every)
        self.time_grids = {ns: dt * np.arange(1, ns + 1) for ns in set(steps)}

    def start(self) -> np.ndarray:
        """At rest at q0; with ``start_in_equilibrium`` the loop delivers c(q0, 0) + d(0)."""
        robot, inner, n = self.robot, self.inner, self.n
        q, v = self.q0.copy(), np.zeros(n)
        d0 = self.disturbance.torque(0.0, q, v) if self.disturbance is not None else np.zeros(n)
        f_hold = robot.nonlinear_effects(q, v) + d0 if self.start_in_equilibrium else np.zeros(n)
        inner.reset(q, v, f_hold)
        a0 = np.zeros(n) if self.start_in_equilibrium else robot.forward_dynamics(q, v, f_hold - d0)
        self.step.x[:] = np.concatenate([q, v])
        return inner.measure(q, v, a0)

    def interval(self, h: int, k: int, w: np.ndarray, t0: float, step0: int, record: bool) -> IntervalReport:
        """Feed-forward of the interval from w, the steps, and z measured at the end."""
        n, x, damping = self.n, self.step.x, self.damping
        delta = float(self.durations[k])
        tg = self.time_grids[self.steps[k]]
        ff = self.inner.feedforward(self.basis, delta, w, tg)
        b = ff - self.disturbance.sample(t0 + tg) if self.sampled else ff.copy()
        start = x.copy()
        rows = self.step.run(Grid(t0, step0, b))
        Q, V = rows[:, :n], rows[:, n:]
        ftraj = ff - self.step.held - damping * V
        samples = None
        if record:
            sel = slice(self.record_every - 1, tg.size, self.record_every)
            samples = (t0 + tg[sel], Q[sel].copy(), V[sel].copy(), ftraj[sel].copy())
        q, v = x[:n].copy(), x[n:].copy()
        z = self.inner.measure(q, v, self.step.acceleration)
        finite = np.all(np.isfinite(z)) and np.all(np.isfinite(rows)) and np.all(np.isfinite(start))
        return IntervalReport(
            z=z,
            torque=ftraj[-1],
            q_lo=np.minimum(start[:n], Q.min(axis=0)),
            q_hi=np.maximum(start[:n], Q.max(axis=0)),
            v_abs=np.maximum(np.abs(start[n:]), np.abs(V).max(axis=0)),
            f_abs=np.abs(ftraj).max(axis=0),
            true_error=float(np.max(np.abs(x[:n] - self.points[k]))),
            samples=samples,
            stop=None if finite else f"non-finite state in cycle {h + 1}, interval {k + 1}",
        )

    def trajectory(self, parts: list[tuple[np.ndarray, ...]]) -> Trajectory:
        """(t, q, q̇, f) of the recorded samples."""
        return Trajectory(*(np.concatenate([part[i] for part in parts]) for i in range(4)))


@dataclass(frozen=True)
class FreeRun:
    """The checked arguments of a free-arm run (:func:`check_free_run`).

    Attributes:
        cycles: cycles to run; steps: steps per interval; rule: the divergence rule.
        disturbance: d with the cycle period filled in, or None; q0: the start [rad].
        record_every: decimation [steps]; eps: ε of the default inner loop.
    """

    cycles: int
    steps: list[int]
    rule: DivergenceRule
    disturbance: Disturbance | None
    q0: np.ndarray
    record_every: int
    eps: float


def check_free_run(robot: Robot, controller: CyclicController, *, cycles, eps, dt, inner: InnerLoop | None,
                   disturbance: Disturbance | None, q0, initial_offset, record: bool, record_every,
                   divergence_bound, divergence_growth, max_memory=None, max_steps=None) -> FreeRun:
    """Check the arguments a free-arm run takes, whatever plant it runs on, before anything is allocated.

    Raises:
        ConfigError: a bad argument (named in ``field``), or a run over the budget
            (:mod:`cyclic_arm.sim.budget`).
    """
    check_type(robot, Robot, "robot")
    check_type(controller, CyclicController, "controller")
    check_type(disturbance, Disturbance, "disturbance", optional=True)
    check_type(inner, InnerLoop, "inner", optional=True)
    if inner is None:
        eps = positive_number(eps, "controller.eps")
    record_every = check_record_every(record_every)
    cycle = controller.cycle
    n = robot.nv
    if cycle.n != n:
        raise ConfigError(
            f"each point must have {n} joint values (robot {robot.name!r}), got {cycle.n}", field="cycle.points"
        )
    cycle.check_limits(robot.lower, robot.upper)
    cycles = check_cycles(cycles)
    steps = interval_steps(cycle.durations, dt)
    rule = DivergenceRule(bound=divergence_bound, growth=divergence_growth)
    # before any buffer exists: the step rows hold q, q̇ (2n) and the torque (n) per step
    check_run(estimate(cycles=cycles, r=cycle.r, state_width=controller.targets.shape[1], n=n,
                       p=controller.basis.size, steps=steps, width=3 * n, record=bool(record),
                       record_every=record_every), max_memory=max_memory, max_steps=max_steps)
    if isinstance(disturbance, PeriodicTorque) and disturbance.period is None:
        disturbance = disturbance.with_period(cycle.period)
    q = start_configuration(q0, initial_offset, cycle.points[-1])
    return FreeRun(cycles, steps, rule, disturbance, q, record_every, eps)


def simulate(
    robot: Robot,
    controller: CyclicController,
    *,
    cycles: int = 40,
    eps: float = 1e-3,
    dt: float = 1e-3,
    inner: InnerLoop | None = None,
    disturbance: Disturbance | None = None,
    q0: np.ndarray | None = None,
    initial_offset: np.ndarray | None = None,
    record: bool = False,
    record_every: int = 10,
    divergence_bound: float = 50.0,
    divergence_growth: float = 10.0,
    start_in_equilibrium: bool = True,
    guard: Callable[[CyclicController, int, int, np.ndarray, np.ndarray], np.ndarray] | None = None,
    progress: Callable[[int, int], None] | None = None,
    step: str = "auto",
    max_memory: float | None = None,
    max_steps: float | None = None,
) -> Results:
    """Run ``cycles`` cycles of ``controller`` on ``robot``.

    Args:
        robot: the plant.
        controller: the cycle controller (its slow model must match ``inner``).
        cycles: number of cycles to run.
        eps: ε of the default high-gain loop (ignored when ``inner`` is given).
        dt: integration step [s]; must divide every δ_k.
        inner: inner loop; default :class:`~cyclic_arm.inner.HighGainLoop` (ε).
        disturbance: d of (1) [N m]; a :class:`PeriodicTorque` without period gets T.
        q0: initial configuration [rad]; default the last point plus ``initial_offset``.
            The robot starts at rest.
        initial_offset: offset from the last point [rad] when ``q0`` is not given.
        record: keep a trajectory (t, q, q̇, f).
        record_every: decimation of the recorded trajectory [steps].
        divergence_bound: ``bound`` of the :class:`~cyclic_arm.sim.loop.DivergenceRule` [rad].
        divergence_growth: its ``growth``: stop when, for 3 cycles in a row, a cycle's max
            position error exceeds this factor times the best cycle so far and 0.1 rad.
        start_in_equilibrium: initialise the inner loop to deliver c(q0, 0) + d(0), the
            torque that holds the robot at rest (default). With False the loop starts
            from zero torque and gravity or d accelerate the robot at t = 0.
        guard: called as ``guard(controller, h, k, z_start, w)`` before interval k of
            cycle h (0-based) runs; returns the w to send (e.g.
            :class:`cyclic_arm.control.LimitGuard`, which scales the update when the planned
            slow trajectory would violate the limits).
        progress: called as ``progress(done, cycles)`` after each cycle.
        step: "auto", "native" or "python" (:mod:`cyclic_arm.sim.steps`): "auto" runs the
            compiled step loop where it applies (scalar damping, no sampled position loop,
            no state-dependent disturbance) and the Python one otherwise; both give the same
            results up to rounding, and ``meta["step"]`` says which ran.
        max_memory: memory the run may need [bytes] (default 2 GiB, or ``CYCLIC_ARM_MAX_MEMORY``),
            estimated before anything is allocated (:mod:`cyclic_arm.sim.budget`).
        max_steps: integration steps the run may take (default 10⁹, or ``CYCLIC_ARM_MAX_STEPS``).

    Raises:
        ConfigError: a bad argument (named in ``field``), or a run over the budget.

    Returns:
        Results for the completed cycles (diverged or interrupted runs keep what they
        completed).
    """
    run = check_free_run(robot, controller, cycles=cycles, eps=eps, dt=dt, inner=inner, disturbance=disturbance,
                         q0=q0, initial_offset=initial_offset, record=record, record_every=record_every,
                         divergence_bound=divergence_bound, divergence_growth=divergence_growth,
                         max_memory=max_memory, max_steps=max_steps)
    cycle, cycles, steps, rule, disturbance, q = (controller.cycle, run.cycles, run.steps, run.rule,
                                                  run.disturbance, run.q0)
    record_every, eps = run.record_every, run.eps
    inner = inner if inner is not None else HighGainLoop(eps, robot.nv)
    arm = FreeArm(robot, controller, inner, q, dt=dt, steps=steps, disturbance=disturbance,
                  start_in_equilibrium=start_in_equilibrium, step=step, record_every=record_every)
    meta = run_meta(controller, eps=getattr(inner, "eps", eps), dt=dt, inner_loop=type(inner).__name__)
    return run_cycles(controller, arm, cycles=cycles, steps=steps, dt=dt, robot_name=robot.name,
                      limits=(robot.lower, robot.upper, robot.velocity_limit, robot.effort_limit),
                      divergence=rule, record=record, guard=guard, progress=progress, meta=meta,
                      joint_points=cycle.points)

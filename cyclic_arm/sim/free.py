r"""Closed-loop simulation of a cyclic controller on Pinocchio dynamics.

The plant is (1), B q̈ + c + d = f, with the inner loop f = −D q̇ + b(t) − K_p ⊙ q̂_s.
The loop is stiff (D = I/ε), so the damping is treated implicitly: one ABA call on a
model copy whose armature is raised by dt·D solves

    (B + dt·D) Δq̇ = dt (b − K_p ⊙ q̂_s − D q̇_n − c(q_n, q̇_n) − d),

then q̇_{n+1} = q̇_n + Δq̇ and q_{n+1} = q_n + dt q̇_{n+1} (semi-implicit Euler). This is
stable at dt = 1e-3 s for any ε > 0. Time-dependent terms are taken at t_{n+1}.

The simulator composes the pieces and decides nothing about the update law: at each
interval start it asks the controller for w, the inner loop turns w into b(t) for the
whole interval, the steps run, and the measured slow state goes back to the controller.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from ..control.cyclic import CyclicController
from ..disturbance import Disturbance, PeriodicTorque
from ..errors import ConfigError
from ..inner import HighGainLoop, InnerLoop
from .steps.free_native import make_stepper
from ..results import Results, Trajectory
from ..robot import Robot

__all__ = ["interval_steps", "run_meta", "simulate"]


def interval_steps(durations: np.ndarray, dt: float) -> list[int]:
    """Steps per interval; refuses dt ≤ 0, dt > min δ, or dt not dividing every δ."""
    if not (np.isfinite(dt) and dt > 0):
        raise ConfigError(f"dt must be finite and > 0 s, got {dt}", field="simulation.dt")
    if dt > float(np.min(durations)):
        raise ConfigError(
            f"dt = {dt:g} s is larger than the shortest interval δ = {np.min(durations):g} s",
            field="simulation.dt",
        )
    steps = []
    for d in durations:
        ns = round(d / dt)
        if abs(ns * dt - d) > 1e-9 * max(1.0, d):
            raise ConfigError(f"dt = {dt:g} s must divide every duration (δ = {d:g} s)", field="simulation.dt")
        steps.append(ns)
    return steps


def run_meta(controller, *, eps: float, dt: float, inner_loop: str) -> dict[str, object]:
    """The controller and integration facts every run records in ``Results.meta``."""
    gain = controller.gain
    return {
        "eps": eps,
        "gain": gain if np.ndim(gain) == 0 else np.asarray(gain).tolist(),
        "law": controller.law_name,
        "basis": controller.basis.name,
        "dt": dt,
        "inner_loop": inner_loop,
    }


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
        start_in_equilibrium: initialise the inner loop to deliver c(q0, 0) + d(0), the
            torque that holds the robot at rest (default). With False the loop starts
            from zero torque and gravity or d accelerate the robot at t = 0.
        initial_offset: offset from the last point [rad] when ``q0`` is not given.
        record: keep a trajectory (t, q, q̇, f).
        record_every: decimation of the recorded trajectory [steps].
        divergence_bound: stop as diverged when a position error exceeds this [rad].
        divergence_growth: also stop when, for 3 cycles in a row, the max position error
            of a cycle exceeds this factor times the best cycle so far and 0.1 rad (the
            errors keep growing; a single transient overshoot is tolerated).
        guard: called as ``guard(controller, h, k, z_start, w)`` before interval k of
            cycle h (0-based) runs; returns the w to send (e.g.
            :class:`cyclic_arm.guard.LimitGuard`, which scales the update when the planned
            slow trajectory would violate the limits).
        progress: called as ``progress(done, cycles)`` after each cycle.
        step: "auto", "native" or "python" (:mod:`cyclic_arm.integrator_native`): "auto"
            runs the compiled step loop where it applies (scalar damping, no sampled
            position loop, no state-dependent disturbance) and the Python one otherwise;
            both give the same results up to rounding, and ``meta["step"]`` says which ran.

    Returns:
        Results for the completed cycles (diverged or interrupted runs keep what they
        completed).
    """
    cycle = controller.cycle
    n = robot.nv
    if cycle.n != n:
        raise ConfigError(
            f"each point must have {n} joint values (robot {robot.name!r}), got {cycle.n}", field="cycle.points"
        )
    cycle.check_limits(robot.lower, robot.upper)
    if int(cycles) != cycles or cycles < 1:
        raise ConfigError(f"cycles must be a positive integer, got {cycles}", field="simulation.cycles")
    cycles = int(cycles)
    steps = interval_steps(cycle.durations, dt)
    inner = inner if inner is not None else HighGainLoop(eps, n)
    if isinstance(disturbance, PeriodicTorque) and disturbance.period is None:
        disturbance = disturbance.with_period(cycle.period)
    if q0 is None:
        off = np.zeros(n) if initial_offset is None else np.asarray(initial_offset, float)
        if off.shape != (n,) or not np.all(np.isfinite(off)):
            raise ConfigError(f"must be {n} finite values [rad]", field="simulation.initial_offset")
        q0 = cycle.points[-1] + off
    q = np.array(q0, dtype=float)
    if q.shape != (n,) or not np.all(np.isfinite(q)):
        raise ConfigError(f"q0 must be {n} finite values [rad]", field="simulation.q0")
    v = np.zeros(n)

    damping = np.asarray(inner.damping, float)
    per_step = disturbance if disturbance is not None and not disturbance.time_only else None
    stepper = make_stepper(step, robot.simulation_model(dt * damping), inner, dt, n,
                           state_disturbance=per_step is not None)
    lower, upper = robot.lower, robot.upper
    vlim, elim = robot.velocity_limit, robot.effort_limit

    d0 = disturbance.torque(0.0, q, v) if disturbance is not None else np.zeros(n)
    f_hold = robot.nonlinear_effects(q, v) + d0 if start_in_equilibrium else np.zeros(n)
    inner.reset(q, v, f_hold)
    a0 = np.zeros(n) if start_in_equilibrium else robot.forward_dynamics(q, v, f_hold - d0)
    z = inner.measure(q, v, a0)
    controller.reset(z)

    r = cycle.r
    nz = controller.targets.shape[1]
    states = np.zeros((cycles, r, nz))
    true_pos = np.zeros((cycles, r))
    torques = np.zeros((cycles, r, n))
    controls = np.zeros((cycles, r, controller.basis.size))
    viol = {"position": 0.0, "velocity": 0.0, "effort": 0.0}
    traj: list[tuple[np.ndarray, ...]] = []
    diverged, interrupted, reason = False, False, None
    best = np.inf
    growing = 0
    done = 0
    t_now = 0.0
    step_count = 0
    x = np.concatenate([q, v])
    time_grids = {ns: dt * np.arange(1, ns + 1) for ns in set(steps)}
    wall0 = time.perf_counter()
    try:
        with np.errstate(all="ignore"):
            for h in range(cycles):
                for k in range(r):
                    ns, delta = steps[k], float(cycle.durations[k])
                    tg = time_grids[ns]
                    w = controller.plan(k, z)
                    if guard is not None:
                        w = guard(controller, h, k, z, w)
                    ff = inner.feedforward(controller.basis, delta, w, tg)
                    sampled = disturbance is not None and per_step is None
                    b = ff - disturbance.sample(t_now + tg) if sampled else ff.copy()
                    X, fb, a = stepper.run(x, b, t0=t_now, step0=step_count, disturbance=per_step)
                    Q, V = X[:, :n], X[:, n:]
                    ftraj = ff - fb - damping * V[1:]
                    if record:
                        sel = slice(record_every - 1, ns, record_every)
                        traj.append((t_now + tg[sel], Q[1:][sel].copy(), V[1:][sel].copy(), ftraj[sel].copy()))
                    t_now += delta
                    step_count += ns
                    z = inner.measure(x[:n].copy(), x[n:].copy(), a)
                    states[h, k] = z
                    true_pos[h, k] = np.max(np.abs(x[:n] - cycle.points[k]))
                    torques[h, k] = ftraj[-1]
                    controls[h, k] = w
                    excess = np.maximum(Q - upper, lower - Q)
                    viol["position"] = max(viol["position"], float(np.max(excess, initial=0.0)))
                    viol["velocity"] = max(viol["velocity"], float(np.max(np.abs(V) - vlim, initial=0.0)))
                    viol["effort"] = max(viol["effort"], float(np.max(np.abs(ftraj) - elim, initial=0.0)))
                    if not (np.all(np.isfinite(z)) and np.all(np.isfinite(X))):
                        diverged, reason = True, f"non-finite state in cycle {h + 1}, interval {k + 1}"
                        break
                    controller.observe(k, z)
                if diverged:
                    break
                err = float(np.max(np.abs(states[h, :, :n] - controller.targets[:, :n])))
                best = min(best, err)
                growing = growing + 1 if (err > divergence_growth * best and err > 0.1) else 0
                if err > divergence_bound or growing >= 3 or not np.isfinite(err):
                    diverged = True
                    reason = f"position error {err:.3g} rad in cycle {h + 1} (best so far {best:.3g})"
                done = h + 1
                if progress is not None:
                    progress(done, cycles)
                if diverged:
                    break
    except KeyboardInterrupt:
        interrupted, reason = True, "interrupted"
    wall = time.perf_counter() - wall0

    states, torques, controls, true_pos = states[:done], torques[:done], controls[:done], true_pos[:done]
    blocks = controller.slow.blocks
    dev = np.abs(states - controller.targets[None]) if done else np.zeros((0, r, nz))
    errors = {b: dev[:, :, i * n : (i + 1) * n].max(axis=2) for i, b in enumerate(blocks)}
    trajectory = None
    if record and traj:
        trajectory = Trajectory(*(np.concatenate([part[i] for part in traj]) for i in range(4)))
    return Results(
        robot=robot.name,
        nv=n,
        r=r,
        blocks=blocks,
        errors=errors,
        states=states,
        targets=controller.targets,
        torques=torques,
        controls=controls,
        diverged=diverged,
        interrupted=interrupted,
        stop_reason=reason,
        limit_violation=viol,
        wall_time_s=wall,
        steps=step_count,
        meta={**run_meta(controller, eps=getattr(inner, "eps", eps), dt=dt, inner_loop=type(inner).__name__),
              "step": stepper.step_name},
        trajectory=trajectory,
        true_position=true_pos,
    )

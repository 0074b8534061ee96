r"""A free arm on Pinocchio dynamics, under an inner loop: the closed loop of our plant.

The plant is (1), B q̈ + c + d = f, with the inner loop f = −D q̇ + b(t) − K_p ⊙ q̂_s.
The loop is stiff (D = I/ε), so the damping is treated implicitly: one ABA call on a
model copy whose armature is raised by dt·D solves

    (B + dt·D) Δq̇ = dt (b − K_p ⊙ q̂_s − D q̇_n − c(q_n, q̇_n) − d),

then q̇_{n+1} = q̇_n + Δq̇ and q_{n+1} = q_n + dt q̇_{n+1} (semi-implicit Euler). This is
stable at dt = 1e-3 s for any ε > 0. Time-dependent terms are taken at t_{n+1}.

At each interval start the run loop (:mod:`.loop`) asks the cycle core for w; here the
inner loop turns w into b(t) for the whole interval, a step loop (:mod:`.steps`) runs it,
and the measured slow state goes back to the run loop.
"""

from __future__ import annotations

import numpy as np

from ..inner import InnerLoop
from ..results import Trajectory
from ..robot import Robot
from .loop import ClosedLoop, IntervalReport
from .run import Run
from .steps import FreeProblem, Grid, make_step

__all__ = ["FreeArm"]


class FreeArm(ClosedLoop):
    """An inner loop closed around a free arm on Pinocchio dynamics.

    Args:
        run: the checked run (controller, dt, steps, disturbance, start, step loop, recording).
        robot: the plant's arm (the controller's, or one carrying a payload).
        inner: the inner loop.
    """

    def __init__(self, run: Run, robot: Robot, inner: InnerLoop) -> None:
        controller, opts = run.controller, run.options
        n, dt, steps, disturbance = robot.nv, opts.dt, run.steps, run.disturbance
        self.run, self.robot, self.inner, self.dt, self.n = run, robot, inner, float(dt), n
        self.basis, self.points, self.durations = controller.basis, controller.cycle.points, controller.cycle.durations
        self.q0, self.disturbance, self.start_in_equilibrium = run.q0, disturbance, opts.start_in_equilibrium
        self.damping = np.asarray(inner.damping, float)
        per_step = disturbance if disturbance is not None and not disturbance.time_only else None
        self.sampled = disturbance is not None and per_step is None
        self.step = make_step(opts.step, FreeProblem(robot.simulation_model(dt * self.damping), inner, dt, per_step))
        self.step_name = self.step.name
        self.steps, self.record_every = steps, opts.record_every
        self.time_grids = {ns: dt * np.arange(1, ns + 1) for ns in set(steps)}

    def start(self) -> np.ndarray:
        """At rest at q0; with ``start_in_equilibrium`` the loop delivers c(q0, 0) + d(0)."""
        robot, inner, n = self.robot, self.inner, self.n
        q, v = self.q0.copy(), np.zeros(n)
        d0 = self.run.rest_disturbance(q)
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

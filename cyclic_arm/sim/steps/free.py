r"""The free-arm step, the reference: semi-implicit Euler of (1) under f = −D q̇ + b − K_p ⊙ q̂_s.

One ABA call per step, on a model copy whose armature is raised by dt·D, solves

    (B + dt·D) Δq̇ = dt (b − K_p ⊙ q̂_s − D q̇_n − c(q_n, q̇_n) − d),

then q̇_{n+1} = q̇_n + Δq̇ and q_{n+1} = q_n + dt q̇_{n+1}. The state lives in one stacked
vector x = [q; q̇] whose halves are updated in place with BLAS ``daxpy``, and each step
writes x into a preallocated buffer: no allocation and no attribute lookup per step in
the common case (scalar damping, time-only disturbance, no sampled loop).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from scipy.linalg.blas import daxpy, dcopy

from .base import FreeProblem, Grid, Step

__all__ = ["PythonFreeStep"]


class PythonFreeStep(Step):
    """Integrates one interval at a time of a :class:`~.base.FreeProblem`.

    Attributes:
        x: [q; q̇] [rad, rad/s] (slices ``q``, ``v``).
        held: (ns, n) the held position feedback K_p ⊙ q̂_s of each step of the last run [N m].
        acceleration: q̈ of the last step [rad/s²].
    """

    name = "python"
    kind = "free"

    def __init__(self, problem: FreeProblem) -> None:
        self.problem = problem
        self.model = problem.model
        self.data = self.model.createData()
        self.inner = problem.inner
        self.dt = float(problem.dt)
        self.n = n = problem.n
        self.damping = np.asarray(self.inner.damping, float)
        self.scalar_damping = bool(np.all(self.damping == self.damping[0]))
        self.kp = None if self.inner.position_gain is None else np.asarray(self.inner.position_gain, float)
        self.every = int(self.inner.sample_steps) if self.kp is not None else 0
        self.hold = np.zeros(n)
        self.x = np.zeros(2 * n)
        self.slices = {"q": slice(0, n), "v": slice(n, 2 * n)}
        self.held = np.zeros((0, n))
        self.acceleration = np.zeros(n)
        self._buffers: dict[int, np.ndarray] = {}

    def buffer(self, ns: int) -> np.ndarray:
        """Preallocated (ns+1, 2n) buffer: the start state, then the state after each step."""
        if ns not in self._buffers:
            self._buffers[ns] = np.empty((ns + 1, 2 * self.n))
        return self._buffers[ns]

    def run(self, grid: Grid) -> np.ndarray:
        """Integrate the grid's steps; ``grid.u`` is b at t_{j+1} and is used as scratch for τ."""
        b, t0, step0, disturbance = grid.u, grid.t0, grid.step0, self.problem.disturbance
        ns, n, dt, x = b.shape[0], self.n, self.dt, self.x
        X = self.buffer(ns)
        X[0] = x
        q, v = x[:n], x[n:]
        rows = list(X[1:])
        taus = list(b)
        aba, model, data = pin.aba, self.model, self.data
        fb = np.zeros((ns, n))
        if self.every == 0 and disturbance is None and self.scalar_damping:
            neg_d = -float(self.damping[0])
            # positional BLAS arguments: keywords cost about a third of a call
            for tau, row in zip(taus, rows, strict=True):
                a = aba(model, data, q, v, daxpy(v, tau, n, neg_d))  # τ = b − D q̇ in place
                daxpy(a, v, n, dt)
                daxpy(v, q, n, dt)
                dcopy(x, row)
        else:
            damping, kp, every, inner = self.damping, self.kp, self.every, self.inner
            for j in range(ns):
                tau = taus[j]
                tau -= damping * v
                if every:
                    if (step0 + j) % every == 0:
                        self.hold = kp * inner.sample(t0 + j * dt, q.copy(), v.copy())
                    fb[j] = self.hold
                    tau -= self.hold
                if disturbance is not None:
                    tau -= disturbance.torque(t0 + (j + 1) * dt, q, v)
                a = aba(model, data, q, v, tau)
                daxpy(a, v, n, dt)
                daxpy(v, q, n, dt)
                rows[j][:] = x
        self.held = fb
        self.acceleration = np.array(a)
        return X[1:]

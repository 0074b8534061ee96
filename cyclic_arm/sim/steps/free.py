r"""The step loop: semi-implicit Euler of (1) under the inner loop f = −D q̇ + b − K_p ⊙ q̂_s.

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

from ...disturbance import Disturbance
from ...inner import InnerLoop

__all__ = ["IntervalIntegrator"]


class IntervalIntegrator:
    """Integrates one interval at a time for a fixed model, inner loop and dt.

    Args:
        model: Pinocchio model with armature already raised by dt·D (see
            :meth:`cyclic_arm.robot.Robot.simulation_model`).
        inner: the inner loop (damping D, optional sampled position feedback).
        dt: step [s].
        n: joints.

    Attributes:
        step_name: the ``simulate(step=...)`` value of this loop (``meta["step"]``).
    """

    step_name = "python"

    def __init__(self, model: pin.Model, inner: InnerLoop, dt: float, n: int) -> None:
        self.model = model
        self.data = model.createData()
        self.inner = inner
        self.dt = float(dt)
        self.n = n
        self.damping = np.asarray(inner.damping, float)
        self.scalar_damping = bool(np.all(self.damping == self.damping[0]))
        self.kp = None if inner.position_gain is None else np.asarray(inner.position_gain, float)
        self.every = int(inner.sample_steps) if self.kp is not None else 0
        self.hold = np.zeros(n)
        self._buffers: dict[int, np.ndarray] = {}

    def buffer(self, ns: int) -> np.ndarray:
        """Preallocated (ns+1, 2n) buffer of stacked states [q, q̇] for an interval of ns steps."""
        if ns not in self._buffers:
            self._buffers[ns] = np.empty((ns + 1, 2 * self.n))
        return self._buffers[ns]

    def run(
        self,
        x: np.ndarray,
        b: np.ndarray,
        *,
        t0: float,
        step0: int,
        disturbance: Disturbance | None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Integrate len(b) steps from x = [q; q̇] (updated in place).

        Args:
            x: stacked state, overwritten with the state at the interval end.
            b: (ns, n) feed-forward minus time-only disturbance at t_{n+1} [N m]; it is
                overwritten (used as scratch for τ).
            t0: absolute time of the interval start [s].
            step0: absolute index of the first step (for the sampling phase).
            disturbance: a state-dependent disturbance called per step, or None.

        Returns:
            X: (ns+1, 2n) states at the step ends (row 0 is the start);
            fb: (ns, n) held position feedback K_p ⊙ q̂_s applied at each step [N m];
            a: acceleration of the last step [rad/s²].
        """
        ns, n, dt = b.shape[0], self.n, self.dt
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
        return X, fb, np.array(a)

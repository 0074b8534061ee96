r"""Section 2's high-gain loop f = −(1/ε)(q̇ − η), η̈ = u.

As ε → 0 the robot follows the slow system q̇ = η, so that with η̈ = u it is the
triple integrator z = [q; q̇; q̈] of :func:`cyclic_arm.slow.triple_integrator`.
The loop owns η and η̇ and integrates them exactly for u = λ(t)w.
"""

from __future__ import annotations

import numpy as np

from ..checks import count, positive_number
from ..slow.basis import Basis, iterated_integrals
from .base import InnerLoop

__all__ = ["HighGainLoop"]


class HighGainLoop(InnerLoop):
    """f = −(1/ε)(q̇ − η) with η̈ = u (so D = I/ε, b = η/ε).

    Args:
        eps: the small parameter ε > 0 [s/(kg m²)] (the gain is 1/ε [N m s/rad]).
        n: number of joints.
    """

    def __init__(self, eps: float, n: int) -> None:
        self.eps = positive_number(eps, "controller.eps")
        self.n = count(n, "n", note="joints")
        self.damping = np.full(self.n, 1.0 / self.eps)
        self.eta = np.zeros(self.n)
        self.eta_dot = np.zeros(self.n)
        self._cache: dict[tuple[int, float, bytes], tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    def reset(self, q0: np.ndarray, v0: np.ndarray, f_hold: np.ndarray) -> None:
        """η(0) = q̇(0) + ε f_hold, η̇(0) = 0, so that f(0) = f_hold."""
        self.eta = np.asarray(v0, float) + self.eps * np.asarray(f_hold, float)
        self.eta_dot = np.zeros(self.n)

    def _integrals(self, basis: Basis, delta: float, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        key = (id(basis), float(delta), t.tobytes())  # the times themselves: two grids may share a length
        if key not in self._cache:
            i1 = iterated_integrals(basis, delta, t, 1)  # η part: ∫(t−s)λ, as one (T·n, p) matrix
            end = np.array([float(delta)])
            self._cache[key] = (
                i1.reshape(-1, i1.shape[2]),
                iterated_integrals(basis, delta, end, 1)[0],
                iterated_integrals(basis, delta, end, 0)[0],
            )
        return self._cache[key]

    def feedforward(self, basis: Basis, delta: float, w: np.ndarray, t: np.ndarray) -> np.ndarray:
        """b = η(t)/ε with η(t) = η0 + η̇0 t + ∫₀ᵗ (t−s) λ(s) ds w [N m]."""
        i1, i1_end, i0_end = self._integrals(basis, delta, t)
        eta = self.eta + np.outer(t, self.eta_dot) + (i1 @ w).reshape(t.size, self.n)
        self.eta = self.eta + delta * self.eta_dot + i1_end @ w
        self.eta_dot = self.eta_dot + i0_end @ w
        return eta / self.eps

    def feedforward_terms(self, basis: Basis, delta: float, w: np.ndarray,
                          t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(η0, η̇0, I₁) with b(t_j) = (η0 + η̇0 t_j + I₁[j] w)/ε, I₁ (len(t), n, p); advances to δ.

        The terms of :meth:`feedforward` without evaluating the grid, for a caller that needs
        b one tick at a time (the servo: no interval-sized product at the interval's start).
        """
        i1, i1_end, i0_end = self._integrals(basis, delta, t)
        eta0, eta_dot0 = self.eta.copy(), self.eta_dot.copy()
        self.eta = self.eta + delta * self.eta_dot + i1_end @ w
        self.eta_dot = self.eta_dot + i0_end @ w
        return eta0, eta_dot0, i1.reshape(t.size, self.n, -1)

    def measure(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """Z = [q; q̇; q̈] as measured on the robot."""
        return np.concatenate([q, v, a])

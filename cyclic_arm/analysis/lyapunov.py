r"""The Lyapunov function of the slow closed loop: the region of convergence at ε = 0.

For ε = 0 the cycle-to-cycle error dynamics are linear, x_{h+1} = M x_h, with x the
deviation of (law state, z_{h,r}) from the cycle and M = :func:`slow_cycle_matrix`.
With ρ(M) < 1 the discrete Lyapunov equation Mᵀ X M − X = −Q has a unique X ≻ 0, and
V(x) = xᵀ X x decreases by xᵀQx per cycle. For small ε the error dynamics are a
perturbation of this linear map, so the level sets of V estimate the region of
convergence [9].

The initial errors considered are those the simulator starts from: the robot at rest,
in equilibrium, at q_r^d + e. They enter x linearly, x_0 = S e (S from the law's
``reset``), so V restricted to them is V(e) = eᵀ (SᵀXS) e, an ellipsoid in joint space.
The sampled estimate on the simulated cycle map is :mod:`cyclic_arm.studies.region`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_discrete_lyapunov

from ..control.cyclic import CyclicController
from ..errors import GainError
from ..laws import slow_cycle_matrix

__all__ = ["Lyapunov", "lyapunov"]


@dataclass(frozen=True)
class Lyapunov:
    """V(x) = xᵀ X x of the slow closed loop, and its restriction to initial errors.

    Attributes:
        M: the cycle matrix on (law state, z_{h,r}) deviations.
        X: solution of Mᵀ X M − X = −Q (symmetric positive definite).
        Q: the decrease weight.
        S: map from an initial position error e [rad] to the deviation x_0.
        Xe: SᵀXS, the quadratic form of V on initial errors [1/rad²].
    """

    M: np.ndarray
    X: np.ndarray
    Q: np.ndarray
    S: np.ndarray
    Xe: np.ndarray

    def value(self, e: np.ndarray) -> float:
        """V at the initial position error ``e`` [rad]."""
        e = np.asarray(e, float)
        return float(e @ self.Xe @ e)

    def radii(self, level: float) -> tuple[float, float]:
        """Smallest and largest Euclidean norm [rad] of the errors with V(e) = ``level``."""
        lam = np.linalg.eigvalsh(self.Xe)
        return float(np.sqrt(level / lam[-1])), float(np.sqrt(level / lam[0]))


def lyapunov(controller: CyclicController, Q: np.ndarray | None = None) -> Lyapunov:
    """The discrete Lyapunov function of the slow closed loop of ``controller``.

    Raises:
        GainError: when the slow closed loop is not geometrically stable (ρ(M) ≥ 1).
    """
    law = controller.law
    M = slow_cycle_matrix(law)
    rho = float(np.max(np.abs(np.linalg.eigvals(M))))
    if rho >= 1.0:
        raise GainError(f"slow closed loop has spectral radius {rho:.4g} ≥ 1: no Lyapunov function",
                        field="controller.gain")
    Q = np.eye(M.shape[0]) if Q is None else np.asarray(Q, float)
    X = solve_discrete_lyapunov(M.T, Q)
    X = 0.5 * (X + X.T)
    zr = controller.targets[-1]
    n = controller.cycle.n
    saved = law.get_state()
    law.reset(zr)
    x_ref = law.get_state()
    cols = []
    for j in range(n):
        z0 = zr.copy()
        z0[j] += 1.0
        law.reset(z0)
        cols.append(np.concatenate([law.get_state() - x_ref, z0 - zr]))
    law.set_state(saved)
    S = np.array(cols).T
    return Lyapunov(M, X, Q, S, S.T @ X @ S)

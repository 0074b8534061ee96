r"""The chart s(ζ) of Section 3, by coordinate partitioning.

The implicit function theorem gives s: ℝ^{n−m} → ℝⁿ with v(s(ζ)) = 0. Here ζ is a
subset of the joints, the *independent* coordinates q_I, chosen so that the Jacobian
block of the remaining *dependent* joints, J_D = ∂v/∂q_D (m×m), is well conditioned.
Then s(ζ) sets q_I = ζ and solves v(q) = 0 for q_D by Newton's method, and

    ∂s/∂ζ = S:  S_I = I,  S_D = −J_D⁻¹ J_I,
    s_{i,jk} ζ̇_j ζ̇_k = w:  w_I = 0,  w_D = −J_D⁻¹ (d/dt ∂v/∂q)·q̇ at q̇ = S ζ̇,

the latter from differentiating v(s(ζ(t))) = 0 twice (J q̈ + drift = 0 with q̈ = S ζ̈ + w).
When J_D becomes ill-conditioned, :meth:`Chart.repartitioned` picks a new partition.
"""

from __future__ import annotations

from collections.abc import Sequence
from itertools import combinations

import numpy as np

from ..errors import ConstraintError
from .base import Constraint

__all__ = ["Chart", "choose_partition"]

#: Largest accepted condition number of the dependent block J_D.
PARTITION_COND_LIMIT = 1e6


def _score(jac: np.ndarray, dep: tuple[int, ...]) -> float:
    """σ_min(J_D) / σ_max(J): how well the dependent joints resolve the constraint."""
    sv = np.linalg.svd(jac, compute_uv=False)
    if sv[0] == 0.0:
        return 0.0
    return float(np.linalg.svd(jac[:, list(dep)], compute_uv=False)[-1] / sv[0])


def choose_partition(jacobians: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """(independent, dependent) joint indices maximising the worst score over ``jacobians``.

    All C(n, m) partitions are tried (n ≤ 7 and m ≤ 2 here: at most 21).

    Raises:
        ConstraintError: when no partition has a non-singular J_D at every configuration.
    """
    m, n = jacobians[0].shape
    best, best_dep = -1.0, None
    for dep in combinations(range(n), m):
        score = min(_score(j, dep) for j in jacobians)
        if score > best:
            best, best_dep = score, dep
    if best_dep is None or best <= 1.0 / PARTITION_COND_LIMIT:
        raise ConstraintError(
            f"no partition of the {n} joints gives a well-conditioned dependent block J_D at every "
            f"configuration (best σ_min(J_D)/σ_max(J) = {best:.3g}); ∂v/∂q is rank-deficient there",
            field="constraint",
        )
    dep_arr = np.array(best_dep, dtype=int)
    ind_arr = np.array([i for i in range(n) if i not in best_dep], dtype=int)
    return ind_arr, dep_arr


class Chart:
    r"""A coordinate-partitioning chart ζ ↦ s(ζ) of the surface v(q) = 0.

    Args:
        constraint: the surface.
        q_ref: a configuration on (or near) the surface [rad]; it seeds Newton's method.
        independent: indices of the joints used as ζ; default: the best-conditioned
            partition at ``q_ref`` (:func:`choose_partition`).
        tol: Newton tolerance on |v| [m].

    Attributes:
        independent, dependent: joint index arrays (I and D).
    """

    def __init__(self, constraint: Constraint, q_ref: np.ndarray, independent: Sequence[int] | None = None,
                 *, tol: float = 1e-14) -> None:
        self.constraint = constraint
        self.q_ref = np.array(q_ref, dtype=float)
        n, m = constraint.n, constraint.m
        if independent is None:
            ind, dep = choose_partition([constraint.jacobian(self.q_ref)])
        else:
            ind = np.array(sorted(int(i) for i in independent), dtype=int)
            if ind.size != n - m or len(set(ind.tolist())) != ind.size or ind.min() < 0 or ind.max() >= n:
                raise ConstraintError(f"independent joints must be {n - m} distinct indices in [0, {n})",
                                      field="constraint.independent")
            dep = np.array([i for i in range(n) if i not in set(ind.tolist())], dtype=int)
        self.independent = ind
        self.dependent = dep
        self.tol = float(tol)
        self._eye_part = np.zeros((n, ind.size))
        self._eye_part[ind, np.arange(ind.size)] = 1.0

    @property
    def dim(self) -> int:
        """Dimension n − m of ζ."""
        return int(self.independent.size)

    def zeta(self, q: np.ndarray) -> np.ndarray:
        """ζ = q_I [rad]."""
        return np.asarray(q, float)[self.independent]

    def condition(self, q: np.ndarray) -> float:
        """σ_max(J) / σ_min(J_D) at q: the conditioning of the partition (∞ when J_D is singular).

        Relative to the whole Jacobian, so that it is meaningful for m = 1 too.
        """
        score = _score(self.constraint.jacobian(q), tuple(self.dependent.tolist()))
        return float(1.0 / score) if score > 0 else float("inf")

    def s(self, zeta: np.ndarray, q_guess: np.ndarray | None = None, *, max_iter: int = 30) -> np.ndarray:
        """Chart map ζ ↦ q: the configuration with q_I = ζ on the surface, by Newton on q_D.

        Raises:
            ConstraintError: when J_D is singular or Newton does not converge.
        """
        q = np.array(self.q_ref if q_guess is None else q_guess, dtype=float)
        q[self.independent] = np.asarray(zeta, float)
        res = np.inf
        for _ in range(max_iter):
            val, jac = self.constraint.value_jacobian(q)
            res = float(np.max(np.abs(val)))
            if res <= self.tol:
                return q
            jd = jac[:, self.dependent]
            try:
                step = np.linalg.solve(jd, val)
            except np.linalg.LinAlgError as exc:
                raise ConstraintError(f"J_D is singular at q = {np.round(q, 6).tolist()}; re-partition the chart",
                                      field="constraint") from exc
            q[self.dependent] -= step
            if float(np.max(np.abs(step))) < 1e-15:
                break
        val = self.constraint.value(q)
        if float(np.max(np.abs(val))) <= max(self.tol, 1e-12):
            return q
        raise ConstraintError(f"chart Newton did not converge at ζ = {np.round(zeta, 6).tolist()} "
                              f"(|v| = {float(np.max(np.abs(val))):.3g})", field="constraint")

    def tangent_from_jacobian(self, jac: np.ndarray) -> np.ndarray:
        """S = ∂s/∂ζ (n × (n−m)) from ∂v/∂q at the current point."""
        out = self._eye_part.copy()
        jd = jac[:, self.dependent]
        if jd.shape[0] == 1:
            out[self.dependent] = jac[:, self.independent] * (-1.0 / jd[0, 0])
        else:
            out[self.dependent] = -np.linalg.solve(jd, jac[:, self.independent])
        return out

    def tangent(self, q: np.ndarray) -> np.ndarray:
        """S = ∂s/∂ζ at q (n × (n−m))."""
        return self.tangent_from_jacobian(self.constraint.jacobian(q))

    def second_order(self, q: np.ndarray, zeta_dot: np.ndarray) -> np.ndarray:
        """w_i = s_{i,jk} ζ̇_j ζ̇_k at q (n,), so that q̈ = S ζ̈ + w."""
        jac = self.constraint.jacobian(q)
        qdot = self.tangent_from_jacobian(jac) @ np.asarray(zeta_dot, float)
        drift = self.constraint.drift(q, qdot)
        out = np.zeros(jac.shape[1])
        out[self.dependent] = -np.linalg.solve(jac[:, self.dependent], drift)
        return out

    def well_conditioned(self, q: np.ndarray, limit: float = PARTITION_COND_LIMIT) -> bool:
        """True while cond(J_D) at q stays below ``limit``."""
        return self.condition(q) < limit

    def repartitioned(self, q: np.ndarray) -> Chart:
        """A chart at q with the best-conditioned partition there (self if unchanged)."""
        ind, _ = choose_partition([self.constraint.jacobian(q)])
        if np.array_equal(ind, self.independent):
            return self
        return Chart(self.constraint, q, ind, tol=self.tol)

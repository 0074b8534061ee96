r"""The constraint contract of Section 3: a smooth bilateral surface v(q) = 0, v: ℝⁿ → ℝᵐ.

A :class:`Constraint` gives, at a configuration q [rad] and velocity q̇ [rad/s],

* the value v(q) (m,) [m],
* the Jacobian ∂v/∂q (m, n) [m/rad],
* the drift (d/dt ∂v/∂q)·q̇ (m,) [m/s²], i.e. the second derivative of v along the
  motion when q̈ = 0: v̈ = ∂v/∂q·q̈ + drift.

With r^n = (∂v/∂q)'χ (Section 3), the normal force χ is in newtons when each row of
∂v/∂q is the gradient of a distance (the built-in frame constraints are normalised so).

User constraints (:class:`CallableConstraint`) need only v; a missing Jacobian is
computed by Richardson-extrapolated central differences, and the drift by central
differences of the Jacobian along q̇ (or second differences of v along q̇).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable

import numpy as np

from ..errors import ConfigError, ConstraintError

__all__ = ["CallableConstraint", "Constraint", "fd_drift", "fd_jacobian", "project"]


class Constraint(ABC):
    """A smooth bilateral constraint v(q) = 0 with m < n rows.

    Attributes:
        n: number of joints.
        m: number of constraint rows.
        name: short description (used in error messages and summaries).
    """

    name: str = "constraint"

    def __init__(self, n: int, m: int) -> None:
        if not (0 < int(m) < int(n)):
            raise ConfigError(f"need 0 < m < n, got m = {m} rows for n = {n} joints", field="constraint")
        self.n = int(n)
        self.m = int(m)

    @abstractmethod
    def value(self, q: np.ndarray) -> np.ndarray:
        """v(q), shape (m,) [m]."""

    @abstractmethod
    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """∂v/∂q, shape (m, n) [m/rad]."""

    @abstractmethod
    def drift(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """(d/dt ∂v/∂q)·q̇ at (q, q̇ = v), shape (m,) [m/s²]."""

    def evaluate(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(v(q), ∂v/∂q, drift) in one call; subclasses may share the kinematics pass."""
        return self.value(q), self.jacobian(q), self.drift(q, v)

    def value_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(v(q), ∂v/∂q) in one call."""
        return self.value(q), self.jacobian(q)


def fd_jacobian(fn: Callable[[np.ndarray], np.ndarray], q: np.ndarray, h: float = 1e-4) -> np.ndarray:
    r"""∂fn/∂q by central differences with one Richardson step (error O(h⁴)).

    Args:
        fn: map ℝⁿ → ℝᵐ.
        q: point of evaluation.
        h: base step [same unit as q].

    Returns:
        Array (m, n).
    """
    q = np.asarray(q, float)
    cols = []
    for i in range(q.size):
        e = np.zeros(q.size)
        e[i] = 1.0
        d1 = (np.asarray(fn(q + h * e)) - np.asarray(fn(q - h * e))) / (2 * h)
        d2 = (np.asarray(fn(q + 0.5 * h * e)) - np.asarray(fn(q - 0.5 * h * e))) / h
        cols.append((4.0 * d2 - d1) / 3.0)
    return np.array(cols).T


def fd_drift(
    fn: Callable[[np.ndarray], np.ndarray],
    q: np.ndarray,
    v: np.ndarray,
    jacobian: Callable[[np.ndarray], np.ndarray] | None = None,
    h: float = 1e-4,
) -> np.ndarray:
    r"""(d/dt ∂v/∂q)·q̇ = d²/dt² fn(q + t q̇) at t = 0, by differences along q̇ (O(h⁴)).

    With ``jacobian`` given it differentiates J(q + t q̇)·q̇ once (more accurate);
    otherwise it takes second differences of ``fn``.
    """
    q = np.asarray(q, float)
    v = np.asarray(v, float)
    scale = float(np.linalg.norm(v))
    if scale == 0.0:
        return np.zeros(np.asarray(fn(q)).shape)
    u = v / scale
    if jacobian is not None:
        def g(t: float) -> np.ndarray:
            return np.asarray(jacobian(q + t * u)) @ u

        d1 = (g(h) - g(-h)) / (2 * h)
        d2 = (g(0.5 * h) - g(-0.5 * h)) / h
    else:
        hh = 10.0 * h  # second differences lose two digits to rounding; use a larger step
        f0 = np.asarray(fn(q))

        def g2(s: float) -> np.ndarray:
            return (np.asarray(fn(q + s * u)) - 2.0 * f0 + np.asarray(fn(q - s * u))) / (s * s)

        d1, d2 = g2(hh), g2(0.5 * hh)
    return scale * scale * (4.0 * d2 - d1) / 3.0


class CallableConstraint(Constraint):
    """A user constraint from ``fn(q) -> (m,)``, with an optional analytic Jacobian.

    Args:
        fn: v(q) [m].
        n: number of joints; m: number of rows.
        jacobian: optional ``jac(q) -> (m, n)``; default: finite differences (:func:`fd_jacobian`).
        drift: optional ``drift(q, v) -> (m,)``; default: finite differences (:func:`fd_drift`).
        name: description.
    """

    def __init__(
        self,
        fn: Callable[[np.ndarray], np.ndarray],
        n: int,
        m: int,
        *,
        jacobian: Callable[[np.ndarray], np.ndarray] | None = None,
        drift: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
        name: str = "callable",
    ) -> None:
        super().__init__(n, m)
        self._fn = fn
        self._jac = jacobian
        self._drift = drift
        self.name = name

    def value(self, q: np.ndarray) -> np.ndarray:
        """v(q) from the user function, checked to have shape (m,) [m]."""
        val = np.atleast_1d(np.asarray(self._fn(np.asarray(q, float)), float))
        if val.shape != (self.m,):
            raise ConstraintError(f"constraint function returned shape {val.shape}, expected ({self.m},)",
                                  field="constraint")
        return val

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """∂v/∂q: the user Jacobian, or finite differences (:func:`fd_jacobian`)."""
        if self._jac is not None:
            jac = np.asarray(self._jac(np.asarray(q, float)), float).reshape(self.m, self.n)
        else:
            jac = fd_jacobian(self.value, q)
        return jac

    def drift(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """(d/dt ∂v/∂q)·q̇: the user drift, or finite differences (:func:`fd_drift`)."""
        if self._drift is not None:
            return np.asarray(self._drift(np.asarray(q, float), np.asarray(v, float)), float).reshape(self.m)
        return fd_drift(self.value, q, v, self._jac)


def project(
    constraint: Constraint,
    q: np.ndarray,
    *,
    tol: float = 1e-13,
    max_iter: int = 50,
    max_step: float = 0.5,
    field: str = "cycle.points",
) -> np.ndarray:
    r"""The configuration on v(q) = 0 near ``q``, by minimum-norm Gauss–Newton steps.

    Each step solves Δq = −J⁺ v(q) (J = ∂v/∂q), limited to ``max_step`` [rad].

    Raises:
        ConstraintError: when ∂v/∂q loses rank on the way or Newton does not reach
            |v| ≤ ``tol`` [m] within ``max_iter`` steps.
    """
    x = np.array(q, dtype=float)
    res = np.inf
    for _ in range(max_iter):
        val, jac = constraint.value_jacobian(x)
        res = float(np.max(np.abs(val)))
        if res <= tol:
            return x
        sv = np.linalg.svd(jac, compute_uv=False)
        if sv[-1] <= 1e-10 * max(1.0, sv[0]):
            raise ConstraintError(
                f"cannot project onto {constraint.name}: ∂v/∂q is rank-deficient near q = "
                f"{np.round(x, 6).tolist()} (singular values {sv.tolist()})",
                field=field,
            )
        step = -jac.T @ np.linalg.solve(jac @ jac.T, val)
        big = float(np.max(np.abs(step)))
        if big > max_step:
            step *= max_step / big
        x = x + step
    raise ConstraintError(
        f"cannot project q = {np.round(np.asarray(q, float), 6).tolist()} onto {constraint.name}: "
        f"|v| = {res:.3g} after {max_iter} Newton steps (is the surface reachable from there?)",
        field=field,
    )

r"""Tangential reactions r^t of Section 3: joint forces of contact forces tangent to the surface.

r^t does work on the motion along the surface and is not in the span of (∂v/∂q)'. Two are built
in, on a frame constraint, with Φ the unit normals of the surface at p and v_t = (I − Φ'Φ) ṗ the
frame point's sliding velocity [m/s]:

- viscous friction, F_t = −b v_t, b [N s/m];
- Coulomb friction, F_t = −μ |χ| v_t / √(|v_t|² + v_s²), μ [1], χ the normal force [N].

and r^t = J_p' F_t. Coulomb's law is set-valued at v_t = 0 (any force up to μ|χ| while stuck);
the regularisation replaces it by a smooth curve through 0 with the slope μ|χ|/v_s, which is
within 1 % of μ|χ| once |v_t| > 7 v_s. The velocity scale v_s (default 1 mm/s) is chosen small
against the sliding speeds of a cycle (cm/s) and large enough that the step, which takes the
friction at the step's start with the last normal force, stays stable: the implicit loop damping
(dt/ε) dominates its slope μ|χ| dt / v_s on the arms tried.
"""

from __future__ import annotations

import numpy as np

from ..checks import nonnegative_number, positive_number
from .frames import FrameConstraint

__all__ = ["CoulombFriction", "SumOfReactions", "TangentialReaction", "ViscousFriction"]


class TangentialReaction:
    """Base: r^t(q, q̇, χ) [N m]."""

    def torque(self, q: np.ndarray, v: np.ndarray, chi: np.ndarray | None = None) -> np.ndarray:
        """r^t at (q, q̇) [N m], with the normal force χ [N] where the reaction depends on it."""
        raise NotImplementedError

    def _sliding(self, constraint: FrameConstraint, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(J_p, v_t): the frame point's Jacobian and its velocity along the surface [m/s]."""
        p, jp = constraint.position_jacobian(np.asarray(q, float))
        g = constraint.normals(p)
        pdot = jp @ np.asarray(v, float)
        return jp, pdot - g.T @ (g @ pdot)


class ViscousFriction(TangentialReaction):
    """Viscous friction of a frame point sliding on its surface.

    Args:
        constraint: the (true) frame constraint.
        coefficient: b ≥ 0 [N s/m].
    """

    def __init__(self, constraint: FrameConstraint, coefficient: float) -> None:
        self.coefficient = nonnegative_number(coefficient, "constraint.friction", unit="N s/m")
        self.constraint = constraint

    def torque(self, q: np.ndarray, v: np.ndarray, chi: np.ndarray | None = None) -> np.ndarray:
        """r^t = J_p'(−b v_t) at (q, q̇) [N m]."""
        jp, vt = self._sliding(self.constraint, q, v)
        return jp.T @ (-self.coefficient * vt)


class SumOfReactions(TangentialReaction):
    """Several tangential reactions at once (viscous and Coulomb friction on one surface)."""

    def __init__(self, parts: list[TangentialReaction]) -> None:
        self.parts = list(parts)

    def torque(self, q: np.ndarray, v: np.ndarray, chi: np.ndarray | None = None) -> np.ndarray:
        """The sum of the parts' r^t [N m]."""
        return sum(part.torque(q, v, chi) for part in self.parts)


class CoulombFriction(TangentialReaction):
    """Coulomb friction of a frame point sliding on its surface, regularised near rest.

    Args:
        constraint: the (true) frame constraint.
        coefficient: μ ≥ 0 [1].
        velocity_scale: v_s > 0 [m/s] of the regularisation (module docstring).
    """

    def __init__(self, constraint: FrameConstraint, coefficient: float, velocity_scale: float = 1e-3) -> None:
        self.coefficient = nonnegative_number(coefficient, "constraint.coulomb")
        self.velocity_scale = positive_number(velocity_scale, "constraint.coulomb_velocity", unit="m/s")
        self.constraint = constraint

    def force(self, vt: np.ndarray, chi: np.ndarray) -> np.ndarray:
        """F_t = −μ |χ| v_t / √(|v_t|² + v_s²) [N] for the sliding velocity v_t [m/s] and normal force χ [N]."""
        normal = float(np.linalg.norm(np.atleast_1d(chi)))
        return -self.coefficient * normal * vt / np.sqrt(vt @ vt + self.velocity_scale**2)

    def torque(self, q: np.ndarray, v: np.ndarray, chi: np.ndarray | None = None) -> np.ndarray:
        """r^t = J_p' F_t at (q, q̇) with the normal force χ [N] [N m]."""
        if chi is None:
            raise ValueError("Coulomb friction needs the normal force")
        jp, vt = self._sliding(self.constraint, q, v)
        return jp.T @ self.force(vt, chi)

r"""Tangential reactions r^t of Section 3: joint forces of contact forces tangent to the surface.

r^t does work on the motion along the surface and is not in the span of (∂v/∂q)'.
The built-in one is viscous friction of the frame point along a frame constraint:

    F_t = −b (I − Φ'Φ) ṗ,   r^t = J_p' F_t,

with b [N s/m] and Φ the unit normals of the surface at p.
"""

from __future__ import annotations

import numpy as np

from ..checks import nonnegative_number
from .frames import FrameConstraint

__all__ = ["TangentialReaction", "ViscousFriction"]


class TangentialReaction:
    """Base: r^t(q, q̇) [N m]."""

    def torque(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """r^t at (q, q̇) [N m]."""
        raise NotImplementedError


class ViscousFriction(TangentialReaction):
    """Viscous friction of a frame point sliding on its surface.

    Args:
        constraint: the (true) frame constraint.
        coefficient: b ≥ 0 [N s/m].
    """

    def __init__(self, constraint: FrameConstraint, coefficient: float) -> None:
        self.coefficient = nonnegative_number(coefficient, "constraint.friction", unit="N s/m")
        self.constraint = constraint

    def torque(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """r^t = J_p'(−b (I − Φ'Φ) ṗ) at (q, q̇) [N m]."""
        c = self.constraint
        p, jp = c._position_jacobian(np.asarray(q, float))
        g = c._grad(p)
        pdot = jp @ np.asarray(v, float)
        ft = -self.coefficient * (pdot - g.T @ (g @ pdot))
        return jp.T @ ft

r"""Distance to singularity along the slow solution: the manipulability of a frame.

At each sample q of the slow plan the frame Jacobian J(q) (LOCAL_WORLD_ALIGNED) is taken
with its 3 position rows when the arm has fewer than 6 joints, else all 6 rows. With
σ₁ ≥ … ≥ σ_k its k = min(rows, n) largest singular values, the report gives Yoshikawa's
manipulability w = σ₁⋯σ_k (= √det(J Jᵀ) for n ≥ rows) and the inverse condition σ_k/σ₁,
whose smallest value along the cycle measures how close the cycle passes to a singularity
(0 at one). :data:`NEAR_SINGULAR` is the inverse condition below which ``check`` warns.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..robot import Robot
from .plan import SlowPlan

__all__ = ["NEAR_SINGULAR", "Manipulability", "manipulability"]

#: Inverse condition σ_k/σ₁ of the frame Jacobian below which a cycle is near a singularity.
NEAR_SINGULAR = 0.02


@dataclass(frozen=True)
class Manipulability:
    """The frame's manipulability along the slow plan.

    Attributes:
        frame: the frame; rows: 3 (position) or 6 (position and orientation).
        w: (T,) manipulability σ₁⋯σ_k at each sample [m^j, mixed units for 6 rows].
        inverse_condition: (T,) σ_k/σ₁ at each sample [1].
        t: (T,) the sample times in the cycle [s].
    """

    frame: str
    rows: int
    w: np.ndarray
    inverse_condition: np.ndarray
    t: np.ndarray

    @property
    def worst(self) -> int:
        """Index of the sample with the smallest inverse condition."""
        return int(np.argmin(self.inverse_condition))

    @property
    def near_singular(self) -> bool:
        """Whether the cycle passes within :data:`NEAR_SINGULAR` of a singularity."""
        return bool(self.inverse_condition[self.worst] < NEAR_SINGULAR)


def manipulability(plan: SlowPlan, robot: Robot, frame: str) -> Manipulability:
    """The manipulability of ``frame`` at every sample of ``plan``."""
    rows = 3 if robot.nv < 6 else 6
    k = min(rows, robot.nv)
    w, inv = [], []
    for q in plan.q:
        sv = np.linalg.svd(robot.frame_jacobian(q, frame)[:rows], compute_uv=False)[:k]
        w.append(float(np.prod(sv)))
        inv.append(float(sv[-1] / sv[0]) if sv[0] > 0 else 0.0)
    return Manipulability(frame, rows, np.array(w), np.array(inv), plan.t)

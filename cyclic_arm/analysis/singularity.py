r"""Distance to singularity along the slow solution: the manipulability of a frame.

At each sample q of the slow plan the frame Jacobian J(q) (LOCAL_WORLD_ALIGNED) is taken
with its 3 position rows when the arm has fewer than 6 joints, else all 6 rows.

A singularity of the cycle is a rank that the frame's task loses along it, not one the arm
lacks by construction: the tip of a chain of revolute joints about parallel axes moves in a
plane, so its 3 position rows have rank 2 at every configuration, and a frame on a cart-pole's
pivot moves along the rail only (rank 1). So the rank r that the Jacobian rows reach at
generic configurations, the *structural rank*, is measured first: the largest numerical rank
over :data:`GENERIC_SAMPLES` configurations drawn within the joint limits and over the plan's
own samples (the rank of an analytic matrix function is at its largest on an open dense set,
so a few draws find it). With σ₁ ≥ … ≥ σ_r the r largest singular values at a sample, the
report gives the manipulability w = σ₁⋯σ_r (Yoshikawa's √det(J Jᵀ) when r equals the number of
rows) and the inverse condition σ_r/σ₁, whose smallest value along the cycle measures how
close the cycle passes to a singularity (0 at one). :data:`NEAR_SINGULAR` is the inverse
condition below which ``check`` warns.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..robot import Robot
from .plan import SlowPlan

__all__ = ["GENERIC_SAMPLES", "NEAR_SINGULAR", "RANK_TOL", "Manipulability", "manipulability", "structural_rank"]

#: Inverse condition σ_r/σ₁ of the frame Jacobian below which a cycle is near a singularity.
NEAR_SINGULAR = 0.02

#: A singular value counts towards the rank when above RANK_TOL·σ₁ [1]: structural zeros come
#: out of the Jacobian at rounding level (about 1e-16 σ₁), far below it, and a random
#: configuration lands within 1e-8 of a genuine singularity with negligible probability.
RANK_TOL = 1e-8

#: A frame whose largest singular value is at most this does not move with the joints
#: [m/rad, m/m, or 1 for the orientation rows].
_STILL = 1e-12

#: Random configurations within the joint limits over which the structural rank is taken.
GENERIC_SAMPLES = 16


@dataclass(frozen=True)
class Manipulability:
    """The frame's manipulability along the slow plan.

    Attributes:
        frame: the frame; rows: 3 (position) or 6 (position and orientation).
        w: (T,) manipulability σ₁⋯σ_r at each sample [m^r for 3 rows, mixed units for 6];
            0 when the frame does not move (r = 0).
        inverse_condition: (T,) σ_r/σ₁ at each sample [1]; 1 when r = 0 (no rank to lose).
        t: (T,) the sample times in the cycle [s].
        rank: r, the structural rank of the frame's Jacobian rows (:func:`structural_rank`).
    """

    frame: str
    rows: int
    w: np.ndarray
    inverse_condition: np.ndarray
    t: np.ndarray
    rank: int

    @property
    def worst(self) -> int:
        """Index of the sample with the smallest inverse condition."""
        return int(np.argmin(self.inverse_condition))

    @property
    def near_singular(self) -> bool:
        """Whether the cycle passes within :data:`NEAR_SINGULAR` of a loss of the structural rank."""
        return bool(self.inverse_condition[self.worst] < NEAR_SINGULAR)


def _rank(sv: np.ndarray) -> int:
    """Numerical rank of a matrix with singular values ``sv`` (descending)."""
    if sv.size == 0 or sv[0] <= _STILL:
        return 0
    return int(np.count_nonzero(sv > RANK_TOL * sv[0]))


def _generic_configurations(robot: Robot, count: int, seed: int) -> np.ndarray:
    """``count`` configurations drawn uniformly within the joint limits [rad or m].

    A joint without a finite limit (a continuous joint, unwrapped) is drawn in [−π, π].
    """
    lo, hi = np.array(robot.lower, dtype=float), np.array(robot.upper, dtype=float)
    bounded = np.isfinite(lo) & np.isfinite(hi) & (hi >= lo)
    lo, hi = np.where(bounded, lo, -np.pi), np.where(bounded, hi, np.pi)
    return np.random.default_rng(seed).uniform(lo, hi, size=(count, robot.nv))


def structural_rank(robot: Robot, frame: str, rows: int, configurations=(), *, seed: int = 0) -> int:
    """The rank of ``frame``'s Jacobian rows ``[:rows]`` at generic configurations.

    The largest numerical rank (:data:`RANK_TOL`) over :data:`GENERIC_SAMPLES` configurations
    drawn within the joint limits (seeded, so the same every call) and over ``configurations``.

    Args:
        robot: the arm.
        frame: the frame whose Jacobian is taken.
        rows: 3 (position rows) or 6 (position and orientation).
        configurations: further joint configurations to include [rad or m], e.g. the plan's.
        seed: seed of the random draw.

    Returns:
        r, between 0 (the frame does not move) and min(rows, nv).
    """
    best = 0
    qs = [*_generic_configurations(robot, GENERIC_SAMPLES, seed), *np.asarray(configurations, dtype=float)]
    for q in qs:
        best = max(best, _rank(np.linalg.svd(robot.frame_jacobian(q, frame)[:rows], compute_uv=False)))
        if best == min(rows, robot.nv):
            break
    return best


def manipulability(plan: SlowPlan, robot: Robot, frame: str) -> Manipulability:
    """The manipulability of ``frame`` at every sample of ``plan``, against its structural rank.

    Args:
        plan: the slow plan; its joint samples ``plan.q`` [rad or m] at times ``plan.t`` [s].
        robot: the arm.
        frame: the frame whose Jacobian is taken (3 position rows below 6 joints, else 6 rows).

    Returns:
        w, σ_r/σ₁ and the structural rank r; a rank lost only at some samples shows as a small σ_r/σ₁.
    """
    rows = 3 if robot.nv < 6 else 6
    svs = [np.linalg.svd(robot.frame_jacobian(q, frame)[:rows], compute_uv=False) for q in plan.q]
    # the plan's own samples are configurations too: the rank reached there is reached generically
    r = max(structural_rank(robot, frame, rows), max((_rank(sv) for sv in svs), default=0))
    if r == 0:
        n = len(svs)
        return Manipulability(frame, rows, np.zeros(n), np.ones(n), plan.t, 0)
    w = np.array([float(np.prod(sv[:r])) for sv in svs])
    inv = np.array([float(sv[r - 1] / sv[0]) if sv[0] > 0 else 0.0 for sv in svs])
    return Manipulability(frame, rows, w, inv, plan.t, r)

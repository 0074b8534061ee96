"""The update-law contract: how w_{h,k} is chosen from the measured slow states.

A law sees the cycle only through a :class:`Design` (targets z_k^d, L_k, P_k and the
lifted system). The simulator drives it with two calls per interval:

* ``plan(k, z_start)`` at the start of interval k, with the measured state at that
  instant (z_{h,r} for k = 0), returns w for the interval;
* ``observe(k, z_end)`` at its end, with the measured z_{h,k}.

Laws are linear in their internal state, exposed by ``get_state``/``set_state`` so
that the slow closed loop can be assembled generically (:func:`slow_cycle_matrix`).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from ..slow.lifted import LiftedSystem

__all__ = ["Design", "UpdateLaw", "affine_matrix", "slow_cycle_matrix", "slow_radius"]


@dataclass(frozen=True)
class Design:
    """What a law may know: the slow recursion (4) of one cycle.

    Attributes:
        targets: r×N target slow states z_k^d.
        L: r transition matrices L_k (N×N).
        P: r input maps P_k (N×N).
        lifted: the lifted system (Γ, Φ, Ω, F, G).
    """

    targets: np.ndarray
    L: tuple[np.ndarray, ...]
    P: tuple[np.ndarray, ...]
    lifted: LiftedSystem

    @property
    def r(self) -> int:
        """Number of points."""
        return int(self.targets.shape[0])

    @property
    def N(self) -> int:  # noqa: N802
        """Slow-state dimension."""
        return int(self.targets.shape[1])

    def nominal_controls(self) -> np.ndarray:
        """ν⁰: the r×N controls w_k⁰ with z_k^d = L_k z_{k−1}^d + P_k w_k⁰ (z_0^d = z_r^d)."""
        zd = self.targets
        return np.array(
            [np.linalg.solve(self.P[k], zd[k] - self.L[k] @ zd[k - 1]) for k in range(self.r)]
        )


class UpdateLaw(ABC):
    """A discrete update law with an integrator per control channel."""

    #: registry name and one-line description
    name: str = ""
    description: str = ""

    def __init__(self, design: Design) -> None:
        self.design = design

    @abstractmethod
    def reset(self, z0: np.ndarray) -> None:
        """Start from the measured slow state z0 at t = 0 (the robot near z_r^d)."""

    @abstractmethod
    def plan(self, k: int, z_start: np.ndarray) -> np.ndarray:
        """W for interval k (0-based) given the measured state at its start."""

    @abstractmethod
    def observe(self, k: int, z_end: np.ndarray) -> None:
        """Record the measured state z_{h,k} at the end of interval k."""

    def slow_start(self, z: np.ndarray) -> np.ndarray:
        """The slow state an interval really starts from, given the measured ``z``.

        Identity for laws that plan from the measurement. A law that keeps its own copy of
        the inner loop's integrators returns ``z`` with those blocks replaced by the copy:
        on the robot they *are* the inner loop's state, so the slow closed loop
        (:func:`slow_cycle_matrix`) must not treat them as independent.
        """
        return z

    #: whether :meth:`applied` is implemented (a plan guard may then change w)
    accepts_override: bool = False

    def applied(self, k: int, z_start: np.ndarray, w: np.ndarray) -> None:
        """Adopt ``w`` as the control sent on interval k instead of the one :meth:`plan` returned.

        A guard calls it after changing the plan (e.g. scaling the update to respect the
        limits). The law sets its integrators to the values that would have produced ``w``,
        so that what it learns from the next errors refers to what the robot really did.
        """
        raise NotImplementedError(f"law {self.name!r} cannot adopt a changed plan")

    @abstractmethod
    def get_state(self) -> np.ndarray:
        """The law's internal state as one vector."""

    @abstractmethod
    def set_state(self, x: np.ndarray) -> None:
        """Overwrite the internal state with ``x`` (same layout as :meth:`get_state`)."""


def slow_cycle_matrix(law: UpdateLaw) -> np.ndarray:
    """Matrix of one cycle of the slow closed loop, on (law state, z_{h,r}) deviations.

    The law runs against the exact slow recursion (4), each interval starting from
    ``law.slow_start(z)``. The cycle map is affine, so its matrix is recovered column by
    column from unit perturbations around an operating point (exact up to rounding).
    """
    d = law.design
    saved = law.get_state()
    law.reset(d.targets[-1])
    x_law = law.get_state()
    base = np.concatenate([x_law, d.targets[-1]])

    def cycle(x: np.ndarray) -> np.ndarray:
        law.set_state(x[: x_law.size])
        z = x[x_law.size :].copy()
        for k in range(d.r):
            z = law.slow_start(z)
            w = law.plan(k, z)
            z = d.L[k] @ z + d.P[k] @ w
            law.observe(k, z)
        return np.concatenate([law.get_state(), z])

    matrix = affine_matrix(cycle, base)
    law.set_state(saved)
    return matrix


def affine_matrix(fn, base: np.ndarray) -> np.ndarray:
    """The matrix of an affine map ``fn`` from its unit perturbations around ``base`` (exact up to rounding)."""
    f0 = fn(base)
    cols = []
    for i in range(base.size):
        e = np.zeros(base.size)
        e[i] = 1.0
        cols.append(fn(base + e) - f0)
    return np.array(cols).T


def slow_radius(law: UpdateLaw) -> float:
    """Spectral radius of the slow closed loop of ``law`` (< 1: geometrically stable)."""
    return float(np.max(np.abs(np.linalg.eigvals(slow_cycle_matrix(law)))))

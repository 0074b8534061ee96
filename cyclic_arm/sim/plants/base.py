"""The plant contract: a robot that takes joint torques and gives back its state.

A plant never knows which controller drives it. It realises the inner loop's velocity
feedback −D q̇ itself (implicitly, so that the stiff loop D = I/ε is stable at dt = 1e-3 s),
and is advanced one tick at a time by the servo loop (:mod:`cyclic_arm.sim.ticks`).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import ClassVar

import numpy as np

__all__ = ["Plant"]


class Plant(ABC):
    """A simulated arm.

    Attributes:
        name: the engine's name (recorded as ``meta["plant"]``).
        n: joints. q, v: the current joint positions [rad] and velocities [rad/s].
    """

    name: ClassVar[str]
    n: int
    q: np.ndarray
    v: np.ndarray

    @abstractmethod
    def reset(self, q: np.ndarray, v: np.ndarray) -> None:
        """Put the arm at (q [rad], q̇ [rad/s])."""

    @abstractmethod
    def step(self, tau: np.ndarray, dt: float) -> None:
        """Advance by ``dt`` [s] under the joint torque ``tau`` [N m] plus the plant's own −D q̇."""

    @abstractmethod
    def holding_torque(self, q: np.ndarray) -> np.ndarray:
        """c(q, 0) [N m] of the plant's own model: the torque that holds the arm at rest at q."""

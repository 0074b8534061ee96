r"""The inner-loop contract: how the slow input u = λ(t)w becomes joint torques.

Every inner loop here is of the form

    f = −D q̇ + b(t) − K_p ⊙ q̂_s,

with D a diagonal damping [N m s/rad], b(t) a feed-forward computed for a whole
interval at once (the control is open loop within an interval), and an optional
position feedback through a sampled, held sensor reading q̂_s (period ``sample_steps``
simulation steps). The simulator treats −D q̇ implicitly. The loop also owns its
integrators (η for the high-gain loop, r for Section 4's loop) and the measurement
map from the robot's state to the slow state z.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from ..slow.basis import Basis

__all__ = ["InnerLoop"]


class InnerLoop(ABC):
    """Inner (fast) loop closing the robot into the slow model.

    Attributes:
        damping: D, the diagonal velocity gain [N m s/rad], shape (n,).
        position_gain: K_p on the held position sample [N m/rad], shape (n,), or None.
        sample_steps: steps between position samples (0 when there is no sampled loop).
    """

    damping: np.ndarray
    position_gain: np.ndarray | None = None
    sample_steps: int = 0

    @abstractmethod
    def reset(self, q0: np.ndarray, v0: np.ndarray, f_hold: np.ndarray) -> None:
        """Initialise the integrators so the loop delivers ``f_hold`` [N m] at (q0, v0), t = 0.

        With ``f_hold = c(q0, 0) + d(0)`` a robot at rest starts in equilibrium.
        """

    @abstractmethod
    def feedforward(self, basis: Basis, delta: float, w: np.ndarray, t: np.ndarray) -> np.ndarray:
        """B at the step times ``t`` ∈ (0, δ] [s] for u = λ(t)w; advances the integrators to δ.

        Returns:
            Array (len(t), n) [N m].
        """

    def sample(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Sensor reading q̂_s taken at time t [s] (default: exact position)."""
        return q

    @abstractmethod
    def measure(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """Slow state z at an interval end from position, velocity and acceleration."""

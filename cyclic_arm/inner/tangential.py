r"""Law (10) with a feed-forward of the measured tangential reaction, for surfaces with friction.

    f = −(1/ε) [ S̃ (ζ̇ − u_ζ) + J̃'(χ − u_χ) ] − k r̂^t,   r̂^t_n = r^t_{n−1},   0 ≤ k ≤ 1,

with r̂^t the joint torque of the tangential contact force (friction) read by a force/torque
sensor at the tool, one tick late as the normal force χ is on a real arm, and k the
feed-forward gain [1]. Law (10) alone treats friction as a disturbance of the slow system;
near the cycle's points, where the plan has ζ̇ = 0, Coulomb friction switches with the sign
of the sliding velocity, and the update law's iteration stops converging once the errors
leave a small neighbourhood of its (stable) fixed point (docs/servo.md, "Coulomb friction on
a surface"). The feed-forward takes most of the friction out of what the slow level sees.
With k = 1 the one-tick delay leaves only the increment r^t_n − r^t_{n−1} in the loop, and on
the wall cycle at dt = 1 ms that makes the fixed point unstable (spectral radius 9.4 of the
cycle map); k = 0.5 converges at μ = 0.3, 0.5 and 1 (measured in docs/servo.md, "Coulomb friction on a surface").

:class:`FedForwardReaction` is the net tangential torque our plant's step sees: the surface's
reaction plus the motor's feed-forward. It keeps the feed-forward it applied on each step, so
that the whole-run loop can add it to the recorded motor torque. On an engine (MuJoCo, Drake,
hardware) the servo subtracts k r̂^t from its torque itself
(:class:`~cyclic_arm.sim.servo_hybrid.HybridServo`), r̂^t the engine's reading after the last
step (:meth:`~cyclic_arm.sim.plants.base.Engine.tangential`): the same k, the same one-step delay.
"""

from __future__ import annotations

import numpy as np

from ..checks import number
from ..constraint.reaction import TangentialReaction
from ..errors import ConfigError

__all__ = ["FedForwardReaction", "check_feedforward_gain"]

FIELD = "controller.tangential_feedforward"


def check_feedforward_gain(k: object, field: str = FIELD) -> float:
    """The feed-forward gain k ∈ [0, 1] [1], checked (a larger k over-compensates the friction)."""
    value = number(k, field)
    if not 0.0 <= value <= 1.0:
        raise ConfigError(
            f"must be in [0, 1] (the share of the measured tangential reaction fed forward), got {value}", field=field
        )
    return value


class FedForwardReaction(TangentialReaction):
    r"""r^t_n − k r^t_{n−1}: a surface reaction and law (10)'s feed-forward of it, read one step late.

    Called once per step (as the step loops do), at the step's start.

    Args:
        reaction: the surface's tangential reaction r^t (e.g. Coulomb friction).
        gain: k ∈ [0, 1].
        n: joints.

    Attributes:
        applied: the feed-forward −k r̂^t of each step since :meth:`begin` [N m], (steps, n).
    """

    def __init__(self, reaction: TangentialReaction, gain: float, n: int) -> None:
        if not isinstance(reaction, TangentialReaction):
            raise ConfigError(f"must be a TangentialReaction, got {type(reaction).__name__}", field="tangential")
        self.reaction, self.gain, self.n = reaction, check_feedforward_gain(gain), int(n)
        self.last = np.zeros(self.n)  # r^t of the previous step: at rest on the surface nothing has rubbed yet
        self.applied = np.zeros((0, self.n))
        self._count = 0

    def begin(self, steps: int) -> None:
        """Start logging the feed-forward of the next ``steps`` steps."""
        self.applied = np.zeros((int(steps), self.n))
        self._count = 0

    def torque(self, q: np.ndarray, v: np.ndarray, chi: np.ndarray | None = None) -> np.ndarray:
        """The net tangential torque on the arm, r^t(q, q̇, χ) − k r^t_{n−1} [N m]."""
        rt = self.reaction.torque(q, v, chi)
        ff = -self.gain * self.last
        if self._count < self.applied.shape[0]:
            self.applied[self._count] = ff
        self._count += 1
        self.last = np.array(rt, float)
        return rt + ff

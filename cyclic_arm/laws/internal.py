r"""Law (5) planned from the inner loop's own integrator states (model-free, beyond the paper).

Law (5) plans each interval from the *measured* start state,
w = P_k⁻¹(α_k − L_k z_start). On the real robot (ε ≠ 0) the measured velocity and
acceleration are not the state the next interval evolves from: the high-gain loop
f = −(q̇ − η)/ε makes q̇ follow its integrator η, so the slow motion continues from
(q, η, η̇), while the measured q̇ = η − ε f and q̈ = η̇ − ε ḟ differ from it by O(ε)
terms that carry the torque, hence B⁻¹ d and the jerk u(δ⁻) of the previous interval.
Fed through P_k⁻¹ (‖P_k⁻¹‖ ≈ 2e3 for poly3 at δ = 1 s), that O(ε) error is what slows
law (5) down as ε grows and makes it diverge near ε = 5e-3.

This law keeps law (5)'s integrator per channel,

    α_{h+1,k} = α_{h,k} + E_k (z_k^d − z_{h,k}),    (measured z_{h,k}, all blocks)

but plans from a start state that takes the measured blocks named in ``measured``
(default: position only) and the other blocks from ŷ, the slow model run in open loop
on the law's own controls:

    z̃ = M z_start + (I − M) ŷ,   w = P_k⁻¹(α_k − L_k z̃),   ŷ ← L_k z̃ + P_k w.

For Section 2's triple integrator, ŷ's velocity and acceleration blocks are exactly the
high-gain loop's η − ε f(0) and η̇ (both integrate u = λ w the same way from rest), so
the law plans from the inner loop's true slow state without knowing the robot: it needs
no robot parameter, only the slow model.

The default E = I is deadbeat on the slow model. On the slow model the mismatch
z − ŷ in the unmeasured blocks is not corrected (it is a marginal mode, shifted by L_k
each interval), but it only adds a constant to the end states that the integrator
absorbs; on the robot it stays O(ε), because q̇ is held near η by the fast loop.
Assumption: the inner loop realises the slow model's integrator chain exactly, as
:class:`~cyclic_arm.inner.HighGainLoop` does.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..errors import ConfigError
from .base import Design
from .paper import PaperUpdateLaw

__all__ = ["InternalStateLaw", "block_mask"]

#: Block names of Section 2's triple integrator, in state order.
TRIPLE_BLOCKS = ("position", "velocity", "acceleration")


def block_mask(measured: Sequence[str], blocks: Sequence[str], N: int) -> np.ndarray:
    """0/1 mask (N,) selecting the state blocks named in ``measured``.

    Raises:
        ConfigError: an unknown block name, or one that is not a string.
    """
    n = N // len(blocks)
    mask = np.zeros(N)
    for name in measured:
        if not isinstance(name, str) or name not in blocks:
            raise ConfigError(
                f"unknown state block {name!r}; valid: {', '.join(blocks)}", field="controller.options.measured"
            )
        i = list(blocks).index(name)
        mask[i * n : (i + 1) * n] = 1.0
    return mask


class InternalStateLaw(PaperUpdateLaw):
    """Law (5) with E = I (default) planned from [measured q; model q̇, q̈]; no robot model.

    Args:
        design: the slow recursion (4).
        gain: E_k as for law (5) (scalar, matrix or r matrices); default 1 (deadbeat).
        measured: names of the state blocks taken from the measurement at an interval
            start; the others come from the open-loop slow model ŷ. Default position.
        blocks: names of the slow model's state blocks (default: the triple integrator's).
    """

    name = "internal-state"
    description = "law (5), E = I, planned from measured q and the inner loop's own integrator states (model-free)"
    #: These laws take their gain from ``[controller.options]`` (they ignore ``[controller] gain``).
    gain_field = "controller.options.gain"

    def __init__(
        self,
        design: Design,
        *,
        gain: float | np.ndarray = 1.0,
        measured: Sequence[str] = ("position",),
        blocks: Sequence[str] = TRIPLE_BLOCKS,
    ) -> None:
        if isinstance(measured, str):
            measured = (measured,)
        if not isinstance(measured, (list, tuple)):
            raise ConfigError(
                f"must be a list of state block names ({', '.join(blocks)}), got {measured!r}",
                field="controller.options.measured",
            )
        if design.N % len(blocks):
            raise ConfigError(
                f"state of size {design.N} does not split into blocks {tuple(blocks)}", field="controller"
            )
        super().__init__(design, gain=gain)
        self.measured = tuple(measured)
        self.mask = block_mask(self.measured, tuple(blocks), design.N)
        self.y = design.targets[-1].copy()
        self._before = self.y

    def reset(self, z0: np.ndarray) -> None:
        """α = z^d (first cycle = slow plan) and ŷ = z0 (the robot at rest, η̇ = 0)."""
        super().reset(z0)
        self.y = np.array(z0, float)

    def slow_start(self, z: np.ndarray) -> np.ndarray:
        """M z + (I − M) ŷ: the unmeasured blocks are the inner loop's integrators, i.e. ŷ."""
        return self.mask * z + (1.0 - self.mask) * self.y

    def _maps(self, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(L, P, P⁻¹) the plan of interval k uses (the slow model's)."""
        return self.design.L[k], self.design.P[k], self._pinv[k]

    def plan(self, k: int, z_start: np.ndarray) -> np.ndarray:
        """Plan w = P_k⁻¹(α_k − L_k z̃) with z̃ = M z_start + (I − M) ŷ; advances ŷ."""
        d = self.design
        lk, _, pinv = self._maps(k)
        zt = self.mask * z_start + (1.0 - self.mask) * self.y
        w = pinv @ (self.alpha[k] - lk @ zt)
        self._before = zt
        self.y = d.L[k] @ zt + d.P[k] @ w
        return w

    def applied(self, k: int, z_start: np.ndarray, w: np.ndarray) -> None:
        """α_k = P_k w + L_k z̃ and ŷ advanced on ``w`` instead of the planned control."""
        d = self.design
        lk, pk, _ = self._maps(k)
        zt = self._before
        self.alpha[k] = pk @ w + lk @ zt
        self.y = d.L[k] @ zt + d.P[k] @ w

    def get_state(self) -> np.ndarray:
        """[α (r·N); ŷ (N)]."""
        return np.concatenate([self.alpha.ravel(), self.y])

    def set_state(self, x: np.ndarray) -> None:
        """Inverse of :meth:`get_state`."""
        x = np.asarray(x, float)
        m = self.alpha.size
        self.alpha = x[:m].reshape(self.alpha.shape).copy()
        self.y = x[m:].copy()

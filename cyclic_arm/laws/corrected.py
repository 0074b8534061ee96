r"""The internal-state law on ε-corrected maps L̃_k, P̃_k (the model-based route: needs the robot).

Same integrator and start state as :class:`~cyclic_arm.laws.internal.InternalStateLaw`,

    z̃ = M z_start + (I − M) ŷ,   w = P̃_k⁻¹(α_k − L̃_k z̃),   α_{h+1,k} = α_{h,k} + E_k (z_k^d − z_{h,k}),

but with the maps of the recursion replaced by L̃_k = L_k + ε L_k^{(1)} and
P̃_k = P_k + ε P_k^{(1)} (or their Padé form): the first-order term in ε of the map Λ (Section 2: "This map
can be developed in a power series of ε"), linearised along the slow solution. The law
only receives the matrices; they are computed from the robot by
:func:`cyclic_arm.design.epsilon.corrected_maps` (the scenario runner does this when
``law = "eps-corrected"``). ŷ still follows the uncorrected slow model: it reproduces the
inner loop's integrators, which are exact.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..errors import ConfigError
from ..slow.model import check_invertible
from .base import Design
from .internal import TRIPLE_BLOCKS, InternalStateLaw

__all__ = ["EpsilonCorrectedLaw"]


def _maps(mats: Sequence[np.ndarray] | None, design: Design, name: str) -> list[np.ndarray]:
    if mats is None:
        raise ConfigError(
            f"eps-corrected needs the option {name!r}: compute it with "
            "cyclic_arm.design.epsilon.corrected_maps(robot, cycle, eps) (run_scenario does this)",
            field=f"controller.options.{name}",
        )
    arr = np.asarray(mats, dtype=float)
    if arr.shape != (design.r, design.N, design.N) or not np.all(np.isfinite(arr)):
        raise ConfigError(
            f"must be {design.r} finite {design.N}x{design.N} matrices, got shape {arr.shape}",
            field=f"controller.options.{name}",
        )
    return list(arr)


class EpsilonCorrectedLaw(InternalStateLaw):
    """Internal-state law on first-order ε-corrected maps (model-based).

    Args:
        design: the slow recursion (4) (its L_k, P_k drive ŷ).
        L: r corrected transition maps L̃_k (N×N).
        P: r corrected input maps P̃_k (N×N), invertible.
        gain, measured, blocks: as for :class:`InternalStateLaw`.
    """

    name = "eps-corrected"
    description = "internal-state law on maps corrected to first order in ε from the robot model (model-based)"

    def __init__(
        self,
        design: Design,
        *,
        L: Sequence[np.ndarray] | None = None,
        P: Sequence[np.ndarray] | None = None,
        gain: float | np.ndarray = 1.0,
        measured: Sequence[str] = ("position",),
        blocks: Sequence[str] = TRIPLE_BLOCKS,
    ) -> None:
        super().__init__(design, gain=gain, measured=measured, blocks=blocks)
        self.L_corr = _maps(L, design, "L")
        self.P_corr = _maps(P, design, "P")
        for p in self.P_corr:
            check_invertible(p, float("nan"))
        self._pinv_corr = [np.linalg.inv(p) for p in self.P_corr]

    def _maps(self, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(L̃, P̃, P̃⁻¹): plans use the corrected maps; ŷ advances on the uncorrected slow model."""
        return self.L_corr[k], self.P_corr[k], self._pinv_corr[k]

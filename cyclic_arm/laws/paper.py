r"""Law (5) of the paper: an integrator α_k per point, fed by the error at that point.

    w_{h+1,k} = P_k⁻¹ (α_{h+1,k} − L_k z_{h+1,k−1}),
    α_{h+1,k} = α_{h,k} + E_k (z_k^d − z_{h,k}),   ρ(I − E_k) < 1,

with z_{h+1,0} = z_{h,r}. Our choices where the paper is silent: α_{1,k} = z_k^d (the
first cycle is the slow-model plan), and the update of α_k is applied as soon as
z_{h,k} is measured. ``use_start_state=False`` sets L_1 = 0 in (5a), as in Section 4.
On the exact slow model, z_{h+1,k} = α_{h+1,k}, so the error obeys e_{h+1,k} = (I−E_k) e_{h,k}.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..errors import ConfigError, GainError
from .base import Design, UpdateLaw

__all__ = ["PaperUpdateLaw", "gain_matrices"]


def gain_matrices(
    gain: float | np.ndarray | Sequence[np.ndarray], r: int, n_state: int, *, field: str = "controller.gain"
) -> list[np.ndarray]:
    """E_1…E_r from a scalar, one N×N matrix, or r matrices; checks ρ(I − E_k) < 1.

    Args:
        gain: the gain.
        r: points per cycle.
        n_state: size N of the slow state.
        field: the setting the gain came from, named in the errors.

    Raises:
        GainError: not numbers, wrong shape, non-finite entries, or ρ(I − E_k) ≥ 1 for some k.
    """
    if isinstance(gain, (bool, np.bool_, str, bytes)):  # numpy would read True as 1 and "0.5" as 0.5
        raise GainError(
            f"gain must be a number or matrices of numbers, got {type(gain).__name__} {gain!r}", field=field
        )
    try:
        g = np.asarray(gain, dtype=float)
    except (TypeError, ValueError):
        raise GainError(f"gain must be a number or matrices of numbers, got {gain!r}", field=field) from None
    if g.ndim == 0:
        mats = [float(g) * np.eye(n_state)] * r
    elif g.ndim == 2 and g.shape == (n_state, n_state):
        mats = [g] * r
    elif g.ndim == 3 and g.shape == (r, n_state, n_state):
        mats = list(g)
    else:
        raise GainError(
            f"gain must be a scalar, an {n_state}x{n_state} matrix or {r} such matrices; got shape {g.shape}",
            field=field,
        )
    for k, e in enumerate(mats):
        if not np.all(np.isfinite(e)):
            raise GainError("gain contains NaN or inf", field=field)
        rho = float(np.max(np.abs(np.linalg.eigvals(np.eye(n_state) - e))))
        if rho >= 1.0:
            raise GainError(
                f"E_{k + 1} gives spectral radius ρ(I − E) = {rho:.4g} ≥ 1; law (5) needs ρ < 1 "
                "(for E = gain·I: 0 < gain < 2)",
                field=field,
            )
    return mats


class PaperUpdateLaw(UpdateLaw):
    """Law (5) with gains E_k; optional L_1 = 0 in (5a)."""

    name = "paper"
    description = "law (5): one integrator per point, w = P⁻¹(α − L z_start), α += E (z^d − z)"
    #: Where a scenario sets this law's gain (named in the errors).
    gain_field = "controller.gain"

    def __init__(self, design: Design, *, gain: float | np.ndarray = 0.5, use_start_state: bool = True) -> None:
        super().__init__(design)
        self.E = gain_matrices(gain, design.r, design.N, field=self.gain_field)
        if not isinstance(use_start_state, (bool, np.bool_)):  # bool("no") is True: refuse, do not guess
            raise ConfigError(
                f"must be true or false, got {use_start_state!r}", field="controller.options.use_start_state"
            )
        self.use_start_state = bool(use_start_state)
        self._pinv = [np.linalg.inv(p) for p in design.P]
        self.alpha = design.targets.copy()

    def reset(self, z0: np.ndarray) -> None:
        """α_{1,k} = z_k^d."""
        self.alpha = self.design.targets.copy()

    def plan(self, k: int, z_start: np.ndarray) -> np.ndarray:
        """w = P_k⁻¹(α_k − L_k z_start) (5)."""
        if k == 0 and not self.use_start_state:
            return self._pinv[0] @ self.alpha[0]
        return self._pinv[k] @ (self.alpha[k] - self.design.L[k] @ z_start)

    def observe(self, k: int, z_end: np.ndarray) -> None:
        """α_k += E_k (z_k^d − z_{h,k}) (5)."""
        self.alpha[k] = self.alpha[k] + self.E[k] @ (self.design.targets[k] - z_end)

    accepts_override = True

    def applied(self, k: int, z_start: np.ndarray, w: np.ndarray) -> None:
        """α_k = P_k w + L_k z_start, the integrator value for which (5a/5b) plans ``w``."""
        free = k == 0 and not self.use_start_state
        self.alpha[k] = self.design.P[k] @ w + (0.0 if free else self.design.L[k] @ z_start)

    def get_state(self) -> np.ndarray:
        """The integrators α (r·N)."""
        return self.alpha.ravel().copy()

    def set_state(self, x: np.ndarray) -> None:
        """Set the integrators α."""
        self.alpha = np.asarray(x, float).reshape(self.alpha.shape).copy()

r"""The slow model's response on one interval to the input u = λ(t) w (pure linear algebra)."""

from __future__ import annotations

import numpy as np

from .basis import Basis, expm_grid, gauss_nodes

__all__ = ["slow_states"]


def slow_states(A: np.ndarray, V: np.ndarray, basis: Basis, delta: float, z0: np.ndarray, w: np.ndarray,
                t: np.ndarray) -> np.ndarray:
    r"""y(t) = e^{At} z0 + ∫₀ᵗ e^{A(t−s)} V λ(s) ds w at times ``t`` [s]: array (T, N).

    The integral uses composite Gauss–Legendre quadrature on [0, t] (exact for a
    polynomial λ and a nilpotent A).
    """
    t = np.asarray(t, float)
    x, wq = gauss_nodes(0.0, 1.0, basis.panels)
    s = (t[:, None] * x[None, :]).ravel()
    lam_w = basis.evaluate(s, delta) @ w  # (T·Q, m)
    kern = expm_grid(A, (t[:, None] * (1.0 - x[None, :])).ravel()) @ V  # (T·Q, N, m)
    forced = np.einsum("pnm,pm->pn", kern, lam_w).reshape(t.size, x.size, -1)
    forced = np.einsum("tqn,q,t->tn", forced, wq, t)
    return np.einsum("tij,j->ti", expm_grid(A, t), z0) + forced

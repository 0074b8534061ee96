r"""The slow model's response on one interval to the input u = λ(t) w (pure linear algebra)."""

from __future__ import annotations

import numpy as np

from .basis import Basis, gauss_nodes
from .expm import expm_apply, expm_grid

__all__ = ["input_along", "slow_states"]

#: Bytes formed at once of the per-point matrices: λ(s) (m×p) at the quadrature points and e^{At}
#: (N×N) at the samples are taken in chunks of points, so that a 100-joint model's 6 416 points need
#: a few MB at a time instead of 1.6 GB. Each point's numbers are computed as without chunks.
_CHUNK_BYTES = 4 * 1024**2


def _chunks(size: int, per_point: int) -> list[slice]:
    """Slices of ``size`` points, each of at most :data:`_CHUNK_BYTES` of ``per_point`` floats a point."""
    step = max(1, _CHUNK_BYTES // (8 * max(per_point, 1)))
    return [slice(i, i + step) for i in range(0, size, step)]


def input_along(basis: Basis, delta: float, s: np.ndarray, w: np.ndarray) -> np.ndarray:
    """u(s) = λ(s) w at times ``s`` [s]: array (len(s), m), λ formed a chunk of times at a time."""
    s = np.asarray(s, float)
    parts = [basis.evaluate(s[c], delta) @ w for c in _chunks(s.size, basis.m * basis.size)]
    return np.concatenate(parts) if parts else np.zeros((0, basis.m))


def slow_states(A: np.ndarray, V: np.ndarray, basis: Basis, delta: float, z0: np.ndarray, w: np.ndarray,
                t: np.ndarray) -> np.ndarray:
    r"""y(t) = e^{At} z0 + ∫₀ᵗ e^{A(t−s)} V λ(s) ds w at times ``t`` [s]: array (T, N).

    The integral uses composite Gauss–Legendre quadrature on [0, t] (exact for a
    polynomial λ and a nilpotent A). Its integrand e^{A(t−s)} (V λ(s) w) is one vector per
    quadrature point, formed without the N×N matrices e^{A(t−s)}.
    """
    t = np.asarray(t, float)
    z0 = np.asarray(z0, float)
    x, wq = gauss_nodes(0.0, 1.0, basis.panels)
    s = (t[:, None] * x[None, :]).ravel()
    lam_w = input_along(basis, delta, s, w)  # (T·Q, m)
    forced = expm_apply(A, (t[:, None] * (1.0 - x[None, :])).ravel(), lam_w @ np.asarray(V, float).T)
    forced = np.einsum("tqn,q,t->tn", forced.reshape(t.size, x.size, -1), wq, t)
    nz = z0.size
    parts = [np.einsum("tij,j->ti", expm_grid(A, t[c]), z0) for c in _chunks(t.size, nz * nz)]
    free = np.concatenate(parts) if parts else np.zeros((0, nz))
    return free + forced

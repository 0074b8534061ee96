r"""e^{As} on a grid of s, applied to what it multiplies, without forming more than needed.

A slow model whose A is nilpotent (a chain of integrators: Section 2's triple integrator has
A³ = 0) has the terminating series e^{As} = Σ_{j<k} A^j s^j / j!, with k the index of the first
zero power. Stopping there costs k − 1 products of N×N matrices, not N, and k terms per grid
point, not N. Applying the series to an N×m matrix X or to one vector per point, as the callers
need, costs N·m or N per term and point, instead of forming the (S, N, N) stack first: for
tiago_dual (N = 303) on check's 6 416 quadrature points that stack alone is 4.7 GB.

Every coefficient s^j / j! and every product is the one the full series computes; the
terms dropped are exact zeros, so the results are the same floating-point numbers. Any other
A falls back to :func:`scipy.linalg.expm` per point.
"""

from __future__ import annotations

from math import factorial

import numpy as np

__all__ = ["expm_apply", "expm_grid", "expm_grid_times", "nilpotent_powers"]


def nilpotent_powers(A: np.ndarray) -> list[np.ndarray] | None:
    """[I, A, …, A^{k−1}] up to the first power A^k that is exactly zero; None if there is none by A^N.

    A nilpotent N×N matrix has A^N = 0, so k ≤ N; an exactly zero power stays zero, so stopping at
    the first one loses nothing. Costs k − 1 matrix products (N for a matrix that is not nilpotent).
    """
    A = np.asarray(A, float)
    nz = A.shape[0]
    powers = [np.eye(nz)]
    for _ in range(nz):
        nxt = powers[-1] @ A
        if not np.any(nxt):
            return powers
        powers.append(nxt)
    return None


def _coefficients(s: np.ndarray, j: int) -> np.ndarray:
    """s^j / j! at every grid point (the full series' coefficient, computed the same way)."""
    return s**j / factorial(j)


def expm_grid(A: np.ndarray, s: np.ndarray) -> np.ndarray:
    """e^{A s} for each s in ``s`` [s]: array (len(s), N, N).

    Prefer :func:`expm_grid_times` or :func:`expm_apply` when the result is multiplied by
    something: they never form this (len(s), N, N) stack.
    """
    A = np.asarray(A, float)
    s = np.atleast_1d(np.asarray(s, float))
    powers = nilpotent_powers(A)
    if powers is None:
        from scipy.linalg import expm

        return np.array([expm(A * x) for x in s])
    out = np.zeros((s.size, A.shape[0], A.shape[0]))
    for j, pw in enumerate(powers):
        out += _coefficients(s, j)[:, None, None] * pw[None]
    return out


def expm_grid_times(A: np.ndarray, s: np.ndarray, X: np.ndarray) -> np.ndarray:
    """e^{A s} X for each s in ``s`` [s], with X an N×m matrix: array (len(s), N, m)."""
    A, X = np.asarray(A, float), np.asarray(X, float)
    s = np.atleast_1d(np.asarray(s, float))
    powers = nilpotent_powers(A)
    if powers is None:
        return expm_grid(A, s) @ X
    out = np.zeros((s.size, A.shape[0], X.shape[1]))
    for j, pw in enumerate(powers):
        out += _coefficients(s, j)[:, None, None] * (pw @ X)[None]
    return out


def expm_apply(A: np.ndarray, s: np.ndarray, x: np.ndarray) -> np.ndarray:
    """e^{A s_i} x_i for each grid point i, one vector x_i ∈ ℝ^N per point: array (len(s), N)."""
    A, x = np.asarray(A, float), np.asarray(x, float)
    s = np.atleast_1d(np.asarray(s, float))
    powers = nilpotent_powers(A)
    if powers is None:
        return np.einsum("pij,pj->pi", expm_grid(A, s), x)
    out = np.zeros((s.size, A.shape[0]))
    for j, pw in enumerate(powers):
        out += _coefficients(s, j)[:, None] * (x @ pw.T)
    return out

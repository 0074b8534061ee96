r"""The spectral radius ρ(A) = max |λ_i(A)| of a square matrix, without all its eigenvalues when it is large.

A dense eigendecomposition costs O(d³) for a d×d matrix: on a 48-joint arm the first-order
cycle matrix is 864×864 and its ``eigvals`` takes about 0.15 s, once per ε of a scan.
ARPACK's implicitly restarted Arnoldi iteration (``scipy.sparse.linalg.eigs`` with
``which="LM"``) finds the eigenvalue of largest modulus from a few dozen products A v,
O(d²) each: on the cycle matrices of the bundled and example-robot-data arms it converged
in 40–80 products to within a few units of 1e-15 of the dense value.

The iteration starts from a fixed vector, so the result does not change from run to run.
Below :data:`KRYLOV_FROM` rows the dense path is both cheaper and exact to rounding, and
it is the fallback whenever ARPACK does not converge.
"""

from __future__ import annotations

import numpy as np

__all__ = ["KRYLOV_FROM", "dense_radius", "spectral_radius"]

#: From this many rows on, ρ comes from ARPACK (below, from all eigenvalues).
KRYLOV_FROM = 200
#: Arnoldi vectors kept between restarts (ARPACK's ``ncv``).
_NCV = 20
#: Restarts before ARPACK gives up and the dense path takes over.
_MAXITER = 300


def dense_radius(a: np.ndarray) -> float:
    """ρ(a) from all its eigenvalues (LAPACK ``geev``)."""
    return float(np.max(np.abs(np.linalg.eigvals(a)))) if a.size else 0.0


def spectral_radius(a: np.ndarray, *, krylov_from: int = KRYLOV_FROM) -> float:
    """ρ(a) = max |λ_i(a)| of the square matrix ``a``.

    Args:
        a: a real d×d matrix.
        krylov_from: from this d on, ARPACK finds the largest-modulus eigenvalue alone;
            below it (and when ARPACK does not converge) all eigenvalues are computed.
    """
    a = np.asarray(a, dtype=float)
    d = a.shape[0]
    # ARPACK needs room for its basis (ncv < d) and gets nothing to iterate on from a zero matrix
    if d < max(int(krylov_from), _NCV + 2) or not np.any(a):
        return dense_radius(a)
    # imported here: about 70 ms that a small arm's command never needs
    from scipy.sparse.linalg import ArpackError, ArpackNoConvergence, eigs

    # a fixed start, not ARPACK's random one: the same matrix gives the same digits every run
    v0 = np.random.default_rng(0).standard_normal(d)
    try:
        vals = eigs(a, k=1, which="LM", v0=v0, ncv=_NCV, maxiter=_MAXITER, tol=0.0, return_eigenvectors=False)
    except (ArpackNoConvergence, ArpackError):
        return dense_radius(a)
    return float(np.max(np.abs(vals)))

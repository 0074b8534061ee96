r"""The decomposition of Section 3: M, N, R, G and the well-posedness of (ζ̈, χ).

With S = ∂s/∂ζ and J = ∂v/∂q at a point of the surface,

    M = S'BS,  N = JBS,  R = JJ',  G = [S'; J],

and the constrained dynamics (7), B S ζ̈ + γ = f + J'χ + r^t, are equivalent to

    [[M, 0], [N, −R]] [ζ̈; χ] = G (f + r^t − γ).

(The paper prints +R; with r^n = +J'χ on the right of (7), moving J'χ to the left
gives −R. Either sign gives an invertible block matrix.) The matrix G' = [S, J'] is
the one law (10) needs of full rank.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ConstraintError

__all__ = ["G_COND_LIMIT", "Decomposition", "check_G", "decompose"]

#: Largest accepted condition number of G (and of M, R).
G_COND_LIMIT = 1e10


def check_G(S: np.ndarray, J: np.ndarray, *, what: str = "G", field: str = "constraint") -> float:  # noqa: N802
    """Condition number of G = [S'; J]; raises ConstraintError when it is not full rank."""
    n = S.shape[0]
    if S.shape[1] + J.shape[0] != n or J.shape[1] != n:
        raise ConstraintError(f"{what} = [S'; J] must be square: S is {S.shape}, J is {J.shape}", field=field)
    g = np.vstack([S.T, J])
    cond = float(np.linalg.cond(g)) if np.all(np.isfinite(g)) else np.inf
    if not np.isfinite(cond) or cond > G_COND_LIMIT:
        rank = int(np.linalg.matrix_rank(g)) if np.all(np.isfinite(g)) else 0
        raise ConstraintError(
            f"{what} = [∂s/∂ζ'; ∂v/∂q] is rank-deficient (rank {rank} < {n}, condition number {cond:.3g}); "
            "the surface model must have a full-rank ∂v/∂q at the cycle points (a surface the frame "
            "cannot move across, e.g. a plane whose normal is the joint axes of a planar arm, is refused)",
            field=field,
        )
    return cond


@dataclass(frozen=True)
class Decomposition:
    """M ((n−m)²), N (m×(n−m)), R (m×m), G (n×n) of Section 3 at one configuration."""

    M: np.ndarray
    N: np.ndarray
    R: np.ndarray
    G: np.ndarray

    def solve(self, rhs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        r"""(ζ̈, χ) from G (f + r^t − γ) = ``rhs`` (n,) [N m]: block forward substitution."""
        p = self.M.shape[0]
        zdd = np.linalg.solve(self.M, rhs[:p])
        chi = np.linalg.solve(self.R, self.N @ zdd - rhs[p:])
        return zdd, chi

    def accelerations(self, f: np.ndarray, gamma: np.ndarray,
                      rt: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        r"""(ζ̈ [rad/s²], χ [N]) for motor torque f, γ = c + d + B w and tangential reaction r^t [N m]."""
        rhs = np.asarray(f, float) - np.asarray(gamma, float)
        if rt is not None:
            rhs = rhs + np.asarray(rt, float)
        return self.solve(self.G @ rhs)


def decompose(B: np.ndarray, S: np.ndarray, J: np.ndarray) -> Decomposition:
    """M, N, R, G at one point, with full-rank checks.

    Args:
        B: inertia matrix (n×n) [kg m²].
        S: ∂s/∂ζ (n×(n−m)).
        J: ∂v/∂q (m×n) [m/rad].

    Raises:
        ConstraintError: when G is rank-deficient or M, R are not positive definite.
    """
    check_G(S, J)
    m_mat = S.T @ B @ S
    r_mat = J @ J.T
    for name, mat in (("M = S'BS", m_mat), ("R = JJ'", r_mat)):
        eig = np.linalg.eigvalsh(0.5 * (mat + mat.T))
        if eig[0] <= eig[-1] / G_COND_LIMIT:
            raise ConstraintError(f"{name} is not positive definite (eigenvalues {eig.tolist()})", field="constraint")
    return Decomposition(m_mat, J @ B @ S, r_mat, np.vstack([S.T, J]))

r"""The time-invariant (lifted) reformulation of the periodic recursion (4).

With φ_h = [z_{h,1}; …; z_{h,r}] and ν_h = [w_{h,1}; …; w_{h,r}],

    Γ φ_{h+1} = Φ φ_h + Ω ν_{h+1},

where Γ has I on the diagonal and −L_k on the sub-diagonal (block row k, column k−1;
the paper prints the third row as ``0 −L_3 0``, a typo: the diagonal block is I, as
the recursion (4) it restates requires), Φ has L_1 in its top-right block, and
Ω = diag(P_1, …, P_r). Solving for φ_{h+1} gives φ_{h+1} = F φ_h + G ν_{h+1} with
F = Γ⁻¹Φ, G = Γ⁻¹Ω.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.linalg import block_diag, solve_triangular

__all__ = ["LiftedSystem", "lift"]


@dataclass(frozen=True)
class LiftedSystem:
    """Γ, Φ, Ω of the lifted form and the explicit F = Γ⁻¹Φ, G = Γ⁻¹Ω."""

    Gamma: np.ndarray
    Phi: np.ndarray
    Omega: np.ndarray
    F: np.ndarray
    G: np.ndarray

    def step(self, phi: np.ndarray, nu_next: np.ndarray) -> np.ndarray:
        """φ_{h+1} from φ_h and ν_{h+1}."""
        return self.F @ phi + self.G @ nu_next


def lift(L: Sequence[np.ndarray], P: Sequence[np.ndarray]) -> LiftedSystem:
    """Build the lifted system from the per-interval L_k and P_k (k = 1…r)."""
    r = len(L)
    nz = L[0].shape[0]
    gamma = np.eye(r * nz)
    for k in range(1, r):
        gamma[k * nz : (k + 1) * nz, (k - 1) * nz : k * nz] = -L[k]
    phi = np.zeros((r * nz, r * nz))
    phi[:nz, (r - 1) * nz :] = L[0]
    omega = block_diag(*P)
    f = solve_triangular(gamma, phi, lower=True, unit_diagonal=True)
    g = solve_triangular(gamma, omega, lower=True, unit_diagonal=True)
    return LiftedSystem(gamma, phi, omega, f, g)

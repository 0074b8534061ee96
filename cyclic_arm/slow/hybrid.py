r"""The stacked slow model of Section 3 for hybrid force/position cycles.

At the slow level, law (10) gives ζ̇ = u_ζ and χ = u_χ. With ü_ζ = σ_ζ the position
channel is the triple integrator ρ = [ζ; ζ̇; ζ̈] (ζ ∈ ℝ^{n−m}). The paper's force channel
is inconsistent (it sets u̇_χ = σ_χ, one integrator, but then states a recursion on
[χ; χ̇; χ̈], three); we use **one integrator**, u̇_χ = σ_χ = μ_k ω, so the force
slow state is χ alone (m values):

    A = diag(A₃, 0_m),  V = diag(V₃, I_m),  y = [ζ; ζ̇; ζ̈; χ],

and over interval k, ρ_{h,k} = L_k ρ_{h,k−1} + P_k w and χ_{h,k} = χ_{h,k−1} + Π_k ω with
Π_k = ∫μ_k. With a basis μ_k that vanishes at both interval ends
(:class:`~cyclic_arm.slow.basis.BumpBasis`), χ̇(t_k) = 0 at the slow level: the force
is at rest at every cycle point, like the position. A point of the cycle is the stacked
vector [ζ_k^d; χ_k^d] (n values), with target [ζ_k^d; 0; 0; χ_k^d].
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import block_diag

from .basis import BlockBasis, BumpBasis, Poly3Basis
from .model import SlowModel, triple_integrator

__all__ = ["HYBRID_BLOCKS", "hybrid_basis", "hybrid_model"]

#: Block names of the stacked slow state.
HYBRID_BLOCKS = ("position", "velocity", "acceleration", "force")


def hybrid_model(p: int, m: int) -> SlowModel:
    """The slow model of the pair (ρ, χ): triple integrator of size p = n − m and m force integrators."""
    tri = triple_integrator(p)
    a = block_diag(tri.A, np.zeros((m, m)))
    v = block_diag(tri.V, np.eye(m))

    def target(point: np.ndarray) -> np.ndarray:
        point = np.asarray(point, float)
        return np.concatenate([point[:p], np.zeros(2 * p), point[p:]])

    return SlowModel(a, v, HYBRID_BLOCKS, target, name="hybrid (triple integrator + force integrator)",
                     block_sizes=(p, p, p, m))


def hybrid_basis(p: int, m: int) -> BlockBasis:
    """λ_k = poly3 on the p position channels, μ_k = bump on the m force channels."""
    return BlockBasis(Poly3Basis(p), BumpBasis(m))

r"""Slow models: the linear system the controller sees at the slow level.

A slow model is ẏ = A y + V u with slow state y ∈ ℝ^N and input u ∈ ℝ^m. Over an
interval of length δ driven by u = λ(t) w it gives the recursion (4),

    z_{h,k} = L_k z_{h,k−1} + P_k w_{h,k},  L_k = e^{Aδ_k},  P_k = ∫₀^{δ_k} e^{A(δ_k−t)} V λ_k(t) dt.

The model also says what the target state of an equilibrium point is, and how its
state splits into named blocks (for error reporting). Pure linear algebra: no Pinocchio.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import expm

from ..errors import BasisError, ConfigError
from .basis import Basis, gauss_nodes

__all__ = ["COND_LIMIT", "SlowModel", "triple_integrator"]

#: Largest accepted condition number of P_k.
COND_LIMIT = 1e12


@dataclass(frozen=True)
class SlowModel:
    """A linear slow model ẏ = A y + V u with named state blocks.

    Args:
        A: N×N state matrix.
        V: N×m input matrix.
        blocks: names of the consecutive n-sized blocks of y, e.g.
            ``("position", "velocity", "acceleration")``.
        target: map from an equilibrium point q_k^d (n,) to the target slow state z_k^d (N,).
        name: short description.
        block_sizes: sizes of the blocks when they differ (e.g. Section 3's stacked
            (ρ, φ) = ([ζ; ζ̇; ζ̈], χ) with sizes (n−m, n−m, n−m, m)); default: equal blocks.
    """

    A: np.ndarray
    V: np.ndarray
    blocks: tuple[str, ...]
    target: Callable[[np.ndarray], np.ndarray] = field(repr=False)
    name: str = "slow model"
    block_sizes: tuple[int, ...] | None = None

    def __post_init__(self) -> None:
        if self.block_sizes is not None:
            sizes = tuple(int(b) for b in self.block_sizes)
            if len(sizes) != len(self.blocks) or sum(sizes) != self.A.shape[0] or min(sizes) < 1:
                raise ConfigError(
                    f"block_sizes {sizes} must give one positive size per block, summing to N = {self.A.shape[0]}",
                    field="slow_model",
                )
            object.__setattr__(self, "block_sizes", sizes)

    @property
    def N(self) -> int:  # noqa: N802 - the paper's symbol
        """Slow-state dimension."""
        return int(self.A.shape[0])

    @property
    def m(self) -> int:
        """Number of slow inputs."""
        return int(self.V.shape[1])

    @property
    def n(self) -> int:
        """Size of an equilibrium point, the input of ``target``.

        For equal blocks it is the block size (the number of joints); with
        ``block_sizes`` it is the number of slow inputs (one channel per coordinate).
        """
        if self.block_sizes is None:
            return self.N // len(self.blocks)
        return self.m

    def block_slices(self) -> dict[str, slice]:
        """Block name -> slice of the slow state."""
        sizes = self.block_sizes if self.block_sizes is not None else (self.N // len(self.blocks),) * len(self.blocks)
        edges = np.concatenate([[0], np.cumsum(sizes)]).astype(int)
        return {b: slice(int(edges[i]), int(edges[i + 1])) for i, b in enumerate(self.blocks)}

    def transition(self, delta: float) -> np.ndarray:
        """L = e^{Aδ} for an interval of δ [s]."""
        return expm(self.A * float(delta))

    def input_map(self, delta: float, basis: Basis) -> np.ndarray:
        r"""P = ∫₀^δ e^{A(δ−t)} V λ(t) dt, by composite Gauss–Legendre quadrature.

        Raises:
            BasisError: when P is not square, singular, or its condition number
                exceeds :data:`COND_LIMIT`.
        """
        if basis.size != self.N or basis.m != self.m:
            raise BasisError(
                f"basis {basis.name!r} has {basis.m} channels and {basis.size} parameters; "
                f"the slow model needs {self.m} channels and {self.N} parameters so that P_k is square",
                field="controller.basis",
            )
        nodes, weights = gauss_nodes(0.0, float(delta), basis.panels)
        lam = basis.evaluate(nodes, delta)
        p = np.zeros((self.N, basis.size))
        for s, wq, lq in zip(nodes, weights, lam, strict=True):
            p += wq * self.transition(delta - s) @ self.V @ lq
        check_invertible(p, delta)
        return p


def check_invertible(p: np.ndarray, delta: float) -> float:
    """Condition number of P; raises BasisError if it is singular or ill-conditioned."""
    cond = float(np.linalg.cond(p)) if np.all(np.isfinite(p)) else np.inf
    if not np.isfinite(cond) or cond > COND_LIMIT:
        raise BasisError(
            f"P_k is singular or ill-conditioned for δ = {delta:g} s (condition number {cond:.3g} "
            f"> {COND_LIMIT:.0e}); choose a basis whose λ spans the slow state",
            field="controller.basis",
        )
    return cond


def triple_integrator(n: int) -> SlowModel:
    r"""The slow model of Section 2: q̇ = η, η̈ = u, state z = [q; q̇; q̈] in blocks of n.

    A = [[0, I, 0], [0, 0, I], [0, 0, 0]], V = [0; 0; I], and z_k^d = [q_k^d; 0; 0].
    """
    eye, zero = np.eye(n), np.zeros((n, n))
    a = np.block([[zero, eye, zero], [zero, zero, eye], [zero, zero, zero]])
    v = np.vstack([zero, zero, eye])

    def target(q: np.ndarray) -> np.ndarray:
        return np.concatenate([np.asarray(q, float), np.zeros(2 * n)])

    return SlowModel(a, v, ("position", "velocity", "acceleration"), target, name="triple integrator")

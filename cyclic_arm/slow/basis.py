r"""Control bases λ_k(t): the finite family that spans the slow input on each interval.

On interval k the slow input is u(t) = λ_k(t − t_{h,k} + δ_k) w_{h,k} (Section 2), with
λ_k : [0, δ_k] → ℝ^{m×p} and w_{h,k} ∈ ℝ^p. A basis is *admissible* when the map P_k of
the slow model (see :mod:`cyclic_arm.slow.model`) is invertible, which needs p = N, the
slow-state dimension.

Integrals of λ are computed with composite Gauss–Legendre quadrature, which is exact
for polynomial bases (16 nodes per panel integrate degree ≤ 31 exactly) and converges
fast for smooth ones; piecewise-continuous bases should set ``panels`` to put their
break points on panel boundaries.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from math import factorial

import numpy as np

from ..errors import BasisError, ConfigError

__all__ = [
    "Basis",
    "BlockBasis",
    "BumpBasis",
    "CallableBasis",
    "Poly3Basis",
    "gauss_nodes",
    "iterated_integrals",
    "make_basis",
]

_GL_X, _GL_W = np.polynomial.legendre.leggauss(16)


def gauss_nodes(a: float, b: float, panels: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Composite Gauss–Legendre nodes and weights on [a, b] [s], 16 nodes per panel."""
    edges = np.linspace(a, b, panels + 1)
    half = 0.5 * np.diff(edges)
    mid = 0.5 * (edges[1:] + edges[:-1])
    nodes = (mid[:, None] + half[:, None] * _GL_X[None, :]).ravel()
    weights = (half[:, None] * _GL_W[None, :]).ravel()
    return nodes, weights


class Basis(ABC):
    """A control basis λ(t) on [0, δ].

    Attributes:
        m: number of input channels (rows of λ).
        size: number of parameters p (columns of λ, length of w).
        panels: quadrature panels per interval (raise for non-smooth bases).
    """

    name: str = "basis"
    panels: int = 1

    def __init__(self, m: int, size: int) -> None:
        self.m = int(m)
        self.size = int(size)

    @abstractmethod
    def evaluate(self, t: np.ndarray, delta: float) -> np.ndarray:
        """λ(t) at times ``t`` [s] in [0, δ]: array of shape (len(t), m, p)."""

    def __call__(self, t: float, delta: float) -> np.ndarray:
        """λ(t) at one time [s]: array (m, p)."""
        return self.evaluate(np.array([float(t)]), delta)[0]

    def shapes(self, t: np.ndarray, delta: float) -> np.ndarray | None:
        """φ(t) (len(t), K) when λ(t) = [φ₁(t)·I, …, φ_K(t)·I] (p = K·m), else None.

        Lets :func:`iterated_integrals` integrate K scalar functions instead of m×p matrices.
        """
        return None


class Poly3Basis(Basis):
    r"""The paper's basis λ(t) = [t·I, t²·I, t³·I], so u = w_1 t + w_2 t² + w_3 t³.

    With p = 3m parameters it matches the triple integrator's N = 3n (m = n).
    """

    name = "poly3"

    def __init__(self, m: int) -> None:
        super().__init__(m, 3 * m)

    def evaluate(self, t: np.ndarray, delta: float) -> np.ndarray:
        """λ(t) = [t I, t² I, t³ I] at times ``t`` [s]: (len(t), m, 3m)."""
        t = np.asarray(t, float)
        out = np.zeros((t.size, self.m, self.size))
        eye = np.eye(self.m)
        for j in range(3):
            out[:, :, j * self.m : (j + 1) * self.m] = t[:, None, None] ** (j + 1) * eye
        return out

    def shapes(self, t: np.ndarray, delta: float) -> np.ndarray:
        """φ(t) = (t, t², t³) at times ``t`` [s]: (len(t), 3)."""
        t = np.asarray(t, float)
        return np.stack([t ** (j + 1) for j in range(3)], axis=1)


class BumpBasis(Basis):
    r"""μ(t) = 6 t (δ − t) / δ³ · I: one parameter per channel, zero at both ends, ∫₀^δ μ = I.

    It drives Section 3's one-integrator force channel u̇_χ = μ ω: since μ vanishes at
    t = 0 and t = δ, χ̇ = 0 at every t_k, and Π_k = ∫μ_k = I is invertible.
    """

    name = "bump"

    def __init__(self, m: int) -> None:
        super().__init__(m, m)

    def evaluate(self, t: np.ndarray, delta: float) -> np.ndarray:
        """μ(t) at times ``t`` [s]: array (len(t), m, m)."""
        t = np.asarray(t, float)
        shape = 6.0 * t * (delta - t) / delta**3
        return shape[:, None, None] * np.eye(self.m)[None]

    def shapes(self, t: np.ndarray, delta: float) -> np.ndarray:
        """φ(t) = 6 t (δ − t) / δ³ at times ``t`` [s]: (len(t), 1)."""
        t = np.asarray(t, float)
        return (6.0 * t * (delta - t) / delta**3)[:, None]


class BlockBasis(Basis):
    r"""Block-diagonal λ = diag(λ⁽¹⁾, λ⁽²⁾, …): each part drives its own channels with its own w.

    Used for Section 3's stacked slow input (σ_ζ, σ_χ) = (λ_k w, μ_k ω).
    """

    def __init__(self, *parts: Basis) -> None:
        if not parts:
            raise ConfigError("a block basis needs at least one part", field="controller.basis")
        super().__init__(sum(p.m for p in parts), sum(p.size for p in parts))
        self.parts = tuple(parts)
        self.panels = max(p.panels for p in parts)
        self.name = "+".join(p.name for p in parts)

    def evaluate(self, t: np.ndarray, delta: float) -> np.ndarray:
        """Block-diagonal λ(t) at times ``t`` [s]: array (len(t), m, p)."""
        t = np.asarray(t, float)
        out = np.zeros((t.size, self.m, self.size))
        r = c = 0
        for p in self.parts:
            out[:, r : r + p.m, c : c + p.size] = p.evaluate(t, delta)
            r += p.m
            c += p.size
        return out


class CallableBasis(Basis):
    """A user basis from a function ``fn(t, delta) -> (m, p)`` array [t in s].

    Args:
        fn: λ(t) for one time t in [0, δ].
        m: input channels; size: parameters p; panels: quadrature panels.
    """

    def __init__(
        self, fn: Callable[[float, float], np.ndarray], m: int, size: int, *, panels: int = 8, name: str = "callable"
    ) -> None:
        super().__init__(m, size)
        self._fn = fn
        self.panels = int(panels)
        self.name = name

    def evaluate(self, t: np.ndarray, delta: float) -> np.ndarray:
        """The user function at each time of ``t`` [s]: (len(t), m, p)."""
        vals = np.array([np.asarray(self._fn(float(s), delta), float) for s in np.atleast_1d(t)])
        if vals.shape[1:] != (self.m, self.size):
            raise BasisError(
                f"basis function returned shape {vals.shape[1:]}, expected ({self.m}, {self.size})",
                field="controller.basis",
            )
        return vals


def iterated_integrals(basis: Basis, delta: float, t: np.ndarray, order: int) -> np.ndarray:
    r"""I(t) = ∫₀ᵗ (t−s)^order / order! · λ(s) ds for each t in ``t`` [s].

    ``order = 0`` gives the first integral of u, ``order = 1`` the second, and so on:
    x(t) = I(t)·w is the output of (order+1) integrators driven from rest by u = λw.

    Returns:
        Array of shape (len(t), m, p).
    """
    t = np.asarray(t, float)
    if isinstance(basis, BlockBasis):  # block-diagonal: integrate each part on its own
        out = np.zeros((t.size, basis.m, basis.size))
        r = c = 0
        for part in basis.parts:
            out[:, r : r + part.m, c : c + part.size] = iterated_integrals(part, delta, t, order)
            r += part.m
            c += part.size
        return out
    x, wts = gauss_nodes(0.0, 1.0, basis.panels)
    s = t[:, None] * x[None, :]  # (T, Q) nodes in [0, t]
    kern = (t[:, None] * (1.0 - x[None, :])) ** order / factorial(order) * wts[None, :] * t[:, None]
    phi = basis.shapes(s.ravel(), delta)
    if phi is not None:  # λ = [φ₁ I, …, φ_K I]: K scalar integrals, spread on the diagonals
        scalar = np.einsum("tq,tqk->tk", kern, phi.reshape(t.size, x.size, -1))
        out = np.zeros((t.size, basis.m, basis.size))
        diag = np.arange(basis.m)
        for k in range(scalar.shape[1]):
            out[:, diag, k * basis.m + diag] = scalar[:, k, None]
        return out
    lam = basis.evaluate(s.ravel(), delta).reshape(t.size, x.size, basis.m, basis.size)
    return np.einsum("tq,tqij->tij", kern, lam)


def make_basis(spec: str | Basis, m: int) -> Basis:
    """A basis from a name (``"poly3"``) or an existing :class:`Basis` for m channels."""
    if isinstance(spec, Basis):
        if spec.m != m:
            raise ConfigError(f"basis has {spec.m} channels, the slow model needs {m}", field="controller.basis")
        return spec
    if spec == "poly3":
        return Poly3Basis(m)
    raise ConfigError(f"unknown basis {spec!r}; valid: poly3, or a Basis instance", field="controller.basis")

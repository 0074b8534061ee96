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

from ..checks import count
from ..errors import BasisError, ConfigError
from .expm import expm_grid, expm_grid_times

__all__ = [
    "BASES",
    "Basis",
    "BlockBasis",
    "BumpBasis",
    "CallableBasis",
    "LegendreBasis",
    "MinEnergyBasis",
    "Poly3Basis",
    "expm_grid",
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


def _triple_integrator_matrices(n: int) -> tuple[np.ndarray, np.ndarray]:
    """A, V of Section 2's triple integrator for n joints (the default slow model)."""
    eye, zero = np.eye(n), np.zeros((n, n))
    a = np.block([[zero, eye, zero], [zero, zero, eye], [zero, zero, zero]])
    return a, np.vstack([zero, zero, eye])


def _check_model(A: np.ndarray, V: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    A, V = np.asarray(A, float), np.asarray(V, float)
    if A.ndim != 2 or A.shape[0] != A.shape[1] or V.ndim != 2 or V.shape[0] != A.shape[0]:
        raise ConfigError(f"slow model needs A (N×N) and V (N×m), got {A.shape} and {V.shape}",
                          field="controller.basis")
    return A, V


class MinEnergyBasis(Basis):
    r"""Minimum-energy basis λ(t) = Vᵀ e^{Aᵀ(δ−t)} (p = N parameters).

    Then P = ∫₀^δ e^{A(δ−t)} V Vᵀ e^{Aᵀ(δ−t)} dt is the controllability Gramian W(δ), and
    u = λ P⁻¹ y is the input of least ∫‖u‖² that steers the slow model from rest by y
    (the classic minimum-norm steering control). For the triple integrator, λ is
    [s²/2·I, s·I, I] with s = δ − t: a quadratic polynomial per joint.

    Args:
        A: N×N slow-model state matrix; V: N×m input matrix.
    """

    name = "min-energy"

    def __init__(self, A: np.ndarray, V: np.ndarray) -> None:
        A, V = _check_model(A, V)
        super().__init__(V.shape[1], A.shape[0])
        self.A, self.V = A, V

    def evaluate(self, t: np.ndarray, delta: float) -> np.ndarray:
        """Vᵀ e^{Aᵀ(δ−t)} at times ``t`` [s]: array (len(t), m, N)."""
        e = expm_grid_times(self.A, float(delta) - np.asarray(t, float), self.V)  # (T, N, m)
        return np.swapaxes(e, 1, 2)  # Vᵀ e^{Aᵀ s} = (e^{A s} V)ᵀ


class LegendreBasis(Basis):
    r"""Shifted Legendre polynomials of degree ≤ D per channel, spent on minimum ∫‖u‖².

    The raw family is Φ(t) = [P̃_0(t/δ)·I, …, P̃_D(t/δ)·I] (m × m(D+1)), with
    P̃_j(x) = P_j(2x − 1) orthogonal on [0, 1], so its Gram matrix is
    G = ∫₀^δ ΦᵀΦ dt = diag(δ/(2j+1)·I). Among the coefficients c with
    P_Φ c = y (P_Φ = ∫ e^{A(δ−t)} V Φ dt, the steering condition), the one of least
    ∫‖Φc‖² = cᵀGc is c = G⁻¹P_Φᵀ(P_Φ G⁻¹ P_Φᵀ)⁻¹ y. So the basis is
    λ(t) = Φ(t) G⁻¹ P_Φᵀ, with p = N parameters and P = P_Φ G⁻¹ P_Φᵀ.

    Args:
        A: N×N slow-model state matrix; V: N×m input matrix.
        degree: highest polynomial degree D ≥ 3.
    """

    def __init__(self, A: np.ndarray, V: np.ndarray, degree: int = 3) -> None:
        A, V = _check_model(A, V)
        count(degree, "controller.basis", minimum=3, note="the Legendre degree")
        if degree > MAX_LEGENDRE_DEGREE:
            raise ConfigError(f"Legendre degree {int(degree)} is over the limit of {MAX_LEGENDRE_DEGREE}: its Gram "
                              f"matrix needs about {int(degree) ** 2 // 16} quadrature panels of work and is "
                              "numerically singular long before", field="controller.basis")
        super().__init__(V.shape[1], A.shape[0])
        self.A, self.V = A, V
        self.degree = int(degree)
        self.name = f"legendre:{self.degree}"
        self.panels = 1 + (self.degree + A.shape[0]) // 16
        self._mix: dict[float, np.ndarray] = {}

    def raw(self, t: np.ndarray, delta: float) -> np.ndarray:
        """Φ(t) at times ``t`` [s] in [0, δ]: array (len(t), m, m(D+1))."""
        x = 2.0 * np.asarray(t, float) / float(delta) - 1.0
        leg = np.polynomial.legendre.legvander(x, self.degree)  # (T, D+1)
        return np.einsum("tj,ik->tijk", leg, np.eye(self.m)).reshape(x.size, self.m, -1)

    def gram(self, delta: float) -> np.ndarray:
        """G = ∫₀^δ ΦᵀΦ dt, diagonal: δ/(2j+1) for degree j [s]."""
        return np.diag(np.repeat(float(delta) / (2 * np.arange(self.degree + 1) + 1), self.m))

    def steering_map(self, delta: float) -> np.ndarray:
        """P_Φ = ∫₀^δ e^{A(δ−t)} V Φ(t) dt: array (N, m(D+1))."""
        nodes, weights = gauss_nodes(0.0, float(delta), self.panels)
        e = expm_grid_times(self.A, float(delta) - nodes, self.V)  # (Q, N, m)
        return np.einsum("q,qnm,qmk->nk", weights, e, self.raw(nodes, delta))

    def mixing(self, delta: float) -> np.ndarray:
        """K = G⁻¹P_Φᵀ, so λ = Φ K: array (m(D+1), N), cached per δ."""
        key = float(delta)
        if key not in self._mix:
            g = np.diag(self.gram(delta))
            self._mix[key] = self.steering_map(delta).T / g[:, None]
        return self._mix[key]

    def evaluate(self, t: np.ndarray, delta: float) -> np.ndarray:
        """Φ(t) G⁻¹ P_Φᵀ at times ``t`` [s]: array (len(t), m, N)."""
        return self.raw(t, delta) @ self.mixing(delta)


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


def _poly3(m: int, option: str, A: np.ndarray | None, V: np.ndarray | None, degree: int | None) -> Basis | None:
    return None if option else Poly3Basis(m)


def _min_energy(m: int, option: str, A: np.ndarray | None, V: np.ndarray | None, degree: int | None) -> Basis | None:
    if option:
        return None
    if A is None or V is None:
        A, V = _triple_integrator_matrices(m)
    return MinEnergyBasis(A, V)


#: Highest Legendre degree: beyond it the quadrature cost grows as D² (D/16 panels of D
#: columns) and the basis is numerically dependent, so P_k is ill-conditioned anyway.
MAX_LEGENDRE_DEGREE = 60


def _legendre(m: int, option: str, A: np.ndarray | None, V: np.ndarray | None, degree: int | None) -> Basis:
    if A is None or V is None:
        A, V = _triple_integrator_matrices(m)
    if degree is None:
        try:
            degree = int(option) if option else 3
        except ValueError:
            raise ConfigError(f"bad Legendre degree {option!r} in 'legendre:{option}'; write e.g. 'legendre:5'",
                              field="controller.basis") from None
    return LegendreBasis(A, V, degree)


#: The named bases: name -> factory ``(m, option, A, V, degree)`` (None: the option is not
#: accepted); :func:`make_basis` is the one place that builds them from a name such as
#: ``"legendre:5"``.
BASES: dict[str, Callable[..., Basis | None]] = {"poly3": _poly3, "min-energy": _min_energy, "legendre": _legendre}


def make_basis(
    spec: str | Basis,
    m: int,
    *,
    A: np.ndarray | None = None,
    V: np.ndarray | None = None,
    degree: int | None = None,
) -> Basis:
    """A basis from a name or an existing :class:`Basis` for m channels.

    Args:
        spec: ``"poly3"``, ``"min-energy"``, ``"legendre"`` (degree 3) or
            ``"legendre:D"`` (degree D ≥ 3), or a :class:`Basis` instance.
        m: number of input channels of the slow model.
        A: state matrix of the slow model ẏ = A y + V u that ``min-energy`` and
            ``legendre`` are built for; default the triple integrator of Section 2 (n = m).
        V: input matrix of that slow model (default as for ``A``).
        degree: Legendre degree (overrides the one in ``spec``).
    """
    if isinstance(spec, Basis):
        if spec.m != m:
            raise ConfigError(f"basis has {spec.m} channels, the slow model needs {m}", field="controller.basis")
        return spec
    if not isinstance(spec, str):
        raise ConfigError(f"basis must be a name or a Basis, got {type(spec).__name__}", field="controller.basis")
    name, _, opt = spec.partition(":")
    made = BASES[name](m, opt, A, V, degree) if name in BASES else None
    if made is not None:
        return made
    raise ConfigError(
        f"unknown basis {spec!r}; valid: poly3, min-energy, legendre, legendre:DEGREE (≥ 3), or a Basis instance",
        field="controller.basis",
    )

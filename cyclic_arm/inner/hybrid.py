r"""The hybrid high-gain law (10) of Section 3 and its integrators.

    f = −(1/ε) [ S̃ (ζ̇ − u_ζ) + J̃' (χ − u_χ) ],   ü_ζ = σ_ζ = λ_k w,   u̇_χ = σ_χ = μ_k ω,

with S̃ = ∂s̃/∂ζ and J̃ = ∂ṽ/∂q from the controller's (possibly approximate) surface
model, ζ̇ = q̇_I the independent joint velocities and χ the measured normal force.
χ responds to f instantaneously on a rigid surface, so the law is handed to the
simulator as an affine map, f = f₀ − D q̇ − C χ, and the simulator solves it together
with the constrained dynamics at each step (no one-sample-late force feedback).
"""

from __future__ import annotations

import numpy as np

from ..checks import positive_number
from ..slow.basis import Basis, iterated_integrals

__all__ = ["HybridHighGainLoop", "holding_integrators"]


def holding_integrators(eps: float, f_hold: np.ndarray, S: np.ndarray, Jt: np.ndarray, chi: np.ndarray,
                        zeta_dot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    r"""(u_ζ [rad/s], u_χ [N]) with which law (10) delivers ``f_hold`` [N m] at ζ̇ and the force χ [N].

    Solves (1/ε)[S̃ (u_ζ − ζ̇) + J̃'(u_χ − χ)] = f_hold, G̃' = [S̃, J̃'] being invertible.
    """
    p = S.shape[1]
    sol = np.linalg.solve(np.hstack([S, Jt.T]), eps * f_hold + Jt.T @ chi + S @ zeta_dot)
    return sol[:p], sol[p:]


class HybridHighGainLoop:
    """Law (10) with its integrators (u_ζ, u̇_ζ) and u_χ.

    Args:
        eps: ε > 0 (gain 1/ε).
        independent: indices of the joints that are ζ (coordinate partitioning).
        n: number of joints; m: number of constraint rows.
    """

    def __init__(self, eps: float, independent: np.ndarray, n: int, m: int) -> None:
        self.eps = positive_number(eps, "controller.eps")
        self.independent = np.asarray(independent, int)
        self.n, self.m = int(n), int(m)
        self.p = self.n - self.m
        self.u_zeta = np.zeros(self.p)
        self.u_zeta_dot = np.zeros(self.p)
        self.u_chi = np.zeros(self.m)
        self._select = np.zeros((self.p, self.n))
        self._select[np.arange(self.p), self.independent] = 1.0
        self.dependent = np.setdiff1d(np.arange(self.n), self.independent)
        self._cache: dict[tuple[int, float, bytes], tuple[np.ndarray, ...]] = {}

    def reset(self, f_hold: np.ndarray, S: np.ndarray, Jt: np.ndarray, chi0: np.ndarray,
              zeta_dot0: np.ndarray | None = None) -> None:
        r"""Set u_ζ, u_χ so that law (10) delivers ``f_hold`` [N m] at rest with force χ₀ [N].

        Solves (1/ε)[S̃ u_ζ + J̃'u_χ] − (1/ε)J̃'χ₀ = f_hold with G̃' = [S̃, J̃'] invertible; u̇_ζ = 0.
        """
        zd = np.zeros(self.p) if zeta_dot0 is None else np.asarray(zeta_dot0, float)
        self.start_at(*holding_integrators(self.eps, np.asarray(f_hold, float), S, Jt, chi0, zd))

    def start_at(self, u_zeta: np.ndarray, u_chi: np.ndarray) -> None:
        """Set the integrators to u_ζ [rad/s] and u_χ [N], at rest (u̇_ζ = 0)."""
        self.u_zeta = np.array(u_zeta, float).reshape(self.p)
        self.u_chi = np.array(u_chi, float).reshape(self.m)
        self.u_zeta_dot = np.zeros(self.p)

    def _integrals(self, basis: Basis, delta: float, t: np.ndarray) -> tuple[np.ndarray, ...]:
        key = (id(basis), float(delta), t.tobytes())  # the times themselves: two grids may share a length
        if key not in self._cache:
            p = self.p
            end = np.array([float(delta)])
            i0 = iterated_integrals(basis, delta, t, 0)
            i1 = iterated_integrals(basis, delta, t, 1)
            e0 = iterated_integrals(basis, delta, end, 0)[0]
            e1 = iterated_integrals(basis, delta, end, 1)[0]
            # the interval's grids as single (T·rows, size) matrices: one matrix-vector product each
            iz, ic = i1[:, :p].reshape(-1, i1.shape[2]), i0[:, p:].reshape(-1, i0.shape[2])
            self._cache[key] = (iz, ic, e1[:p], e0[:p], e0[p:])
        return self._cache[key]

    def feedforward(self, basis: Basis, delta: float, w: np.ndarray,
                    t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """u_ζ(t) (len(t), p) [rad/s] and u_χ(t) (len(t), m) [N] for t ∈ (0, δ]; advances to δ."""
        i1z, i0c, e1z, e0z, e0c = self._integrals(basis, delta, t)
        uz = self.u_zeta + np.outer(t, self.u_zeta_dot) + (i1z @ w).reshape(t.size, self.p)
        uc = self.u_chi + (i0c @ w).reshape(t.size, self.m)
        self.u_zeta = self.u_zeta + delta * self.u_zeta_dot + e1z @ w
        self.u_zeta_dot = self.u_zeta_dot + e0z @ w
        self.u_chi = self.u_chi + e0c @ w
        return uz, uc

    def law(self, S: np.ndarray, Jt: np.ndarray, u_zeta: np.ndarray, u_chi: np.ndarray,
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        r"""Law (10) as f = f₀ − D q̇ − C χ: returns (f₀ [N m], D (n×n), C (n×m)).

        f₀ = (1/ε)(S̃u_ζ + J̃'u_χ), D = (1/ε) S̃ E_I (E_I selects q̇_I), C = (1/ε) J̃'.
        """
        k = 1.0 / self.eps
        return k * (S @ u_zeta + Jt.T @ u_chi), k * (S @ self._select), k * Jt.T

    def torques(self, Jt: np.ndarray, u_zeta: np.ndarray, u_chi: np.ndarray, v: np.ndarray,
                chi: np.ndarray) -> np.ndarray:
        r"""Law (10) at T samples at once: f = (1/ε)[S̃ (u_ζ − q̇_I) + J̃'(u_χ − χ)], (T, n) [N m].

        The same as f₀ − D q̇ − C χ from :meth:`law`, with S̃ = ∂s̃/∂ζ rebuilt from J̃ by
        coordinate partitioning (S̃_I = I, S̃_D = −J̃_D⁻¹ J̃_I).

        Args:
            Jt: J̃ = ∂ṽ/∂q at each sample (T, m, n) [m/rad].
            u_zeta: u_ζ (T, p) [rad/s].
            u_chi: u_χ (T, m) [N].
            v: q̇ the damping acts on (T, n) [rad/s].
            chi: the normal force χ (T, m) [N].
        """
        ind, dep = self.independent, self.dependent
        e = u_zeta - v[:, ind]
        out = np.empty(v.shape)
        out[:, ind] = e
        rhs = np.einsum("tij,tj->ti", Jt[:, :, ind], e)
        if self.m == 1:
            out[:, dep] = -rhs / Jt[:, :, dep[0]]
        else:
            out[:, dep] = -np.linalg.solve(Jt[:, :, dep], rhs[:, :, None])[:, :, 0]
        out += np.einsum("tij,ti->tj", Jt, u_chi - chi)
        out *= 1.0 / self.eps
        return out

    def measure(self, q: np.ndarray, v: np.ndarray, a: np.ndarray, chi: np.ndarray) -> np.ndarray:
        """Slow state y = [ζ; ζ̇; ζ̈; χ] from the joint state, acceleration and normal force."""
        ind = self.independent
        return np.concatenate([q[ind], v[ind], a[ind], chi])

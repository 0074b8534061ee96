r"""The first-order cycle matrix as a polynomial in ε, from one pass over the law.

:func:`~cyclic_arm.control.epsilon_limit.corrected_cycle_matrix` closes a law on the
first-order plant at one ε: its unit perturbations drive the whole cycle through the law
once per column, which on a 48-joint arm (864 columns, three intervals) is most of the cost
of each ρ(ε) of a scan. The law does not depend on ε; only the plant's end state does, and
exactly affinely: interval k's measured end state is

    z_k = L_k^a x'_k + P_k^a w_k + δ_k,   δ_k = ε (L_k⁽¹⁾ x'_k + P_k⁽¹⁾ w_k) = ε F_k y_k,

with x'_k the interval's start state (after the law's ``slow_start``), w_k its plan and
y_k = [x'_k; w_k]. So one pass of unit perturbations, at ε = 0 with δ_k injected as extra
inputs, gives the ε-free map G : (s, δ) ↦ (s⁺, y) of the cycle (s the law state, x and z,
as in ``corrected_cycle_matrix``). Closing δ = ε F y:

    δ = ε H s + ε K δ,   H = F G_ys,   K = F G_yδ,
    M(ε) = G_ss + G_sδ (I − εK)⁻¹ ε H = Σ_{j=0}^{r} ε^j C_j,
    C_0 = G_ss,   C_{j+1} = G_sδ K^j H.

K is strictly block lower triangular (δ_k reaches only the later intervals' y), hence
nilpotent: the series ends at j = r − 1 with no truncation. Each ρ(ε) then costs r + 1
scaled sums of d×d matrices and the spectral radius, instead of d passes over the law.
G is taken from the whole cycle, as ``corrected_cycle_matrix`` does, so a law whose state
between intervals is not all in ``get_state`` (the lifted LQR's planned ν) is handled alike.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..laws import UpdateLaw
from ..laws.base import affine_matrix
from ..slow.spectral import spectral_radius

__all__ = ["FirstOrderCycle"]


class FirstOrderCycle:
    """M(ε) of :func:`~cyclic_arm.control.epsilon_limit.corrected_cycle_matrix` for every ε.

    Args:
        law: the update law (its state is restored afterwards).
        plant: the :class:`~cyclic_arm.control.epsilon_limit.FirstOrderPlant` the law is closed on
            (typed loosely: that module builds this one, and importing it back would close a circle).

    Attributes:
        coefficients: C_0, …, C_p with M(ε) = Σ ε^j C_j (trailing zero terms dropped).
    """

    def __init__(self, law: UpdateLaw, plant: Any) -> None:
        d = law.design
        n, N, r = plant.n, d.N, d.r
        saved = law.get_state()
        law.reset(d.targets[-1])
        x_law = law.get_state()
        m = x_law.size
        dim = m + 2 * N
        base = np.concatenate([x_law, d.targets[-1], d.targets[-1], np.zeros(r * N)])

        def cycle(s: np.ndarray) -> np.ndarray:
            # corrected_cycle_matrix's cycle at ε = 0, with interval k's ε-term δ_k as an input
            law.set_state(s[:m])
            x, z = s[m : m + N].copy(), s[m + N : dim].copy()
            ys = []
            for k in range(r):
                x = law.slow_start(x)
                w = law.plan(k, z)
                ys += [x, w]
                z = plant.La[k] @ x + plant.Pa[k] @ w + s[dim + k * N : dim + (k + 1) * N]
                x_slow = plant.L0[k] @ x + plant.P0[k] @ w
                x = np.concatenate([z[:n], x_slow[n:]])
                law.observe(k, z)
            return np.concatenate([law.get_state(), x, z, *ys])

        try:
            g = affine_matrix(cycle, base)
        finally:
            law.set_state(saved)
        # δ = ε F y with F = diag(F_k), F_k = [L_k⁽¹⁾, P_k⁽¹⁾]: H = F G_ys and K = F G_yδ block by block
        f = [np.hstack([plant.L1[k], plant.P1[k]]) for k in range(r)]
        rows = [slice(dim + 2 * N * k, dim + 2 * N * (k + 1)) for k in range(r)]
        h = np.vstack([f[k] @ g[rows[k], :dim] for k in range(r)])
        kk = np.vstack([f[k] @ g[rows[k], dim:] for k in range(r)])
        g_sd = g[:dim, dim:]
        coeffs = [np.array(g[:dim, :dim])]
        x = h
        for _ in range(r):
            if not np.any(x):
                break
            coeffs.append(g_sd @ x)
            x = kk @ x
        self.coefficients: tuple[np.ndarray, ...] = tuple(coeffs)
        live = _live(coeffs)
        self._reduced = tuple(c[np.ix_(live, live)] for c in coeffs)

    @property
    def size(self) -> int:
        """Rows of M(ε)."""
        return int(self.coefficients[0].shape[0])

    def matrix(self, eps: float) -> np.ndarray:
        """M(ε) = Σ ε^j C_j."""
        out = self.coefficients[0].copy()
        power = 1.0
        for c in self.coefficients[1:]:
            power *= eps
            out += power * c
        return out

    def radius(self, eps: float) -> float:
        """ρ(M(ε)) (ARPACK on a large matrix, all eigenvalues on a small one), on the rows that can be nonzero."""
        out = self._reduced[0].copy()
        power = 1.0
        for c in self._reduced[1:]:
            power *= float(eps)
            out += power * c
        return spectral_radius(out)


def _live(coeffs: list[np.ndarray]) -> np.ndarray:
    """The indices left once every index whose row or column is zero in all of ``coeffs`` is dropped, repeatedly.

    A zero column j of M makes it block triangular under a permutation that puts j last
    (M e_j = 0), a zero row likewise: j's eigenvalue is 0 and the others are those of M
    without row and column j. So ρ(M) is ρ of the rows and columns that remain (0 when none do).
    On the internal-state law of a 48-joint arm 240 of 864 go (the unmeasured blocks of x and z).
    """
    pattern = np.zeros(coeffs[0].shape, dtype=bool)
    for c in coeffs:
        pattern |= c != 0
    keep = np.arange(pattern.shape[0])
    while keep.size:
        sub = pattern[np.ix_(keep, keep)]
        alive = sub.any(axis=0) & sub.any(axis=1)
        if alive.all():
            break
        keep = keep[alive]
    return keep

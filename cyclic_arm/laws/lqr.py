r"""A law designed on the lifted form: discrete LQR with an integrator per channel.

On the lifted system φ_{h+1} = F φ_h + G ν_{h+1}, with e_h = φ_h − φ^d and
ν_{h+1} = ν⁰ + μ_{h+1}, the error obeys e_{h+1} = F e_h + G μ_{h+1} (plus the effect of a
T-periodic disturbance, constant from cycle to cycle). An integrator per channel,
σ_{h+1} = σ_h + e_h, is appended and μ_{h+1} = −K [e_h; σ_h], with K the LQR gain of

    ξ_{h+1} = [[F, 0], [I, I]] ξ_h + [[G], [0]] μ,   J = Σ ‖e‖² + q_int‖σ‖² + ρ‖G μ‖².

Weighting μ through G makes the design independent of the scaling of the basis.
The whole ν_{h+1} is computed at the start of cycle h+1, from the complete φ_h.
Before the first cycle, e_0 = [0, …, 0, z(0) − z_r^d] and σ_1 = σ_0 = 0: the initial
offset is not a cycle error, so it is fed back but not integrated.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import solve_discrete_are

from ..checks import is_number
from ..errors import GainError
from .base import Design, UpdateLaw

__all__ = ["WEIGHT_RANGE", "LiftedLQRLaw"]

#: Admissible range of the weights rho and q_int: relative to the unit weight of the
#: cycle error, a weight outside it makes the Riccati equation numerically singular.
WEIGHT_RANGE = (1e-8, 1e8)


class LiftedLQRLaw(UpdateLaw):
    """Integral LQR on the lifted system (a cycle-to-cycle law)."""

    name = "lifted-lqr"
    description = "discrete LQR on the lifted form (Γ, Φ, Ω) augmented with an integrator per channel"

    def __init__(self, design: Design, *, rho: float = 0.1, q_int: float = 10.0) -> None:
        super().__init__(design)
        for name, val in (("rho", rho), ("q_int", q_int)):
            if not is_number(val):
                raise GainError(f"lifted-lqr needs a number, got {type(val).__name__} {val!r}",
                                field=f"controller.options.{name}")
            if not (np.isfinite(val) and WEIGHT_RANGE[0] <= val <= WEIGHT_RANGE[1]):
                raise GainError(f"lifted-lqr needs {WEIGHT_RANGE[0]:g} <= {name} <= {WEIGHT_RANGE[1]:g} (a weight "
                                f"relative to the unit error weight), got {val!r}", field=f"controller.options.{name}")
        f, g = design.lifted.F, design.lifted.G
        nx = f.shape[0]
        fa = np.block([[f, np.zeros((nx, nx))], [np.eye(nx), np.eye(nx)]])
        ga = np.vstack([g, np.zeros_like(g)])
        q = np.diag(np.concatenate([np.ones(nx), q_int * np.ones(nx)]))
        r = rho * g.T @ g
        try:
            x = solve_discrete_are(fa, ga, q, r)
        except (ValueError, np.linalg.LinAlgError) as exc:
            raise GainError(f"the lifted LQR Riccati equation has no solution for rho = {rho:g}, q_int = {q_int:g}: "
                            f"{exc}", field="controller.options") from exc
        self.K = np.linalg.solve(r + ga.T @ x @ ga, ga.T @ x @ fa)
        self.radius = float(np.max(np.abs(np.linalg.eigvals(fa - ga @ self.K))))
        self._nu0 = design.nominal_controls().ravel()
        self._phid = design.targets.ravel()
        self.reset(design.targets[-1])

    def reset(self, z0: np.ndarray) -> None:
        """e_0 = [0, …, 0, z0 − z_r^d], σ = 0, ν = ν⁰."""
        d = self.design
        self.phi = self._phid.copy()
        self.phi[(d.r - 1) * d.N :] = z0
        self.sigma = np.zeros_like(self.phi)
        self.nu = self._nu0.copy()
        self._started = False

    def plan(self, k: int, z_start: np.ndarray) -> np.ndarray:
        """At k = 0 computes the whole ν_{h+1}; returns its block k."""
        n = self.design.N
        if k == 0:
            e = self.phi - self._phid
            self.nu = self._nu0 - self.K @ np.concatenate([e, self.sigma])
            if self._started:
                self.sigma = self.sigma + e
            self._started = True
        return self.nu[k * n : (k + 1) * n].copy()

    accepts_override = True

    def applied(self, k: int, z_start: np.ndarray, w: np.ndarray) -> None:
        """Block k of ν_{h+1} becomes ``w``."""
        self.nu[k * self.design.N : (k + 1) * self.design.N] = w

    def observe(self, k: int, z_end: np.ndarray) -> None:
        """Store z_{h,k} in φ_h."""
        n = self.design.N
        self.phi[k * n : (k + 1) * n] = z_end

    def get_state(self) -> np.ndarray:
        """[φ; σ]."""
        return np.concatenate([self.phi, self.sigma])

    def set_state(self, x: np.ndarray) -> None:
        """Set [φ; σ]; the law then integrates every cycle (the steady cycle map)."""
        m = self.phi.size
        self.phi = np.array(x[:m], float)
        self.sigma = np.array(x[m:], float)
        self._started = True

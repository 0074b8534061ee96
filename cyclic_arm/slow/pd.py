r"""Slow model of Section 4: a decoupled arm closed by the PD loops, with ṙ = u.

The controller's model of the robot is diag(J) θ̈ = f (the coupling dropped), closed
with f = −K_d θ̇ − K_p(θ − r) and ṙ = u. Per joint the slow state is (θ, θ̇, r):

    A = [[0, I, 0], [−K_p/J, −K_d/J, K_p/J], [0, 0, 0]],   V = [0; 0; I],

and an equilibrium point q_k^d has target z_k^d = [q_k^d; 0; q_k^d] (at rest, zero torque).

:func:`pd_loop_model` gives this continuous-time closure. With ``sample_time`` it gives
the sampled-data model instead (:class:`SampledPDModel`): the proportional loop acts
through samples of θ and r held for T_s, as on the real controller.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

from ..checks import positive_number
from ..errors import BasisError, ConfigError
from .basis import Basis, iterated_integrals
from .model import SlowModel, check_invertible

__all__ = ["SampledPDModel", "pd_loop_model"]


def _diag(val: np.ndarray, name: str) -> np.ndarray:
    arr = np.atleast_1d(np.asarray(val, float))
    if arr.ndim != 1 or not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise ConfigError(f"must be finite values > 0 (one per joint), got {arr.tolist()}", field=f"slow.{name}")
    return arr


@dataclass(frozen=True)
class SampledPDModel(SlowModel):
    r"""The PD closure with the proportional loop sampled every T_s and held (zero-order hold).

    Between samples [θ; θ̇] follows J θ̈ = −K_d θ̇ + η_s with η_s = −K_p(θ_s − r_s) constant,
    and r integrates u. Over one sample period the slow state maps as
    y_{s+1} = M y_s + [0; 0; ∫u], and over an interval of S = δ/T_s samples

        L = M^S,   P = Σ_{i<S} M^{S−1−i} [0; 0; ∫_{iT_s}^{(i+1)T_s} λ],

    exactly. ``A`` is still the continuous closure (for reference).

    Attributes:
        sample_time: T_s [s].
        step_matrix: M, the map of one sample period on y = [θ; θ̇; r] (u = 0).
    """

    sample_time: float = 0.0
    step_matrix: np.ndarray | None = None

    def _samples(self, delta: float) -> int:
        s = round(float(delta) / self.sample_time)
        if s < 1 or abs(s * self.sample_time - delta) > 1e-9 * max(1.0, delta):
            raise ConfigError(
                f"the interval δ = {delta:g} s must be a whole number of sample periods T_s = {self.sample_time:g} s",
                field="cycle.durations",
            )
        return s

    def transition(self, delta: float) -> np.ndarray:
        """L = M^S for an interval of δ = S·T_s [s]."""
        return np.linalg.matrix_power(self.step_matrix, self._samples(delta))

    def input_map(self, delta: float, basis: Basis) -> np.ndarray:
        """P = Σ_i M^{S−1−i} V ∫ over sample period i of λ (exact for any integrable λ)."""
        if basis.size != self.N or basis.m != self.m:
            raise BasisError(
                f"basis {basis.name!r} has {basis.m} channels and {basis.size} parameters; "
                f"the slow model needs {self.m} channels and {self.N} parameters so that P_k is square",
                field="controller.basis",
            )
        s = self._samples(delta)
        i0 = iterated_integrals(basis, delta, self.sample_time * np.arange(s + 1), 0)
        p = np.zeros((self.N, basis.size))
        for inc in np.diff(i0, axis=0):  # Horner: p ← M p + V ∫λ over the next sample period
            p = self.step_matrix @ p + self.V @ inc
        check_invertible(p, delta)
        return p


def pd_loop_model(
    J: np.ndarray,
    Kd: np.ndarray,
    Kp: np.ndarray,
    *,
    sample_time: float | None = None,
) -> SlowModel:
    r"""Slow model of diag(J) θ̈ = f closed with f = −K_d θ̇ − K_p(θ − r), ṙ = u.

    Args:
        J: the model's inertia per joint [kg m²] (Section 4: (J1 + J2, J2)).
        Kd: velocity gain per joint [N m s/rad].
        Kp: position gain per joint [N m/rad].
        sample_time: ``None`` for the continuous-time closure; T_s [s] for the
            sampled-data model of a proportional loop held over T_s.

    Returns:
        A :class:`SlowModel` with state [θ; θ̇; r], blocks ("position", "velocity",
        "reference") and z^d(q) = [q; 0; q].
    """
    j, kd, kp = _diag(J, "J"), _diag(Kd, "Kd"), _diag(Kp, "Kp")
    n = j.size
    if kd.size != n or kp.size != n:
        raise ConfigError(f"J, Kd and Kp must have the same length, got {n}, {kd.size}, {kp.size}", field="slow")
    eye, zero = np.eye(n), np.zeros((n, n))
    a = np.block([[zero, eye, zero], [np.diag(-kp / j), np.diag(-kd / j), np.diag(kp / j)], [zero, zero, zero]])
    v = np.vstack([zero, zero, eye])
    blocks = ("position", "velocity", "reference")

    def target(q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, float)
        return np.concatenate([q, np.zeros(n), q])

    if sample_time is None:
        return SlowModel(a, v, blocks, target, name="PD loop (continuous)")
    ts = positive_number(sample_time, "slow.sample_time", unit="s")
    # [θ; θ̇] over one period with the held torque η_s = −K_p θ_s + K_p r_s: the analog part
    # A0 = [[0, I], [0, −K_d/J]] and the held input through B0 = [0; 1/J], exactly by one expm.
    a0 = np.block([[zero, eye], [zero, np.diag(-kd / j)]])
    b0 = np.vstack([zero, np.diag(1.0 / j)])
    aug = np.zeros((3 * n, 3 * n))
    aug[: 2 * n, : 2 * n] = a0
    aug[: 2 * n, 2 * n :] = b0
    e = expm(aug * ts)
    phi, gam = e[: 2 * n, : 2 * n], e[: 2 * n, 2 * n :]
    m = np.zeros((3 * n, 3 * n))
    m[: 2 * n, : 2 * n] = phi
    m[: 2 * n, :n] -= gam @ np.diag(kp)
    m[: 2 * n, 2 * n :] = gam @ np.diag(kp)
    m[2 * n :, 2 * n :] = eye
    name = f"PD loop (sampled, T_s = {ts:g} s)"
    return SampledPDModel(a, v, blocks, target, name=name, sample_time=ts, step_matrix=m)

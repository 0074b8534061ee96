r"""The slow-level plan: the cycle the slow model follows once the law has converged.

On interval k (Section 2) the slow model starts from the previous target z_{k−1}^d
(z_0^d = z_r^d) and is driven by u = λ_k(t) w_k⁰, with ν⁰ = (w_1⁰, …, w_r⁰) the nominal
controls of the existence proof, z_k^d = L_k z_{k−1}^d + P_k w_k⁰. Along the interval

    y(t) = e^{At} z_{k−1}^d + ∫₀ᵗ e^{A(t−s)} V λ_k(s) ds · w_k⁰,

and for Section 2's triple integrator y = [q; q̇; q̈]. Substituting the slow solution in
the equation of motion (1), τ = B(q) q̈ + c(q̇, q) + d(t), gives the torques the actuators
deliver within an ε-approximation (end of Section 2): the basis of the feasibility check.
The torques come from RNEA (:meth:`Robot.inverse_dynamics`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..checks import count
from ..control.cyclic import CyclicController
from ..disturbance import Disturbance, PeriodicTorque
from ..errors import ConfigError
from ..robot import Robot
from ..slow.basis import gauss_nodes
from ..slow.response import input_along, slow_states

__all__ = ["SlowPlan", "slow_plan"]


@dataclass(frozen=True)
class SlowPlan:
    """Samples of the slow solution over one cycle.

    Attributes:
        t: times within the cycle [s], (T,); each interval sampled at both ends.
        interval: 0-based interval index of each sample, (T,).
        q: joint positions [rad], (T, n); v: velocities [rad/s]; a: accelerations [rad/s²].
        u: slow input u = λ(t)w [rad/s³], (T, m).
        tau: torques τ = B q̈ + c + d by RNEA [N m], (T, n) (None without a robot).
        energy: ∫‖u‖² dt per interval [rad²/s⁵], (r,), by Gauss–Legendre quadrature.
    """

    t: np.ndarray
    interval: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    u: np.ndarray
    tau: np.ndarray | None
    energy: np.ndarray

    @property
    def total_energy(self) -> float:
        """∫‖u‖² over the whole cycle [rad²/s⁵]."""
        return float(self.energy.sum())

    def peak(self, name: str) -> np.ndarray:
        """Per-joint max |·| over the cycle of ``q``, ``v``, ``a``, ``u`` or ``tau``."""
        arr = getattr(self, name)
        if arr is None:
            raise ConfigError(f"the plan has no {name!r} (built without a robot)", field="plan")
        return np.max(np.abs(arr), axis=0)


def slow_plan(
    controller: CyclicController,
    robot: Robot | None = None,
    *,
    samples: int = 400,
    disturbance: Disturbance | None = None,
) -> SlowPlan:
    """Sample the converged slow cycle of ``controller`` and, with a robot, its torques.

    Args:
        controller: the cycle controller (its slow model must have the blocks
            ``position``, ``velocity`` and ``acceleration``).
        robot: the arm whose RNEA gives the torques; None skips the torques.
        samples: samples per interval (the interval is cut in ``samples`` steps).
        disturbance: d(t) of (1) [N m] added to the torque (a :class:`PeriodicTorque`
            without period gets the cycle period T).

    Raises:
        ConfigError: when ``samples`` < 2, or the slow model lacks the needed blocks.
    """
    count(samples, "samples", minimum=2)
    slow, basis, cycle = controller.slow, controller.basis, controller.cycle
    need = ("position", "velocity", "acceleration")
    if any(b not in slow.blocks for b in need):
        raise ConfigError(f"the slow model's blocks {slow.blocks} lack one of {need}", field="controller")
    n = slow.n
    idx = {b: slice(i * n, (i + 1) * n) for i, b in enumerate(slow.blocks)}
    nu0 = controller.design.nominal_controls()
    targets = controller.targets
    if isinstance(disturbance, PeriodicTorque) and disturbance.period is None:
        disturbance = disturbance.with_period(cycle.period)
    ts, ks, ys, us, energy = [], [], [], [], []
    t_start = 0.0
    for k, delta in enumerate(cycle.durations):
        delta = float(delta)
        tg = np.linspace(0.0, delta, int(samples) + 1)
        ys.append(slow_states(slow.A, slow.V, basis, delta, targets[k - 1], nu0[k], tg))
        us.append(input_along(basis, delta, tg, nu0[k]))
        nodes, wts = gauss_nodes(0.0, delta, basis.panels * 4)
        energy.append(float(wts @ np.sum(input_along(basis, delta, nodes, nu0[k]) ** 2, axis=1)))
        ts.append(t_start + tg)
        ks.append(np.full(tg.size, k))
        t_start += delta
    y = np.concatenate(ys)
    t = np.concatenate(ts)
    q, v, a = y[:, idx["position"]], y[:, idx["velocity"]], y[:, idx["acceleration"]]
    tau = None
    if robot is not None:
        if robot.nv != n:
            raise ConfigError(f"robot {robot.name!r} has {robot.nv} joints, the cycle {n}", field="cycle.points")
        tau = np.array([robot.inverse_dynamics(qi, vi, ai) for qi, vi, ai in zip(q, v, a, strict=True)])
        if disturbance is not None:
            tau = tau + np.array([disturbance.torque(float(ti), qi, vi) for ti, qi, vi in zip(t, q, v, strict=True)])
    return SlowPlan(t, np.concatenate(ks), q, v, a, np.concatenate(us), tau, np.array(energy))

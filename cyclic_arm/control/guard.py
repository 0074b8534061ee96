r"""Safety of learning: check each planned interval against the limits before it runs.

Law (5) answers a measured error at once, and the measured q̈ includes B⁻¹d, so early
cycles can plan motions far outside the joint limits. :class:`LimitGuard` evaluates the
slow-level plan of the next interval,

    y(t) = e^{At} z_start + ∫₀ᵗ e^{A(t−s)} V λ(s) ds · w,   y = [q; q̇; q̈],

against the position, velocity and effort limits (torques τ = B q̈ + c by RNEA along the
plan, as at the end of Section 2). When the plan violates them it scales the update of
the control, w(s) = w_ref + s (w − w_ref), with w_ref the control last sent on the same
interval (the slow-model plan ν⁰ in the first cycle), by a line search s = 1/2, 1/4, …
until the plan is inside; if none is, it sends the tried w(s) that violates least
(s = 0 withholds the update). For law (5) with the start state on its target this is a
line search on E_k. The law then adopts the sent w (``UpdateLaw.applied``), so that its
integrators stay consistent with what the robot did. Each intervention is recorded.
The guard uses the robot model; the controller stays model-free.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import ConfigError
from ..robot import Robot
from ..slow.response import slow_states
from .cyclic import CyclicController

__all__ = ["GuardEvent", "LimitGuard"]


@dataclass(frozen=True)
class GuardEvent:
    """One intervention: cycle and interval (1-based), chosen step s, violations before/after.

    Violations are the largest excess over a limit, relative to that limit (0 = inside).
    """

    cycle: int
    interval: int
    step: float
    before: float
    after: float


@dataclass
class LimitGuard:
    """Line search on the update so that each planned interval respects the limits.

    Args:
        robot: the robot whose limits and dynamics (RNEA) the plan is checked against.
        margin: fraction of each limit the plan may use (1 = the URDF limits).
        samples: points per interval at which the plan is checked.
        max_halvings: line-search steps before the update is withheld (s = 0).
        check_effort: also check the torques along the plan.
    """

    robot: Robot
    margin: float = 1.0
    samples: int = 41
    max_halvings: int = 6
    check_effort: bool = True
    events: list[GuardEvent] = field(default_factory=list)
    _sent: dict[int, np.ndarray] = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        if not (np.isfinite(self.margin) and 0 < self.margin <= 1):
            raise ConfigError(f"must be in (0, 1], got {self.margin}", field="guard.margin")
        if self.samples < 2 or self.max_halvings < 0:
            raise ConfigError("samples must be >= 2 and max_halvings >= 0", field="guard")

    def violation(self, controller: CyclicController, k: int, z_start: np.ndarray, w: np.ndarray) -> float:
        """Largest relative excess over the limits along interval k's plan (≤ 0: inside)."""
        slow = controller.slow
        if slow.blocks[:3] != ("position", "velocity", "acceleration"):
            raise ConfigError(
                f"the guard needs a [q; q̇; q̈] slow model, got blocks {slow.blocks}", field="guard"
            )
        n = self.robot.nv
        delta = float(controller.cycle.durations[k])
        t = np.linspace(0.0, delta, self.samples)
        y = slow_states(slow.A, slow.V, controller.basis, delta, z_start, w, t)
        q, v, a = y[:, :n], y[:, n : 2 * n], y[:, 2 * n : 3 * n]
        lo, hi = self.robot.lower, self.robot.upper
        bounded = np.isfinite(lo) & np.isfinite(hi)  # a continuous joint has no position limit
        mid = np.where(bounded, 0.5 * (np.where(bounded, hi, 0.0) + np.where(bounded, lo, 0.0)), 0.0)
        half = np.where(bounded, 0.5 * (hi - np.where(bounded, lo, 0.0)) * self.margin, np.inf)
        worst = _excess(q - mid, half)
        worst = max(worst, _excess(v, self.robot.velocity_limit * self.margin))
        if self.check_effort:
            tau = np.array([self.robot.inverse_dynamics(qi, vi, ai) for qi, vi, ai in zip(q, v, a, strict=True)])
            worst = max(worst, _excess(tau, self.robot.effort_limit * self.margin))
        return worst

    def __call__(self, controller: CyclicController, h: int, k: int, z_start: np.ndarray, w: np.ndarray) -> np.ndarray:
        """The w to send for interval k of cycle h (0-based): ``w`` itself when it is safe."""
        if not controller.law.accepts_override:
            raise ConfigError(f"law {controller.law_name!r} cannot adopt a guarded plan", field="guard")
        ref = self._sent.get(k)
        if ref is None:
            ref = controller.design.nominal_controls()[k]
        before = self.violation(controller, k, z_start, w)
        chosen, after, step = w, before, 1.0
        if before > 0:
            tried = [(before, 1.0, w)]
            s = 1.0
            for _ in range(self.max_halvings):
                s *= 0.5
                ws = ref + s * (w - ref)
                tried.append((self.violation(controller, k, z_start, ws), s, ws))
                if tried[-1][0] <= 0:
                    break
            else:
                tried.append((self.violation(controller, k, z_start, ref), 0.0, ref))
            after, step, chosen = tried[-1] if tried[-1][0] <= 0 else min(tried, key=lambda x: x[0])
            controller.law.applied(k, z_start, chosen)
            self.events.append(GuardEvent(h + 1, k + 1, step, before, after))
        self._sent[k] = np.array(chosen, float)
        return chosen

    def report(self) -> dict[str, object]:
        """Summary of the interventions, for summary.json."""
        return {
            "acted": len(self.events),
            "events": [e.__dict__ for e in self.events],
        }


def _excess(x: np.ndarray, bound: np.ndarray) -> float:
    """max |x_j|/bound_j − 1 over the joints whose bound is finite and > 0 (−inf when none is).

    A continuous joint has no position limit (±inf) and some URDFs give a zero velocity or
    effort limit: such a joint has no bound to keep, rather than making the excess NaN.
    """
    bound = np.asarray(bound, float)
    usable = np.isfinite(bound) & (bound > 0)
    if not usable.any():
        return -np.inf
    ratio = np.abs(x[:, usable]) / bound[usable] - 1.0
    return float(np.max(ratio)) if np.all(np.isfinite(ratio)) else np.inf  # a non-finite plan is never safe


r"""Feasibility of a cycle on the slow solution, before any simulation (end of Section 2).

The applied torque and the one obtained by substituting the slow solution in (1) are
within an ε-approximation, so the torque feasibility of a cycle can be checked on the
slow plan (:mod:`cyclic_arm.analysis.plan`). :func:`check_plan` compares the plan's
positions, velocities and RNEA torques with the URDF's limits and reports, with the
condition numbers of P_k and the spectral radius of the slow closed loop, a
:class:`PlanReport`. A limit that is not finite or not positive (URDFs write 0 for
"unspecified") is not checked.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..budgets import check_plan_samples
from ..control.cyclic import CyclicController
from ..disturbance import Disturbance
from ..robot import Robot
from .plan import SlowPlan, slow_plan

__all__ = ["PlanReport", "Violation", "check_plan", "find_violations", "format_report"]

_UNIT = {"position": "rad", "velocity": "rad/s", "effort": "N m"}


@dataclass(frozen=True)
class Violation:
    """The worst excess of one quantity of one joint over one interval.

    Attributes:
        quantity: ``position``, ``velocity`` or ``effort``.
        joint: joint name; interval: 1-based interval.
        time: time within the cycle of the worst sample [s].
        value: the planned value there (q [rad], q̇ [rad/s] or τ [N m]).
        limit: the limit it exceeds (signed bound for position, magnitude otherwise).
        duration: time spent beyond the limit in the interval [s] (sample spacing).
    """

    quantity: str
    joint: str
    interval: int
    time: float
    value: float
    limit: float
    duration: float


@dataclass(frozen=True)
class PlanReport:
    """Outcome of :func:`check_plan`.

    Attributes:
        robot: robot name; joints: joint names.
        plan: the sampled slow solution.
        violations: every limit violation (empty when feasible).
        P_cond: condition numbers of P_k, one per interval.
        slow_radius: spectral radius of the slow closed loop of the chosen law.
        limits: quantity -> per-joint limit used (NaN when not checked).
    """

    robot: str
    joints: tuple[str, ...]
    plan: SlowPlan
    violations: tuple[Violation, ...]
    P_cond: tuple[float, ...]
    slow_radius: float
    limits: dict[str, np.ndarray]

    @property
    def feasible(self) -> bool:
        """No limit is exceeded and the slow closed loop is geometrically stable."""
        return not self.violations and self.slow_radius < 1.0


def _usable(lim: np.ndarray) -> np.ndarray:
    lim = np.asarray(lim, float).copy()
    lim[~(np.isfinite(lim) & (lim > 0))] = np.nan
    return lim


def find_violations(plan: SlowPlan, robot: Robot) -> list[Violation]:
    """All (quantity, joint, interval) groups of plan samples beyond the robot's limits."""
    names = robot.joint_names
    lower, upper = robot.lower, robot.upper
    vlim, elim = _usable(robot.velocity_limit), _usable(robot.effort_limit)
    out: list[Violation] = []
    for k in np.unique(plan.interval):
        sel = plan.interval == k
        t = plan.t[sel]
        dt = float(t[1] - t[0]) if t.size > 1 else 0.0
        checks = [
            ("position", plan.q[sel] - upper, plan.q[sel], upper),
            ("position", lower - plan.q[sel], plan.q[sel], lower),
            ("velocity", np.abs(plan.v[sel]) - vlim, plan.v[sel], vlim),
        ]
        if plan.tau is not None:
            checks.append(("effort", np.abs(plan.tau[sel]) - elim, plan.tau[sel], elim))
        for quantity, excess, vals, lim in checks:
            with np.errstate(invalid="ignore"):
                over = np.nan_to_num(excess, nan=-np.inf) > 0
            for j in np.flatnonzero(over.any(axis=0)):
                i = int(np.argmax(np.where(over[:, j], excess[:, j], -np.inf)))
                out.append(Violation(quantity, names[j], int(k) + 1, float(t[i]), float(vals[i, j]),
                                     float(lim[j]), float(over[:, j].sum() * dt)))
    return out


def check_plan(
    controller: CyclicController,
    robot: Robot,
    *,
    samples: int = 400,
    disturbance: Disturbance | None = None,
) -> PlanReport:
    """Check the slow plan of ``controller`` on ``robot`` against its limits.

    Args:
        controller: the cycle controller (law, basis, cycle).
        robot: the arm; its URDF gives the position, velocity and effort limits.
        samples: samples per interval of the slow solution.
        disturbance: a known part of d(t) [N m] the actuators must also deliver.

    Raises:
        ConfigError: intervals × samples over the plan budget
            (:func:`~cyclic_arm.budgets.check_plan_samples`), before any sample is taken.
    """
    check_plan_samples(controller.cycle.r, samples)
    plan = slow_plan(controller, robot, samples=samples, disturbance=disturbance)
    return PlanReport(
        robot=robot.name,
        joints=tuple(robot.joint_names),
        plan=plan,
        violations=tuple(find_violations(plan, robot)),
        P_cond=tuple(float(c) for c in controller.P_cond),
        slow_radius=controller.slow_radius(),
        limits={"velocity": _usable(robot.velocity_limit), "effort": _usable(robot.effort_limit)},
    )


def format_report(rep: PlanReport) -> str:
    """Human-readable report: per-joint trajectory summary, P_k, ρ, and the violations."""
    p = rep.plan
    lines = [f"slow plan of {rep.robot}: {int(p.interval.max()) + 1} intervals, period {p.t[-1]:.4g} s, "
             f"∫‖u‖² = {p.total_energy:.4g} rad²/s⁵"]
    head = (f"{'joint':<22} {'q min':>9} {'q max':>9} {'|q̇| peak':>9} {'limit':>7} "
            f"{'|q̈| peak':>10} {'|τ| peak':>10} {'limit':>8} {'use %':>7}")
    lines += [head, "-" * len(head)]
    tau_peak = p.peak("tau") if p.tau is not None else np.full(len(rep.joints), np.nan)
    v_peak, a_peak = p.peak("v"), p.peak("a")
    for j, name in enumerate(rep.joints):
        el, vl = rep.limits["effort"][j], rep.limits["velocity"][j]
        use = 100.0 * tau_peak[j] / el if np.isfinite(el) else np.nan
        lines.append(f"{name[:22]:<22} {p.q[:, j].min():>9.4f} {p.q[:, j].max():>9.4f} {v_peak[j]:>9.4f} "
                     f"{vl:>7.3g} {a_peak[j]:>10.4g} {tau_peak[j]:>10.4g} {el:>8.3g} {use:>7.1f}")
    lines.append("condition numbers of P_k: " + ", ".join(f"{c:.3g}" for c in rep.P_cond))
    stable = "stable" if rep.slow_radius < 1.0 else "NOT stable"
    lines.append(f"spectral radius of the slow closed loop: {rep.slow_radius:.6g} ({stable})")
    if rep.violations:
        lines.append(f"INFEASIBLE: {len(rep.violations)} limit violation(s) on the slow solution")
        vh = f"{'quantity':<9} {'joint':<22} {'int.':>4} {'t [s]':>8} {'value':>11} {'limit':>9} {'for [s]':>8}"
        lines += [vh, "-" * len(vh)]
        for v in rep.violations:
            lines.append(f"{v.quantity:<9} {v.joint[:22]:<22} {v.interval:>4} {v.time:>8.4f} {v.value:>11.4g} "
                         f"{v.limit:>9.4g} {v.duration:>8.4f}  [{_UNIT[v.quantity]}]")
    elif rep.slow_radius >= 1.0:
        lines.append("INFEASIBLE: the slow closed loop is not geometrically stable")
    else:
        lines.append("feasible: every planned position, velocity and torque is within the limits")
    return "\n".join(lines)

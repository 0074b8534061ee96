"""Side-by-side comparison of control bases: slow-solution indices and measured rate.

For each basis, on the same scenario: the slow-solution indices of the converged cycle
(:mod:`cyclic_arm.analysis.plan`) — ∫‖u‖², peak |τ| (RNEA), peak |q̇| — and the
convergence rate per cycle measured on the simulated robot
(:func:`cyclic_arm.analysis.rate.convergence_rate`). Section 2 suggests choosing λ_k by
such indices on the slow motion.

For the triple integrator the unconstrained minimum-energy input is a quadratic
polynomial per joint, so a Legendre basis of any degree ≥ 2 spent on minimum ∫‖u‖²
reproduces the ``min-energy`` input exactly: their rows agree to rounding.
"""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import Executor
from dataclasses import dataclass, replace

import numpy as np

from ..analysis.plan import slow_plan
from ..analysis.rate import convergence_rate
from ..scenario import Scenario, build, run_scenario

__all__ = ["BasisRow", "compare_bases", "format_bases", "simulate_rate"]


@dataclass(frozen=True)
class BasisRow:
    """One basis: max cond(P_k), ∫‖u‖² [rad²/s⁵], peak |τ| [N m], peak |q̇| [rad/s], rate, cycles to 1e-6 rad."""

    basis: str
    cond: float
    energy: float
    peak_torque: float
    peak_velocity: float
    rate: float
    cycles_to_tol: int | None
    diverged: bool


def simulate_rate(scenario: Scenario) -> tuple[float, int | None, bool]:
    """Simulate ``scenario``: (measured rate per cycle, cycles to 1e-6 rad, diverged)."""
    res = run_scenario(scenario, record=False)
    return convergence_rate(res), res.cycles_to(1e-6), bool(res.diverged)


def compare_bases(scenario: Scenario, bases: list[str], *, executor: Executor | None = None,
                  progress: Callable[[str], None] | None = None) -> list[BasisRow]:
    """Compare ``bases`` on ``scenario`` (the simulations may run on ``executor``).

    ``progress`` is called with the name of each stage as it starts (a plan per basis, then each
    simulation as the previous one completes), for a caller that shows what is under way.
    """
    say = progress if progress is not None else (lambda _text: None)
    scs = [replace(scenario, controller=replace(scenario.controller, basis=b)) for b in bases]
    plans = []
    for i, sc in enumerate(scs):
        say(f"slow plan of basis {bases[i]!r} ({i + 1}/{len(scs)})")
        built = build(sc)
        ctrl = built.controller
        plan = slow_plan(ctrl, built.robot, disturbance=built.disturbance)
        plans.append((max(ctrl.P_cond), plan))
    say(f"simulating the {len(scs)} bases (0/{len(scs)} done)")
    runs = executor.map(simulate_rate, scs) if executor is not None else map(simulate_rate, scs)
    sims = []
    for i, sim in enumerate(runs):  # in order: each result comes as soon as it and those before it are done
        sims.append(sim)
        say(f"simulating the {len(scs)} bases ({i + 1}/{len(scs)} done)")
    return [
        BasisRow(b, cond, plan.total_energy, float(np.max(plan.peak("tau"))), float(np.max(plan.peak("v"))), *sim)
        for b, (cond, plan), sim in zip(bases, plans, sims, strict=True)
    ]


def format_bases(rows: list[BasisRow]) -> str:
    """Markdown table of :func:`compare_bases` rows."""
    lines = ["| basis | max cond P_k | ∫‖u‖² [rad²/s⁵] | peak abs τ [N m] | peak abs q̇ [rad/s] | rate / cycle "
             "| cycles to 1e-6 rad |", "|" + "---|" * 7]
    for r in rows:
        c = "—" if r.cycles_to_tol is None else str(r.cycles_to_tol)
        rate = f"{r.rate:.3f}" + (" (diverged)" if r.diverged else "")
        lines.append(f"| {r.basis} | {r.cond:.3g} | {r.energy:.4g} | {r.peak_torque:.4g} | {r.peak_velocity:.4g} "
                     f"| {rate} | {c} |")
    return "\n".join(lines) + "\n"

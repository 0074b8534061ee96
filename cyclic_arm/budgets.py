"""The machine's budget for one run and for what is read back: memory [bytes] and integration steps.

:data:`DEFAULT_MAX_MEMORY` bytes and :data:`DEFAULT_MAX_STEPS` steps, overridable by the
environment variables ``CYCLIC_ARM_MAX_MEMORY`` [bytes] and ``CYCLIC_ARM_MAX_STEPS`` or by a
caller's keywords. On the ground floor, so that the simulator's run budget
(:mod:`cyclic_arm.sim.budget`) and the bound on what :meth:`~cyclic_arm.results.Results.load`
reads are one budget.
"""

from __future__ import annotations

import math
import os

from .checks import positive_number
from .errors import ConfigError

__all__ = ["DEFAULT_MAX_MEMORY", "DEFAULT_MAX_PLAN_SAMPLES", "DEFAULT_MAX_STEPS", "check_lifted", "check_plan_samples",
           "check_simulations", "format_bytes", "lifted_bytes", "limits"]

#: Memory a run may allocate by default: 2 GiB.
DEFAULT_MAX_MEMORY = 2 * 1024**3
#: Integration steps a run may take by default (about an hour of the compiled step).
DEFAULT_MAX_STEPS = 10**9

def format_bytes(n: float) -> str:
    """``n`` bytes in B, KiB, MiB, GiB or TiB, three significant digits."""
    if not math.isfinite(n):
        return "more than 1.8e308 B"
    for unit in ("B", "KiB", "MiB", "GiB"):
        if abs(n) < 1024:
            return f"{n:.3g} {unit}"
        n /= 1024
    return f"{n:.3g} TiB"


def _env(name: str, default: int) -> int:
    raw = os.environ.get(name)
    if raw is None or raw == "":
        return default
    try:
        val = float(raw)
    except ValueError:
        raise ConfigError(f"must be a number, got {raw!r}", field=name) from None
    return int(positive_number(val, name))


def limits(max_memory: float | None = None, max_steps: float | None = None) -> tuple[int, int]:
    """The memory [bytes] and step budgets: the keywords, else the environment, else the defaults."""
    mem = _env("CYCLIC_ARM_MAX_MEMORY", DEFAULT_MAX_MEMORY) if max_memory is None else max_memory
    stp = _env("CYCLIC_ARM_MAX_STEPS", DEFAULT_MAX_STEPS) if max_steps is None else max_steps
    return int(positive_number(mem, "max_memory")), int(positive_number(stp, "max_steps"))


def lifted_bytes(r: int, n: int) -> float:
    """Memory [bytes] of the lifted form of ``r`` points on ``n`` joints.

    About four dense (r·3n)² matrices of doubles (Γ, Φ, F, G; 3n slow-state columns per point).
    """
    return 4.0 * (float(r) * 3 * float(n)) ** 2 * 8


def check_lifted(r: int, n: int, *, field: str, max_memory: float | None = None) -> None:
    """Refuse ``r`` points on ``n`` joints whose lifted form would not fit the memory budget.

    Called before the work that produces the points (inverse kinematics of task-space positions
    takes about 6 ms a point), so that a cycle that cannot be built is refused at once.
    """
    mem, _ = limits(max_memory, None)
    need = lifted_bytes(r, n)
    if need > mem:
        raise ConfigError(f"{r} points need about {format_bytes(need)} for the lifted form, over the limit of "
                          f"{format_bytes(mem)} (set CYCLIC_ARM_MAX_MEMORY [bytes] to raise it)", field=field)


#: Samples of a slow plan (points × samples per interval) that ``check`` takes by default: each costs
#: an RNEA call, a frame Jacobian and its SVD (about 30 µs), and each point a pass of the ε scan.
DEFAULT_MAX_PLAN_SAMPLES = 2 * 10**5


def check_plan_samples(r: int, samples: int, *, max_samples: float | None = None) -> None:
    """Refuse a slow plan of ``r`` intervals × (``samples`` + 1) samples over the plan budget.

    The budget is :data:`DEFAULT_MAX_PLAN_SAMPLES`, or ``CYCLIC_ARM_MAX_PLAN_SAMPLES``, or
    ``max_samples``. The ConfigError names ``samples`` when the samples per interval outnumber the
    intervals, else ``cycle.points``.
    """
    top = _env("CYCLIC_ARM_MAX_PLAN_SAMPLES", DEFAULT_MAX_PLAN_SAMPLES) if max_samples is None else max_samples
    top = int(positive_number(top, "max_samples"))
    need = float(r) * (float(samples) + 1)
    if need > top:
        field = "samples" if float(samples) > float(r) else "cycle.points"
        raise ConfigError(f"{r} intervals × {int(samples) + 1} samples = {need:.3g} plan samples, over the limit of "
                          f"{top:.3g} (set CYCLIC_ARM_MAX_PLAN_SAMPLES to raise it)", field=field)


def check_simulations(runs: float, steps_each: float, *, field: str, max_steps: float | None = None) -> None:
    """Refuse ``runs`` simulations of ``steps_each`` integration steps each over the step budget.

    A study of many runs (levels × samples of ``region``) is one piece of work: its steps together
    may take the budget of one run, :data:`DEFAULT_MAX_STEPS` or ``CYCLIC_ARM_MAX_STEPS``.
    """
    _, top = limits(None, max_steps)
    need = float(runs) * float(steps_each)
    if need > top:
        raise ConfigError(f"{float(runs):.3g} simulations of {float(steps_each):.3g} steps each need {need:.3g} steps, "
                          f"over the limit of {top:.3g} (set CYCLIC_ARM_MAX_STEPS to raise it)", field=field)

"""The resource budget of a run, estimated before anything is allocated.

A run stores r·N doubles of per-cycle data per cycle (states, torques, controls), keeps
per interval a step buffer of (ns + 1)·width doubles (ns = δ/dt steps, width the state
and torque columns of a step), and, when recording, (t, q, q̇, f) every ``record_every``
steps (and q̈, χ, r^t, d on a surface), twice: the recorded parts and the trajectory assembled
from them are in memory together at the end of the run. It integrates cycles·Σ ns steps.
A setting that would exceed the budget (a tiny dt, a huge number of cycles or points) is
refused up front with the estimate and the limit, instead of running out of memory or
running for days.

The budget is :data:`DEFAULT_MAX_MEMORY` bytes and :data:`DEFAULT_MAX_STEPS` steps,
overridable by the environment variables ``CYCLIC_ARM_MAX_MEMORY`` [bytes] and
``CYCLIC_ARM_MAX_STEPS``, or by the ``max_memory`` / ``max_steps`` keywords.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from ..budgets import DEFAULT_MAX_MEMORY, DEFAULT_MAX_STEPS, format_bytes, limits
from ..errors import ConfigError

__all__ = ["DEFAULT_MAX_MEMORY", "DEFAULT_MAX_STEPS", "Budget", "check_run", "format_bytes", "limits"]

_DOUBLE = 8


@dataclass(frozen=True)
class Budget:
    """What a run needs: ``memory`` [bytes] and ``steps`` (integration steps)."""

    memory: float
    steps: float
    buffers: float = 0.0
    cycle_steps: float = 0.0


def estimate(*, cycles: float, r: int, state_width: int, n: int, p: int, steps: Sequence[int], width: int,
             record: bool = False, record_every: int = 10) -> Budget:
    """The memory [bytes] and steps of a run, from its sizes alone (nothing is allocated).

    Args:
        cycles: cycles to run.
        r: points per cycle.
        state_width: columns of z (N).
        n: joints.
        p: control parameters per interval.
        steps: steps per interval (ns).
        width: columns of a step buffer row (state and torque).
        record: whether the trajectory is kept.
        record_every: decimation of the recorded trajectory [steps].
    """
    per_cycle = r * (state_width + n + p + 1) * _DOUBLE
    max_ns = max(steps) if len(steps) else 0
    buffers = (max_ns + 1) * (width + 5 * n + 1) * _DOUBLE  # step rows, time grid, feed-forward, torque, temporaries
    total_steps = float(cycles) * float(sum(steps))
    # a sample holds t, q, q̇ and f; on a surface (m = width − 3n constraint rows) also q̈, χ, r^t and d
    m = max(width - 3 * n, 0)
    per_sample = (1 + 3 * n) if m == 0 else (1 + 6 * n + m)
    # the recorded parts and the copy that assembles them into one trajectory exist together
    traj = 2 * total_steps / max(1, record_every) * per_sample * _DOUBLE if record else 0.0
    # the recording is cut at a quarter of the budget (sim/core.py record_cap): parts and copy, half of it
    traj = min(traj, 2 * (limits()[0] // 4))
    return Budget(memory=float(cycles) * per_cycle + buffers + traj, steps=total_steps, buffers=buffers,
                  cycle_steps=float(sum(steps)))


def check_run(need: Budget, *, max_memory: float | None = None, max_steps: float | None = None) -> None:
    """Refuse a run whose estimate exceeds the budget.

    The buffers of one interval, allocated at once, may take an eighth of the memory
    budget (a tiny dt makes them huge long before the run is long). The ConfigError names
    ``simulation.dt`` when those buffers or one cycle's steps alone are over the limit,
    else ``simulation.cycles``.
    """
    mem, stp = limits(max_memory, max_steps)
    if need.buffers > mem / 8:
        raise ConfigError(f"one interval's step buffers need about {format_bytes(need.buffers)}, over the limit of "
                          f"{format_bytes(mem / 8)} (an eighth of the memory budget; set CYCLIC_ARM_MAX_MEMORY "
                          "[bytes] to raise it, or choose a larger dt)", field="simulation.dt")
    if need.memory > mem:
        field = "simulation.cycles"
        raise ConfigError(f"the run needs about {format_bytes(need.memory)} of memory, over the limit of "
                          f"{format_bytes(mem)} (set CYCLIC_ARM_MAX_MEMORY [bytes] to raise it)", field=field)
    if need.steps > stp:
        field = "simulation.dt" if need.cycle_steps > stp else "simulation.cycles"
        count = f"{need.steps:.3g}" if math.isfinite(need.steps) else "more than 1.8e308"
        raise ConfigError(f"the run needs about {count} integration steps, over the limit of {stp:.3g} "
                          "(set CYCLIC_ARM_MAX_STEPS to raise it)", field=field)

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

__all__ = ["DEFAULT_MAX_MEMORY", "DEFAULT_MAX_STEPS", "format_bytes", "limits"]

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

r"""The run contract: :class:`RunOptions`, the settings of one run on any plant, validated once.

``RunOptions`` is what Drake's ``SimulatorConfig`` is to its ``Simulator``: plain settings,
checked when they are built, the same for the free and the constrained arm and for every
plant. The scenario's ``[simulation]`` table maps onto it key by key (``eps`` comes from
``[controller]``). What depends on the robot or the cycle (the number of joints in ``q0``,
dt dividing every δ_k, the memory budget) is checked by :func:`~.run.prepare_run`, once, for
every plant.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from ..checks import count, is_number, positive_number, string
from ..errors import ConfigError
from .core import DivergenceRule

__all__ = ["RunOptions"]


def _values(val: Any, fld: str) -> tuple[float, ...] | None:
    """A read-only tuple of finite numbers, or None (the length is checked against the robot later)."""
    if val is None:
        return None
    if isinstance(val, (str, bytes)) or is_number(val):
        raise ConfigError(f"must be a list of finite numbers, got {type(val).__name__} {val!r}", field=fld)
    try:
        arr = np.array(val, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"must be a list of finite numbers, got {val!r}", field=fld) from None
    if arr.ndim != 1 or not np.all(np.isfinite(arr)):
        raise ConfigError("must be a list of finite numbers", field=fld)
    return tuple(float(x) for x in arr)


def _budget(val: Any, fld: str) -> float | None:
    return None if val is None else positive_number(val, fld)


@dataclass(frozen=True)
class RunOptions:
    r"""How one run goes, on any plant: cycles, ε, dt, the start, recording, the divergence rule, budgets.

    Attributes:
        cycles: cycles to run.
        eps: ε of the inner loop f = −(1/ε)(q̇ − η) [rad/(N m s)]: its gain is 1/ε.
        dt: integration step or tick [s]; it must divide every δ_k.
        q0: the start configuration [rad] (at rest); default the last point plus ``initial_offset``.
        initial_offset: offset of the start from the last point [rad] when ``q0`` is not given.
        initial_force: normal force χ₀ [N] a constrained arm presses with at the start (default χ_r^d).
        start_in_equilibrium: start with the torque that holds the arm at rest, c(q0, 0) + d(0)
            (− J'χ₀ on a surface); False starts a free arm from zero torque.
        record: keep the trajectory (t, q, q̇, f; on a surface also χ).
        record_every: decimation of the recorded trajectory [steps].
        divergence_bound: ``bound`` of the :class:`~.loop.DivergenceRule` [rad].
        divergence_growth: its ``growth`` [1].
        step: the step loop of our plant, "auto" or a name of :data:`~cyclic_arm.sim.steps.STEPS`.
        max_memory: memory the run may need [bytes] (default 2 GiB or ``CYCLIC_ARM_MAX_MEMORY``).
        max_steps: integration steps the run may take (default 10⁹ or ``CYCLIC_ARM_MAX_STEPS``).
        guard: called as ``guard(controller, h, k, z_start, w)`` before interval k of cycle h
            (0-based) and returns the w to send (e.g. :class:`~cyclic_arm.control.LimitGuard`).
        progress: called as ``progress(done, cycles)`` after each cycle.

    Raises:
        ConfigError: a bad value, naming its field (``simulation.<name>``).
    """

    cycles: int = 40
    eps: float = 1e-3
    dt: float = 1e-3
    q0: tuple[float, ...] | None = None
    initial_offset: tuple[float, ...] | None = None
    initial_force: tuple[float, ...] | None = None
    start_in_equilibrium: bool = True
    record: bool = False
    record_every: int = 10
    divergence_bound: float = 50.0
    divergence_growth: float = 10.0
    step: str = "auto"
    max_memory: float | None = None
    max_steps: float | None = None
    guard: Callable[[Any, int, int, np.ndarray, np.ndarray], np.ndarray] | None = None
    progress: Callable[[int, int], None] | None = None

    def __post_init__(self) -> None:
        cycles = self.cycles
        integral = is_number(cycles) and (isinstance(cycles, (int, np.integer)) or
                                          (np.isfinite(cycles) and int(cycles) == cycles))
        if not (integral and cycles >= 1):
            raise ConfigError(f"cycles must be a positive integer, got {cycles}", field="simulation.cycles")
        norm = {
            "cycles": int(cycles),
            "eps": positive_number(self.eps, "controller.eps"),
            "q0": _values(self.q0, "simulation.q0"),
            "initial_offset": _values(self.initial_offset, "simulation.initial_offset"),
            "initial_force": _values(self.initial_force, "simulation.initial_force"),
            "record_every": count(self.record_every, "record_every", unit="steps"),
            "step": string(self.step, "simulation.step"),
            "max_memory": _budget(self.max_memory, "simulation.max_memory"),
            "max_steps": _budget(self.max_steps, "simulation.max_steps"),
        }
        if not is_number(self.dt):
            raise ConfigError(f"dt must be a number [s], got {type(self.dt).__name__} {self.dt!r}",
                              field="simulation.dt")
        if not (np.isfinite(self.dt) and self.dt > 0):
            raise ConfigError(f"dt must be finite and > 0 s, got {self.dt}", field="simulation.dt")
        norm["dt"] = float(self.dt)
        for name in ("start_in_equilibrium", "record"):
            val = getattr(self, name)
            if not isinstance(val, (bool, np.bool_)):
                raise ConfigError(f"must be true or false, got {type(val).__name__} {val!r}",
                                  field=f"simulation.{name}")
            norm[name] = bool(val)
        for name in ("guard", "progress"):
            val = getattr(self, name)
            if val is not None and not callable(val):
                raise ConfigError(f"must be callable or None, got {type(val).__name__}", field=name)
        for name, val in norm.items():
            object.__setattr__(self, name, val)
        _ = self.divergence  # the rule checks its own values

    @property
    def divergence(self) -> DivergenceRule:
        """The :class:`~.loop.DivergenceRule` of ``divergence_bound`` and ``divergence_growth``."""
        return DivergenceRule(bound=self.divergence_bound, growth=self.divergence_growth)

    def replace(self, **changes: Any) -> RunOptions:
        """A copy with ``changes``, validated again."""
        valid = {f.name for f in fields(self)}
        for key in changes:
            if key not in valid:
                raise ConfigError(f"RunOptions has no field {key!r}; valid: {', '.join(sorted(valid))}",
                                  field=key)
        return RunOptions(**{**{f.name: getattr(self, f.name) for f in fields(self)}, **changes})

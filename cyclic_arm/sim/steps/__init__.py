"""Step loops, one registry: which loop integrates a closed loop, and the one function that chooses.

    kind     names, in the order "auto" tries them
    free     "native" (C++), "python" (the reference)
    hybrid   "native" (C++), "shared-surface", "general" (the reference)

"auto" takes the first step of the kind that applies to the problem and can run here (a
compiled step needs its kernel: see :func:`cyclic_arm.native.auto_kernel`). Every step
equals its ``reference`` to rounding (tested in ``tests/contracts``). A new step is one
module with a :class:`~.base.Step` subclass, added to :data:`STEPS`.
"""

from __future__ import annotations

from ...errors import ConfigError
from .base import FreeProblem, Grid, HybridProblem, Step
from .free import PythonFreeStep
from .free_native import NativeFreeStep
from .hybrid import GeneralHybridStep
from .shared import SharedSurfaceStep
from .shared_native import NativeSharedSurfaceStep

__all__ = ["STEPS", "FreeProblem", "GeneralHybridStep", "Grid", "HybridProblem", "NativeFreeStep",
           "NativeSharedSurfaceStep", "PythonFreeStep", "SharedSurfaceStep", "Step", "make_step", "step_names"]

#: kind -> the steps of that kind, fastest first; the last one is the reference that always applies.
STEPS: dict[str, tuple[type[Step], ...]] = {
    "free": (NativeFreeStep, PythonFreeStep),
    "hybrid": (NativeSharedSurfaceStep, SharedSurfaceStep, GeneralHybridStep),
}


def step_names(kind: str) -> tuple[str, ...]:
    """The values ``step=...`` takes for problems of ``kind``: "auto", then the registered names."""
    return ("auto", *(cls.name for cls in STEPS[kind]))


def make_step(name: str, problem: FreeProblem | HybridProblem) -> Step:
    """The step ``name`` for ``problem`` ("auto": the first that applies and can run here).

    Raises:
        ConfigError: an unknown name, or a step that does not apply to the problem (field ``step``).
        NativeBuildError: a compiled step named explicitly whose kernel cannot be built here.
    """
    family = STEPS[problem.kind]
    valid = step_names(problem.kind)
    if name not in valid:
        raise ConfigError(f"unknown step {name!r}; valid: {', '.join(valid)}", field="step")
    if name == "auto":
        for cls in family:
            if cls.refusal(problem) is None and cls.available():
                return cls(problem)
        raise AssertionError("the reference step of a family always applies")  # pragma: no cover
    cls = next(c for c in family if c.name == name)
    reason = cls.refusal(problem)
    if reason is not None:
        raise ConfigError(f"the {name} step {reason}; use step 'auto' or '{family[-1].name}'", field="step")
    return cls(problem)

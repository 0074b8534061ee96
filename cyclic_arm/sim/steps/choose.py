"""Which step integrates the hybrid closed loop: ``simulate_hybrid(step=...)``.

    "auto"            the fastest step that applies: "native", else "shared-surface", else "general"
    "native"          :class:`~cyclic_arm.hybrid_step_native.NativeSharedSurfaceIntegrator` (C++ loop)
    "shared-surface"  :class:`~cyclic_arm.hybrid_step_shared.SharedSurfaceIntegrator` (its Python reference)
    "general"         :class:`~cyclic_arm.hybrid_step.HybridIntervalIntegrator` (any surfaces, disturbances)

The shared-surface steps apply when the controller's surface is the true one, m = 1, the
surface is an affine frame constraint and ε ≠ 1, with no state-dependent disturbance or
tangential reaction. All give the same results up to rounding (tested). "auto" uses the
native step unless ``$CYCLIC_ARM_NATIVE`` is 0/off, or its build fails here (then it warns
once and uses the Python step; see :func:`cyclic_arm.native.auto_kernel`).
"""

from __future__ import annotations

import numpy as np

from ... import native
from ...constraint.base import Constraint
from ...errors import ConfigError
from .hybrid import HybridIntervalIntegrator
from .shared_native import NativeSharedSurfaceIntegrator
from .shared import SharedSurfaceIntegrator
from ...robot import Robot

__all__ = ["STEPS", "make_integrator"]

#: Values of ``simulate_hybrid(step=...)``.
STEPS = ("auto", "native", "shared-surface", "general")


def make_integrator(step: str, robot: Robot, true: Constraint, model: Constraint, independent: np.ndarray, *,
                    state_disturbance: bool, tangential: bool, eps: float, dt: float, alpha: float,
                    chart_limit: float, side: float, projection_tol: float) -> HybridIntervalIntegrator:
    """The integrator ``step`` names (see the module docstring).

    Raises:
        ConfigError: an unknown ``step``, or "native" / "shared-surface" where they do not apply.
        NativeBuildError: ``step="native"`` and the kernel cannot be built here.
    """
    if step not in STEPS:
        raise ConfigError(f"unknown step {step!r}; valid: {', '.join(STEPS)}", field="step")
    options = {"eps": eps, "dt": dt, "alpha": alpha, "chart_limit": chart_limit, "side": side,
               "projection_tol": projection_tol}
    shared = step != "general" and SharedSurfaceIntegrator.applies(
        robot, true, model, eps=eps, state_disturbance=state_disturbance, tangential=tangential)
    if step in ("native", "shared-surface") and not shared:
        raise ConfigError(f"the {step} step needs the controller's surface to be the true one, one affine frame "
                          "constraint (m = 1) of this robot, eps != 1, and no state-dependent disturbance or "
                          "tangential reaction; use step 'auto' or 'general'", field="step")
    if step == "native" or (step == "auto" and shared and native.auto_kernel("steps") is not None):
        return NativeSharedSurfaceIntegrator(robot, true, model, independent, **options)
    if shared:
        return SharedSurfaceIntegrator(robot, true, model, independent, **options)
    return HybridIntervalIntegrator(robot, true, model, independent, **options)

r"""The free-arm step loop compiled, and which loop ``simulate(step=...)`` runs.

    "auto"    the native loop where it applies and builds, else the Python one
    "native"  :class:`NativeIntervalIntegrator`: the loop of ``cyclic_arm/native/steps.cpp``
    "python"  :class:`~cyclic_arm.integrator.IntervalIntegrator`, the reference

The native loop applies in :class:`~cyclic_arm.integrator.IntervalIntegrator`'s common case:
scalar damping D, no sampled position loop (K_p), no state-dependent disturbance. Per step
it makes the Python loop's one ``aba`` call, on the same ``pin.Model`` and ``pin.Data``,
and its two Euler updates, all in one C++ call per interval; the two agree to rounding
(tested). "auto" falls back to Python, warning once, when the kernel cannot be built here
(:func:`cyclic_arm.native.auto_kernel`).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ... import native
from ...disturbance import Disturbance
from ...errors import ConfigError, SimulationError
from ...inner import InnerLoop
from .free import IntervalIntegrator

__all__ = ["STEPS", "NativeIntervalIntegrator", "make_stepper", "native_applies"]

#: Values of ``simulate(step=...)``.
STEPS = ("auto", "native", "python")


def native_applies(inner: InnerLoop, *, state_disturbance: bool) -> bool:
    """Whether the native loop can run ``inner``: scalar damping, no K_p, no per-step disturbance."""
    damping = np.atleast_1d(np.asarray(inner.damping, float))
    return inner.position_gain is None and not state_disturbance and bool(np.all(damping == damping[0]))


class NativeIntervalIntegrator(IntervalIntegrator):
    """:class:`~cyclic_arm.integrator.IntervalIntegrator` with its step loop in C++ (same arguments).

    Raises:
        NativeBuildError: the kernel cannot be built here.
        ConfigError: ``inner`` has per-joint damping or a sampled position loop.
    """

    step_name = "native"

    def __init__(self, model: pin.Model, inner: InnerLoop, dt: float, n: int) -> None:
        kernel = native.kernel("steps")
        super().__init__(model, inner, dt, n)
        if not native_applies(inner, state_disturbance=False):
            raise ConfigError("the native step needs a scalar damping and no sampled position loop; use step "
                              "'python'", field="step")
        self._kernel = kernel.FreeStep(self.model, self.data, float(self.damping[0]), self.dt)

    def run(self, x: np.ndarray, b: np.ndarray, *, t0: float, step0: int,
            disturbance: Disturbance | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """As :meth:`IntervalIntegrator.run`; ``b`` is only read.

        Raises:
            SimulationError: a state-dependent ``disturbance``, or ``b`` of the wrong shape.
        """
        if disturbance is not None:
            raise SimulationError("the native step takes only time-only disturbances (folded into b); use "
                                  "step 'python'", field="step")
        ns = b.shape[0]
        if b.shape != (ns, self.n) or x.shape != (2 * self.n,):
            raise SimulationError(f"b must be (ns, {self.n}) and x ({2 * self.n},); got {b.shape}, {x.shape}")
        X = self.buffer(ns)
        self._kernel.run(np.ascontiguousarray(b, float), x, X)
        return X, np.zeros((ns, self.n)), np.array(self.data.ddq)


def make_stepper(step: str, model: pin.Model, inner: InnerLoop, dt: float, n: int, *,
                 state_disturbance: bool) -> IntervalIntegrator:
    """The integrator ``step`` names (see the module docstring).

    Raises:
        ConfigError: an unknown ``step``, or "native" where it does not apply.
        NativeBuildError: ``step="native"`` and the kernel cannot be built here.
    """
    if step not in STEPS:
        raise ConfigError(f"unknown step {step!r}; valid: {', '.join(STEPS)}", field="step")
    applies = native_applies(inner, state_disturbance=state_disturbance)
    if step == "native" and not applies:
        raise ConfigError("the native step needs a scalar damping, no sampled position loop and no "
                          "state-dependent disturbance; use step 'auto' or 'python'", field="step")
    if step == "native" or (step == "auto" and applies and native.auto_kernel("steps") is not None):
        return NativeIntervalIntegrator(model, inner, dt, n)
    return IntervalIntegrator(model, inner, dt, n)

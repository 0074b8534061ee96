r"""The free-arm step compiled: the loop of :class:`~.free.PythonFreeStep` in one C++ call per interval.

It applies in the reference's common case: scalar damping D, no sampled position loop (K_p),
no state-dependent disturbance. Per step it makes the reference's one ``aba`` call, on the
same ``pin.Model`` and ``pin.Data``, and its two Euler updates (``cyclic_arm/native/steps.cpp``);
the two agree to rounding (tested).
"""

from __future__ import annotations

import numpy as np

from ...errors import SimulationError
from .base import Compiled, FreeProblem, Grid
from .free import PythonFreeStep

__all__ = ["NativeFreeStep"]


class NativeFreeStep(Compiled, PythonFreeStep):
    """:class:`~.free.PythonFreeStep` with its loop in C++; ``grid.u`` is only read.

    Raises:
        NativeBuildError: the kernel cannot be built here.
    """

    name = "native"
    reference = "python"

    @classmethod
    def refusal(cls, problem: FreeProblem) -> str | None:
        """It needs a scalar damping, no sampled position loop and no state-dependent disturbance."""
        damping = np.atleast_1d(np.asarray(problem.inner.damping, float))
        if problem.inner.position_gain is not None or problem.disturbance is not None or \
                not bool(np.all(damping == damping[0])):
            return "needs a scalar damping, no sampled position loop and no state-dependent disturbance"
        return None

    def __init__(self, problem: FreeProblem) -> None:
        kernel = self.kernel()  # first, so that a missing toolchain costs no set-up
        super().__init__(problem)
        self._kernel = kernel.FreeStep(self.model, self.data, float(self.damping[0]), self.dt)

    def run(self, grid: Grid) -> np.ndarray:
        """As :meth:`PythonFreeStep.run`.

        Raises:
            SimulationError: ``grid.u`` of the wrong shape.
        """
        b = grid.u
        ns = b.shape[0]
        if b.shape != (ns, self.n):
            raise SimulationError(f"the grid must be (ns, {self.n}); got {b.shape}")
        X = self.buffer(ns)
        self._kernel.run(np.ascontiguousarray(b, float), self.x, X)
        self.held = np.zeros((ns, self.n))
        self.acceleration = np.array(self.data.ddq)
        return X[1:]

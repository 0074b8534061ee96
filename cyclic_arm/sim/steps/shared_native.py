r"""The shared-surface hybrid step, compiled: one C++ call per interval.

:class:`~.shared.SharedSurfaceStep` runs law (10) on the
constrained dynamics (7) with 5 Pinocchio calls and about 18 vector operations per step,
each a Python-to-C++ crossing that costs about as much as the arithmetic of a 2-DOF arm.
:class:`NativeSharedSurfaceStep` runs the same steps, in the same order and with the
same Pinocchio functions (``computeFrameJacobian``, ``computeAllTerms``,
``getFrameClassicalAcceleration``, ``forwardDynamics``) on the same ``pin.Model`` and
``pin.Data``, inside one call of the kernel ``cyclic_arm/native/steps.cpp`` per
interval. The Python step stays the reference: the tests hold the two equal to rounding.
"""

from __future__ import annotations

import numpy as np

from ...errors import LeftChartError
from .base import Compiled, Grid, HybridProblem
from .shared import SharedSurfaceStep

__all__ = ["NativeSharedSurfaceStep"]


class NativeSharedSurfaceStep(Compiled, SharedSurfaceStep):
    """:class:`~.shared.SharedSurfaceStep` with its step loop in C++.

    Raises :class:`~cyclic_arm.errors.NativeBuildError` when the kernel cannot be built here.
    """

    name = "native"
    reference = "shared-surface"

    def __init__(self, problem: HybridProblem) -> None:
        kernel = self.kernel()  # first, so that a missing toolchain costs no set-up
        super().__init__(problem)
        tk = self.true
        offsets = {name: s.start for name, s in self.slices.items()}
        self._kernel = kernel.SharedStep(self.model, self.data, int(tk.frame_id), np.ascontiguousarray(tk.a0, float),
                                         float(tk.b0), int(self.dep[0]), float(self.k), float(self.dt),
                                         float(self.alpha), float(self.side * self.chart_limit), float(self.tol),
                                         offsets, int(self.x.size))

    def run(self, grid: Grid) -> np.ndarray:
        """As :meth:`SharedSurfaceStep.run`; ``grid.u`` is only read.

        Raises:
            LeftChartError: J_D left the chart (the rows before that step are filled).
            SimulationError: grids of the wrong shape.
        """
        self.check_run(grid)
        kuz, kuc, dgrid, record = grid.u, grid.uc, grid.d, grid.record
        X = self.buffer(kuz.shape[0])
        grids = [np.ascontiguousarray(g, float) for g in (kuz, kuc)]
        d = None if dgrid is None else np.ascontiguousarray(dgrid, float)
        left, viol, defect, nproj = self._kernel.run(grids[0], grids[1], d, bool(record), self.x, X)
        self.max_violation = max(self.max_violation, viol)
        self.max_defect = max(self.max_defect, defect)
        self.projections += nproj
        if left >= 0:
            raise LeftChartError(self.x[self.slices["q"]])
        return X

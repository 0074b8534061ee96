r"""The shared-surface hybrid step, compiled: one C++ call per interval.

:class:`~cyclic_arm.hybrid_step_shared.SharedSurfaceIntegrator` runs law (10) on the
constrained dynamics (7) with 5 Pinocchio calls and about 18 vector operations per step,
each a Python-to-C++ crossing that costs about as much as the arithmetic of a 2-DOF arm.
:class:`NativeSharedSurfaceIntegrator` runs the same steps, in the same order and with the
same Pinocchio functions (``computeFrameJacobian``, ``computeAllTerms``,
``getFrameClassicalAcceleration``, ``forwardDynamics``) on the same ``pin.Model`` and
``pin.Data``, inside one call of the kernel ``cyclic_arm/native/steps.cpp`` per
interval. The Python step stays the reference: the tests hold the two equal to rounding.
"""

from __future__ import annotations

import numpy as np

from ... import native
from ...constraint.base import Constraint
from ...constraint.reaction import TangentialReaction
from ...disturbance import Disturbance
from .hybrid import LeftChartError
from .shared import SharedSurfaceIntegrator
from ...robot import Robot

__all__ = ["NativeSharedSurfaceIntegrator"]


class NativeSharedSurfaceIntegrator(SharedSurfaceIntegrator):
    """:class:`~cyclic_arm.hybrid_step_shared.SharedSurfaceIntegrator` with its step loop in C++.

    Takes the same arguments; raises :class:`~cyclic_arm.errors.NativeBuildError` when the
    kernel cannot be built here, and :class:`~cyclic_arm.errors.ConfigError` where
    :meth:`applies` is False.
    """

    step_name = "native"

    def __init__(self, robot: Robot, true: Constraint, model: Constraint, independent: np.ndarray, *,
                 eps: float, dt: float, alpha: float, chart_limit: float, side: float,
                 projection_tol: float) -> None:
        kernel = native.kernel("steps")  # first, so that a missing toolchain costs no set-up
        super().__init__(robot, true, model, independent, eps=eps, dt=dt, alpha=alpha, chart_limit=chart_limit,
                         side=side, projection_tol=projection_tol)
        tk = self.true
        offsets = {name: s.start for name, s in self.slices.items()}
        self._kernel = kernel.SharedStep(self.model, self.data, int(tk.frame_id), np.ascontiguousarray(tk.a0, float),
                                         float(tk.b0), int(self.dep[0]), float(self.k), float(self.dt),
                                         float(self.alpha), float(self.side * self.chart_limit), float(self.tol),
                                         offsets, int(self.x.size))

    def run(self, kuz: np.ndarray, kuc: np.ndarray, dgrid: np.ndarray | None, t0: float,
            disturbance: Disturbance | None, tangential: TangentialReaction | None, record: bool) -> np.ndarray:
        """As :meth:`SharedSurfaceIntegrator.run`; ``kuz`` is only read.

        Raises:
            LeftChartError: J_D left the chart (the rows before that step are filled).
            SimulationError: a state-dependent disturbance or tangential reaction, or grids of
                the wrong shape.
        """
        self.check_run(kuz, kuc, dgrid, disturbance, tangential)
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

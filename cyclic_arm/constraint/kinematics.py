r"""A constraint evaluated at every simulation step, into preallocated buffers.

The hybrid simulator needs v(q) [m] and ∂v/∂q [m/rad] twice per step (before the step,
and after it for the Newton projection) and the drift (d/dt ∂v/∂q)·q̇ [m/s²] once.
:func:`surface_kinematics` returns an evaluator of one of two kinds:

* for a frame constraint with an affine φ (plane, line; :meth:`FrameConstraint.affine`)
  on the simulated model, one ``computeFrameJacobian`` gives p(q) and J_p, and the drift
  A p̈₀ is read from the simulator's own ``computeAllTerms(q, q̇)`` on the same
  ``pin.Data`` (no kinematics pass of its own);
* otherwise it calls the :class:`~cyclic_arm.constraint.Constraint` methods.

:meth:`SurfaceKinematics.at` writes v(q) into ``val`` (m,) and ∂v/∂q into an array the
caller passes, so the simulator can keep the Jacobian it needs inside its own state.

Both give the same values as ``value_jacobian`` and ``drift`` up to rounding.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from scipy.linalg.blas import ddot

from .base import Constraint
from .frames import FrameConstraint

__all__ = ["AffineFrameKinematics", "SurfaceKinematics", "surface_kinematics"]

_LWA = pin.LOCAL_WORLD_ALIGNED


class SurfaceKinematics:
    """Generic evaluator: v(q), ∂v/∂q and the drift from the constraint's own methods.

    Args:
        constraint: the surface.

    Attributes:
        val: v(q) (m,) [m] at the last :meth:`at`.
    """

    #: True when :meth:`drift` reads the kinematics that the caller computed on the shared data.
    shares_data = False

    def __init__(self, constraint: Constraint) -> None:
        self.constraint = constraint
        self.m, self.n = constraint.m, constraint.n
        self.val = np.zeros(self.m)

    def at(self, q: np.ndarray, jac: np.ndarray) -> float:
        """Fill ``val`` with v(q) and ``jac`` (m, n) with ∂v/∂q at q [rad]; return max |v(q)| [m]."""
        val, jq = self.constraint.value_jacobian(q)
        self.val[:] = val
        jac[:] = jq
        return float(np.abs(self.val).max())

    def drift(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """(d/dt ∂v/∂q)·q̇ at (q, q̇ = v), shape (m,) [m/s²]."""
        return np.asarray(self.constraint.drift(q, v), float).reshape(self.m)


class AffineFrameKinematics(SurfaceKinematics):
    """v = A p(q) − b for a frame point p, on a ``pin.Data`` shared with the simulator.

    :meth:`drift` assumes that ``computeAllTerms(model, data, q, v)`` (or
    ``forwardKinematics(model, data, q, v, 0)``) was called on ``data`` after :meth:`at`.

    Attributes:
        frame_id: the frame's index in the model.
        point: p(q) [m], a live view of ``data.oMf[frame_id].translation``.
        a0, b0: (m = 1) the row of A and b: v = a0·p − b0.
        a6: [a0, 0, 0, 0], which picks a0·J_p out of the 6×n frame Jacobian.
    """

    shares_data = True

    def __init__(self, constraint: FrameConstraint, model: pin.Model, data: pin.Data) -> None:
        super().__init__(constraint)
        A, b = constraint.affine()
        self.A = np.ascontiguousarray(A, float)
        self.b = np.asarray(b, float).reshape(self.m)
        self._A6 = np.hstack([self.A, np.zeros((self.m, 3))])  # picks the linear rows of the 6×n Jacobian
        self._model, self._data, self.frame_id = model, data, constraint.frame_index
        self.point = data.oMf[self.frame_id].translation  # a live view of data.oMf[fid]
        self._m1 = self.m == 1
        self.a0, self.b0 = self.A[0].copy(), float(self.b[0])
        self.a6 = self._A6[0].copy()
        self._drift = np.zeros(self.m)

    def at(self, q: np.ndarray, jac: np.ndarray) -> float:
        """Fill ``val`` and ``jac`` from one ``computeFrameJacobian`` at q; return max |v(q)| [m]."""
        jp = pin.computeFrameJacobian(self._model, self._data, q, self.frame_id, _LWA)  # also sets oMf[fid]
        np.dot(self._A6, jp, out=jac)
        if self._m1:
            val = ddot(self.a0, self.point) - self.b0
            self.val[0] = val
            return abs(val)
        np.dot(self.A, self.point, out=self.val)
        self.val -= self.b
        return float(np.abs(self.val).max())

    def drift(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """A p̈₀ [m/s²], p̈₀ the classical acceleration of the frame at q̈ = 0 from the shared data."""
        acc = pin.getFrameClassicalAcceleration(self._model, self._data, self.frame_id, _LWA).linear
        if self._m1:
            self._drift[0] = ddot(self.a0, acc)
        else:
            np.dot(self.A, acc, out=self._drift)
        return self._drift


def surface_kinematics(constraint: Constraint, model: pin.Model, data: pin.Data, *,
                       source: pin.Model | None = None) -> SurfaceKinematics:
    """The fastest evaluator of ``constraint`` valid on (model, data).

    Args:
        constraint: the surface.
        model: the simulator's model (e.g. a copy of ``source`` with raised armature).
        data: its data, shared with the evaluator.
        source: the model ``model`` was copied from (default ``model``).

    The shared-data evaluator is used for an affine :class:`FrameConstraint` whose robot
    model equals ``source``; otherwise the generic one.
    """
    src = model if source is None else source
    if isinstance(constraint, FrameConstraint) and constraint.affine() is not None:
        own = constraint.robot.model
        if own is src or own == src:
            return AffineFrameKinematics(constraint, model, data)
    return SurfaceKinematics(constraint)

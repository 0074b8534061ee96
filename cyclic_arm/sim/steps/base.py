r"""The step contract: every step loop integrates one interval of a closed loop per call.

A family of steps integrates each kind of problem:

    "free"    (1) under an inner loop f = −D q̇ + b − K_p ⊙ q̂_s (:class:`FreeProblem`)
    "hybrid"  (7) under law (10), with the force loop solved in each step (:class:`HybridProblem`)

Each step declares its ``name`` (the value of ``step=...``, recorded as ``meta["step"]``),
its ``kind``, the Python step it must equal (``reference``; None for a reference), when it
applies (:meth:`Step.refusal`) and whether it can run here (:meth:`Step.available`: a compiled
step needs its kernel). :func:`cyclic_arm.sim.steps.make_step` is the one place that chooses.

A step owns the state vector ``x`` (updated in place; its parts named by ``slices``) and
:meth:`Step.run` takes one :class:`Grid` and returns the rows of ``x`` after each step.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import pinocchio as pin

from ... import native
from ...constraint.base import Constraint
from ...constraint.reaction import TangentialReaction
from ...disturbance import Disturbance
from ...inner import InnerLoop
from ...robot import Robot

__all__ = ["Compiled", "FreeProblem", "Grid", "HybridProblem", "Step"]


@dataclass(frozen=True)
class FreeProblem:
    """A free arm under an inner loop, integrated by semi-implicit Euler.

    Attributes:
        model: Pinocchio model whose armature is raised by dt·D [kg m²]
            (:meth:`~cyclic_arm.robot.Robot.simulation_model`).
        inner: the inner loop (damping D, optional sampled position feedback K_p).
        dt: step [s].
        disturbance: a state-dependent disturbance evaluated at each step, or None (a
            time-only one is folded into the grid).
    """

    model: pin.Model
    inner: InnerLoop
    dt: float
    disturbance: Disturbance | None = None

    kind: ClassVar[str] = "free"

    @property
    def n(self) -> int:
        """Joints."""
        return int(self.model.nv)


@dataclass(frozen=True)
class HybridProblem:
    """An arm on a bilateral surface under law (10).

    Attributes:
        robot: the plant.
        true: the true surface v; model: the controller's ṽ (may be ``true`` itself).
        independent: the joints I that are ζ (the chart's partition).
        eps: ε of law (10); dt: step [s]; alpha: Baumgarte α [1/s].
        chart_limit: stop when σ_max(J̃)/σ_min(J̃_D) passes this, or (m = 1) J̃_D changes sign.
        side: the sign J̃_D has on the cycle (m = 1).
        projection_tol: |v(q)| [m] above which q is projected back after a step.
        disturbance: a state-dependent disturbance evaluated at each step, or None.
        tangential: the tangential reaction r^t, or None.
    """

    robot: Robot
    true: Constraint
    model: Constraint
    independent: np.ndarray
    eps: float
    dt: float
    alpha: float
    chart_limit: float
    side: float
    projection_tol: float
    disturbance: Disturbance | None = None
    tangential: TangentialReaction | None = None

    kind: ClassVar[str] = "hybrid"


@dataclass(frozen=True)
class Grid:
    """The inputs of one interval, sampled at the step ends t_{j+1} = t0 + (j+1) dt.

    Attributes:
        t0: time at the interval start [s].
        step0: index of the interval's first step since t = 0 (the sampling phase).
        u: (ns, n) joint feed-forward [N m]. Free: b minus the time-only disturbance.
            Hybrid: (1/ε) u_ζ scattered on the independent joints, zero on D. A step may
            use it as scratch.
        uc: (ns, m) the force channel (1/ε) u_χ [N] (hybrid), or None.
        d: (ns, n) the time-only disturbance [N m] (hybrid), or None.
        record: also store the terms a trajectory records in each row (hybrid).
    """

    t0: float
    step0: int
    u: np.ndarray
    uc: np.ndarray | None = None
    d: np.ndarray | None = None
    record: bool = False

    @property
    def steps(self) -> int:
        """Steps in the interval."""
        return int(self.u.shape[0])


class Step(ABC):
    """One step loop; build it with :func:`cyclic_arm.sim.steps.make_step`.

    ``make_step`` checks :meth:`refusal` once; a constructor assumes the problem applies.

    Attributes:
        name: the value of ``step=...`` that selects it (``meta["step"]``).
        kind: the problem it integrates, ``"free"`` or ``"hybrid"``.
        reference: the name of the Python step it equals to rounding (None: it is one).
        x: the state, updated in place; ``slices`` names its parts.
    """

    name: ClassVar[str]
    kind: ClassVar[str]
    reference: ClassVar[str | None] = None

    x: np.ndarray
    slices: dict[str, slice]

    @classmethod
    def refusal(cls, problem) -> str | None:
        """Why this step cannot integrate ``problem`` (None when it can)."""
        return None

    @classmethod
    def available(cls) -> bool:
        """Whether it can run here (a compiled step: whether its kernel builds)."""
        return True

    @abstractmethod
    def run(self, grid: Grid) -> np.ndarray:
        """Integrate ``grid.steps`` steps from ``x``; return the (ns, width) rows of ``x`` after each."""

    def view(self, rows: np.ndarray, name: str) -> np.ndarray:
        """The ``name`` part of rows (…, width)."""
        return rows[..., self.slices[name]]


class Compiled:
    """Mixin of the compiled steps: they run where the C++ kernel builds (see :mod:`cyclic_arm.native`)."""

    @classmethod
    def available(cls) -> bool:
        """Whether the kernel builds here (``$CYCLIC_ARM_NATIVE`` may disable it; a failure warns once)."""
        return native.auto_kernel("steps") is not None

    @staticmethod
    def kernel():
        """The loaded kernel module, built on first use (raises NativeBuildError when it cannot be)."""
        return native.kernel("steps")

r"""Our ideal plant, ``"pinocchio"``: Pinocchio's rigid-body dynamics, a whole interval per step loop.

A free arm is (1) under its inner loop (:class:`~cyclic_arm.sim.free.FreeArm`); an arm on a
surface is (7) on the true surface v(q) = 0, a rigid bilateral constraint, with the force loop
of law (10) solved together with each step (:class:`~cyclic_arm.sim.hybrid.ConstrainedArm`).
The step loops are the compiled ones where they apply (:mod:`cyclic_arm.sim.steps`). This is
the plant with every feature: any surface, any inner loop, a tangential reaction, the choice
of step loop.
"""

from __future__ import annotations

from typing import Any, ClassVar

from ...checks import check_type, positive_number
from ...constraint.base import Constraint, project
from ...constraint.reaction import TangentialReaction
from ...errors import ConfigError
from ...inner import HighGainLoop
from ...results import Results
from ...robot.payload import Payload
from ..core import run_meta
from ..free import FreeArm
from ..hybrid import ConstrainedArm
from ..loop import run_cycles
from ..run import Run
from .base import Plant

__all__ = ["PinocchioPlant"]


class PinocchioPlant(Plant):
    """The ideal plant on Pinocchio.

    Args:
        constraint: the true surface v of a constrained arm (default the controller's model ṽ).
        tangential: a tangential reaction r^t along the surface (e.g. viscous friction), or None.
        payload: a point mass on a frame of the arm that the controller's model does not know, or None.
        baumgarte: α [1/s] of the surface's stabilisation term; default 0.25/dt.
        projection_tol: |v(q)| [m] above which q is projected back onto the surface after a step.
        chart_limit: stop when σ_max(J̃)/σ_min(J̃_D) of the controller's chart exceeds this, or (m = 1)
            when J̃_D changes sign (the arm crossed the chart's fold, where ∂s̃/∂ζ blows up).
    """

    name = "pinocchio"
    capabilities: ClassVar[frozenset[str]] = frozenset(
        {"free", "surface", "inner-loops", "step-loops", "tangential", "payload"})
    keys: ClassVar[frozenset[str]] = frozenset({"payload"})

    def __init__(self, *, constraint: Constraint | None = None, tangential: TangentialReaction | None = None,
                 payload: Payload | None = None, baumgarte: float | None = None, projection_tol: float = 1e-12,
                 chart_limit: float = 1e2) -> None:
        check_type(constraint, Constraint, "constraint", optional=True)
        check_type(tangential, TangentialReaction, "tangential", optional=True)
        check_type(payload, Payload, "plant.payload", optional=True)
        self.constraint, self.tangential, self.payload = constraint, tangential, payload
        self.baumgarte = None if baumgarte is None else positive_number(baumgarte, "baumgarte")
        self.projection_tol = positive_number(projection_tol, "projection_tol")
        self.chart_limit = positive_number(chart_limit, "chart_limit")

    def refusal(self, run: Run) -> str | None:
        """As :meth:`Plant.refusal`, and a surface or a tangential reaction for a free arm."""
        if not run.constrained and (self.constraint is not None or self.tangential is not None):
            return "a surface or a tangential reaction needs a constrained (hybrid) controller"
        return super().refusal(run)

    def run(self, run: Run) -> Results:
        """The free arm, or the arm on its rigid surface, through the whole-run loop."""
        return self._constrained(run) if run.constrained else self._free(run)

    def _free(self, run: Run) -> Results:
        opts, robot = run.options, self.arm(run.robot)
        inner = run.inner if run.inner is not None else HighGainLoop(opts.eps, robot.nv)
        arm = FreeArm(run, robot, inner)
        meta = run_meta(run.controller, eps=getattr(inner, "eps", opts.eps), dt=opts.dt,
                        inner_loop=type(inner).__name__)
        return run_cycles(arm, run, meta=meta)

    def _constrained(self, run: Run) -> Results:
        ctrl, opts, robot = run.controller, run.options, self.arm(run.robot)
        model_c = ctrl.constraint
        true = model_c if self.constraint is None else self.constraint
        n, m = robot.nv, true.m
        if true.n != n or model_c.n != n or model_c.m != m:
            raise ConfigError(f"constraint and controller must be for {n} joints and the same m; got true "
                              f"(n={true.n}, m={true.m}), model (n={model_c.n}, m={model_c.m})", field="constraint")
        alpha = 0.25 / opts.dt if self.baumgarte is None else self.baumgarte
        q = project(true, run.q0, field="simulation.q0")
        arm = ConstrainedArm(run, robot, true, q, tangential=self.tangential, alpha=alpha,
                             projection_tol=self.projection_tol, chart_limit=self.chart_limit)
        meta = run_meta(ctrl, eps=opts.eps, dt=opts.dt, inner_loop="HybridHighGainLoop")
        return run_cycles(arm, run, meta=meta)

    def settings(self) -> dict[str, Any]:
        """The payload, the surface and the tangential reaction, when given."""
        out = super().settings()
        if self.constraint is not None:
            out["constraint"] = self.constraint.name
        if self.tangential is not None:
            out["tangential"] = type(self.tangential).__name__
        return out

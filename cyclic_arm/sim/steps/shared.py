r"""The hybrid step when the controller's surface is the true one: Pinocchio's constrained dynamics.

With ṽ = v (one affine frame constraint, m = 1, e.g. a plane) the (n+1) system of
:mod:`~.hybrid`,

    [[B + dt·D,  C − J'], [J, 0]] [q̈; χ] = [f₀ − D q̇ − c − d;  r₂],

has C − J' = (1/ε − 1) J' and dt·D = k dt (I − P_D' J_D⁻¹ J) with k = 1/ε, so that
dt·D q̈ = k dt q̈ − k dt P_D' J_D⁻¹ r₂ by the second row. Moving the known part to the
right-hand side leaves

    [[B + k dt I,  J'], [J, 0]] [q̈; μ] = [f₀ − D q̇ + k dt P_D' J_D⁻¹ r₂ − d − c;  r₂],

μ = (k − 1) χ: exactly the system ``pin.forwardDynamics(model, data, τ, J, γ)`` solves
after ``computeAllTerms(q, q̇)`` on a model whose armature is raised by k dt on every
joint, with γ = −r₂ and λ = −μ. That Pinocchio call replaces the assembly in Python and
the LAPACK solve, and the same ``computeAllTerms`` gives the drift.

r₂ = −drift − α² v(q): the Baumgarte velocity term −2α J q̇ is dropped because q̇ has just
been projected onto J q̇ = 0, where it vanishes to rounding. The results equal
:class:`~.hybrid.GeneralHybridStep`'s up to rounding (tested).

J is evaluated twice per step, at the step start and after it for the projection. Reusing the
post-step J (taken before the projection) at the next start saves one pass (measured: 15 % of
the loop), but then J q̇ = 0 holds only to O(|δq| |q̇|) (2.8e-7 m/s on the benchmark wall) and
the recorded J is no longer the one the step used; keeping the record right costs one more copy
per step and most of the gain, so it is not done.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from scipy.linalg.blas import daxpy, dcopy, ddot

from ...constraint.kinematics import AffineFrameKinematics, surface_kinematics
from ...errors import LeftChartError, SimulationError
from .base import Grid, HybridProblem
from .hybrid import GeneralHybridStep

__all__ = ["SharedSurfaceStep"]

_LWA = pin.LOCAL_WORLD_ALIGNED


class SharedSurfaceStep(GeneralHybridStep):
    """:class:`~.hybrid.GeneralHybridStep` for ṽ = v, m = 1, one affine frame constraint."""

    name = "shared-surface"
    reference = "general"

    @classmethod
    def refusal(cls, problem: HybridProblem) -> str | None:
        """It needs ṽ = v, m = 1, one affine frame constraint of the robot's model and ε ≠ 1.

        There must be no state-dependent disturbance or tangential reaction either.

        At ε = 1 the force loop's block (1/ε − 1) J' vanishes and the general step reports the
        singular system; the per-step terms go through the general step.
        """
        true = problem.true
        if problem.model is not true or true.m != 1 or problem.eps == 1.0 or problem.disturbance is not None \
                or problem.tangential is not None:
            return ("needs the controller's surface to be the true one, one affine frame constraint (m = 1) of "
                    "this robot, eps != 1, and no state-dependent disturbance or tangential reaction")
        robot = problem.robot
        if not isinstance(surface_kinematics(true, robot.model, robot.model.createData()), AffineFrameKinematics):
            return "needs the surface to be an affine frame constraint (a plane) of this robot"
        return None

    def __init__(self, problem: HybridProblem) -> None:
        super().__init__(problem)
        # one solve at rest sizes data.lambda_c, so that the loop can keep live views of it
        n = self.n
        pin.forwardDynamics(self.model, self.data, pin.neutral(self.model), np.zeros(n), np.zeros(n),
                            np.ones((1, n)), np.zeros(1))

    def armature(self) -> np.ndarray:
        """k dt on every joint [kg m²] (the general step puts it on the independent ones)."""
        return np.full(self.n, self.dtk)

    def check_run(self, grid: Grid) -> None:
        """Refuse grids of the wrong shape (:class:`~cyclic_arm.errors.SimulationError`)."""
        kuz, kuc, dgrid = grid.u, grid.uc, grid.d
        ns, n = kuz.shape[0], self.n
        if kuc is None:
            raise SimulationError("the hybrid steps need the force-channel grid uc")
        if kuz.shape != (ns, n) or kuc.shape != (ns, 1) or (dgrid is not None and dgrid.shape != (ns, n)):
            raise SimulationError(f"interval grids must be kuz ({ns}, {n}), kuc ({ns}, 1) and dgrid ({ns}, {n}); "
                                  f"got {kuz.shape}, {kuc.shape}, {None if dgrid is None else dgrid.shape}")

    def run(self, grid: Grid) -> np.ndarray:
        """As :meth:`GeneralHybridStep.run`.

        ``grid.u`` is used as scratch (its rows become the joint torques passed to Pinocchio),
        and the rows' q̈ block is filled only when ``grid.record`` is set (``x`` always ends
        with the last step's q̈).
        """
        self.check_run(grid)
        kuz, kuc, dgrid, record = grid.u, grid.uc, grid.d, grid.record
        ns, n, dt = kuz.shape[0], self.n, self.dt
        X = self.buffer(ns)
        sl, x = self.slices, self.x
        q, v, xa, xchi = x[sl["q"]], x[sl["v"]], x[sl["a"]], x[sl["chi"]]
        row = x[sl["jt"]]  # J at the step start, kept in the state (J̃ = J)
        jac = row.reshape(1, n)
        vp_rec, d_rec = x[sl["vp"]], x[sl["d"]]
        tk = self.true
        fid, a6, a0, b0, p = tk.frame_id, tk.a6, tk.a0, tk.b0, tk.point
        normal = pin.Force(a0, np.zeros(3))  # Motion.dot(normal) = a0·(linear part)
        model, data = self.model, self.data
        cfj, cat, fd, gca = pin.computeFrameJacobian, pin.computeAllTerms, pin.forwardDynamics, \
            pin.getFrameClassicalAcceleration
        acc, lam = data.ddq, data.lambda_c  # live views of Pinocchio's solution
        gamma, row_end = np.zeros(1), np.zeros(n)
        k, dtk, alpha2, tol = self.k, self.dtk, self.alpha * self.alpha, self.tol
        chi_scale = -1.0 / (k - 1.0)
        dep0 = int(self.dep[0])
        limit = self.side * self.chart_limit
        d_rows = list(dgrid) if dgrid is not None else None
        viol_max, defect_max, nproj = self.max_violation, self.max_defect, self.projections
        try:
            for j, (tau, kc_j, out) in enumerate(zip(kuz, kuc[:, 0].tolist(), X, strict=True)):
                # v(q) and J at the step start; the chart's J_D keeps its sign, away from 0
                a6.dot(cfj(model, data, q, fid, _LWA), out=row)
                val = ddot(a0, p) - b0
                if abs(val) > viol_max:
                    viol_max = abs(val)
                jj = ddot(row, row)
                jd = row[dep0]
                side = jd * limit
                if not (side > 0.0 and side * side > jj):  # NaN fails too
                    raise LeftChartError(q)
                daxpy(row, v, n, -ddot(row, v) / jj)  # q̇ onto J q̇ = 0
                if record:
                    dcopy(v, vp_rec)
                # B, c and the kinematics at q̈ = 0, which give γ = drift + α² v(q)
                cat(model, data, q, v)
                gam = gca(model, data, fid, _LWA).dot(normal) + alpha2 * val
                gamma[0] = gam
                # τ = f₀ − D q̇ + k dt P_D' J_D⁻¹ r₂ − d, law (10) with the D row built from J
                # (whatever τ_D held before cancels) in place of the row (1/ε) u_ζ
                daxpy(v, tau, n, -k)
                tau[dep0] -= (dtk * gam + ddot(row, tau)) / jd
                daxpy(row, tau, n, kc_j)
                if d_rows is not None:
                    daxpy(d_rows[j], tau, n, -1.0)
                    if record:
                        dcopy(d_rows[j], d_rec)
                fd(model, data, tau, jac, gamma)  # the KKT solve on the terms computed above
                xchi[0] = lam[0] * chi_scale  # χ = −λ/(k − 1)
                daxpy(acc, v, n, dt)
                daxpy(v, q, n, dt)
                if record:
                    dcopy(acc, xa)
                # post-stabilisation: one minimum-norm Newton step back onto v(q) = 0
                a6.dot(cfj(model, data, q, fid, _LWA), out=row_end)
                val = ddot(a0, p) - b0
                defect = abs(val)
                if defect > defect_max:
                    defect_max = defect
                if defect > tol:
                    daxpy(row_end, q, n, -val / ddot(row_end, row_end))
                    nproj += 1
                dcopy(x, out)
        finally:
            self.max_violation, self.max_defect, self.projections = viol_max, defect_max, nproj
            dcopy(acc, xa)
        return X

r"""The step loop of the hybrid simulation: law (10) solved with the constrained dynamics (7).

Each step, at (q, q̇) with q on the true surface v(q) = 0 [m]:

1. v(q) and J = ∂v/∂q (one frame-Jacobian pass); q̇ ← the closest q̇ with J q̇ = 0;
2. ``computeAllTerms(q, q̇)`` on a model whose armature is raised by dt/ε on the
   independent joints I: it gives B + (dt/ε) E_I (full, symmetric), c(q, q̇), and the
   kinematics the drift (d/dt J)·q̇ is read from;
3. the algebraic force loop and the dynamics, one (n+m) LAPACK solve

       [[B + dt·D,  C − J'], [J, 0]] [q̈; χ] = [f₀ − D q̇ − c − d + r^t;  −drift − 2α J q̇ − α² v(q)],

   with law (10) as f = f₀ − D q̇ − C χ, D = (1/ε) S̃ E_I, C = (1/ε) J̃'. The I block of
   dt·D is the armature above; the rest, dt·D − (dt/ε) E_I, sits in the m dependent rows:
   −(dt/ε) J̃_D⁻¹ (J̃ ⊙ E_I). Likewise f₀ − D q̇ = (1/ε) S̃ (u_ζ − q̇_I) + (1/ε) J̃' u_χ with
   S̃ x = x̃ − P_D' J̃_D⁻¹ J̃ x̃ (x̃: x scattered on I, zero on D);
4. q̇ ← q̇ + dt q̈, q ← q + dt q̇, then one minimum-norm Newton step back onto v(q) = 0.

The state [q, q̇, q̈, χ, J̃] lives in one vector updated in place (BLAS ``daxpy``, the solve
writes q̈ and χ into it) and is copied into a preallocated row per step; the motor torque
f of law (10) and the limit checks are evaluated for the whole interval afterwards.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from scipy.linalg.blas import daxpy, ddot
from scipy.linalg.lapack import dgesv

from ...constraint.kinematics import surface_kinematics
from ...errors import LeftChartError
from .base import Grid, HybridProblem, Step

__all__ = ["GeneralHybridStep"]


class GeneralHybridStep(Step):
    """Integrates one interval of a :class:`~.base.HybridProblem` at a time: any surfaces, any terms.

    Attributes:
        x: the state [q, q̇, q̈, χ, J̃ (m·n), q̇ before the solve, r^t, d] (updated in place).
        max_violation: max |v(q)| [m] at the start of the steps so far.
        max_defect: max |v(q)| [m] after a step, before the projection.
        projections: number of Newton projections.
    """

    name = "general"
    kind = "hybrid"

    def __init__(self, problem: HybridProblem) -> None:
        self.problem = problem
        robot, true, model = problem.robot, problem.true, problem.model
        eps, dt, alpha = problem.eps, problem.dt, problem.alpha
        n, m = robot.nv, true.m
        self.n, self.m = n, m
        self.dt, self.alpha, self.k = float(dt), float(alpha), 1.0 / float(eps)
        self.dtk = self.dt * self.k
        self.ind = np.asarray(problem.independent, int)
        self.dep = np.setdiff1d(np.arange(n), self.ind)
        self.mask = np.zeros(n)
        self.mask[self.ind] = 1.0
        self.model = robot.simulation_model(self.armature())  # armature() may use only the attributes above
        self.data = self.model.createData()
        self.true = surface_kinematics(true, self.model, self.data, source=robot.model)
        self.same = model is true
        self.tilde = self.true if self.same else surface_kinematics(model, self.model, self.model.createData(),
                                                                    source=robot.model)
        self.chart_limit, self.side, self.tol = float(problem.chart_limit), float(problem.side), \
            float(problem.projection_tol)
        self.max_violation, self.max_defect, self.projections = 0.0, 0.0, 0
        o = np.cumsum([0, n, n, n, m, m * n, n, n, n])
        self.slices = {name: slice(int(o[i]), int(o[i + 1]))
                       for i, name in enumerate(("q", "v", "a", "chi", "jt", "vp", "rt", "d"))}
        self.x = np.zeros(int(o[-1]))
        self._buffers: dict[int, np.ndarray] = {}

    def armature(self) -> np.ndarray:
        """The armature added to the simulated model [kg m²]: the I block of dt·D, (dt/ε) E_I."""
        return self.dtk * self.mask

    def view(self, rows: np.ndarray, name: str) -> np.ndarray:
        """The ``name`` part of rows (…, width), ``"jt"`` as (…, m, n)."""
        part = rows[..., self.slices[name]]
        return part.reshape(*rows.shape[:-1], self.m, self.n) if name == "jt" else part

    def buffer(self, ns: int) -> np.ndarray:
        """Preallocated (ns, width) rows of the state after each step of an ns-step interval."""
        if ns not in self._buffers:
            self._buffers[ns] = np.empty((ns, self.x.size))
        return self._buffers[ns]

    def run(self, grid: Grid) -> np.ndarray:
        """Integrate the grid's steps from the state in ``x``; return the rows after each step.

        With ``grid.record``, each row also stores q̇ before the solve, r^t and d.

        Raises:
            LeftChartError: the chart's fold was crossed (m = 1).
            numpy.linalg.LinAlgError: the constrained-dynamics matrix is singular.
        """
        kuz, kuc, dgrid, t0, record = grid.u, grid.uc, grid.d, grid.t0, grid.record
        disturbance, tangential = self.problem.disturbance, self.problem.tangential
        ns, n, m, dt = kuz.shape[0], self.n, self.m, self.dt
        X = self.buffer(ns)
        rows = list(X)
        sl, x = self.slices, self.x
        q, v, sol = x[sl["q"]], x[sl["v"]], x[sl["a"].start:sl["chi"].stop]
        a = x[sl["a"]]
        jt = x[sl["jt"]].reshape(m, n)
        vp_rec, rt_rec, d_rec = x[sl["vp"]], x[sl["rt"]], x[sl["d"]]
        r1, r2 = sol[:n], sol[n:]
        tk, mk = self.true, self.tilde
        jac = jt if self.same else np.zeros((m, n))  # J at the step start
        jac_end = np.zeros((m, n))  # J after the step, for the projection
        val = tk.val
        M, h = self.data.M, self.data.nle
        model, data, cat = self.model, self.data, pin.computeAllTerms
        kkt = np.zeros((n + m, n + m), order="F")
        kflat = kkt.reshape(-1, order="F")
        k11, k12, k21 = kkt[:n, :n], kkt[:n, n:], kkt[n:, :n]
        k, km1, dtk, alpha, alpha2, tol = self.k, self.k - 1.0, self.dtk, self.alpha, self.alpha * self.alpha, self.tol
        mask = self.mask
        dep, same, stride = self.dep, self.same, n + m
        viol_max, defect_max, nproj = self.max_violation, self.max_defect, self.projections
        m1 = m == 1
        kuz_rows = list(kuz)
        if m1:
            row, row_end, jrow = jac[0], jac_end[0], jt[0]
            k12c = kkt[:n, n]
            dep0 = int(dep[0])
            kc = kuc[:, 0].tolist()
            limit = self.side * self.chart_limit
        try:
            for j in range(ns):
                viol = tk.at(q, jac)
                if viol > viol_max:
                    viol_max = viol
                if not same:
                    mk.at(q, jt)
                # velocity post-stabilisation: J q̇ = 0
                if m1:
                    daxpy(row, v, n, -ddot(row, v) / ddot(row, row))
                else:
                    v -= jac.T @ np.linalg.solve(jac @ jac.T, jac @ v)
                if record:
                    vp_rec[:] = v
                cat(model, data, q, v)
                drift = tk.drift(q, v)
                dj = None
                if dgrid is not None:
                    dj = dgrid[j]
                elif disturbance is not None:
                    dj = disturbance.torque(t0 + (j + 1) * dt, q, v)
                # a force-dependent reaction (Coulomb) takes the normal force of the last step
                rt = tangential.torque(q, v, x[sl["chi"]]) if tangential is not None else None
                # the matrix: B + dt·D (armature on I, then the dependent rows), C − J', J;
                # the right-hand side: f₀ − D q̇ − c − d + r^t, then −drift − 2α J q̇ − α² v
                np.copyto(k11, M)
                np.copyto(k21, jac)
                np.copyto(r1, kuz_rows[j])  # (1/ε) u_ζ on I, 0 on D
                daxpy(v, r1, n, -k)
                if m1:
                    jd = jrow[dep0]
                    # J̃_D must keep the sign it has on the cycle and stay away from 0 (NaN fails too)
                    if not jd * limit > ddot(jrow, jrow) ** 0.5:
                        raise LeftChartError(q)
                    if same:
                        np.multiply(row, km1, out=k12c)
                    else:
                        np.multiply(jrow, k, out=k12c)
                        k12c -= row
                    daxpy(jrow, kflat, n, -dtk / jd, 0, 1, dep0, stride)
                    kkt[dep0, dep0] = M[dep0, dep0]  # the row update is zero in the D column
                    r1[dep0] = 0.0
                    r1[dep0] = -ddot(jrow, r1) / jd
                    daxpy(jrow, r1, n, kc[j])
                    daxpy(h, r1, n, -1.0)
                    r2[0] = -drift[0] - 2.0 * alpha * ddot(row, v) - alpha2 * val[0]
                else:
                    np.multiply(jt.T, k, out=k12)
                    k12 -= jac.T
                    jdm = jt[:, dep]
                    kkt[dep, :n] -= dtk * np.linalg.solve(jdm, jt * mask)
                    r1[dep] = 0.0
                    r1[dep] = -np.linalg.solve(jdm, jt @ r1)
                    r1 += kuc[j] @ jt
                    r1 -= h
                    r2[:] = -drift - 2.0 * alpha * (jac @ v) - alpha2 * val
                if dj is not None:
                    r1 -= dj
                    if record:
                        d_rec[:] = dj
                if rt is not None:
                    r1 += rt
                    if record:
                        rt_rec[:] = rt
                info = dgesv(kkt, sol, 0, 1)[3]  # q̈ and χ overwrite the right-hand side in x
                if info != 0:
                    raise np.linalg.LinAlgError(f"constrained-dynamics matrix is singular (dgesv info {info})")
                daxpy(a, v, n, dt)
                daxpy(v, q, n, dt)
                # post-stabilisation: one minimum-norm Newton step back onto v(q) = 0
                defect = tk.at(q, jac_end)
                if defect > defect_max:
                    defect_max = defect
                if defect > tol:
                    if m1:
                        daxpy(row_end, q, n, -val[0] / ddot(row_end, row_end))
                    else:
                        q -= jac_end.T @ np.linalg.solve(jac_end @ jac_end.T, val)
                    nproj += 1
                rows[j][:] = x
        finally:
            self.max_violation, self.max_defect, self.projections = viol_max, defect_max, nproj
        return X

r"""An arm on a rigid bilateral surface under law (10): the constrained closed loop of our plant.

The plant is (7), B q̈ + c + d = f + (∂v/∂q)'χ + r^t, on the true surface v(q) = 0; the
motor torque is law (10) built on the controller's model (ṽ, s̃), which may differ. Law
(10) is affine in the velocity and in the force, f = f₀ − D q̇ − C χ
(:class:`~cyclic_arm.inner.HybridHighGainLoop`), and χ reacts to f instantaneously, so
each step solves the algebraic force loop exactly together with the constrained
dynamics, treating the stiff damping implicitly (D q̇ at q̇_{n+1} = q̇_n + dt q̈):

    [[B + dt·D,  C − J'], [J, 0]] [q̈; χ] = [f₀ − D q̇ − c − d + r^t;  −drift − 2α J q̇ − α² v(q)],

with J = ∂v/∂q and drift = (d/dt ∂v/∂q)·q̇ of the true surface, and a Baumgarte term α.
Then q̇ ← q̇ + dt q̈, q ← q + dt q̇ (semi-implicit Euler); q is projected back onto
v(q) = 0 by a minimum-norm Newton step and q̇ onto the tangent space, J q̇ = 0
(post-stabilisation), so |v(q)| stays at rounding level and the Baumgarte term is
only a safeguard. Time-dependent terms are taken at t_{n+1}, as for the free arm (:mod:`.free`).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..constraint.base import Constraint
from ..constraint.reaction import TangentialReaction
from ..errors import LeftChartError, SimulationError
from ..inner.hybrid import HybridHighGainLoop
from ..inner.tangential import FedForwardReaction
from ..results import HybridTrajectory
from ..robot import Robot
from .loop import ClosedLoop, IntervalReport, RunStopped
from .run import Run
from .steps import Grid, HybridProblem, make_step

__all__ = ["ConstrainedArm"]


def _tangent_velocity(v: np.ndarray, jac: np.ndarray) -> np.ndarray:
    """q̇ minus its component along the rows of J: the closest q̇ with J q̇ = 0 [rad/s]."""
    if jac.shape[0] == 1:
        row = jac[0]
        return v - row * ((row @ v) / (row @ row))
    return v - jac.T @ np.linalg.solve(jac @ jac.T, jac @ v)


class ConstrainedArm(ClosedLoop):
    """Law (10) closed around an arm on the true surface ``true``, with the force loop solved per step.

    Args:
        run: the checked run (controller, ε, dt, steps, disturbance, step loop, recording).
        robot: the plant's arm (the controller's, or one carrying a payload).
        true: the true surface v.
        q0: initial configuration on v = 0 [rad].
        tangential: r^t, or None. With the controller's ``tangential_feedforward`` k > 0 the step
            sees r^t − k r̂^t (:class:`~cyclic_arm.inner.tangential.FedForwardReaction`); the
            recorded motor torque includes −k r̂^t and the recorded r^t is the surface's.
        alpha: Baumgarte α [1/s]; projection_tol: |v(q)| [m] that triggers a projection.
        chart_limit: σ_max(J̃)/σ_min(J̃_D) beyond which the run stops.
    """

    def __init__(self, run: Run, robot: Robot, true: Constraint, q0: np.ndarray, *,
                 tangential: TangentialReaction | None, alpha: float, projection_tol: float,
                 chart_limit: float) -> None:
        controller, opts = run.controller, run.options
        eps, dt, disturbance = opts.eps, opts.dt, run.disturbance
        model_c = controller.constraint
        n, m = robot.nv, true.m
        self.run, self.robot, self.controller, self.true, self.n, self.m = run, robot, controller, true, n, m
        self.q0, self.chi0, self.dt, self.eps = q0, run.initial_force, float(dt), float(eps)
        self.steps, self.record_every = run.steps, opts.record_every
        self.disturbance, self.tangential, self.chart_limit = disturbance, tangential, float(chart_limit)
        self.same = model_c is true
        chart = self.chart = controller.chart
        dep0 = int(chart.dependent[0])
        side = float(np.sign(model_c.jacobian(controller.joint_points[-1])[0, dep0])) if m == 1 else 1.0
        self.inner = HybridHighGainLoop(eps, chart.independent, n, m)
        # law (10)'s feed-forward of the measured tangential reaction acts on the step as part of r^t
        gain_ff = float(getattr(controller, "tangential_feedforward", 0.0))
        self.feedforward = FedForwardReaction(tangential, gain_ff, n) if tangential is not None and gain_ff > 0 \
            else None
        state_dist = disturbance if disturbance is not None and not disturbance.time_only else None
        self.step = make_step(opts.step, HybridProblem(robot, true, model_c, chart.independent, eps=eps, dt=dt,
                                                     alpha=alpha, chart_limit=chart_limit, side=side,
                                                     projection_tol=projection_tol, disturbance=state_dist,
                                                     tangential=self.feedforward or tangential))
        self.step_name = self.step.name
        self.time_grids = {ns: dt * np.arange(1, ns + 1) for ns in set(self.steps)}
        self.f = np.zeros(n)

    def start(self) -> np.ndarray:
        """At rest on the surface, in equilibrium: f + J'χ₀ = c(q0, 0) + d(0)."""
        robot, true, n, q = self.robot, self.true, self.n, self.q0
        v, chi = np.zeros(n), self.chi0
        mdl = robot.model
        _, jac0 = true.value_jacobian(q)
        jt0 = jac0 if self.same else self.controller.constraint.jacobian(q)
        d0 = self.run.rest_disturbance(q)
        f_hold = np.array(pin.nonLinearEffects(mdl, mdl.createData(), q, v)) + d0 - jac0.T @ chi
        self.inner.reset(f_hold, self.chart.tangent_from_jacobian(jt0), jt0, chi)
        st = self.step
        st.max_violation = float(np.max(np.abs(true.value(q))))
        x = st.x
        x[st.slices["q"]], x[st.slices["v"]], x[st.slices["chi"]] = q, v, chi
        self.f = f_hold.copy()
        return self.inner.measure(q, v, np.zeros(n), chi)

    def interval(self, h: int, k: int, w: np.ndarray, t0: float, step0: int, record: bool) -> IntervalReport:
        """Law (10)'s feed-forward from [w; ω], the steps, and the stacked z measured at the end."""
        st, n, inner = self.step, self.n, self.inner
        x, view, sl = st.x, st.view, st.slices
        xq, xv, xa, xchi = (x[sl[name]] for name in ("q", "v", "a", "chi"))
        ns, delta = self.steps[k], float(self.controller.durations[k])
        tg = self.time_grids[ns]
        gain = 1.0 / self.eps
        uz, uc = inner.feedforward(self.controller.basis, delta, w, tg)
        dgrid = None
        if self.disturbance is not None and self.disturbance.time_only:
            dgrid = self.disturbance.sample(t0 + tg)
        kuz = np.zeros((ns, n))  # (1/ε) u_ζ on I, 0 on D; the step may use it as scratch
        kuz[:, self.chart.independent] = gain * uz
        q_start, v_start = xq.copy(), np.abs(xv)
        if self.feedforward is not None:
            self.feedforward.begin(ns)
        try:
            rows = st.run(Grid(t0, step0, kuz, gain * uc, dgrid, record))
        except LeftChartError as exc:
            raise RunStopped(
                f"the arm left the chart's domain in cycle {h + 1}: ζ = q{self.chart.independent.tolist()} (0-based) "
                f"is ill-conditioned at q = {np.round(exc.q, 4).tolist()} (σ_max(J)/σ_min(J_D) > "
                f"{self.chart_limit:.0e}); move the cycle points away from there or choose other "
                "independent joints") from exc
        except np.linalg.LinAlgError as exc:
            if h == 0 and k == 0:
                raise SimulationError(f"the constrained dynamics are singular at the start: {exc}",
                                      field="constraint") from exc
            raise RunStopped(f"singular constrained dynamics in cycle {h + 1}: {exc}") from exc
        Q, V, CHI = view(rows, "q"), view(rows, "v"), view(rows, "chi")
        F = inner.torques(view(rows, "jt"), uz, uc, V, CHI)
        ff = None
        if self.feedforward is not None:  # the motor torque includes the feed-forward; r^t is the surface's
            ff = self.feedforward.applied
            F += ff
        samples = None
        sel = np.arange(self.record_every - 1, ns, self.record_every) if record else None
        if sel is not None and sel.size:
            qs = np.vstack([q_start, Q[:-1]])[sel]  # q at the step start
            d_rec = view(rows, "d")[sel] if self.disturbance is not None else np.zeros((sel.size, n))
            rt_rec = view(rows, "rt")[sel] if self.tangential is not None else np.zeros((sel.size, n))
            if ff is not None:
                rt_rec = rt_rec - ff[sel]
            samples = (t0 + tg[sel], qs, view(rows, "vp")[sel], F[sel], view(rows, "a")[sel], CHI[sel], rt_rec,
                       d_rec)
        f_abs = np.maximum(np.abs(self.f), np.abs(F).max(axis=0))
        self.f = F[-1].copy()
        q = xq.copy()
        xv[:] = _tangent_velocity(xv, self.true.jacobian(q))  # as the next step would: measure ζ̇ on the surface
        v = xv.copy()
        z = inner.measure(q, v, xa, xchi)
        stop = None
        if not np.all(np.isfinite(z)):
            stop = f"non-finite state in cycle {h + 1}, interval {k + 1}"
        elif not self.chart.well_conditioned(q, limit=self.chart_limit):
            stop = (f"the arm left the chart's domain in cycle {h + 1}, interval {k + 1}: "
                    f"ζ = q{self.chart.independent.tolist()} (0-based) is ill-conditioned there "
                    f"(σ_max(J)/σ_min(J_D) = {self.chart.condition(q):.3g})")
        return IntervalReport(
            z=z,
            torque=self.f,
            q_lo=np.minimum(q_start, Q.min(axis=0)),
            q_hi=np.maximum(q_start, Q.max(axis=0)),
            v_abs=np.maximum(v_start, np.abs(V).max(axis=0)),
            f_abs=f_abs,
            samples=samples,
            stop=stop,
        )

    def trajectory(self, parts: list[tuple[np.ndarray, ...]]) -> HybridTrajectory:
        """(t, q, q̇, f) with q̈, χ, r^t and d of the recorded samples."""
        cols = [np.concatenate([part[i] for part in parts]) for i in range(8)]
        return HybridTrajectory(cols[0], cols[1], cols[2], cols[3], a=cols[4], chi=cols[5], rt=cols[6], d=cols[7])

    def meta(self) -> dict[str, object]:
        """The surfaces, the chart and how well the constraint held."""
        st = self.step
        xq = st.x[st.slices["q"]]
        return {
            "constraint": self.true.name,
            "constraint_model": self.controller.constraint.name,
            "independent_joints": self.controller.independent.tolist(),
            "max_constraint_violation": max(st.max_violation, float(np.abs(self.true.value(xq)).max())),
            "max_constraint_defect_before_projection": st.max_defect,
            "projections": st.projections,
        }

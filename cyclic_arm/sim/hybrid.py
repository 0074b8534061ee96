r"""Closed-loop simulation of a hybrid force/position cycle on a rigid bilateral surface.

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
only a safeguard. Time-dependent terms are taken at t_{n+1}, as in :func:`cyclic_arm.simulate`.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
import pinocchio as pin

from ..constraint.base import Constraint, project
from ..constraint.reaction import TangentialReaction
from ..disturbance import Disturbance, PeriodicTorque
from ..errors import ConfigError, SimulationError
from ..control.hybrid import HybridCycleController
from .steps.hybrid import LeftChartError
from .steps.choose import make_integrator
from ..inner.hybrid import HybridHighGainLoop
from ..results import HybridTrajectory, Results
from ..robot import Robot
from .free import interval_steps, run_meta

__all__ = ["simulate_hybrid"]


def _tangent_velocity(v: np.ndarray, jac: np.ndarray) -> np.ndarray:
    """q̇ minus its component along the rows of J: the closest q̇ with J q̇ = 0 [rad/s]."""
    if jac.shape[0] == 1:
        row = jac[0]
        return v - row * ((row @ v) / (row @ row))
    return v - jac.T @ np.linalg.solve(jac @ jac.T, jac @ v)


def simulate_hybrid(
    robot: Robot,
    controller: HybridCycleController,
    constraint: Constraint | None = None,
    *,
    cycles: int = 40,
    eps: float = 1e-3,
    dt: float = 1e-3,
    disturbance: Disturbance | None = None,
    tangential: TangentialReaction | None = None,
    q0: np.ndarray | None = None,
    initial_offset: np.ndarray | None = None,
    initial_force: np.ndarray | None = None,
    baumgarte: float | None = None,
    projection_tol: float = 1e-12,
    chart_limit: float = 1e2,
    record: bool = False,
    record_every: int = 10,
    divergence_bound: float = 50.0,
    step: str = "auto",
    progress: Callable[[int, int], None] | None = None,
) -> Results:
    """Run ``cycles`` hybrid cycles of ``controller`` on ``robot`` constrained to ``constraint``.

    Args:
        robot: the plant.
        controller: the hybrid cycle controller (its ``constraint`` is the model ṽ).
        constraint: the true surface v; default the controller's model.
        cycles: number of cycles.
        eps: ε of law (10).
        dt: integration step [s]; must divide every δ_k.
        disturbance: d of (1) [N m]; a :class:`PeriodicTorque` without period gets T.
        tangential: optional tangential reaction r^t (e.g. viscous friction).
        q0: initial configuration [rad], projected onto v = 0; default the last point
            plus ``initial_offset``. The arm starts at rest and in equilibrium.
        initial_offset: offset of q0 from the last point [rad] when ``q0`` is not given.
        initial_force: normal force [N] the arm presses with at t = 0 (default χ_r^d).
        baumgarte: α [1/s] of the stabilisation term; default 0.25/dt.
        projection_tol: |v(q)| [m] above which q is projected back after a step.
        chart_limit: stop as diverged when σ_max(J̃)/σ_min(J̃_D) of the controller's chart
            exceeds this, or (m = 1) when J̃_D changes sign, i.e. the arm has crossed the
            chart's fold (checked every step for m = 1, at interval ends otherwise): law (10)
            uses ∂s̃/∂ζ, which blows up there.
        record: keep a :class:`~cyclic_arm.results.HybridTrajectory`.
        record_every: decimation of the recorded trajectory [steps].
        divergence_bound: stop as diverged when the ζ error exceeds this [rad], or when a
            cycle's error exceeds 1e3 times the best so far and 0.1 rad.
        step: "auto", "native", "shared-surface" or "general" (:mod:`cyclic_arm.hybrid_steps`):
            "auto" takes the compiled shared-surface step when the controller's surface is
            the true one, m = 1, an affine frame constraint, and there is no state-dependent
            disturbance or tangential reaction (its Python loop if it cannot be built here),
            and the general step otherwise. All give the same results up to rounding;
            ``meta["hybrid_step"]`` says which one ran.
        progress: called as ``progress(done, cycles)`` after each cycle.

    Returns:
        Results with blocks ``tangent`` (max-abs error of ρ = [ζ; ζ̇; ζ̈]) and ``force``
        (max-abs χ error [N]); ``meta["max_constraint_violation"]`` is max |v(q)| [m] over
        all steps.
    """
    true = controller.constraint if constraint is None else constraint
    model_c = controller.constraint
    n, m = robot.nv, true.m
    if true.n != n or model_c.n != n or model_c.m != m:
        raise ConfigError(f"constraint and controller must be for {n} joints and the same m; got true "
                          f"(n={true.n}, m={true.m}), model (n={model_c.n}, m={model_c.m})", field="constraint")
    if int(cycles) != cycles or cycles < 1:
        raise ConfigError(f"cycles must be a positive integer, got {cycles}", field="simulation.cycles")
    cycles = int(cycles)
    durations = controller.durations
    steps = interval_steps(durations, dt)
    period = float(np.sum(durations))
    if isinstance(disturbance, PeriodicTorque) and disturbance.period is None:
        disturbance = disturbance.with_period(period)
    same = model_c is true
    chart = controller.chart
    dep0 = int(chart.dependent[0])
    side = float(np.sign(model_c.jacobian(controller.joint_points[-1])[0, dep0])) if m == 1 else 1.0
    inner = HybridHighGainLoop(eps, chart.independent, n, m)
    alpha = 0.25 / dt if baumgarte is None else float(baumgarte)

    if q0 is None:
        off = np.zeros(n) if initial_offset is None else np.asarray(initial_offset, float)
        if off.shape != (n,) or not np.all(np.isfinite(off)):
            raise ConfigError(f"must be {n} finite values [rad]", field="simulation.initial_offset")
        q0 = controller.joint_points[-1] + off
    q0 = np.asarray(q0, float)
    if q0.shape != (n,) or not np.all(np.isfinite(q0)):
        raise ConfigError(f"q0 must be {n} finite values [rad]", field="simulation.q0")
    q = project(true, q0, field="simulation.q0")
    v = np.zeros(n)
    chi = controller.forces[-1].copy() if initial_force is None else np.asarray(initial_force, float).reshape(m)

    mdl, data = robot.model, robot.model.createData()
    lower, upper = robot.lower, robot.upper
    vlim, elim = robot.velocity_limit, robot.effort_limit

    # start at rest, in equilibrium: f + J'χ₀ = c(q0, 0) + d(0)
    _, jac0 = true.value_jacobian(q)
    jt0 = jac0 if same else model_c.jacobian(q)
    d0 = disturbance.torque(0.0, q, v) if disturbance is not None else np.zeros(n)
    f_hold = np.array(pin.nonLinearEffects(mdl, data, q, v)) + d0 - jac0.T @ chi
    inner.reset(f_hold, chart.tangent_from_jacobian(jt0), jt0, chi)
    z = inner.measure(q, v, np.zeros(n), chi)
    controller.reset(z)

    r = controller.cycle.r
    nz = controller.targets.shape[1]
    p = n - m
    states = np.zeros((cycles, r, nz))
    torques = np.zeros((cycles, r, n))
    controls = np.zeros((cycles, r, controller.basis.size))
    viol = {"position": 0.0, "velocity": 0.0, "effort": 0.0}
    state_dist = disturbance if disturbance is not None and not disturbance.time_only else None
    stepper = make_integrator(step, robot, true, model_c, chart.independent, state_disturbance=state_dist is not None,
                              tangential=tangential is not None, eps=eps, dt=dt, alpha=alpha,
                              chart_limit=chart_limit, side=side, projection_tol=projection_tol)
    stepper.max_violation = float(np.max(np.abs(true.value(q))))
    x, view = stepper.x, stepper.view
    xq, xv, xa, xchi = (x[stepper.slices[name]] for name in ("q", "v", "a", "chi"))
    xq[:], xv[:], xchi[:] = q, v, chi
    gain = 1.0 / eps
    ind = chart.independent
    traj: list[tuple[np.ndarray, ...]] = []
    diverged, interrupted, reason = False, False, None
    best = np.inf
    done = 0
    t_now = 0.0
    step_count = 0
    f = f_hold.copy()
    time_grids = {ns: dt * np.arange(1, ns + 1) for ns in set(steps)}
    wall0 = time.perf_counter()
    try:
        with np.errstate(all="ignore"):
            for h in range(cycles):
                for k in range(r):
                    ns, delta = steps[k], float(durations[k])
                    tg = time_grids[ns]
                    w = controller.plan(k, z)
                    uz, uc = inner.feedforward(controller.basis, delta, w, tg)
                    dgrid = None
                    if disturbance is not None and disturbance.time_only:
                        dgrid = disturbance.sample(t_now + tg)
                    kuz = np.zeros((ns, n))  # (1/ε) u_ζ on I, 0 on D; the step may use it as scratch
                    kuz[:, ind] = gain * uz
                    q_start, v_start = xq.copy(), np.abs(xv)
                    X = stepper.run(kuz, gain * uc, dgrid, t_now, state_dist, tangential, record)
                    Q, V, CHI = view(X, "q"), view(X, "v"), view(X, "chi")
                    F = inner.torques(view(X, "jt"), uz, uc, V, CHI)
                    rec = np.arange(record_every - 1, ns, record_every) if record else None
                    if rec is not None and rec.size:
                        qs = np.vstack([q_start, Q[:-1]])[rec]  # q at the step start
                        d_rec = view(X, "d")[rec] if disturbance is not None else np.zeros((rec.size, n))
                        rt_rec = view(X, "rt")[rec] if tangential is not None else np.zeros((rec.size, n))
                        traj.append((t_now + tg[rec], qs, view(X, "vp")[rec], F[rec], view(X, "a")[rec],
                                     CHI[rec], rt_rec, d_rec))
                    qmin = np.minimum(q_start, Q.min(axis=0))
                    qmax = np.maximum(q_start, Q.max(axis=0))
                    vmax = np.maximum(v_start, np.abs(V).max(axis=0))
                    fmax = np.maximum(np.abs(f), np.abs(F).max(axis=0))
                    f = F[-1].copy()
                    t_now += delta
                    step_count += ns
                    q = xq.copy()
                    xv[:] = _tangent_velocity(xv, true.jacobian(q))  # as the next step would: measure ζ̇ on the surface
                    v = xv.copy()
                    z = inner.measure(q, v, xa, xchi)
                    states[h, k] = z
                    torques[h, k] = f
                    controls[h, k] = w
                    viol["position"] = max(viol["position"], float(np.max(np.maximum(qmax - upper, lower - qmin))))
                    viol["velocity"] = max(viol["velocity"], float(np.max(vmax - vlim, initial=0.0)))
                    viol["effort"] = max(viol["effort"], float(np.max(fmax - elim, initial=0.0)))
                    viol["position"] = max(viol["position"], 0.0)
                    if not np.all(np.isfinite(z)):
                        diverged, reason = True, f"non-finite state in cycle {h + 1}, interval {k + 1}"
                        break
                    if not chart.well_conditioned(q, limit=chart_limit):
                        diverged = True
                        reason = (f"the arm left the chart's domain in cycle {h + 1}, interval {k + 1}: "
                                  f"ζ = q{(chart.independent + 1).tolist()} is ill-conditioned there "
                                  f"(σ_max(J)/σ_min(J_D) = {chart.condition(q):.3g})")
                        break
                    controller.observe(k, z)
                if diverged:
                    break
                err = float(np.max(np.abs(states[h, :, :p] - controller.targets[:, :p])))
                best = min(best, err)
                if err > divergence_bound or (err > 1e3 * best and err > 0.1):
                    diverged = True
                    reason = f"ζ error {err:.3g} rad in cycle {h + 1} (best so far {best:.3g})"
                done = h + 1
                if progress is not None:
                    progress(done, cycles)
                if diverged:
                    break
    except KeyboardInterrupt:
        interrupted, reason = True, "interrupted"
    except LeftChartError as exc:
        diverged = True
        reason = (f"the arm left the chart's domain in cycle {done + 1}: ζ = q{(chart.independent + 1).tolist()} "
                  f"is ill-conditioned at q = {np.round(exc.q, 4).tolist()} (σ_max(J)/σ_min(J_D) > "
                  f"{chart_limit:.0e}); move the cycle points away from there or choose other "
                  "independent joints")
    except np.linalg.LinAlgError as exc:
        if done == 0 and step_count == 0:
            raise SimulationError(f"the constrained dynamics are singular at the start: {exc}",
                                  field="constraint") from exc
        diverged, reason = True, f"singular constrained dynamics in cycle {done + 1}: {exc}"
    wall = time.perf_counter() - wall0
    max_violation = max(stepper.max_violation, float(np.abs(true.value(xq)).max()))

    states, torques, controls = states[:done], torques[:done], controls[:done]
    dev = np.abs(states - controller.targets[None]) if done else np.zeros((0, r, nz))
    errors = {"tangent": dev[:, :, : 3 * p].max(axis=2), "force": dev[:, :, 3 * p :].max(axis=2)}
    trajectory = None
    if record and traj:
        cols = [np.concatenate([part[i] for part in traj]) for i in range(8)]
        trajectory = HybridTrajectory(cols[0], cols[1], cols[2], cols[3],
                                      a=cols[4], chi=cols[5], rt=cols[6], d=cols[7])
    return Results(
        robot=robot.name,
        nv=n,
        r=r,
        blocks=("tangent", "force"),
        errors=errors,
        states=states,
        targets=controller.targets,
        torques=torques,
        controls=controls,
        diverged=diverged,
        interrupted=interrupted,
        stop_reason=reason,
        limit_violation=viol,
        wall_time_s=wall,
        steps=step_count,
        meta={
            **run_meta(controller, eps=eps, dt=dt, inner_loop="HybridHighGainLoop"),
            "constraint": true.name,
            "constraint_model": model_c.name,
            "independent_joints": controller.independent.tolist(),
            "max_constraint_violation": max_violation,
            "max_constraint_defect_before_projection": stepper.max_defect,
            "projections": stepper.projections,
            "hybrid_step": stepper.step_name,
        },
        trajectory=trajectory,
    )

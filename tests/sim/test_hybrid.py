"""Hybrid force/position cycles on a rigid surface (Section 3): dynamics, convergence, refusals."""

import numpy as np
import pytest

from cyclic_arm import (
    ConfigError,
    ConstraintError,
    HybridCycleController,
    PeriodicTorque,
    PinocchioPlant,
    RunOptions,
    load_robot,
    simulate,
)
from cyclic_arm.constraint import FrameLine, FramePlane, ViscousFriction

# tip heights ≈ 0.3, 0.6, 0.45 m on x = 0.6 m; ζ = q1 stays ≥ 0.9 rad from the chart's fold at q1 = −1.91 rad
POINTS = [[-0.983, 1.885], [-0.106, 1.231], [-0.558, 1.612]]
FORCES = [5.0, 10.0, 5.0]


@pytest.fixture(scope="module")
def robot():
    return load_robot("two_link_paper")


@pytest.fixture(scope="module")
def wall(robot):
    return FramePlane(robot, "tip", [-1.0, 0.0, 0.0], -0.6)


@pytest.fixture(scope="module")
def dist():
    return PeriodicTorque.build(2, amplitude=[0.5, 0.3], offset=[0.0, 0.2])


@pytest.fixture(scope="module")
def wall_run(robot, wall, dist):
    ctrl = HybridCycleController(wall, POINTS, FORCES, [1.0, 1.0, 1.0])
    return ctrl, simulate(robot, ctrl, RunOptions(cycles=10, initial_offset=[0.05, -0.05]), disturbance=dist)


def test_equation_7_along_a_trajectory(robot, wall, dist):
    """B S ζ̈ + γ = f + r^n + r^t − d at recorded states, with an independent RNEA and a finite-difference chart."""
    ctrl = HybridCycleController(wall, POINTS, FORCES, [1.0, 1.0, 1.0])
    fric = ViscousFriction(wall, 0.8)
    res = simulate(robot, ctrl, RunOptions(cycles=1, initial_offset=[0.05, -0.05], record=True, record_every=97),
                   plant=PinocchioPlant(tangential=fric), disturbance=dist)
    tr = res.trajectory
    chart = ctrl.chart
    assert tr.q.shape[0] >= 30
    moving = 0
    for q, v, a, f, chi, rt, d in zip(tr.q, tr.v, tr.a, tr.tau, tr.chi, tr.rt, tr.d, strict=True):
        S = chart.tangent(q)
        zeta, zd, zdd = chart.zeta(q), v[chart.independent], a[chart.independent]
        np.testing.assert_allclose(v, S @ zd, atol=1e-12)  # q̇ = S ζ̇ on the surface

        def d2(h, zeta=zeta, zd=zd, q=q):
            return (chart.s(zeta + h * zd, q) - 2 * q + chart.s(zeta - h * zd, q)) / h**2

        w = (4 * d2(1e-3) - d2(2e-3)) / 3  # s_{i,jk} ζ̇_j ζ̇_k by finite differences of s
        qdd = S @ zdd + w
        np.testing.assert_allclose(a, qdd, rtol=1e-5, atol=1e-5)  # finite-difference accuracy of w
        lhs = robot.inverse_dynamics(q, v, qdd)  # B S ζ̈ + γ  (γ = c + B w)
        np.testing.assert_allclose(lhs, f + wall.jacobian(q).T @ chi + rt - d, rtol=1e-5, atol=2e-5)
        np.testing.assert_allclose(rt, fric.torque(q, v), atol=1e-14)
        moving += np.abs(zd).max() > 0.05
    assert moving > 10  # the identity was checked while sliding, not only at rest
    assert res.meta["max_constraint_violation"] < 1e-9


def test_wall_converges_under_disturbance(wall_run):
    ctrl, res = wall_run
    assert not res.diverged and res.cycles == 10
    tan, force = res.errors["tangent"].max(axis=1), res.errors["force"].max(axis=1)
    assert tan[-1] < 1e-2 * tan[0] and force[-1] < 1e-2 * force[0]
    assert tan[-1] < 0.3 * tan[-4] and force[-1] < 0.3 * force[-4]  # geometric decrease
    assert res.meta["max_constraint_violation"] < 1e-9
    assert res.states.shape == (10, 3, 4) and res.blocks == ("tangent", "force")
    np.testing.assert_allclose(ctrl.targets[:, 3], FORCES)
    summ = res.summary()
    assert np.shape(summ["errors"]["tangent"]) == (10, 3) and np.shape(summ["errors"]["force"]) == (10, 3)
    assert set(summ["final"]) == {"tangent", "force"}
    assert summ["max_constraint_violation"] < 1e-9


def test_force_slow_recursion_in_simulation(wall_run):
    """χ_{h,k} − χ_{h,k−1} = Π_k ω_{h,k} (Π_k = 1) up to O(ε) on the robot; χ̇(t_k) = 0 at the slow level."""
    ctrl, res = wall_run
    eps = res.meta["eps"]
    chi = res.states[:, :, 3].ravel()
    omega = res.controls[:, :, -1].ravel()
    np.testing.assert_allclose(ctrl.P[0][3, 3], 1.0, rtol=1e-12)
    mismatch = np.abs(np.diff(chi) - omega[1:])
    assert mismatch.max() < 2 * eps * max(FORCES)  # ≈ ε|ω|: χ ≈ u_χ/(1 − ε) on a rigid surface
    assert np.abs(omega).max() > 4.0  # the recursion is checked on non-trivial force changes


def test_tilted_surface_model_converges(robot, wall, dist):
    th = np.deg2rad(2.0)
    n = np.array([-np.cos(th), -np.sin(th), 0.0])
    model = FramePlane(robot, "tip", n, n @ [0.6, 0.2, 0.0])
    ctrl = HybridCycleController(model, POINTS, FORCES, [1.0, 1.0, 1.0])
    res = simulate(robot, ctrl, RunOptions(cycles=8, initial_offset=[0.05, -0.05]),
                   plant=PinocchioPlant(constraint=wall), disturbance=dist)
    tan, force = res.errors["tangent"].max(axis=1), res.errors["force"].max(axis=1)
    assert not res.diverged
    assert tan[-1] < 2e-2 * tan[0] and force[-1] < 2e-2 * force[0]
    assert res.meta["max_constraint_violation"] < 1e-9  # measured on the true wall
    # the targets come from the model surface, so the arm really runs on a different surface
    assert np.abs(wall.value(ctrl.joint_points[0])[0]) > 1e-4


def test_lifted_lqr_on_stacked_state(robot, wall):
    ctrl = HybridCycleController(wall, POINTS, FORCES, [1.0, 1.0, 1.0], law="lifted-lqr")
    assert ctrl.slow_radius() < 1.0
    res = simulate(robot, ctrl, RunOptions(cycles=6, initial_offset=[0.05, -0.05]))
    tan = res.errors["tangent"].max(axis=1)
    assert not res.diverged and tan[-1] < 0.05 * tan[0]


@pytest.mark.hostile_api
def test_refusals(robot, wall):
    flat = FramePlane(robot, "tip", [0.0, 0.0, 1.0], 0.0)  # the planar arm cannot push on it: ∂ṽ/∂q = 0
    with pytest.raises(ConstraintError, match=r"G̃ .* rank-deficient"):
        HybridCycleController(flat, POINTS, FORCES, [1.0, 1.0, 1.0])
    far = FramePlane(robot, "tip", [-1.0, 0.0, 0.0], -1.5)
    with pytest.raises(ConstraintError, match="cannot project") as exc:
        HybridCycleController(far, POINTS, FORCES, [1.0, 1.0, 1.0])
    assert exc.value.field == "cycle.points[0]"
    with pytest.raises(ConfigError, match="forces"):
        HybridCycleController(wall, POINTS, [5.0, 10.0], [1.0, 1.0, 1.0])
    fold = [np.arccos(-1 / 3), -np.arccos(-1 / 3)]  # link 2 along x: ∂x/∂q2 = 0, ζ = q1 is singular there
    with pytest.raises(ConstraintError, match="ill-conditioned"):
        HybridCycleController(wall, [fold, *POINTS[1:]], FORCES, [1.0, 1.0, 1.0], independent=[0])


def test_ur5_on_a_line_two_force_components():
    """m = 2: the tool on a line, two normal-force components per point."""
    ur5 = load_robot("ur5")
    q0 = np.array([0.0, -1.2, 1.6, -1.97, -1.57, 0.0])
    line = FrameLine(ur5, "tool0", ur5.frame_position(q0, "tool0"), [0.0, 1.0, 0.0])
    pts = [q0 + np.array([0.2, 0, 0, 0, 0, 0.3]), q0, q0 + np.array([-0.2, 0.05, -0.05, 0.1, 0, 0])]
    ctrl = HybridCycleController(line, pts, [[3.0, 2.0], [5.0, -2.0], [3.0, 0.0]], [1.0, 1.0, 1.0])
    assert ctrl.targets.shape == (3, 3 * 4 + 2)
    res = simulate(ur5, ctrl, RunOptions(cycles=4, initial_offset=np.r_[0.02, np.zeros(5)]))
    tan, force = res.errors["tangent"].max(axis=1), res.errors["force"].max(axis=1)
    assert not res.diverged
    assert tan[-1] < 0.4 * tan[0] and force[-1] < 0.4 * force[0]
    assert res.meta["max_constraint_violation"] < 1e-9


def test_leaving_the_chart_domain_stops_the_run(robot, wall):
    """Points near the chart's fold (link 2 along x at q1 = −1.91 rad) and an aggressive law:
    the run stops with a clear reason instead of producing NaN."""
    near_fold = [[-1.249, 2.014], [-0.411, 1.499], [-1.818, 2.094]]  # the last point is 0.09 rad from the fold
    ctrl = HybridCycleController(wall, near_fold, FORCES, [1.0, 1.0, 1.0], law="lifted-lqr",
                                 law_options={"q_int": 1.0})
    res = simulate(robot, ctrl, RunOptions(cycles=3, initial_offset=[0.05, -0.05]))
    assert res.diverged and "left the chart's domain" in res.stop_reason
    assert res.cycles < 3


def test_force_fed_back_one_sample_late_diverges(robot, wall):
    """Why the force loop is solved inside the step: with χ taken from the previous step,
    law (10) multiplies the force error by about −1/ε per step."""
    from cyclic_arm.inner import HybridHighGainLoop

    ctrl = HybridCycleController(wall, POINTS, FORCES, [1.0, 1.0, 1.0])
    eps, dt, n = 1e-3, 1e-3, 2
    loop = HybridHighGainLoop(eps, ctrl.independent, n, 1)
    q, v = ctrl.joint_points[-1].copy(), np.zeros(n)
    J = wall.jacobian(q)
    S = ctrl.chart.tangent(q)
    chi_late = np.array([5.0 + 1e-6])  # a 1 µN error in the delayed reading
    loop.reset(robot.nonlinear_effects(q, v) - J.T @ [5.0], S, J, np.array([5.0]))
    growth = []
    for _ in range(6):
        S, J = ctrl.chart.tangent(q), wall.jacobian(q)
        f0, D, C = loop.law(S, J, loop.u_zeta, loop.u_chi)
        B, c = robot.mass_matrix(q), robot.nonlinear_effects(q, v)
        K = np.block([[B + dt * D, -J.T], [J, np.zeros((1, 1))]])
        sol = np.linalg.solve(K, np.r_[f0 - C @ chi_late - D @ v - c, -wall.drift(q, v)])
        growth.append(abs(sol[n] - 5.0) / abs(chi_late[0] - 5.0))
        chi_late = sol[n:]
    # on the true surface a joint torque −(1/ε)J'δχ is absorbed entirely by the reaction (q̈ is
    # unchanged), so the delayed error is multiplied by exactly 1/ε at every step: divergence
    np.testing.assert_allclose(growth, 1.0 / eps, rtol=1e-6)
    assert abs(chi_late[0]) > 1e6

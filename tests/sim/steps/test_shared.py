"""The shared-surface hybrid steps (Python and native; one pin.forwardDynamics a step) against the KKT step."""

import numpy as np
import pytest
from problems import run_on_surface

from cyclic_arm import (
    ConfigError,
    HybridCycleController,
    PeriodicTorque,
    PinocchioPlant,
    RunOptions,
    SimulationError,
    load_robot,
    simulate,
)
from cyclic_arm.constraint import CallableConstraint, FrameLine, FramePlane, FrameSphere, ViscousFriction, project
from cyclic_arm.errors import LeftChartError
from cyclic_arm.sim.steps import Grid, HybridProblem, SharedSurfaceStep, make_step

POINTS = [[-0.983, 1.885], [-0.106, 1.231], [-0.558, 1.612]]
FORCES = [5.0, 10.0, 5.0]
PANDA_POINTS = [[0.3, -0.685, 0.0, -2.256, 0.0, 1.571, 0.785], [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785],
                [-0.3, -0.685, 0.1, -2.356, 0.0, 1.671, 0.785]]



def problem(robot, surface, *, eps=1e-3, chart_limit=1e2, side=1.0, **terms):
    return HybridProblem(robot, surface, surface, np.array([0]), eps=eps, dt=1e-3, alpha=250.0,
                         chart_limit=chart_limit, side=side, projection_tol=1e-12, **terms)


@pytest.fixture(scope="module")
def robot(two_link):
    return two_link


@pytest.fixture(params=["shared-surface", pytest.param("native", marks=pytest.mark.native)])
def fast_step(request):
    return request.param


def both(robot, surface, points, fast_step, **kwargs):
    out = {}
    for step in (fast_step, "general"):
        ctrl = HybridCycleController(surface, points, FORCES, [1.0, 1.0, 1.0])
        out[step] = run_on_surface(robot, ctrl, step=step, **kwargs)
    return out[fast_step], out["general"]


def test_equals_the_general_step_under_a_periodic_disturbance(robot, wall, fast_step):
    dist = PeriodicTorque.build(2, amplitude=[0.5, 0.3], offset=[0.0, 0.2])
    fast, general = both(robot, wall, POINTS, fast_step, cycles=6, disturbance=dist, initial_offset=[0.05, -0.05])
    assert fast.meta["step"] == fast_step and general.meta["step"] == "general"
    assert fast.cycles == general.cycles == 6
    np.testing.assert_allclose(fast.states, general.states, rtol=0, atol=1e-9)
    np.testing.assert_allclose(fast.torques, general.torques, rtol=0, atol=1e-8)
    # the comparison is not vacuous: the run moved and converged
    tangent = fast.errors["tangent"].max(axis=1)
    assert tangent[0] > 0.1 and tangent[-1] < 0.1 * tangent[0]
    for key in ("max_constraint_violation", "max_constraint_defect_before_projection"):
        assert fast.meta[key] == pytest.approx(general.meta[key], rel=1e-3, abs=1e-14)
    assert fast.meta["max_constraint_violation"] < 1e-11
    assert fast.meta["projections"] == general.meta["projections"]


def test_recorded_trajectories_agree(robot, wall, fast_step):
    dist = PeriodicTorque.build(2, amplitude=[0.5, 0.3], offset=[0.0, 0.2])
    fast, general = both(robot, wall, POINTS, fast_step, cycles=1, disturbance=dist, initial_offset=[0.05, -0.05],
                         record=True, record_every=37)
    a, b = fast.trajectory, general.trajectory
    assert a.t.size == b.t.size > 50
    np.testing.assert_array_equal(a.t, b.t)
    for name, atol in (("q", 1e-10), ("v", 1e-9), ("a", 1e-6), ("tau", 1e-6), ("chi", 1e-7), ("d", 1e-12)):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=0, atol=atol, err_msg=name)
    assert np.abs(a.d).max() > 0.1  # the disturbance was recorded, not left at zero
    # the recorded velocity is the projected one: J q̇ = 0 at the step start
    assert max(abs(float(wall.jacobian(q)[0] @ v)) for q, v in zip(a.q, a.v, strict=True)) < 1e-12


def test_panda_on_a_table_equals_the_general_step(panda, fast_step):
    table = FramePlane(panda, "panda_hand_tcp", [0.0, 0.0, 1.0], 0.45)
    fast, general = both(panda, table, PANDA_POINTS, fast_step, cycles=2, initial_offset=np.r_[0.02, np.zeros(6)])
    assert fast.meta["step"] == fast_step
    np.testing.assert_allclose(fast.states, general.states, rtol=0, atol=1e-9)
    assert fast.errors["force"][-1].max() < fast.errors["force"][0].max()


def test_general_step_is_used_where_the_shared_one_does_not_apply(robot, wall):
    tilted = FramePlane(robot, "tip", [-np.cos(0.03), np.sin(0.03), 0.0], -0.6)
    ctrl = HybridCycleController(tilted, POINTS, FORCES, [1.0, 1.0, 1.0])
    res = simulate(robot, ctrl, RunOptions(cycles=1), plant=PinocchioPlant(constraint=wall))
    assert res.meta["step"] == "general"  # the controller's surface is not the true one
    ctrl = HybridCycleController(wall, POINTS, FORCES, [1.0, 1.0, 1.0])
    res = simulate(robot, ctrl, RunOptions(cycles=1), plant=PinocchioPlant(tangential=ViscousFriction(wall, 0.5)))
    assert res.meta["step"] == "general"  # a tangential reaction


def applies(robot, surface, *, eps=1e-3, state_disturbance=False):
    dist = PeriodicTorque.build(robot.nv, amplitude=[0.1] * robot.nv) if state_disturbance else None
    return SharedSurfaceStep.refusal(problem(robot, surface, eps=eps, disturbance=dist)) is None


def test_applies_only_to_one_affine_frame_constraint_of_the_same_model(robot, wall):
    assert applies(robot, wall)
    assert applies(load_robot("two_link_paper"), wall)  # an equal model loaded again
    assert not applies(robot, wall, state_disturbance=True)
    assert not applies(robot, wall, eps=1.0)  # (1/ε − 1) J' = 0: the general step reports the singular system
    assert not applies(robot, FrameSphere(robot, "tip", [0.0, 0.0, 0.0], 0.7))  # not affine
    assert not applies(robot, CallableConstraint(lambda q: [q[0] + q[1] - 0.9], 2, 1))  # no frame
    ur5 = load_robot("ur5")
    assert not applies(ur5, FrameLine(ur5, "tool0", [0.4, 0.1, 0.4], [0.0, 0.0, 1.0]))  # m = 2
    heavy = load_robot("two_link_paper")
    heavy.model.inertias[1].mass *= 2.0
    assert not applies(heavy, wall)  # the plane was built on another model
    with pytest.raises(ConfigError, match="use step 'auto' or 'general'"):
        make_step("shared-surface", problem(heavy, wall))


def test_both_steps_stop_at_the_chart_fold_alike(robot, wall, fast_step):
    near_fold = [[-1.249, 2.014], [-0.411, 1.499], [-1.818, 2.094]]  # as in tests/sim/test_hybrid.py
    out = []
    for step in (fast_step, "general"):
        ctrl = HybridCycleController(wall, near_fold, FORCES, [1.0, 1.0, 1.0], law="lifted-lqr",
                                     law_options={"q_int": 1.0})
        out.append(simulate(robot, ctrl, RunOptions(cycles=3, initial_offset=[0.05, -0.05], step=step)))
    fast, general = out
    assert fast.meta["step"] == fast_step
    assert fast.diverged and general.diverged and "left the chart's domain" in fast.stop_reason
    assert fast.stop_reason == general.stop_reason  # the same q, to the printed 4 decimals
    np.testing.assert_allclose(fast.states, general.states, rtol=0, atol=1e-9)


def test_state_after_an_interval_stopped_at_the_chart_limit(robot, wall, fast_step):
    """χ and q̈ in the stepper's state keep their meaning when an interval stops early."""
    q0 = project(wall, np.array(POINTS[1]))
    jac = wall.jacobian(q0)[0]
    side = float(np.sign(jac[1]))
    ratio = np.linalg.norm(jac) / (side * jac[1])  # σ_max(J)/|J_D| at the start
    stepper = make_step(fast_step, problem(robot, wall, chart_limit=1.02 * ratio, side=side))
    stepper.x[stepper.slices["q"]] = q0
    ns = 200
    kuz = np.zeros((ns, 2))
    kuz[:, 0] = 1e3 * 0.5  # (1/ε) u_ζ: ζ̇ → 0.5 rad/s, towards a worse-conditioned chart
    kuc = np.full((ns, 1), 5.0e3)  # (1/ε) u_χ for 5 N
    with pytest.raises(LeftChartError) as info:
        stepper.run(Grid(0.0, 0, kuz, kuc))
    x = stepper.x
    assert np.abs(info.value.q - q0).max() > 1e-3  # it stopped after some steps, not at once
    assert abs(x[stepper.slices["chi"]][0] - 5.0) < 0.1  # χ in newtons, not λ = −(1/ε − 1) χ
    np.testing.assert_array_equal(x[stepper.slices["a"]], stepper.data.ddq)  # the last step's q̈
    assert abs(float(wall.jacobian(info.value.q)[0] @ x[stepper.slices["v"]])) < 1e-6


@pytest.mark.hostile_api
def test_unknown_step_is_refused(robot, wall):
    ctrl = HybridCycleController(wall, POINTS, FORCES, [1.0, 1.0, 1.0])
    with pytest.raises(ConfigError, match="unknown step 'fast'"):
        simulate(robot, ctrl, RunOptions(cycles=1, step="fast"))


@pytest.mark.hostile_api
def test_shared_steps_refuse_per_step_terms_and_wrong_grids(robot, wall, fast_step):
    with pytest.raises(ConfigError, match="no state-dependent disturbance or tangential reaction"):
        make_step(fast_step, problem(robot, wall, tangential=ViscousFriction(wall, 0.5)))
    stepper = make_step(fast_step, problem(robot, wall))
    with pytest.raises(SimulationError, match="interval grids"):
        stepper.run(Grid(0.0, 0, np.zeros((3, 2)), np.zeros((4, 1))))

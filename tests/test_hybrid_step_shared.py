"""The shared-surface hybrid step (one pin.forwardDynamics per step) against the general KKT step."""

import numpy as np
import pytest

from cyclic_arm import ConfigError, HybridCycleController, PeriodicTorque, load_robot, simulate_hybrid
from cyclic_arm.constraint import FrameLine, FramePlane, ViscousFriction

POINTS = [[-0.983, 1.885], [-0.106, 1.231], [-0.558, 1.612]]
FORCES = [5.0, 10.0, 5.0]
PANDA_POINTS = [[0.3, -0.685, 0.0, -2.256, 0.0, 1.571, 0.785], [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785],
                [-0.3, -0.685, 0.1, -2.356, 0.0, 1.671, 0.785]]


@pytest.fixture(scope="module")
def robot():
    return load_robot("two_link_paper")


@pytest.fixture(scope="module")
def wall(robot):
    return FramePlane(robot, "tip", [-1.0, 0.0, 0.0], -0.6)


def both(robot, surface, points, **kwargs):
    out = {}
    for step in ("auto", "general"):
        ctrl = HybridCycleController(surface, points, FORCES, [1.0, 1.0, 1.0])
        out[step] = simulate_hybrid(robot, ctrl, step=step, **kwargs)
    return out["auto"], out["general"]


def test_equals_the_general_step_under_a_periodic_disturbance(robot, wall):
    dist = PeriodicTorque.build(2, amplitude=[0.5, 0.3], offset=[0.0, 0.2])
    fast, general = both(robot, wall, POINTS, cycles=6, disturbance=dist, initial_offset=[0.05, -0.05])
    assert fast.meta["hybrid_step"] == "shared-surface" and general.meta["hybrid_step"] == "general"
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


def test_recorded_trajectories_agree(robot, wall):
    dist = PeriodicTorque.build(2, amplitude=[0.5, 0.3], offset=[0.0, 0.2])
    fast, general = both(robot, wall, POINTS, cycles=1, disturbance=dist, initial_offset=[0.05, -0.05],
                         record=True, record_every=37)
    a, b = fast.trajectory, general.trajectory
    assert a.t.size == b.t.size > 50
    np.testing.assert_array_equal(a.t, b.t)
    for name, atol in (("q", 1e-10), ("v", 1e-9), ("a", 1e-6), ("tau", 1e-6), ("chi", 1e-7), ("d", 1e-12)):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=0, atol=atol, err_msg=name)
    assert np.abs(a.d).max() > 0.1  # the disturbance was recorded, not left at zero
    # the recorded velocity is the projected one: J q̇ = 0 at the step start
    assert max(abs(float(wall.jacobian(q)[0] @ v)) for q, v in zip(a.q, a.v, strict=True)) < 1e-12


def test_panda_on_a_table_equals_the_general_step():
    panda = load_robot("panda", locked_joints=["panda_finger_joint1", "panda_finger_joint2"])
    table = FramePlane(panda, "panda_hand_tcp", [0.0, 0.0, 1.0], 0.45)
    fast, general = both(panda, table, PANDA_POINTS, cycles=2, initial_offset=np.r_[0.02, np.zeros(6)])
    assert fast.meta["hybrid_step"] == "shared-surface"
    np.testing.assert_allclose(fast.states, general.states, rtol=0, atol=1e-9)
    assert fast.errors["force"][-1].max() < fast.errors["force"][0].max()


def test_general_step_is_used_where_the_shared_one_does_not_apply(robot, wall):
    tilted = FramePlane(robot, "tip", [-np.cos(0.03), np.sin(0.03), 0.0], -0.6)
    ctrl = HybridCycleController(tilted, POINTS, FORCES, [1.0, 1.0, 1.0])
    res = simulate_hybrid(robot, ctrl, wall, cycles=1)
    assert res.meta["hybrid_step"] == "general"  # the controller's surface is not the true one
    ctrl = HybridCycleController(wall, POINTS, FORCES, [1.0, 1.0, 1.0])
    res = simulate_hybrid(robot, ctrl, cycles=1, tangential=ViscousFriction(wall, 0.5))
    assert res.meta["hybrid_step"] == "general"  # a tangential reaction
    ur5 = load_robot("ur5")
    line = FrameLine(ur5, "tool0", [0.4, 0.1, 0.4], [0.0, 0.0, 1.0])
    assert line.m == 2
    from cyclic_arm.hybrid_step_shared import SharedSurfaceIntegrator

    assert not SharedSurfaceIntegrator.applies(ur5, line, line, state_disturbance=False, tangential=False)
    assert SharedSurfaceIntegrator.applies(robot, wall, wall, state_disturbance=False, tangential=False)
    assert not SharedSurfaceIntegrator.applies(robot, wall, wall, state_disturbance=True, tangential=False)


def test_unknown_step_is_refused(robot, wall):
    ctrl = HybridCycleController(wall, POINTS, FORCES, [1.0, 1.0, 1.0])
    with pytest.raises(ConfigError, match="unknown step 'fast'"):
        simulate_hybrid(robot, ctrl, cycles=1, step="fast")


def test_shared_step_refuses_per_step_terms(robot, wall):
    from cyclic_arm import SimulationError
    from cyclic_arm.hybrid_step_shared import SharedSurfaceIntegrator

    stepper = SharedSurfaceIntegrator(robot, wall, wall, np.array([0]), eps=1e-3, dt=1e-3, alpha=250.0,
                                      chart_limit=1e2, side=1.0, projection_tol=1e-12)
    with pytest.raises(SimulationError, match="general step"):
        stepper.run(np.zeros((3, 2)), np.zeros((3, 1)), None, 0.0, None, ViscousFriction(wall, 0.5), False)

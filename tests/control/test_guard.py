import numpy as np
import pytest
from problems import UR5_POINTS

import cyclic_arm as ca
from cyclic_arm import RunOptions, simulate
from cyclic_arm.control.guard import LimitGuard


def test_guard_scales_an_unsafe_plan_into_the_limits(two_link, paper_cycle):
    ctrl = ca.CyclicController(paper_cycle, gain=0.5)
    z0 = ctrl.targets[-1]
    ctrl.reset(z0)
    guard = LimitGuard(two_link)
    w_nominal = ctrl.plan(0, z0)
    assert guard.violation(ctrl, 0, z0, w_nominal) < 0  # the slow plan of the cycle is feasible
    # an update that makes the motion 5x too large (e.g. answering a measured acceleration spike)
    w_bad = 5.0 * w_nominal
    assert guard.violation(ctrl, 0, z0, w_bad) > 0
    w_sent = guard(ctrl, 0, 0, z0, w_bad)
    assert guard.violation(ctrl, 0, z0, w_sent) <= 0
    ev = guard.events[-1]
    assert (ev.cycle, ev.interval) == (1, 1) and 0 < ev.step < 1 and ev.before > 0 >= ev.after
    # the sent control is the scaled update, and the law adopted it
    ref = ctrl.design.nominal_controls()[0]
    np.testing.assert_allclose(w_sent, ref + ev.step * (w_bad - ref), rtol=1e-12)
    np.testing.assert_allclose(ctrl.plan(0, z0), w_sent, rtol=1e-9, atol=1e-9)


def test_guard_violation_matches_an_independent_evaluation(two_link, paper_cycle):
    # the slow plan of poly3 from rest: q = q0 + ∫∫∫ u with u = w1 t + w2 t² + w3 t³, per joint
    ctrl = ca.CyclicController(paper_cycle, gain=0.5)
    z0 = ctrl.targets[-1]
    w = ctrl.design.nominal_controls()[0] * 3.0
    t = np.linspace(0, 1, 2001)
    w1, w2, w3 = w[:2], w[2:4], w[4:6]
    v = np.outer(t**3 / 6, w1) + np.outer(t**4 / 12, w2) + np.outer(t**5 / 20, w3)
    guard = LimitGuard(two_link, check_effort=False, samples=2001)
    q = z0[:2] + np.outer(t**4 / 24, w1) + np.outer(t**5 / 60, w2) + np.outer(t**6 / 120, w3)
    expected = max(np.max(np.abs(q) / np.pi - 1), np.max(np.abs(v) / 10.0 - 1))
    assert guard.violation(ctrl, 0, z0, w) == pytest.approx(expected, rel=1e-9, abs=1e-12)


def test_guard_is_silent_when_the_plans_are_safe(ur5):
    cyc = ca.Cycle(points=UR5_POINTS, durations=[1.0, 1.0, 1.0])
    dist = ca.PeriodicTorque.build(6, amplitude=np.full(6, 2.0))
    plain = simulate(ur5, ca.CyclicController(cyc), RunOptions(cycles=3, initial_offset=np.full(6, 0.02)),
                     disturbance=dist)
    guard = LimitGuard(ur5)
    guarded = simulate(ur5, ca.CyclicController(cyc), RunOptions(cycles=3, initial_offset=np.full(6, 0.02),
                                                                 guard=guard), disturbance=dist)
    assert guard.events == []
    np.testing.assert_array_equal(plain.states, guarded.states)


@pytest.mark.hostile_api
def test_guard_settings_are_checked(two_link):
    with pytest.raises(ca.ConfigError, match=r"guard\.margin"):
        LimitGuard(two_link, margin=1.5)


def test_joints_without_a_bound_are_skipped_not_nan():
    """Kinova's continuous joints have no position limit: the guard still measures the other bounds."""
    robot = ca.load_robot("kinova")
    assert np.isinf(robot.lower).sum() == 3
    mid = np.where(np.isfinite(robot.lower), 0.5 * (np.nan_to_num(robot.lower) + np.nan_to_num(robot.upper)), 0.0)
    cycle = ca.Cycle([mid + 0.05, mid - 0.05], [1.0, 1.0])
    ctrl = ca.CyclicController(cycle, gain=0.5)
    z0 = ctrl.targets[-1]
    w = ctrl.design.nominal_controls()[0]
    guard = LimitGuard(robot, check_effort=False, samples=501)
    n, t = 6, np.linspace(0, 1, 501)  # the poly3 plan from rest, as in the test above
    w1, w2, w3 = w[:n], w[n:2 * n], w[2 * n:]
    v = np.outer(t**3 / 6, w1) + np.outer(t**4 / 12, w2) + np.outer(t**5 / 20, w3)
    q = z0[:n] + np.outer(t**4 / 24, w1) + np.outer(t**5 / 60, w2) + np.outer(t**6 / 120, w3)
    bounded = np.isfinite(robot.lower)
    half = 0.5 * (robot.upper[bounded] - robot.lower[bounded]) * guard.margin
    centre = 0.5 * (robot.upper[bounded] + robot.lower[bounded])
    expected = max(np.max(np.abs(q[:, bounded] - centre) / half - 1),
                   np.max(np.abs(v) / (robot.velocity_limit * guard.margin) - 1))
    got = guard.violation(ctrl, 0, z0, w)
    assert np.isfinite(got) and got == pytest.approx(expected, rel=1e-9)
    assert guard.violation(ctrl, 0, z0, 50.0 * w) > 0  # a plan 50x too fast is caught

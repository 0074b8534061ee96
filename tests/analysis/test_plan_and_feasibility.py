"""The slow plan against closed forms and finite differences; feasibility on UR5."""

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from cyclic_arm import Cycle, CyclicController, PeriodicTorque, Robot
from cyclic_arm.analysis.feasibility import check_plan, find_violations, format_report
from cyclic_arm.analysis.plan import slow_plan
from cyclic_arm.cli.app import main

ROOT = Path(__file__).resolve().parents[2]
CYCLE = Cycle([[np.pi / 4, -np.pi / 4], [np.pi / 4, 0.0], [0.0, 0.0]], [1.0, 0.8, 1.2])


def test_min_energy_plan_is_the_minimum_jerk_quintic(two_link):
    # rest-to-rest least ∫ jerk²: q = q0 + Δ(10τ³ − 15τ⁴ + 6τ⁵), cost 720 ‖Δ‖² / δ⁵
    plan = slow_plan(CyclicController(CYCLE, basis="min-energy"), samples=50)
    pts = CYCLE.points
    for k, d in enumerate(CYCLE.durations):
        sel = plan.interval == k
        tau = (plan.t[sel] - plan.t[sel][0]) / d
        delta = pts[k] - pts[k - 1]
        q = pts[k - 1] + np.outer(10 * tau**3 - 15 * tau**4 + 6 * tau**5, delta)
        np.testing.assert_allclose(plan.q[sel], q, atol=1e-12)
        np.testing.assert_allclose(plan.energy[k], 720 * delta @ delta / d**5, rtol=1e-10)


@pytest.mark.parametrize("basis", ["poly3", "legendre:4"])
def test_plan_reaches_targets_and_is_differentially_consistent(basis):
    plan = slow_plan(CyclicController(CYCLE, basis=basis), samples=400)
    for k in range(3):
        sel = np.flatnonzero(plan.interval == k)
        np.testing.assert_allclose(plan.q[sel[-1]], CYCLE.points[k], atol=1e-12)
        np.testing.assert_allclose(plan.q[sel[0]], CYCLE.points[k - 1], atol=1e-12)
        np.testing.assert_allclose(plan.v[sel[[0, -1]]], 0.0, atol=1e-11)
        np.testing.assert_allclose(plan.a[sel[[0, -1]]], 0.0, atol=1e-10)
        t = plan.t[sel]
        h = t[1] - t[0]
        for x, dx in ((plan.q, plan.v), (plan.v, plan.a), (plan.a, plan.u)):
            xs = x[sel]  # five-point central difference, error O(h⁴)
            fd = (-xs[4:] + 8 * xs[3:-1] - 8 * xs[1:-3] + xs[:-4]) / (12 * h)
            np.testing.assert_allclose(fd, dx[sel][2:-2], atol=1e-7 * max(1.0, np.abs(dx[sel]).max()))


def test_plan_torques_are_b_qdd_plus_c_plus_d(two_link):
    dist = PeriodicTorque.build(2, amplitude=[0.5, 0.3], offset=[0.0, 0.2])
    plan = slow_plan(CyclicController(CYCLE, basis="poly3"), two_link, samples=40, disturbance=dist)
    d = dist.with_period(CYCLE.period)
    for i in range(0, plan.t.size, 7):
        q, v, a = plan.q[i], plan.v[i], plan.a[i]
        tau = two_link.mass_matrix(q) @ a + two_link.nonlinear_effects(q, v) + d.torque(plan.t[i], q, v)
        np.testing.assert_allclose(plan.tau[i], tau, rtol=1e-10, atol=1e-10)


def test_violations_report_the_worst_sample_against_a_lowered_limit(two_link):
    model = pin.Model(two_link.model)
    model.effortLimit = np.array([3.0, 1e3])
    model.velocityLimit = np.array([1e3, 1.0])
    low = Robot("two_link_low", model)
    ctrl = CyclicController(CYCLE, basis="poly3")
    rep = check_plan(ctrl, low, samples=200)
    assert not rep.feasible
    plan = rep.plan
    for v in rep.violations:
        sel = plan.interval == v.interval - 1
        j = low.joint_names.index(v.joint)
        arr = {"effort": plan.tau, "velocity": plan.v}[v.quantity][sel, j]
        assert {"effort": 0, "velocity": 1}[v.quantity] == j
        assert abs(v.value) == pytest.approx(np.abs(arr).max(), rel=1e-12)
        assert abs(v.value) > v.limit
    # every interval whose peak exceeds a limit is reported, and only those
    for k in range(3):
        sel = plan.interval == k
        assert any(v.quantity == "effort" and v.interval == k + 1 for v in rep.violations) == bool(
            np.abs(plan.tau[sel, 0]).max() > 3.0)
    assert find_violations(plan, two_link) == []
    assert "INFEASIBLE" in format_report(rep)


def test_ur5_short_cycle_is_flagged_and_long_one_passes(capsys, tmp_path):
    assert main(["check", str(ROOT / "examples/scenarios/ur5_fast.toml")]) == 4
    text = capsys.readouterr().out
    assert "INFEASIBLE" in text and "effort" in text
    assert main(["check", str(ROOT / "examples/scenarios/ur5_feasible.toml"), "--out", str(tmp_path)]) == 0
    assert "feasible" in capsys.readouterr().out
    csv = (tmp_path / "plan.csv").read_text().splitlines()
    assert len(csv) == 1 + 3 * 401 and csv[0].startswith("t,interval,q_shoulder_pan_joint")


def test_ur5_fast_torques_exceed_effort_limits(ur5):
    from cyclic_arm.scenario import build, load_scenario

    b = build(load_scenario(ROOT / "examples/scenarios/ur5_fast.toml"))
    robot, ctrl = b.robot, b.controller
    rep = check_plan(ctrl, robot, samples=100)
    over = np.abs(rep.plan.tau) > robot.effort_limit
    assert over.any()
    assert {v.joint for v in rep.violations if v.quantity == "effort"} == {
        robot.joint_names[j] for j in np.flatnonzero(over.any(axis=0))}


@pytest.mark.hostile_cli
def test_check_bad_input_exits_2(capsys):
    assert main(["check", "no/such/file.toml"]) == 2
    assert capsys.readouterr().err.startswith("error: scenario:")

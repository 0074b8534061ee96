import numpy as np
import pytest
from problems import PANDA_POINTS, UR5_POINTS, run_with

import cyclic_arm as ca
from cyclic_arm import RunOptions, simulate

OFFSET = [0.05, -0.05]


def run(robot, cycle, **kw):
    ctrl = ca.CyclicController(cycle, gain=kw.pop("gain", 0.5), law=kw.pop("law", "paper"))
    return run_with(robot, ctrl, **{"cycles": 40, "eps": 1e-3, "dt": 1e-3, **kw})


@pytest.mark.parametrize("eps", [1e-3, 3e-4])
@pytest.mark.parametrize("disturbed", [False, True])
def test_two_link_converges_and_rejects_periodic_disturbance(
    two_link, paper_cycle, paper_disturbance, eps, disturbed
):
    dist = paper_disturbance if disturbed else None
    res = run(two_link, paper_cycle, eps=eps, initial_offset=OFFSET, disturbance=dist)
    fin = res.final()
    assert not res.diverged and res.cycles == 40
    assert fin["position"] < 1e-6
    assert fin["velocity"] < 1e-5
    # the first cycle is far from the cycle: convergence is measured, not assumed
    assert res.errors["position"][0].max() > 1e-3


def test_lifted_lqr_law_converges_on_the_robot(two_link, paper_cycle, paper_disturbance):
    res = run(two_link, paper_cycle, law="lifted-lqr", initial_offset=OFFSET, disturbance=paper_disturbance)
    assert res.final()["position"] < 1e-6 and res.final()["velocity"] < 1e-5


def test_non_periodic_disturbance_is_not_rejected(two_link, paper_cycle):
    # same amplitude, period 0.7 T: no longer an exact control exists, a residual error stays
    dist = ca.PeriodicTorque.build(2, amplitude=[0.5, 0.3], period=0.7 * paper_cycle.period)
    res = run(two_link, paper_cycle, initial_offset=OFFSET, disturbance=dist)
    assert not res.diverged
    assert res.final()["position"] > 1e-5


def test_state_dependent_disturbance_path(two_link, paper_cycle):
    # viscous friction d = 0.05 q̇ (autonomous, hence trivially T-periodic) goes through the per-step path
    dist = ca.CallableDisturbance(lambda t, q, v: 0.05 * v)
    res = run(two_link, paper_cycle, initial_offset=OFFSET, disturbance=dist)
    assert res.final()["position"] < 1e-6


def test_too_large_eps_is_stopped_as_diverged(two_link, paper_cycle, paper_disturbance):
    res = run(two_link, paper_cycle, eps=1e-2, initial_offset=OFFSET, disturbance=paper_disturbance)
    assert res.diverged and res.cycles < 40
    assert "position error" in res.stop_reason
    assert np.all(np.isfinite(res.states))
    summary = res.summary()
    assert summary["diverged"] is True and summary["cycles"] == res.cycles


def test_halving_dt_changes_the_converged_cycle_little(two_link, paper_cycle, paper_disturbance):
    runs = [run(two_link, paper_cycle, dt=dt, initial_offset=OFFSET, disturbance=paper_disturbance, record=True,
                record_every=every) for dt, every in [(1e-3, 4), (5e-4, 8)]]
    t0 = 39 * paper_cycle.period
    q = [r.trajectory.q[r.trajectory.t > t0] for r in runs]
    assert q[0].shape == q[1].shape and q[0].shape[0] == 750
    # stated tolerance: the last cycle's joint trajectories agree to 2e-3 rad (first-order scheme)
    assert np.max(np.abs(q[0] - q[1])) < 2e-3
    for r in runs:
        assert r.final()["position"] < 1e-8


def test_first_order_in_dt(two_link, paper_cycle):
    # Richardson: the change from dt to dt/2 is about twice the change from dt/2 to dt/4
    res = [run(two_link, paper_cycle, cycles=2, dt=dt, initial_offset=OFFSET, record=True, record_every=m)
           for dt, m in [(1e-3, 2), (5e-4, 4), (2.5e-4, 8)]]
    d1 = np.max(np.abs(res[0].trajectory.q - res[1].trajectory.q))
    d2 = np.max(np.abs(res[1].trajectory.q - res[2].trajectory.q))
    assert 1.5 < d1 / d2 < 2.6


def test_errors_equal_measured_state_minus_target(two_link, paper_cycle):
    res = run(two_link, paper_cycle, cycles=3, initial_offset=OFFSET, record=True, record_every=1)
    tr = res.trajectory
    # the recorded position at each interval end equals the measured slow state's position block
    ends = np.cumsum(np.tile(paper_cycle.durations, 3))
    idx = [int(np.argmin(np.abs(tr.t - t))) for t in ends]
    np.testing.assert_allclose(tr.q[idx], res.states[:, :, :2].reshape(-1, 2), atol=1e-12)
    expected = np.abs(res.states[:, :, :2] - res.targets[None, :, :2]).max(axis=2)
    np.testing.assert_allclose(res.errors["position"], expected, atol=0)


def test_starts_in_equilibrium_with_gravity(ur5):
    cyc = ca.Cycle(points=UR5_POINTS, durations=[1.0, 1.0, 1.0])
    ctrl = ca.CyclicController(cyc)
    res = simulate(ur5, ctrl, RunOptions(cycles=1, record=True, record_every=1))
    # at t = dt the robot has barely moved although gravity acts: the loop holds it
    assert np.max(np.abs(res.trajectory.q[0] - cyc.points[-1])) < 1e-6


@pytest.mark.parametrize("name, points", [("ur5", UR5_POINTS), ("panda", PANDA_POINTS)])
def test_six_and_seven_dof_arms_converge(request, name, points):
    robot = request.getfixturevalue(name)
    cyc = ca.Cycle(points=points, durations=[1.0, 1.0, 1.0])
    res = run(robot, cyc, initial_offset=np.full(robot.nv, 0.02))
    assert not res.diverged
    assert res.final()["position"] < 1e-4
    assert res.errors["position"][0].max() > 1e-2


def test_limit_violation_matches_trajectory(tmp_path, two_link, paper_cycle):
    from cyclic_arm.robot.catalog import bundled_urdf

    text = bundled_urdf("two_link_paper").read_text().replace('lower="-3.14159265358979"', 'lower="-0.8"')
    path = tmp_path / "tight.urdf"
    path.write_text(text)
    tight = ca.load_robot(str(path))
    res = run(tight, paper_cycle, cycles=4, initial_offset=[0.0, 0.0], record=True, record_every=1)
    expected = max(0.0, float(np.max(tight.lower - res.trajectory.q)))
    assert expected > 0  # joint 2 overshoots -0.8 rad on its way to -pi/4
    assert res.limit_violation["position"] == pytest.approx(expected, rel=1e-12)


def test_results_round_trip(tmp_path, two_link, paper_cycle):
    import json

    res = run(two_link, paper_cycle, cycles=3, initial_offset=OFFSET, record=True)
    res.save(tmp_path)
    summary = json.loads((tmp_path / "summary.json").read_text())
    for key in ("robot", "nv", "cycles", "eps", "gain", "errors", "final", "diverged", "max_limit_violation",
                "wall_time_s", "steps"):
        assert key in summary
    assert np.array(summary["errors"]["position"]).shape == (3, 3)
    back = ca.Results.load(tmp_path)
    np.testing.assert_array_equal(back.states, res.states)
    np.testing.assert_array_equal(back.trajectory.q, res.trajectory.q)
    assert not list(tmp_path.glob("*.tmp"))


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"dt": 0.0}, "simulation.dt"),
        ({"dt": 2.0}, "larger than the shortest"),
        ({"dt": 0.0007}, "divide"),
        ({"eps": -1e-3}, "controller.eps"),
        ({"cycles": 0}, "simulation.cycles"),
        ({"initial_offset": [0.1]}, "initial_offset"),
    ],
)
@pytest.mark.hostile_api
def test_bad_simulation_arguments(two_link, paper_cycle, kwargs, match):
    with pytest.raises(ca.ConfigError, match=match):
        run(two_link, paper_cycle, **kwargs)


@pytest.mark.hostile_api
def test_wrong_point_dimension_and_limits(two_link, ur5):
    with pytest.raises(ca.ConfigError, match="2 joint values"):
        run(two_link, ca.Cycle(points=UR5_POINTS, durations=[1, 1, 1]))
    with pytest.raises(ca.ConfigError, match="outside the joint limits"):
        run(two_link, ca.Cycle(points=[[4.0, 0.0], [0.0, 0.0]], durations=[1, 1]))


def test_start_out_of_equilibrium_measures_gravity_acceleration(ur5):
    cyc = ca.Cycle(points=UR5_POINTS, durations=[1.0, 1.0, 1.0])
    ctrl = ca.CyclicController(cyc)
    res = simulate(ur5, ctrl, RunOptions(cycles=1, start_in_equilibrium=False, record=True, record_every=1))
    # with zero initial torque the arm falls: after one step it moved by about dt²·B⁻¹(−g), far more than held
    q0 = np.asarray(cyc.points[-1])
    fall = ur5.forward_dynamics(q0, np.zeros(6), np.zeros(6))
    moved = res.trajectory.q[0] - q0
    assert np.max(np.abs(fall)) > 1.0
    np.testing.assert_allclose(np.sign(moved[np.abs(fall) > 1.0]), np.sign(fall[np.abs(fall) > 1.0]))


def test_result_files_get_the_usual_mode(tmp_path, two_link, paper_cycle):
    import os
    import stat

    res = run(two_link, paper_cycle, cycles=1)
    res.save(tmp_path)
    umask = os.umask(0)
    os.umask(umask)
    for name in ("result.npz", "summary.json"):
        assert stat.S_IMODE((tmp_path / name).stat().st_mode) == 0o666 & ~umask


def test_fast_step_path_equals_the_general_path(two_link, paper_cycle, paper_disturbance):
    # the BLAS fast path (time-only disturbance sampled per interval) against the per-step path
    # (the same disturbance called at every step): the optimised loop must not change the results
    dist = paper_disturbance.with_period(paper_cycle.period)
    per_step = ca.CallableDisturbance(lambda t, q, v: dist.torque(t, q, v))
    fast = run(two_link, paper_cycle, disturbance=dist, initial_offset=OFFSET)
    slow = run(two_link, paper_cycle, disturbance=per_step, initial_offset=OFFSET)
    np.testing.assert_allclose(fast.states, slow.states, rtol=0, atol=1e-9)
    assert fast.final()["position"] < 1e-6

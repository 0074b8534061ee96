"""The compiled interval loop of the MuJoCo plant equals its reference, the Python tick path.

Every run here goes twice through the same MuJoCo model: once on the compiled path
(``MuJoCoPlant()``, ``meta["step"] == "native"``) and once tick by tick through the servo
(``MuJoCoPlant(compiled=False)``, ``"servo"``); the two must agree to 1e-12 relative in
everything a run returns (on this machine they agree to the last bit). Where the compiled path
does not apply, the plant must take the tick path and say why.
"""

from __future__ import annotations

import numpy as np
import pytest
from problems import PANDA_POINTS, PAPER_POINTS, UR5_POINTS

import cyclic_arm as ca
from cyclic_arm import RunOptions, simulate

mujoco = pytest.importorskip("mujoco")

RTOL = 1e-12
POINTS = {"two_link": PAPER_POINTS, "ur5": UR5_POINTS, "panda": PANDA_POINTS}


def _kernel():
    from cyclic_arm.native.mujoco_kernel import auto_mujoco_kernel

    kernel = auto_mujoco_kernel()
    if kernel is None:
        pytest.skip("no MuJoCo kernel here (no compiler, or CYCLIC_ARM_NATIVE=0)")
    return kernel


def _default_disturbance(n: int) -> ca.PeriodicTorque:
    """The default scenario's T-periodic disturbance, its two joints' values repeated along the arm."""
    return ca.PeriodicTorque.build(n, amplitude=np.resize([0.5, 0.3], n), offset=np.resize([0.0, 0.2], n))


def _pair(robot, points, opts, **kw):
    """The run on the compiled path and on the tick path."""

    def once(compiled):
        ctrl = ca.CyclicController(ca.Cycle(points, [1.0, 1.0, 1.0]), gain=0.5)
        return simulate(robot, ctrl, opts, plant=ca.MuJoCoPlant(compiled=compiled), **kw)

    return once(True), once(False)


def _assert_same(fast, ref):
    """Everything a run returns, to RTOL."""
    assert fast.steps == ref.steps and fast.cycles == ref.cycles
    assert (fast.diverged, fast.interrupted, fast.stop_reason) == (ref.diverged, ref.interrupted, ref.stop_reason)
    for name in ("states", "torques", "controls", "true_position"):
        np.testing.assert_allclose(getattr(fast, name), getattr(ref, name), rtol=RTOL, atol=0, err_msg=name)
    assert fast.errors.keys() == ref.errors.keys()
    for block in ref.errors:
        np.testing.assert_allclose(fast.errors[block], ref.errors[block], rtol=RTOL, atol=0, err_msg=block)
    assert fast.limit_violation.keys() == ref.limit_violation.keys()
    for key, value in ref.limit_violation.items():
        assert fast.limit_violation[key] == pytest.approx(value, rel=RTOL, abs=0), key
    assert (fast.trajectory is None) == (ref.trajectory is None)
    if ref.trajectory is not None:
        for name in ("t", "q", "v", "tau"):
            np.testing.assert_allclose(
                getattr(fast.trajectory, name),
                getattr(ref.trajectory, name),
                rtol=RTOL,
                atol=0,
                err_msg=f"trajectory.{name}",
            )
    servo_keys = ("ticks", "saturated_ticks", "missed_ticks", "faults")
    assert {k: fast.meta["servo"][k] for k in servo_keys} == {k: ref.meta["servo"][k] for k in servo_keys}


@pytest.mark.parametrize("arm", ["two_link", "ur5", "panda"])
def test_the_compiled_path_equals_the_tick_path_with_the_default_disturbance(request, arm):
    _kernel()
    robot = request.getfixturevalue(arm)
    opts = RunOptions(cycles=2, initial_offset=np.full(robot.nv, 0.03), record=True, record_every=7)
    fast, ref = _pair(robot, POINTS[arm], opts, disturbance=_default_disturbance(robot.nv))
    assert fast.meta["step"] == "native" and "tick_path" not in fast.meta
    assert ref.meta["step"] == "servo"
    assert fast.errors["position"][0].max() > 1e-3  # a run that moves: the cycle is still converging
    _assert_same(fast, ref)
    assert fast.trajectory.t.size == fast.steps // 7  # a sample every 7th tick, the run's last tick included


def test_a_payload_the_controller_does_not_know_runs_alike_on_both_paths(ur5):
    _kernel()
    payload = ca.Payload("tool0", 0.5, (0.0, 0.0, 0.05))
    opts = RunOptions(cycles=2, initial_offset=np.full(6, 0.03), record=True, record_every=5)

    def once(compiled):
        ctrl = ca.CyclicController(ca.Cycle(UR5_POINTS, [1.0, 1.0, 1.0]), gain=0.5)
        return simulate(ur5, ctrl, opts, plant=ca.MuJoCoPlant(payload=payload, compiled=compiled))

    fast, ref = once(True), once(False)
    assert fast.meta["step"] == "native" and fast.meta["plant_settings"] == ref.meta["plant_settings"]
    _assert_same(fast, ref)


def test_saturated_ticks_are_saturated_in_the_compiled_loop_as_by_the_servo():
    """Effort limits low enough that the servo clips the motor torque on some ticks, not so low that it trips."""
    _kernel()
    robot = ca.load_robot("two_link_paper")
    # measured: at 16 N m the servo clips 50 ticks of the first cycle, and never trips
    robot.model.effortLimit[:] = 16.0
    opts = RunOptions(cycles=2, initial_offset=[0.05, -0.05], record=True, record_every=3)
    fast, ref = _pair(robot, PAPER_POINTS, opts)
    assert fast.meta["step"] == "native" and ref.meta["servo"]["saturated_ticks"] > 10 and not ref.diverged
    _assert_same(fast, ref)


def test_a_divergence_at_a_cycle_end_stops_both_paths_at_the_same_tick():
    """The divergence rule acts at the end of cycle 1; the servo holds its last command for one more tick."""
    _kernel()
    robot = ca.load_robot("two_link_paper")
    opts = RunOptions(cycles=3, initial_offset=[0.05, -0.05], record=True, divergence_bound=1e-2)
    fast, ref = _pair(robot, PAPER_POINTS, opts)
    assert fast.meta["step"] == "native" and ref.diverged and ref.cycles == 1
    assert ref.steps == 3000 + 1
    _assert_same(fast, ref)


def test_a_watchdog_trip_inside_an_interval_runs_the_whole_run_on_the_tick_path():
    _kernel()
    robot = ca.load_robot("two_link_paper")
    robot.model.effortLimit[:] = 8.0  # the motor torque passes 2 x 8 N m in the first interval
    seen = []
    opts = RunOptions(cycles=2, initial_offset=[0.05, -0.05], progress=lambda done, cycles: seen.append(done))
    fast, ref = _pair(robot, PAPER_POINTS, opts)
    assert fast.meta["step"] == "servo" and fast.meta["tick_path"].startswith("a motor torque beyond its trip bound")
    assert ref.diverged and "beyond 2 × its effort limit" in ref.stop_reason
    _assert_same(fast, ref)
    assert seen == sorted(set(seen))  # a run started again reports each cycle once


@pytest.mark.parametrize(
    ("plant", "disturbance", "reason"),
    [
        (ca.MuJoCoPlant(jitter=0.1), None, "jittered or missed ticks"),
        (ca.MuJoCoPlant(missed_every=50), None, "jittered or missed ticks"),
        (ca.MuJoCoPlant(), ca.CallableDisturbance(lambda t, q, v: 0.1 * v), "depends on the state"),
    ],
)
def test_what_the_compiled_loop_cannot_run_takes_the_tick_path_and_says_why(two_link, plant, disturbance, reason):
    ctrl = ca.CyclicController(ca.Cycle(PAPER_POINTS, [1.0, 1.0, 1.0]), gain=0.5)
    res = simulate(
        two_link, ctrl, RunOptions(cycles=1, initial_offset=[0.05, -0.05]), plant=plant, disturbance=disturbance
    )
    assert res.meta["step"] == "servo" and reason in res.meta["tick_path"]


def test_native_kernels_switched_off_take_the_tick_path(two_link, monkeypatch):
    monkeypatch.setenv("CYCLIC_ARM_NATIVE", "0")
    ctrl = ca.CyclicController(ca.Cycle(PAPER_POINTS, [1.0, 1.0, 1.0]), gain=0.5)
    res = simulate(two_link, ctrl, RunOptions(cycles=1, initial_offset=[0.05, -0.05]), plant="mujoco")
    assert res.meta["step"] == "servo" and "no MuJoCo kernel" in res.meta["tick_path"]


@pytest.mark.hostile_api
def test_compiled_must_be_a_bool():
    with pytest.raises(ca.ConfigError, match="must be True or False") as info:
        ca.MuJoCoPlant(compiled="yes")
    assert info.value.field == "plant.compiled"


def test_the_kernel_steps_as_mj_step_does_and_refuses_wrong_buffers(two_link):
    """The bare loop against the bindings' own mj_step, from the same state, to the bit; bad inputs raise."""
    kernel = _kernel()
    engines = [ca.MuJoCoPlant().engine(two_link, damping=1e3, dt=1e-3) for _ in range(2)]
    for engine in engines:
        engine.reset(np.array([0.3, -0.2]), np.array([0.5, 0.1]))
        engine.data.qfrc_applied[:] = [1.0, -2.0]
    kernel.steps(engines[0].model, engines[0].data, 25)
    for _ in range(25):
        mujoco.mj_step(engines[1].model, engines[1].data)
    np.testing.assert_array_equal(engines[0].data.qpos, engines[1].data.qpos)
    np.testing.assert_array_equal(engines[0].data.qvel, engines[1].data.qvel)
    e = engines[0]
    n, inf = 2, np.full(2, np.inf)
    args = [
        e.model,
        e.data,
        e.qi.astype(np.int32),
        e.vi.astype(np.int32),
        np.zeros((3, n)),
        np.zeros(0),
        np.full(n, 1e3),
        inf,
        inf,
        -inf,
        inf,
        np.zeros((4, n)),
        np.zeros((4, n)),
        np.zeros((3, n)),
        np.zeros((4, n)),
    ]
    assert kernel.interval(*args)[:2] == (3, 0)
    with pytest.raises(TypeError, match=r"expected a mujoco\.MjModel"):
        kernel.interval(e.data, *args[1:])
    bad = list(args)
    bad[2] = e.qi.astype(np.int64)
    with pytest.raises(ValueError, match="qi"):
        kernel.interval(*bad)
    bad = list(args)
    bad[11] = np.zeros((3, n))  # one row short of the start and the ticks
    with pytest.raises(ValueError, match="q: expected 8"):
        kernel.interval(*bad)

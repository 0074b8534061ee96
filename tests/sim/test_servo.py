"""The per-tick servo API: it reproduces simulate() on our plant, and its watchdog, saturation and log act."""

from __future__ import annotations

import numpy as np
import pytest
from problems import PAPER_POINTS

import cyclic_arm as ca
from cyclic_arm import RunOptions, Servo, Watchdog, run_ticks, simulate
from cyclic_arm.sim.plants import PinocchioEngine
from cyclic_arm.sim.run import prepare_run

DIST = ca.PeriodicTorque.build(2, amplitude=[0.5, 0.3], offset=[0.0, 0.2]).with_period(3.0)


def ctrl(law: str = "paper") -> ca.CyclicController:
    return ca.CyclicController(ca.Cycle(PAPER_POINTS, [1.0, 1.0, 1.0]), gain=0.5, law=law)


def servo_run(robot, cycles, *, eps=1e-3, controller=None, watchdog=None, disturbance=None, servo_cls=Servo, **ticks):
    inner = ca.HighGainLoop(eps, 2)
    controller = controller if controller is not None else ctrl()
    servo = servo_cls(controller, inner, dt=1e-3, damping_in_plant=True, watchdog=watchdog)
    engine = PinocchioEngine(robot, damping=inner.damping, dt=1e-3)
    run = prepare_run(robot, controller, RunOptions(cycles=cycles, q0=[0.05, -0.05]), disturbance=disturbance)
    return servo, run_ticks(servo, engine, run, **ticks)


def test_a_servo_loop_on_our_plant_reproduces_simulate(two_link):
    """The same steps, one tick at a time: the loop's bookkeeping adds only rounding."""
    ref = simulate(two_link, ctrl(), RunOptions(cycles=8, initial_offset=[0.05, -0.05], step="python"),
                   disturbance=DIST)
    _, res = servo_run(two_link, 8, disturbance=DIST)
    assert res.cycles == ref.cycles == 8
    np.testing.assert_allclose(res.states, ref.states, rtol=0, atol=1e-9)
    assert res.errors["position"][0].max() > 1e-2  # it moved and converged, the comparison is not vacuous
    assert res.meta["plant"] == "pinocchio-ticks" and res.meta["servo"]["ticks"] == 8 * 3000 + 1


def test_jittered_and_missed_ticks_still_converge(two_link):
    """±20 % jitter is noise that is not T-periodic: the internal-state law keeps it to a floor."""
    servo, res = servo_run(two_link, 20, controller=ctrl("internal-state"), jitter=0.2, missed_every=997, seed=1)
    assert not res.diverged and res.final()["position"] < 1e-4
    assert servo.log.missed_ticks >= 50 and servo.log.max_gap > 1.9e-3


def test_saturation_is_applied_and_reported(two_link):
    """The motor torque b − D q̇ (the plant damps here) is saturated to ±0.3 N m at each tick's q̇, and counted."""
    motor = []

    class Recorded(Servo):
        def torque(self, t, q, qdot, **kwargs):
            out = super().torque(t, q, qdot, **kwargs)
            motor.append(np.abs(out - self.damping * qdot).max())
            return out

    # effort_trip=None: saturate only (the plan needs far more than 0.3 N m, which would trip at 2 × 0.3)
    servo, res = servo_run(two_link, 2, watchdog=Watchdog(effort_limit=np.array([0.3, 0.3]), effort_trip=None),
                           servo_cls=Recorded)
    assert servo.fault is None and servo.log.saturated_ticks > 100
    assert res.meta["servo"]["saturated_ticks"] == servo.log.saturated_ticks
    assert max(motor) <= 0.3 + 1e-12  # what the motor was told to deliver stayed inside ±0.3 N m


@pytest.mark.parametrize("mode", ["hold", "stop"])
@pytest.mark.hostile_api
def test_watchdog_on_a_non_finite_state(two_link, mode):
    inner = ca.HighGainLoop(1e-3, 2)
    servo = Servo(ctrl(), inner, dt=1e-3, watchdog=Watchdog(on_fault=mode))
    q = np.array([0.05, -0.05])
    servo.start(q, np.zeros(2), np.zeros(2))
    before = servo.torque(0.0, q, np.zeros(2)).copy()
    out = servo.torque(1e-3, np.array([np.nan, 0.0]), np.zeros(2))
    assert servo.fault == "non-finite state"
    if mode == "stop":
        assert np.all(out == 0.0)
    else:
        np.testing.assert_allclose(out, before, atol=1e-6)  # the last feed-forward, held
    assert [e.kind for e in servo.log.events].count("fault") == 1


@pytest.mark.hostile_api
def test_watchdog_outside_the_limits_and_on_growing_errors(two_link):
    inner = ca.HighGainLoop(1e-3, 2)
    servo = Servo(ctrl(), inner, dt=1e-3, watchdog=Watchdog(position_limits=(two_link.lower, two_link.upper)))
    q = np.array([0.05, -0.05])
    servo.start(q, np.zeros(2), np.zeros(2))
    servo.torque(0.0, np.array([4.0, 0.0]), np.zeros(2))
    assert servo.fault.startswith("outside the position limits")
    # ε = 1e-2 makes law (5) diverge: the divergence rule stops the servo loop
    tight = Watchdog(divergence=ca.DivergenceRule(bound=1.0))
    servo, res = servo_run(two_link, 30, watchdog=tight)
    assert not res.diverged  # at ε = 1e-3 it converges
    servo, res = servo_run(two_link, 30, eps=1e-1, watchdog=tight)
    assert res.diverged and "position error" in res.stop_reason and res.cycles < 30


def test_per_tick_work_does_not_allocate(two_link):
    import tracemalloc

    inner = ca.HighGainLoop(1e-3, 2)
    servo = Servo(ctrl(), inner, dt=1e-3, watchdog=Watchdog(effort_limit=np.array([50.0, 50.0])))
    q, v = np.array([0.05, -0.05]), np.zeros(2)
    servo.start(q, v, np.zeros(2))
    for j in range(1, 50):
        servo.torque(j * 1e-3, q, v)
    tracemalloc.start()
    snap0 = tracemalloc.take_snapshot()
    for j in range(50, 550):  # within the first interval: no boundary work
        servo.torque(j * 1e-3, q, v)
    grown = sum(s.size_diff for s in tracemalloc.take_snapshot().compare_to(snap0, "filename") if s.size_diff > 0)
    tracemalloc.stop()
    assert grown < 2000  # bytes over 500 ticks: nothing kept per tick


@pytest.mark.hostile_api
def test_bad_servo_arguments():
    inner = ca.HighGainLoop(1e-3, 2)
    with pytest.raises(ca.ConfigError, match="must divide"):
        Servo(ctrl(), inner, dt=0.3)
    with pytest.raises(ca.ConfigError, match="hold"):
        Servo(ctrl(), inner, dt=1e-3, watchdog=Watchdog(on_fault="explode"))
    with pytest.raises(ca.SimulationError, match="start"):
        Servo(ctrl(), inner, dt=1e-3).torque(0.0, np.zeros(2), np.zeros(2))
    with pytest.raises(ca.ConfigError, match="sampled position loop"):
        Servo(ctrl(), ca.PDLoop([1.0, 1.0], [1.0, 1.0], dt=1e-3), dt=1e-3)


def test_the_feed_forward_by_tick_equals_the_interval_grid():
    """b(t_j) from the terms (η0, η̇0, I₁) equals the grid :meth:`HighGainLoop.feedforward` evaluates."""
    from cyclic_arm.inner import HighGainLoop
    from cyclic_arm.slow import make_basis

    basis, delta, t = make_basis("poly3", 3), 0.7, 1e-3 * np.arange(1, 701)
    w = np.random.default_rng(3).normal(size=basis.size)
    a, b = HighGainLoop(1e-3, 3), HighGainLoop(1e-3, 3)
    for loop in (a, b):
        loop.reset(np.zeros(3), np.array([0.1, -0.2, 0.3]), np.array([1.0, 2.0, -1.0]))
    grid = a.feedforward(basis, delta, w, t)
    eta0, eta_dot0, i1 = b.feedforward_terms(basis, delta, w, t)
    rows = (eta0 + np.outer(t, eta_dot0) + np.einsum("tij,j->ti", i1, w)) / 1e-3
    np.testing.assert_allclose(rows, grid, rtol=1e-13, atol=1e-12)
    np.testing.assert_array_equal(a.eta, b.eta)  # both advance to δ alike
    np.testing.assert_array_equal(a.eta_dot, b.eta_dot)

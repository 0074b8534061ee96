"""The servo's faults: glitches, bad arguments and a long run, each with the commanded torque bounded after it.

The bound stated in docs/servo.md: with an effort limit E, the motor torque of a tick (the
servo's output, less D q̇ at the tick's q̇ when the plant closes the velocity loop) is
saturated to ±E on every tick the watchdog accepts; a tick whose motor torque passes
``effort_trip``·E, or is not finite, trips the watchdog; after a fault, a servo that closes the
velocity loop itself returns at most E, one whose plant damps returns the last accepted output.
"""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest
from problems import PAPER_POINTS

import cyclic_arm as ca
from cyclic_arm import RunOptions, Servo, Watchdog, simulate
from cyclic_arm.errors import ConfigError, SimulationError
from cyclic_arm.sim.plants import PinocchioEngine

DT = 1e-3
FIRST_END = 1000  # the tick that ends the first interval (δ = 1 s at dt = 1 ms)


def ctrl(law: str = "paper") -> ca.CyclicController:
    return ca.CyclicController(ca.Cycle(PAPER_POINTS, [1.0, 1.0, 1.0]), gain=0.5, law=law)


def motor(servo: Servo, out: np.ndarray, qdot: np.ndarray) -> np.ndarray:
    """The motor torque of a tick [N m]: the output, less D q̇ when the plant damps."""
    return out - servo.damping * qdot if servo.damping_in_plant else out


class Loop:
    """The two-link arm from 0.05 rad off the last point under a servo, a glitch injected by ``reading``.

    With ``plant_damps`` the Pinocchio engine closes −D q̇ itself, implicitly, as the ticked
    plants do (ε = 1e-3); without, the servo closes it, explicitly, which at 1 kHz is stable
    on this arm with ε = 1e-2.
    """

    def __init__(self, robot, watchdog, *, plant_damps: bool = True) -> None:
        self.inner = ca.HighGainLoop(1e-3 if plant_damps else 1e-2, 2)
        self.servo = Servo(ctrl(), self.inner, dt=DT, watchdog=watchdog, damping_in_plant=plant_damps)
        self.engine = PinocchioEngine(robot, damping=self.inner.damping if plant_damps else np.zeros(2), dt=DT)
        self.q0 = np.array(PAPER_POINTS[-1]) + np.array([0.05, -0.05])
        self.engine.reset(self.q0, np.zeros(2))
        self.servo.start(self.q0, np.zeros(2), self.engine.holding_torque(self.q0))
        self.outs: list[np.ndarray] = []
        self.motors: list[np.ndarray] = []
        self.faulted: list[bool] = []

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        return self.engine.q.copy(), self.engine.v.copy()

    def run(self, ticks: int, reading=None) -> None:
        """``ticks`` ticks; ``reading(j, t, q, qdot)`` returns the (t, q, q̇) the servo is given at tick j."""
        for j in range(ticks):
            t = j * DT
            q, v = self.state()
            true_v = v
            if reading is not None:
                t, q, v = reading(j, t, q, v)
            out = self.servo.torque(t, q, v).copy()
            self.outs.append(out)
            self.motors.append(motor(self.servo, out, true_v))  # what the motor delivers on the true arm
            self.faulted.append(self.servo.fault is not None)
            self.engine.step(out, DT)

    def fault_tick(self) -> int:
        """The index of the tick whose call tripped the watchdog."""
        return self.faulted.index(True)


def glitch_at(tick: int, *, q=None, qdot=None, t=None):
    def reading(j, tt, qq, vv):
        if j != tick:
            return tt, qq, vv
        return (tt if t is None else t), (qq if q is None else np.asarray(q, float)), \
            (vv if qdot is None else np.asarray(qdot, float))
    return reading


def assert_bounded(loop: Loop, effort: np.ndarray, *, after: int) -> tuple[float, float]:
    """The commanded torque stays within the stated bound from tick ``after`` on.

    Returns the largest |output| and |motor torque| [N m] from that tick on.
    """
    servo, tripped = loop.servo, loop.fault_tick()
    assert tripped >= after
    outs, motors = np.array(loop.outs), np.array(loop.motors)
    assert np.all(np.abs(motors[after:tripped]) <= effort + 1e-9)  # accepted ticks: saturated to ±E
    if servo.damping_in_plant:  # from the trip on, the last accepted output is held
        np.testing.assert_array_equal(outs[tripped:], np.broadcast_to(outs[tripped - 1], outs[tripped:].shape))
    else:
        assert np.all(np.abs(outs[after:]) <= effort + 1e-12)
    return float(np.abs(outs[after:]).max()), float(np.abs(motors[after:]).max())


# ---------------------------------------------------------------------------------------- the watchdog
def test_watchdog_for_robot_takes_the_robots_limits(two_link):
    dog = Watchdog.for_robot(two_link)
    np.testing.assert_array_equal(dog.position_limits[0], two_link.lower)
    np.testing.assert_array_equal(dog.position_limits[1], two_link.upper)
    np.testing.assert_array_equal(dog.effort_limit, two_link.effort_limit)
    assert dog.effort_trip == 2.0 and dog.force_limit is None
    dog = Watchdog.for_robot(two_link, force_limit=100.0, effort_trip=1.5, on_fault="stop")
    assert dog.force_limit == 100.0 and dog.effort_trip == 1.5 and dog.on_fault == "stop"


def test_watchdog_for_robot_leaves_joints_without_a_limit_unbounded():
    kinova = ca.load_robot("kinova")  # continuous joints: ±inf position limits
    dog = Watchdog.for_robot(kinova)
    assert np.isinf(dog.position_limits[0]).any() and np.all(np.isfinite(dog.effort_limit))


@pytest.mark.parametrize("plant_damps", [True, False])
@pytest.mark.hostile_api
def test_a_position_glitch_at_an_interval_end_trips_on_the_robots_limits(two_link, plant_damps):
    """q = 50 rad read once, at the tick that ends an interval: a fault before it is observed."""
    loop = Loop(two_link, Watchdog.for_robot(two_link), plant_damps=plant_damps)
    loop.run(FIRST_END + 200, glitch_at(FIRST_END, q=[50.0, 0.0]))
    assert loop.servo.fault.startswith("outside the position limits")
    assert loop.fault_tick() == FIRST_END and loop.servo.interval == 0  # not observed, not planned from
    assert_bounded(loop, two_link.effort_limit, after=FIRST_END)


@pytest.mark.parametrize("plant_damps", [True, False])
@pytest.mark.hostile_api
def test_a_position_glitch_without_position_limits_trips_on_the_effort(two_link, plant_damps):
    """No position limits: the plan made from q = 50 rad commands far beyond E, and that trips."""
    effort = two_link.effort_limit
    loop = Loop(two_link, Watchdog(effort_limit=effort), plant_damps=plant_damps)
    loop.run(FIRST_END + 400, glitch_at(FIRST_END, q=[50.0, 0.0]))
    assert loop.servo.fault.startswith("commanded torque") and "effort limit" in loop.servo.fault
    assert loop.fault_tick() >= FIRST_END  # as the new plan's torque ramps up; saturated until then
    assert_bounded(loop, effort, after=FIRST_END)


@pytest.mark.parametrize("plant_damps", [True, False])
@pytest.mark.hostile_api
def test_a_velocity_glitch_trips_on_the_effort(two_link, plant_damps):
    """q̇ = 1e4 rad/s read once mid-interval: −D q̇ is 1e7 N m; the watchdog trips, the torque stays bounded."""
    effort = two_link.effort_limit
    loop = Loop(two_link, Watchdog.for_robot(two_link), plant_damps=plant_damps)
    loop.run(700, glitch_at(500, qdot=[1e4, 0.0]))
    assert loop.servo.fault.startswith("commanded torque") and loop.fault_tick() == 500
    assert_bounded(loop, effort, after=500)


@pytest.mark.parametrize("qdot", [[1e300, 0.0], [1e308, -1e308], [np.inf, 0.0], [np.nan, 0.0]])
@pytest.mark.hostile_api
def test_huge_or_non_finite_readings_trip_without_warnings(two_link, qdot):
    """A loop may run with warnings as errors: the checks themselves must not warn on any reading."""
    import warnings

    effort = two_link.effort_limit
    servo = started(watchdog=Watchdog.for_robot(two_link))
    q = np.array(PAPER_POINTS[-1])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        servo.torque(0.001, q, np.zeros(2))
        out = servo.torque(0.002, q, np.array(qdot))
    assert servo.fault is not None and np.all(np.abs(out) <= effort)


@pytest.mark.hostile_api
def test_a_command_beyond_the_trip_factor_trips_and_one_below_saturates(two_link):
    effort = np.array([10.0, 10.0])
    for hold, fault in ((np.array([15.0, 0.0]), None), (np.array([25.0, 0.0]), "commanded torque")):
        servo = Servo(ctrl(), ca.HighGainLoop(1e-3, 2), dt=DT, watchdog=Watchdog(effort_limit=effort))
        servo.start(np.array(PAPER_POINTS[-1]), np.zeros(2), hold)
        out = servo.torque(0.0, np.array(PAPER_POINTS[-1]), np.zeros(2))
        assert np.all(np.abs(out) <= effort)
        assert (servo.fault is None) if fault is None else servo.fault.startswith(fault)
        assert servo.log.saturated_ticks == 1  # the clipped tick, with or without the fault
    servo = Servo(ctrl(), ca.HighGainLoop(1e-3, 2), dt=DT, watchdog=Watchdog(effort_limit=effort, effort_trip=None))
    servo.start(np.array(PAPER_POINTS[-1]), np.zeros(2), np.array([1e6, 0.0]))
    assert np.all(np.abs(servo.torque(0.0, np.array(PAPER_POINTS[-1]), np.zeros(2))) <= effort)
    assert servo.fault is None  # effort_trip=None: saturate only


def test_the_ticked_plants_build_their_watchdog_from_the_robot(two_link, monkeypatch):
    from cyclic_arm.sim.plants import ticked

    seen = []
    original = ticked.run_ticks

    def spy(servo, *args, **kwargs):
        seen.append(servo.watchdog)
        return original(servo, *args, **kwargs)

    monkeypatch.setattr(ticked, "run_ticks", spy)
    res = simulate(two_link, ctrl(), RunOptions(cycles=1, initial_offset=[0.05, -0.05]), plant="pinocchio-ticks")
    assert res.cycles == 1 and not res.diverged
    (dog,) = seen
    np.testing.assert_array_equal(dog.position_limits[0], two_link.lower)
    np.testing.assert_array_equal(dog.position_limits[1], two_link.upper)
    np.testing.assert_array_equal(dog.effort_limit, two_link.effort_limit)


def test_the_ticked_plants_build_the_constrained_watchdog_from_the_robot(wall_scene, monkeypatch):
    pytest.importorskip("mujoco")
    from cyclic_arm import MuJoCoPlant
    from cyclic_arm.sim.plants import mujoco_hybrid_ticks, ticked
    from cyclic_arm.sim.plants.contact import PlaneContact

    robot, ctrl_, true = wall_scene
    seen = []

    # the servo reaches the tick path (run_ticks) or the compiled constrained loop (_loop),
    # whichever the plant takes; the kernel may still be building on a cold cache
    def spying(original):
        def spy(servo, *args, **kwargs):
            seen.append(servo.watchdog)
            return original(servo, *args, **kwargs)

        return spy

    for module, name in ((ticked, "run_ticks"), (mujoco_hybrid_ticks, "_loop")):
        monkeypatch.setattr(module, name, spying(getattr(module, name)))
    contact = PlaneContact("tip", tuple(true.normal), true.offset, friction=0.0)
    res = simulate(robot, ctrl_, RunOptions(cycles=1, eps=1e-3, dt=1e-3), plant=MuJoCoPlant(contact=contact))
    assert res.cycles == 1 and not res.diverged
    (dog,) = seen
    np.testing.assert_array_equal(dog.position_limits[0], robot.lower)
    np.testing.assert_array_equal(dog.effort_limit, robot.effort_limit)


# ---------------------------------------------------------------------------------------- the force
class WallLoop:
    """The wall cycle on MuJoCo's frictionless contact under the compliant law, pressed for 1 s first."""

    def __init__(self, wall_scene, watchdog) -> None:
        from cyclic_arm.inner.hybrid import HybridHighGainLoop
        from cyclic_arm.sim.plants import MuJoCoEngine
        from cyclic_arm.sim.plants.contact import PlaneContact

        robot, ctrl_, true = wall_scene
        contact = PlaneContact("tip", tuple(true.normal), true.offset, friction=0.0)
        self.engine = MuJoCoEngine(robot, damping=np.zeros(2), dt=DT, contact=contact)
        self.servo = ca.HybridServo(ctrl_, HybridHighGainLoop(1e-3, ctrl_.chart.independent, 2, 1), dt=DT,
                                    inertia=robot.mass_matrix, watchdog=watchdog)
        q0 = ctrl_.joint_points[-1]
        hold = self.engine.holding_torque(q0) - true.jacobian(q0).T @ ctrl_.forces[-1]
        self.engine.reset(q0, np.zeros(2))
        for _ in range(1000):
            self.engine.step(hold, DT)
        self.servo.start(self.engine.q, self.engine.v, hold, force=self.engine.force())
        self.outs: list[np.ndarray] = []

    def run(self, ticks: int, glitch_tick: int, chi: float) -> None:
        for j in range(ticks):
            force = np.array([chi]) if j == glitch_tick else self.engine.force()
            out = self.servo.torque(j * DT, self.engine.q, self.engine.v, force=force).copy()
            self.outs.append(out)
            self.engine.step(out, DT)


@pytest.mark.parametrize("chi", [1e6, 1e300, -1e6])
@pytest.mark.parametrize("tick", [FIRST_END, 500])
@pytest.mark.hostile_api
def test_a_force_glitch_trips_the_watchdog_on_the_force_limit(wall_scene, chi, tick):
    robot = wall_scene[0]
    pytest.importorskip("mujoco")
    loop = WallLoop(wall_scene, Watchdog.for_robot(robot, force_limit=100.0))
    loop.run(tick + 100, tick, chi)
    assert loop.servo.fault.startswith("force reading") and "100" in loop.servo.fault
    assert loop.servo.interval == 0  # the reading was not observed
    assert np.all(np.abs(np.array(loop.outs[tick:])) <= robot.effort_limit + 1e-12)


@pytest.mark.parametrize(("chi", "fault"), [(1e6, "commanded torque"), (1e50, "commanded torque"),
                                            (1e300, "force reading")])
@pytest.mark.hostile_api
def test_a_force_glitch_at_an_interval_end_trips_without_a_force_limit(wall_scene, chi, fault):
    """No force limit: the plan made from the reading commands beyond 2 E, and that trips; beyond 1e100 N at once."""
    robot = wall_scene[0]
    pytest.importorskip("mujoco")
    loop = WallLoop(wall_scene, Watchdog.for_robot(robot))
    loop.run(FIRST_END + 100, FIRST_END, chi)
    assert loop.servo.fault.startswith(fault)
    assert np.all(np.abs(np.array(loop.outs[FIRST_END:])) <= robot.effort_limit + 1e-12)


@pytest.mark.parametrize("chi", [float("nan"), float("inf"), 1e300, "5", None, [1.0, 2.0], {"x": 1}])
@pytest.mark.hostile_api
def test_the_hybrid_servo_refuses_a_bad_starting_force(wall_scene, chi):
    from cyclic_arm.inner.hybrid import HybridHighGainLoop

    robot, ctrl_, _ = wall_scene
    servo = ca.HybridServo(ctrl_, HybridHighGainLoop(1e-3, ctrl_.chart.independent, 2, 1), dt=DT,
                           inertia=robot.mass_matrix)
    with pytest.raises(ConfigError) as err:
        servo.start(ctrl_.joint_points[-1], np.zeros(2), np.zeros(2), force=chi)
    assert err.value.field == "force"


@pytest.mark.hostile_api
def test_the_hybrid_servo_refuses_a_starting_force_beyond_its_limit(wall_scene):
    from cyclic_arm.inner.hybrid import HybridHighGainLoop

    robot, ctrl_, _ = wall_scene
    servo = ca.HybridServo(ctrl_, HybridHighGainLoop(1e-3, ctrl_.chart.independent, 2, 1), dt=DT,
                           inertia=robot.mass_matrix, watchdog=Watchdog.for_robot(robot, force_limit=20.0))
    with pytest.raises(ConfigError, match="20") as err:
        servo.start(ctrl_.joint_points[-1], np.zeros(2), np.zeros(2), force=[30.0])
    assert err.value.field == "force"


# ---------------------------------------------------------------------------------------- arguments
def started(**kwargs) -> Servo:
    servo = Servo(ctrl(), ca.HighGainLoop(1e-3, 2), dt=DT, **kwargs)
    servo.start(np.array(PAPER_POINTS[-1]), np.zeros(2), np.zeros(2))
    return servo


@pytest.mark.parametrize("t", [float("nan"), float("inf"), -float("inf"), "0", None, True, [0.0]])
@pytest.mark.hostile_api
def test_start_refuses_a_bad_time(t):
    servo = Servo(ctrl(), ca.HighGainLoop(1e-3, 2), dt=DT)
    with pytest.raises(ConfigError) as err:
        servo.start(np.zeros(2), np.zeros(2), np.zeros(2), t=t)
    assert err.value.field == "t"


@pytest.mark.parametrize(("name", "value"), [("q", "ab"), ("q", None), ("qdot", [1.0, "x"]), ("f_hold", None),
                                             ("q", np.zeros(3)), ("qdot", np.zeros((2, 1))), ("f_hold", [np.inf, 0])])
@pytest.mark.hostile_api
def test_start_refuses_bad_vectors(name, value):
    servo = Servo(ctrl(), ca.HighGainLoop(1e-3, 2), dt=DT)
    args = {"q": np.zeros(2), "qdot": np.zeros(2), "f_hold": np.zeros(2), name: value}
    with pytest.raises(ConfigError) as err:
        servo.start(**args)
    assert err.value.field == name


@pytest.mark.hostile_api
def test_start_twice_is_refused():
    servo = started()
    with pytest.raises(SimulationError, match="once"):
        servo.start(np.zeros(2), np.zeros(2), np.zeros(2))


@pytest.mark.parametrize(("name", "value"), [
    ("q", np.zeros(3)), ("qdot", np.zeros(1)), ("q", "ab"), ("qdot", None), ("q", None), ("q", [[0.0, 0.0]]),
    ("qdot", {"a": 1}), ("t", "0.1"), ("t", None), ("t", True), ("t", np.zeros(2)), ("qddot", np.zeros(3)),
    ("qddot", "x"), ("force", np.zeros(1)),
])
@pytest.mark.hostile_api
def test_bad_tick_arguments_raise_a_config_error_at_once(name, value):
    """Mid-interval, not at the interval's end: the call is refused whole, the servo goes on."""
    servo = started(watchdog=Watchdog(effort_limit=np.array([50.0, 50.0])))
    q = np.array(PAPER_POINTS[-1])
    args = {"t": 0.1, "q": q, "qdot": np.zeros(2), name: value}
    t = args.pop("t")
    with pytest.raises(ConfigError) as err:
        servo.torque(t, **args)
    assert err.value.field == name
    assert servo.log.ticks == 0 and servo.fault is None
    assert np.all(np.abs(servo.torque(0.1, q, np.zeros(2))) <= 50.0)  # and the next good tick is served


@pytest.mark.hostile_api
def test_time_going_backwards_trips_the_watchdog():
    effort = np.array([50.0, 50.0])
    servo = started(watchdog=Watchdog(effort_limit=effort))
    q = np.array(PAPER_POINTS[-1])
    servo.torque(0.002, q, np.zeros(2))
    out = servo.torque(0.001, q, np.zeros(2))
    assert servo.fault.startswith("time went backwards") and np.all(np.abs(out) <= effort)
    servo = started()
    servo.torque(0.5, q, np.zeros(2))
    servo.torque(0.5, q, np.zeros(2))  # the same time again is a repeated tick, not a fault
    assert servo.fault is None


@pytest.mark.parametrize("t", [1e9, 2.0 + 2 * DT])
@pytest.mark.hostile_api
def test_a_jump_beyond_the_next_interval_trips_and_ends_nothing(t):
    effort = np.array([50.0, 50.0])
    servo = started(watchdog=Watchdog(effort_limit=effort))
    q = np.array(PAPER_POINTS[-1])
    servo.torque(0.001, q, np.zeros(2))
    out = servo.torque(t, q, np.zeros(2))
    assert servo.fault.startswith("time jumped") and servo.interval == 0
    assert [e.kind for e in servo.log.events].count("observe") == 0
    assert np.all(np.abs(out) <= effort)


def test_a_late_tick_within_one_interval_ends_the_interval_late():
    servo = started()
    q = np.array(PAPER_POINTS[-1])
    servo.torque(0.001, q, np.zeros(2))
    servo.torque(1.5, q, np.zeros(2))  # half an interval past the end: a missed stretch, not a fault
    assert servo.fault is None and servo.interval == 1 and servo.log.missed_ticks == 1


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"effort_limit": np.array([-1.0, 1.0])}, "effort_limit"),
    ({"effort_limit": np.array([np.nan, 1.0])}, "effort_limit"),
    ({"effort_limit": 0.0}, "effort_limit"),
    ({"effort_limit": "50"}, "effort_limit"),
    ({"effort_limit": True}, "effort_limit"),
    ({"limit_tolerance": float("nan")}, "limit_tolerance"),
    ({"limit_tolerance": -1e-3}, "limit_tolerance"),
    ({"limit_tolerance": True}, "limit_tolerance"),
    ({"position_limits": (np.array([1.0, 0.0]), np.array([0.0, 1.0]))}, "position_limits"),
    ({"position_limits": (np.array([np.nan, 0.0]), np.array([1.0, 1.0]))}, "position_limits"),
    ({"position_limits": np.zeros(2)}, "position_limits"),
    ({"position_limits": (np.zeros(2), np.ones(3))}, "position_limits"),
    ({"effort_trip": 0.5}, "effort_trip"),
    ({"effort_trip": float("nan")}, "effort_trip"),
    ({"effort_trip": "2"}, "effort_trip"),
    ({"force_limit": -1.0}, "force_limit"),
    ({"force_limit": float("inf")}, "force_limit"),
    ({"on_fault": "explode"}, "on_fault"),
    ({"divergence": 3}, "divergence"),
])
@pytest.mark.hostile_api
def test_the_watchdog_refuses_bad_fields(kwargs, field):
    with pytest.raises(ConfigError) as err:
        Watchdog(**kwargs)
    assert err.value.field == field


def test_the_watchdog_copies_its_limits():
    effort = np.array([50.0, 50.0])
    dog = Watchdog(effort_limit=effort)
    effort[:] = -1.0
    assert np.all(dog.effort_limit == 50.0)


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"dt": True}, "dt"), ({"dt": float("nan")}, "dt"), ({"dt": "1e-3"}, "dt"), ({"dt": -1e-3}, "dt"),
    ({"accel_window": 10**9}, "accel_window"), ({"accel_window": 1}, "accel_window"),
    ({"accel_window": True}, "accel_window"), ({"accel_window": 2.5}, "accel_window"),
    ({"damping_in_plant": "yes"}, "damping_in_plant"), ({"damping_in_plant": 1}, "damping_in_plant"),
    ({"guard": 3}, "guard"), ({"watchdog": 3}, "watchdog"),
    ({"watchdog": Watchdog(effort_limit=np.ones(3))}, "effort_limit"),
    ({"watchdog": Watchdog(position_limits=(np.zeros(3), np.ones(3)))}, "position_limits"),
    ({"log_events": 0}, "log_events"), ({"log_events": 10**9}, "log_events"),
])
@pytest.mark.hostile_api
def test_the_servo_refuses_bad_arguments(kwargs, field):
    args = {"dt": DT, **kwargs}
    tracemalloc.start()
    try:
        with pytest.raises(ConfigError) as err:
            Servo(ctrl(), ca.HighGainLoop(1e-3, 2), **args)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert err.value.field == field
    assert peak < 50_000_000  # refused before anything of the requested size is allocated


@pytest.mark.hostile_api
def test_the_servo_refuses_a_wrong_inner_loop_or_controller():
    with pytest.raises(ConfigError) as err:
        Servo(ctrl(), object(), dt=DT)
    assert err.value.field == "inner"
    with pytest.raises(ConfigError) as err:
        Servo(ctrl(), ca.HighGainLoop(1e-3, 3), dt=DT)
    assert err.value.field == "inner"
    with pytest.raises(ConfigError) as err:
        Servo(object(), ca.HighGainLoop(1e-3, 2), dt=DT)
    assert err.value.field == "controller"


def test_the_servo_says_it_is_not_thread_safe():
    assert "not thread-safe" in " ".join(Servo.__doc__.split())


# ---------------------------------------------------------------------------------------- the log
@pytest.mark.hostile_api
def test_the_log_keeps_counters_and_a_bounded_ring_of_events():
    """A loop at under half rate for 20 000 ticks: the log's size does not grow with the ticks."""
    servo = started(log_events=100)
    q = np.array(PAPER_POINTS[-1])
    for j in range(1, 2001):  # warm-up: the first cycle's planning and its storage
        servo.torque(j * 2.5 * DT, q, np.zeros(2))
    tracemalloc.start()
    before = tracemalloc.take_snapshot()
    for j in range(2001, 22001):
        servo.torque(j * 2.5 * DT, q, np.zeros(2))
    grown = sum(s.size_diff for s in tracemalloc.take_snapshot().compare_to(before, "filename") if s.size_diff > 0)
    tracemalloc.stop()
    log = servo.log
    assert servo.fault is None and log.ticks == 22000 and log.missed_ticks == 22000
    assert len(log.events) == 100 and len(log.boundary_s) <= 100
    assert "missed tick" in {e.kind for e in log.events} and log.events_seen > 22000
    assert grown < 200_000  # bytes, against about 4 MB when every missed tick was kept
    assert set(log.summary()) == {"ticks", "saturated_ticks", "missed_ticks", "max_tick_gap_s", "faults",
                                  "boundary_max_s"}


@pytest.mark.hostile_api
def test_a_fault_stays_in_the_log_after_its_event_has_left_the_ring():
    servo = started(log_events=10)
    q = np.array(PAPER_POINTS[-1])
    servo.torque(0.001, np.array([np.nan, 0.0]), np.zeros(2))
    for j in range(2, 100):
        servo.torque(j * 3 * DT, q, np.zeros(2))
    assert "fault" not in [e.kind for e in servo.log.events]
    assert servo.log.summary()["faults"] == ["non-finite state"] and servo.fault == "non-finite state"
    assert servo.log.summary()["boundary_max_s"] >= 0.0


def test_the_default_log_is_bounded():
    servo = started()
    q = np.array(PAPER_POINTS[-1])
    for j in range(1, 3000):
        servo.torque(j * 2.5 * DT, q, np.zeros(2))
    assert len(servo.log.events) == servo.log.max_events == 1000

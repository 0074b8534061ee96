"""What a servo tick costs in memory, and what the servo path keeps: counted, never timed.

A tick within an interval must allocate nothing: after a warm-up, N ticks leave no new blocks
(``sys.getallocatedblocks``) and never hold more than a few small Python ints beyond what was
there before (tracemalloc's peak, the same for N = 100 and N = 800). Each tick is measured on
readings recorded from a run of the same servo, replayed into a fresh one, so the loop itself
makes nothing. Over many cycles, the memory a servo keeps is bounded by its ``record_cycles``.
"""

from __future__ import annotations

import gc
import sys
import tracemalloc

import numpy as np
import pytest
from problems import PANDA_POINTS, PAPER_POINTS

import cyclic_arm as ca
from cyclic_arm import Servo, Watchdog
from cyclic_arm.sim.core import Violations, cycle_record_cap
from cyclic_arm.sim.plants import PinocchioEngine

DT = 1e-3
#: Bytes a tick may hold at once beyond what it started with: five Python ints past 256 (32 B each
#: as traced: the tick counter, the grid index, its rounding, the row index), nothing of numpy. Any array made in a
#: tick is 112 B and more (its header alone), a list of a reading's entries 56 B and more; the
#: tick before held 990 B at once on the panda.
TICK_PEAK = 160
#: Blocks the first ticks of a measured batch leave for good, whatever its length (attributes of
#: the log replaced by new ints and floats); a tick that kept anything would add with N.
FIRST_BLOCKS = 24


def free_servo(robot, points, *, plant_damps: bool = True, **kwargs) -> tuple[Servo, PinocchioEngine]:
    """The free arm from 0.02 rad off the last point, started, with the robot's limits in its watchdog."""
    ctrl = ca.CyclicController(ca.Cycle(points, [1.0, 1.0, 1.0]), law="internal-state")
    inner = ca.HighGainLoop(1e-3 if plant_damps else 1e-2, robot.nv)
    servo = Servo(ctrl, inner, dt=DT, watchdog=Watchdog.for_robot(robot), damping_in_plant=plant_damps, **kwargs)
    engine = PinocchioEngine(robot, damping=inner.damping if plant_damps else np.zeros(robot.nv), dt=DT)
    q0 = np.array(points[-1]) + 0.02
    engine.reset(q0, np.zeros(robot.nv))
    servo.start(engine.q, engine.v, engine.holding_torque(q0))
    return servo, engine


def hybrid_servo(wall_scene, law: str = "compliant", watchdog: Watchdog | None = None, **kwargs):
    """The wall cycle on MuJoCo's frictionless contact, pressed for 1 s, then started (default: the robot's limits)."""
    from cyclic_arm.inner.hybrid import HybridHighGainLoop
    from cyclic_arm.sim.plants import MuJoCoEngine
    from cyclic_arm.sim.plants.contact import PlaneContact

    robot, ctrl, true = wall_scene
    contact = PlaneContact("tip", tuple(true.normal), true.offset, friction=0.0)
    engine = MuJoCoEngine(robot, damping=np.zeros(2), dt=DT, contact=contact)
    servo = ca.HybridServo(ctrl, HybridHighGainLoop(1e-3, ctrl.chart.independent, 2, 1), dt=DT,
                           inertia=robot.mass_matrix if law == "compliant" else None,
                           watchdog=Watchdog.for_robot(robot) if watchdog is None else watchdog, force_law=law,
                           **kwargs)
    q0 = ctrl.joint_points[-1]
    hold = engine.holding_torque(q0) - true.jacobian(q0).T @ ctrl.forces[-1]
    engine.reset(q0, np.zeros(2))
    for _ in range(1000):
        engine.step(hold, DT)
    servo.start(engine.q, engine.v, hold, force=engine.force())
    return servo, engine


def readings(make, ticks: int, *, force: bool = False) -> list[tuple]:
    """The (t, q, q̇, χ) of ``ticks`` ticks of the servo ``make()`` builds, driving its engine."""
    servo, engine = make()
    out = []
    for j in range(ticks):
        chi = engine.force().copy() if force else None
        out.append((j * DT, engine.q.copy(), engine.v.copy(), chi))
        engine.step(servo.torque(j * DT, engine.q, engine.v, force=chi).copy(), DT)
    assert servo.fault is None
    return out


def replay_cost(torque, ticks: list[tuple]) -> tuple[int, int, int]:
    """What ``torque``'s calls on ``ticks`` leave and hold, less what the harness itself does.

    Returns (blocks left after the ticks, bytes left, the most bytes one tick held at once
    beyond what it started with), each less the same for a call that does nothing.
    """
    def measure(call) -> tuple[int, int, int]:
        gc.collect()
        gc.disable()
        try:
            tracemalloc.start()
            traced, reset = tracemalloc.get_traced_memory, tracemalloc.reset_peak
            start, held, i = traced()[0], 0, 0
            blocks0 = sys.getallocatedblocks()
            for t, q, v, chi in ticks:
                before = traced()[0]
                reset()
                call(t, q, v, force=chi)
                peak = traced()[1] - before
                if peak > held and i >= 5:  # the harness's own first calls warm up
                    held = peak
                i += 1
            blocks = sys.getallocatedblocks() - blocks0
            now = traced()[0]
            tracemalloc.stop()
        finally:
            gc.enable()
        return blocks, now - start, held

    def nothing(t, q, v, force=None):
        return None

    base, cost = measure(nothing), measure(torque)
    return cost[0] - base[0], cost[1] - base[1], cost[2] - base[2]


def tick_costs(make, recorded: list[tuple], warm: int, counts=(100, 800)) -> list[tuple[int, int, int]]:
    """:func:`replay_cost` of N ticks after ``warm`` ticks, for each N, each on a fresh servo."""
    costs = []
    for n in counts:
        servo, _ = make()
        for t, q, v, chi in recorded[:warm]:
            servo.torque(t, q, v, force=chi)
        batch = recorded[warm:warm + n]
        costs.append(replay_cost(servo.torque, batch))
        assert servo.fault is None and servo.interval == 1  # all within the second interval
    return costs


@pytest.mark.parametrize(("arm", "points", "plant_damps"), [("panda", PANDA_POINTS, True),
                                                          ("two_link", PAPER_POINTS, False)])
def test_a_free_tick_allocates_nothing(request, arm, points, plant_damps):
    """Every limit check on: N ticks within an interval, N = 100 and 800, allocate nothing.

    The plant damps on the panda (as on MuJoCo); the servo damps on the two-link arm (an explicit
    −D q̇ at 1 kHz is stable there with ε = 1e-2, not on the panda's wrist).
    """
    robot = request.getfixturevalue(arm)

    def make():
        return free_servo(robot, points, plant_damps=plant_damps)

    recorded = readings(make, 1950)
    (b1, g1, p1), (b2, g2, p2) = tick_costs(make, recorded, 1050)
    assert b1 == b2 and b2 <= FIRST_BLOCKS, (b1, b2)  # nothing kept per tick
    assert abs(g2 - g1) <= 64, (g1, g2)
    assert p1 <= TICK_PEAK and p2 <= TICK_PEAK, (p1, p2)  # nothing made per tick but ints


@pytest.mark.parametrize("law", ["compliant", "paper"])
def test_a_hybrid_tick_keeps_nothing_and_makes_only_the_models_arrays(wall_scene, law):
    """Law (10) per tick: no block kept, and what a tick holds at once is the same for N = 100 and 800.

    Within the tick only the surface's Jacobian, its chart's S̃ and B(q) are made (the constraint
    and robot layers return new arrays, and the chart's and the mass matrix's own temporaries):
    about 3.9 kB at once; before, with the servo's own temporaries (the interpolated
    integrators, the law's products and solves, the checks' lists), 7.5 kB.
    """
    pytest.importorskip("mujoco")

    robot = wall_scene[0]
    # the paper's law diverges on a compliant contact read one tick late: it is given the compliant
    # law's readings, and a watchdog that checks the positions but not its (large) torques
    dog = None if law == "compliant" else Watchdog(position_limits=(robot.lower, robot.upper))

    def make():
        return hybrid_servo(wall_scene, law, watchdog=dog)

    recorded = readings(lambda: hybrid_servo(wall_scene), 1950, force=True)
    (b1, g1, p1), (b2, g2, p2) = tick_costs(make, recorded, 1050)
    assert b1 == b2 and b2 <= FIRST_BLOCKS, (b1, b2)  # nothing kept per tick
    assert abs(g2 - g1) <= 64, (g1, g2)
    assert abs(p2 - p1) <= 64 and p2 <= 4500, (p1, p2)


def test_the_per_cycle_record_is_capped(two_link):
    """Past ``record_cycles`` the servo keeps no more per cycle: its memory after 9 and after 15 cycles is the same.

    The log's rings are made small enough to be full by then (their own bound is tested in
    test_servo_faults.py).
    """
    servo, engine = free_servo(two_link, PAPER_POINTS, record_cycles=2, log_events=4)

    def cycles(k: int) -> None:
        t = servo.log.ticks * DT
        while servo.done < k:
            engine.step(servo.torque(t, engine.q, engine.v).copy(), DT)
            t += DT

    cycles(3)
    gc.collect()
    tracemalloc.start()  # objects made before and replaced after count as new: measure from cycle 9 on
    cycles(9)
    gc.collect()
    before = tracemalloc.get_traced_memory()[0]
    cycles(15)
    gc.collect()
    grown = tracemalloc.get_traced_memory()[0] - before
    tracemalloc.stop()
    per_cycle = 3 * (6 + 2 + servo.controller.basis.size + 1) * 8 + 4 * 112  # what an uncapped record adds
    assert grown < min(1200, 6 * per_cycle), grown  # bytes for 6 cycles: a ring's block (528 B) at most
    assert servo.fault is None and servo.done == 15
    res = servo.results(robot="two_link_paper")
    assert res.cycles == 2
    assert "first 2 of the 15 cycles" in res.meta["cycles_incomplete"]
    uncapped, engine2 = free_servo(two_link, PAPER_POINTS)
    t = 0.0
    while uncapped.done < 2:
        engine2.step(uncapped.torque(t, engine2.q, engine2.v).copy(), DT)
        t += DT
    kept = uncapped.results(robot="two_link_paper")
    np.testing.assert_array_equal(res.states, kept.states)  # the first cycles, as an uncapped servo records them
    assert "cycles_incomplete" not in kept.meta


def test_the_divergence_rule_sees_the_cycles_past_the_cap(two_link):
    """A servo that diverges after its record is full stops at the same cycle, for the same reason."""
    def run(cap):
        ctrl = ca.CyclicController(ca.Cycle(PAPER_POINTS, [1.0, 1.0, 1.0]), gain=0.5, law="paper")
        inner = ca.HighGainLoop(1e-1, 2)
        servo = Servo(ctrl, inner, dt=DT, watchdog=Watchdog(divergence=ca.DivergenceRule(bound=1.0)),
                      damping_in_plant=True, record_cycles=cap)
        engine = PinocchioEngine(two_link, damping=inner.damping, dt=DT)
        q0 = np.array(PAPER_POINTS[-1]) + np.array([0.05, -0.05])
        engine.reset(q0, np.zeros(2))
        servo.start(q0, np.zeros(2), engine.holding_torque(q0))
        t = 0.0
        while servo.fault is None and servo.done < 30:
            engine.step(servo.torque(t, engine.q, engine.v).copy(), DT)
            t += DT
        return servo

    capped, free = run(1), run(None)
    assert free.fault is not None and "position error" in free.fault and free.done > 1
    assert capped.fault == free.fault and capped.done == free.done


def test_the_default_record_cap_is_a_quarter_of_the_memory_budget(two_link, monkeypatch):
    """record_cycles=None: the cycles whose r(N + n + p + 1) doubles, plus the arrays' headers, fit in budget / 4."""
    monkeypatch.setenv("CYCLIC_ARM_MAX_MEMORY", str(4_000_000))
    servo, _ = free_servo(two_link, PAPER_POINTS)
    r, nz, n, p = 3, 6, 2, servo.controller.basis.size
    per_cycle = r * (nz + n + p + 1) * 8 + 4 * 120
    assert servo.core.max_cycles == 1_000_000 // per_cycle == cycle_record_cap(r, nz, n, p)


def test_the_results_say_when_the_log_dropped_events(two_link):
    servo, engine = free_servo(two_link, PAPER_POINTS, log_events=3)
    t = 0.0
    for _ in range(2100):  # two interval ends: four events (plan, observe, plan, …) and the start's plan
        engine.step(servo.torque(t, engine.q, engine.v).copy(), DT)
        t += DT
    note = servo.results(robot="two_link_paper").meta["servo_log_incomplete"]
    assert f"last 3 of the {servo.log.events_seen} events" in note and servo.log.events_seen > 3
    short, engine = free_servo(two_link, PAPER_POINTS)
    short.torque(0.0, engine.q, engine.v)
    assert "servo_log_incomplete" not in short.results(robot="two_link_paper").meta


def test_the_servo_documents_its_threads_and_its_bounds():
    doc = " ".join(Servo.__doc__.split())
    assert "not thread-safe" in doc and "record_cycles" in doc and "log_events" in doc
    assert "not thread-safe" in " ".join(ca.HybridServo.__doc__.split())


# ---------------------------------------------------------------------------------------- the limit bookkeeping
def reference_worst(lower, upper, velocity, effort, stretches):
    """The worst excesses by the formula of the reductions, stretch by stretch."""
    worst = {"position": 0.0, "velocity": 0.0, "effort": 0.0}
    with np.errstate(invalid="ignore"):
        for q_lo, q_hi, v_abs, f_abs in stretches:
            pos = np.maximum(q_hi - upper, lower - q_lo)
            worst["position"] = max(worst["position"], float(np.max(pos)), 0.0)
            worst["velocity"] = max(worst["velocity"], float(np.max(v_abs - velocity, initial=0.0)))
            worst["effort"] = max(worst["effort"], float(np.max(f_abs - effort, initial=0.0)))
    return worst


def test_the_limit_bookkeeping_equals_its_reductions(rng):
    """Random stretches with NaN and inf among them: the same worst excesses, exactly, after every stretch."""
    n = 4
    lower, upper = np.array([-1.0, -2.0, -np.inf, -0.5]), np.array([1.0, 2.0, np.inf, 0.5])
    velocity, effort = np.array([2.0, 2.0, 3.0, 1.0]), np.array([5.0, np.inf, 5.0, 2.0])
    viol = Violations(lower, upper, velocity, effort)
    seen = []
    for i in range(1500):
        q = rng.normal(size=n) * 0.8
        v, f = np.abs(rng.normal(size=n) * 1.3), np.abs(rng.normal(size=n) * 2.5)
        if i % 53 == 0:
            q[rng.integers(n)] = np.nan
        if i % 71 == 0:
            f[rng.integers(n)] = np.nan
        if i % 89 == 0:
            v[rng.integers(n)] = np.inf
        seen.append((q, q, v, f))
        with np.errstate(invalid="ignore"):
            viol.update(q, q, v, f)
        if i % 100 == 99:
            assert viol.worst == reference_worst(lower, upper, velocity, effort, seen)
    assert viol.worst == reference_worst(lower, upper, velocity, effort, seen)
    assert viol.worst["position"] > 0 and viol.worst["velocity"] > 0 and viol.worst["effort"] > 0


def test_the_limit_bookkeeping_allocates_nothing_within_the_limits(rng):
    """One update per tick, within the worst excesses so far: nothing kept, nothing made (before: 5 arrays)."""
    n = 7
    viol = Violations(-np.ones(n), np.ones(n), np.full(n, 2.0), np.full(n, 10.0))
    ticks = [(q, q, rng.uniform(0.0, 1.9, n), rng.uniform(0.0, 9.0, n)) for q in rng.uniform(-0.9, 0.9, (800, n))]

    def update(q_lo, q_hi, v_abs, force=None):
        viol.update(q_lo, q_hi, v_abs, force)

    blocks, grown, held = replay_cost(update, ticks)
    assert blocks <= FIRST_BLOCKS and grown <= 512 and held <= 64, (blocks, grown, held)
    assert viol.worst == {"position": 0.0, "velocity": 0.0, "effort": 0.0}

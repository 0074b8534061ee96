"""Cost of the servo API and of the MuJoCo plant, measured side by side in one process.

For each arm (two-link, UR5, panda with its fingers locked), interleaved repeat by repeat:

* (native) ``simulate(step="native")``: our compiled free-arm step loop, µs per step;
* (servo, pinocchio) the servo loop on our Pinocchio plant (one Python tick per step);
* (servo, mujoco) the servo loop on MuJoCo (``mj_step``; the plant of ``--plant mujoco``);
* (mujoco alone) a bare loop of ``mj_step`` with a constant applied force: the floor of any
  MuJoCo loop driven from Python.

Then, on the panda over MuJoCo runs, every ``servo.torque`` call is timed twice: its wall time
(``time.perf_counter_ns``) and the CPU time of the calling thread (``time.thread_time_ns``).
A call whose wall time exceeds its CPU time was off the CPU for the difference: the operating
system ran something else. Each call is recorded with its tick index, whether it ended an
interval (measure, observe, plan, feed-forward) and whether a garbage collection ran in it
(``gc.callbacks``); each run also records the host's steal time (/proc/stat). The variants:

* back to back: the ticks run without waiting, as fast as the plant steps (the loop of the
  earlier versions of this benchmark), with the garbage collector on and, alternating repeat by
  repeat, off (``gc.disable()``);
* control: a call of the same shape that does no work, timed in the same loop for as many
  ticks, back to back (alternating with the runs above) and paced: what this machine adds to
  any call, the floor under the servo's worst ticks;
* paced at 1 kHz: each tick starts at its 1 ms deadline and the loop sleeps in between, as a
  servo loop on hardware does; then the same under ``SCHED_FIFO`` (a real-time thread, which
  is how such loops avoid being descheduled), where the system permits it.

Finally the boundary ticks are profiled (cProfile) to show where their CPU time goes. The tables
go to docs/generated/bench_servo.md.

    python benchmarks/bench_servo.py [--repeats 5] [--cycles 3] [--tick-cycles 20] [--paced-cycles 10]
"""

from __future__ import annotations

import argparse
import cProfile
import gc
import os
import platform
import pstats
import statistics
import time
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

import cyclic_arm as ca
from cyclic_arm import PLANTS, RunOptions, Servo, run_ticks, simulate
from cyclic_arm.sim.run import prepare_run

ROOT = Path(__file__).resolve().parents[1]
DT, EPS = 1e-3, 1e-3
#: The tick budget at 1 kHz [ns].
BUDGET_NS = 1_000_000
#: The control variant: a call of servo.torque's shape doing no work, timed in the same loop.
NULL = "control: a null call, back to back"
NULL_PACED = "control: a null call, paced 1 kHz"
ARMS = {
    "two_link_paper": ({}, [[0.785, -0.785], [0.785, 0.0], [0.0, 0.0]]),
    "ur5": (
        {},
        [[0.0, -1.2, 1.0, -0.5, 0.3, 0.0], [0.6, -1.0, 0.6, -0.9, 0.0, 0.4], [0.3, -1.5, 1.3, -0.2, -0.3, 0.0]],
    ),
    "panda": (
        {"locked_joints": ["panda_finger_joint1", "panda_finger_joint2"]},
        [
            [0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.8],
            [0.5, 0.0, 0.3, -1.6, 0.2, 1.6, 0.5],
            [-0.4, -0.5, -0.2, -2.2, -0.3, 2.0, 1.0],
        ],
    ),
}


def _ctrl(points):
    return ca.CyclicController(ca.Cycle(points, [1.0, 1.0, 1.0]), law="internal-state")


def native_us(robot, points, cycles):
    res = simulate(robot, _ctrl(points), RunOptions(cycles=cycles, eps=EPS, dt=DT,
                                                    initial_offset=np.full(robot.nv, 0.02), step="native"))
    return 1e6 * res.wall_time_s / res.steps


def servo_us(robot, points, cycles, engine):
    inner = ca.HighGainLoop(EPS, robot.nv)
    servo = Servo(_ctrl(points), inner, dt=DT, damping_in_plant=True)
    plant = PLANTS[engine]().engine(robot, damping=inner.damping, dt=DT)
    run = prepare_run(robot, servo.controller, RunOptions(cycles=cycles, q0=np.array(points[-1]) + 0.02))
    res = run_ticks(servo, plant, run)
    return 1e6 * res.wall_time_s / res.steps


def mujoco_alone_us(robot, steps):
    plant = ca.MuJoCoPlant().engine(robot, damping=1.0 / EPS, dt=DT)
    m, d = plant.model, plant.data
    d.qfrc_applied[:] = 0.1
    t0 = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(m, d)
    return 1e6 * (time.perf_counter() - t0) / steps


@dataclass
class Ticks:
    """Every ``servo.torque`` call of one run.

    Attributes:
        wall: wall time of each call [ns].
        cpu: CPU time of the calling thread during each call [ns].
        boundary: the call ended an interval (its work: measure, observe, plan, feed-forward).
        gc: a garbage collection started during the call.
        late: how late each call started after its deadline [ns] (paced runs; 0 back to back).
        index: the tick's index in its run (tick 0 is at t = 0; ticks k·steps end intervals).
        steps: ticks per interval.
        steal_ms: time the hypervisor ran something else on this virtual machine's CPUs during
            the run, summed over the CPUs [ms] (NaN where /proc/stat does not say). The guest
            cannot always tell it from its own threads' CPU time.
    """

    wall: np.ndarray
    cpu: np.ndarray
    boundary: np.ndarray
    gc: np.ndarray
    late: np.ndarray
    index: np.ndarray
    steps: int
    steal_ms: float = float("nan")

    FIELDS = ("wall", "cpu", "boundary", "gc", "late", "index")

    @property
    def position(self) -> np.ndarray:
        """Each tick's position in its interval: 0 for the tick that ends an interval (and starts the next)."""
        return self.index % self.steps

    @staticmethod
    def concat(runs: list[Ticks]) -> Ticks:
        """The ticks of several runs, pooled."""
        arrays = (np.concatenate([getattr(r, f) for r in runs]) for f in Ticks.FIELDS)
        return Ticks(*arrays, runs[0].steps, sum(r.steal_ms for r in runs))


def steal_ms() -> float:
    """The machine's steal time so far, summed over its CPUs [ms] (the 8th value of /proc/stat's "cpu" line)."""
    try:
        fields = Path("/proc/stat").read_text().splitlines()[0].split()
        return int(fields[8]) * 1000.0 / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return float("nan")


def tick_run(robot, points, cycles: int, *, gc_off: bool = False, paced: bool = False, null: bool = False) -> Ticks:
    """Run ``cycles`` cycles of the servo on the MuJoCo plant and time every ``servo.torque`` call.

    Args:
        gc_off: run with the garbage collector disabled (after one full collection).
        paced: start tick i at i·dt after the first one [s], sleeping in between (a 1 kHz loop);
            otherwise the ticks run back to back.
        null: time a call of the same shape that does no work (it returns the holding torque)
            instead of ``servo.torque``, for as many ticks: the machine's own floor for one call.
    """
    inner = ca.HighGainLoop(EPS, robot.nv)
    servo = Servo(_ctrl(points), inner, dt=DT, damping_in_plant=True)
    plant = ca.MuJoCoPlant().engine(robot, damping=inner.damping, dt=DT)
    q0 = np.array(points[-1]) + 0.02
    plant.reset(q0, np.zeros(robot.nv))
    servo.start(plant.q, plant.v, plant.holding_torque(q0))
    steps = round(1.0 / DT)
    size = cycles * 3 * steps + 2
    hold, buf = plant.holding_torque(q0), np.zeros(robot.nv)

    def null_call(t: float, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        np.copyto(buf, hold)
        return buf

    call = null_call if null else servo.torque
    wall, cpu, late = (np.zeros(size, np.int64) for _ in range(3))
    boundary, collected = np.zeros(size, bool), np.zeros(size, bool)
    state = {"in_tick": False, "hit": False}

    def on_gc(phase: str, info: dict) -> None:
        if phase == "start" and state["in_tick"]:
            state["hit"] = True

    # the arrays above are preallocated so that the recording itself allocates nothing per tick
    perf, thread = time.perf_counter_ns, time.thread_time_ns
    log, period = servo.log, round(DT * 1e9)
    gc.callbacks.append(on_gc)
    if gc_off:
        gc.collect()
        gc.disable()
    t, i = 0.0, 0
    steal0 = steal_ms()
    start = perf()
    try:
        while (i < size - 2) if null else (servo.done < cycles):
            if paced:
                deadline = start + i * period
                ahead = deadline - perf()
                if ahead > 0:
                    time.sleep(ahead * 1e-9)
                late[i] = max(perf() - deadline, 0)
            before = len(log.boundary_s)
            state["hit"], state["in_tick"] = False, True
            c0 = thread()
            t0 = perf()
            tau = call(t, plant.q, plant.v)
            t1 = perf()
            c1 = thread()
            state["in_tick"] = False
            wall[i], cpu[i] = t1 - t0, c1 - c0
            boundary[i], collected[i] = len(log.boundary_s) > before, state["hit"]
            plant.step(tau, DT)
            t += DT
            i += 1
    finally:
        gc.enable()
        gc.callbacks.remove(on_gc)
    return Ticks(wall[:i], cpu[:i], boundary[:i], collected[:i], late[:i], np.arange(i), steps, steal_ms() - steal0)


def realtime_possible() -> str | None:
    """Why this process cannot run SCHED_FIFO, or None when it can (tried and undone at once)."""
    if not hasattr(os, "sched_setscheduler"):
        return "no os.sched_setscheduler on this platform"
    policy, param = os.sched_getscheduler(0), os.sched_getparam(0)
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(10))
    except OSError as err:
        return f"SCHED_FIFO refused: {err}"
    os.sched_setscheduler(0, policy, param)
    return None


def realtime_run(robot, points, cycles: int) -> Ticks:
    """:func:`tick_run` paced at 1 kHz under SCHED_FIFO priority 10, then back to the old policy.

    The paced loop sleeps between ticks, so the real-time thread holds a core only for the
    ticks' own work (about 4 % of it), not for the whole run.
    """
    policy, param = os.sched_getscheduler(0), os.sched_getparam(0)
    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(10))
    try:
        return tick_run(robot, points, cycles, paced=True)
    finally:
        os.sched_setscheduler(0, policy, param)


def us(ns: float) -> str:
    return f"{ns / 1e3:.1f}"


def _worst(ns: np.ndarray) -> str:
    return us(ns.max()) if ns.size else "–"


def tick_rows(label: str, x: Ticks, runs: list[Ticks]) -> tuple[str, str]:
    """(the wall/CPU statistics row, the row on the ticks over budget) of one variant."""
    over = x.wall > BUDGET_NS
    deschedule = over & (x.cpu < BUDGET_NS)
    worst = " / ".join(us(r.wall.max()) for r in runs)
    stats = (
        f"| {label} | {x.wall.size} | {us(np.median(x.wall))} | {us(np.percentile(x.wall, 99))} "
        f"| {us(np.percentile(x.wall, 99.9))} | {us(x.wall.max())} | {us(np.median(x.cpu))} "
        f"| {us(np.percentile(x.cpu, 99))} | {us(np.percentile(x.cpu, 99.9))} | {us(x.cpu.max())} "
        f"| {over.mean() * 100:.3f} % ({over.sum()}) | {worst} | {x.steal_ms:.0f} |"
    )
    positions = sorted({int(p) for p in x.position[over]})
    shown = ", ".join(map(str, positions[:12])) + (" …" if len(positions) > 12 else "")
    late = f"{us(np.percentile(x.late, 99))} / {us(x.late.max())}" if x.late.any() else "–"
    budget = (
        f"| {label} | {over.sum()} | {(over & x.boundary).sum()} | {deschedule.sum()} | {(over & x.gc).sum()} "
        f"| {x.gc.sum()} | {_worst(x.wall[x.boundary])} / {_worst(x.cpu[x.boundary])} "
        f"| {us(x.wall[~x.boundary].max())} / {us(x.cpu[~x.boundary].max())} | {shown or '–'} | {late} |"
    )
    return stats, budget


def worst_ticks(label: str, x: Ticks, count: int) -> list[str]:
    """Table rows of the ``count`` slowest calls (wall) of a variant."""
    rows = []
    for i in np.argsort(x.wall)[::-1][:count]:
        off = x.wall[i] - x.cpu[i]
        rows.append(
            f"| {label} | {x.index[i]} | {x.position[i]} | {'yes' if x.boundary[i] else 'no'} "
            f"| {'yes' if x.gc[i] else 'no'} "
            f"| {us(x.wall[i])} | {us(x.cpu[i])} | {us(off)} ({off / x.wall[i] * 100:.0f} %) |"
        )
    return rows


def boundary_profile(robot, points, cycles: int, top: int = 8) -> tuple[int, float, list[tuple[str, float]]]:
    """Profile the boundary ticks only: (boundaries, µs per boundary in total, [(function, µs per boundary)]).

    The numbers are inflated by cProfile's own cost (each Python call is hooked); their shares
    show where the time goes.
    """
    inner = ca.HighGainLoop(EPS, robot.nv)
    servo = Servo(_ctrl(points), inner, dt=DT, damping_in_plant=True)
    plant = ca.MuJoCoPlant().engine(robot, damping=inner.damping, dt=DT)
    q0 = np.array(points[-1]) + 0.02
    plant.reset(q0, np.zeros(robot.nv))
    servo.start(plant.q, plant.v, plant.holding_torque(q0))
    steps = round(1.0 / DT)
    prof = cProfile.Profile()
    t, i, count = 0.0, 0, 0
    while servo.done < cycles:
        on_grid_end = i > 0 and i % steps == 0  # the ticks that end an interval on the regular grid
        if on_grid_end:
            prof.enable()
        tau = servo.torque(t, plant.q, plant.v)
        if on_grid_end:
            prof.disable()
            count += 1
        plant.step(tau, DT)
        t += DT
        i += 1
    stats = pstats.Stats(prof).stats  # type: ignore[attr-defined]
    rows = []
    total = 0.0
    for (path, line, func), (_cc, _nc, _tt, ct, _callers) in stats.items():
        name = f"{Path(path).name}:{line}({func})" if line else func
        if func == "torque" and path.endswith("servo.py"):
            total = ct
        rows.append((name, ct))
    rows.sort(key=lambda r: -r[1])
    return count, total * 1e6 / count, [(name, ct * 1e6 / count) for name, ct in rows[:top]]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--cycles", type=int, default=3)
    ap.add_argument("--tick-cycles", type=int, default=20, help="cycles per back-to-back tick run (3000 ticks each)")
    ap.add_argument("--tick-repeats", type=int, default=3, help="back-to-back runs of each gc setting, alternated")
    ap.add_argument("--paced-cycles", type=int, default=10, help="cycles of each paced run (3 s each)")
    ap.add_argument("--out", default=str(ROOT / "docs/generated/bench_servo.md"))
    args = ap.parse_args()
    robots = {name: ca.load_robot(name, **kw) for name, (kw, _) in ARMS.items()}
    cols = ("native", "servo, pinocchio", "servo, mujoco", "mujoco alone")
    data = {name: {c: [] for c in cols} for name in ARMS}
    simulate(robots["two_link_paper"], _ctrl(ARMS["two_link_paper"][1]), RunOptions(cycles=1,
                                                                                    step="native"))  # build once
    load0 = os.getloadavg()
    for _ in range(args.repeats):
        for name, (_, points) in ARMS.items():
            robot = robots[name]
            data[name]["native"].append(native_us(robot, points, args.cycles))
            data[name]["servo, pinocchio"].append(servo_us(robot, points, args.cycles, "pinocchio-ticks"))
            data[name]["servo, mujoco"].append(servo_us(robot, points, args.cycles, "mujoco"))
            data[name]["mujoco alone"].append(mujoco_alone_us(robot, 3000 * args.cycles))
    lines = [
        "# Servo API and MuJoCo plant: cost per step",
        "",
        f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()}, "
        f"mujoco {mujoco.__version__}; {args.repeats} interleaved repeats of {args.cycles} cycles (3000 steps each); "
        "median [min–max] µs per step. Written by benchmarks/bench_servo.py.",
        "",
        "| arm | " + " | ".join(cols) + " | servo mujoco / native | servo mujoco / mujoco alone |",
        "|---|" + "---|" * (len(cols) + 2),
    ]
    for name in ARMS:
        row = data[name]
        med = {c: statistics.median(row[c]) for c in cols}
        cells = [f"{med[c]:.2f} [{min(row[c]):.2f}–{max(row[c]):.2f}]" for c in cols]
        ratios = [
            statistics.median(a / b for a, b in zip(row["servo, mujoco"], row[d], strict=True))
            for d in ("native", "mujoco alone")
        ]
        lines.append(f"| {name} | " + " | ".join(cells) + f" | {ratios[0]:.1f} | {ratios[1]:.1f} |")

    panda, points = robots["panda"], ARMS["panda"][1]
    tick_run(panda, points, 1)  # warm-up: first calls pay for imports and caches
    runs: dict[str, list[Ticks]] = {"back to back, gc on": [], "back to back, gc off": [], NULL: []}
    for _ in range(args.tick_repeats):
        runs["back to back, gc on"].append(tick_run(panda, points, args.tick_cycles))
        runs["back to back, gc off"].append(tick_run(panda, points, args.tick_cycles, gc_off=True))
        runs[NULL].append(tick_run(panda, points, args.tick_cycles, null=True))
    runs["paced 1 kHz, gc on"] = [tick_run(panda, points, args.paced_cycles, paced=True)]
    runs[NULL_PACED] = [tick_run(panda, points, args.paced_cycles, paced=True, null=True)]
    no_rt = realtime_possible()
    if no_rt is None:
        runs["paced 1 kHz, SCHED_FIFO"] = [realtime_run(panda, points, args.paced_cycles)]
    count, per_boundary, profile = boundary_profile(panda, points, max(args.cycles, 5))
    load1 = os.getloadavg()
    pooled = {label: Ticks.concat(r) for label, r in runs.items()}

    lines += [
        "",
        "## servo.torque on the panda (MuJoCo plant), per call",
        "",
        f"Each call timed by wall clock (`perf_counter_ns`) and by the calling thread's CPU time (`thread_time_ns`); "
        f"back-to-back runs of {args.tick_cycles} cycles ({args.tick_repeats} with the garbage collector on and "
        f"{args.tick_repeats} with it off, alternated), paced runs of {args.paced_cycles} cycles; the ticks of a "
        f"variant's runs pooled. 1-minute load average {load0[0]:.1f} before, {load1[0]:.1f} after (other jobs "
        f"share the {os.cpu_count()} CPUs)." + ("" if no_rt is None else f" No SCHED_FIFO run: {no_rt}."),
        "",
        "| variant | ticks | wall median µs | wall p99 | wall p99.9 | wall worst | CPU median µs | CPU p99 "
        "| CPU p99.9 | CPU worst | ticks > 1 ms (wall) | worst wall per run µs | host steal in the runs [ms] |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    budget_rows = []
    for label, x in pooled.items():
        stats, budget = tick_rows(label, x, runs[label])
        lines.append(stats)
        budget_rows.append(budget)
    lines += [
        "",
        "The ticks over the 1 ms budget: how many ended an interval, how many were descheduled (wall > 1 ms with "
        "CPU < 1 ms: the thread was not running for most of the call), how many had a garbage collection in them; "
        "the worst boundary and in-interval calls; where the slow ticks fall in their interval (tick mod 1000; 0 is "
        "the boundary tick); and, for paced runs, how late the ticks started after their deadlines (p99 / worst).",
        "",
        "| variant | > 1 ms | of them boundary | of them descheduled | of them with gc | gc in ticks (all) "
        "| boundary worst wall / CPU µs | in-interval worst wall / CPU µs | positions of ticks > 1 ms "
        "| start lateness p99 / worst µs |",
        "|---|---|---|---|---|---|---|---|---|---|",
        *budget_rows,
        "",
        "The slowest calls of each variant:",
        "",
        "| variant | tick of its run | position in interval | boundary | gc | wall µs | CPU µs | off CPU µs |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for label, x in pooled.items():
        lines += worst_ticks(label, x, 5)
    control, control_paced = pooled.pop(NULL), pooled.pop(NULL_PACED)
    cpu_worst = max(x.cpu.max() for x in pooled.values())
    cpu_inside = max(x.cpu[~x.boundary].max() for x in pooled.values())
    wall_worst = {label: x.wall.max() for label, x in pooled.items()}
    cpu_boundary = {label: x.cpu[x.boundary] for label, x in pooled.items()}
    floor = "".join(
        f"The null call {how}, timed the same way between the same plant steps: median {us(np.median(x.wall))} µs, "
        f"p99.9 {us(np.percentile(x.wall, 99.9))} µs, worst {us(x.wall.max())} µs wall and {us(x.cpu.max())} µs "
        f"CPU over {x.wall.size} calls. "
        for how, x in (("back to back", control), ("paced at 1 kHz", control_paced)))
    floor += "That is what the machine alone adds to a call that does nothing. "
    over_boundary = [label for label, c in cpu_boundary.items() if c.max() > BUDGET_NS]
    lines += [
        "",
        f"Worst CPU time of any call: {us(cpu_worst)} µs ({'inside' if cpu_worst <= BUDGET_NS else 'OUTSIDE'} "
        f"the 1000 µs budget); of a call within an interval: {us(cpu_inside)} µs. Worst wall time: "
        + ", ".join(f"{label} {us(w)} µs" for label, w in wall_worst.items())
        + ". " + floor + "The servo's own work is the CPU time (as the guest kernel counts it: on a virtual "
        "machine it can include time the host took, the steal column); the wall time adds whatever the operating "
        "system ran meanwhile on this shared, non-real-time machine. "
        + (
            "The boundary ticks' CPU time exceeded the budget in: "
            + ", ".join(
                f"{label} (median {us(np.median(cpu_boundary[label]))} µs, worst {us(cpu_boundary[label].max())} µs)"
                for label in over_boundary
            )
            + "; where that time goes is below."
            if over_boundary
            else "No boundary tick's CPU time exceeded the budget."
        ),
        "",
        f"## Where a boundary tick's time goes (cProfile, {count} boundaries)",
        "",
        f"Cumulative time per boundary tick under the profiler ({per_boundary:.0f} µs in all; the profiler's "
        "hooks inflate it, the shares are what matters):",
        "",
        "| function | µs per boundary |",
        "|---|---|",
        *(f"| `{name}` | {t:.0f} |" for name, t in profile),
    ]
    Path(args.out).write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Cost of the servo API and of the MuJoCo plant, measured side by side in one process.

For each arm (two-link, UR5, panda with its fingers locked), interleaved repeat by repeat:

* (native) ``simulate(step="native")``: our compiled free-arm step loop, µs per step;
* (servo, pinocchio) the servo loop on our Pinocchio plant (one Python tick per step);
* (servo, mujoco) the servo loop on MuJoCo (``mj_step``; the plant of ``--plant mujoco``);
* (mujoco alone) a bare loop of ``mj_step`` with a constant applied force: the floor of any
  MuJoCo loop driven from Python.

Then, on the panda over a MuJoCo run, the wall time of every ``servo.torque`` call: median,
99th percentile and worst, the ticks that end an interval (measure, plan, feed-forward)
apart from the others. Medians and ranges over the repeats; the table goes to
docs/generated/bench_servo.md.

    python benchmarks/bench_servo.py [--repeats 5] [--cycles 3]
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time
from pathlib import Path

import mujoco
import numpy as np

import cyclic_arm as ca
from cyclic_arm.sim.plants import make_plant
from cyclic_arm.sim.servo import Servo
from cyclic_arm.sim.ticks import run_ticks

ROOT = Path(__file__).resolve().parents[1]
DT, EPS = 1e-3, 1e-3
ARMS = {
    "two_link_paper": ({}, [[0.785, -0.785], [0.785, 0.0], [0.0, 0.0]]),
    "ur5": ({}, [[0.0, -1.2, 1.0, -0.5, 0.3, 0.0], [0.6, -1.0, 0.6, -0.9, 0.0, 0.4],
                 [0.3, -1.5, 1.3, -0.2, -0.3, 0.0]]),
    "panda": ({"locked_joints": ["panda_finger_joint1", "panda_finger_joint2"]},
              [[0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.8], [0.5, 0.0, 0.3, -1.6, 0.2, 1.6, 0.5],
               [-0.4, -0.5, -0.2, -2.2, -0.3, 2.0, 1.0]]),
}


def _ctrl(points):
    return ca.CyclicController(ca.Cycle(points, [1.0, 1.0, 1.0]), law="internal-state")


def native_us(robot, points, cycles):
    res = ca.simulate(robot, _ctrl(points), cycles=cycles, eps=EPS, dt=DT, step="native",
                      initial_offset=np.full(robot.nv, 0.02))
    return 1e6 * res.wall_time_s / res.steps


def servo_us(robot, points, cycles, engine):
    inner = ca.HighGainLoop(EPS, robot.nv)
    servo = Servo(_ctrl(points), inner, dt=DT, damping_in_plant=True)
    plant = make_plant(engine, robot, damping=inner.damping, dt=DT)
    res = run_ticks(servo, plant, cycles=cycles, q0=np.array(points[-1]) + 0.02, robot_name=robot.name)
    return 1e6 * res.wall_time_s / res.steps


def mujoco_alone_us(robot, steps):
    plant = make_plant("mujoco", robot, damping=1.0 / EPS, dt=DT)
    m, d = plant.model, plant.data
    d.qfrc_applied[:] = 0.1
    t0 = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(m, d)
    return 1e6 * (time.perf_counter() - t0) / steps


def tick_times(robot, points, cycles):
    """ns per servo.torque call on MuJoCo: (ordinary ticks, ticks that end an interval)."""
    inner = ca.HighGainLoop(EPS, robot.nv)
    servo = Servo(_ctrl(points), inner, dt=DT, damping_in_plant=True)
    plant = make_plant("mujoco", robot, damping=inner.damping, dt=DT)
    q0 = np.array(points[-1]) + 0.02
    plant.reset(q0, np.zeros(robot.nv))
    servo.start(plant.q, plant.v, plant.holding_torque(q0))
    plain, boundary = [], []
    t = 0.0
    while servo.done < cycles:
        before = len(servo.log.boundary_s)
        t0 = time.perf_counter_ns()
        tau = servo.torque(t, plant.q, plant.v)
        dt_ns = time.perf_counter_ns() - t0
        (boundary if len(servo.log.boundary_s) > before else plain).append(dt_ns)
        plant.step(tau, DT)
        t += DT
    return np.array(plain), np.array(boundary)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--cycles", type=int, default=3)
    ap.add_argument("--out", default=str(ROOT / "docs/generated/bench_servo.md"))
    args = ap.parse_args()
    robots = {name: ca.load_robot(name, **kw) for name, (kw, _) in ARMS.items()}
    cols = ("native", "servo, pinocchio", "servo, mujoco", "mujoco alone")
    data = {name: {c: [] for c in cols} for name in ARMS}
    ca.simulate(robots["two_link_paper"], _ctrl(ARMS["two_link_paper"][1]), cycles=1, step="native")  # build once
    for _ in range(args.repeats):
        for name, (_, points) in ARMS.items():
            robot = robots[name]
            data[name]["native"].append(native_us(robot, points, args.cycles))
            data[name]["servo, pinocchio"].append(servo_us(robot, points, args.cycles, "pinocchio"))
            data[name]["servo, mujoco"].append(servo_us(robot, points, args.cycles, "mujoco"))
            data[name]["mujoco alone"].append(mujoco_alone_us(robot, 3000 * args.cycles))
    lines = ["# Servo API and MuJoCo plant: cost per step", "",
             f"{platform.processor() or platform.machine()}, Python {platform.python_version()}, mujoco "
             f"{mujoco.__version__}; {args.repeats} interleaved repeats of {args.cycles} cycles (3000 steps each); "
             "median [min–max] µs per step. Written by benchmarks/bench_servo.py.", "",
             "| arm | " + " | ".join(cols) + " | servo mujoco / native | servo mujoco / mujoco alone |",
             "|---|" + "---|" * (len(cols) + 2)]
    for name in ARMS:
        row = data[name]
        med = {c: statistics.median(row[c]) for c in cols}
        cells = [f"{med[c]:.2f} [{min(row[c]):.2f}–{max(row[c]):.2f}]" for c in cols]
        ratios = [statistics.median(a / b for a, b in zip(row["servo, mujoco"], row[d], strict=True))
                  for d in ("native", "mujoco alone")]
        lines.append(f"| {name} | " + " | ".join(cells) + f" | {ratios[0]:.1f} | {ratios[1]:.1f} |")
    plain, boundary = tick_times(robots["panda"], ARMS["panda"][1], max(args.cycles, 5))
    lines += ["", "## servo.torque on the panda (MuJoCo plant), per call", "",
              "| ticks | count | median µs | 99th percentile µs | 99.9th percentile µs | worst µs |",
              "|---|---|---|---|---|---|"]
    for label, x in (("within an interval", plain), ("ending an interval", boundary)):
        lines.append(f"| {label} | {x.size} | {np.median(x) / 1e3:.1f} | {np.percentile(x, 99) / 1e3:.1f} | "
                     f"{np.percentile(x, 99.9) / 1e3:.1f} | {x.max() / 1e3:.1f} |")
    worst = max(plain.max(), boundary.max()) / 1e3
    lines += ["", f"Worst call {worst:.0f} µs against the 1000 µs tick budget at 1 kHz "
              f"({'inside' if worst <= 1000 else 'OUTSIDE'}). The calls are timed in a plain Python process on a "
              "shared machine, not a real-time one: a worst case far above the 99.9th percentile is the process "
              "being descheduled, which a real servo loop avoids with a real-time thread."]
    Path(args.out).write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""The servo tick as a hardware loop calls it: paced at 1 kHz, every limit check on, thread CPU per call.

Two servos, each driving MuJoCo as the arm:

* free: the panda (fingers locked), ``internal-state`` law, ε = 1e-3, the plant closing −D q̇
  (as the MuJoCo plant does), the watchdog of the robot's own limits (``Watchdog.for_robot``:
  position limits, effort saturation and the trip at 2 × the effort limit);
* hybrid: the wall of ``examples/scenarios/wall_two_link_mujoco.toml`` (the two-link tip on
  MuJoCo's frictionless plane, the compliant tick form of law (10), the force read every
  tick), with the same ``for_robot`` watchdog.

Each tick starts at its 1 ms deadline (the loop sleeps until then, as a hardware loop waits
for its next cycle), and each ``servo.torque`` call is timed by the calling thread's CPU time
(``time.thread_time_ns``): the servo's own work, not what the operating system ran meanwhile.
The ticks that end an interval (measure, observe, plan, feed-forward) are reported apart from
the others. A null call of the same shape, paced the same way, is the machine's own floor.

``--before DIR`` times, in the same run and interleaved repeat by repeat, the servo modules in
DIR (``servo.py``, ``servo_hybrid.py``, ``force_laws.py``, ``core.py`` copied from an earlier
tree, kept outside the repository): the code before a change against the code after it.

    python benchmarks/bench_servo.py [--repeats 3] [--cycles 2] [--before /tmp/servo_old]

The table goes to docs/generated/bench_servo.md.
"""

from __future__ import annotations

import argparse
import gc
import importlib.util
import os
import platform
import sys
import time
from pathlib import Path
from types import ModuleType

import numpy as np

import cyclic_arm as ca
import cyclic_arm.sim.servo as servo_now
import cyclic_arm.sim.servo_hybrid as hybrid_now
from cyclic_arm.constraint.base import project
from cyclic_arm.io import atomic_write_bytes

ROOT = Path(__file__).resolve().parents[1]
DT, EPS = 1e-3, 1e-3
PANDA_POINTS = [
    [0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.8],
    [0.5, 0.0, 0.3, -1.6, 0.2, 1.6, 0.5],
    [-0.4, -0.5, -0.2, -2.2, -0.3, 2.0, 1.0],
]
#: The targets of the issue: median and worst thread CPU per tick [µs].
TARGET_MEDIAN_US, TARGET_WORST_US = 10.0, 500.0


def load_before(folder: Path) -> tuple[ModuleType, ModuleType]:
    """The servo and hybrid servo modules of an earlier tree in ``folder``, imported beside today's.

    They are loaded as ``cyclic_arm.sim.servo_before`` etc., so their relative imports reach
    today's package for everything but each other.
    """
    def load(name: str, file: str, subs: list[tuple[str, str]]) -> ModuleType:
        text = (folder / file).read_text()
        for a, b in subs:
            text = text.replace(a, b)
        module = importlib.util.module_from_spec(importlib.util.spec_from_loader(name, loader=None))
        module.__file__, module.__package__ = str(folder / file), name.rpartition(".")[0]
        sys.modules[name] = module
        exec(compile(text, str(folder / file), "exec"), module.__dict__)  # our own earlier code, by path
        return module

    load("cyclic_arm.sim.core_before", "core.py", [])
    load("cyclic_arm.inner.force_laws_before", "force_laws.py", [])
    servo = load("cyclic_arm.sim.servo_before", "servo.py", [("from .core import", "from .core_before import")])
    hybrid = load("cyclic_arm.sim.servo_hybrid_before", "servo_hybrid.py",
                  [("from .servo import", "from .servo_before import"),
                   ("from ..inner.force_laws import", "from ..inner.force_laws_before import")])
    return servo, hybrid


def free_setup(servo_mod: ModuleType, robot) -> tuple:
    """(servo, engine, None): the panda on MuJoCo, started at rest 0.02 rad off the last point."""
    ctrl = ca.CyclicController(ca.Cycle(PANDA_POINTS, [1.0, 1.0, 1.0]), law="internal-state")
    inner = ca.HighGainLoop(EPS, robot.nv)
    servo = servo_mod.Servo(ctrl, inner, dt=DT, watchdog=servo_mod.Watchdog.for_robot(robot), damping_in_plant=True)
    engine = ca.MuJoCoPlant().engine(robot, damping=inner.damping, dt=DT)
    q0 = np.array(PANDA_POINTS[-1]) + 0.02
    engine.reset(q0, np.zeros(robot.nv))
    servo.start(engine.q, engine.v, engine.holding_torque(q0))
    return servo, engine, None


def hybrid_setup(servo_mod: ModuleType, hybrid_mod: ModuleType, scene) -> tuple:
    """(servo, engine, True): the wall on MuJoCo's contact, pressed under the holding torque for 1 s, then started."""
    from cyclic_arm.inner.hybrid import HybridHighGainLoop
    from cyclic_arm.sim.plants.contact import PlaneContact

    robot, ctrl, plant = scene
    plane = ctrl.constraint
    contact = plant.contact or PlaneContact(plane.frame, tuple(np.asarray(plane.normal, float)), float(plane.offset),
                                            friction=0.0)
    surface = contact.surface(robot)
    inner = HybridHighGainLoop(EPS, ctrl.chart.independent, robot.nv, ctrl.m)
    servo = hybrid_mod.HybridServo(ctrl, inner, dt=DT, watchdog=servo_mod.Watchdog.for_robot(robot),
                                   force_law="compliant", inertia=robot.mass_matrix)
    engine = ca.MuJoCoPlant().engine(robot, damping=np.zeros(robot.nv), dt=DT, contact=contact)
    q0 = project(surface, np.asarray(ctrl.joint_points[-1], float) + np.array([0.05, -0.05]))
    hold = engine.holding_torque(q0) - surface.jacobian(q0).T @ np.asarray(ctrl.forces[-1], float)
    engine.reset(q0, np.zeros(robot.nv))
    for _ in range(round(1.0 / DT)):
        engine.step(hold, DT)
    servo.start(engine.q, engine.v, hold, force=engine.force())
    return servo, engine, True


def paced(setup, cycles: int, *, null: bool = False) -> dict[str, np.ndarray]:
    """Tick the servo ``setup()`` builds at 1 kHz for ``cycles`` cycles; the thread CPU [ns] of each call.

    Each tick waits for its deadline start + i·dt, reads the engine, calls ``servo.torque`` (or,
    with ``null``, a call of the same shape that copies the holding torque), and steps the
    engine. Returns the CPU times and which calls ended an interval.
    """
    servo, engine, sensing = setup()
    ticks = cycles * len(servo.durations) * round(float(servo.durations[0]) / DT)
    cpu, boundary = np.zeros(ticks, np.int64), np.zeros(ticks, bool)
    hold, buf = servo._out.copy(), np.zeros(engine.n)

    def null_call(t: float, q: np.ndarray, qdot: np.ndarray, *, force=None) -> np.ndarray:
        np.copyto(buf, hold)
        return buf

    call = null_call if null else servo.torque
    clock, thread, period = time.perf_counter_ns, time.thread_time_ns, round(DT * 1e9)
    log = servo.log
    start = clock() + period
    for i in range(ticks):
        ahead = start + i * period - clock()
        if ahead > 0:
            time.sleep(ahead * 1e-9)
        chi = engine.force() if sensing else None
        seen = len(log.boundary_s)
        c0 = thread()
        tau = call(i * DT, engine.q, engine.v, force=chi)
        cpu[i] = thread() - c0
        boundary[i] = len(log.boundary_s) != seen
        engine.step(tau, DT)
    if servo.fault is not None:
        raise RuntimeError(f"the servo faulted in the benchmark: {servo.fault}")
    return {"cpu": cpu, "boundary": boundary}


def us(ns: float) -> str:
    return f"{ns / 1e3:.1f}"


def row(label: str, runs: list[dict[str, np.ndarray]]) -> str:
    """One table row: per-tick thread CPU over the pooled runs, and the per-run medians' range."""
    cpu = np.concatenate([r["cpu"] for r in runs])
    boundary = np.concatenate([r["boundary"] for r in runs])
    inner, ends = cpu[~boundary], cpu[boundary]
    medians = [float(np.median(r["cpu"])) for r in runs]
    over = (cpu > TARGET_WORST_US * 1e3).sum()
    return (f"| {label} | {cpu.size} | {us(np.median(cpu))} | {us(min(medians))}–{us(max(medians))} "
            f"| {us(np.percentile(cpu, 99))} | {us(cpu.max())} | {us(inner.max())} "
            f"| {us(np.median(ends)) if ends.size else '–'} / {us(ends.max()) if ends.size else '–'} | {over} |")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3, help="interleaved runs of each variant")
    ap.add_argument("--cycles", type=int, default=2, help="cycles per run (3 s each at 1 kHz)")
    ap.add_argument("--before", type=Path, default=None,
                    help="a folder with the servo modules of an earlier tree, timed beside today's")
    ap.add_argument("--out", default=str(ROOT / "docs/generated/bench_servo.md"))
    args = ap.parse_args()

    from cyclic_arm.scenario import load_scenario
    from cyclic_arm.scenario.build import build

    panda = ca.load_robot("panda", locked_joints=["panda_finger_joint1", "panda_finger_joint2"])
    built = build(load_scenario(ROOT / "examples/scenarios/wall_two_link_mujoco.toml"))
    scene = (built.robot, built.controller, built.plant)
    versions = {"now": (servo_now, hybrid_now)}
    if args.before is not None:
        versions["before"] = load_before(args.before)
    variants = {}
    for name, (smod, hmod) in versions.items():
        variants[f"free panda, {name}"] = lambda s=smod: free_setup(s, panda)
        variants[f"hybrid wall, {name}"] = lambda s=smod, h=hmod: hybrid_setup(s, h, scene)
    null = "null call (the machine's floor)"
    runs: dict[str, list[dict[str, np.ndarray]]] = {label: [] for label in [*variants, null]}
    for setup in variants.values():  # warm-up: imports, caches, the first plans
        paced(setup, 1)
    load0 = os.getloadavg()
    for _ in range(args.repeats):
        for label, setup in variants.items():
            gc.collect()
            runs[label].append(paced(setup, args.cycles))
        runs[null].append(paced(variants["free panda, now"], args.cycles, null=True))
    load1 = os.getloadavg()

    def median_of(label: str) -> float:
        return float(np.median(np.concatenate([r["cpu"] for r in runs[label]]))) / 1e3

    lines = [
        "# The servo tick, paced at 1 kHz with every limit check on",
        "",
        f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()}, "
        f"numpy {np.__version__}. Written by benchmarks/bench_servo.py: {args.repeats} interleaved runs of each "
        f"variant, {args.cycles} cycles each (3000 ticks a cycle), every tick started at its 1 ms deadline; each "
        "`servo.torque` call timed by the calling thread's CPU time (`time.thread_time_ns`). 1-minute load average "
        f"{load0[0]:.1f} before, {load1[0]:.1f} after (other jobs share the {os.cpu_count()} CPUs).",
        "",
        "- free panda: MuJoCo, `internal-state` law, the plant closing −D q̇, `Watchdog.for_robot(panda)` (the "
        "robot's position limits, effort saturation, the trip at 2 × the effort limit).",
        "- hybrid wall: `wall_two_link_mujoco` (MuJoCo's frictionless plane, the compliant form of law (10), the "
        "force read every tick), `Watchdog.for_robot`.",
        "- " + ("\"before\": the servo modules of the tree before the change (`--before`), loaded beside "
                "today's, in the same process and interleaved run by run." if "before" in versions
                else "No earlier tree was given (`--before`)."),
        "",
        "| variant | ticks | CPU median µs | run medians µs | p99 | worst | worst within an interval "
        f"| interval ends median / worst | ticks > {TARGET_WORST_US:.0f} µs |",
        "|---|---|---|---|---|---|---|---|---|",
        *(row(label, r) for label, r in runs.items()),
        "",
        f"Targets: median ≤ {TARGET_MEDIAN_US:.0f} µs and worst ≤ {TARGET_WORST_US:.0f} µs per tick.",
    ]
    if "before" in versions:
        for kind in ("free panda", "hybrid wall"):
            lines.append(f"{kind}: median {median_of(f'{kind}, before'):.1f} → {median_of(f'{kind}, now'):.1f} µs "
                         f"({median_of(f'{kind}, before') / median_of(f'{kind}, now'):.2f}× less CPU per tick).")
    lines += [
        "",
        "The null call is timed between the same engine steps, paced the same way: what the machine adds to a "
        "call that does nothing. On a shared virtual machine the guest's thread CPU time can include time the host "
        "took (steal), so the worst ticks carry that noise; the medians are the servo's own cost.",
    ]
    atomic_write_bytes(Path(args.out), ("\n".join(lines) + "\n").encode())
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

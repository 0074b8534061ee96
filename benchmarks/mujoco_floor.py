"""MuJoCo's own floor against every path that runs an arm on it, per step, in one run.

The floor is a C loop of ``mj_step`` on the plant's own MjModel (the model the MuJoCo plant
builds for the arm, damping and contact included), compiled by the native builder
(``cyclic_arm/native/mujoco_kernel.py``, function ``steps``) and started from the run's start
state under its holding torque. Against it, per step: the compiled path of
``--plant mujoco`` (``MuJoCoPlant()``), the Python tick path (``MuJoCoPlant(compiled=False)``,
every tick through the servo) and our native plant (``"pinocchio"``, its compiled step).

Rows: the two-link arm, UR5 and the panda free (``internal-state`` law, 3-point cycle,
ε = dt = 1e-3), and the wall of ``wall_two_link_mujoco.toml`` (constrained, frictionless, the
compliant law (10) per tick): its compiled path runs the usual ticks of each interval in the
constrained kernel (``cyclic_arm/sim/plants/mujoco_hybrid_ticks.py``), its tick path every tick
through the ``HybridServo``.

A path's cost per step is its marginal cost: the thread CPU time of a run of 1 + ``--cycles``
cycles less that of a 1-cycle run, over the steps the longer run adds, so that the set-up
(URDF, MuJoCo model, controller, first plan; 14-22 ms on the free arms) is left out. The
compiled path's whole ``simulate`` per step over the longer run, set-up included, is its own
column. Repeats are interleaved (every row and path once per repeat); medians and ranges,
and every ratio is taken within a repeat. BLAS runs on one thread (``OPENBLAS_NUM_THREADS=1``,
set before numpy loads), as a sweep's workers do: threaded BLAS on small matrices measured
only the machine's load. Writes ``docs/generated/mujoco_floor.md``.

    python benchmarks/mujoco_floor.py --repeats 5 --cycles 2
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402 - after the thread settings, which numpy reads when it loads
import copy  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

import cyclic_arm as ca  # noqa: E402
from cyclic_arm.constraint.base import project  # noqa: E402
from cyclic_arm.io import atomic_write_bytes  # noqa: E402
from cyclic_arm.native.mujoco_kernel import mujoco_hybrid_kernel, mujoco_kernel  # noqa: E402
from cyclic_arm.scenario import build, load_scenario  # noqa: E402
from cyclic_arm.sim.run import prepare_run  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
WALL = ROOT / "examples" / "scenarios" / "wall_two_link_mujoco.toml"
ARMS = {
    "two-link": ("two_link_paper", (), [[np.pi / 4, -np.pi / 4], [np.pi / 4, 0.0], [0.0, 0.0]]),
    "UR5": ("ur5", (), [[0, -1.2, 1, -0.5, 0.3, 0], [0.6, -1, 0.6, -0.9, 0, 0.4], [0.3, -1.5, 1.3, -0.2, -0.3, 0]]),
    "panda": (
        "panda",
        ("panda_finger_joint1", "panda_finger_joint2"),
        [
            [0, -0.5, 0, -2.0, 0, 1.6, 0.8],
            [0.5, -0.2, 0.3, -1.6, 0.2, 1.8, 0.5],
            [-0.3, -0.7, -0.2, -2.3, -0.2, 1.4, 1.0],
        ],
    ),
}
PATHS = ("compiled", "tick", "pinocchio")
LABELS = {
    "floor": "C loop of mj_step",
    "compiled": "compiled path",
    "whole": "compiled, whole simulate",
    "tick": "Python tick path",
    "pinocchio": "our native plant",
}
FLOOR_STEPS = 3000


class Case:
    """One row: how to run it on each path, and its MuJoCo engine in its start state for the floor."""

    def __init__(self, label: str) -> None:
        self.label = label
        if label == "wall":
            self.built = build(load_scenario(WALL))
            self.robot = self.built.robot
        else:
            name, locked, self.points = ARMS[label]
            self.robot = ca.load_robot(name, locked_joints=list(locked))
            self.built = None

    def plant(self, path: str):
        if path == "pinocchio":
            return "pinocchio"
        if self.built is not None:  # the scenario's own plant, compiled or on the tick path
            plant = copy.copy(self.built.plant)
            plant.compiled = path == "compiled"
            return plant
        return ca.MuJoCoPlant(compiled=path == "compiled")

    def _options(self, cycles: int) -> ca.RunOptions:
        if self.built is not None:
            return self.built.options.replace(cycles=cycles)
        return ca.RunOptions(cycles=cycles, initial_offset=np.full(self.robot.nv, 0.02))

    def _controller(self):
        if self.built is not None:
            return self.built.controller
        return ca.CyclicController(ca.Cycle(self.points, [1.0, 1.0, 1.0]), law="internal-state")

    def _run(self, cycles: int):
        dist = None if self.built is None else self.built.disturbance
        return prepare_run(self.robot, self._controller(), self._options(cycles), disturbance=dist)

    def cost(self, path: str, cycles: int) -> tuple[float, int, str]:
        """Thread CPU time [s] and steps of one run on ``path``, and the run's meta["step"]."""
        dist = None if self.built is None else self.built.disturbance
        ctrl, opts, plant = self._controller(), self._options(cycles), self.plant(path)
        t0 = time.thread_time()
        res = ca.simulate(self.robot, ctrl, opts, plant=plant, disturbance=dist)
        return time.thread_time() - t0, res.steps, str(res.meta.get("step"))

    def floor_us(self, kernel) -> float:
        """The C loop of mj_step [µs per step] on the plant's MjModel, from the run's start under its holding torque."""
        run = self._run(1)
        opts, n = run.options, self.robot.nv
        if self.built is None:
            engine = ca.MuJoCoPlant().engine(self.robot, damping=np.full(n, 1.0 / opts.eps), dt=opts.dt)
            q0 = run.q0
            hold = engine.holding_torque(q0)
        else:
            contact = self.built.plant.contact_for(run)
            engine = ca.MuJoCoPlant().engine(
                self.robot, damping=np.full(n, 1.0 / opts.eps), dt=opts.dt, contact=contact
            )
            surface = contact.surface(self.robot)
            q0 = project(surface, run.q0, field="q0")
            hold = engine.holding_torque(q0) - surface.jacobian(q0).T @ run.initial_force
        engine.reset(q0, np.zeros(n))
        engine.data.qfrc_applied[engine.vi] = hold
        kernel.steps(engine.model, engine.data, 1000)  # onto the contact, when there is one
        t0 = time.thread_time()
        kernel.steps(engine.model, engine.data, FLOOR_STEPS)
        return 1e6 * (time.thread_time() - t0) / FLOOR_STEPS


def _cell(values) -> str:
    a = np.asarray(values, float)
    if np.isnan(a).all():
        return "—"
    return f"{np.median(a):.2f} ({a.min():.2f}–{a.max():.2f})"


def _ratio(values) -> str:
    a = np.asarray(values, float)
    if np.isnan(a).all():
        return "—"
    return f"{np.median(a):.2f}× ({a.min():.2f}–{a.max():.2f})"


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--cycles", type=int, default=2, help="cycles the longer run adds to the 1-cycle run")
    p.add_argument("--out", type=Path, default=ROOT / "docs" / "generated" / "mujoco_floor.md")
    args = p.parse_args()
    kernel = mujoco_kernel()
    mujoco_hybrid_kernel()  # built here, in the foreground: the wall's compiled path then takes it
    cases = [Case(label) for label in (*ARMS, "wall")]
    steps_seen: dict[tuple[str, str], str] = {}
    for case in cases:  # build and warm every path once (the kernels compile here)
        for path in PATHS:
            steps_seen[case.label, path] = case.cost(path, 1)[2]
    data = {
        c.label: {
            k: []
            for k in (
                *LABELS,
                "tick/compiled",
                "compiled/floor",
                "whole/floor",
                "tick/floor",
                "compiled/pinocchio",
                "tick/pinocchio",
            )
        }
        for c in cases
    }
    load0 = os.getloadavg()
    for _ in range(args.repeats):
        for case in cases:
            row = data[case.label]
            row["floor"].append(case.floor_us(kernel))
            per = {}
            for path in PATHS:
                lo, s_lo, _ = case.cost(path, 1)
                hi, s_hi, _ = case.cost(path, 1 + args.cycles)
                per[path] = 1e6 * (hi - lo) / (s_hi - s_lo)
                row[path].append(per[path])
                if path == "compiled":
                    row["whole"].append(1e6 * hi / s_hi)
            floor = row["floor"][-1]
            row["compiled/floor"].append(per["compiled"] / floor)
            row["whole/floor"].append(row["whole"][-1] / floor)
            row["tick/floor"].append(per["tick"] / floor)
            row["tick/compiled"].append(per["tick"] / per["compiled"])
            row["compiled/pinocchio"].append(per["compiled"] / per["pinocchio"])
            row["tick/pinocchio"].append(per["tick"] / per["pinocchio"])
    load1 = os.getloadavg()
    lines = [
        "# MuJoCo's floor and the paths on it (generated by benchmarks/mujoco_floor.py)",
        "",
        f"Thread CPU time per step [µs], median (range) over {args.repeats} interleaved repeats; the paths'",
        f"cost is marginal (a run of {1 + args.cycles} cycles less a 1-cycle run, over the added steps), the",
        "floor a C loop of `mj_step` on the plant's own MjModel built by the native builder. Ratios within a",
        f"repeat. One BLAS thread. Load average {load0[0]:.1f} at the start, {load1[0]:.1f} at the end.",
        "The compiled path of the free arms runs each interval in one C loop; that of the wall",
        "(wall_two_link_mujoco: constrained, frictionless, the compliant law (10) per tick) runs the",
        "usual ticks of each interval in the constrained kernel (law, checks, force reading and mj_step",
        "in C), the ticks that end an interval through the HybridServo. The tick path runs every tick",
        "through the servo.",
        "",
        "| arm | " + " | ".join(LABELS.values()) + " |",
        "|---|" + "---|" * len(LABELS),
    ]
    for case in cases:
        row = data[case.label]
        lines.append(f"| {case.label} | " + " | ".join(_cell(row[k]) for k in LABELS) + " |")
    ratios = ("compiled/floor", "whole/floor", "tick/floor", "tick/compiled", "compiled/pinocchio", "tick/pinocchio")
    lines += ["", "| arm | " + " | ".join(ratios) + " |", "|---|" + "---|" * len(ratios)]
    for case in cases:
        row = data[case.label]
        lines.append(f"| {case.label} | " + " | ".join(_ratio(row[k]) for k in ratios) + " |")
    lines += [
        "",
        '`meta["step"]` of each path: '
        + "; ".join(f"{label} {path}: {step}" for (label, path), step in steps_seen.items()),
    ]
    atomic_write_bytes(args.out, ("\n".join(lines) + "\n").encode())
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Cost per step of the constrained (hybrid) simulation against a bare Python loop of pin.aba.

Both run on the same model in the same process, interleaved, for the same number of steps;
each is repeated and the median is reported. The table goes to benchmarks/results/hybrid.md.

    python benchmarks/bench_hybrid.py [--repeats 5] [--cycles 2]
"""

import argparse
import platform
import statistics
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

import cyclic_arm as ca
from cyclic_arm.constraint import FramePlane

parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
parser.add_argument("--repeats", type=int, default=5)
parser.add_argument("--cycles", type=int, default=2)
parser.add_argument("--out", default=str(Path(__file__).resolve().parent / "results" / "hybrid.md"))
args = parser.parse_args()


def cases():
    two = ca.load_robot("two_link_paper")
    wall = FramePlane(two, "tip", [-1.0, 0.0, 0.0], -0.6)
    pts = [[-0.983, 1.885], [-0.106, 1.231], [-0.558, 1.612]]
    yield "two_link_paper / wall", two, wall, pts, np.array([0.05, -0.05])
    panda = ca.load_robot("panda", locked_joints=["panda_finger_joint1", "panda_finger_joint2"])
    table = FramePlane(panda, "panda_hand_tcp", [0.0, 0.0, 1.0], 0.45)
    pts = [[0.3, -0.685, 0.0, -2.256, 0.0, 1.571, 0.785], [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785],
           [-0.3, -0.685, 0.1, -2.356, 0.0, 1.671, 0.785]]
    yield "panda / table", panda, table, pts, np.r_[0.02, np.zeros(6)]


def bare_aba(robot, steps):
    model, data = robot.model, robot.model.createData()
    q, v, tau = robot.neutral(), np.zeros(robot.nv), np.zeros(robot.nv)
    dt = 1e-3
    t0 = time.perf_counter()
    for _ in range(steps):
        a = pin.aba(model, data, q, v, tau)
        v = v + dt * a
        q = q + dt * v
    return (time.perf_counter() - t0) / steps * 1e6


rows = []
for label, robot, con, pts, off in cases():
    ctrl = ca.HybridCycleController(con, pts, [5.0, 10.0, 5.0], [1.0, 1.0, 1.0])
    hyb, bare = [], []
    for _ in range(args.repeats):
        res = ca.simulate_hybrid(robot, ctrl, cycles=args.cycles, initial_offset=off)
        hyb.append(res.wall_time_s / res.steps * 1e6)
        bare.append(bare_aba(robot, res.steps))
    h, b = statistics.median(hyb), statistics.median(bare)
    rows.append((label, robot.nv, res.steps, h, b, h / b))
    print(f"{label}: hybrid {h:.1f} µs/step, bare aba loop {b:.2f} µs/step, ratio {h / b:.1f}")

lines = [
    "# Hybrid (constrained) simulation: cost per step",
    "",
    f"`python benchmarks/bench_hybrid.py --repeats {args.repeats} --cycles {args.cycles}`; medians over "
    f"{args.repeats} repeats, both loops interleaved in one process; {platform.processor() or platform.machine()}, "
    f"Python {platform.python_version()}, Pinocchio {pin.__version__}. The machine is shared, so compare the "
    "ratio, not the absolute numbers.",
    "",
    "A hybrid step: one `computeAllTerms` (B with the I block of dt·D as armature, c, and the kinematics the "
    "drift is read from), two frame-Jacobian passes (v(q) and ∂v/∂q before the step and for the post-step "
    "projection), law (10) in the dependent rows, one (n+m)×(n+m) LAPACK solve of the force loop with the "
    "constrained dynamics; the torque is evaluated per interval. Target (issue 6): ratio ≤ 8. "
    "The bare loop: `pin.aba` + semi-implicit Euler, zero torque.",
    "",
    "| case | n | steps | hybrid [µs/step] | bare `pin.aba` loop [µs/step] | ratio |",
    "|---|---|---|---|---|---|",
]
lines += [f"| {c} | {n} | {s} | {h:.1f} | {b:.2f} | {r:.1f} |" for c, n, s, h, b, r in rows]
Path(args.out).parent.mkdir(parents=True, exist_ok=True)
Path(args.out).write_text("\n".join(lines) + "\n")
print(f"wrote {args.out}")

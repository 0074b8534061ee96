"""Cost per step of the constrained (hybrid) simulation against a bare Python loop of pin.aba.

For each case it measures, interleaved repeat by repeat in one process:

* ``simulate`` of a constrained controller on our plant, with the step it picks by default ("auto": the native step, the
  shared-surface loop compiled, when the controller's surface is the true plane);
* ``RunOptions(step="shared-surface")``: that loop in Python, one ``pin.forwardDynamics``
  per step (where it applies);
* ``RunOptions(step="general")``: the KKT step (``computeAllTerms`` + one LAPACK
  solve) that every other case uses;
* (b) of docs/generated/benchmarks.md: a bare Python loop of one ``pin.aba`` call per step on the same
  model, the floor for a Pinocchio loop driven from Python.

Medians over the repeats; the table goes to docs/generated/bench_hybrid.md.

    python benchmarks/bench_hybrid.py [--repeats 7] [--cycles 10]
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

import cyclic_arm as ca
from cyclic_arm import PinocchioPlant, RunOptions, native, simulate
from cyclic_arm.constraint import FramePlane

EPS, DT = 1e-3, 1e-3
#: Cycles per timed run: enough that the one-time set-up inside the timed loop (the first
#: interval's feed-forward integrals, about 2.5 ms on the two-link arm) is under 0.1 µs/step.
CYCLES = 10
FORCES = [5.0, 10.0, 5.0]
TWO_LINK_POINTS = [[-0.983, 1.885], [-0.106, 1.231], [-0.558, 1.612]]
PANDA_POINTS = [
    [0.3, -0.685, 0.0, -2.256, 0.0, 1.571, 0.785],
    [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785],
    [-0.3, -0.685, 0.1, -2.356, 0.0, 1.671, 0.785],
]


def hybrid_case(robot: ca.Robot, *, tilt_deg: float = 0.0) -> tuple[ca.HybridCycleController, FramePlane, np.ndarray]:
    """(controller, true surface, initial offset) of the benchmark case for ``robot``.

    The two-link tip on the wall x = 0.6 m (with ``tilt_deg``, the controller's wall is
    tilted, so the general step runs); the panda hand on the table z = 0.45 m.
    """
    if robot.name == "two_link_paper":
        wall = FramePlane(robot, "tip", [-1.0, 0.0, 0.0], -0.6)
        th = np.radians(tilt_deg)
        model = wall if tilt_deg == 0 else FramePlane(robot, "tip", [-np.cos(th), np.sin(th), 0.0], -0.6)
        return ca.HybridCycleController(model, TWO_LINK_POINTS, FORCES, [1.0] * 3), wall, np.array([0.05, -0.05])
    if robot.name == "panda":
        table = FramePlane(robot, "panda_hand_tcp", [0.0, 0.0, 1.0], 0.45)
        return ca.HybridCycleController(table, PANDA_POINTS, FORCES, [1.0] * 3), table, np.r_[0.02, np.zeros(6)]
    raise ValueError(f"no hybrid case for {robot.name!r}")


def hybrid_us(robot: ca.Robot, cycles: int, step: str, *, tilt_deg: float = 0.0) -> tuple[float, ca.Results]:
    """µs per step of one constrained ``simulate`` run of the case, and its results."""
    ctrl, true, off = hybrid_case(robot, tilt_deg=tilt_deg)
    res = simulate(robot, ctrl, RunOptions(cycles=cycles, eps=EPS, dt=DT, initial_offset=off, step=step),
                   plant=PinocchioPlant(constraint=true))
    return res.wall_time_s / res.steps * 1e6, res


def bare_aba_us(robot: ca.Robot, steps: int) -> float:
    """(b): µs per step of a Python loop of one ``pin.aba`` call on the same model."""
    model = robot.simulation_model(DT / EPS)
    data = model.createData()
    q, v, tau = robot.neutral(), np.zeros(robot.nv), np.zeros(robot.nv)
    aba = pin.aba
    t0 = time.perf_counter()
    for _ in range(steps):
        aba(model, data, q, v, tau)
    return (time.perf_counter() - t0) / steps * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--cycles", type=int, default=CYCLES)
    parser.add_argument("--out", default=str(Path(__file__).resolve().parents[1] / "docs/generated/bench_hybrid.md"))
    args = parser.parse_args()

    cases = [
        ("two_link_paper", "wall x = 0.6 m", 0.0),
        ("two_link_paper", "wall, controller's wall tilted 2°", 2.0),
        ("panda", "table z = 0.45 m", 0.0),
    ]
    robots = {
        "two_link_paper": ca.load_robot("two_link_paper"),
        "panda": ca.load_robot("panda", locked_joints=["panda_finger_joint1", "panda_finger_joint2"]),
    }
    native.kernel("steps")  # built (once) before anything is timed
    rows = []
    for name, label, tilt in cases:
        robot = robots[name]
        steps = ("auto", "shared-surface", "general") if tilt == 0 else ("auto", "general")
        times: dict[str, list[float]] = {step: [] for step in (*steps, "bare")}
        for _ in range(args.repeats):
            for step in steps:
                us, res = hybrid_us(robot, args.cycles, step, tilt_deg=tilt)
                times[step].append(us)
                if step == "auto":
                    default, nsteps = res.meta["step"], res.steps
            times["bare"].append(bare_aba_us(robot, nsteps))
        med = {step: statistics.median(x) for step, x in times.items()}
        # medians of the per-repeat ratios of numbers measured back to back
        ratio = {
            step: statistics.median(x / y for x, y in zip(times[step], times["bare"], strict=True)) for step in steps
        }
        rows.append((name, label, robot.nv, nsteps, default, med, ratio))
        print(
            f"{name} / {label}: default {default}; "
            + ", ".join(f"{step} {med[step]:.1f} µs/step ({ratio[step]:.1f}×b)" for step in steps)
            + f", bare aba {med['bare']:.2f}",
            flush=True,
        )

    def cell(table: dict[str, float], step: str, fmt: str) -> str:
        return format(table[step], fmt) if step in table else "n/a"

    lines = [
        "# Hybrid (constrained) simulation: cost per step",
        "",
        f"`python benchmarks/bench_hybrid.py --repeats {args.repeats} --cycles {args.cycles}`; medians over "
        f"{args.repeats} repeats, the loops interleaved repeat by repeat in one process, ratios as medians "
        "of the per-repeat ratios; "
        f"{platform.processor() or platform.machine()}, Python {platform.python_version()}, "
        f"Pinocchio {pin.__version__}. The machine is shared, so compare the ratios, not the absolute numbers.",
        "",
        "When the controller's surface is the true plane, the default step is the *native* one: the "
        "shared-surface step compiled (`cyclic_arm/native/steps.cpp`, one C++ call per interval). Per "
        "step it makes the calls of its Python reference, the *shared-surface* step: two frame-Jacobian passes "
        "(v(q), ∂v/∂q before the step and for the post-step projection), one `computeAllTerms` (B, c and the "
        "kinematics the drift is read from) and one `forwardDynamics` on those terms, the damping's dependent "
        "rows moved to the right-hand side. The *general* step (any other case, e.g. the tilted model) "
        "assembles an (n+m)×(n+m) system in Python and makes one LAPACK solve. (b) is one `pin.aba` call per "
        "step, nothing else. Target: hybrid/(b) ≤ 8.",
        "",
        "| arm | case | n | steps | default step | default [µs/step] | shared-surface (Python) [µs/step] "
        "| general [µs/step] | (b) [µs/step] | default/(b) | shared-surface/(b) | general/(b) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    lines += [
        f"| {n} | {c} | {nv} | {s} | {k} | {m['auto']:.1f} | {cell(m, 'shared-surface', '.1f')} "
        f"| {m['general']:.1f} | {m['bare']:.2f} | {r['auto']:.1f} | {cell(r, 'shared-surface', '.1f')} "
        f"| {r['general']:.1f} |"
        for n, c, nv, s, k, m, r in rows
    ]
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text("\n".join(lines) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()

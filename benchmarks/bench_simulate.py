"""Closed-loop step cost of cyclic_arm.simulate against a bare ABA loop and MuJoCo.

For each arm (two-link, UR5, panda with fingers locked) it measures, in one run:

(a) ``cyclic_arm.simulate``: µs per simulated step of a 50-cycle run;
(b) a bare Python loop of one ``pin.aba`` call per step on the same model;
(c) the same closed loop in MuJoCo's Python bindings: same ε, dt, η(t) and implicit
    damping (Euler integrator, ``dof_damping = 1/ε``, ``qfrc_applied = η/ε``), driven
    by the same cyclic controller;
(d) ``mujoco.rollout`` of the same precomputed applied forces, for reference.

It also reports the wall time over 10, 50 and 200 cycles, the peak memory
(tracemalloc) of runs without recording, and the 40-cycle default run. Medians over
repeats; ratios are taken between numbers measured side by side in this run. The table
goes to docs/generated/benchmarks.md (``--out``) and, with ``--json``, to a JSON file.

    python benchmarks/bench_simulate.py [--repeats 5] [--out docs/generated/benchmarks.md] [--json bench.json]
"""

from __future__ import annotations

import argparse
import json
import platform
import re
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np
import pinocchio as pin
from bench_hybrid import CYCLES as HYBRID_CYCLES
from bench_hybrid import hybrid_us

import cyclic_arm as ca
from cyclic_arm import native
from cyclic_arm.scenario import load_scenario, run_scenario

ARMS = {
    "two_link_paper": dict(points=[[np.pi / 4, -np.pi / 4], [np.pi / 4, 0.0], [0.0, 0.0]], locked=()),
    "ur5": dict(points=[[0.0, -1.2, 1.0, -0.5, 0.3, 0.0], [0.6, -1.0, 0.6, -0.9, 0.0, 0.4],
                        [0.3, -1.5, 1.3, -0.2, -0.3, 0.0]], locked=()),
    "panda": dict(points=[[0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.8], [0.5, 0.0, 0.3, -1.6, 0.2, 1.6, 0.5],
                          [-0.4, -0.5, -0.2, -2.2, -0.3, 2.0, 1.0]],
                  locked=("panda_finger_joint1", "panda_finger_joint2")),
}
EPS, DT = 1e-3, 1e-3
#: Arms with a constrained case in bench_hybrid.py (the two-link wall, the panda table).
HYBRID_ARMS = ("two_link_paper", "panda")


def median_time(fn, repeats: int) -> float:
    """Median wall time of ``fn()`` [s]."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def make(name: str):
    spec = ARMS[name]
    robot = ca.load_robot(name, locked_joints=list(spec["locked"]))
    cycle = ca.Cycle(points=spec["points"], durations=[1.0, 1.0, 1.0])
    return robot, cycle


def bench_simulate(robot, cycle, cycles: int, repeats: int, step: str = "auto") -> tuple[float, ca.Results]:
    out = {}

    def run():
        ctrl = ca.CyclicController(cycle, gain=0.5)
        out["res"] = ca.simulate(robot, ctrl, cycles=cycles, eps=EPS, dt=DT, initial_offset=np.full(robot.nv, 0.02),
                                 step=step)

    wall = median_time(run, repeats)
    return wall, out["res"]


def bench_bare_aba(robot, steps: int, repeats: int) -> float:
    model = robot.simulation_model(DT / EPS)
    data = model.createData()
    q, v, tau = robot.neutral(), np.zeros(robot.nv), np.zeros(robot.nv)
    aba = pin.aba

    def run():
        for _ in range(steps):
            aba(model, data, q, v, tau)

    return median_time(run, repeats) / steps


def mujoco_model(robot):
    """MuJoCo model of the same URDF: absolute mesh paths, locked joints fixed, contacts and limits off."""
    import mujoco

    text = Path(robot.urdf_path).read_text()
    for pkg in robot.package_dirs:
        text = text.replace("package://", str(Path(pkg)) + "/")
    for joint in robot.locked_joints:
        text = re.sub(rf'(<joint[^>]*name="{joint}"[^>]*type=")\w+(")', r"\1fixed\2", text)
        text = re.sub(rf'(<joint[^>]*type=")\w+("[^>]*name="{joint}")', r"\1fixed\2", text)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "arm.urdf"
        path.write_text(text)
        m = mujoco.MjModel.from_xml_path(str(path))
    m.opt.timestep = DT
    m.opt.integrator = mujoco.mjtIntegrator.mjINT_EULER
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT | mujoco.mjtDisableBit.mjDSBL_LIMIT
    m.dof_damping[:] = 1.0 / EPS
    m.dof_armature[:] = 0.0
    return m


def mujoco_consistency(robot, m) -> float:
    """max |qacc_mujoco − aba| at a random state without damping (a check that the models agree)."""
    import mujoco

    d = mujoco.MjData(m)
    rng = np.random.default_rng(0)
    q = rng.uniform(-1, 1, robot.nv)
    v = rng.normal(size=robot.nv)
    tau = rng.normal(size=robot.nv)
    damping = m.dof_damping.copy()
    m.dof_damping[:] = 0.0
    d.qpos[:], d.qvel[:], d.qfrc_applied[:] = q, v, tau
    mujoco.mj_forward(m, d)
    m.dof_damping[:] = damping
    return float(np.max(np.abs(d.qacc - robot.forward_dynamics(q, v, tau))))


def bench_mujoco(robot, cycle, m, cycles: int, repeats: int) -> tuple[float, float, float]:
    """(c) closed loop driven by the cyclic controller, and (d) rollout; µs/step and final error."""
    import mujoco
    from mujoco import rollout

    n = robot.nv
    steps = round(cycle.durations[0] / DT)
    tg = DT * np.arange(1, steps + 1)
    out = {}

    def closed_loop():
        d = mujoco.MjData(m)
        ctrl = ca.CyclicController(cycle, gain=0.5)
        inner = ca.HighGainLoop(EPS, n)
        q0 = cycle.points[-1] + 0.02
        d.qpos[:] = q0
        mujoco.mj_forward(m, d)
        inner.reset(q0, np.zeros(n), robot.nonlinear_effects(q0, np.zeros(n)))
        z = np.concatenate([q0, np.zeros(2 * n)])
        ctrl.reset(z)
        applied = []
        step, frc = mujoco.mj_step, d.qfrc_applied
        for _ in range(cycles):
            for k in range(cycle.r):
                w = ctrl.plan(k, z)
                b = inner.feedforward(ctrl.basis, float(cycle.durations[k]), w, tg)
                applied.append(b)
                for j in range(steps - 1):
                    frc[:] = b[j]
                    step(m, d)
                v_prev = d.qvel.copy()
                frc[:] = b[-1]
                step(m, d)
                # d.qacc is the explicit acceleration; the implicit step's is Δq̇/dt, as in simulate
                z = np.concatenate([d.qpos, d.qvel, (d.qvel - v_prev) / DT])
                ctrl.observe(k, z)
        out["err"] = float(np.max(np.abs(d.qpos - cycle.points[-1])))  # at the end of the last interval
        out["applied"] = np.concatenate(applied)

    wall_c = median_time(closed_loop, repeats)
    total = cycles * cycle.r * steps
    d = mujoco.MjData(m)
    d.qpos[:] = cycle.points[-1] + 0.02
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state0 = np.empty(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, d, state0, spec)
    control = out["applied"][None]
    cspec = mujoco.mjtState.mjSTATE_QFRC_APPLIED

    def roll():
        rollout.rollout(m, mujoco.MjData(m), state0[None], control, control_spec=cspec)

    wall_d = median_time(roll, repeats)
    return wall_c / total, wall_d / total, out["err"]


def bench_scaling(robot, cycle, repeats: int) -> dict[int, dict[str, float]]:
    rows = {}
    for cycles in (10, 50, 200):
        wall, res = bench_simulate(robot, cycle, cycles, max(1, repeats // 2))
        ctrl = ca.CyclicController(cycle, gain=0.5)
        tracemalloc.start()
        ca.simulate(robot, ctrl, cycles=cycles, eps=EPS, dt=DT, initial_offset=np.full(robot.nv, 0.02))
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        rows[cycles] = {"wall_s": wall, "us_per_step": wall / res.steps * 1e6, "peak_kib": peak / 1024}
    return rows


def spread(lo_hi: list[float], digits: int = 2) -> str:
    """"lo–hi" of a ratio over the repeats."""
    return f"{lo_hi[0]:.{digits}f}–{lo_hi[1]:.{digits}f}"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--cycles", type=int, default=50)
    p.add_argument("--out", default="docs/generated/benchmarks.md")
    p.add_argument("--json")
    p.add_argument("--no-mujoco", action="store_true")
    args = p.parse_args()

    results = {}
    lines = []
    native.kernel("steps")  # the hybrid runs' kernel, built (once) before anything is timed
    for name in ARMS:
        robot, cycle = make(name)
        m = None if args.no_mujoco else mujoco_model(robot)
        # (a), (b), (c), (d) interleaved: one repeat of each in turn, so that load on the shared
        # machine hits them alike; medians over the repeats
        walls, pys, bs, cs, ds, hs = [], [], [], [], [], []
        for _ in range(args.repeats):
            wall_a, res = bench_simulate(robot, cycle, args.cycles, 1)
            walls.append(wall_a)
            pys.append(bench_simulate(robot, cycle, args.cycles, 1, step="python")[0] / res.steps)
            bs.append(bench_bare_aba(robot, 20000, 1))
            if m is not None:
                c1, d1, err_c = bench_mujoco(robot, cycle, m, args.cycles, 1)
                cs.append(c1)
                ds.append(d1)
            if name in HYBRID_ARMS:
                us_h, res_h = hybrid_us(robot, HYBRID_CYCLES, "auto")
                hs.append(us_h * 1e-6)
        wall_a = float(np.median(walls))
        a_i = np.array(walls) / res.steps
        a, b = wall_a / res.steps, float(np.median(bs))
        # ratios: medians of the per-repeat ratios of numbers measured back to back (robust to
        # the shared machine's speed drifting between repeats), with their spread
        ab = a_i / np.array(bs)
        pyb = np.array(pys) / np.array(bs)
        row = {"nv": robot.nv, "step": res.meta["step"], "wall_50_cycles_s": wall_a, "a_simulate_us": a * 1e6,
               "b_bare_aba_us": b * 1e6, "a_over_b": float(np.median(ab)),
               "a_over_b_range": [float(ab.min()), float(ab.max())], "python_loop_us": float(np.median(pys)) * 1e6,
               "python_over_b": float(np.median(pyb)), "python_over_b_range": [float(pyb.min()), float(pyb.max())],
               "final_position_error": res.final()["position"]}
        if m is not None:
            c, dd = float(np.median(cs)), float(np.median(ds))
            ac = a_i / np.array(cs)
            pyc = np.array(pys) / np.array(cs)
            row.update({"c_mujoco_us": c * 1e6, "d_rollout_us": dd * 1e6, "a_over_c": float(np.median(ac)),
                        "a_over_c_range": [float(ac.min()), float(ac.max())], "python_over_c": float(np.median(pyc)),
                        "python_over_c_range": [float(pyc.min()), float(pyc.max())],
                        "mujoco_qacc_vs_aba": mujoco_consistency(robot, m), "mujoco_final_error": err_c})
        if hs:
            hb = np.array(hs) / np.array(bs)
            row.update({"hybrid_us": float(np.median(hs)) * 1e6, "hybrid_over_b": float(np.median(hb)),
                        "hybrid_over_b_range": [float(hb.min()), float(hb.max())],
                        "hybrid_step": res_h.meta["hybrid_step"]})
        row["scaling"] = bench_scaling(robot, cycle, args.repeats)
        results[name] = row
        print(name, json.dumps({k: v for k, v in row.items() if k != "scaling"}), flush=True)

    default = load_scenario("two_link_paper")
    wall_default = median_time(lambda: run_scenario(default), args.repeats)
    results["default_40_cycles_wall_s"] = wall_default

    lines.append("# Benchmarks\n")
    lines.append("Generated by `python benchmarks/bench_simulate.py`; medians over "
                 f"{args.repeats} repeats; (a)–(d) interleaved repeat by repeat in one run. Each ratio is the "
                 "median of the per-repeat ratios of numbers measured back to back, with their range over "
                 "the repeats in brackets.\n")
    lines.append(f"Machine: {platform.platform()}, Python {platform.python_version()}, "
                 f"{__import__('os').cpu_count()} CPUs, pinocchio {pin.__version__}"
                 + ("" if args.no_mujoco else f", mujoco {__import__('mujoco').__version__}") + ".\n")
    lines.append(f"ε = {EPS:g}, dt = {DT:g} s, 3-point cycle of 1 s intervals, {args.cycles} cycles.\n")
    lines.append("(a) runs `simulate`'s default step (\"auto\": the compiled loop, column *step*); (a′) is the same "
                 "run with `step=\"python\"`, the Python loop it replaced, timed in the same repeats.\n")
    lines.append("| arm | nv | step | (a) simulate µs/step | (a′) Python loop µs/step | (b) bare aba µs/step "
                 "| (c) MuJoCo loop µs/step | (d) rollout µs/step | a/b | a/c | a′/b | a′/c | 50-cycle wall [s] "
                 "| final error [rad] |")
    lines.append("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for name in ARMS:
        r = results[name]
        c = f"{r['c_mujoco_us']:.2f}" if "c_mujoco_us" in r else "–"
        dd = f"{r['d_rollout_us']:.2f}" if "d_rollout_us" in r else "–"
        ac = f"{r['a_over_c']:.2f} ({spread(r['a_over_c_range'])})" if "a_over_c" in r else "–"
        pc = f"{r['python_over_c']:.2f} ({spread(r['python_over_c_range'])})" if "python_over_c" in r else "–"
        lines.append(f"| {name} | {r['nv']} | {r['step']} | {r['a_simulate_us']:.2f} | {r['python_loop_us']:.2f} "
                     f"| {r['b_bare_aba_us']:.2f} | {c} | {dd} | {r['a_over_b']:.2f} ({spread(r['a_over_b_range'])}) "
                     f"| {ac} | {r['python_over_b']:.2f} ({spread(r['python_over_b_range'])}) | {pc} "
                     f"| {r['wall_50_cycles_s']:.2f} | {r['final_position_error']:.1e} |")
    lines.append("\n## Constrained (hybrid, Section 3) simulation\n")
    lines.append("Two-link tip on the wall x = 0.6 m; panda hand on the table z = 0.45 m; "
                 f"{HYBRID_CYCLES} cycles per repeat, "
                 "interleaved with (a)–(d); the default step (\"auto\": the native one, the shared-surface loop "
                 "compiled). `benchmarks/bench_hybrid.py` also times its Python reference and the general step.\n")
    lines.append("| arm | step | hybrid µs/step | (b) bare aba µs/step | hybrid/b |")
    lines.append("|---|---|---|---|---|")
    for name in ARMS:
        r = results[name]
        if "hybrid_us" in r:
            lines.append(f"| {name} | {r['hybrid_step']} | {r['hybrid_us']:.2f} | {r['b_bare_aba_us']:.2f} "
                         f"| {r['hybrid_over_b']:.1f} "
                         f"({spread(r['hybrid_over_b_range'], 1)}) |")
    lines.append("\n## Scaling with the number of cycles (no trajectory recorded)\n")
    lines.append("| arm | cycles | wall [s] | µs/step | peak traced memory [KiB] |")
    lines.append("|---|---|---|---|---|")
    for name in ARMS:
        for cycles, s in results[name]["scaling"].items():
            lines.append(f"| {name} | {cycles} | {s['wall_s']:.2f} | {s['us_per_step']:.2f} | {s['peak_kib']:.0f} |")
    lines.append(f"\nThe 40-cycle two-link default (`cyclic-arm demo`'s simulation): {wall_default:.2f} s wall.\n")
    lines.append("\n## Targets\n")
    lines.append("| target | measured | met |")
    lines.append("|---|---|---|")

    def target(label: str, values: list[float], limit: float) -> None:
        worst = max(values)
        lines.append(f"| {label} ≤ {limit:g} | {', '.join(f'{v:.2f}' for v in values)} | "
                     f"{'yes' if worst <= limit else f'no (gap {worst / limit:.2f}×)'} |")

    if not args.no_mujoco:
        target("simulate / MuJoCo loop (a/c)", [results[n]["a_over_c"] for n in ARMS], 1.3)
    target("simulate / bare aba (a/b)", [results[n]["a_over_b"] for n in ARMS], 4.0)
    target("hybrid / bare aba", [results[n]["hybrid_over_b"] for n in ARMS if "hybrid_over_b" in results[n]], 8.0)
    target("40-cycle default wall [s]", [wall_default], 1.0)
    for name in ARMS:
        sc = results[name]["scaling"]
        lines.append(f"| linear in cycles, {name}: µs/step at 10/50/200 cycles | "
                     + " / ".join(f"{sc[c]['us_per_step']:.2f}" for c in (10, 50, 200))
                     + f" | memory {sc[10]['peak_kib']:.0f} → {sc[200]['peak_kib']:.0f} KiB |")
    if not args.no_mujoco:
        lines.append("\nModel agreement: max |qacc(MuJoCo) − aba| at a random state = "
                     + ", ".join(f"{n}: {results[n]['mujoco_qacc_vs_aba']:.1e}" for n in ARMS) + ".\n")
    Path(args.out).write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()

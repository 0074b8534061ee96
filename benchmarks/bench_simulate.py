"""Closed-loop step cost of cyclic_arm.simulate against a bare ABA loop and MuJoCo.

For each arm (two-link, UR5, panda with fingers locked) it measures, in one run:

(a) ``cyclic_arm.simulate``: µs per simulated step of a 50-cycle run;
(b) a bare Python loop of one ``pin.aba`` call per step on the same model;
(c) the same closed loop in MuJoCo's Python bindings: same ε, dt, η(t) and implicit
    damping (Euler integrator, ``dof_damping = 1/ε``, ``qfrc_applied = η/ε``), driven
    by the same cyclic controller;
(d) ``mujoco.rollout`` of the same precomputed applied forces, for reference;
(e) the floor of any free step on Pinocchio: a bare C++ loop of ``pinocchio::aba`` and the
    semi-implicit Euler update on the same model (armature raised by dt·D), under a constant
    torque. Its source, benchmarks/aba_floor.cpp, is benchmark-only and built by the package's
    builder (``cyclic_arm.native.build``: the compiler, flags, Pinocchio, Eigen, cache and trust
    rules of the shipped kernel), into its own cache folder;
(k) the native step alone (``NativeFreeStep.run`` on a precomputed grid of 1000 steps), timed
    alternately with (e), so that k/e is what the step loop costs over the floor and a/e what a
    whole ``simulate`` costs over it.

With ``--callgrind`` (needs valgrind) it also counts the instructions per step of (e), (k) and
(a) under ``valgrind --tool=callgrind``, which does not depend on the load of the machine, and
the share of (a)'s instructions spent inside the C++ step loop.

It also reports the wall time over 10, 50 and 200 cycles, the peak memory
(tracemalloc) of runs without recording, and the 40-cycle default run. Medians over
repeats; ratios are taken between numbers measured side by side in this run. The table
goes to docs/generated/benchmarks.md (``--out``) and, with ``--json``, to a JSON file.

    python benchmarks/bench_simulate.py [--repeats 5] [--out docs/generated/benchmarks.md] [--json bench.json]
                                        [--callgrind]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import shutil
import subprocess
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np
import pinocchio as pin
from bench_hybrid import CYCLES as HYBRID_CYCLES
from bench_hybrid import hybrid_us

import cyclic_arm as ca
from cyclic_arm import RunOptions, native, simulate
from cyclic_arm.native.builder import load_module
from cyclic_arm.scenario import load_scenario, run_scenario
from cyclic_arm.sim.steps import FreeProblem, Grid, make_step

ARMS = {
    "two_link_paper": dict(points=[[np.pi / 4, -np.pi / 4], [np.pi / 4, 0.0], [0.0, 0.0]], locked=()),
    "ur5": dict(
        points=[[0.0, -1.2, 1.0, -0.5, 0.3, 0.0], [0.6, -1.0, 0.6, -0.9, 0.0, 0.4], [0.3, -1.5, 1.3, -0.2, -0.3, 0.0]],
        locked=(),
    ),
    "panda": dict(
        points=[
            [0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.8],
            [0.5, 0.0, 0.3, -1.6, 0.2, 1.6, 0.5],
            [-0.4, -0.5, -0.2, -2.2, -0.3, 2.0, 1.0],
        ],
        locked=("panda_finger_joint1", "panda_finger_joint2"),
    ),
}
EPS, DT = 1e-3, 1e-3
#: Arms with a constrained case in bench_hybrid.py (the two-link wall, the panda table).
HYBRID_ARMS = ("two_link_paper", "panda")
#: The floor's C++ source: benchmark-only, built by the package's builder into its own cache folder.
FLOOR_SOURCE = Path(__file__).resolve().with_name("aba_floor.cpp")
#: Steps per call of the floor and of the native step alone: one 1 s interval at dt, as simulate calls it.
CALL_STEPS = 1000
#: Target of the native step against the floor (k/e and a/e).
FLOOR_TARGET = 1.2


def median_time(fn, repeats: int, setup=None) -> float:
    """Median wall time of ``fn()`` [s]; ``setup()``, when given, runs untimed before each call."""
    times = []
    for _ in range(repeats):
        if setup is not None:
            setup()
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def make(name: str):
    spec = ARMS[name]
    robot = ca.load_robot(name, locked_joints=list(spec["locked"]))
    cycle = ca.Cycle(points=spec["points"], durations=[1.0, 1.0, 1.0])
    return robot, cycle


def new_controller(cycle) -> ca.CyclicController:
    return ca.CyclicController(cycle, gain=0.5)


def bench_simulate(robot, cycle, cycles: int, repeats: int, step: str = "auto") -> tuple[float, ca.Results]:
    """Median wall time [s] of a ``cycles``-cycle ``simulate``, and its results.

    The controller (slow model, lifted form) is built before the clock starts: its set-up is
    timed apart (:func:`controller_setup_s`), since on a loaded machine threaded BLAS can make
    it cost more than the whole simulation.
    """
    out = {}

    def setup():
        out["ctrl"] = new_controller(cycle)

    def run():
        out["res"] = simulate(robot, out["ctrl"], RunOptions(cycles=cycles, eps=EPS, dt=DT,
                                                             initial_offset=np.full(robot.nv, 0.02), step=step))

    wall = median_time(run, repeats, setup)
    return wall, out["res"]


def controller_setup_s(cycle) -> float:
    """Wall time of building the benchmark's controller once [s]."""
    t0 = time.perf_counter()
    new_controller(cycle)
    return time.perf_counter() - t0


def controller_setup_one_thread(name: str, repeats: int) -> list[float]:
    """:func:`controller_setup_s` ``repeats`` times in a child process whose BLAS runs one thread [s]."""
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    cmd = [sys.executable, str(Path(__file__).resolve()), "--setup-child", name, str(repeats)]
    done = subprocess.run(cmd, capture_output=True, text=True, env=env, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def bench_bare_aba(robot, steps: int, repeats: int) -> float:
    model = robot.simulation_model(DT / EPS)
    data = model.createData()
    q, v, tau = robot.neutral(), np.zeros(robot.nv), np.zeros(robot.nv)
    aba = pin.aba

    def run():
        for _ in range(steps):
            aba(model, data, q, v, tau)

    return median_time(run, repeats) / steps


def floor_module():
    """The floor kernel of benchmarks/aba_floor.cpp, compiled on first use (about a minute) and cached."""
    return load_module(native.build(FLOOR_SOURCE), "_aba_floor")


class FloorPair:
    """(e) the floor and (k) the native step alone, on the same arm, start state and torque.

    Both start at rest at the cycle's last point under the torque that holds the arm there,
    c(q0, 0); the native step's grid is that torque at every step (its τ = b − D q̇), the
    floor's τ is that torque. Their cost hardly depends on the values: under callgrind the step
    loop runs 2 % more instructions per step on simulate's trajectories than on this grid.
    """

    def __init__(self, robot, cycle, floor) -> None:
        n = self.n = robot.nv
        self.floor = floor
        self.model = robot.simulation_model(DT / EPS)  # armature raised by dt·D, as simulate's
        self.data = self.model.createData()
        self.q0 = np.array(cycle.points[-1], float)
        self.tau = robot.nonlinear_effects(self.q0, np.zeros(n))
        self.x = np.zeros(2 * n)
        problem = FreeProblem(robot.simulation_model(DT / EPS), ca.HighGainLoop(EPS, n), DT)
        self.step = make_step("native", problem)
        self.grid = Grid(0.0, 0, np.tile(self.tau, (CALL_STEPS, 1)))

    def run_floor(self, calls: int) -> None:
        """``calls`` calls of CALL_STEPS floor steps from the start state."""
        x, n = self.x, self.n
        x[:n], x[n:] = self.q0, 0.0
        for _ in range(calls):
            self.floor.run(self.model, self.data, x, self.tau, DT, CALL_STEPS)

    def run_kernel(self, calls: int) -> None:
        """``calls`` calls of the native step on a CALL_STEPS grid from the start state."""
        x, n = self.step.x, self.n
        x[:n], x[n:] = self.q0, 0.0
        for _ in range(calls):
            self.step.run(self.grid)

    def time(self, calls: int = 3, rounds: int = 10) -> tuple[float, float]:
        """(floor, native step) wall time per step [s], alternating ``rounds`` times so that load hits both alike."""
        floor = kernel = 0.0
        for _ in range(rounds):
            t0 = time.perf_counter()
            self.run_floor(calls)
            t1 = time.perf_counter()
            self.run_kernel(calls)
            t2 = time.perf_counter()
            floor, kernel = floor + t1 - t0, kernel + t2 - t1
        steps = rounds * calls * CALL_STEPS
        return floor / steps, kernel / steps


def callgrind_child(mode: str, name: str, size: int) -> None:
    """The workload counted under callgrind: ``size`` calls of (e) or (k), or a ``size``-cycle simulate.

    Only what runs inside the floor module's ``measured`` is counted (``--toggle-collect``).
    """
    floor = floor_module()
    robot, cycle = make(name)
    if mode == "simulate":
        ctrl = new_controller(cycle)
        floor.measured(
            lambda: simulate(robot, ctrl, RunOptions(cycles=size, eps=EPS, dt=DT,
                                                     initial_offset=np.full(robot.nv, 0.02)))
        )
        return
    pair = FloorPair(robot, cycle, floor)
    floor.measured(lambda: pair.run_floor(size) if mode == "floor" else pair.run_kernel(size))


def callgrind_count(mode: str, name: str, size: int, out: Path | None = None) -> int:
    """Instructions executed by :func:`callgrind_child` (valgrind's "Collected" count)."""
    cmd = [
        "valgrind",
        "--tool=callgrind",
        "--collect-atstart=no",
        "--toggle-collect=*measured*",
        f"--callgrind-out-file={out or os.devnull}",
        sys.executable,
        str(Path(__file__).resolve()),
        "--callgrind-child",
        mode,
        name,
        str(size),
    ]
    # a fixed hash seed: the interpreter's work then does not change from one run to the next
    env = {**os.environ, "PYTHONHASHSEED": "0"}
    done = subprocess.run(cmd, capture_output=True, text=True, env=env, check=False)
    found = re.search(r"Collected : (\d+)", done.stderr)
    if done.returncode != 0 or not found:
        raise RuntimeError(f"callgrind run {mode} {name} {size} failed:\n{done.stderr[-2000:]}")
    return int(found.group(1))


def inclusive_count(out: Path, function: str) -> int:
    """Instructions spent inside ``function`` and its callees, from a callgrind output file (0 if absent)."""
    done = subprocess.run(
        ["callgrind_annotate", "--inclusive=yes", str(out)], capture_output=True, text=True, check=True
    )
    part = re.search(rf"^\s*([\d,]+)\s+\([\d.]+%\)\s+.*{re.escape(function)}", done.stdout, re.M)
    return int(part.group(1).replace(",", "")) if part else 0


def instruction_counts(names) -> dict[str, dict[str, float]]:
    """Instructions per step of (e), (k) and (a) per arm, under callgrind.

    (e) and (k) are counted over 10 calls of CALL_STEPS steps (the few Python calls around them
    included). (a) is the difference of a 6- and a 2-cycle simulate over the 12 000 steps
    between them, so that the one-off set-up cancels (it is amortised over 50 cycles in (a)),
    split into the part inside the C++ step loop (``FreeStep::run``) and the rest (the Python
    work of each interval); ``setup`` is the one-off rest of the 2-cycle run.
    """
    counts = {}
    steps_per_cycle = 3 * round(1.0 / DT)
    with tempfile.TemporaryDirectory() as tmp:
        for name in names:
            e = callgrind_count("floor", name, 10) / (10 * CALL_STEPS)
            k = callgrind_count("kernel", name, 10) / (10 * CALL_STEPS)
            total, loop = {}, {}
            for cycles in (2, 6):
                out = Path(tmp) / f"{name}-{cycles}.callgrind"
                total[cycles] = callgrind_count("simulate", name, cycles, out)
                loop[cycles] = inclusive_count(out, "FreeStep::run(")
            steps = 4 * steps_per_cycle
            a = (total[6] - total[2]) / steps
            a_loop = (loop[6] - loop[2]) / steps
            counts[name] = {
                "e_instr": e,
                "k_instr": k,
                "a_instr": a,
                "a_step_loop_instr": a_loop,
                "a_rest_instr": a - a_loop,
                "a_setup_instr": total[2] - 2 * steps_per_cycle * a,
                "k_over_e": k / e,
                "a_over_e": a / e,
            }
            print(name, "instructions per step", json.dumps(counts[name]), flush=True)
    return counts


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

    def setup():
        out["ctrl"] = new_controller(cycle)  # untimed, as in (a)

    def closed_loop():
        d = mujoco.MjData(m)
        ctrl = out["ctrl"]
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

    wall_c = median_time(closed_loop, repeats, setup)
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
        ctrl = new_controller(cycle)
        tracemalloc.start()
        simulate(robot, ctrl, RunOptions(cycles=cycles, eps=EPS, dt=DT, initial_offset=np.full(robot.nv, 0.02)))
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        rows[cycles] = {"wall_s": wall, "us_per_step": wall / res.steps * 1e6, "peak_kib": peak / 1024}
    return rows


def spread(lo_hi: list[float], digits: int = 2) -> str:
    """The range "lo–hi" of a ratio over the repeats."""
    return f"{lo_hi[0]:.{digits}f}–{lo_hi[1]:.{digits}f}"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--cycles", type=int, default=50)
    p.add_argument("--out", default="docs/generated/benchmarks.md")
    p.add_argument("--json")
    p.add_argument("--no-mujoco", action="store_true")
    p.add_argument("--callgrind", action="store_true", help="also count instructions per step (needs valgrind)")
    p.add_argument("--callgrind-child", nargs=3, metavar=("MODE", "ARM", "SIZE"), help=argparse.SUPPRESS)
    p.add_argument("--setup-child", nargs=2, metavar=("ARM", "REPEATS"), help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.setup_child:
        cycle = make(args.setup_child[0])[1]
        print(json.dumps([controller_setup_s(cycle) for _ in range(int(args.setup_child[1]))]))
        return
    if args.callgrind_child:
        mode, name, size = args.callgrind_child
        callgrind_child(mode, name, int(size))
        return

    results = {}
    lines = []
    native.kernel("steps")  # the hybrid runs' kernel, built (once) before anything is timed
    floor = floor_module()  # and the floor's
    load0 = os.getloadavg()
    for name in ARMS:
        robot, cycle = make(name)
        m = None if args.no_mujoco else mujoco_model(robot)
        # (a), (b), (c), (d) interleaved: one repeat of each in turn, so that load on the shared
        # machine hits them alike; medians over the repeats
        pair = FloorPair(robot, cycle, floor)
        pair.time(1, 1)  # warm-up
        walls, pys, bs, cs, ds, hs, es, ks, sets = [], [], [], [], [], [], [], [], []
        for _ in range(args.repeats):
            sets.append(controller_setup_s(cycle))
            wall_a, res = bench_simulate(robot, cycle, args.cycles, 1)
            walls.append(wall_a)
            e1, k1 = pair.time()  # right after (a): a/e is taken between neighbours
            es.append(e1)
            ks.append(k1)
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
        ae = a_i / np.array(es)
        one = controller_setup_one_thread(name, args.repeats)
        ke = np.array(ks) / np.array(es)
        row = {
            "nv": robot.nv,
            "step": res.meta["step"],
            "wall_50_cycles_s": wall_a,
            "a_simulate_us": a * 1e6,
            "b_bare_aba_us": b * 1e6,
            "a_over_b": float(np.median(ab)),
            "a_over_b_range": [float(ab.min()), float(ab.max())],
            "python_loop_us": float(np.median(pys)) * 1e6,
            "python_over_b": float(np.median(pyb)),
            "python_over_b_range": [float(pyb.min()), float(pyb.max())],
            "final_position_error": res.final()["position"],
            "e_floor_us": float(np.median(es)) * 1e6,
            "k_native_step_us": float(np.median(ks)) * 1e6,
            "a_over_e": float(np.median(ae)),
            "a_over_e_range": [float(ae.min()), float(ae.max())],
            "k_over_e": float(np.median(ke)),
            "k_over_e_range": [float(ke.min()), float(ke.max())],
            "b_over_e": float(np.median(np.array(bs) / es)),
            "controller_setup_ms": [float(np.median(sets)) * 1e3, float(min(sets)) * 1e3, float(max(sets)) * 1e3],
            "controller_setup_one_thread_ms": [
                float(np.median(one)) * 1e3,
                float(min(one)) * 1e3,
                float(max(one)) * 1e3,
            ],
        }
        if m is not None:
            c, dd = float(np.median(cs)), float(np.median(ds))
            ac = a_i / np.array(cs)
            pyc = np.array(pys) / np.array(cs)
            row.update(
                {
                    "c_mujoco_us": c * 1e6,
                    "d_rollout_us": dd * 1e6,
                    "a_over_c": float(np.median(ac)),
                    "a_over_c_range": [float(ac.min()), float(ac.max())],
                    "python_over_c": float(np.median(pyc)),
                    "python_over_c_range": [float(pyc.min()), float(pyc.max())],
                    "mujoco_qacc_vs_aba": mujoco_consistency(robot, m),
                    "mujoco_final_error": err_c,
                }
            )
        if hs:
            hb = np.array(hs) / np.array(bs)
            row.update(
                {
                    "hybrid_us": float(np.median(hs)) * 1e6,
                    "hybrid_over_b": float(np.median(hb)),
                    "hybrid_over_b_range": [float(hb.min()), float(hb.max())],
                    "hybrid_step": res_h.meta["step"],
                }
            )
        row["scaling"] = bench_scaling(robot, cycle, args.repeats)
        results[name] = row
        print(name, json.dumps({k: v for k, v in row.items() if k != "scaling"}), flush=True)

    default = load_scenario("two_link_paper")
    wall_default = median_time(lambda: run_scenario(default), args.repeats)
    results["default_40_cycles_wall_s"] = wall_default
    load1 = os.getloadavg()
    instr = None
    if args.callgrind:
        if shutil.which("valgrind") and shutil.which("callgrind_annotate"):
            instr = instruction_counts(ARMS)
            results["instructions"] = instr
        else:
            print("--callgrind: valgrind is not on PATH; no instruction counts", flush=True)

    lines.append("# Benchmarks\n")
    lines.append(
        "Generated by `python benchmarks/bench_simulate.py`; medians over "
        f"{args.repeats} repeats; (a)–(d) interleaved repeat by repeat in one run. Each ratio is the "
        "median of the per-repeat ratios of numbers measured back to back, with their range over "
        "the repeats in brackets.\n"
    )
    lines.append(
        f"Machine: {platform.platform()}, Python {platform.python_version()}, "
        f"{__import__('os').cpu_count()} CPUs, pinocchio {pin.__version__}"
        + ("" if args.no_mujoco else f", mujoco {__import__('mujoco').__version__}")
        + ".\n"
    )
    lines.append(
        f"ε = {EPS:g}, dt = {DT:g} s, 3-point cycle of 1 s intervals, {args.cycles} cycles. "
        f"1-minute load average {load0[0]:.1f} at the start, {load1[0]:.1f} at the end (other jobs share "
        "the machine).\n"
    )
    lines.append(
        '(a) runs `simulate`\'s default step ("auto": the compiled loop, column *step*); (a′) is the same '
        'run with `step="python"`, the Python loop it replaced, timed in the same repeats.\n'
    )
    lines.append(
        "| arm | nv | step | (a) simulate µs/step | (a′) Python loop µs/step | (b) bare aba µs/step "
        "| (c) MuJoCo loop µs/step | (d) rollout µs/step | (e) C++ floor µs/step | a/b | a/c | a/e | a′/b "
        "| a′/c | 50-cycle wall [s] | final error [rad] |"
    )
    lines.append("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for name in ARMS:
        r = results[name]
        c = f"{r['c_mujoco_us']:.2f}" if "c_mujoco_us" in r else "–"
        dd = f"{r['d_rollout_us']:.2f}" if "d_rollout_us" in r else "–"
        ac = f"{r['a_over_c']:.2f} ({spread(r['a_over_c_range'])})" if "a_over_c" in r else "–"
        pc = f"{r['python_over_c']:.2f} ({spread(r['python_over_c_range'])})" if "python_over_c" in r else "–"
        lines.append(
            f"| {name} | {r['nv']} | {r['step']} | {r['a_simulate_us']:.2f} | {r['python_loop_us']:.2f} "
            f"| {r['b_bare_aba_us']:.2f} | {c} | {dd} | {r['e_floor_us']:.2f} "
            f"| {r['a_over_b']:.2f} ({spread(r['a_over_b_range'])}) "
            f"| {ac} | {r['a_over_e']:.2f} ({spread(r['a_over_e_range'])}) "
            f"| {r['python_over_b']:.2f} ({spread(r['python_over_b_range'])}) | {pc} "
            f"| {r['wall_50_cycles_s']:.2f} | {r['final_position_error']:.1e} |"
        )

    def ms(lo_hi: list[float]) -> str:
        return f"{lo_hi[0]:.1f} [{lo_hi[1]:.1f}–{lo_hi[2]:.1f}] ms"

    lines.append(
        "\n(a) and (c) start their clocks after the controller is built (`CyclicController(cycle, gain=0.5)`: "
        "slow model, matrix exponentials, lifted form). Building it took, median [min–max] over the repeats, "
        "in this process (BLAS with its default threads) and in a child process with one BLAS thread "
        "(`OPENBLAS_NUM_THREADS=1`): "
        + "; ".join(
            f"{n} {ms(results[n]['controller_setup_ms'])} and {ms(results[n]['controller_setup_one_thread_ms'])}"
            for n in ARMS
        )
        + ". When other jobs load the 2 CPUs, OpenBLAS's threads wait for each other on these small matrices.\n"
    )
    lines.append("\n## The C++ floor (e): the native step against a bare loop of `pinocchio::aba`\n")
    lines.append(
        "(e) is a bare C++ loop of `pinocchio::aba` and the semi-implicit Euler update (q̇ += dt q̈, q += dt q̇) "
        "under a constant torque, on the model `simulate` integrates (armature raised by dt·D), compiled from "
        "`benchmarks/aba_floor.cpp` by the package's builder with the flags, Pinocchio and Eigen of the shipped "
        "kernel. (k) is the native step alone (`NativeFreeStep.run`, 1000 steps per call on a precomputed grid), "
        "timed alternately with (e) in ten rounds per repeat; (a) is the whole `simulate` of the table above, "
        "timed just before. Per step the native step does what the floor does plus: it reads the feed-forward "
        "row b_j and forms τ = b_j − D q̇ (the inner loop's damping, realised implicitly through the armature "
        "at no extra cost in `aba`), and it copies [q; q̇] into the interval's rows; per 1000-step interval "
        "its Python wrapper allocates the rows' companions (held torque, q̈). `simulate` adds, per interval, "
        "the feed-forward b(t) on the interval's grid (`HighGainLoop.feedforward`), the controller's "
        "`plan` and `observe`, and the interval's bookkeeping (torque along the grid, extremes for the limit "
        "checks, finiteness), and per run its set-up and the `Results`.\n"
    )
    lines.append(
        f"| arm | (e) floor µs/step | (k) native step µs/step | (a) simulate µs/step | (b) Python aba µs/step "
        f"| k/e (target ≤ {FLOOR_TARGET:g}) | a/e (target ≤ {FLOOR_TARGET:g}) | b/e |"
    )
    lines.append("|---|---|---|---|---|---|---|---|")
    for name in ARMS:
        r = results[name]
        lines.append(
            f"| {name} | {r['e_floor_us']:.3f} | {r['k_native_step_us']:.3f} | {r['a_simulate_us']:.3f} "
            f"| {r['b_bare_aba_us']:.3f} | {r['k_over_e']:.2f} ({spread(r['k_over_e_range'])}) "
            f"| {r['a_over_e']:.2f} ({spread(r['a_over_e_range'])}) | {r['b_over_e']:.2f} |"
        )
    if instr:
        lines.append(
            "\nInstructions per step under `valgrind --tool=callgrind` (independent of the machine's load). (a) is "
            "the difference of a 6- and a 2-cycle run over the 12 000 steps between them, so that the one-off "
            "set-up cancels, split into the instructions inside the C++ step loop (`FreeStep::run`) and the rest, "
            "the Python work of each 1000-step interval spread over its steps; *set-up* is the one-off rest "
            "(controller reset, model copy, step, results) of a run, which 50 cycles amortise. The Python work "
            "runs fewer instructions per clock cycle than the step loop and misses the caches more, so its share "
            "of the wall time is larger than its share of the instructions.\n"
        )
        lines.append(
            "| arm | (e) floor | (k) native step | (a) simulate | of (a): step loop | of (a): per-interval Python "
            "| k/e | a/e | set-up [10⁶ instr] |"
        )
        lines.append("|---|---|---|---|---|---|---|---|---|")
        for name in ARMS:
            c = instr[name]
            lines.append(
                f"| {name} | {c['e_instr']:.0f} | {c['k_instr']:.0f} | {c['a_instr']:.0f} "
                f"| {c['a_step_loop_instr']:.0f} | {c['a_rest_instr']:.0f} "
                f"| {c['k_over_e']:.3f} | {c['a_over_e']:.3f} | {c['a_setup_instr'] / 1e6:.1f} |"
            )
    else:
        lines.append("\n(Run with `--callgrind` for the instruction counts per step.)")
    lines.append("\n## Constrained (hybrid, Section 3) simulation\n")
    lines.append(
        "Two-link tip on the wall x = 0.6 m; panda hand on the table z = 0.45 m; "
        f"{HYBRID_CYCLES} cycles per repeat, "
        'interleaved with (a)–(d); the default step ("auto": the native one, the shared-surface loop '
        "compiled). `benchmarks/bench_hybrid.py` also times its Python reference and the general step.\n"
    )
    lines.append("| arm | step | hybrid µs/step | (b) bare aba µs/step | hybrid/b |")
    lines.append("|---|---|---|---|---|")
    for name in ARMS:
        r = results[name]
        if "hybrid_us" in r:
            lines.append(
                f"| {name} | {r['hybrid_step']} | {r['hybrid_us']:.2f} | {r['b_bare_aba_us']:.2f} "
                f"| {r['hybrid_over_b']:.1f} "
                f"({spread(r['hybrid_over_b_range'], 1)}) |"
            )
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
        lines.append(
            f"| {label} ≤ {limit:g} | {', '.join(f'{v:.2f}' for v in values)} | "
            f"{'yes' if worst <= limit else f'no (gap {worst / limit:.2f}×)'} |"
        )

    if not args.no_mujoco:
        target("simulate / MuJoCo loop (a/c)", [results[n]["a_over_c"] for n in ARMS], 1.3)
    target("simulate / bare aba (a/b)", [results[n]["a_over_b"] for n in ARMS], 4.0)
    target("native step / C++ floor (k/e)", [results[n]["k_over_e"] for n in ARMS], FLOOR_TARGET)
    target("simulate / C++ floor (a/e)", [results[n]["a_over_e"] for n in ARMS], FLOOR_TARGET)
    if instr:
        target("native step / C++ floor, instructions", [instr[n]["k_over_e"] for n in ARMS], FLOOR_TARGET)
        target("simulate / C++ floor, instructions", [instr[n]["a_over_e"] for n in ARMS], FLOOR_TARGET)
    target("hybrid / bare aba", [results[n]["hybrid_over_b"] for n in ARMS if "hybrid_over_b" in results[n]], 8.0)
    target("40-cycle default wall [s]", [wall_default], 1.0)
    for name in ARMS:
        sc = results[name]["scaling"]
        lines.append(
            f"| linear in cycles, {name}: µs/step at 10/50/200 cycles | "
            + " / ".join(f"{sc[c]['us_per_step']:.2f}" for c in (10, 50, 200))
            + f" | memory {sc[10]['peak_kib']:.0f} → {sc[200]['peak_kib']:.0f} KiB |"
        )
    if not args.no_mujoco:
        lines.append(
            "\nModel agreement: max |qacc(MuJoCo) − aba| at a random state = "
            + ", ".join(f"{n}: {results[n]['mujoco_qacc_vs_aba']:.1e}" for n in ARMS)
            + ".\n"
        )
    Path(args.out).write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()

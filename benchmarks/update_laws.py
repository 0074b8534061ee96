"""Benchmark the update laws: cycles to 1e-6 rad, largest ε, disturbance and noise.

Writes a Markdown table file (default docs/generated/laws.md) and the raw numbers as JSON next
to it. Every number is measured by simulation here; nothing is copied from elsewhere.

    PYTHONPATH=. python benchmarks/update_laws.py            # about 4 to 5 minutes on one core
    PYTHONPATH=. python benchmarks/update_laws.py --quick    # fewer ε values, shorter runs
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

import cyclic_arm as ca
from cyclic_arm import RunOptions, simulate
from cyclic_arm.control import corrected_maps
from cyclic_arm.inner import EncoderMeasurement, HighGainLoop

TOL = 1e-6  # rad
RESOLUTION = np.pi / 10000  # rad, the encoder of Section 4

#: label -> (law name, design options of eps-corrected)
LAWS = {
    "paper": ("paper", None),
    "lifted-lqr": ("lifted-lqr", None),
    "internal-state": ("internal-state", None),
    "eps-corrected": ("eps-corrected", {"scale": 1.0}),
    "eps-corrected, scale 0.5": ("eps-corrected", {"scale": 0.5}),
    "eps-corrected, Padé": ("eps-corrected", {"form": "pade"}),
}
NEEDS_MODEL = {"paper": "no", "lifted-lqr": "no", "internal-state": "no",
               "eps-corrected": "yes (RNEA)", "eps-corrected, scale 0.5": "yes (RNEA)",
               "eps-corrected, Padé": "yes (RNEA)"}

ROBOTS = {
    "two-link": dict(
        name="two_link_paper", locked=(),
        points=[[np.pi / 4, -np.pi / 4], [np.pi / 4, 0.0], [0.0, 0.0]],
        offset=[0.05, -0.05], disturbance=dict(amplitude=[0.5, 0.3], offset=[0.0, 0.2]),
    ),
    "UR5": dict(
        name="ur5", locked=(),
        points=[[0, -1.2, 1, -0.5, 0.3, 0], [0.6, -1, 0.6, -0.9, 0, 0.4], [0.3, -1.5, 1.3, -0.2, -0.3, 0]],
        offset=[0.02] * 6, disturbance=None,
    ),
    "panda": dict(
        name="panda", locked=("panda_finger_joint1", "panda_finger_joint2"),
        points=[[0, -0.5, 0, -2.0, 0, 1.6, 0.8], [0.5, -0.2, 0.3, -1.6, 0.2, 1.8, 0.5],
                [-0.3, -0.7, -0.2, -2.3, -0.2, 1.4, 1.0]],
        offset=[0.02] * 7, disturbance=None,
    ),
}

_robots: dict[str, ca.Robot] = {}


def robot_of(key: str) -> ca.Robot:
    spec = ROBOTS[key]
    if key not in _robots:
        _robots[key] = ca.load_robot(spec["name"], locked_joints=spec["locked"])
    return _robots[key]


def run(key: str, label: str, eps: float, cycles: int, *, disturbance="default", inner=None, record=False):
    spec = ROBOTS[key]
    robot = robot_of(key)
    cycle = ca.Cycle(points=spec["points"], durations=[1.0, 1.0, 1.0])
    law, design = LAWS[label]
    opts = corrected_maps(robot, cycle, eps, **design) if design is not None else None
    ctrl = ca.CyclicController(cycle, law=law, law_options=opts)
    dspec = spec["disturbance"] if disturbance == "default" else disturbance
    dist = ca.PeriodicTorque.build(robot.nv, **dspec) if dspec else None
    return simulate(robot, ctrl, RunOptions(cycles=cycles, eps=eps, dt=1e-3, initial_offset=np.array(spec["offset"]),
                                            record=record, record_every=1000), disturbance=dist, inner=inner)


def converged(res: ca.Results) -> bool:
    return (not res.diverged) and res.final()["position"] < TOL


def fmt(x: float | None, spec: str = ".1e") -> str:
    return "—" if x is None or not np.isfinite(x) else format(x, spec)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="docs/generated/laws.md", help="Markdown output; JSON is written next to it")
    ap.add_argument("--quick", action="store_true", help="fewer ε values and cycles")
    ap.add_argument("--render-only", action="store_true", help="rewrite the Markdown from the existing JSON")
    args = ap.parse_args()
    cycles = 25 if args.quick else 40
    eps_two = [1e-3, 3e-3, 1e-2, 3e-2, 5e-2]
    if not args.quick:
        eps_two = [1e-3, 2e-3, 3e-3, 5e-3, 1e-2, 2e-2, 3e-2, 5e-2, 7e-2, 1e-1]
    eps_arm = [1e-3, 3e-3, 1e-2] if args.quick else [1e-3, 2e-3, 3e-3, 5e-3, 1e-2, 2e-2]
    path = Path(args.out)
    if args.render_only:
        out = json.loads(path.with_suffix(".json").read_text())
        path.write_text(render(out, out["eps_two"], out["eps_arm"]))
        print(f"wrote {path}")
        return
    t0 = time.perf_counter()
    out: dict = {"tol_rad": TOL, "cycles": cycles, "dt_s": 1e-3, "basis": "poly3", "laws": {}}

    for label in LAWS:
        rec: dict = {"needs_model": NEEDS_MODEL[label]}
        # 1. cycles to 1e-6 rad at ε = 1e-3
        for key in ROBOTS:
            res = run(key, label, 1e-3, cycles)
            rec[f"cycles_to_tol/{key}"] = res.cycles_to(TOL)
            rec[f"final/{key}"] = res.final()["position"]
            rec[f"diverged/{key}"] = res.diverged
        # 2. largest converging ε (final error < TOL after `cycles` cycles, not diverged)
        for key, grid in (("two-link", eps_two), ("UR5", eps_arm)):
            ok = []
            for eps in grid:
                res = run(key, label, eps, cycles)
                ok.append(converged(res))
                rec[f"eps_scan/{key}/{eps:g}"] = {"converged": converged(res), "cycles_to_tol": res.cycles_to(TOL),
                                                  "final": res.final()["position"], "diverged": res.diverged}
            passing = [e for e, good in zip(grid, ok, strict=True) if good]
            rec[f"largest_eps/{key}"] = max(passing) if passing else None
            failing = [e for e, good in zip(grid, ok, strict=True) if not good and e > (max(passing) if passing else 0)]
            rec[f"first_failing_eps/{key}"] = min(failing) if failing else None
        # 3. disturbance rejection on the two-link arm at ε = 1e-3
        for name, dspec in (("none", None), ("core", "default"),
                            ("x4 + phase", dict(amplitude=[2.0, 1.2], offset=[0.5, 0.8], phase=[1.0, -0.5]))):
            res = run("two-link", label, 1e-3, cycles, disturbance=dspec)
            rec[f"disturbance/{name}"] = {"final": res.final()["position"], "cycles_to_tol": res.cycles_to(TOL),
                                          "diverged": res.diverged}
        # 4. encoder quantisation π/10000 rad; z estimated by a degree-6 fit over 0.5 s
        inner = EncoderMeasurement(HighGainLoop(1e-3, 2), ca.Encoder(resolution=RESOLUTION), dt=1e-3,
                                   window=0.5, degree=6)
        res = run("two-link", label, 1e-3, cycles, inner=inner, record=True)
        q_end = res.trajectory.q.reshape(res.cycles, 3, 2)
        true_err = np.abs(q_end - np.array(ROBOTS["two-link"]["points"])[None]).max(axis=(1, 2))
        tail = true_err[-10:] if res.cycles >= 10 else true_err
        rec["noise"] = {"diverged": res.diverged, "cycles": res.cycles, "true_max_last10": float(tail.max()),
                        "true_median_last10": float(np.median(tail)), "measured_final": res.final()["position"]}
        out["laws"][label] = rec
        print(f"{label}: done ({time.perf_counter() - t0:.0f} s)", flush=True)

    out["wall_time_s"] = time.perf_counter() - t0
    out["eps_two"], out["eps_arm"] = eps_two, eps_arm
    path.parent.mkdir(parents=True, exist_ok=True)
    path.with_suffix(".json").write_text(json.dumps(out, indent=1, default=lambda x: None if x is None else float(x)))
    path.write_text(render(out, eps_two, eps_arm))
    print(f"wrote {path} and {path.with_suffix('.json')} in {out['wall_time_s']:.0f} s")


def render(out: dict, eps_two: list[float], eps_arm: list[float]) -> str:
    laws = out["laws"]
    c = out["cycles"]
    lines = [
        "# Update laws: measured convergence",
        "",
        f"Generated by `benchmarks/update_laws.py`. Cycle of 3 points, δ = 1 s each, poly3 basis, dt = 1e-3 s, "
        f"{c} cycles. Two-link: the core scenario (T-periodic disturbance amplitude [0.5, 0.3] N m, offset "
        "[0, 0.2] N m, start 0.05 rad off). UR5 and panda: gravity on, start 0.02 rad off per joint. "
        "\"Cycles to 1e-6\" is the first cycle after which the max position error over the points stays "
        "below 1e-6 rad; — means never within the run.",
        "",
        "## Cycles to 1e-6 rad at ε = 1e-3",
        "",
        "| law | needs the robot model | two-link | UR5 | panda | final error two-link / UR5 / panda [rad] |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for label, r in laws.items():
        lines.append(
            f"| {label} | {r['needs_model']} | "
            + " | ".join(fmt(r[f"cycles_to_tol/{k}"], "d") for k in ROBOTS)
            + " | " + " / ".join(fmt(r[f"final/{k}"]) for k in ROBOTS) + " |"
        )
    lines += ["", "## Largest ε that converges", "",
              f"Converges = not diverged and max position error < 1e-6 rad after {c} cycles. "
              f"Grid two-link: {', '.join(f'{e:g}' for e in eps_two)}; UR5: {', '.join(f'{e:g}' for e in eps_arm)}.",
              "", "| law | two-link: largest ε | first failing ε above it | cycles to 1e-6 at ε = 1e-2 "
              "| UR5: largest ε | first failing ε above it |", "| --- | --- | --- | --- | --- | --- |"]
    for label, r in laws.items():
        at = r.get("eps_scan/two-link/0.01", {})
        lines.append(
            f"| {label} | {fmt(r['largest_eps/two-link'], 'g')} | {fmt(r['first_failing_eps/two-link'], 'g')} | "
            f"{fmt(at.get('cycles_to_tol'), 'd')} | {fmt(r['largest_eps/UR5'], 'g')} | "
            f"{fmt(r['first_failing_eps/UR5'], 'g')} |"
        )
    lines += ["", "Two-link, cycles to 1e-6 rad per ε (✗ = diverged; — (x) = not below 1e-6 in the run, final x):", "",
              "| law | " + " | ".join(f"{e:g}" for e in eps_two) + " |", "| --- |" + " --- |" * len(eps_two)]
    for label, r in laws.items():
        cells = []
        for e in eps_two:
            s = r[f"eps_scan/two-link/{e:g}"]
            if s["diverged"]:
                cells.append("✗")
            elif s["cycles_to_tol"] is None:
                cells.append(f"— ({fmt(s['final'])})")
            else:
                cells.append(fmt(s["cycles_to_tol"], "d"))
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    lines += ["", "## T-periodic disturbance rejection (two-link, ε = 1e-3)", "",
              f"Max position error after {c} cycles [rad], and cycles to 1e-6 rad.", "",
              "| law | no disturbance | core disturbance | ×4 amplitude, offset [0.5, 0.8] N m, phase [1, −0.5] |",
              "| --- | --- | --- | --- |"]
    for label, r in laws.items():
        cells = [f"{fmt(r[f'disturbance/{n}']['final'])} ({fmt(r[f'disturbance/{n}']['cycles_to_tol'], 'd')})"
                 + (" ✗" if r[f"disturbance/{n}"]["diverged"] else "") for n in ("none", "core", "x4 + phase")]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    lines += ["", "## Encoder quantisation π/10000 rad (two-link, ε = 1e-3, core disturbance)", "",
              "The slow state is estimated from the quantised positions (encoder read every step, z from a "
              "degree-6 least-squares fit over the last 0.5 s: `cyclic_arm.inner.EncoderMeasurement`). "
              "True errors are the robot's position at the interval ends (not the estimate). "
              f"The resolution is {RESOLUTION:.2e} rad.", "",
              "| law | diverged | true max error, last 10 cycles [rad] | true median, last 10 [rad] |",
              "| --- | --- | --- | --- |"]
    for label, r in laws.items():
        nz = r["noise"]
        lines.append(f"| {label} | {'yes' if nz['diverged'] else 'no'} | {fmt(nz['true_max_last10'])} | "
                     f"{fmt(nz['true_median_last10'])} |")
    lines.append("")
    return "\n".join(lines)


if __name__ == "__main__":
    main()

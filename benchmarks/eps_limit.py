"""Predicted against measured largest ε, per arm and law.

The prediction is :func:`cyclic_arm.control.epsilon_limit.epsilon_limit`: the spectral radius
of the law's cycle on the plant to first order in ε, bisected for ρ = 1 (no simulation). The
measurement simulates 40 cycles at each ε of a grid and calls a run converged when it did not
diverge and its final position error is below 1e-6 rad; the measured limit is the largest grid
ε below the first failure, refined by bisection in log ε between it and that failure (to a
factor 1.1). Writes a Markdown table (default docs/generated/eps_limit.md) and the raw numbers
as JSON next to it.

    PYTHONPATH=. python benchmarks/eps_limit.py            # a few minutes on one core
    PYTHONPATH=. python benchmarks/eps_limit.py --quick    # two-link and UR10 only
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from cyclic_arm import RunOptions, simulate
from cyclic_arm.control.cyclic import CyclicController
from cyclic_arm.control.epsilon_limit import epsilon_limit, first_order_plant
from cyclic_arm.cycle import Cycle
from cyclic_arm.disturbance import PeriodicTorque
from cyclic_arm.robot import load_robot

TOL = 1e-6  # rad
CYCLES = 40
DT = 1e-3  # s
GRID = (1e-4, 2e-4, 5e-4, 1e-3, 2e-3, 5e-3, 1e-2, 2e-2, 5e-2)  # the brief's grid, extended past 1e-2
LAWS = ("paper", "internal-state")

#: the 12-DOF chain: alternating z/y axes, 0.15 m links of 1.5 kg down to 0.4 kg
CHAIN_LINKS = 12


def chain_urdf(n: int = CHAIN_LINKS) -> str:
    """URDF text of an n-revolute serial chain (axes alternating z and y, masses decreasing)."""
    links, joints = ['<link name="base"><inertial><mass value="5"/><inertia ixx="0.1" iyy="0.1" izz="0.1" '
                     'ixy="0" ixz="0" iyz="0"/></inertial></link>'], []
    for i in range(n):
        m = 1.5 - 1.1 * i / max(n - 1, 1)
        inertia = m * 0.15**2 / 12 + 1e-3
        links.append(f'<link name="l{i}"><inertial><origin xyz="0 0 0.075"/><mass value="{m:.4f}"/>'
                     f'<inertia ixx="{inertia:.6f}" iyy="{inertia:.6f}" izz="{1e-3:.6f}" ixy="0" ixz="0" iyz="0"/>'
                     '</inertial></link>')
        parent = "base" if i == 0 else f"l{i - 1}"
        axis = "0 0 1" if i % 2 == 0 else "0 1 0"
        z = 0.1 if i == 0 else 0.15
        joints.append(f'<joint name="j{i}" type="revolute"><parent link="{parent}"/><child link="l{i}"/>'
                      f'<origin xyz="0 0 {z}"/><axis xyz="{axis}"/>'
                      '<limit lower="-3.0" upper="3.0" effort="200" velocity="10"/></joint>')
    return '<?xml version="1.0"?>\n<robot name="chain12">' + "".join(links + joints) + "</robot>\n"


def arms(tmp: Path) -> dict[str, dict]:
    """Arm label -> robot source, locked joints, points [rad], disturbance and start offset [rad]."""
    chain = tmp / "chain12.urdf"
    chain.write_text(chain_urdf())
    ur_home = np.zeros(6)
    ur_pts = [ur_home + np.array(d) for d in ([0.15, -0.2, 0.2, -0.1, 0.1, 0.0],
                                              [-0.1, 0.1, -0.15, 0.2, -0.2, 0.15], [0.0] * 6)]
    chain_pts = [[0.3 * np.sin(0.7 * i + k) for i in range(CHAIN_LINKS)] for k in range(3)]
    return {
        "two-link": dict(source="two_link_paper", locked=(), offset=0.05,
                         points=[[np.pi / 4, -np.pi / 4], [np.pi / 4, 0.0], [0.0, 0.0]],
                         disturbance=dict(amplitude=[0.5, 0.3], offset=[0.0, 0.2])),
        "ur5": dict(source="ur5", locked=(), offset=0.02, disturbance=None,
                    points=[[0, -1.2, 1, -0.5, 0.3, 0], [0.6, -1, 0.6, -0.9, 0, 0.4], [0.3, -1.5, 1.3, -0.2, -0.3, 0]]),
        "ur10": dict(source="ur10", locked=(), offset=0.02, disturbance=None, points=[p.tolist() for p in ur_pts]),
        "panda": dict(source="panda", locked=("panda_finger_joint1", "panda_finger_joint2"), offset=0.02,
                      disturbance=None,
                      points=[[0, -0.5, 0, -2.0, 0, 1.6, 0.8], [0.5, -0.2, 0.3, -1.6, 0.2, 1.8, 0.5],
                              [-0.3, -0.7, -0.2, -2.3, -0.2, 1.4, 1.0]]),
        "chain-12": dict(source=str(chain), locked=(), offset=0.02, disturbance=None, points=chain_pts),
    }


def converges(robot, cfg: dict, law: str, eps: float) -> bool:
    """One simulated run of 40 cycles at ``eps``: not diverged and final position error < 1e-6 rad."""
    cycle = Cycle(np.array(cfg["points"], float), np.ones(len(cfg["points"])))
    ctrl = CyclicController(cycle, law=law)
    n = robot.nv
    dist = PeriodicTorque.build(n, **cfg["disturbance"]) if cfg["disturbance"] else None
    offset = np.full(n, cfg["offset"]) * np.where(np.arange(n) % 2, -1.0, 1.0)
    res = simulate(robot, ctrl, RunOptions(cycles=CYCLES, eps=eps, dt=DT, initial_offset=offset), disturbance=dist)
    fin = res.final()["position"]
    return bool(not res.diverged and res.cycles == CYCLES and np.isfinite(fin) and fin < TOL)


def measured_limit(robot, cfg: dict, law: str, grid=GRID, refine: float = 1.1) -> tuple[float, dict[float, bool]]:
    """Largest ε of the grid before the first failure, refined by bisection in log ε (0 if the first fails)."""
    seen: dict[float, bool] = {}
    last_ok, first_bad = 0.0, None
    for e in grid:
        seen[e] = converges(robot, cfg, law, e)
        if not seen[e]:
            first_bad = e
            break
        last_ok = e
    if last_ok > 0 and first_bad is not None:
        a, b = last_ok, first_bad
        while b / a > refine:
            mid = float(np.sqrt(a * b))
            seen[mid] = converges(robot, cfg, law, mid)
            a, b = (mid, b) if seen[mid] else (a, mid)
        last_ok = a
    return last_ok, seen


def predicted_limit(robot, cfg: dict, law: str) -> float:
    cycle = Cycle(np.array(cfg["points"], float), np.ones(len(cfg["points"])))
    ctrl = CyclicController(cycle, law=law)
    plant = first_order_plant(ctrl, robot, dt=DT)
    return epsilon_limit(ctrl, robot, 1e-3, dt=DT, plant=plant).limit


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/generated/eps_limit.md")
    ap.add_argument("--quick", action="store_true", help="two-link and UR10 only")
    args = ap.parse_args()
    rows = []
    tmpdir = tempfile.TemporaryDirectory()
    for label, cfg in arms(Path(tmpdir.name)).items():
        if args.quick and label not in ("two-link", "ur10"):
            continue
        robot = load_robot(cfg["source"], locked_joints=cfg["locked"])
        for law in LAWS:
            t0 = time.perf_counter()
            pred = predicted_limit(robot, cfg, law)
            t1 = time.perf_counter()
            meas, seen = measured_limit(robot, cfg, law)
            t2 = time.perf_counter()
            ratio = pred / meas if meas > 0 else float("inf")
            rows.append(dict(arm=label, law=law, predicted=pred, measured=meas, ratio=ratio,
                             runs={f"{k:.3g}": v for k, v in sorted(seen.items())},
                             predict_s=t1 - t0, measure_s=t2 - t1))
            print(f"{label:<9} {law:<15} predicted {pred:.3g}  measured {meas:.3g}  ratio {ratio:.2f}  "
                  f"({t1 - t0:.1f} s / {t2 - t1:.1f} s)", flush=True)
    tmpdir.cleanup()
    lines = [
        "# Largest ε: first-order prediction against simulation",
        "",
        "Generated by `benchmarks/eps_limit.py`. *Predicted*: largest ε with ρ < 1 for the law's cycle "
        "on the plant to first order in ε (`cyclic_arm.control.epsilon_limit`, searched on "
        "[1e-6, 1e-1], dt = 1e-3 s). *Measured*: largest ε for which a 40-cycle simulation ends with "
        "a position error below 1e-6 rad, on the grid " + ", ".join(f"{e:g}" for e in GRID)
        + " refined by bisection to a factor 1.1 before the first failure. Ratio = predicted / measured.",
        "",
        "Cycles: 3 points, δ = 1 s, poly3, law gains at their defaults (paper 0.5, internal-state 1), "
        "gravity on. Two-link: the paper's cycle with its periodic disturbance, start 0.05 rad off; "
        "UR5, panda (fingers locked): the cycles of `benchmarks/update_laws.py`; UR10: 3 points within "
        "±0.2 rad of its home pose q = 0; chain-12: a 12-revolute chain (`chain_urdf`); UR5, UR10, panda and chain-12 "
        "start 0.02 rad off per joint, alternating in sign.",
        "",
        "| arm | law | predicted ε | measured ε | ratio |",
        "|---|---|---:|---:|---:|",
    ]
    lines += [f"| {r['arm']} | {r['law']} | {r['predicted']:.3g} | {r['measured']:.3g} | {r['ratio']:.2f} |"
              for r in rows]
    out = Path(args.out)
    out.write_text("\n".join(lines) + "\n")
    out.with_suffix(".json").write_text(json.dumps(rows, indent=1) + "\n")
    print(f"wrote {out} and {out.with_suffix('.json')}")


if __name__ == "__main__":
    main()

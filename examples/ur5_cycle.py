"""A UR5 (example-robot-data) with gravity on a 3-point cycle, learned by law (5).

Gravity is one more unknown torque to the controller: the integrator of each channel
removes its effect at the points. Writes --out/ur5.html (first and last cycle) and the
plots; --viz plays it live for --duration seconds (it never waits for a browser).
"""

import argparse
import time
from pathlib import Path

import numpy as np

import cyclic_arm as ca
from cyclic_arm import RunOptions, simulate
from cyclic_arm.plots import write_run_plots
from cyclic_arm.viz import LiveServer, export_html, play_live

p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
p.add_argument("--cycles", type=int, default=30, help="cycles to run (default 30)")
p.add_argument("--out", default="runs/examples/ur5", help="output directory")
p.add_argument("--viz", action="store_true", help="also play the cycles live in a browser")
p.add_argument("--speed", type=float, default=1.0, help="live playback speed")
p.add_argument("--duration", type=float, default=0.0, help="seconds to keep the live viewer up after playing")
args = p.parse_args()

robot = ca.load_robot("ur5", gravity=True)
points = np.array([                                   # rad
    [0.0, -1.2, 1.4, -1.77, -1.57, 0.0],
    [0.8, -1.6, 1.0, -1.0, -1.57, 0.5],
    [0.0, -1.57, 1.57, -1.57, -1.57, 0.0],
])
cycle = ca.Cycle(points=points, durations=[1.0, 1.0, 1.0])  # s
ctrl = ca.CyclicController(cycle, gain=0.5, basis="poly3")
res = simulate(robot, ctrl, RunOptions(cycles=args.cycles, eps=1e-3, dt=1e-3, record=True))
print(f"{res.cycles} cycles; final position error {res.final()['position']:.2e} rad"
      + (f" (diverged: {res.stop_reason})" if res.diverged else ""))

out = Path(args.out)
html = export_html(robot, res, out / "ur5.html")
print(f"wrote {html} ({html.stat().st_size / 1e6:.2f} MB); open it in a browser")
for png in write_run_plots(res, out / "plots"):
    print(f"wrote {png}")

if args.viz:
    with LiveServer() as server:
        play_live(robot, res, speed=args.speed, wait=False, server=server)
        time.sleep(max(0.0, args.duration))

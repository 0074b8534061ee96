"""The paper's two-link arm on its 3-point cycle: run it, then look at it.

Runs the embedded default scenario (Section 4's arm, the generic high-gain scheme, a
T-periodic torque disturbance) and writes, into --out:
  two_link.html   a self-contained animation of the first and the last cycle (file://)
  plots/*.png     convergence per point (semilog) and the last cycle's q, q̇, torques
With --viz it also plays the cycles live at http://127.0.0.1:PORT/static/, keeps the
viewer up for --duration seconds, then stops the server it started. It never waits
for a browser.
"""

import argparse
import time
from pathlib import Path

from cyclic_arm.plots import write_run_plots
from cyclic_arm.scenario import build, load_scenario, run_scenario
from cyclic_arm.viz import LiveServer, export_html, play_live

p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
p.add_argument("--cycles", type=int, default=40, help="cycles to run (default 40)")
p.add_argument("--out", default="runs/examples/two_link", help="output directory")
p.add_argument("--show-cycles", default=None, help="cycles to animate, e.g. 1,10,40 (default: first and last)")
p.add_argument("--viz", action="store_true", help="also play the cycles live in a browser")
p.add_argument("--speed", type=float, default=1.0, help="live playback speed")
p.add_argument("--duration", type=float, default=0.0, help="seconds to keep the live viewer up after playing")
args = p.parse_args()

sc = load_scenario("two_link_paper")
res = run_scenario(sc, cycles=args.cycles, record=True)
print(f"{res.cycles} cycles; final position error {res.final()['position']:.2e} rad")

out = Path(args.out)
robot = build(sc).robot
cycles = None if args.show_cycles is None else [int(c) for c in args.show_cycles.split(",")]
html = export_html(robot, res, out / "two_link.html", cycles=cycles)
print(f"wrote {html} ({html.stat().st_size / 1e6:.2f} MB); open it in a browser")
for png in write_run_plots(res, out / "plots"):
    print(f"wrote {png}")

if args.viz:
    with LiveServer() as server:
        play_live(robot, res, cycles=cycles, speed=args.speed, wait=False, server=server)
        time.sleep(max(0.0, args.duration))

"""Regenerate the README screenshots from the HTML export, in headless Chromium.

Runs the two-link default (40 cycles) and the UR5 example's cycle (30 cycles), exports
each as the self-contained HTML of ``cyclic-arm run --html``, and photographs it at a
given page time. Writes docs/generated/img/two_link_cycle.png and docs/generated/img/ur5_cycle.png
(or into --out). Needs chromium (Debian: apt-get install chromium); ends by itself.
"""

import argparse
import tempfile
import warnings
from pathlib import Path

import numpy as np

import cyclic_arm as ca
from cyclic_arm import RunOptions, simulate
from cyclic_arm.scenario import build, load_scenario, run_scenario
from cyclic_arm.viz import export_html, screenshot

p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
# docs/generated/img is where the README and docs/scenario.md take the images from
OUT = Path(__file__).resolve().parent.parent / "docs" / "generated" / "img"
p.add_argument("--out", default=str(OUT), help="output directory (default docs/generated/img)")
p.add_argument("--at", type=float, default=4.5, help="page time of the shot [s] (in the last cycle: both traces shown)")
p.add_argument("--size", default="960x600", help="image size WIDTHxHEIGHT [px]")
args = p.parse_args()
w, h = (int(v) for v in args.size.split("x"))
out = Path(args.out)
warnings.simplefilter("ignore", UserWarning)

with tempfile.TemporaryDirectory() as tmp:
    sc = load_scenario("two_link_paper")
    robot = build(sc).robot
    res = run_scenario(sc, record=True)
    html = export_html(robot, res, Path(tmp) / "two_link.html", repetitions=1)
    print(screenshot(html, out / "two_link_cycle.png", virtual_time_ms=int(1000 * args.at), size=(w, h)))

    ur5 = ca.load_robot("ur5")
    points = np.array([[0.0, -1.2, 1.4, -1.77, -1.57, 0.0],   # rad, as in examples/ur5_cycle.py
                       [0.8, -1.6, 1.0, -1.0, -1.57, 0.5],
                       [0.0, -1.57, 1.57, -1.57, -1.57, 0.0]])
    cycle = ca.Cycle(points=points, durations=[1.0, 1.0, 1.0])
    res = simulate(ur5, ca.CyclicController(cycle, gain=0.5), RunOptions(cycles=30, record=True))
    html = export_html(ur5, res, Path(tmp) / "ur5.html", repetitions=1)
    print(screenshot(html, out / "ur5_cycle.png", virtual_time_ms=int(1000 * args.at), size=(w, h)))

"""The paper's two-link arm with its tip on a vertical wall (Section 3): hybrid force/position cycles.

The tip slides on the plane x = 0.6 m through three heights (about 0.3, 0.6 and 0.45 m)
and presses on the wall with 5, 10 and 5 N, under a T-periodic disturbance torque.
``--tilt`` gives the controller a wall model tilted by that many degrees about z (the
plant keeps the true wall); errors are always measured on the true wall.

    python examples/constrained_wall.py                 # 40 cycles, exact wall model
    python examples/constrained_wall.py --tilt 2        # controller believes a 2° tilted wall
"""

import argparse

import numpy as np

import cyclic_arm as ca
from cyclic_arm import PinocchioPlant, RunOptions, simulate
from cyclic_arm.constraint import FramePlane, ViscousFriction

parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
parser.add_argument("--cycles", type=int, default=40, help="number of cycles (default 40)")
parser.add_argument("--tilt", type=float, default=0.0, help="tilt of the controller's wall model [deg]")
parser.add_argument("--friction", type=float, default=0.0, help="viscous friction along the wall [N s/m]")
parser.add_argument("--law", default="paper", help="update law: paper or lifted-lqr")
args = parser.parse_args()

robot = ca.load_robot("two_link_paper")
wall = FramePlane(robot, "tip", normal=[-1.0, 0.0, 0.0], offset=-0.6)  # x = 0.6 m; χ > 0 pushes on it
th = np.radians(args.tilt)
n_model = np.array([-np.cos(th), -np.sin(th), 0.0])
model = wall if args.tilt == 0 else FramePlane(robot, "tip", n_model, n_model @ [0.6, 0.2, 0.0])

points = [[-0.983, 1.885], [-0.106, 1.231], [-0.558, 1.612]]  # rad, projected onto the model wall
ctrl = ca.HybridCycleController(model, points, forces=[5.0, 10.0, 5.0], durations=[1.0, 1.0, 1.0],
                                gain=0.5, law=args.law)
dist = ca.PeriodicTorque.build(2, amplitude=[0.5, 0.3], offset=[0.0, 0.2])  # N m, period T = 3 s
fric = ViscousFriction(wall, args.friction) if args.friction > 0 else None
res = simulate(robot, ctrl, RunOptions(cycles=args.cycles, eps=1e-3, dt=1e-3, initial_offset=[0.05, -0.05]),
               plant=PinocchioPlant(constraint=wall, tangential=fric), disturbance=dist)

print(f"zeta = joint(s) {ctrl.independent.tolist()} (0-based); slow radius {ctrl.slow_radius():.3f}")
print(f"{'cycle':>5} {'tangent':>12} {'force [N]':>12}")
for h, (et, ef) in enumerate(res.max_errors(), start=1):
    print(f"{h:>5} {et:>12.3e} {ef:>12.3e}")
fin = res.final()
print(f"final: tangent {fin['tangent']:.3e}, force {fin['force']:.3e} N; "
      f"max |v(q)| {res.meta['max_constraint_violation']:.3e} m over {res.steps} steps "
      f"({res.wall_time_s / res.steps * 1e6:.0f} µs/step)")
if res.diverged:
    print(f"diverged: {res.stop_reason}")

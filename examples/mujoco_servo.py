"""A hardware user's loop, with MuJoCo in the robot's place: a plain loop over mj_step that calls only the servo API.

Around a real arm's SDK the loop is the same: read q and q̇, call ``servo.torque(t, q, qdot)``,
send the torque, wait for the next tick. Here MuJoCo integrates the paper's two-link arm, its
joint damping realising the velocity loop −D q̇ (D = I/ε), under the default scenario's
T-periodic disturbance torque.

    python examples/mujoco_servo.py --cycles 40
"""

import argparse

import mujoco
import numpy as np

import cyclic_arm as ca
from cyclic_arm.scenario import build, load_scenario

parser = argparse.ArgumentParser(description=__doc__)
parser.add_argument("--cycles", type=int, default=40, help="cycles to run (default 40)")
args = parser.parse_args()

built = build(load_scenario("two_link_paper"))
robot, controller, options = built.robot, built.controller, built.options
dt, eps = options.dt, options.eps  # s, the high-gain parameter
disturbance = built.disturbance.with_period(controller.cycle.period)  # N m
inner = ca.HighGainLoop(eps, robot.nv)

# the MuJoCo model of the robot's URDF, checked against Pinocchio's B(q) and g(q) at load
sim = ca.MuJoCoPlant().engine(robot, damping=inner.damping, dt=dt)
model, data, qi, vi = sim.model, sim.data, sim.qi, sim.vi

q0 = controller.cycle.points[-1] + np.array(options.initial_offset)  # rad, at rest
data.qpos[qi], data.qvel[vi] = q0, 0.0
mujoco.mj_forward(model, data)
servo = ca.Servo(controller, inner, dt=dt, damping_in_plant=True,
                 watchdog=ca.Watchdog.for_robot(robot))
servo.start(q0, np.zeros(robot.nv), sim.holding_torque(q0) + disturbance.torque(0.0, q0, np.zeros(robot.nv)))

t = 0.0  # s
while servo.done < args.cycles and servo.fault is None:
    q, qdot = np.array(data.qpos[qi]), np.array(data.qvel[vi])
    tau = servo.torque(t, q, qdot)  # N m, until the next tick
    data.qfrc_applied[vi] = tau - disturbance.torque(t + dt, q, qdot)
    mujoco.mj_step(model, data)
    t += dt

res = servo.results(robot=robot.name)
for h, err in enumerate(res.errors["position"].max(axis=1), start=1):
    print(f"cycle {h:3d}: position error {err:.3e} rad")
if servo.fault is not None:
    print(f"watchdog: {servo.fault}")
print(f"final position error {res.final()['position']:.6e} rad")

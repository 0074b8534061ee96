"""A hardware user's loop for an arm on a surface: the servo of Section 3 around MuJoCo's contact.

The paper's two-link arm presses its tip on the wall x = 0.6 m (``wall_two_link_mujoco.toml``:
three heights, 5/10/5 N, a T-periodic disturbance; it needs the extra ``cyclic_arm[mujoco]``).
Every tick the loop reads q, q̇ and the normal force χ, as a force sensor would, one tick old;
calls ``servo.torque(t, q, qdot, force=chi)``; and applies the torque. The servo uses the
compliant tick form of law (10), which needs the arm's inertia B(q); the plant does no damping
of its own. Around a real arm, replace the three MuJoCo lines with the SDK's read, force-sensor
read and torque command.

    python examples/mujoco_wall_servo.py --cycles 40
"""

import argparse
from pathlib import Path

import mujoco
import numpy as np

import cyclic_arm as ca
from cyclic_arm.scenario import build, load_scenario

parser = argparse.ArgumentParser(description=__doc__)
parser.add_argument("--cycles", type=int, default=40, help="cycles to run (default 40)")
parser.add_argument("--friction", type=float, default=0.0, help="the wall's sliding friction (default 0)")
args = parser.parse_args()

built = build(load_scenario(Path(__file__).parent / "scenarios" / "wall_two_link_mujoco.toml"))
robot, controller, options = built.robot, built.controller, built.options
dt, eps = options.dt, options.eps  # s, the high-gain parameter
disturbance = built.disturbance.with_period(float(np.sum(controller.durations)))  # N m
n = robot.nv

scenario_contact = built.plant.contact  # the plane n'p = offset of the scenario's [constraint], frictionless
contact = ca.PlaneContact("tip", scenario_contact.normal, scenario_contact.offset, friction=args.friction)
wall = contact.surface(robot)  # the plane as the constraint v(q) = n'p(q) - offset
sim = ca.MuJoCoPlant(contact=contact).engine(robot, damping=np.zeros(n), dt=dt)  # MuJoCo's soft contact
model, data, qi, vi = sim.model, sim.data, sim.qi, sim.vi

q0 = ca.project(wall, controller.joint_points[-1] + np.array(options.initial_offset))  # rad, on the wall
chi0 = controller.forces[-1]  # N
hold = sim.holding_torque(q0) + disturbance.torque(0.0, q0, np.zeros(n)) - wall.jacobian(q0).T @ chi0
data.qpos[qi], data.qvel[vi] = q0, 0.0
for _ in range(round(1.0 / dt)):  # press for 1 s, so that the soft contact reaches χ₀
    data.qfrc_applied[vi] = hold - disturbance.torque(0.0, q0, np.zeros(n))
    mujoco.mj_step(model, data)

inner = ca.HybridHighGainLoop(eps, controller.chart.independent, n, controller.m)
servo = ca.HybridServo(controller, inner, dt=dt, force_law="compliant", inertia=robot.mass_matrix,
                       watchdog=ca.Watchdog.for_robot(robot))
servo.start(np.array(data.qpos[qi]), np.array(data.qvel[vi]), hold, force=sim.force())

t = 0.0  # s
while servo.done < args.cycles and servo.fault is None:
    q, qdot, chi = np.array(data.qpos[qi]), np.array(data.qvel[vi]), sim.force()  # rad, rad/s, N (last step's)
    tau = servo.torque(t, q, qdot, force=chi)  # N m, until the next tick
    data.qfrc_applied[vi] = tau - disturbance.torque(t + dt, q, qdot)
    mujoco.mj_step(model, data)
    t += dt

res = servo.results(robot=robot.name)
tangent, force = res.errors["tangent"].max(axis=1), res.errors["force"].max(axis=1)
for h, (et, ef) in enumerate(zip(tangent, force, strict=True), start=1):
    print(f"cycle {h:3d}: tangent error {et:.3e} rad, force error {ef:.3e} N")
if servo.fault is not None:
    print(f"watchdog: {servo.fault}")
if tangent.size:
    print(f"final tangent error {tangent[-1]:.6e} rad, force error {force[-1]:.6e} N")

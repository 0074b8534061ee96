"""Problem factories shared by the tests: cycles of the bundled arms and scenario texts."""

from __future__ import annotations

from pathlib import Path

import numpy as np

#: The repository root, and its bundled scenario files.
ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "examples" / "scenarios"

PAPER_POINTS = [[np.pi / 4, -np.pi / 4], [np.pi / 4, 0.0], [0.0, 0.0]]
UR5_POINTS = [[0.0, -1.2, 1.0, -0.5, 0.3, 0.0], [0.6, -1.0, 0.6, -0.9, 0.0, 0.4], [0.3, -1.5, 1.3, -0.2, -0.3, 0.0]]
PANDA_POINTS = [
    [0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.8],
    [0.5, 0.0, 0.3, -1.6, 0.2, 1.6, 0.5],
    [-0.4, -0.5, -0.2, -2.2, -0.3, 2.0, 1.0],
]
PANDA_FINGERS = ["panda_finger_joint1", "panda_finger_joint2"]


def scenario_text(*, eps: float = 1e-3, gain: float = 0.5, cycles: int = 3, disturbance: bool = False) -> str:
    """TOML of the paper arm's 3-point cycle (the default scenario's), for parser and CLI tests."""
    text = f"""\
[robot]
name = "two_link_paper"

[cycle]
points = [[0.7853981634, -0.7853981634], [0.7853981634, 0.0], [0.0, 0.0]]
durations = [1.0, 1.0, 1.0]

[controller]
eps = {eps!r}
gain = {gain!r}
basis = "poly3"
"""
    if disturbance:
        text += "\n[disturbance]\namplitude = [0.5, 0.3]\noffset = [0.0, 0.2]\n"
    return text + f"\n[simulation]\ncycles = {cycles}\ndt = 1e-3\ninitial_offset = [0.05, -0.05]\n"


#: Small sweep files (6 cycles of the two-link arm).
BASE = """
[robot]
name = "two_link_paper"
[cycle]
points = [[0.7853981633974483, -0.7853981633974483], [0.7853981633974483, 0.0], [0.0, 0.0]]
durations = [1.0, 1.0, 1.0]
[controller]
law = "paper"
[simulation]
cycles = 6
dt = 1e-3
initial_offset = [0.05, -0.05]
"""
TINY = BASE + '[sweep]\neps = [1e-3]\ngain = [0.5, 1.0]\nbasis = ["poly3", "min-energy"]\n'


#: The wall scenario with its cycle as joint points (the bundled file gives tip heights).
WALL_JOINT_POINTS = """
# The paper's two-link arm with its tip on a vertical wall, the plane x = 0.6 m (Section 3):
# hybrid force/position cycle through three tip heights (about 0.3, 0.6 and 0.45 m)
# pressing with 5, 10 and 5 N, under a T-periodic disturbance torque.

[robot]
name = "two_link_paper"

[constraint]
kind = "plane"
frame = "tip"
normal = [-1.0, 0.0, 0.0]   # points from the wall towards the arm: chi > 0 is a push on the wall
offset = -0.6               # m: normal . p = offset, i.e. x = 0.6 m
# friction = 0.5            # N s/m, viscous friction along the wall (optional)

[cycle]
points = [[-0.983, 1.885], [-0.106, 1.231], [-0.558, 1.612]]   # rad, projected onto the wall
durations = [1.0, 1.0, 1.0]                                    # s
forces = [5.0, 10.0, 5.0]                                      # N, normal force at each point

[controller]
eps = 1e-3
gain = 0.5
basis = "poly3"     # lambda = poly3 on zeta, mu = 6 t (delta - t) / delta^3 on chi
law = "paper"

[disturbance]       # T-periodic joint torque [N m]
amplitude = [0.5, 0.3]
offset = [0.0, 0.2]

[simulation]
cycles = 40
dt = 1e-3
initial_offset = [0.05, -0.05]   # rad from the last point, then projected onto the wall
"""


def partition(ctrl, jac: np.ndarray) -> np.ndarray:
    """S̃ by coordinate partitioning, built here from J̃ (2 joints, 1 row): S̃_I = 1, J̃ S̃ = 0."""
    ind, dep = ctrl.chart.independent, np.setdiff1d([0, 1], ctrl.chart.independent)
    s = np.zeros((2, 1))
    s[ind, 0] = 1.0
    s[dep, 0] = -jac[0, ind] / jac[0, dep]
    return s


def run_with(robot, controller, *, plant="pinocchio", disturbance=None, inner=None, **options):
    """``ca.simulate`` with the :class:`~cyclic_arm.RunOptions` fields given as keywords (the tests' shorthand)."""
    import cyclic_arm as ca

    return ca.simulate(robot, controller, ca.RunOptions(**options), plant=plant, disturbance=disturbance, inner=inner)


def run_on_surface(robot, controller, constraint=None, *, tangential=None, disturbance=None, **options):
    """A constrained run on our plant, the true surface ``constraint`` (default the controller's model)."""
    import cyclic_arm as ca

    plant = ca.PinocchioPlant(constraint=constraint, tangential=tangential)
    return run_with(robot, controller, plant=plant, disturbance=disturbance, **options)

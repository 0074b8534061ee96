"""How far a frame can be from the base, from the model's placements alone: positions beyond it are refused.

A bound, not the workspace: the frame's distance from the base origin is at most the sum of
the lengths of the fixed translations along its chain (each joint's placement and the frame's
own), plus each translational joint's largest travel. A position many times farther than
that (:data:`FAR`) is refused before the inverse kinematics, whose iterations on a point at
1e300 m only overflow; one just out of reach is left to the inverse kinematics, which says
how close the frame gets.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..errors import ConfigError, RobotNotFound
from ..robot import Robot

__all__ = ["FAR", "check_reach", "reach"]

#: A position beyond this many times the reach is refused without an inverse kinematics.
FAR = 10.0

#: Joints that only rotate (revolute about an axis, and continuous ones): they add no travel.
_ROTATING = ("JointModelR",)


def reach(robot: Robot, frame: str) -> float:
    """An upper bound on the distance of ``frame``'s origin from the base origin [m] (inf when unbounded).

    Raises:
        RobotNotFound: ``frame`` is not a frame of the model.
    """
    model = robot.model
    fid = robot.frame_id(frame)
    fr = model.frames[fid]
    total = float(np.linalg.norm(fr.placement.translation))
    joint = int(fr.parentJoint)
    while joint > 0:
        total += float(np.linalg.norm(model.jointPlacements[joint].translation))
        jm = model.joints[joint]
        if not jm.shortname().startswith(_ROTATING):  # translates: add its largest travel
            lo = np.asarray(model.lowerPositionLimit[jm.idx_q : jm.idx_q + jm.nq], float)
            hi = np.asarray(model.upperPositionLimit[jm.idx_q : jm.idx_q + jm.nq], float)
            travel = float(np.max(np.maximum(np.abs(lo), np.abs(hi)), initial=0.0)) * math.sqrt(jm.nq)
            if not math.isfinite(travel):
                return math.inf
            total += travel
        joint = int(model.parents[joint])
    return total


def check_reach(robot: Robot, frame: str, positions: Sequence[np.ndarray], *, field: str = "cycle.positions") -> None:
    """Refuse a position [m] more than :data:`FAR` times farther from the base than ``frame`` can ever be.

    Raises:
        ConfigError: naming ``field[k]`` of the first such position, with its distance and the reach.
    """
    try:
        bound = reach(robot, frame)
    except RobotNotFound:  # the inverse kinematics names the field and lists the frames
        return
    if not math.isfinite(bound):
        return
    for k, p in enumerate(positions):
        dist = math.hypot(*(float(x) for x in p))  # scaled: no overflow at 1e300 m
        if not dist <= FAR * bound + 1e-9:
            raise ConfigError(
                f"is {dist:.3g} m from the base, over {FAR:g} times the reach of {frame!r} "
                f"({bound:.3g} m in any configuration)",
                field=f"{field}[{k}]",
            )

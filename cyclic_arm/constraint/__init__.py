"""Constraint layer (Section 3): surfaces v(q) = 0, charts s(ζ), the M, N, R, G decomposition.

It sits at the robot layer and may use Pinocchio (frame kinematics).
"""

from .base import CallableConstraint, Constraint, fd_drift, fd_jacobian, project
from .chart import PARTITION_COND_LIMIT, Chart, choose_partition
from .decomposition import G_COND_LIMIT, Decomposition, check_G, decompose
from .frames import FrameConstraint, FrameLine, FramePlane, FrameSphere, make_constraint
from .reaction import CoulombFriction, SumOfReactions, TangentialReaction, ViscousFriction

__all__ = [
    "G_COND_LIMIT",
    "PARTITION_COND_LIMIT",
    "CallableConstraint",
    "Chart",
    "Constraint",
    "CoulombFriction",
    "Decomposition",
    "FrameConstraint",
    "FrameLine",
    "FramePlane",
    "FrameSphere",
    "SumOfReactions",
    "TangentialReaction",
    "ViscousFriction",
    "check_G",
    "choose_partition",
    "decompose",
    "fd_drift",
    "fd_jacobian",
    "make_constraint",
    "project",
]

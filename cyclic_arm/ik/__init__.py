"""Inverse kinematics: the joint points of a cycle given in task space (pink on Pinocchio).

targets   tool poses [m, rad], and points on a plane given in its own coordinates
solve     one IK per point, each from the previous solution, inside the joint limits
"""

from .solve import IKSolution, solve_points
from .targets import Pose, plane_basis, plane_point, rpy_matrix

__all__ = ["IKSolution", "Pose", "plane_basis", "plane_point", "rpy_matrix", "solve_points"]

"""Task-space points: inverse kinematics with pink, checked with Pinocchio's own forward kinematics."""

from __future__ import annotations

import itertools
import re

import numpy as np
import pinocchio as pin
import pytest

from cyclic_arm import ConfigError
from cyclic_arm.constraint import FramePlane
from cyclic_arm.ik import Pose, plane_basis, plane_point, rpy_matrix, solve_points

UR5_POSITIONS = [[0.4, 0.2, 0.3], [0.3, -0.2, 0.45], [0.5, 0.0, 0.2]]  # m
UR5_SEED = [0.0, -1.2, 1.0, -0.5, 0.3, 0.0]  # rad
PANDA_POSITIONS = [[0.5, 0.0, 0.4], [0.4, 0.25, 0.35], [0.45, -0.2, 0.55]]  # m
PANDA_RPY = [[np.pi, 0.0, 0.0], [np.pi, 0.2, 0.3], [np.pi, -0.2, -0.3]]  # rad
PANDA_SEED = [0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.8]  # rad


def fk(model: pin.Model, q: np.ndarray, frame: str) -> pin.SE3:
    """Pinocchio's forward kinematics on its own data, apart from the code under test."""
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    return data.oMf[model.getFrameId(frame)]


def test_points_are_far_enough_apart_to_mean_something():
    for a, b in itertools.combinations(UR5_POSITIONS, 2):
        assert np.linalg.norm(np.subtract(a, b)) >= 0.15
    for a, b in itertools.combinations(PANDA_POSITIONS, 2):
        assert np.linalg.norm(np.subtract(a, b)) >= 0.15


def test_ur5_tool_positions_within_the_limits(ur5):
    sol = solve_points(ur5, "tool0", [Pose(np.array(p)) for p in UR5_POSITIONS], seed=np.array(UR5_SEED))
    for q, p in zip(sol.joint_points, UR5_POSITIONS, strict=True):
        assert np.linalg.norm(fk(ur5.model, q, "tool0").translation - p) < 1e-6
        assert np.all(q >= ur5.lower + 0.05 - 1e-9) and np.all(q <= ur5.upper - 0.05 + 1e-9)
    assert sol.position_residuals.max() < 1e-9


def test_panda_poses_with_orientations(panda):
    poses = [Pose(np.array(p), rpy_matrix(r)) for p, r in zip(PANDA_POSITIONS, PANDA_RPY, strict=True)]
    sol = solve_points(panda, "panda_hand_tcp", poses, seed=np.array(PANDA_SEED))
    for q, pose in zip(sol.joint_points, poses, strict=True):
        m = fk(panda.model, q, "panda_hand_tcp")
        assert np.linalg.norm(m.translation - pose.position) < 1e-6
        assert np.linalg.norm(pin.log3(m.rotation.T @ pose.rotation)) < 1e-6
        assert np.all(q > panda.lower) and np.all(q < panda.upper)


def test_each_point_starts_from_the_previous_one(ur5):
    """The same points from the same seed stay on one branch: consecutive joint points are close."""
    sol = solve_points(ur5, "tool0", [Pose(np.array(p)) for p in UR5_POSITIONS], seed=np.array(UR5_SEED))
    assert np.abs(np.diff(sol.joint_points, axis=0)).max() < 1.5  # no branch switch (a flip moves ~π)
    assert np.sign(sol.joint_points[:, 2]).tolist() == [1.0, 1.0, 1.0]  # the elbow of the seed, throughout


@pytest.mark.hostile_api
def test_unreachable_and_outside_the_limits_are_told_apart(ur5, two_link):
    with pytest.raises(ConfigError, match=r"point 2 at \[2.0, 0.0, 0.0\] m is unreachable: the closest 'tool0' "
                                          r"gets is [0-9.]+ m away") as err:
        solve_points(ur5, "tool0", [Pose(np.array(UR5_POSITIONS[0])), Pose(np.array([2.0, 0.0, 0.0]))],
                     seed=np.array(UR5_SEED))
    assert err.value.field == "cycle.positions[1]"
    # the tip at (0, 0.5, 0) needs q1 ≈ 1.57 rad; a margin of 3 rad leaves |q| < 0.14 rad
    with pytest.raises(ConfigError, match="reachable only outside the joint limits"):
        solve_points(two_link, "tip", [Pose(np.array([0.0, 0.5, 0.0]))], margin=3.0)


def test_points_on_a_wall_with_the_wall_as_an_equality(two_link):
    wall = FramePlane(two_link, "tip", [-1.0, 0.0, 0.0], -0.6)
    heights = [0.3, 0.6, 0.45]
    targets = [plane_point(wall.normal, wall.offset, (h, 0.0)) for h in heights]
    sol = solve_points(two_link, "tip", [Pose(p) for p in targets], seed=np.array([-1.0, 1.9]), surface=wall)
    for q, h in zip(sol.joint_points, heights, strict=True):
        p = fk(two_link.model, q, "tip").translation
        assert abs(p[0] - 0.6) < 1e-9 and abs(p[1] - h) < 1e-6
    assert np.all(sol.joint_points[:, 1] > 0)  # the elbow branch of the seed


def test_plane_coordinates_and_rpy_against_closed_forms():
    e1, e2 = plane_basis([0.0, 0.0, 2.0])
    np.testing.assert_allclose(e1, [1.0, 0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(e2, [0.0, 1.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(plane_point([0, 0, 1], 0.45, (0.1, -0.2)), [0.1, -0.2, 0.45], atol=1e-15)
    e1, e2 = plane_basis([-1.0, 0.0, 0.0])  # a wall: along y, then along −z
    np.testing.assert_allclose(np.c_[e1, e2], [[0, 0], [1, 0], [0, -1]], atol=1e-15)
    rng = np.random.default_rng(3)
    for rpy in rng.uniform(-3, 3, (5, 3)):
        np.testing.assert_allclose(rpy_matrix(rpy), pin.rpy.rpyToMatrix(*rpy), atol=1e-12)


@pytest.mark.hostile_api
def test_seed_of_the_wrong_size_is_refused(ur5):
    with pytest.raises(ConfigError, match="must be 6 finite joint values") as err:
        solve_points(ur5, "tool0", [Pose(np.array(UR5_POSITIONS[0]))], seed=np.zeros(3))
    assert err.value.field == "cycle.seed"



@pytest.mark.parametrize("target", [(1.5, 0.0, 0.5), (0.0, 0.0, 1.5), (3.0, 0.0, 0.0)])
def test_the_unreachable_distance_is_never_beyond_a_random_samples_closest(ur5, target):
    """The distance a refusal reports is the closest the solver found; a sample of the limits bounds it.

    5 000 configurations drawn within the limits (less the margin), put through Pinocchio's own
    forward kinematics apart from the code under test: the closest of them is an upper bound of
    the true closest distance, so the reported one may not exceed it.
    """
    rng = np.random.default_rng(7)
    qs = rng.uniform(ur5.lower + 0.05, ur5.upper - 0.05, (5000, ur5.nv))
    sampled = min(np.linalg.norm(fk(ur5.model, q, "tool0").translation - target) for q in qs)
    with pytest.raises(ConfigError, match="is unreachable") as err:
        solve_points(ur5, "tool0", [Pose(np.array(target))])
    reported = float(re.search(r"gets is ([0-9.e+-]+) m away", str(err.value)).group(1))
    assert reported <= sampled * (1 + 5e-3)  # the message rounds to 3 significant digits
    # and it is a distance the arm can reach within the limits: not below the workspace's true bound
    chain = sum(np.linalg.norm(ur5.model.jointPlacements[j].translation) for j in range(1, ur5.model.njoints))
    chain += np.linalg.norm(ur5.model.frames[ur5.model.getFrameId("tool0")].placement.translation)
    assert reported >= np.linalg.norm(target) - chain  # the triangle inequality along the chain

"""Shared fixtures and problem factories."""

from __future__ import annotations

import numpy as np
import pytest

import cyclic_arm as ca

PAPER_POINTS = [[np.pi / 4, -np.pi / 4], [np.pi / 4, 0.0], [0.0, 0.0]]
UR5_POINTS = [[0.0, -1.2, 1.0, -0.5, 0.3, 0.0], [0.6, -1.0, 0.6, -0.9, 0.0, 0.4], [0.3, -1.5, 1.3, -0.2, -0.3, 0.0]]
PANDA_POINTS = [
    [0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.8],
    [0.5, 0.0, 0.3, -1.6, 0.2, 1.6, 0.5],
    [-0.4, -0.5, -0.2, -2.2, -0.3, 2.0, 1.0],
]
PANDA_FINGERS = ["panda_finger_joint1", "panda_finger_joint2"]


@pytest.fixture(scope="session")
def two_link() -> ca.Robot:
    return ca.load_robot("two_link_paper")


@pytest.fixture(scope="session")
def ur5() -> ca.Robot:
    return ca.load_robot("ur5")


@pytest.fixture(scope="session")
def panda() -> ca.Robot:
    return ca.load_robot("panda", locked_joints=PANDA_FINGERS)


@pytest.fixture()
def paper_cycle() -> ca.Cycle:
    return ca.Cycle(points=PAPER_POINTS, durations=[1.0, 1.0, 1.0])


@pytest.fixture()
def paper_disturbance() -> ca.PeriodicTorque:
    return ca.PeriodicTorque.build(2, amplitude=[0.5, 0.3], offset=[0.0, 0.2])

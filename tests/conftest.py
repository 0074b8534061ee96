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


def scenario_text(*, eps: float = 1e-3, gain: float = 0.5, cycles: int = 3, disturbance: bool = False) -> str:
    """TOML of the paper arm's 3-point cycle (the issue's scenario), for parser and CLI tests."""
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


def pytest_runtest_setup(item: pytest.Item) -> None:
    """Skip ``native`` tests, saying why, where the compiled step loops cannot be built."""
    if item.get_closest_marker("native") is None:
        return
    from cyclic_arm import native

    try:
        native.kernel("steps")
    except ca.CyclicArmError as err:
        pytest.skip(f"the native step loops cannot be built here: {str(err).splitlines()[0]}")


@pytest.fixture(scope="session")
def two_link() -> ca.Robot:
    return ca.load_robot("two_link_paper")


@pytest.fixture(scope="session")
def ur5() -> ca.Robot:
    return ca.load_robot("ur5")


@pytest.fixture(scope="session")
def panda() -> ca.Robot:
    return ca.load_robot("panda", locked_joints=PANDA_FINGERS)


@pytest.fixture(scope="session")
def wall(two_link):
    """The two-link tip on the plane x = 0.6 m (normal towards the arm)."""
    from cyclic_arm.constraint import FramePlane

    return FramePlane(two_link, "tip", [-1.0, 0.0, 0.0], -0.6)


@pytest.fixture()
def rng() -> np.random.Generator:
    return np.random.default_rng(20240607)


@pytest.fixture()
def paper_cycle() -> ca.Cycle:
    return ca.Cycle(points=PAPER_POINTS, durations=[1.0, 1.0, 1.0])


@pytest.fixture()
def paper_disturbance() -> ca.PeriodicTorque:
    return ca.PeriodicTorque.build(2, amplitude=[0.5, 0.3], offset=[0.0, 0.2])

"""Shared fixtures (robots loaded once per session) and the ``native`` marker's skip; factories are in problems.py."""

from __future__ import annotations

import numpy as np
import pytest
from problems import PANDA_FINGERS, PAPER_POINTS, SCENARIOS

import cyclic_arm as ca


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


@pytest.fixture(scope="session")
def wall_scene():
    """(robot, hybrid controller, true surface) of the bundled wall scenario, examples/scenarios/wall_two_link.toml."""
    from cyclic_arm.scenario import load_scenario
    from cyclic_arm.scenario.build import build

    b = build(load_scenario(SCENARIOS / "wall_two_link.toml"))
    return b.robot, b.controller, b.plant.constraint


@pytest.fixture()
def rng() -> np.random.Generator:
    return np.random.default_rng(20240607)


@pytest.fixture()
def paper_cycle() -> ca.Cycle:
    return ca.Cycle(points=PAPER_POINTS, durations=[1.0, 1.0, 1.0])


@pytest.fixture()
def paper_disturbance() -> ca.PeriodicTorque:
    return ca.PeriodicTorque.build(2, amplitude=[0.5, 0.3], offset=[0.0, 0.2])

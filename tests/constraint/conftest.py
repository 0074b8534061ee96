import numpy as np
import pytest

from cyclic_arm import load_robot
from cyclic_arm.constraint import FramePlane


@pytest.fixture(scope="session")
def two_link():
    return load_robot("two_link_paper")


@pytest.fixture(scope="session")
def ur5():
    return load_robot("ur5")


@pytest.fixture(scope="session")
def wall(two_link):
    """The tip on the plane x = 0.6 m (normal towards the arm)."""
    return FramePlane(two_link, "tip", [-1.0, 0.0, 0.0], -0.6)


@pytest.fixture()
def rng():
    return np.random.default_rng(20240607)

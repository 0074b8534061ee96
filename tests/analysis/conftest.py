import pytest

from cyclic_arm import load_robot


@pytest.fixture(scope="session")
def two_link():
    return load_robot("two_link_paper")


@pytest.fixture(scope="session")
def ur5():
    return load_robot("ur5")

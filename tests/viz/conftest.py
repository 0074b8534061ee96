"""Shared runs for the viewer tests: the paper's two-link arm, recorded."""

from __future__ import annotations

import warnings

import pytest

import cyclic_arm as ca
from cyclic_arm.scenario import build, load_scenario


@pytest.fixture(scope="session")
def two_link_scenario():
    return load_scenario("two_link_paper")


@pytest.fixture(scope="session")
def two_link_robot(two_link_scenario):
    return build(two_link_scenario).robot


def _run(scenario, cycles):
    b = build(scenario)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return ca.simulate(b.robot, b.controller, b.options.replace(cycles=cycles, record=True), plant=b.plant,
                           disturbance=b.disturbance, inner=b.inner)


@pytest.fixture(scope="session")
def short_run(two_link_scenario):
    """4 cycles of the default scenario, trajectory recorded every 10 steps (10 ms)."""
    return _run(two_link_scenario, 4)


@pytest.fixture(scope="session")
def default_run(two_link_scenario):
    """The full 40-cycle default, recorded."""
    return _run(two_link_scenario, 40)

"""Every registered plant passes the same convergence fixture, and the engines agree with each other."""

from __future__ import annotations

import numpy as np
import pytest
from problems import PAPER_POINTS

import cyclic_arm as ca
from cyclic_arm.sim.plants import ENGINES, Plant, make_plant
from cyclic_arm.sim.ticks import simulate_on

DIST = ca.PeriodicTorque.build(2, amplitude=[0.5, 0.3], offset=[0.0, 0.2])


def _run(engine, robot):
    ctrl = ca.CyclicController(ca.Cycle(PAPER_POINTS, [1.0, 1.0, 1.0]), gain=0.5)
    return simulate_on(engine, robot, ctrl, cycles=20, disturbance=DIST, initial_offset=[0.05, -0.05])


@pytest.mark.parametrize("engine", ENGINES)
def test_every_plant_converges_on_the_paper_cycle(two_link, engine):
    if engine == "mujoco":
        pytest.importorskip("mujoco")
    plant = make_plant(engine, two_link, damping=1e3, dt=1e-3)
    assert isinstance(plant, Plant) and plant.name == engine and plant.n == 2
    np.testing.assert_allclose(plant.holding_torque(np.array([0.3, 0.2])),
                               two_link.nonlinear_effects(np.array([0.3, 0.2]), np.zeros(2)), atol=1e-9)
    res = _run(engine, two_link)
    position = res.errors["position"].max(axis=1)
    assert res.meta["plant"] == engine and position[0] > 1e-2 and position[-1] < 1e-5  # about 3e-6 rad after 20 cycles


def test_the_engines_agree_on_the_measured_states(two_link):
    pytest.importorskip("mujoco")
    ours, theirs = _run("pinocchio", two_link), _run("mujoco", two_link)
    np.testing.assert_allclose(theirs.states, ours.states, rtol=0, atol=1e-6)

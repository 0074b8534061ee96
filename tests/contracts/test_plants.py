"""Every registered plant takes the same run, passes the same convergence fixture, and the engines agree."""

from __future__ import annotations

import numpy as np
import pytest
from problems import PAPER_POINTS

import cyclic_arm as ca
from cyclic_arm import PLANTS, RunOptions, simulate
from cyclic_arm.sim.plants import CAPABILITIES, TickPlant

DIST = ca.PeriodicTorque.build(2, amplitude=[0.5, 0.3], offset=[0.0, 0.2])
WALL_POINTS = [[-0.983, 1.885], [-0.106, 1.231], [-0.558, 1.612]]


def _needs(name):
    if name == "mujoco":
        pytest.importorskip("mujoco")


def _run(name, robot):
    ctrl = ca.CyclicController(ca.Cycle(PAPER_POINTS, [1.0, 1.0, 1.0]), gain=0.5)
    return simulate(robot, ctrl, RunOptions(cycles=20, initial_offset=[0.05, -0.05]), plant=name, disturbance=DIST)


@pytest.mark.parametrize("name", PLANTS)
def test_every_plant_declares_known_capabilities_and_its_keys(name):
    cls = PLANTS[name]
    assert cls.name == name and cls.capabilities <= set(CAPABILITIES) and cls.capabilities
    assert isinstance(cls.keys, frozenset)


@pytest.mark.parametrize("name", PLANTS)
def test_every_plant_converges_on_the_paper_cycle(two_link, name):
    _needs(name)
    res = _run(name, two_link)
    position = res.errors["position"].max(axis=1)
    assert res.meta["plant"] == name and position[0] > 1e-2 and position[-1] < 1e-5  # about 3e-6 rad after 20 cycles


@pytest.mark.parametrize("name", [n for n, cls in PLANTS.items() if issubclass(cls, TickPlant)])
def test_every_engine_holds_the_arm_with_pinocchios_gravity(two_link, name):
    _needs(name)
    engine = PLANTS[name]().engine(two_link, damping=1e3, dt=1e-3)
    assert isinstance(engine, ca.Engine) and engine.n == 2
    q = np.array([0.3, 0.2])
    np.testing.assert_allclose(engine.holding_torque(q), two_link.nonlinear_effects(q, np.zeros(2)), atol=1e-9)


@pytest.mark.parametrize("name", [n for n, cls in PLANTS.items() if cls.can("surface") or cls.can("plane-contact")])
def test_every_surface_plant_converges_on_the_wall(two_link, name):
    """The wall cycle of wall_two_link.toml (frictionless), 10 cycles, on every plant that runs a surface."""
    _needs(name)
    wall = ca.make_constraint(two_link, "plane", "tip", normal=np.array([-1.0, 0.0, 0.0]), offset=-0.6)
    ctrl = ca.HybridCycleController(wall, WALL_POINTS, [5.0, 10.0, 5.0], [1.0, 1.0, 1.0])
    plant = PLANTS[name](contact=ca.PlaneContact("tip", (-1.0, 0.0, 0.0), -0.6, friction=0.0)) if issubclass(
        PLANTS[name], TickPlant) else name
    res = simulate(two_link, ctrl, RunOptions(cycles=10, initial_offset=[0.05, -0.05]), plant=plant, disturbance=DIST)
    tangent, force = res.errors["tangent"].max(axis=1), res.errors["force"].max(axis=1)
    assert res.meta["plant"] == name and res.cycles == 10 and not res.diverged
    # measured: ζ error 0.14-0.17 rad in cycle 1, 5.7e-4 (ours) and 7.4e-4 (MuJoCo) in cycle 10
    assert tangent[0] > 0.1 and tangent[-1] < 1e-2 * tangent[0] and force[-1] < 0.05


@pytest.mark.parametrize("name", [n for n, cls in PLANTS.items() if not cls.can("surface") and
                                  not cls.can("plane-contact")])
@pytest.mark.hostile_api
def test_a_plant_without_a_surface_refuses_a_constrained_run_in_one_line(two_link, name):
    wall = ca.make_constraint(two_link, "plane", "tip", normal=np.array([-1.0, 0.0, 0.0]), offset=-0.6)
    ctrl = ca.HybridCycleController(wall, WALL_POINTS, [5.0, 10.0, 5.0], [1.0, 1.0, 1.0])
    with pytest.raises(ca.ConfigError, match="free arms only") as info:
        simulate(two_link, ctrl, RunOptions(cycles=1), plant=name)
    assert info.value.field == "plant" and "\n" not in str(info.value)


def test_the_engines_agree_on_the_measured_states(two_link):
    pytest.importorskip("mujoco")
    ours, theirs = _run("pinocchio-ticks", two_link), _run("mujoco", two_link)
    np.testing.assert_allclose(theirs.states, ours.states, rtol=0, atol=1e-6)

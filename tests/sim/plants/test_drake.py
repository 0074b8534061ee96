"""Drake as the plant: loaded from the same URDF, checked against Pinocchio, driven through the servo API."""

from __future__ import annotations

import builtins
import re
import subprocess
import sys

import numpy as np
import pytest
from problems import PAPER_POINTS, UR5_POINTS

import cyclic_arm as ca
from cyclic_arm.sim.plants import DrakeEngine, PinocchioEngine

pytest.importorskip("pydrake")


def test_drakes_inertia_and_gravity_equal_pinocchios(ur5):
    """B(q) and g(q) of the two engines, compared here independently of the load check."""
    import pinocchio as pin

    engine = DrakeEngine(ur5, damping=1e3, dt=1e-3)
    rng = np.random.default_rng(7)
    for q in rng.uniform(-2.0, 2.0, (4, 6)):
        engine.reset(q, np.zeros(6))
        full = engine.plant.CalcMassMatrix(engine.context)[np.ix_(engine.vi, engine.vi)]
        b = pin.crba(ur5.model, ur5.model.createData(), q)
        np.testing.assert_allclose(full, np.triu(b) + np.triu(b, 1).T, rtol=0, atol=1e-9)
        gravity = pin.computeGeneralizedGravity(ur5.model, ur5.model.createData(), q)
        np.testing.assert_allclose(engine.holding_torque(q), gravity, rtol=0, atol=1e-9)


def test_a_step_equals_our_semi_implicit_step_without_damping(two_link):
    """With D = 0 both engines take one semi-implicit Euler step of the same dynamics: equal to rounding."""
    drake, ours = DrakeEngine(two_link, damping=0.0, dt=1e-3), PinocchioEngine(two_link, damping=0.0, dt=1e-3)
    for engine in (drake, ours):
        engine.reset(np.array([0.3, -0.2]), np.array([0.5, 0.1]))
        for _ in range(200):
            engine.step(np.array([1.0, -0.4]), 1e-3)
    assert np.max(np.abs(ours.q - [0.3, -0.2])) > 1e-2  # it moved
    np.testing.assert_allclose(drake.q, ours.q, rtol=0, atol=1e-10)
    np.testing.assert_allclose(drake.v, ours.v, rtol=0, atol=1e-9)


def test_the_stiff_damping_is_implicit(two_link):
    """D = 1/ε = 1e3 at dt = 1e-3 s on the light second link: an explicit step would blow up; Drake's does not."""
    drake = DrakeEngine(two_link, damping=1e3, dt=1e-3)
    drake.reset(np.zeros(2), np.array([1.0, -1.0]))
    for _ in range(50):
        drake.step(np.zeros(2), 1e-3)
    assert np.all(np.isfinite(drake.v)) and np.max(np.abs(drake.v)) < 1e-3


@pytest.mark.slow
def test_ur5_with_gravity_internal_state_law_below_1e8():
    robot = ca.load_robot("ur5")
    ctrl = ca.CyclicController(ca.Cycle(UR5_POINTS, [1.0, 1.0, 1.0]), law="internal-state")
    res = ca.simulate(robot, ctrl, ca.RunOptions(cycles=30, initial_offset=np.full(6, 0.02)), plant="drake")
    assert res.meta["plant"] == "drake" and res.cycles == 30
    assert res.errors["position"][0].max() > 1e-3 and res.final()["position"] < 1e-8


@pytest.mark.hostile_api
def test_the_drake_plant_refuses_what_it_cannot_run(two_link):
    ctrl = ca.CyclicController(ca.Cycle(PAPER_POINTS, [1.0, 1.0, 1.0]))
    with pytest.raises(ca.ConfigError, match="no jittered ticks") as info:
        ca.simulate(two_link, ctrl, ca.RunOptions(cycles=1), plant=ca.PLANTS["drake"](jitter=0.1))
    assert info.value.field == "plant"
    with pytest.raises(ca.ConfigError, match="steps by its time step"):
        DrakeEngine(two_link, damping=1e3, dt=1e-3).step(np.zeros(2), 1.5e-3)


@pytest.mark.hostile_api
def test_drake_missing_is_one_line(two_link, monkeypatch):
    real_import = builtins.__import__

    def no_drake(name, *args, **kwargs):
        if name.startswith("pydrake"):
            raise ImportError("No module named 'pydrake'")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_drake)
    with pytest.raises(ca.ConfigError, match=r"pip install 'cyclic_arm\[drake\]'") as info:
        DrakeEngine(two_link, damping=1e3, dt=1e-3)
    assert info.value.field == "plant.engine"


@pytest.mark.hostile_cli
def test_the_cli_runs_the_demo_and_the_wall_on_drake_and_refuses_another_surface_in_one_line(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "cyclic_arm.cli", "demo", "--plant", "drake", "--cycles", "2"],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode in (0, 3), proc.stderr
    proc = subprocess.run([sys.executable, "-m", "cyclic_arm.cli", "run", "examples/scenarios/wall_two_link.toml",
                           "--plant", "drake", "--cycles", "1", "--out", str(tmp_path / "wall")],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode in (0, 3), proc.stderr
    sphere = tmp_path / "sphere.toml"
    text = open("examples/scenarios/wall_two_link_drake.toml").read()
    text = re.sub(r"\nnormal = .*\noffset = .*\n", "\n", text.replace('kind = "plane"', 'kind = "sphere"'))
    sphere.write_text(text.replace('kind = "sphere"', 'kind = "sphere"\ncenter = [0.0, 0.0, 0.0]\nradius = 0.6'))
    proc = subprocess.run([sys.executable, "-m", "cyclic_arm.cli", "run", str(sphere), "--cycles", "1"],
                          capture_output=True, text=True, timeout=600)
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(lines) == 1 and "drake" in lines[0] and "plane only" in lines[0], lines


def test_a_payload_on_drake_is_the_loaded_pinocchio_model(ur5):
    """0.5 kg on tool0: the load check passes against with_payload's model, and fails against the nominal one."""
    pay = ca.Payload("tool0", 0.5, (0.0, 0.0, 0.05))
    engine = DrakeEngine(ur5, damping=1e3, dt=1e-3, payload=pay)  # checked at load against with_payload(ur5)
    q = np.array([0.3, -1.1, 0.9, -0.4, 0.6, 0.2])
    loaded = ca.with_payload(ur5, pay)
    np.testing.assert_allclose(engine.holding_torque(q), loaded.nonlinear_effects(q, np.zeros(6)), atol=1e-9)
    assert np.max(np.abs(engine.holding_torque(q) - ur5.nonlinear_effects(q, np.zeros(6)))) > 0.1

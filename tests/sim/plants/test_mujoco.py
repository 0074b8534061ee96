"""MuJoCo as the plant: loaded from the same URDF, checked against Pinocchio, driven through the servo API."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from problems import PANDA_POINTS, ROOT, UR5_POINTS

import cyclic_arm as ca
from cyclic_arm import RunOptions, simulate
from cyclic_arm.cli.app import main
from cyclic_arm.robot import load_robot
from cyclic_arm.scenario import load_scenario, run_scenario, with_plant

mujoco = pytest.importorskip("mujoco")


def test_mujoco_inertia_and_gravity_equal_pinocchios(ur5):
    """B(q) and g(q) of the two engines, compared here independently of the load check."""
    import pinocchio as pin

    plant = ca.MuJoCoPlant().engine(ur5, damping=1e3, dt=1e-3)
    rng = np.random.default_rng(5)
    full = np.zeros((6, 6))
    for q in rng.uniform(-2.0, 2.0, (4, 6)):
        plant.reset(q, np.zeros(6))
        mujoco.mj_fullM(plant.model, plant.data, full)
        b = pin.crba(ur5.model, ur5.model.createData(), q)
        b = np.triu(b) + np.triu(b, 1).T
        np.testing.assert_allclose(full[np.ix_(plant.vi, plant.vi)], b, rtol=0, atol=1e-9)
        gravity = pin.computeGeneralizedGravity(ur5.model, ur5.model.createData(), q)
        np.testing.assert_allclose(plant.holding_torque(q), gravity, rtol=0, atol=1e-9)


@pytest.mark.hostile_api
def test_a_model_that_differs_from_pinocchios_is_refused(two_link):
    heavy = load_robot("two_link_paper")
    heavy.model.inertias[2].mass *= 1.5  # Pinocchio's model no longer matches the URDF MuJoCo reads
    with pytest.raises(ca.RobotModelError, match="MuJoCo's model of 'two_link_paper' differs from Pinocchio's"):
        ca.MuJoCoPlant().engine(heavy, damping=1e3, dt=1e-3)


@pytest.mark.slow
def test_default_scenario_with_its_disturbance_on_mujoco():
    res = run_scenario(with_plant(load_scenario("two_link_paper"), "mujoco"))
    assert res.meta["plant"] == "mujoco" and res.cycles == 40
    assert res.errors["position"][0].max() > 1e-2 and res.final()["position"] < 1e-6


@pytest.mark.slow
@pytest.mark.parametrize(("arm", "points"), [("ur5", UR5_POINTS), ("panda", PANDA_POINTS)])
def test_ur5_and_panda_with_gravity_internal_state_law(request, arm, points):
    robot = request.getfixturevalue(arm)
    ctrl = ca.CyclicController(ca.Cycle(points, [1.0, 1.0, 1.0]), law="internal-state")
    res = simulate(robot, ctrl, RunOptions(cycles=30, initial_offset=np.full(robot.nv, 0.02)), plant="mujoco")
    assert np.linalg.norm(robot.model.gravity.linear) > 9.0
    assert not res.diverged and res.final()["position"] < 1e-8


@pytest.mark.slow
def test_the_example_loop_and_the_cli_give_the_same_errors(tmp_path):
    proc = subprocess.run([sys.executable, str(ROOT / "examples" / "mujoco_servo.py"), "--cycles", "6"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    lines = proc.stdout.strip().splitlines()
    assert lines[-1].startswith("final position error ") and lines[-1].endswith(" rad")
    example = [float(line.split("position error ")[1].split()[0]) for line in lines[:-1]]
    assert main(["demo", "--plant", "mujoco", "--cycles", "6", "--out", str(tmp_path)]) == 0
    import json

    cli = np.array(json.loads((tmp_path / "summary.json").read_text())["errors"]["position"]).max(axis=1)
    np.testing.assert_allclose(example, cli, rtol=1e-3, atol=1e-12)  # the example prints 4 digits
    assert json.loads((tmp_path / "summary.json").read_text())["plant"] == "mujoco"


@pytest.mark.hostile_cli
def test_bad_plant_inputs_exit_2_with_one_line(tmp_path, capsys, monkeypatch):
    assert main(["demo", "--plant", "bullet", "--cycles", "1"]) == 2
    wall = (ROOT / "examples" / "scenarios" / "wall_two_link.toml").read_text()
    sphere = wall
    for old, new in (('kind = "plane"', 'kind = "sphere"'), ("normal = [-1.0, 0.0, 0.0]", "center = [0.0, 0.0, 0.0]"),
                     ("offset = -0.6", "radius = 0.7"), ("seed = [-1.0, 1.9]", ""),
                     ("positions = [[0.3, 0.0], [0.6, 0.0], [0.45, 0.0]]",
                      "points = [[0.2, 1.0], [0.3, 1.0], [0.25, 1.0]]")):
        sphere = sphere.replace(old, new)
    (tmp_path / "sphere.toml").write_text(sphere)
    assert main(["run", str(tmp_path / "sphere.toml"), "--plant", "mujoco"]) == 2
    path = tmp_path / "s.toml"
    path.write_text((ROOT / "cyclic_arm" / "scenarios" / "two_link_paper.toml").read_text() + '\n[plant]\nengine = 3\n')
    assert main(["run", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["error: --plant: unknown engine 'bullet'; valid: pinocchio, pinocchio-ticks, mujoco, drake",
                   "error: --plant: the mujoco plant models a [constraint] plane only, not a sphere",
                   "error: plant.engine: must be a non-empty string, got 3"]
    monkeypatch.setitem(sys.modules, "mujoco", None)  # as if it were not installed
    assert main(["demo", "--plant", "mujoco", "--cycles", "1"]) == 2
    assert "pip install 'cyclic_arm[mujoco]'" in capsys.readouterr().err


@pytest.mark.hostile_cli
def test_a_urdf_mujoco_cannot_load_is_refused(tmp_path, capsys):
    text = (ROOT / "urdf" / "two_link_paper.urdf").read_text()
    bad = text.replace('ixx="0.0857" ixy="0" ixz="0" iyy="0.0857" iyz="0" izz="0.14285466"',
                       'ixx="-0.05" ixy="0" ixz="0" iyy="0.0857" iyz="0" izz="0.14285466"')  # not positive
    assert bad != text
    (tmp_path / "arm.urdf").write_text(bad)
    scenario = (ROOT / "cyclic_arm" / "scenarios" / "two_link_paper.toml").read_text().replace(
        'name = "two_link_paper"', 'urdf = "arm.urdf"')
    (tmp_path / "s.toml").write_text(scenario + '\n[plant]\nengine = "mujoco"\n')
    assert main(["run", str(tmp_path / "s.toml"), "--cycles", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: plant.engine: MuJoCo cannot load the URDF")
    assert "positive eigenvalues" in err[0]


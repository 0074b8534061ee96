"""Cycles given in task space: parsed, solved, run to convergence, recorded and refused with one line."""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest
from problems import SCENARIOS

from cyclic_arm import ConfigError, CyclicArmError
from cyclic_arm.cli.app import main
from cyclic_arm.scenario import parse_scenario, run_scenario

UR5 = """
[robot]
name = "ur5"
gravity = true

[cycle]
frame = "tool0"
positions = [[0.4, 0.2, 0.3], [0.3, -0.2, 0.45], [0.5, 0.0, 0.2]]
seed = [0.0, -1.2, 1.0, -0.5, 0.3, 0.0]
durations = [1.0, 1.0, 1.0]

[simulation]
cycles = 40
initial_offset = [0.02, 0.02, 0.02, 0.02, 0.02, 0.02]
"""

PANDA = """
[robot]
name = "panda"
locked_joints = ["panda_finger_joint1", "panda_finger_joint2"]

[cycle]
frame = "panda_hand_tcp"
positions = [[0.5, 0.0, 0.4], [0.4, 0.25, 0.35], [0.45, -0.2, 0.55]]
orientations = [[3.141592653589793, 0.0, 0.0], [3.141592653589793, 0.2, 0.3], [3.141592653589793, -0.2, -0.3]]
seed = [0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.8]
durations = [1.0, 1.0, 1.0]

[controller]
law = "internal-state"

[simulation]
cycles = 40
initial_offset = [0.02, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
"""


def _frame(model, q, frame):
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    return data.oMf[model.getFrameId(frame)]


@pytest.mark.slow
def test_ur5_tool_positions_converge(ur5):
    sc = parse_scenario(UR5)
    for q, p in zip(sc.cycle.points, sc.task.targets, strict=True):
        assert np.linalg.norm(_frame(ur5.model, q, "tool0").translation - p) < 1e-6
    res = run_scenario(sc)
    assert not res.diverged and res.final()["position"] < 1e-6
    assert res.summary()["joint_points"] == sc.cycle.points.tolist()
    assert res.meta["task_space"]["frame"] == "tool0" and max(res.meta["task_space"]["residuals"]) < 1e-6


@pytest.mark.slow
def test_panda_poses_with_orientations_converge(panda):
    sc = parse_scenario(PANDA)
    for q, p, rpy in zip(sc.cycle.points, sc.task.targets, sc.task.orientations, strict=True):
        m = _frame(panda.model, q, "panda_hand_tcp")
        assert np.linalg.norm(m.translation - p) < 1e-6
        assert np.linalg.norm(pin.log3(m.rotation.T @ pin.rpy.rpyToMatrix(*rpy))) < 1e-6
    res = run_scenario(sc)
    assert not res.diverged and res.final()["position"] < 1e-6


def test_the_wall_example_is_given_as_tip_heights(two_link):
    text = (SCENARIOS / "wall_two_link.toml").read_text()
    assert "positions = [[0.3, 0.0], [0.6, 0.0], [0.45, 0.0]]" in text
    sc = parse_scenario(text)
    res = run_scenario(sc, cycles=40)
    for q, h in zip(res.joint_points, (0.3, 0.6, 0.45), strict=True):  # the points the controller used
        p = _frame(two_link.model, q, "tip").translation
        assert abs(p[1] - h) < 1e-6 and abs(p[0] - 0.6) < 1e-9
    assert res.final()["force"] < 1e-9 and res.final()["tangent"] < 1e-8


@pytest.mark.parametrize(("edit", "field", "message"), [
    (("positions = [", "points = [[0.0, 0.0, 0.0, 0.0, 0.0, 0.0]]\npositions = ["), "cycle", "exactly one of"),
    (('frame = "tool0"\n', ""), "cycle.frame", "missing key"),
    (('frame = "tool0"', 'frame = "nope"'), "cycle.frame", "unknown frame 'nope'"),
    (("[[0.4, 0.2, 0.3], [0.3, -0.2, 0.45], [0.5, 0.0, 0.2]]", "[[0.4, 0.2], [0.3, -0.2], [0.5, 0.0]]"),
     "cycle.positions[0]", "plane coordinates"),
    (("[0.5, 0.0, 0.2]]", "[5.0, 0.0, 0.2]]"), "cycle.positions[2]", r"unreachable: the closest 'tool0' gets is"),
    (("seed = [0.0, -1.2, 1.0, -0.5, 0.3, 0.0]", "seed = [0.0]"), "cycle.seed", "must be 6 finite"),
    (("[0.4, 0.2, 0.3], ", "[0.4, 0.2, 0.3, 1.0], "), "cycle.positions[0]", "must have 2 or 3 entries"),
])
@pytest.mark.hostile_api
def test_bad_task_space_cycles_are_refused(edit, field, message):
    with pytest.raises(CyclicArmError, match=message) as err:
        parse_scenario(UR5.replace(*edit))
    assert err.value.field == field


@pytest.mark.hostile_api
def test_orientations_must_match_the_positions():
    with pytest.raises(ConfigError, match="one entry per position") as err:
        parse_scenario(PANDA.replace("[3.141592653589793, -0.2, -0.3]]", "]").replace("0.3], ]", "0.3]]"))
    assert err.value.field == "cycle.orientations"


@pytest.mark.hostile_api
def test_a_point_off_the_wall_is_refused():
    text = (SCENARIOS / "wall_two_link.toml").read_text()
    with pytest.raises(ConfigError, match=r"is 0\.01 m off the plane") as err:
        parse_scenario(text.replace("[[0.3, 0.0], [0.6, 0.0], [0.45, 0.0]]",
                                    "[[0.6, 0.3, 0.0], [0.61, 0.6, 0.0], [0.6, 0.45, 0.0]]"))
    assert err.value.field == "cycle.positions[1]"


@pytest.mark.hostile_cli
def test_cli_unreachable_point_exits_2_with_the_residual(tmp_path, capsys):
    path = tmp_path / "far.toml"
    path.write_text(UR5.replace("[0.5, 0.0, 0.2]]", "[5.0, 0.0, 0.2]]"))
    assert main(["run", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: cycle.positions[2]: point 3 at [5.0, 0.0, 0.2] m is")
    assert " m away" in err[0]


def test_cli_check_prints_the_joint_points_next_to_the_positions(tmp_path, capsys):
    path = tmp_path / "ur5.toml"
    path.write_text(UR5)
    assert main(["check", str(path)]) == 0
    out = capsys.readouterr().out
    assert "task-space cycle of 'tool0'" in out and "(0.4000, 0.2000, 0.3000)" in out
    assert "manipulability of 'tool0'" in out


def test_cli_summary_records_the_joint_points(tmp_path):
    path = tmp_path / "ur5.toml"
    path.write_text(UR5.replace("cycles = 40", "cycles = 2"))
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 0
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert np.shape(summary["joint_points"]) == (3, 6) and summary["nv"] == 6
    assert summary["task_space"]["positions"][0] == [0.4, 0.2, 0.3]

"""Robots that cannot be used: one line on stderr, exit 2; ``robots`` says which names load."""

from __future__ import annotations

import pytest

import cyclic_arm as ca
from cyclic_arm.cli.app import main
from cyclic_arm.errors import RobotModelError

CYCLE = '[cycle]\npoints = [[0.0], [0.1]]\ndurations = [1.0, 1.0]\n'


def _one_error_line(capfd) -> str:
    err = capfd.readouterr().err  # capfd also sees what C++ writes on file descriptor 2
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith("error: ")
    return lines[0]


@pytest.mark.hostile_cli
def test_malformed_urdf_gives_one_line_without_urdfdom_output(tmp_path, capfd):
    (tmp_path / "bad.urdf").write_text(
        '<robot name="bad"><link name="a"/><link name="b"/>'
        '<joint name="j" type="revolute"><parent link="a"/><child link="b"/></joint></robot>')
    (tmp_path / "s.toml").write_text('[robot]\nurdf = "bad.urdf"\n' + CYCLE)
    assert main(["check", str(tmp_path / "s.toml")]) == 2
    line = _one_error_line(capfd)
    assert "robot.urdf" in line and "joint.cpp" not in line
    assert "limits" in line  # urdfdom's reason, folded into our message


@pytest.mark.hostile_api
def test_stderr_still_works_after_a_parse_failure(tmp_path, capfd):
    (tmp_path / "bad.urdf").write_text("<robot name='x'><joint name='j' type='revolute'/></robot>")
    with pytest.raises(RobotModelError):
        ca.load_robot(str(tmp_path / "bad.urdf"))
    import os

    os.write(2, b"still here\n")
    assert "still here" in capfd.readouterr().err


@pytest.mark.parametrize(("name", "extra", "field"), [
    ("cassie", "", "robot.name"),
    ("so100", 'locked_joints = ["root_joint"]\n', "robot.locked_joints"),
])
@pytest.mark.hostile_cli
def test_unusable_example_robots_exit_2_with_one_line(tmp_path, capfd, name, extra, field):
    (tmp_path / "s.toml").write_text(f'[robot]\nname = "{name}"\n{extra}' + CYCLE)
    assert main(["check", str(tmp_path / "s.toml")]) == 2
    assert _one_error_line(capfd).startswith(f"error: {field}:")


def test_robots_separates_the_arms_that_load_from_the_refused(capsys):
    assert main(["robots"]) == 0
    out = capsys.readouterr().out
    loads = next(ln for ln in out.splitlines() if ln.startswith("example-robot-data (fixed"))
    locked = next(ln for ln in out.splitlines() if ln.startswith("example-robot-data, with joints locked"))
    refused = next(ln for ln in out.splitlines() if ln.startswith("refused"))
    for arm in ("ur5", "ur10", "kinova", "double_pendulum_continuous"):
        assert f" {arm}," in loads + ","
        ca.load_robot(arm)  # listed as loading: it does
    assert "panda (lock panda_finger_joint1, panda_finger_joint2: mimic joints)" in locked
    ca.load_robot("panda", locked_joints=["panda_finger_joint1", "panda_finger_joint2"])
    with pytest.raises(RobotModelError):
        ca.load_robot("panda")  # its finger joint2 mimics joint1: never run as independent
    for legged in ("anymal", "talos", "solo12"):
        assert legged not in loads.split(": ", 1)[1].split(", ")
        assert f"{legged} (floating base)" in refused
    assert "cassie (SDF model)" in refused and "continuous" not in refused
    with pytest.raises(RobotModelError):
        ca.load_robot("solo12")  # listed as refused: it is

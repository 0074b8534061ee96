"""What a new user trips on when loading an arm: locked-joint typos and types, file names, xacro files."""

from __future__ import annotations

import pytest
from problems import PANDA_FINGERS

import cyclic_arm as ca
from cyclic_arm.cli.app import main
from cyclic_arm.errors import ConfigError, RobotModelError, RobotNotFound

#: One link on a revolute joint, in a file whose stem ("model") is not the robot's name.
ONE_LINK = """<robot name="{name}"{ns}>
  <link name="base"/>
  <link name="l1"><inertial><origin xyz="0.2 0 0"/><mass value="1"/>
    <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="10" velocity="2"/></joint>
</robot>
"""

#: A xacro source: a property and a macro that xacro would expand into link l1.
XACRO = """<?xml version="1.0"?>
<robot name="xarm" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:property name="l" value="0.5"/>
  <xacro:macro name="body" params="name">
    <link name="${name}"><inertial><origin xyz="0 0 ${l/2}"/><mass value="1"/>
      <inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial></link>
  </xacro:macro>
  <link name="base"/>
  <xacro:body name="l1"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="10" velocity="1"/></joint>
</robot>
"""

CYCLE = "[cycle]\npoints = [[0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.8], [0.5, 0.0, 0.3, -1.6, 0.2, 1.6, 0.5]]\n" \
        "durations = [1.0, 1.0]\n"


@pytest.mark.hostile_api
def test_a_misspelt_locked_joint_is_named_before_the_mimic_pairing():
    with pytest.raises(RobotNotFound) as err:
        ca.load_robot("panda", locked_joints=["panda_finger_joint1", "panda_finger_joint_2"])
    assert err.value.field == "robot.locked_joints"
    assert "unknown joint 'panda_finger_joint_2'" in err.value.message
    assert "mimic" not in err.value.message
    assert "panda_finger_joint2" in err.value.message  # the valid names are listed


@pytest.mark.hostile_cli
def test_a_misspelt_locked_joint_in_a_scenario_is_one_line(tmp_path, capfd):
    (tmp_path / "s.toml").write_text(
        '[robot]\nname = "panda"\nlocked_joints = ["panda_finger_joint1", "panda_finger_joint_2"]\n' + CYCLE)
    assert main(["check", str(tmp_path / "s.toml")]) == 2
    lines = [ln for ln in capfd.readouterr().err.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: robot.locked_joints: ")
    assert "unknown joint 'panda_finger_joint_2'" in lines[0]


@pytest.mark.parametrize("locked", ["joint1", "panda_finger_joint1", b"panda_finger_joint1"])
@pytest.mark.hostile_api
def test_locked_joints_given_as_one_string_is_refused(locked):
    with pytest.raises(ConfigError) as err:
        ca.load_robot("panda", locked_joints=locked)
    assert err.value.field == "robot.locked_joints"
    assert "list" in err.value.message and "\n" not in str(err.value)


@pytest.mark.parametrize(("locked", "field"), [(5, "robot.locked_joints"), (["j1", 3], "robot.locked_joints[1]")])
@pytest.mark.hostile_api
def test_locked_joints_that_are_not_names_are_refused(locked, field):
    with pytest.raises(ConfigError) as err:
        ca.load_robot("two_link_paper", locked_joints=locked)
    assert err.value.field == field


def test_locked_joints_none_means_no_locked_joint():
    robot = ca.load_robot("two_link_paper", locked_joints=None)
    assert robot.nv == 2 and robot.locked_joints == ()


def test_the_fingers_still_lock_in_any_order(panda):
    reordered = ca.load_robot("panda", locked_joints=PANDA_FINGERS[::-1])
    assert reordered.nv == panda.nv == 7


def test_an_arm_from_a_urdf_file_is_named_after_its_robot_tag(tmp_path):
    path = tmp_path / "model.urdf"
    path.write_text(ONE_LINK.format(name="lbr_iiwa_14_r820", ns=""))
    assert ca.load_robot(path).name == "lbr_iiwa_14_r820"


def test_an_empty_robot_name_falls_back_to_the_file_stem(tmp_path):
    path = tmp_path / "model.urdf"
    path.write_text(ONE_LINK.format(name="", ns=""))
    assert ca.load_robot(path).name == "model"


def test_bundled_and_example_names_are_kept():
    assert ca.load_robot("two_link_paper").name == "two_link_paper"
    # double_pendulum_continuous's URDF calls itself "2dof_planar": the name asked for is kept
    assert ca.load_robot("double_pendulum_continuous").name == "double_pendulum_continuous"


@pytest.mark.parametrize("fname", ["arm.urdf.xacro", "arm.xacro", "arm.urdf"])
@pytest.mark.hostile_api
def test_a_xacro_file_says_to_expand_it_first(tmp_path, fname):
    path = tmp_path / fname
    path.write_text(XACRO)
    with pytest.raises(RobotModelError) as err:
        ca.load_robot(path)
    assert err.value.field == "robot.urdf"
    text = err.value.message
    assert "xacro" in text and "expand" in text and "\n" not in text
    assert f"xacro {path}" in text  # the command to run


@pytest.mark.hostile_api
def test_a_xacro_file_named_without_a_directory_is_read_as_a_file(tmp_path, monkeypatch):
    (tmp_path / "arm.urdf.xacro").write_text(XACRO)
    monkeypatch.chdir(tmp_path)
    with pytest.raises(RobotModelError, match="expand"):
        ca.load_robot("arm.urdf.xacro")


def test_an_expanded_urdf_that_keeps_the_xacro_namespace_loads(tmp_path):
    # xacro's output keeps the xmlns:xacro declaration: the declaration alone is no xacro source
    path = tmp_path / "expanded.urdf"
    path.write_text(ONE_LINK.format(name="expanded", ns=' xmlns:xacro="http://www.ros.org/wiki/xacro"')
                    .replace("<robot", "<!-- generated by <xacro:macro> expansion -->\n<robot", 1))
    robot = ca.load_robot(path)
    assert robot.nv == 1 and robot.name == "expanded"


@pytest.mark.hostile_cli
def test_a_xacro_scenario_is_one_line_exit_2(tmp_path, capfd):
    (tmp_path / "arm.urdf.xacro").write_text(XACRO)
    (tmp_path / "s.toml").write_text('[robot]\nurdf = "arm.urdf.xacro"\n[cycle]\npoints = [[0.0], [0.1]]\n'
                                     "durations = [1.0, 1.0]\n")
    assert main(["check", str(tmp_path / "s.toml")]) == 2
    lines = [ln for ln in capfd.readouterr().err.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: robot.urdf: ")
    assert "is a xacro file" in lines[0] and "expand" in lines[0]

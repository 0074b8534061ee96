"""Points that look like degrees: a revolute joint's cycle spanning more than a turn gets one warning."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import cyclic_arm as ca
from cyclic_arm.sim.run import prepare_run


@pytest.fixture(scope="module")
def pendulum():
    """Two continuous joints: no limit refuses a point, so only the hint can catch degrees."""
    return ca.load_robot("double_pendulum_continuous")


def _prepared(robot, points):
    ctrl = ca.CyclicController(ca.Cycle(points=points, durations=[1.0] * len(points)))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        prepare_run(robot, ctrl, ca.RunOptions(cycles=1))
    return [w for w in caught if issubclass(w.category, ca.UnitsWarning)]


@pytest.mark.parametrize("points, joint", [
    ([[0.0, 0.0], [8.6, 0.5], [1.0, 0.2]], 0),   # a point beyond 2π, as 8.6° would be typed
    ([[-4.0, 0.0], [4.0, 0.5], [0.0, 0.2]], 0),  # each within ±2π, the cycle spans 8 rad
    ([[0.0, 30.0], [0.0, 45.0], [0.0, 90.0]], 1),
    ([[0.0, 30.0], [9.0, 45.0], [0.0, 90.0]], 0),  # two joints look wrong: the first is named
])
def test_a_cycle_over_a_turn_on_a_revolute_joint_asks_about_degrees(pendulum, points, joint):
    caught = _prepared(pendulum, points)
    assert len(caught) == 1  # one warning, however many points or joints look wrong
    text = str(caught[0].message)
    assert f"joint {pendulum.joint_names[joint]!r}" in text and "degrees" in text
    column = np.array(points)[:, joint]
    assert f"from {column.min():g} to {column.max():g} rad" in text


def test_a_cycle_within_a_turn_is_silent(pendulum):
    assert _prepared(pendulum, [[0.0, 0.0], [3.0, -3.0], [-3.0, 3.1]]) == []  # spans 6 rad and 6.1 rad < 2π


def test_prismatic_joints_are_never_taken_for_degrees(tmp_path):
    urdf = tmp_path / "slider.urdf"
    urdf.write_text("""<robot name="slider"><link name="base"/>
<link name="cart"><inertial><mass value="2"/>
<inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial></link>
<joint name="slide" type="prismatic"><parent link="base"/><child link="cart"/><axis xyz="1 0 0"/>
<limit lower="-100" upper="100" effort="100" velocity="10"/></joint></robot>""")
    assert _prepared(ca.load_robot(str(urdf)), [[0.0], [50.0], [-40.0]]) == []  # metres, not radians


def test_the_cli_prints_the_hint_as_one_warning_line(tmp_path, capsys):
    from cyclic_arm.cli import main

    path = tmp_path / "degrees.toml"
    path.write_text('[robot]\nname = "double_pendulum_continuous"\n[cycle]\n'
                    "points = [[0.0, 0.0], [30.0, 45.0], [10.0, 20.0]]\ndurations = [1.0, 1.0, 1.0]\n"
                    "[simulation]\ncycles = 1\n")
    assert main(["run", str(path)]) == 0  # legal, so it runs
    err = [line for line in capsys.readouterr().err.splitlines() if "degrees" in line or "Warning" in line]
    assert len(err) == 1 and err[0].startswith("warning: the cycle takes joint 'joint1' from 0 to 30 rad"), err

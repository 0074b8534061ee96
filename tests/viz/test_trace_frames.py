"""``[viz] frames`` and the default traces: every leaf of a branched arm is traced."""

import meshcat
import numpy as np
import pytest
import umsgpack

from cyclic_arm.cli.app import main
from cyclic_arm.errors import ConfigError
from cyclic_arm.scenario import load_scenario, load_scenario_robot
from cyclic_arm.viz.clips import CycleClip
from cyclic_arm.viz.recorder import SceneRecorder
from cyclic_arm.viz.scene import CycleScene, default_trace_frames, leaf_frames

#: A base, a revolute wrist and two revolute fingers on the wrist's link: the joint tree branches.
HAND = """<robot name="hand">
  <link name="base"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/>
  </inertial></link>
  <link name="palm"><inertial><origin xyz="0.2 0 0"/><mass value="1"/>
    <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0.2 0 0"/><geometry><box size="0.4 0.05 0.05"/></geometry></visual></link>
  <link name="finger_left"><inertial><origin xyz="0.1 0 0"/><mass value="0.2"/>
    <inertia ixx="0.001" iyy="0.001" izz="0.001" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0.1 0 0"/><geometry><box size="0.2 0.02 0.02"/></geometry></visual></link>
  <link name="finger_right"><inertial><origin xyz="0.1 0 0"/><mass value="0.2"/>
    <inertia ixx="0.001" iyy="0.001" izz="0.001" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0.1 0 0"/><geometry><box size="0.2 0.02 0.02"/></geometry></visual></link>
  <joint name="wrist" type="revolute"><parent link="base"/><child link="palm"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="50" velocity="5"/></joint>
  <joint name="left" type="revolute"><parent link="palm"/><child link="finger_left"/>
    <origin xyz="0.4 0.05 0"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="50" velocity="5"/></joint>
  <joint name="right" type="revolute"><parent link="palm"/><child link="finger_right"/>
    <origin xyz="0.4 -0.05 0"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="50" velocity="5"/></joint>
</robot>
"""

SCENARIO = """[robot]
urdf = "hand.urdf"
gravity = false
[cycle]
points = [[0.0, 0.3, -0.3], [0.5, -0.2, 0.2]]
durations = [1.0, 1.0]
{viz}
"""


@pytest.fixture
def hand(tmp_path):
    (tmp_path / "hand.urdf").write_text(HAND)
    return tmp_path


def _scene(robot, **kw):
    rec = SceneRecorder()
    samples = np.array([[0.0, 0.3, -0.3], [0.2, 0.1, -0.1], [0.5, -0.2, 0.2]])
    clip = CycleClip(cycle=1, t=np.array([0.0, 1.0, 2.0]), q=samples, samples=samples)
    scene = CycleScene(meshcat.Visualizer(window=rec), robot, [clip], samples[[0, 2]], **kw)
    objs = {c["path"]: c for c in map(umsgpack.unpackb, rec.scene_commands()) if c["type"] == "set_object"}
    return scene, objs, samples


def _line_points(obj):
    raw = obj["object"]["geometries"][0]["data"]["attributes"]["position"]["array"]
    return np.frombuffer(getattr(raw, "data", raw), dtype=np.float32).reshape(-1, 3)


def test_both_fingers_of_a_branched_arm_get_a_trace_by_default(hand):
    robot = load_scenario_robot(load_scenario(_write(hand, "")).robot)
    assert set(leaf_frames(robot)) == {"finger_left", "finger_right"}
    scene, objs, samples = _scene(robot, ee_frame="finger_left")
    assert scene.trace_frames == default_trace_frames(robot, "finger_left") == ["finger_left", "finger_right"]
    left, right = objs["/meshcat/cyclic_arm/traces/cycle1"], objs["/meshcat/cyclic_arm/traces/cycle1/finger_right"]
    # the fingertips' origins by hand: wrist angle a, finger angle b, knuckle at 0.4 m along the palm, ±0.05 m across
    for sign, obj in ((1.0, left), (-1.0, right)):
        xyz = _line_points(obj)
        for i, a in enumerate(samples[:, 0]):
            c, s = np.cos(a), np.sin(a)
            knuckle = np.array([0.4 * c - sign * 0.05 * s, 0.4 * s + sign * 0.05 * c, 0.0])
            np.testing.assert_allclose(xyz[i], knuckle, atol=1e-6)  # a link frame sits at its joint
        assert not np.allclose(xyz[0], xyz[-1])


def test_a_chain_traces_only_its_last_frame(two_link_robot):
    assert default_trace_frames(two_link_robot, "tip") == ["tip"]


def _write(folder, viz):
    path = folder / "hand.toml"
    path.write_text(SCENARIO.format(viz=viz))
    return str(path)


def test_viz_frames_choose_the_traces(hand):
    sc = load_scenario(_write(hand, '[viz]\nframes = ["palm", "finger_right"]'))
    assert sc.viz.frames == ("palm", "finger_right")
    robot = load_scenario_robot(sc.robot)
    _, objs, _ = _scene(robot, trace_frames=sc.viz.frames)
    assert "/meshcat/cyclic_arm/traces/cycle1" in objs and "/meshcat/cyclic_arm/traces/cycle1/finger_right" in objs
    assert not any(p.endswith("/finger_left") for p in objs if "/traces/" in p)


@pytest.mark.hostile_cli
def test_an_unknown_viz_frame_is_refused_naming_it(hand, capsys):
    with pytest.raises(ConfigError, match=r"viz\.frames\[1\]: unknown frame 'thumb'"):
        load_scenario(_write(hand, '[viz]\nframes = ["palm", "thumb"]'))
    out = hand / "x.html"
    assert main(["run", _write(hand, '[viz]\nframes = ["thumb"]'), "--cycles", "1", "--html", str(out)]) == 2
    err = capsys.readouterr().err
    assert "viz.frames[0]" in err and "'thumb'" in err and len(err.strip().splitlines()) == 1
    assert not out.exists()
    with pytest.raises(ConfigError, match=r"viz\.frames"):
        load_scenario(_write(hand, "[viz]\nframes = []"))

"""The viewers' markers sit at the cycle's joint points; a constrained CLI run draws its surface and force."""

import subprocess
import sys
import warnings

import numpy as np
import pytest
import umsgpack

from cyclic_arm.scenario import load_scenario, load_scenario_robot, run_scenario
from cyclic_arm.viz import animated_scene

EXAMPLES = "examples/scenarios"


def _commands(rec):
    return [umsgpack.unpackb(c) for c in rec.scene_commands()]


def _marker_positions(rec):
    """Marker index k (1-based) -> its position [m] in the scene, from the recorded set_transform commands."""
    out = {}
    for c in _commands(rec):
        path = c["path"]
        if c["type"] == "set_transform" and path.startswith("/meshcat/cyclic_arm/points/p") \
                and path.endswith("/marker"):
            k = int(path.split("/points/p")[1].split("/")[0])
            out[k] = np.array(c["matrix"]).reshape(4, 4).T[:3, 3]  # meshcat sends column-major 4x4
    return out


MUJOCO = pytest.mark.skipif(__import__("importlib").util.find_spec("mujoco") is None, reason="needs mujoco")


@pytest.mark.parametrize("file, frame", [("wall_two_link.toml", "tip"), ("panda_table.toml", "panda_hand_tcp"),
                                         pytest.param("wall_two_link_mujoco.toml", "tip", marks=MUJOCO)])
def test_html_markers_sit_at_the_frame_of_the_projected_joint_points(file, frame):
    sc = load_scenario(f"{EXAMPLES}/{file}")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = run_scenario(sc, cycles=2, record=True)
    robot = load_scenario_robot(sc.robot)
    assert res.joint_points is not None and res.joint_points.shape == (res.r, robot.nv)
    scene = animated_scene(robot, res, ee_frame=frame)
    got = _marker_positions(scene.recorder)
    assert sorted(got) == list(range(1, res.r + 1))
    # the markers stand on the surface: n'p = offset for the scenario's plane
    n = np.asarray(sc.constraint.geometry["normal"], float)
    n /= np.linalg.norm(n)
    errors = []
    for k, q in enumerate(res.joint_points):
        want = robot.frame_position(np.asarray(q, float), frame)
        errors.append(float(np.linalg.norm(got[k + 1] - want)))
        assert n @ got[k + 1] == pytest.approx(sc.constraint.geometry["offset"], abs=1e-6)
    print(f"{file}: largest marker error {max(errors):.3g} m")
    assert max(errors) < 1e-9


def test_live_scene_uses_the_same_markers(monkeypatch):
    """play_live builds its CycleScene from res.joint_points, like the HTML export."""
    from cyclic_arm.viz import live

    sc = load_scenario(f"{EXAMPLES}/wall_two_link.toml")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = run_scenario(sc, cycles=1, record=True)
    robot = load_scenario_robot(sc.robot)
    seen = {}

    class Stop(Exception):
        pass

    class FakeScene:
        def __init__(self, vis, robot, clips, points, **kw):
            seen.update(points=np.array(points), **kw)
            raise Stop

    class FakeServer:
        web_url, zmq_url = "http://127.0.0.1:0/static/", "tcp://127.0.0.1:0"

        def visualizer(self):
            class V:
                def delete(self):
                    pass
            return V()

    monkeypatch.setattr(live, "CycleScene", FakeScene)
    with pytest.raises(Stop):
        live.play_live(robot, res, wait=False, server=FakeServer(), ee_frame="tip", out=lambda line: None)
    np.testing.assert_array_equal(seen["points"], res.joint_points)
    assert seen["ee_frame"] == "tip"
    assert not np.allclose(res.joint_points, res.targets[:, : res.nv])  # the projection moved them


@pytest.mark.parametrize("file", ["wall_two_link.toml", pytest.param("wall_two_link_mujoco.toml", marks=MUJOCO)])
def test_cli_constrained_run_draws_the_wall_and_the_force_arrow(tmp_path, file):
    """On our rigid wall and on MuJoCo's contact alike: the page, and the five plots of a constrained run."""
    out, plots = tmp_path / "out.html", tmp_path / "plots"
    proc = subprocess.run([sys.executable, "-m", "cyclic_arm.cli", "run", f"{EXAMPLES}/{file}",
                           "--cycles", "2", "--html", str(out), "--plots", str(plots)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert sorted(p.name for p in plots.iterdir()) == ["convergence_force.png", "convergence_tangent.png",
                                                       "last_cycle_q.png", "last_cycle_tau.png", "last_cycle_v.png"]
    text = out.read_text()
    assert "MeshCat.Viewer" in text
    # the recorder's commands are base64 msgpack inside the page: decode them
    import base64
    import re

    block = text.split("var commands = [\n", 1)[1].split("\n];", 1)[0]
    blobs = re.findall(r'"([A-Za-z0-9+/=]+)"', block)
    cmds = [umsgpack.unpackb(base64.b64decode(b)) for b in blobs]
    assert cmds, "no scene commands found in the page"
    objects = {c["path"]: c for c in cmds if c["type"] == "set_object"}
    assert "/meshcat/cyclic_arm/constraint/surface" in objects
    assert "/meshcat/cyclic_arm/constraint/force" in objects
    # the surface is the wall x = 0.6 m: its pose's z axis is ±x and its origin on the plane
    surface = "/meshcat/cyclic_arm/constraint/surface"
    (pose,) = [c for c in cmds if c["type"] == "set_transform" and c["path"] == surface]
    m = np.array(pose["matrix"]).reshape(4, 4).T
    np.testing.assert_allclose(np.abs(m[:3, 2]), [1.0, 0.0, 0.0], atol=1e-12)
    assert m[0, 3] == pytest.approx(0.6, abs=1e-12)
    # the arrow is animated: its scale track follows the recorded normal force (5-10 N at 0.01 m/N)
    (anim,) = [c for c in cmds if c["type"] == "set_animation"]
    force_clip = next(a["clip"] for a in anim["animations"] if a["path"] == "/meshcat/cyclic_arm/constraint/force")
    scale = next(t for t in force_clip["tracks"] if t["name"] == ".scale")
    lengths = np.array([k["value"][1] for k in scale["keys"]])
    assert 0.02 < np.median(lengths) < 0.2

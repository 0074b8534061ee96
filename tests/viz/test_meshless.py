"""A run whose URDF lost its meshes is still drawn (HTML and live), with one warning line and shapes on its joints."""

from __future__ import annotations

import base64
import re
from pathlib import Path

import meshcat
import numpy as np
import pytest
import umsgpack
from problems import scenario_text

import cyclic_arm as ca
from cyclic_arm.cli.app import main
from cyclic_arm.robot.catalog import bundled_urdf
from cyclic_arm.viz import scene as scene_module
from cyclic_arm.viz.clips import cycle_clips
from cyclic_arm.viz.html import animated_scene
from cyclic_arm.viz.live import play_live
from cyclic_arm.viz.recorder import SceneRecorder
from cyclic_arm.viz.scene import CycleScene

#: The bundled arm's two link cylinders, each replaced by a mesh that is nowhere.
LINKS = {
    '<geometry><cylinder radius="0.025" length="0.3"/></geometry>': "package://nowhere/link1.stl",
    '<geometry><cylinder radius="0.02" length="0.7"/></geometry>': "package://nowhere/link2.stl",
}
#: A one-triangle OBJ [m], for collision meshes that exist.
OBJ = "v 0 0 0\nv 0.05 0 0\nv 0 0.05 0\nf 1 2 3\n"
VISUALS = "/meshcat/cyclic_arm/arm/visuals"
#: Lines the CLI itself may print on stderr during a run: the progress bar and a first native build.
PROGRESS = re.compile(r"^(.*\[[#.]*\] \d+/\d+ cycles|still compiling .*)$")


def meshless_urdf(path: Path, *, collision: bool = False, extra: str = "") -> Path:
    """The bundled two-link arm with its link visuals as missing meshes.

    With ``collision``, each link also gets a collision mesh ``meshes/<link>.obj`` that exists.
    ``extra`` is inserted before ``</robot>``.
    """
    text = bundled_urdf("two_link_paper").read_text().replace('<robot name="two_link_paper"', '<robot name="meshless"')
    assert '<robot name="meshless"' in text  # an arm loaded from a file takes its <robot name>
    for cylinder, mesh in LINKS.items():
        assert cylinder in text
        text = text.replace(cylinder, f'<geometry><mesh filename="{mesh}"/></geometry>')
    if collision:
        (path.parent / "meshes").mkdir(parents=True, exist_ok=True)
        for link in ("link1", "link2"):
            (path.parent / "meshes" / f"{link}.obj").write_text(OBJ)
            coll = f'<collision><geometry><mesh filename="meshes/{link}.obj"/></geometry></collision>'
            text = text.replace(f'<link name="{link}">', f'<link name="{link}">{coll}')
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text.replace("</robot>", f"{extra}</robot>"))
    return path


def _scenario(tmp_path: Path, urdf: Path) -> str:
    path = tmp_path / "s.toml"
    path.write_text(scenario_text(cycles=1).replace('name = "two_link_paper"', f'urdf = "{urdf}"'))
    return str(path)


def _embedded(page: Path) -> bytes:
    """The page's meshcat commands, decoded (they are embedded as base64 strings)."""
    found = [s for s in re.findall(r'"([A-Za-z0-9+/]{16,}={0,2})"', page.read_text()) if len(s) % 4 == 0]
    return b"".join(base64.b64decode(s) for s in found)


def _commands(rec: SceneRecorder) -> list[dict]:
    return [umsgpack.unpackb(c) for c in rec.scene_commands()]


def _pose(rec: SceneRecorder, path: str) -> np.ndarray:
    """The 4x4 pose [m] last set on ``path`` (meshcat sends matrices column-major)."""
    (cmd,) = [c for c in _commands(rec) if c["type"] == "set_transform" and c["path"] == path]
    return np.array(cmd["matrix"]).reshape(4, 4).T


@pytest.mark.parametrize(("collision", "drawn"), [(False, "capsules and spheres"), (True, "collision geometry")])
def test_cli_html_of_a_meshless_urdf_writes_the_page_with_one_warning_line(tmp_path, capsys, collision, drawn):
    urdf = meshless_urdf(tmp_path / "d" / "meshless.urdf", collision=collision)
    out = tmp_path / "out.html"
    assert main(["run", _scenario(tmp_path, urdf), "--html", str(out)]) == 0
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip() and not PROGRESS.match(line)]
    assert len(lines) == 1, err
    (warning,) = lines
    assert warning.startswith("warning: robot 'meshless': visual mesh 'package://nowhere/link1.stl' (and 1 more)")
    assert f"drawing {'its ' if collision else ''}{drawn}" in warning
    assert out.is_file() and out.stat().st_size > 800_000
    page = _embedded(out)
    if collision:
        assert b"link1_0" in page and b"shape_joint2_to_tip" not in page
    else:
        assert b"shape_joint2_to_tip" in page and b"shape_joint1" in page


@pytest.mark.hostile_cli
def test_cli_still_refuses_a_mesh_outside_the_roots_of_a_meshless_urdf(tmp_path, capsys):
    secret = tmp_path / "elsewhere" / "secret.obj"
    secret.parent.mkdir(parents=True)
    secret.write_text(OBJ)
    extra = f'<link name="stray"><visual><geometry><mesh filename="file://{secret}"/></geometry></visual></link>'
    extra += '<joint name="stray_joint" type="fixed"><parent link="tip"/><child link="stray"/></joint>'
    urdf = meshless_urdf(tmp_path / "d" / "meshless.urdf", extra=extra)
    out = tmp_path / "out.html"
    assert main(["run", _scenario(tmp_path, urdf), "--html", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: robot.package_dirs: ") and str(secret) in err
    assert not out.exists()


@pytest.fixture
def meshless_robot(tmp_path):
    return ca.load_robot(str(meshless_urdf(tmp_path / "d" / "meshless.urdf")))


def test_scene_shapes_sit_where_forward_kinematics_puts_the_links(meshless_robot, short_run, capsys):
    rec = SceneRecorder()
    clips = cycle_clips(short_run, (1,), fps=10.0)
    scene = CycleScene(meshcat.Visualizer(window=rec), meshless_robot, clips, short_run.targets[:, :2])
    assert scene.visual_fallback is not None and scene.visual_fallback.drawn == "shapes"
    assert capsys.readouterr().err.count("warning: ") == 1
    for q in clips[0].q[:: max(1, len(clips[0].q) // 5)]:
        scene.show(q)
        joint2, tip = (meshless_robot.frame_position(q, f) for f in ("joint2", "tip"))
        link = _pose(rec, f"{VISUALS}/shape_joint2_to_tip")
        np.testing.assert_allclose(link[:3, 3], 0.5 * (joint2 + tip), atol=1e-12)
        np.testing.assert_allclose(link[:3, 2], (tip - joint2) / np.linalg.norm(tip - joint2), atol=1e-12)
        np.testing.assert_allclose(_pose(rec, f"{VISUALS}/shape_joint2")[:3, 3], joint2, atol=1e-12)
    # the drawn capsule is as long as the link: its mesh spans ±(length/2 + radius) along its z axis
    (obj,) = [c for c in _commands(rec) if c["type"] == "set_object" and c["path"] == f"{VISUALS}/shape_joint2_to_tip"]
    geometry = obj["object"]["geometries"][0]
    position = geometry["data"]["attributes"]["position"]["array"]  # a msgpack extension holding float32s
    assert position.type == 0x17
    z = np.frombuffer(position.data, np.float32).reshape(-1, 3)[:, 2]
    radius = next(o.geometry.radius for o in scene.arm.visual_model.geometryObjects if o.name == "shape_joint2_to_tip")
    length = np.linalg.norm(
        meshless_robot.frame_position(clips[0].q[0], "tip") - meshless_robot.frame_position(clips[0].q[0], "joint2")
    )
    assert z.max() == pytest.approx(0.5 * length + radius, rel=1e-6)
    assert z.min() == pytest.approx(-0.5 * length - radius, rel=1e-6)


def test_html_animation_moves_the_shapes_with_the_arm(meshless_robot, short_run):
    scene = animated_scene(meshless_robot, short_run, cycles=(1,), fps=10.0)
    (anim,) = [c for c in _commands(scene.recorder) if c["type"] == "set_animation"]
    tracks = {a["path"]: a["clip"]["tracks"] for a in anim["animations"]}
    keys = next(t for t in tracks[f"{VISUALS}/shape_joint2"] if t["name"] == ".position")["keys"]
    clip = scene.scene.clips[0]
    assert len(keys) == len(clip.q)
    got = np.array([k["value"] for k in keys])
    want = np.array([meshless_robot.frame_position(q, "joint2") for q in clip.q])
    np.testing.assert_allclose(got, want, atol=1e-12)
    assert np.ptp(want, axis=0).max() > 0.05  # the elbow moves, so a shape left at rest would fail


def test_live_viewer_draws_the_shapes_and_warns_once(meshless_robot, short_run, capsys):
    class RecordingServer:
        """Stands in for a LiveServer: its visualizer records instead of sending."""

        web_url, zmq_url = "http://127.0.0.1:0/static/", "tcp://127.0.0.1:0"

        def __init__(self) -> None:
            self.recorder = SceneRecorder()

        def visualizer(self) -> meshcat.Visualizer:
            return meshcat.Visualizer(window=self.recorder)

    servers = [RecordingServer(), RecordingServer()]
    for server in servers:  # a second viewer of the same run in the same process does not repeat the warning
        play_live(
            meshless_robot, short_run, cycles=(1,), speed=1e6, wait=False, fps=5.0, server=server, out=lambda line: None
        )
    err = capsys.readouterr().err
    assert err.count("warning: ") == 1 and "drawing capsules and spheres" in err
    for server in servers:
        objects = {c["path"] for c in _commands(server.recorder) if c["type"] == "set_object"}
        assert {f"{VISUALS}/shape_joint1", f"{VISUALS}/shape_joint2", f"{VISUALS}/shape_joint2_to_tip"} <= objects


def test_the_warning_is_printed_once_per_urdf_and_process(monkeypatch, meshless_robot, tmp_path, capsys):
    monkeypatch.setattr(scene_module, "_REPORTED", set())
    other = ca.load_robot(str(meshless_urdf(tmp_path / "e" / "meshless.urdf")))
    scene_module.arm_geometry(meshless_robot)
    scene_module.arm_geometry(meshless_robot)
    scene_module.arm_geometry(other)  # another file: its own line
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 2 and str(tmp_path / "d") in lines[0] and str(tmp_path / "e") in lines[1]

import meshcat
import meshcat.animation as manim
import numpy as np
import pytest
import umsgpack

from cyclic_arm.errors import ConfigError, RobotNotFound
from cyclic_arm.viz.clips import cycle_clips
from cyclic_arm.viz.overlay import ConstraintOverlay
from cyclic_arm.viz.recorder import SceneRecorder
from cyclic_arm.viz.scene import CycleScene, camera_offset


@pytest.fixture(scope="module")
def scene(two_link_robot, short_run, two_link_scenario):
    rec = SceneRecorder()
    vis = meshcat.Visualizer(window=rec)
    clips = cycle_clips(short_run, (1, 4), fps=10.0)
    return CycleScene(vis, two_link_robot, clips, short_run.targets[:, :2]), rec


def _commands(rec):
    return [umsgpack.unpackb(c) for c in rec.scene_commands()]


def test_scene_has_arm_markers_and_traces(scene):
    _, rec = scene
    paths = {c["path"] for c in _commands(rec) if c["type"] == "set_object"}
    for name in ("base_link_0", "link1_0", "link1_1", "link2_0", "tip_0"):
        assert f"/meshcat/cyclic_arm/arm/visuals/{name}" in paths
    for k in (1, 2, 3):
        assert f"/meshcat/cyclic_arm/points/p{k}/marker" in paths
        assert f"/meshcat/cyclic_arm/points/p{k}/label" in paths
    assert {"/meshcat/cyclic_arm/traces/cycle1", "/meshcat/cyclic_arm/traces/cycle4"} <= paths


def test_markers_sit_at_the_forward_kinematics_of_the_points(scene, two_link_robot, short_run):
    _, rec = scene
    cmds = {c["path"]: c for c in _commands(rec) if c["type"] == "set_transform"}
    l1, l2 = 0.3, 0.7  # link lengths of the paper's arm [m]
    for k, q in enumerate(short_run.targets[:, :2]):
        m = np.array(cmds[f"/meshcat/cyclic_arm/points/p{k + 1}/marker"]["matrix"]).reshape(4, 4).T
        tip = [l1 * np.cos(q[0]) + l2 * np.cos(q[0] + q[1]), l1 * np.sin(q[0]) + l2 * np.sin(q[0] + q[1]), 0.0]
        np.testing.assert_allclose(m[:3, 3], tip, rtol=0, atol=1e-12)


def test_traces_follow_the_end_effector_of_each_recorded_sample(scene, two_link_robot):
    sc, rec = scene
    trace = next(c for c in _commands(rec) if c["path"] == "/meshcat/cyclic_arm/traces/cycle4")
    pos = trace["object"]["geometries"][0]["data"]["attributes"]["position"]
    raw = pos["array"]
    xyz = np.frombuffer(getattr(raw, "data", raw), dtype=np.float32).reshape(-1, 3)
    clip = sc.clips[1]
    assert xyz.shape == (clip.samples.shape[0], 3)
    for i in (0, 57, xyz.shape[0] - 1):
        np.testing.assert_allclose(xyz[i], two_link_robot.frame_position(clip.samples[i], "tip"), atol=1e-6)


def test_camera_frames_every_point(scene):
    sc, _ = scene
    pts = np.vstack([np.zeros((1, 3)), sc.point_xyz, *sc.traces])
    target, pos = sc.camera_target, sc.camera_position
    view = (target - pos) / np.linalg.norm(target - pos)
    for p in pts:  # each point lies inside the 75° vertical field of view, in front of the camera
        d = p - pos
        assert np.degrees(np.arccos(np.dot(d, view) / np.linalg.norm(d))) < 37.5
    assert pos[2] > target[2]  # looking down on the planar arm


def test_camera_offset_handles_degenerate_and_nonfinite_points():
    target, off = camera_offset(np.array([[0.0, 0.0, 0.0], [np.nan, 1.0, 0.0]]))
    assert np.all(np.isfinite(target)) and np.linalg.norm(off) > 0.1


def test_show_into_an_animation_frame_writes_tracks(scene):
    sc, _ = scene
    vis = sc.vis
    anim = manim.Animation(default_framerate=10)
    sc.show(np.array([0.0, 0.0]), frame=anim.at_frame(vis, 0))
    sc.show(np.array([0.5, -0.5]), frame=anim.at_frame(vis, 1))
    clip = anim.clips[vis["cyclic_arm/arm/visuals/link2_0"].path]
    track = clip.tracks["position"]
    assert track.frames == [0, 1]
    assert not np.allclose(track.values[0], track.values[1])


@pytest.mark.hostile_api
def test_unknown_end_effector_frame_lists_frames(two_link_robot, short_run, two_link_scenario):
    vis = meshcat.Visualizer(window=SceneRecorder())
    clips = cycle_clips(short_run)
    with pytest.raises(RobotNotFound, match=r"valid frames: .*tip"):
        CycleScene(vis, two_link_robot, clips, short_run.targets[:, :2], ee_frame="hand")


def test_constraint_overlay_draws_plane_and_force_arrow(two_link_robot, short_run, two_link_scenario):
    tr = short_run.trajectory
    force = 5.0 + np.sin(tr.t)  # a made-up normal force [N]
    ov = ConstraintOverlay(point=(0.6, 0.0, 0.0), normal=(1.0, 0.0, 0.0), size=0.8, force=force, force_scale=0.02)
    rec = SceneRecorder()
    vis = meshcat.Visualizer(window=rec)
    clips = cycle_clips(short_run, (1,), fps=10.0, force=force)
    sc = CycleScene(vis, two_link_robot, clips, short_run.targets[:, :2], overlay=ov)
    q = clips[0].q[5]
    pose, length = sc.force_pose(q, clips[0].force[5])
    assert length == pytest.approx(0.02 * clips[0].force[5])
    np.testing.assert_allclose(pose[:3, 1], [1.0, 0.0, 0.0], atol=1e-12)  # arrow along the normal
    np.testing.assert_allclose(pose[:3, 3] - 0.5 * length * pose[:3, 1], sc.ee(q), atol=1e-12)  # from the tip
    sc.show(q, force=clips[0].force[5])
    cmds = {c["path"]: c for c in _commands(rec)}
    assert "/meshcat/cyclic_arm/constraint/surface" in cmds
    m = np.array(cmds["/meshcat/cyclic_arm/constraint/force"]["matrix"]).reshape(4, 4).T
    assert np.linalg.norm(m[:3, 1]) == pytest.approx(length)  # the scale carries the force


@pytest.mark.parametrize("kw, field", [({"normal": (0, 0, 0)}, "overlay.normal"), ({"size": -1.0}, "overlay.size"),
                                       ({"point": (0, 0)}, "overlay.point")])
@pytest.mark.hostile_api
def test_overlay_validation(kw, field):
    args = {"point": (0.0, 0.0, 0.0), "normal": (0.0, 0.0, 1.0), **kw}
    with pytest.raises(ConfigError) as err:
        ConstraintOverlay(**args)
    assert err.value.field == field


def test_overlay_accepts_one_constraint_column():
    ov = ConstraintOverlay(point=(0.6, 0, 0), normal=(2.0, 0, 0), force=np.ones((5, 1)))
    assert ov.force.shape == (5,)
    np.testing.assert_allclose(ov.unit_normal, [1.0, 0.0, 0.0])
    with pytest.raises(ConfigError, match="got shape"):
        ConstraintOverlay(point=(0, 0, 0), normal=(0, 0, 1), force=np.ones((5, 2)))


def test_ghost_arms_stand_at_the_points(two_link_robot, short_run, two_link_scenario):
    rec = SceneRecorder()
    vis = meshcat.Visualizer(window=rec)
    clips = cycle_clips(short_run, (1,), fps=10.0)
    CycleScene(vis, two_link_robot, clips, short_run.targets[:, :2], ghosts=True)
    cmds = {c["path"]: c for c in _commands(rec) if c["type"] in ("set_object", "set_transform")}
    for k in (1, 2, 3):
        obj = cmds.get(f"/meshcat/cyclic_arm/ghosts/p{k}/visuals/tip_0")
        assert obj is not None and obj["type"] == "set_transform"
    ghost_tip = np.array(cmds["/meshcat/cyclic_arm/ghosts/p2/visuals/tip_0"]["matrix"]).reshape(4, 4).T[:3, 3]
    np.testing.assert_allclose(ghost_tip, two_link_robot.frame_position(short_run.targets[1, :2], "tip"), atol=1e-12)
    mats = [c for c in _commands(rec) if c["type"] == "set_object" and "/ghosts/" in c["path"]]
    assert mats and all(m["object"]["materials"][0]["opacity"] == pytest.approx(0.25) for m in mats)

"""A robot whose meshes are missing is drawn from its collision geometry or from shapes on its kinematics."""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import cyclic_arm as ca
from cyclic_arm.errors import ConfigError
from cyclic_arm.robot import MeshPathError, check_mesh_paths
from cyclic_arm.robot.meshes import survey_meshes
from cyclic_arm.robot.visuals import MeshFallbackWarning, kinematic_shapes

#: A one-triangle OBJ [m]: a mesh that exists and loads.
OBJ = "v 0 0 0\nv 0.05 0 0\nv 0 0.05 0\nf 1 2 3\n"

_INERTIAL = (
    '<inertial><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>'
)


def _link(name: str, visual: str, collision: str | None) -> str:
    coll = "" if collision is None else f'<collision><geometry><mesh filename="{collision}"/></geometry></collision>'
    return (
        f'<link name="{name}">{_INERTIAL}<visual><geometry><mesh filename="{visual}"/></geometry></visual>{coll}</link>'
    )


def three_link_urdf(path: Path, *, collision: bool = False, visual: dict[str, str] | None = None) -> Path:
    """A 3-joint arm that moves in 3-D, every visual mesh ``package://nowhere/<link>.stl`` (missing).

    Joint 1 turns about z, joints 2 and 3 about y; the placements have offsets off the joint
    axes and a tilt, so that a shape attached to the wrong joint or placed wrongly shows.
    With ``collision``, each link has a collision mesh ``meshes/<link>.obj`` (written, found).
    ``visual`` overrides a link's visual mesh URI.
    """
    links = ("base_link", "link1", "link2", "link3")
    uris = {name: f"package://nowhere/{name}.stl" for name in links} | (visual or {})
    body = [_link(name, uris[name], f"meshes/{name}.obj" if collision else None) for name in links]
    joints = [
        ("joint1", "base_link", "link1", "0 0 0.1", "0 0 0", "0 0 1"),
        ("joint2", "link1", "link2", "0 0.05 0.3", "0.2 0 0", "0 1 0"),
        ("joint3", "link2", "link3", "0.4 0 0.02", "0 0 0.3", "0 1 0"),
    ]
    body += [
        f'<joint name="{n}" type="revolute"><parent link="{p}"/><child link="{c}"/>'
        f'<origin xyz="{xyz}" rpy="{rpy}"/><axis xyz="{axis}"/>'
        '<limit lower="-3.1" upper="3.1" effort="50" velocity="10"/></joint>'
        for n, p, c, xyz, rpy, axis in joints
    ]
    body += [
        '<joint name="tip_joint" type="fixed"><parent link="link3"/><child link="tip"/>'
        '<origin xyz="0.25 0.02 0.03" rpy="0 0 0"/></joint><link name="tip"/>'
    ]
    path.parent.mkdir(parents=True, exist_ok=True)
    if collision:
        (path.parent / "meshes").mkdir(exist_ok=True)
        for name in links:
            (path.parent / "meshes" / f"{name}.obj").write_text(OBJ)
    path.write_text('<?xml version="1.0"?>\n<robot name="three_link">' + "".join(body) + "</robot>\n")
    return path


def _visuals(robot: ca.Robot) -> tuple[pin.GeometryModel, list[MeshFallbackWarning]]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        geom = robot.visual_model()
    return geom, [w.message for w in caught if isinstance(w.message, MeshFallbackWarning)]


def _world(robot: ca.Robot, q: np.ndarray) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Joint origins and frame positions [m] at q, from Pinocchio's forward kinematics alone."""
    model = robot.model
    data = model.createData()
    pin.forwardKinematics(model, data, q)
    pin.updateFramePlacements(model, data)
    joints = {model.names[j]: np.array(data.oMi[j].translation) for j in range(1, model.njoints)}
    frames = {f.name: np.array(data.oMf[i].translation) for i, f in enumerate(model.frames)}
    return joints, frames


def _placements(robot: ca.Robot, geom: pin.GeometryModel, q: np.ndarray) -> dict[str, pin.SE3]:
    data = robot.model.createData()
    gdata = pin.GeometryData(geom)
    pin.forwardKinematics(robot.model, data, q)
    pin.updateGeometryPlacements(robot.model, data, geom, gdata)
    return {o.name: gdata.oMg[i] for i, o in enumerate(geom.geometryObjects)}


def _check_segment(pose: pin.SE3, obj: pin.GeometryObject, start: np.ndarray, end: np.ndarray) -> None:
    """A capsule spans start -> end [m]: centred halfway, its z axis along the segment, as long as it."""
    seg = end - start
    np.testing.assert_allclose(pose.translation, 0.5 * (start + end), atol=1e-12)
    np.testing.assert_allclose(pose.rotation[:, 2], seg / np.linalg.norm(seg), atol=1e-12)
    assert isinstance(obj.geometry, pin.coal.Capsule)
    assert 2 * obj.geometry.halfLength == pytest.approx(np.linalg.norm(seg), rel=1e-12)


@pytest.fixture
def meshless(tmp_path):
    return ca.load_robot(str(three_link_urdf(tmp_path / "d" / "arm.urdf")))


def test_missing_meshes_are_reported_not_refused(tmp_path, meshless):
    urdf = meshless.urdf_path
    assert check_mesh_paths(urdf, meshless.package_dirs) == []
    survey = survey_meshes(urdf, meshless.package_dirs)
    assert survey.missing_visual == tuple(
        f"package://nowhere/{n}.stl" for n in ("base_link", "link1", "link2", "link3")
    )
    assert survey.missing_collision == () and survey.collisions == 0
    with_coll = three_link_urdf(tmp_path / "c" / "arm.urdf", collision=True)
    survey = survey_meshes(with_coll, (str(with_coll.parent),))
    assert len(survey.missing_visual) == 4 and survey.missing_collision == () and survey.collisions == 4
    assert [p.name for p in survey.found] == ["base_link.obj", "link1.obj", "link2.obj", "link3.obj"]


def test_shapes_move_with_the_joints_forward_kinematics_puts_them_at(meshless, rng):
    geom, said = _visuals(meshless)
    assert [w.drawn for w in said] == ["shapes"]
    assert said[0].missing == "package://nowhere/base_link.stl"
    objects = {o.name: o for o in geom.geometryObjects}
    segments = {  # capsule -> (from joint, to joint or frame)
        "shape_universe_to_joint1": ("universe", "joint1"),
        "shape_joint1_to_joint2": ("joint1", "joint2"),
        "shape_joint2_to_joint3": ("joint2", "joint3"),
        "shape_joint3_to_tip": ("joint3", "tip"),
    }
    spheres = {"shape_joint1": "joint1", "shape_joint2": "joint2", "shape_joint3": "joint3"}
    assert set(objects) == set(segments) | set(spheres)
    for q in [np.zeros(3), *rng.uniform(-3.0, 3.0, size=(4, 3))]:
        joints, frames = _world(meshless, q)
        poses = _placements(meshless, geom, q)
        for name, (a, b) in segments.items():
            start = np.zeros(3) if a == "universe" else joints[a]
            _check_segment(poses[name], objects[name], start, frames[b] if b == "tip" else joints[b])
        for name, joint in spheres.items():
            np.testing.assert_allclose(poses[name].translation, joints[joint], atol=1e-12)
            assert isinstance(objects[name].geometry, pin.coal.Sphere)


def test_shapes_are_sized_from_the_link_lengths(meshless):
    geom, _ = _visuals(meshless)
    joints, frames = _world(meshless, np.zeros(3))
    reach = (  # base -> joint1 -> joint2 -> joint3 -> tip [m]
        np.linalg.norm(joints["joint1"])
        + np.linalg.norm(joints["joint2"] - joints["joint1"])
        + np.linalg.norm(joints["joint3"] - joints["joint2"])
        + np.linalg.norm(frames["tip"] - joints["joint3"])
    )
    radii = [o.geometry.radius for o in geom.geometryObjects]
    assert all(0.01 * reach < r < 0.1 * reach for r in radii)  # visible, and thinner than the links are long


def test_shapes_survive_locking_a_joint(tmp_path, rng):
    urdf = three_link_urdf(tmp_path / "d" / "arm.urdf")
    robot = ca.load_robot(str(urdf), locked_joints=["joint2"])
    geom, said = _visuals(robot)
    assert robot.nv == 2 and [w.drawn for w in said] == ["shapes"]
    objects = {o.name: o for o in geom.geometryObjects}
    for q in rng.uniform(-3.0, 3.0, size=(3, 2)):
        joints, frames = _world(robot, q)
        poses = _placements(robot, geom, q)
        _check_segment(poses["shape_joint3_to_tip"], objects["shape_joint3_to_tip"], joints["joint3"], frames["tip"])
        np.testing.assert_allclose(poses["shape_joint2"].translation, frames["joint2"], atol=1e-12)


def test_collision_geometry_is_drawn_when_its_meshes_exist(tmp_path):
    urdf = three_link_urdf(tmp_path / "d" / "arm.urdf", collision=True)
    robot = ca.load_robot(str(urdf))
    geom, said = _visuals(robot)
    assert [w.drawn for w in said] == ["collision"]
    assert "collision geometry" in str(said[0]) and "package://nowhere/base_link.stl" in str(said[0])
    meshes = sorted(robot.mesh_copies().source(o.meshPath) for o in geom.geometryObjects)
    assert meshes == sorted((urdf.parent / "meshes").resolve().glob("*.obj"))


def test_shapes_when_the_collision_meshes_are_missing_too(tmp_path):
    urdf = three_link_urdf(tmp_path / "d" / "arm.urdf", collision=True)
    (urdf.parent / "meshes" / "link2.obj").unlink()
    geom, said = _visuals(ca.load_robot(str(urdf)))
    assert [w.drawn for w in said] == ["shapes"]
    assert "meshes/link2.obj" in str(said[0]) and "\n" not in str(said[0])
    assert all(isinstance(o.geometry, (pin.coal.Capsule, pin.coal.Sphere)) for o in geom.geometryObjects)


def test_a_visual_mesh_that_does_not_load_falls_back_with_the_reason(tmp_path, capfd):
    mesh = tmp_path / "d" / "meshes" / "bad.stl"
    mesh.parent.mkdir(parents=True)
    mesh.write_bytes(b"\x00\x01 not a mesh" * 20)
    links = ("base_link", "link1", "link2", "link3")
    urdf = three_link_urdf(tmp_path / "d" / "arm.urdf", visual=dict.fromkeys(links, "meshes/bad.stl"))
    geom, said = _visuals(ca.load_robot(str(urdf)))
    assert [w.drawn for w in said] == ["shapes"] and said[0].missing is None
    assert "does not load" in str(said[0]) and "bad.stl" in str(said[0])
    assert geom.ngeoms > 0 and all(
        isinstance(o.geometry, (pin.coal.Capsule, pin.coal.Sphere)) for o in geom.geometryObjects
    )
    out, err = capfd.readouterr()
    assert "Caught" not in out + err  # Pinocchio's own report went into the one warning


def test_a_urdf_without_visuals_is_drawn_from_its_kinematics(tmp_path):
    urdf = three_link_urdf(tmp_path / "d" / "arm.urdf")
    urdf.write_text(re.sub(r"<visual>.*?</visual>", "", urdf.read_text()))
    assert "<visual>" not in urdf.read_text()
    geom, said = _visuals(ca.load_robot(str(urdf)))
    assert [w.drawn for w in said] == ["shapes"] and "no visuals" in str(said[0])
    assert "shape_joint3_to_tip" in {o.name for o in geom.geometryObjects}


def test_a_mesh_outside_the_roots_is_still_refused_when_others_are_missing(tmp_path):
    secret = tmp_path / "elsewhere" / "secret.obj"
    secret.parent.mkdir(parents=True)
    secret.write_text(OBJ)
    for uri in (
        f"file://{secret}",
        "../elsewhere/secret.obj",
        "../elsewhere/absent.obj",
        "package://d/../elsewhere/absent.obj",
    ):
        urdf = three_link_urdf(tmp_path / "d" / "arm.urdf", visual={"link2": uri})
        robot = ca.load_robot(str(urdf))
        with pytest.raises(MeshPathError, match="package_dirs") as info:
            robot.visual_model()
        assert isinstance(info.value, ConfigError) and info.value.field == "robot.package_dirs"


def test_a_robot_without_a_urdf_is_drawn_from_its_kinematics(tmp_path):
    urdf = three_link_urdf(tmp_path / "d" / "arm.urdf")
    robot = ca.Robot(name="bare", model=pin.buildModelFromUrdf(str(urdf)))
    geom, said = _visuals(robot)
    assert [w.drawn for w in said] == ["shapes"] and "no URDF" in str(said[0])
    assert {o.name for o in geom.geometryObjects} == {o.name for o in kinematic_shapes(robot.model).geometryObjects}


def test_a_robot_with_its_meshes_draws_them_and_does_not_warn(two_link):
    geom, said = _visuals(two_link)
    assert said == [] and {o.name for o in geom.geometryObjects} >= {"link1_0", "link2_0", "tip_0"}

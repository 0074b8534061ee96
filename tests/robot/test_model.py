import numpy as np
import pytest

import cyclic_arm as ca
from cyclic_arm.robot.catalog import bundled_urdf

J1, J2, L1, S2, M2 = 0.447, 0.303, 0.3, 0.5369, 1.8


def paper_inertia(q2: float) -> np.ndarray:
    """Closed form of the paper arm's B(q) (J_i about its own joint axis, S2 the static moment of link 2)."""
    b11 = J1 + J2 + M2 * L1**2 + 2 * L1 * S2 * np.cos(q2)
    b12 = J2 + L1 * S2 * np.cos(q2)
    return np.array([[b11, b12], [b12, J2]])


def test_two_link_inertia_matches_closed_form(two_link):
    rng = np.random.default_rng(0)
    for q in rng.uniform(-np.pi, np.pi, size=(20, 2)):
        np.testing.assert_allclose(two_link.mass_matrix(q), paper_inertia(q[1]), rtol=0, atol=1e-7)


def test_two_link_gravity_does_no_work(two_link):
    rng = np.random.default_rng(1)
    for q in rng.uniform(-np.pi, np.pi, size=(5, 2)):
        np.testing.assert_allclose(two_link.gravity_torque(q), 0.0, atol=1e-12)


@pytest.mark.parametrize("name", ["two_link", "ur5", "panda"])
def test_dynamics_invariants(name, request):
    robot = request.getfixturevalue(name)
    rng = np.random.default_rng(2)
    n = robot.nv
    for _ in range(5):
        q = rng.uniform(np.maximum(robot.lower, -3), np.minimum(robot.upper, 3))
        v, a = rng.normal(size=n), rng.normal(size=n)
        b = robot.mass_matrix(q)
        np.testing.assert_allclose(b, b.T, atol=0)
        assert np.linalg.eigvalsh(b)[0] > 0
        tau = robot.inverse_dynamics(q, v, a)
        np.testing.assert_allclose(b @ a + robot.nonlinear_effects(q, v), tau, rtol=1e-10, atol=1e-9)
        np.testing.assert_allclose(robot.forward_dynamics(q, v, tau), a, rtol=1e-8, atol=1e-8)
        np.testing.assert_allclose(robot.nonlinear_effects(q, 0 * v), robot.gravity_torque(q), atol=1e-10)


def test_gravity_off(ur5):
    robot = ca.load_robot("ur5", gravity=False)
    q = np.array([0.1, -1.0, 0.5, 0.2, 0.3, 0.0])
    np.testing.assert_allclose(robot.gravity_torque(q), 0.0, atol=1e-12)
    assert np.linalg.norm(ur5.gravity_torque(q)) > 1.0


def test_locked_joints_reduce_panda(panda):
    assert panda.nv == 7
    assert not any("finger" in j for j in panda.joint_names)


def test_limits_from_urdf(two_link):
    np.testing.assert_allclose(two_link.upper, [np.pi, np.pi], rtol=1e-12)
    np.testing.assert_allclose(two_link.effort_limit, [50.0, 50.0])
    np.testing.assert_allclose(two_link.velocity_limit, [10.0, 10.0])


def test_tip_frame_forward_kinematics(two_link):
    q = np.array([0.3, -0.7])
    c1, s1, c12, s12 = np.cos(q[0]), np.sin(q[0]), np.cos(q.sum()), np.sin(q.sum())
    expected = [0.3 * c1 + 0.7 * c12, 0.3 * s1 + 0.7 * s12, 0.0]
    np.testing.assert_allclose(two_link.frame_position(q, "tip"), expected, atol=1e-12)
    jac = two_link.frame_jacobian(q, "tip")[:3]
    h = 1e-6
    pos = two_link.frame_position
    fd = np.column_stack([(pos(q + h * e, "tip") - pos(q - h * e, "tip")) / (2 * h)
                          for e in np.eye(2)])
    np.testing.assert_allclose(jac, fd, atol=1e-8)


def test_load_from_urdf_path():
    robot = ca.load_robot(str(bundled_urdf("two_link_paper")))
    assert robot.nv == 2 and robot.name == "two_link_paper"


@pytest.mark.hostile_api
def test_unknown_robot_lists_valid_names():
    with pytest.raises(ca.RobotNotFound, match=r"two_link_paper.*ur5"):
        ca.load_robot("ur55")


@pytest.mark.hostile_api
def test_unknown_frame_and_joint(two_link):
    with pytest.raises(ca.RobotNotFound, match=r"valid frames: .*tip"):
        two_link.frame_id("hand")
    with pytest.raises(ca.RobotNotFound, match="joint1, joint2"):
        two_link.joint_index("joint3")
    with pytest.raises(ca.RobotNotFound, match="valid joints"):
        ca.load_robot("two_link_paper", locked_joints=["elbow"])


@pytest.mark.hostile_api
def test_missing_and_malformed_urdf(tmp_path):
    with pytest.raises(ca.RobotNotFound, match="does not exist"):
        ca.load_robot(str(tmp_path / "nope.urdf"))
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'></robot")
    with pytest.raises(ca.RobotModelError, match="cannot parse"):
        ca.load_robot(str(bad))


@pytest.mark.hostile_api
def test_zero_mass_links_refused(tmp_path):
    text = bundled_urdf("two_link_paper").read_text()
    import re

    text = re.sub(r"<inertial>.*?</inertial>", "", text, flags=re.S)
    path = tmp_path / "massless.urdf"
    path.write_text(text)
    with pytest.raises(ca.RobotModelError, match="singular"):
        ca.load_robot(str(path))


def test_simulation_model_is_a_copy(two_link):
    m = two_link.simulation_model(0.25)
    np.testing.assert_allclose(m.armature, 0.25)
    np.testing.assert_allclose(two_link.model.armature, 0.0)


@pytest.mark.hostile_api
def test_mesh_paths_cannot_escape_package_dirs(tmp_path):
    from cyclic_arm.robot import check_mesh_paths

    pkg = tmp_path / "pkg"
    (pkg / "arm" / "meshes").mkdir(parents=True)
    (pkg / "arm" / "meshes" / "link.stl").write_text("solid x\nendsolid x\n")
    template = bundled_urdf("two_link_paper").read_text().replace(
        '<geometry><sphere radius="0.03"/></geometry>', '<geometry><mesh filename="{mesh}"/></geometry>')
    ok = tmp_path / "ok.urdf"
    ok.write_text(template.format(mesh="package://arm/meshes/link.stl"))
    assert check_mesh_paths(ok, (str(pkg),)) == [(pkg / "arm" / "meshes" / "link.stl").resolve()]
    for evil in ("package://arm/../../../../etc/passwd", "/etc/passwd", "file:///etc/passwd", "../../etc/passwd"):
        bad = tmp_path / "bad.urdf"
        bad.write_text(template.format(mesh=evil))
        with pytest.raises(ca.RobotModelError, match="outside the package directories"):
            check_mesh_paths(bad, (str(pkg),))


@pytest.mark.parametrize("name", ["two_link_paper", "ur5"])
def test_real_mesh_paths_are_accepted(name):
    from cyclic_arm.robot import check_mesh_paths

    robot = ca.load_robot(name)
    paths = check_mesh_paths(robot.urdf_path, robot.package_dirs)
    assert all(p.is_file() for p in paths)
    assert (name == "ur5") == (len(paths) > 0)

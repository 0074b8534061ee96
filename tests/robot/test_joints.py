"""Continuous joints (unwrapped onto revolute joints without limits) and mimic joints (locked or refused).

The second model of every comparison is the one Pinocchio parses, with its (cos θ, sin θ)
coordinates built here by hand, not by the code under test.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import cyclic_arm as ca
from cyclic_arm import RunOptions, simulate
from cyclic_arm.cli.app import main
from cyclic_arm.errors import ConfigError, RobotModelError
from cyclic_arm.robot import available_robots
from cyclic_arm.robot.catalog import LOCKS_GROUP
from cyclic_arm.robot.joints import unwrap_continuous, urdf_mimics

CONTINUOUS_ARMS = ["kinova", "bravo7_no_ee", "double_pendulum_continuous"]

#: Three links; joint2 is continuous about a tilted axis (Pinocchio: RevoluteUnboundedUnaligned).
LINK = '<link name="{n}"><inertial><origin xyz="{c}"/><mass value="{m}"/><inertia ixx="{i}" iyy="{i}" izz="{i}" ixy="0" ixz="0" iyz="0"/></inertial></link>'  # noqa: E501
UNALIGNED = f"""<robot name="tilted">
  <link name="base"/>
  {LINK.format(n="l1", c="0.2 0 0", m=1.0, i=0.02)}
  {LINK.format(n="l2", c="0.1 0.05 0", m=0.7, i=0.01)}
  {LINK.format(n="l3", c="0.1 0 0.02", m=0.4, i=0.005)}
  <link name="tip"/>
  <joint name="joint1" type="continuous"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/></joint>
  <joint name="joint2" type="continuous"><parent link="l1"/><child link="l2"/><origin xyz="0.4 0 0" rpy="0.1 0 0"/>
    <axis xyz="0 0.6 0.8"/><limit effort="30" velocity="4"/></joint>
  <joint name="joint3" type="revolute"><parent link="l2"/><child link="l3"/><origin xyz="0.3 0 0"/>
    <axis xyz="0 1 0"/><limit lower="-2" upper="2.5" effort="20" velocity="3"/></joint>
  <joint name="tipj" type="fixed"><parent link="l3"/><child link="tip"/><origin xyz="0.2 0 0"/></joint>
</robot>
"""

#: joint3 mimics joint2: q3 = 0.5 q2 + 0.1.
MIMIC = f"""<robot name="mimic3">
  <link name="base"/>
  {LINK.format(n="l1", c="0.2 0 0", m=1.0, i=0.02)}
  {LINK.format(n="l2", c="0.15 0 0.01", m=0.8, i=0.01)}
  {LINK.format(n="l3", c="0.1 0.02 0", m=0.5, i=0.005)}
  <link name="tip"/>
  <joint name="joint1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="50" velocity="5"/></joint>
  <joint name="joint2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0.4 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="50" velocity="5"/></joint>
  <joint name="joint3" type="revolute"><parent link="l2"/><child link="l3"/><origin xyz="0.3 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="50" velocity="5"/><mimic joint="joint2" multiplier="0.5" offset="0.1"/></joint>
  <joint name="tipj" type="fixed"><parent link="l3"/><child link="tip"/><origin xyz="0.2 0 0"/></joint>
</robot>
"""


def _by_hand(model: pin.Model, theta: np.ndarray) -> np.ndarray:
    """The configuration of Pinocchio's own model at angles ``theta``: (cos θ, sin θ) on nq = 2 joints."""
    q = []
    for j in range(1, model.njoints):
        t = theta[model.joints[j].idx_v]
        q += [np.cos(t), np.sin(t)] if model.joints[j].nq == 2 else [t]
    return np.array(q)


@pytest.fixture(scope="module")
def tilted_urdf(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("tilted") / "tilted.urdf"
    path.write_text(UNALIGNED)
    return path


def _original(name: str, tilted_urdf: Path) -> pin.Model:
    if name == "tilted":
        return pin.buildModelFromUrdf(str(tilted_urdf))
    import example_robot_data as erd

    return erd.load(name).model


@pytest.mark.parametrize("name", [*CONTINUOUS_ARMS, "tilted"])
def test_unwrapped_model_has_the_dynamics_of_the_original(name, tilted_urdf):
    orig = _original(name, tilted_urdf)
    assert orig.nq > orig.nv  # the premise: Pinocchio gives continuous joints two coordinates
    new = unwrap_continuous(orig)
    d0, d1 = orig.createData(), new.createData()
    rng = np.random.default_rng(3)
    for _ in range(6):
        theta = rng.uniform(-2.5 * np.pi, 2.5 * np.pi, new.nv)  # whole turns and |θ| > π included
        v, a, tau = rng.normal(size=(3, new.nv))
        q0 = _by_hand(orig, theta)
        pin.framesForwardKinematics(orig, d0, q0)
        pin.framesForwardKinematics(new, d1, theta)
        for f in range(orig.nframes):
            np.testing.assert_allclose(d1.oMf[f].homogeneous, d0.oMf[f].homogeneous, rtol=0, atol=1e-12)
        np.testing.assert_allclose(pin.crba(new, d1, theta), pin.crba(orig, d0, q0), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(pin.rnea(new, d1, theta, v, a), pin.rnea(orig, d0, q0, v, a), rtol=1e-12, atol=1e-11)
        np.testing.assert_allclose(
            pin.computeGeneralizedGravity(new, d1, theta),
            pin.computeGeneralizedGravity(orig, d0, q0),
            rtol=1e-12,
            atol=1e-11,
        )
        np.testing.assert_allclose(
            pin.aba(new, d1, theta, v, tau), pin.aba(orig, d0, q0, v, tau), rtol=1e-10, atol=1e-9
        )
        fid = orig.nframes - 1
        np.testing.assert_allclose(
            pin.computeFrameJacobian(new, d1, theta, fid, pin.LOCAL_WORLD_ALIGNED),
            pin.computeFrameJacobian(orig, d0, q0, fid, pin.LOCAL_WORLD_ALIGNED),
            atol=1e-12,
        )


@pytest.mark.parametrize("name", [*CONTINUOUS_ARMS, "tilted"])
def test_unwrapped_model_keeps_the_structure_and_frees_the_continuous_joints(name, tilted_urdf):
    orig = _original(name, tilted_urdf)
    before = pin.Model(orig)
    new = unwrap_continuous(orig)
    assert orig == before  # the model given is left as it was
    assert new.nq == new.nv == orig.nv
    assert list(new.names) == list(orig.names) and list(new.parents) == list(orig.parents)
    assert [(f.name, f.parentJoint, f.parentFrame, f.type) for f in new.frames] == [
        (f.name, f.parentJoint, f.parentFrame, f.type) for f in orig.frames
    ]
    for attr in ("effortLimit", "velocityLimit", "armature", "damping", "friction"):
        np.testing.assert_array_equal(getattr(new, attr), getattr(orig, attr))
    for j in range(1, orig.njoints):
        a, b = orig.joints[j], new.joints[j]
        if a.nq == 2:
            assert b.shortname() in ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned")
            assert new.lowerPositionLimit[b.idx_q] == -np.inf and new.upperPositionLimit[b.idx_q] == np.inf
        else:
            assert b.shortname() == a.shortname()
            assert new.lowerPositionLimit[b.idx_q] == orig.lowerPositionLimit[a.idx_q]
            assert new.upperPositionLimit[b.idx_q] == orig.upperPositionLimit[a.idx_q]


def test_robot_converts_to_and_from_pinocchio_configurations():
    robot = ca.load_robot("kinova")
    assert robot.continuous_joints == ("j2s6s200_joint_1", "j2s6s200_joint_4", "j2s6s200_joint_6")
    assert robot.model.nq == robot.nv == 6 and robot.original_model.nq == 9
    cont = [robot.joint_index(j) for j in robot.continuous_joints]
    assert np.all(np.isinf(robot.lower[cont])) and np.all(np.isinf(robot.upper[cont]))
    theta = np.array([3.5, 2.0, 4.0, -4.0, 2.5, 7.0])
    q = robot.pinocchio_configuration(theta)
    np.testing.assert_allclose(q, _by_hand(robot.original_model, theta), atol=1e-15)
    back = robot.joint_coordinates(q)
    # continuous joints come back wrapped to (−π, π], the same angle modulo 2π; the others as they were
    np.testing.assert_allclose(np.angle(np.exp(1j * (back - theta))), 0.0, atol=1e-12)
    assert np.all(np.abs(back[cont]) <= np.pi)
    np.testing.assert_allclose(np.delete(back, cont), np.delete(theta, cont), atol=1e-15)
    with pytest.raises(ConfigError, match="6 joint coordinates"):
        robot.pinocchio_configuration(np.zeros(9))
    with pytest.raises(ConfigError, match="9 values"):
        robot.joint_coordinates(np.zeros(6))


def test_locking_a_continuous_joint_fixes_it_at_its_neutral_angle():
    robot = ca.load_robot("kinova", locked_joints=["j2s6s200_joint_4"])
    assert robot.nv == 5 and robot.continuous_joints == ("j2s6s200_joint_1", "j2s6s200_joint_6")
    import example_robot_data as erd

    full = erd.load("kinova").model
    rng = np.random.default_rng(5)
    theta = rng.uniform(-4, 4, 5)
    theta_full = np.insert(theta, 3, 0.0)  # joint 4 (velocity index 3) held at θ = 0, i.e. (1, 0)
    d = full.createData()
    pin.framesForwardKinematics(full, d, _by_hand(full, theta_full))
    for frame in ("j2s6s200_end_effector", "j2s6s200_link_6"):
        fid = full.getFrameId(frame)
        np.testing.assert_allclose(robot.frame_position(theta, frame), d.oMf[fid].translation, atol=1e-12)


@pytest.mark.parametrize("locked", [(), ("j2s6s200_joint_4",)])
def test_visual_geometry_follows_the_unwrapped_joints(locked):
    robot = ca.load_robot("kinova", locked_joints=list(locked))
    geom = robot.visual_model()
    assert geom.ngeoms > 0
    assert all(0 <= g.parentJoint < robot.model.njoints for g in geom.geometryObjects)
    # each geometry is placed where the original model puts it
    import example_robot_data as erd

    wrapper = erd.load("kinova")
    full = wrapper.model
    theta = np.array([3.3, 2.2, 4.0, -3.6, 2.4, 1.0])
    keep = [i for i in range(6) if full.names[i + 1] not in locked]
    theta_full = theta.copy()
    theta_full[[i for i in range(6) if i not in keep]] = 0.0
    ref_geom = wrapper.visual_model
    d0, g0 = full.createData(), ref_geom.createData()
    pin.updateGeometryPlacements(full, d0, ref_geom, g0, _by_hand(full, theta_full))
    d1, g1 = robot.model.createData(), geom.createData()
    pin.updateGeometryPlacements(robot.model, d1, geom, g1, theta_full[keep])
    placed = {ref_geom.geometryObjects[i].name: g0.oMg[i].homogeneous for i in range(ref_geom.ngeoms)}
    for i, g in enumerate(geom.geometryObjects):
        np.testing.assert_allclose(g1.oMg[i].homogeneous, placed[g.name], atol=1e-12)


def test_a_cycle_across_pi_is_driven_through_it_without_a_jump():
    robot = ca.load_robot("double_pendulum_continuous")
    cycle = ca.Cycle(points=[[2.9, 0.2], [3.4, -0.2], [3.15, 0.0]], durations=[1.0, 1.0, 1.0])
    ctrl = ca.CyclicController(cycle, law="internal-state")
    res = simulate(robot, ctrl, RunOptions(cycles=10, eps=1e-3, dt=1e-3, initial_offset=[0.05, -0.05], record=True,
                                           record_every=1))
    assert not res.diverged and res.final()["position"] < 1e-6
    assert res.errors["position"][0].max() > 1e-5  # the start was off the cycle
    q1 = res.trajectory.q[:, 0]
    assert q1.min() < np.pi - 0.2 and q1.max() > np.pi + 0.2  # the cycle crosses θ = π both ways
    step = np.abs(np.diff(res.trajectory.q, axis=0)).max()
    # a wrapped angle would jump by 2π; the largest step is a velocity times dt
    vmax = np.abs(res.trajectory.v).max()
    assert step <= 1.05 * vmax * 1e-3 + 1e-9 and step < 0.01


def test_check_and_run_accept_a_continuous_arm_across_pi(tmp_path, capsys):
    (tmp_path / "s.toml").write_text(
        '[robot]\nname = "double_pendulum_continuous"\n[cycle]\npoints = [[2.9, 0.2], [3.4, -0.2], [3.15, 0.0]]\n'
        'durations = [1.0, 1.0, 1.0]\n[controller]\neps = "auto"\nlaw = "internal-state"\n'
        "[simulation]\ncycles = 8\ndt = 1e-3\ninitial_offset = [0.05, -0.05]\n"
    )
    assert main(["run", str(tmp_path / "s.toml"), "--out", str(tmp_path / "out")]) == 0
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["nv"] == 2 and summary["final"]["position"] < 1e-6


def test_ik_solves_points_on_a_continuous_arm():
    from cyclic_arm.ik import solve_points
    from cyclic_arm.ik.targets import Pose

    robot = ca.load_robot("kinova")
    home = np.array([np.pi / 2, 2.618, 3 * np.pi / 2, np.pi, 2.618, 0.0])
    frame = "j2s6s200_end_effector"
    p0 = robot.frame_position(home, frame)
    poses = [Pose(p0 + d) for d in ([0.03, 0.0, 0.0], [0.0, 0.03, 0.02])]
    sol = solve_points(robot, frame, poses, seed=home)
    for q, pose in zip(sol.joint_points, poses, strict=True):
        np.testing.assert_allclose(robot.frame_position(q, frame), pose.position, atol=1e-9)


# ----------------------------------------------------------------------------- mimic joints
@pytest.fixture
def mimic_urdf(tmp_path) -> Path:
    path = tmp_path / "mimic3.urdf"
    path.write_text(MIMIC)
    return path


def test_pinocchio_aba_cannot_run_a_mimic_model(mimic_urdf):
    # the premise of refusing: with mimic=True Pinocchio keeps the driver's coordinate only,
    # but its ABA (every simulation step) refuses the model. Should that change, honour them.
    model = pin.buildModelFromUrdf(str(mimic_urdf), mimic=True)
    assert model.nv == 2
    with pytest.raises(Exception, match=r"(?i)mimic"):
        pin.aba(model, model.createData(), np.zeros(2), np.zeros(2), np.zeros(2))
    with pytest.raises(RobotModelError, match="joint3"):
        ca.Robot(name="mimic3", model=model)


def test_urdf_mimic_tags_are_read(mimic_urdf):
    (m,) = urdf_mimics(mimic_urdf)
    assert (m.joint, m.driver, m.multiplier, m.offset) == ("joint3", "joint2", 0.5, 0.1)


@pytest.mark.hostile_cli
def test_a_free_mimic_joint_is_refused_naming_it(mimic_urdf, tmp_path, capfd):
    with pytest.raises(RobotModelError, match=r"joint3.*mimics 'joint2'") as err:
        ca.load_robot(str(mimic_urdf))
    assert err.value.field == "robot.urdf" and '["joint2", "joint3"]' in str(err.value)
    with pytest.raises(RobotModelError, match="together") as err:
        ca.load_robot(str(mimic_urdf), locked_joints=["joint3"])
    assert err.value.field == "robot.locked_joints"
    (tmp_path / "s.toml").write_text(
        f'[robot]\nurdf = "{mimic_urdf}"\n[cycle]\npoints = [[0.0, 0.1, 0.0], [0.2, 0.0, 0.05]]\n'
        "durations = [1.0, 1.0]\n"
    )
    assert main(["check", str(tmp_path / "s.toml")]) == 2
    lines = [ln for ln in capfd.readouterr().err.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: robot.urdf:") and "joint3" in lines[0]


def test_a_locked_mimic_pair_holds_the_mimic_relation(mimic_urdf, tmp_path):
    robot = ca.load_robot(str(mimic_urdf), locked_joints=["joint2", "joint3"])
    assert robot.nv == 1
    full = pin.buildModelFromUrdf(str(mimic_urdf))  # mimic parsed as an ordinary joint
    d = full.createData()
    for t in (-0.7, 0.4):
        # joint2 at its neutral 0, joint3 at 0.5 · 0 + 0.1
        pin.framesForwardKinematics(full, d, np.array([t, 0.0, 0.1]))
        np.testing.assert_allclose(
            robot.frame_position(np.array([t]), "tip"), d.oMf[full.getFrameId("tip")].translation, atol=1e-12
        )
    (tmp_path / "s.toml").write_text(
        f'[robot]\nurdf = "{mimic_urdf}"\nlocked_joints = ["joint2", "joint3"]\n'
        "[cycle]\npoints = [[0.3], [-0.2], [0.1]]\ndurations = [1.0, 1.0, 1.0]\n"
        "[simulation]\ncycles = 3\ndt = 1e-3\n"
    )
    assert main(["run", str(tmp_path / "s.toml"), "--out", str(tmp_path / "out")]) == 0
    assert json.loads((tmp_path / "out" / "summary.json").read_text())["nv"] == 1


# ----------------------------------------------------------------------------- the listing
def test_robots_lists_continuous_arms_as_loading_and_names_the_joints_to_lock():
    groups = available_robots()
    for name in CONTINUOUS_ARMS:
        assert name in groups["example-robot-data"]
        assert ca.load_robot(name).continuous_joints  # listed as loading: it does, continuous joints free
    locks = {e.split(" ", 1)[0]: e for e in groups[LOCKS_GROUP]}
    assert locks["panda"] == "panda (lock panda_finger_joint1, panda_finger_joint2: mimic joints)"
    assert (
        locks["bravo7_gripper"] == "bravo7_gripper (lock bravo_finger1_joint, bravo_finger2_joint: they move no mass)"
    )
    with pytest.raises(RobotModelError, match="panda_finger_joint2"):
        ca.load_robot("panda")
    with pytest.raises(RobotModelError, match="bravo_finger1_joint, bravo_finger2_joint; lock them"):
        ca.load_robot("bravo7_gripper")
    assert ca.load_robot("bravo7_gripper", locked_joints=["bravo_finger1_joint", "bravo_finger2_joint"]).nv == 6
    refused = {e.split(" ", 1)[0]: e for e in groups["refused"]}
    assert not set(CONTINUOUS_ARMS) & set(refused) and not any("continuous" in e for e in refused.values())

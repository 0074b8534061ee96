"""The payload on MuJoCo's model: its B(q) and g(q) are those of Pinocchio's model with the payload."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from cyclic_arm.errors import ConfigError
from cyclic_arm.robot import Payload, with_payload
from cyclic_arm.sim.plants.mujoco import mujoco_xml
from cyclic_arm.sim.plants.mujoco_payload import PAYLOAD_BODY, attach_payload, payload_body

mujoco = pytest.importorskip("mujoco")

CASES = [("ur5", Payload("tool0", 0.5, (0.0, 0.0, 0.05))), ("panda", Payload("panda_hand", 1.0, (0.01, -0.02, 0.1)))]


def compiled(robot, payload=None):
    """MuJoCo's model of ``robot`` from its URDF, with ``payload`` attached when given, gravity as Pinocchio's."""
    xml = mujoco_xml(robot)
    spec = mujoco.MjSpec.from_string(xml)
    if payload is not None:
        attach_payload(spec, *payload_body(robot, payload, xml), payload)
    model = spec.compile()
    model.opt.gravity[:] = np.array(robot.model.gravity.linear)
    return model


def dynamics(model, robot, q):
    """(B(q), g(q)) of MuJoCo's ``model`` in the robot's joint order: mj_fullM and qfrc_bias at rest."""
    jids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in robot.joint_names]
    assert min(jids) >= 0 and model.nv == robot.nv
    vi, qi = [model.jnt_dofadr[j] for j in jids], [model.jnt_qposadr[j] for j in jids]
    data = mujoco.MjData(model)
    data.qpos[qi], data.qvel[:] = q, 0.0
    mujoco.mj_forward(model, data)
    full = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, full)
    return full[np.ix_(vi, vi)], np.array(data.qfrc_bias[vi])


def pinocchio_dynamics(robot, q):
    data = robot.model.createData()
    b = pin.crba(robot.model, data, q)
    return np.triu(b) + np.triu(b, 1).T, np.array(pin.computeGeneralizedGravity(robot.model, data, q))


def relative(a, b):
    return float(np.abs(a - b).max() / np.abs(b).max())


@pytest.mark.parametrize(("arm", "payload"), CASES)
def test_mujoco_with_the_payload_equals_pinocchio_with_it(request, arm, payload):
    nominal = request.getfixturevalue(arm)
    loaded = with_payload(nominal, payload)
    with_mass, without = compiled(nominal, payload), compiled(nominal)
    rng = np.random.default_rng(3)
    for q in rng.uniform(np.maximum(nominal.lower, -np.pi), np.minimum(nominal.upper, np.pi), (5, nominal.nv)):
        b_pin, g_pin = pinocchio_dynamics(loaded, q)
        b_mj, g_mj = dynamics(with_mass, nominal, q)
        assert relative(b_mj, b_pin) < 1e-8 and relative(g_mj, g_pin) < 1e-8
        # without the payload MuJoCo is far from the loaded model: the comparison above can fail
        b_bare, g_bare = dynamics(without, nominal, q)
        assert relative(b_bare, b_pin) > 1e-3 and relative(g_bare, g_pin) > 1e-3


def test_the_payload_body_is_welded_to_the_frames_link(ur5):
    payload = Payload("tool0", 0.5, (0.0, 0.0, 0.05))
    link, translation, rotation = payload_body(ur5, payload, mujoco_xml(ur5))
    assert link == "wrist_3_link"  # the child link of tool0's parent joint, wrist_3_joint
    # the URDF's wrist_3_link-tool0_fixed_joint: xyz = (0, 0.0823, 0), rpy = (-π/2, 0, 0)
    np.testing.assert_allclose(translation, [0.0, 0.0823, 0.0], atol=1e-12)
    np.testing.assert_allclose(rotation, [[1, 0, 0], [0, 0, 1], [0, -1, 0]], atol=1e-10)
    model = compiled(ur5, payload)
    body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, PAYLOAD_BODY)
    assert model.body_jntnum[body] == 0 and model.body(body).parentid == model.body(link).id
    assert model.body_mass[body] == 0.5
    np.testing.assert_array_equal(model.body_inertia[body], 0.0)
    # its frame is tool0: world pose of the MuJoCo body against Pinocchio's frame, at some q
    q = np.array([0.3, -1.1, 0.9, -0.4, 0.6, 0.2])
    data = mujoco.MjData(model)
    data.qpos[:] = q
    mujoco.mj_kinematics(model, data)
    pdata = ur5.model.createData()
    pin.framesForwardKinematics(ur5.model, pdata, q)
    oMf = pdata.oMf[ur5.model.getFrameId("tool0")]
    np.testing.assert_allclose(data.xpos[body], oMf.translation, atol=1e-12)
    np.testing.assert_allclose(data.xmat[body].reshape(3, 3), oMf.rotation, atol=1e-12)


@pytest.mark.hostile_api
def test_bad_targets_are_refused(ur5):
    with pytest.raises(ConfigError, match=r"^plant\.payload\.frame: frame 'base_link' .*fixed to the base"):
        payload_body(ur5, Payload("base_link", 1.0), mujoco_xml(ur5))
    with pytest.raises(ConfigError, match=r"^plant\.payload\.frame: unknown frame 'hand'"):
        payload_body(ur5, Payload("hand", 1.0), mujoco_xml(ur5))
    spec = mujoco.MjSpec.from_string(mujoco_xml(ur5))
    with pytest.raises(ConfigError, match=r"^plant\.payload\.frame: MuJoCo's model has no body 'nolink'"):
        attach_payload(spec, "nolink", np.zeros(3), np.eye(3), Payload("tool0", 1.0))
    attach_payload(spec, "wrist_3_link", np.zeros(3), np.eye(3), Payload("tool0", 1.0))
    with pytest.raises(ConfigError, match=r"already has a body 'cyclic_arm_payload'"):
        attach_payload(spec, "wrist_3_link", np.zeros(3), np.eye(3), Payload("tool0", 1.0))

"""A payload on a frame: B and g gain exactly the point mass's terms, and nothing else changes."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pinocchio as pin
import pytest

import cyclic_arm as ca
from cyclic_arm.errors import ConfigError
from cyclic_arm.robot import Payload, with_payload

CASES = [("ur5", Payload("tool0", 0.5, (0.0, 0.0, 0.05))), ("panda", Payload("panda_hand", 1.0, (0.01, -0.02, 0.1)))]


def point_jacobian(robot: ca.Robot, payload: Payload, q: np.ndarray) -> np.ndarray:
    """3×n linear Jacobian of the payload point, from a frame added at it in a copy of the nominal model."""
    model = pin.Model(robot.model)
    parent = model.frames[model.getFrameId(payload.frame)]
    at_point = parent.placement * pin.SE3(np.eye(3), np.array(payload.com))
    fid = model.addFrame(pin.Frame("payload_point", parent.parentJoint, at_point, pin.FrameType.OP_FRAME))
    data = model.createData()
    return pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)[:3]


def point_position(robot: ca.Robot, payload: Payload, q: np.ndarray) -> np.ndarray:
    """World position of the payload point [m]: frame origin plus its rotation times com."""
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    oMf = data.oMf[robot.model.getFrameId(payload.frame)]
    return oMf.translation + oMf.rotation @ np.array(payload.com)


def inertias(robot: ca.Robot) -> list[tuple]:
    return [(i.mass, tuple(i.lever), tuple(map(tuple, i.inertia))) for i in robot.model.inertias]


def samples(robot: ca.Robot, count: int = 5, seed: int = 11) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.uniform(np.maximum(robot.lower, -np.pi), np.minimum(robot.upper, np.pi), (count, robot.nv))


@pytest.mark.parametrize(("arm", "payload"), CASES)
def test_the_point_jacobian_is_that_of_the_points_position(request, arm, payload):
    """The reference Jacobian itself, against central differences of the point's position."""
    robot, h = request.getfixturevalue(arm), 1e-6
    for q in samples(robot, 2):
        fd = np.column_stack([(point_position(robot, payload, q + h * e) - point_position(robot, payload, q - h * e))
                              / (2 * h) for e in np.eye(robot.nv)])
        np.testing.assert_allclose(point_jacobian(robot, payload, q), fd, rtol=0, atol=1e-8)


@pytest.mark.parametrize(("arm", "payload"), CASES)
def test_inertia_and_gravity_gain_the_point_mass_terms(request, arm, payload):
    nominal = request.getfixturevalue(arm)
    loaded = with_payload(nominal, payload)
    m, g_vec = payload.mass, np.array(nominal.model.gravity.linear)
    assert np.linalg.norm(g_vec) > 9.0
    for q in samples(nominal):
        jp = point_jacobian(nominal, payload, q)
        np.testing.assert_allclose(loaded.mass_matrix(q) - nominal.mass_matrix(q), m * jp.T @ jp, rtol=0, atol=1e-8)
        np.testing.assert_allclose(loaded.gravity_torque(q) - nominal.gravity_torque(q), -m * jp.T @ g_vec,
                                   rtol=0, atol=1e-8)
        assert np.abs(m * jp.T @ jp).max() > 1e-2  # the payload is felt: the check could fail


@pytest.mark.parametrize(("arm", "payload"), CASES)
def test_the_original_robot_is_unchanged_and_the_rest_is_kept(request, arm, payload):
    nominal = request.getfixturevalue(arm)
    before, q = inertias(nominal), samples(nominal, 1)[0]
    b, g = nominal.mass_matrix(q), nominal.gravity_torque(q)
    loaded = with_payload(nominal, payload)
    assert inertias(nominal) == before and nominal.name == arm
    np.testing.assert_array_equal(nominal.mass_matrix(q), b)
    np.testing.assert_array_equal(nominal.gravity_torque(q), g)
    assert loaded.model is not nominal.model and loaded.data is not nominal.data
    assert loaded.name == f"{arm}+payload"
    assert (loaded.urdf_path, loaded.package_dirs, loaded.locked_joints, loaded.mesh_roots) == (
        nominal.urdf_path, nominal.package_dirs, nominal.locked_joints, nominal.mesh_roots)
    assert loaded.joint_names == nominal.joint_names and loaded.frame_names == nominal.frame_names
    for attr in ("lower", "upper", "velocity_limit", "effort_limit"):
        np.testing.assert_array_equal(getattr(loaded, attr), getattr(nominal, attr))
    np.testing.assert_array_equal(loaded.model.armature, nominal.model.armature)
    np.testing.assert_array_equal(loaded.model.gravity.linear, nominal.model.gravity.linear)
    # only the frame's parent body changed
    j = nominal.model.frames[nominal.model.getFrameId(payload.frame)].parentJoint
    changed = [i for i, (a, c) in enumerate(zip(inertias(loaded), before, strict=True)) if a != c]
    assert changed == [j]
    assert loaded.model.inertias[j].mass == pytest.approx(nominal.model.inertias[j].mass + payload.mass, abs=1e-15)


@pytest.mark.parametrize(("arm", "frame"), [("ur5", "tool0"), ("panda", "panda_hand"), ("panda", "panda_link4")])
def test_mass_zero_gives_the_identical_model(request, arm, frame):
    nominal = request.getfixturevalue(arm)
    loaded = with_payload(nominal, Payload(frame, 0.0, (0.1, 0.2, 0.3)))
    assert inertias(loaded) == inertias(nominal)  # exactly: adding a zero mass would round panda_link4's lever
    for q in samples(nominal, 3):
        np.testing.assert_array_equal(loaded.mass_matrix(q), nominal.mass_matrix(q))
        np.testing.assert_array_equal(loaded.gravity_torque(q), nominal.gravity_torque(q))


def test_continuous_joints_stay_continuous():
    arm = ca.load_robot("double_pendulum_continuous")
    payload = Payload("link2", 0.3, (0.0, 0.0, 0.2))
    loaded = with_payload(arm, payload)
    assert loaded.continuous_joints == arm.continuous_joints == ("joint1", "joint2")
    assert loaded.original_model.nq == arm.original_model.nq == 4
    q = np.array([0.7, -2.5])
    jp = point_jacobian(arm, payload, q)
    np.testing.assert_allclose(loaded.mass_matrix(q) - arm.mass_matrix(q), 0.3 * jp.T @ jp, rtol=0, atol=1e-10)


def test_the_payload_is_a_frozen_value_with_a_json_summary():
    p = Payload("tool0", 2, [0, np.float32(0.5), 1])
    assert p.mass == 2.0 and isinstance(p.mass, float)
    assert p.com == (0.0, 0.5, 1.0) and all(type(c) is float for c in p.com)
    assert json.loads(json.dumps(p.summary())) == {"frame": "tool0", "mass": 2.0, "com": [0.0, 0.5, 1.0]}
    assert Payload("tool0", 1.0).com == (0.0, 0.0, 0.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.mass = 3.0  # type: ignore[misc]


@pytest.mark.parametrize(
    ("kwargs", "field", "message"),
    [
        ({"frame": "", "mass": 1.0}, "frame", "must be a non-empty string"),
        ({"frame": 3, "mass": 1.0}, "frame", "must be a non-empty string"),
        ({"frame": "tool0", "mass": -0.1}, "mass", "must be >= 0"),
        ({"frame": "tool0", "mass": float("nan")}, "mass", "must be finite"),
        ({"frame": "tool0", "mass": float("inf")}, "mass", "must be finite"),
        ({"frame": "tool0", "mass": True}, "mass", "must be a number, got bool"),
        ({"frame": "tool0", "mass": "1"}, "mass", "must be a number, got str"),
        ({"frame": "tool0", "mass": 1.0, "com": (0.0, 0.1)}, "com", "must be 3 finite values"),
        ({"frame": "tool0", "mass": 1.0, "com": (0.0, 0.1, 0.2, 0.3)}, "com", "must be 3 finite values"),
        ({"frame": "tool0", "mass": 1.0, "com": (0.0, float("nan"), 0.0)}, "com", "must be 3 finite values"),
        ({"frame": "tool0", "mass": 1.0, "com": "abc"}, "com", "must be 3 finite values"),
    ],
)
@pytest.mark.hostile_api
def test_bad_payload_values_are_refused_naming_the_field(kwargs, field, message):
    with pytest.raises(ConfigError, match=rf"^plant\.payload\.{field}: {message}") as err:
        Payload(**kwargs)
    assert err.value.field == f"plant.payload.{field}"


@pytest.mark.hostile_api
def test_an_unknown_frame_is_refused_with_valid_ones(ur5):
    with pytest.raises(ConfigError, match=r"^plant\.payload\.frame: unknown frame 'tool9' on robot 'ur5'; ") as err:
        with_payload(ur5, Payload("tool9", 1.0))
    assert err.value.field == "plant.payload.frame"
    assert "tool0" in err.value.message and "wrist_3_link" in err.value.message
    assert "base_link" not in err.value.message  # a frame fixed to the base is no suggestion


@pytest.mark.parametrize("frame", ["base_link", "universe", "world"])
@pytest.mark.hostile_api
def test_a_frame_fixed_to_the_base_is_refused(ur5, frame):
    message = rf"^plant\.payload\.frame: frame '{frame}' of robot 'ur5' is fixed to the base: it carries no load$"
    with pytest.raises(ConfigError, match=message):
        with_payload(ur5, Payload(frame, 1.0))

"""The per-step surface evaluators agree with the Constraint methods (and pick the shared-data path)."""

import numpy as np
import pinocchio as pin
import pytest

from cyclic_arm import load_robot
from cyclic_arm.constraint import FrameLine, FramePlane, FrameSphere
from cyclic_arm.constraint.kinematics import SurfaceKinematics, surface_kinematics


@pytest.fixture(scope="module")
def ur5():
    return load_robot("ur5")


def _surfaces(robot):
    q0 = np.array([0.0, -1.2, 1.6, -1.97, -1.57, 0.0])
    p0 = robot.frame_position(q0, "tool0")
    return [FramePlane(robot, "tool0", [0.3, -0.2, 1.0], 0.4), FrameLine(robot, "tool0", p0, [0.1, 1.0, 0.2]),
            FrameSphere(robot, "tool0", p0 + np.array([0.1, 0.0, 0.0]), 0.3)]


def test_values_jacobians_and_drift_match_the_constraint(ur5):
    rng = np.random.default_rng(3)
    model = ur5.simulation_model(0.7)  # a copy with raised armature, as the simulator uses
    data = model.createData()
    for con in _surfaces(ur5):
        kin = surface_kinematics(con, model, data, source=ur5.model)
        assert kin.shares_data == (con.affine() is not None)
        for _ in range(5):
            q, v = rng.uniform(-2, 2, 6), rng.normal(size=6)
            jac = np.zeros((con.m, 6))
            big = kin.at(q, jac)
            val, ref = con.value_jacobian(q)
            np.testing.assert_allclose(kin.val, val, atol=1e-14)
            np.testing.assert_allclose(jac, ref, atol=1e-14)
            assert big == pytest.approx(np.abs(val).max(), abs=1e-15)
            pin.computeAllTerms(model, data, q, v)  # the simulator's dynamics pass on the shared data
            np.testing.assert_allclose(kin.drift(q, v), con.drift(q, v), atol=1e-13)


def test_another_robot_model_falls_back_to_the_generic_evaluator(ur5):
    two = load_robot("two_link_paper")
    wall = FramePlane(two, "tip", [-1.0, 0.0, 0.0], -0.6)
    model = ur5.model
    kin = surface_kinematics(wall, model, model.createData())
    assert type(kin) is SurfaceKinematics and not kin.shares_data
    same = surface_kinematics(wall, two.simulation_model(1.0), two.model.createData(), source=two.model)
    assert same.shares_data

"""The tick forms of law (10) (cyclic_arm.inner.force_laws) against their formulas built here."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from problems import partition

from cyclic_arm.errors import ConfigError
from cyclic_arm.inner.force_laws import FORCE_LAWS, CompliantForceLaw, check_force_law


def test_the_compliant_law_is_its_formula_built_independently(wall_scene):
    """f = (1/ε) S̃ x − J̃'[u_χ + k(u_χ − χ)] with (I + (dt/ε) E_I B⁻¹ S̃) x = u_ζ − ζ̇, B from CRBA here."""
    robot, ctrl, true = wall_scene
    eps, dt, k = 1e-3, 1e-3, 0.4
    data = robot.model.createData()
    inertia = robot.mass_matrix
    law = CompliantForceLaw(true, ctrl.chart, eps=eps, dt=dt, inertia=inertia, force_gain=k)
    q, qdot = ctrl.joint_points[1] + np.array([0.01, -0.02]), np.array([0.3, -0.2])
    u_zeta, u_chi, chi = np.array([0.25]), np.array([7.0]), np.array([6.5])
    jac = true.jacobian(q)
    s = partition(ctrl, jac)
    b = pin.crba(robot.model, data, q)
    b = np.triu(b) + np.triu(b, 1).T
    ind = ctrl.chart.independent
    x = np.linalg.solve(np.eye(1) + dt / eps * np.linalg.inv(b)[ind] @ s, u_zeta - qdot[ind])
    expected = s @ x / eps - jac.T @ (u_chi + k * (u_chi - chi))
    np.testing.assert_allclose(law.torque(q, qdot, u_zeta, u_chi, chi), expected, rtol=1e-12)
    # dt → 0: the tangential term is law (10)'s, (1/ε) S̃ (u_ζ − ζ̇)
    fine = CompliantForceLaw(true, ctrl.chart, eps=eps, dt=1e-12, inertia=inertia, force_gain=k)
    tangent = fine.torque(q, qdot, u_zeta, u_chi, chi) + jac.T @ (u_chi + k * (u_chi - chi))
    np.testing.assert_allclose(tangent, s @ (u_zeta - qdot[ind]) / eps, rtol=1e-8)



@pytest.mark.hostile_api
def test_the_registry_and_its_checks():
    assert set(FORCE_LAWS) == {"paper", "compliant"}
    assert check_force_law("compliant", 0.5) == ("compliant", 0.5)
    for name, k, field in (("stiff", 0.0, "plant.force_law"), (3, 0.0, "plant.force_law"),
                           ("compliant", 1.0, "plant.force_gain"), ("compliant", float("nan"), "plant.force_gain"),
                           ("paper", 0.5, "plant.force_gain")):
        with pytest.raises(ConfigError) as err:
            check_force_law(name, k)
        assert err.value.field == field


def test_the_compliant_brake_is_backward_euler_damping(wall_scene):
    """brake = −(1/ε) q̇⁺ with B (q̇⁺ − q̇)/dt = −(1/ε) q̇⁺: the velocity after one tick of that damping alone."""
    robot, ctrl, true = wall_scene
    eps, dt = 1e-3, 1e-3
    law = CompliantForceLaw(true, ctrl.chart, eps=eps, dt=dt, inertia=robot.mass_matrix)
    q, qdot = ctrl.joint_points[0], np.array([2.0, -3.0])
    b = pin.crba(robot.model, robot.model.createData(), q)
    b = np.triu(b) + np.triu(b, 1).T
    after = -law.brake(q, qdot) * eps  # q̇⁺
    np.testing.assert_allclose(b @ (after - qdot) / dt, -after / eps, rtol=1e-10)
    assert np.linalg.norm(after) < np.linalg.norm(qdot) / 2  # it brakes hard, and without overshoot
    assert after @ qdot > 0

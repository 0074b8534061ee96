"""The tick forms of law (10) (cyclic_arm.inner.contact) against their formulas built here."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from problems import ROOT

from cyclic_arm.errors import ConfigError
from cyclic_arm.inner.contact import FORCE_LAWS, CompliantLaw, PaperLaw, check_force_law
from cyclic_arm.scenario import load_scenario
from cyclic_arm.scenario.build import build_hybrid

WALL = ROOT / "examples" / "scenarios" / "wall_two_link.toml"


@pytest.fixture(scope="module")
def wall():
    robot, ctrl, kw = build_hybrid(load_scenario(WALL))
    return robot, ctrl, kw["constraint"]


def _partition(ctrl, jac):
    """S̃ by coordinate partitioning, built here from J̃ (2 joints, 1 row): S̃_I = 1, J̃ S̃ = 0."""
    ind, dep = ctrl.chart.independent, np.setdiff1d([0, 1], ctrl.chart.independent)
    s = np.zeros((2, 1))
    s[ind, 0] = 1.0
    s[dep, 0] = -jac[0, ind] / jac[0, dep]
    return s


def test_the_compliant_law_is_its_formula_built_independently(wall):
    """f = (1/ε) S̃ x − J̃'[u_χ + k(u_χ − χ)] with (I + (dt/ε) E_I B⁻¹ S̃) x = u_ζ − ζ̇, B from CRBA here."""
    robot, ctrl, true = wall
    eps, dt, k = 1e-3, 1e-3, 0.4
    data = robot.model.createData()
    inertia = robot.mass_matrix
    law = CompliantLaw(true, ctrl.chart, eps=eps, dt=dt, inertia=inertia, force_gain=k)
    q, qdot = ctrl.joint_points[1] + np.array([0.01, -0.02]), np.array([0.3, -0.2])
    u_zeta, u_chi, chi = np.array([0.25]), np.array([7.0]), np.array([6.5])
    jac = true.jacobian(q)
    s = _partition(ctrl, jac)
    b = pin.crba(robot.model, data, q)
    b = np.triu(b) + np.triu(b, 1).T
    ind = ctrl.chart.independent
    x = np.linalg.solve(np.eye(1) + dt / eps * np.linalg.inv(b)[ind] @ s, u_zeta - qdot[ind])
    expected = s @ x / eps - jac.T @ (u_chi + k * (u_chi - chi))
    np.testing.assert_allclose(law.torque(q, qdot, u_zeta, u_chi, chi), expected, rtol=1e-12)
    # dt → 0: the tangential term is law (10)'s, (1/ε) S̃ (u_ζ − ζ̇)
    fine = CompliantLaw(true, ctrl.chart, eps=eps, dt=1e-12, inertia=inertia, force_gain=k)
    tangent = fine.torque(q, qdot, u_zeta, u_chi, chi) + jac.T @ (u_chi + k * (u_chi - chi))
    np.testing.assert_allclose(tangent, s @ (u_zeta - qdot[ind]) / eps, rtol=1e-8)
    # its start values make it deliver the holding torque at the start's state and force
    f_hold = np.array([-2.0, 3.5])
    np.testing.assert_allclose(law.torque(q, qdot, *law.start(q, qdot, f_hold, chi), chi), f_hold, rtol=1e-10)


@pytest.mark.parametrize("plant_damps", [True, False])
def test_the_paper_law_starts_where_it_delivers_the_holding_torque(wall, plant_damps):
    """Law (10) on the arm (the plant's (1/ε) q̇ taken off) equals f_hold at the start's state and force."""
    _, ctrl, true = wall
    eps = 1e-3
    law = PaperLaw(true, ctrl.chart, eps=eps, damping_in_plant=plant_damps)
    q, qdot, chi, f_hold = ctrl.joint_points[0], np.array([0.1, 0.05]), np.array([5.0]), np.array([1.5, -0.7])
    on_arm = law.torque(q, qdot, *law.start(q, qdot, f_hold, chi), chi) - (qdot / eps if plant_damps else 0.0)
    np.testing.assert_allclose(on_arm, f_hold, rtol=1e-9)


def test_the_registry_and_its_checks():
    assert set(FORCE_LAWS) == {"paper", "compliant"}
    assert check_force_law("compliant", 0.5) == ("compliant", 0.5)
    for name, k, field in (("stiff", 0.0, "plant.force_law"), (3, 0.0, "plant.force_law"),
                           ("compliant", 1.0, "plant.force_gain"), ("compliant", float("nan"), "plant.force_gain"),
                           ("paper", 0.5, "plant.force_gain")):
        with pytest.raises(ConfigError) as err:
            check_force_law(name, k)
        assert err.value.field == field

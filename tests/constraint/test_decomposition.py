"""Section 3's M, N, R, G against a direct solve of the constrained dynamics."""

import numpy as np
import pytest

from cyclic_arm import ConstraintError
from cyclic_arm.constraint import Chart, FramePlane, FrameSphere, check_G, decompose, project


def _kkt(robot, con, q, v, f):
    """Direct solve of B q̈ + c = f + J'χ, J q̈ = −drift (an independent reference)."""
    n, m = robot.nv, con.m
    B = robot.mass_matrix(q)
    c = robot.nonlinear_effects(q, v)
    J = con.jacobian(q)
    K = np.block([[B, -J.T], [J, np.zeros((m, m))]])
    sol = np.linalg.solve(K, np.r_[f - c, -con.drift(q, v)])
    return sol[:n], sol[n:]


@pytest.mark.parametrize("which", ["wall", "sphere_ur5", "plane_ur5"])
def test_decomposition_solves_constrained_dynamics(which, two_link, ur5, wall, rng):
    if which == "wall":
        robot, con, q0 = two_link, wall, np.array([-1.2, 2.0])
    elif which == "sphere_ur5":
        robot, con = ur5, FrameSphere(ur5, "tool0", [0.2, 0.1, 0.3], 0.35)
        q0 = np.array([0.1, -1.2, 1.5, -1.9, -1.5, 0.3])
    else:
        robot, con = ur5, FramePlane(ur5, "tool0", [0.0, 0.0, 1.0], 0.2)
        q0 = np.array([0.1, -1.2, 1.5, -1.9, -1.5, 0.3])
    q = project(con, q0)
    chart = Chart(con, q)
    S, J, B = chart.tangent(q), con.jacobian(q), robot.mass_matrix(q)
    dec = decompose(B, S, J)
    np.testing.assert_allclose(dec.M, S.T @ B @ S, rtol=1e-12)
    np.testing.assert_allclose(dec.R, J @ J.T, rtol=1e-12)
    np.testing.assert_allclose(dec.N, J @ B @ S, rtol=1e-12)
    assert np.linalg.eigvalsh(dec.M)[0] > 0
    zd = rng.normal(size=chart.dim)
    v = S @ zd
    f = rng.normal(size=robot.nv)
    rt = S @ rng.normal(size=chart.dim) * 0.1
    a, chi = _kkt(robot, con, q, v, f + rt)
    w = chart.second_order(q, zd)
    gamma = robot.nonlinear_effects(q, v) + B @ w  # γ = c + B·s_{,jk}ζ̇_jζ̇_k
    zdd, chi_dec = dec.accelerations(f, gamma, rt)
    np.testing.assert_allclose(zdd, a[chart.independent], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(chi_dec, chi, rtol=1e-9, atol=1e-9)
    # (7): B S ζ̈ + γ = f + r^n + r^t
    np.testing.assert_allclose(B @ S @ zdd + gamma, f + J.T @ chi + rt, atol=1e-9)


@pytest.mark.hostile_api
def test_rank_deficient_g_is_refused(two_link, wall):
    q = project(wall, np.array([-1.2, 2.0]))
    J = wall.jacobian(q)
    with pytest.raises(ConstraintError, match="rank-deficient"):
        check_G(J.T, J)  # S parallel to the normal: G = [J; J]
    with pytest.raises(ConstraintError, match="rank-deficient"):
        decompose(two_link.mass_matrix(q), np.array([[1.0], [0.0]]), np.zeros((1, 2)))
    assert check_G(Chart(wall, q).tangent(q), J) < 1e3

"""The chart s(ζ): on the surface, its derivatives, re-partitioning, projection."""

import numpy as np
import pytest

from cyclic_arm import ConstraintError
from cyclic_arm.constraint import Chart, FrameLine, FramePlane, FrameSphere, choose_partition, project


def _charts(two_link, ur5, wall):
    q2 = project(wall, np.array([-1.2, 2.0]))
    sphere = FrameSphere(ur5, "tool0", [0.2, 0.1, 0.3], 0.35)
    line = FrameLine(ur5, "tool0", [0.3, 0.1, 0.4], [0.0, 1.0, 0.2])
    q_ur = np.array([0.1, -1.2, 1.5, -1.9, -1.5, 0.3])
    return [(wall, q2), (sphere, project(sphere, q_ur)), (line, project(line, q_ur))]


def test_chart_on_surface(two_link, ur5, wall, rng):
    for con, q0 in _charts(two_link, ur5, wall):
        chart = Chart(con, q0)
        assert chart.dim == con.n - con.m
        assert sorted(np.r_[chart.independent, chart.dependent].tolist()) == list(range(con.n))
        for _ in range(5):
            zeta = chart.zeta(q0) + rng.uniform(-0.1, 0.1, chart.dim)
            q = chart.s(zeta)
            assert np.max(np.abs(con.value(q))) <= 1e-12
            np.testing.assert_array_equal(q[chart.independent], zeta)


def test_tangent_and_second_order_match_finite_differences(two_link, ur5, wall, rng):
    for con, q0 in _charts(two_link, ur5, wall):
        chart = Chart(con, q0)
        z0 = chart.zeta(q0)
        q = chart.s(z0)
        h = 1e-6
        fd = np.array([(chart.s(z0 + h * e, q) - chart.s(z0 - h * e, q)) / (2 * h) for e in np.eye(chart.dim)]).T
        S = chart.tangent(q)
        np.testing.assert_allclose(S, fd, atol=1e-7)
        np.testing.assert_allclose(con.jacobian(q) @ S, 0.0, atol=1e-13)  # S spans the tangent space
        zd = rng.normal(size=chart.dim)
        def d2(hh, chart=chart, z0=z0, zd=zd, q=q):
            return (chart.s(z0 + hh * zd, q) - 2 * q + chart.s(z0 - hh * zd, q)) / hh**2

        fd2 = (4 * d2(1e-3) - d2(2e-3)) / 3  # Richardson: O(h⁴) truncation, 1e-13/h² rounding
        np.testing.assert_allclose(chart.second_order(q, zd), fd2, atol=1e-6)


def test_repartition_when_ill_conditioned(two_link, wall):
    # ζ = q1 needs ∂x/∂q2 = -0.7 sin(q1 + q2) ≠ 0; near a horizontal link 2 it is ill-conditioned
    q_good = project(wall, np.array([-1.2, 2.0]))
    chart = Chart(wall, q_good, independent=[0])
    assert chart.well_conditioned(q_good)
    q1 = np.arccos(-1.0 / 3.0)  # 0.3 cos q1 + 0.7 = 0.6 with q1 + q2 = 0: link 2 along x
    q_bad = project(wall, np.array([q1, -q1 + 1e-8]))
    assert chart.condition(q_bad) > 1e7
    assert not chart.well_conditioned(q_bad)
    new = chart.repartitioned(q_bad)
    assert new is not chart
    np.testing.assert_array_equal(new.independent, [1])
    assert new.condition(q_bad) < 10.0


@pytest.mark.hostile_api
def test_choose_partition_and_projection_errors(two_link, wall):
    jacs = [np.array([[1.0, 0.0, 2.0]]), np.array([[0.5, 0.0, -1.0]])]
    ind, dep = choose_partition(jacs)
    np.testing.assert_array_equal(dep, [2])
    np.testing.assert_array_equal(ind, [0, 1])
    with pytest.raises(ConstraintError, match="rank-deficient"):
        choose_partition([np.zeros((1, 3))])
    far = FramePlane(two_link, "tip", [-1.0, 0.0, 0.0], -2.0)  # x = 2 m: beyond the 1 m reach
    with pytest.raises(ConstraintError, match="cannot project"):
        project(far, np.array([0.3, 0.2]))
    # the planar arm cannot move in z
    flat = FramePlane(two_link, "tip", [0.0, 0.0, 1.0], 0.1)
    with pytest.raises(ConstraintError, match="rank-deficient"):
        project(flat, np.array([0.3, 0.2]))
    with pytest.raises(ConstraintError, match="distinct"):
        Chart(wall, np.array([-1.2, 2.0]), independent=[0, 1])

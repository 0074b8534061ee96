"""Frame constraints: values, Jacobians and drift terms against finite differences of p(q)."""

import numpy as np
import pytest

from cyclic_arm import ConfigError, RobotNotFound
from cyclic_arm.constraint import CallableConstraint, FrameLine, FramePlane, FrameSphere, make_constraint


def _fd_jac(fn, q, h=1e-6):
    return np.array([(fn(q + h * e) - fn(q - h * e)) / (2 * h) for e in np.eye(q.size)]).T


def _fd_second(fn, q, v, h=1e-4):
    """d²/dt² fn(q + t v) at t = 0: the drift (d/dt ∂v/∂q)·q̇ (second differences)."""
    return (fn(q + h * v) - 2 * fn(q) + fn(q - h * v)) / h**2


def _cases(two_link, ur5):
    return [
        (two_link, FramePlane(two_link, "tip", [-1.0, 0.0, 0.0], -0.6), "tip"),
        (two_link, FramePlane(two_link, "tip", [1.0, 2.0, 0.0], 0.1), "tip"),
        (two_link, FrameSphere(two_link, "tip", [0.2, -0.1, 0.0], 0.5), "tip"),
        (ur5, FramePlane(ur5, "tool0", [0.1, -0.2, 1.0], 0.3), "tool0"),
        (ur5, FrameSphere(ur5, "tool0", [0.3, 0.2, 0.1], 0.4), "tool0"),
        (ur5, FrameLine(ur5, "tool0", [0.4, 0.1, 0.3], [1.0, 1.0, 0.5]), "tool0"),
    ]


def test_values_match_geometry(two_link, ur5, rng):
    for robot, con, frame in _cases(two_link, ur5):
        q = rng.uniform(-1.5, 1.5, robot.nv)
        p = robot.frame_position(q, frame)  # independent path: the Robot wrapper's FK
        if isinstance(con, FramePlane):
            expect = [con.normal @ p - con.offset]
        elif isinstance(con, FrameSphere):
            expect = [np.linalg.norm(p - con.center) - con.radius]
        else:
            d = p - con.center
            expect = [np.linalg.norm(d - (d @ con.direction) * con.direction)]
            np.testing.assert_allclose(np.linalg.norm(con.value(q)), expect[0], atol=1e-14)
            continue
        np.testing.assert_allclose(con.value(q), expect, atol=1e-14)


def test_line_basis_is_orthonormal_complement(ur5):
    con = FrameLine(ur5, "tool0", [0.0, 0.0, 0.0], [1.0, 2.0, 3.0])
    np.testing.assert_allclose(con.U.T @ con.U, np.eye(2), atol=1e-14)
    np.testing.assert_allclose(con.U.T @ con.direction, np.zeros(2), atol=1e-14)
    assert con.m == 2


def test_jacobian_and_drift_match_finite_differences(two_link, ur5, rng):
    for robot, con, _ in _cases(two_link, ur5):
        for _ in range(3):
            q = rng.uniform(-1.5, 1.5, robot.nv)
            v = rng.normal(size=robot.nv)
            val, jac, drift = con.evaluate(q, v)
            np.testing.assert_allclose(val, con.value(q), atol=1e-15)
            np.testing.assert_allclose(jac, _fd_jac(con.value, q), atol=1e-8)
            np.testing.assert_allclose(con.jacobian(q), jac, atol=1e-15)
            np.testing.assert_allclose(drift, _fd_second(con.value, q, v), atol=2e-6)
            # the lean drift pass and the combined pass agree
            np.testing.assert_allclose(con.drift(q, v), drift, atol=1e-13)
            # (d/dt J)·q̇ also equals the derivative of J(q + t v)·v
            h = 1e-6
            dj = (con.jacobian(q + h * v) - con.jacobian(q - h * v)) / (2 * h) @ v
            np.testing.assert_allclose(drift, dj, atol=1e-7)


def test_callable_constraint_closed_form():
    # v(q) = |q|² − 1 on R³: J = 2q', drift = 2|q̇|² exactly
    con = CallableConstraint(lambda q: np.array([q @ q - 1.0]), 3, 1, name="unit sphere in joint space")
    q = np.array([0.3, -0.4, 0.8])
    v = np.array([1.0, 0.5, -2.0])
    np.testing.assert_allclose(con.jacobian(q), [2 * q], atol=1e-9)
    np.testing.assert_allclose(con.drift(q, v), [2 * v @ v], rtol=1e-7)
    with_jac = CallableConstraint(lambda q: np.array([q @ q - 1.0]), 3, 1, jacobian=lambda q: 2 * q[None])
    np.testing.assert_allclose(with_jac.drift(q, v), [2 * v @ v], rtol=1e-8)


def test_callable_matches_builtin(two_link, rng):
    plane = FramePlane(two_link, "tip", [-1.0, 0.0, 0.0], -0.6)
    user = CallableConstraint(lambda q: np.array([-two_link.frame_position(q, "tip")[0] + 0.6]), 2, 1)
    for _ in range(3):
        q = rng.uniform(-2, 2, 2)
        v = rng.normal(size=2)
        np.testing.assert_allclose(user.value(q), plane.value(q), atol=1e-15)
        np.testing.assert_allclose(user.jacobian(q), plane.jacobian(q), atol=1e-9)
        np.testing.assert_allclose(user.drift(q, v), plane.drift(q, v), atol=1e-6 * max(1.0, v @ v))


@pytest.mark.hostile_api
def test_make_constraint_and_errors(two_link):
    con = make_constraint(two_link, "sphere", "tip", center=[0, 0, 0], radius=0.8)
    assert isinstance(con, FrameSphere)
    with pytest.raises(ConfigError, match="unknown constraint kind"):
        make_constraint(two_link, "torus", "tip")
    with pytest.raises(ConfigError, match="needs") as exc:
        make_constraint(two_link, "plane", "tip", offset=0.1)
    assert exc.value.field == "constraint.normal"
    with pytest.raises(ConfigError, match="not used"):
        make_constraint(two_link, "plane", "tip", normal=[1, 0, 0], radius=1.0)
    with pytest.raises(ConfigError, match="non-zero"):
        FramePlane(two_link, "tip", [0, 0, 0], 0.0)
    with pytest.raises(ConfigError, match="> 0"):
        FrameSphere(two_link, "tip", [0, 0, 0], -1.0)
    with pytest.raises(RobotNotFound, match="valid frames"):
        FramePlane(two_link, "no_such_frame", [1, 0, 0], 0.0)
    with pytest.raises(ConfigError, match="0 < m < n"):
        FrameLine(two_link, "tip", [0, 0, 0], [1, 0, 0])  # m = 2 = n: no motion left

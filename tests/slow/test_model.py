import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm

import cyclic_arm as ca
from cyclic_arm.slow import CallableBasis, Poly3Basis, triple_integrator


@pytest.mark.parametrize("n", [1, 2, 6])
def test_transition_is_expm_and_closed_form(n):
    model = triple_integrator(n)
    for delta in (0.3, 1.0, 2.5):
        a = model.A
        np.testing.assert_allclose(model.transition(delta), expm(a * delta), atol=1e-13)
        closed = np.eye(3 * n) + a * delta + a @ a * delta**2 / 2
        np.testing.assert_allclose(model.transition(delta), closed, atol=1e-13)


def _integrate_from_rest(model, basis, delta, w):
    """End state of ẏ = A y + V λ(t) w from y(0) = 0, by an independent adaptive integrator."""
    def rhs(t, y):
        return model.A @ y + model.V @ (basis(t, delta) @ w)

    sol = solve_ivp(rhs, (0.0, delta), np.zeros(model.N), method="DOP853", rtol=1e-12, atol=1e-14)
    return sol.y[:, -1]


@pytest.mark.parametrize("delta", [1.0, 0.4])
def test_poly3_input_map_matches_independent_integration(delta):
    n = 2
    model, basis = triple_integrator(n), Poly3Basis(n)
    p = model.input_map(delta, basis)
    rng = np.random.default_rng(3)
    for _ in range(3):
        w = rng.normal(size=3 * n)
        np.testing.assert_allclose(p @ w, _integrate_from_rest(model, basis, delta, w), rtol=1e-9, atol=1e-12)


def test_poly3_input_map_closed_form():
    # u = t^j: q = t^{j+3}/((j+1)(j+2)(j+3)), qdot = t^{j+2}/((j+1)(j+2)), qddot = t^{j+1}/(j+1)
    model, basis, d = triple_integrator(1), Poly3Basis(1), 0.7
    p = model.input_map(d, basis)
    for j in range(3):
        k = j + 1
        expected = [
            d ** (k + 3) / ((k + 1) * (k + 2) * (k + 3)), d ** (k + 2) / ((k + 1) * (k + 2)), d ** (k + 1) / (k + 1)
        ]
        np.testing.assert_allclose(p[:, j], expected, rtol=1e-13)


def test_callable_basis_equals_builtin():
    n = 2
    poly = Poly3Basis(n)
    user = CallableBasis(lambda t, d: np.hstack([t * np.eye(n), t**2 * np.eye(n), t**3 * np.eye(n)]), n, 3 * n)
    model = triple_integrator(n)
    np.testing.assert_allclose(model.input_map(1.0, user), model.input_map(1.0, poly), rtol=1e-12)


@pytest.mark.hostile_api
def test_singular_basis_refused_with_condition_number():
    n = 1
    dup = CallableBasis(lambda t, d: np.array([[t, t, t**2]]), n, 3)
    with pytest.raises(ca.BasisError, match="condition number"):
        triple_integrator(n).input_map(1.0, dup)


@pytest.mark.hostile_api
def test_wrong_size_basis_refused():
    with pytest.raises(ca.BasisError, match="parameters"):
        triple_integrator(2).input_map(1.0, CallableBasis(lambda t, d: np.ones((2, 4)), 2, 4))

"""Min-energy and Legendre bases against closed forms (Gramian, orthogonality, min-norm)."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm, null_space

from cyclic_arm import Cycle, CyclicController
from cyclic_arm.errors import ConfigError
from cyclic_arm.slow import LegendreBasis, MinEnergyBasis, SlowModel, make_basis, triple_integrator
from cyclic_arm.slow.basis import expm_grid


def gramian_triple(n, d):
    """W(δ) = ∫₀^δ e^{As}VVᵀe^{Aᵀs} ds for the triple integrator, from e^{As}V = [s²/2, s, 1]ᵀ ⊗ I."""
    w = np.array([[d**5 / 20, d**4 / 8, d**3 / 6], [d**4 / 8, d**3 / 3, d**2 / 2], [d**3 / 6, d**2 / 2, d]])
    return np.kron(w, np.eye(n))


def gramian_van_loan(a, v, d):
    """Van Loan: expm([[-A, VVᵀ], [0, Aᵀ]] δ) = [[·, F12], [0, F22]], W = F22ᵀ F12."""
    nz = a.shape[0]
    big = np.block([[-a, v @ v.T], [np.zeros((nz, nz)), a.T]])
    f = expm(big * d)
    return f[nz:, nz:].T @ f[:nz, nz:]


def damped_model():
    """A non-nilpotent slow model (damped oscillator per joint), to exercise the expm fallback."""
    a = np.array([[0.0, 1.0], [-4.0, -0.5]])
    v = np.array([[0.0], [1.0]])
    return SlowModel(a, v, ("position", "velocity"), lambda q: np.concatenate([q, [0.0]]), name="oscillator")


@pytest.mark.parametrize("delta", [0.3, 1.0, 2.5])
def test_min_energy_p_is_the_triple_integrator_gramian(delta):
    slow = triple_integrator(2)
    p = slow.input_map(delta, make_basis("min-energy", 2))
    np.testing.assert_allclose(p, gramian_triple(2, delta), rtol=1e-12, atol=1e-14)


def test_min_energy_p_is_the_gramian_for_a_non_nilpotent_model():
    slow = damped_model()
    basis = MinEnergyBasis(slow.A, slow.V)
    np.testing.assert_allclose(slow.input_map(1.3, basis), gramian_van_loan(slow.A, slow.V, 1.3), rtol=1e-10)


def test_expm_grid_series_and_fallback_match_scipy():
    s = np.array([0.0, 0.4, 1.7])
    for a in (triple_integrator(2).A, damped_model().A):
        np.testing.assert_allclose(expm_grid(a, s), np.array([expm(a * x) for x in s]), rtol=1e-12, atol=1e-14)


def test_shifted_legendre_orthogonality_and_explicit_cubic():
    slow = triple_integrator(1)
    b = LegendreBasis(slow.A, slow.V, degree=5)
    delta = 1.7
    # dense trapezoid (independent of the Gauss rule used inside)
    t = np.linspace(0.0, delta, 40001)
    phi = b.raw(t, delta)[:, 0, :]  # (T, D+1)
    gram = np.trapezoid(phi[:, :, None] * phi[:, None, :], t, axis=0)
    np.testing.assert_allclose(gram, b.gram(delta), atol=1e-7)
    np.testing.assert_allclose(np.diag(b.gram(delta)), delta / (2 * np.arange(6) + 1), rtol=1e-15)
    x = t / delta
    np.testing.assert_allclose(phi[:, 3], 20 * x**3 - 30 * x**2 + 12 * x - 1, atol=1e-12)


@pytest.mark.parametrize("degree", [3, 4, 7])
def test_legendre_min_energy_control_equals_the_gramian_control(degree):
    # For the triple integrator the min-energy input is quadratic, inside span Φ: so
    # P = P_Φ G⁻¹ P_Φᵀ is the Gramian and u = λ P⁻¹ y is the min-energy input.
    n, delta = 2, 0.8
    slow = triple_integrator(n)
    leg = make_basis(f"legendre:{degree}", n)
    p = slow.input_map(delta, leg)
    np.testing.assert_allclose(p, gramian_triple(n, delta), rtol=1e-10)
    y = np.random.default_rng(1).standard_normal(3 * n)
    t = np.linspace(0.0, delta, 7)
    u_leg = leg.evaluate(t, delta) @ np.linalg.solve(p, y)
    me = make_basis("min-energy", n)
    u_me = me.evaluate(t, delta) @ np.linalg.solve(gramian_triple(n, delta), y)
    np.testing.assert_allclose(u_leg, u_me, rtol=1e-8, atol=1e-8 * np.abs(u_me).max())


def test_legendre_steers_and_is_the_least_energy_among_its_coefficients():
    n, delta, degree = 1, 1.2, 5
    slow = triple_integrator(n)
    leg = LegendreBasis(slow.A, slow.V, degree)
    y = np.array([0.7, -0.2, 0.4])
    w = np.linalg.solve(slow.input_map(delta, leg), y)
    # steering: integrate the triple integrator with u = λ(t) w from rest (independent ODE solve)
    sol = solve_ivp(lambda t, z: slow.A @ z + slow.V @ (leg(t, delta) @ w), (0.0, delta), np.zeros(3),
                    rtol=1e-11, atol=1e-13)
    np.testing.assert_allclose(sol.y[:, -1], y, atol=1e-8)
    # the coefficients c = K w; every other c + N ξ in the steering set costs more
    c = leg.mixing(delta) @ w
    g = leg.gram(delta)
    null = null_space(leg.steering_map(delta))
    assert null.shape[1] == degree + 1 - 3
    np.testing.assert_allclose(leg.steering_map(delta) @ (c + null[:, 0]), y, atol=1e-10)
    e0 = c @ g @ c
    for xi in np.random.default_rng(2).standard_normal((5, null.shape[1])):
        c2 = c + 0.1 * null @ xi
        assert c2 @ g @ c2 > e0
    # and equals the G-weighted minimum-norm solution computed by a KKT solve
    kkt = np.block([[2 * g, leg.steering_map(delta).T], [leg.steering_map(delta), np.zeros((3, 3))]])
    c_kkt = np.linalg.solve(kkt, np.concatenate([np.zeros(degree + 1), y]))[: degree + 1]
    np.testing.assert_allclose(c, c_kkt, rtol=1e-8, atol=1e-10)


def test_named_bases_in_a_controller():
    cyc = Cycle([[0.5, -0.5], [0.0, 0.0]], [1.0, 1.5])
    for name in ("min-energy", "legendre", "legendre:6"):
        ctrl = CyclicController(cyc, basis=name)
        assert ctrl.slow_radius() == pytest.approx(0.5, abs=1e-9)
        np.testing.assert_allclose(ctrl.P[1], gramian_triple(2, 1.5), rtol=1e-9)


@pytest.mark.parametrize("spec", ["legendre:2", "legendre:x", "chebyshev", "min-energy:3", "poly3:1"])
@pytest.mark.hostile_api
def test_bad_basis_names(spec):
    with pytest.raises(ConfigError, match=r"basis|degree") as err:
        make_basis(spec, 2)
    assert err.value.field == "controller.basis"

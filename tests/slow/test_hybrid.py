"""The stacked slow model (ρ, χ) of Section 3 and its block basis (one-integrator force channel)."""

import numpy as np
import pytest

from cyclic_arm import ConfigError, Cycle, CyclicController
from cyclic_arm.slow import BlockBasis, BumpBasis, Poly3Basis, SlowModel, hybrid_basis, hybrid_model, triple_integrator


def test_equal_blocks_unchanged():
    tri = triple_integrator(2)
    assert tri.n == 2 and tri.block_sizes is None
    assert tri.block_slices() == {"position": slice(0, 2), "velocity": slice(2, 4), "acceleration": slice(4, 6)}


@pytest.mark.hostile_api
def test_block_sizes_validated():
    tri = triple_integrator(1)
    with pytest.raises(ConfigError, match="block_sizes"):
        SlowModel(tri.A, tri.V, tri.blocks, tri.target, block_sizes=(1, 1))


def test_bump_basis_closed_forms():
    mu = BumpBasis(2)
    delta = 1.7
    t = np.array([0.0, delta])
    np.testing.assert_allclose(mu.evaluate(t, delta), 0.0, atol=1e-15)  # vanishes at both ends
    # ∫₀^δ 6 s (δ − s) / δ³ ds = 1
    from cyclic_arm.slow import iterated_integrals

    np.testing.assert_allclose(iterated_integrals(mu, delta, np.array([delta]), 0)[0], np.eye(2), atol=1e-14)


@pytest.mark.parametrize(("p", "m"), [(1, 1), (5, 1), (4, 2)])
def test_stacked_l_p_closed_form(p, m):
    model = hybrid_model(p, m)
    basis = hybrid_basis(p, m)
    assert model.N == 3 * p + m and model.m == p + m and model.n == p + m
    assert basis.size == model.N and basis.m == model.m
    delta = 1.3
    L = model.transition(delta)
    P = model.input_map(delta, basis)
    tri = triple_integrator(p)
    L3 = tri.transition(delta)
    P3 = tri.input_map(delta, Poly3Basis(p))
    np.testing.assert_allclose(L[: 3 * p, : 3 * p], L3, atol=1e-12)
    np.testing.assert_allclose(L[3 * p :, 3 * p :], np.eye(m), atol=1e-15)  # χ_{h,k} = χ_{h,k−1} + Π ω
    np.testing.assert_allclose(P[: 3 * p, : 3 * p], P3, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(P[3 * p :, 3 * p :], np.eye(m), atol=1e-13)  # Π_k = ∫μ_k = I
    np.testing.assert_allclose(P[: 3 * p, 3 * p :], 0.0, atol=1e-15)
    np.testing.assert_allclose(P[3 * p :, : 3 * p], 0.0, atol=1e-15)
    # poly3 on a triple integrator: closed form of ∫ e^{A(δ−t)} V t^j dt for p = 1
    if p == 1:
        d = delta
        expect = np.array([[d**4 / 24, d**5 / 60, d**6 / 120],
                           [d**3 / 6, d**4 / 12, d**5 / 20],
                           [d**2 / 2, d**3 / 3, d**4 / 4]])
        np.testing.assert_allclose(P3, expect, rtol=1e-12)
    target = model.target(np.r_[np.arange(1.0, p + 1), -np.arange(1.0, m + 1)])
    np.testing.assert_allclose(target, np.r_[np.arange(1.0, p + 1), np.zeros(2 * p), -np.arange(1.0, m + 1)])
    assert model.block_slices()["force"] == slice(3 * p, 3 * p + m)


def test_block_basis_layout():
    b = BlockBasis(Poly3Basis(2), BumpBasis(1))
    lam = b.evaluate(np.array([0.4]), 1.0)[0]
    assert lam.shape == (3, 7)
    np.testing.assert_allclose(lam[:2, :6], Poly3Basis(2).evaluate(np.array([0.4]), 1.0)[0])
    np.testing.assert_allclose(lam[2, 6], 6 * 0.4 * 0.6)
    np.testing.assert_allclose(lam[2, :6], 0.0)
    np.testing.assert_allclose(lam[:2, 6], 0.0)


@pytest.mark.parametrize("law", ["paper", "lifted-lqr"])
def test_cyclic_controller_runs_unchanged_on_stacked_model(law):
    p, m = 1, 1
    cyc = Cycle([[0.1, 5.0], [0.4, 10.0], [-0.2, 5.0]], [1.0, 1.0, 1.0])
    ctrl = CyclicController(cyc, basis=hybrid_basis(p, m), slow_model=hybrid_model(p, m), law=law)
    assert ctrl.slow_radius() < 1.0
    # the lifted system reproduces the stacked periodic recursion
    rng = np.random.default_rng(3)
    z = rng.normal(size=4)
    nu = rng.normal(size=(3, 4))
    phi_prev = np.r_[np.zeros(8), z]
    expect, zk = [], z
    for k in range(3):
        zk = ctrl.L[k] @ zk + ctrl.P[k] @ nu[k]
        expect.append(zk)
    np.testing.assert_allclose(ctrl.lifted.step(phi_prev, nu.ravel()), np.concatenate(expect), atol=1e-12)
    # on the exact slow model the law drives the stacked state onto the targets
    ctrl.reset(z)
    for _ in range(60):
        for k in range(3):
            w = ctrl.plan(k, z)
            z = ctrl.L[k] @ z + ctrl.P[k] @ w
            ctrl.observe(k, z)
    np.testing.assert_allclose(z, ctrl.targets[-1], atol=1e-8)


def test_iterated_integrals_of_scalar_shape_bases_equal_the_dense_quadrature():
    """Block and scalar-shape bases (poly3, bump) are integrated part-wise; a CallableBasis of the
    same λ(t) takes the dense path: both agree."""
    from cyclic_arm.slow import CallableBasis, hybrid_basis, iterated_integrals

    basis = hybrid_basis(3, 2)
    dense = CallableBasis(lambda t, d: basis(t, d), basis.m, basis.size, panels=basis.panels)
    t = np.linspace(0.0, 1.3, 11)
    for order in (0, 1, 2):
        np.testing.assert_allclose(iterated_integrals(basis, 1.3, t, order), iterated_integrals(dense, 1.3, t, order),
                                   rtol=1e-13, atol=1e-15)

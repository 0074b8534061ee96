"""Law (10)'s integrators: u_ζ (two integrators of λw) and u_χ (one integrator of μω)."""

import numpy as np

from cyclic_arm.inner import HybridHighGainLoop
from cyclic_arm.slow import hybrid_basis


def test_integrators_closed_form():
    loop = HybridHighGainLoop(1e-3, np.array([0]), 2, 1)
    loop.u_zeta = np.array([0.3])
    loop.u_zeta_dot = np.array([-0.2])
    loop.u_chi = np.array([4.0])
    basis = hybrid_basis(1, 1)
    delta = 1.5
    w = np.array([0.7, -0.4, 0.1, 2.0])  # (w1, w2, w3) on t, t², t³, then ω
    t = np.linspace(0.1, delta, 15)
    uz, uc = loop.feedforward(basis, delta, w, t)
    # ü_ζ = w1 t + w2 t² + w3 t³  =>  u_ζ = u0 + u̇0 t + w1 t³/6 + w2 t⁴/12 + w3 t⁵/20
    expect_z = 0.3 - 0.2 * t + w[0] * t**3 / 6 + w[1] * t**4 / 12 + w[2] * t**5 / 20
    np.testing.assert_allclose(uz[:, 0], expect_z, rtol=1e-12, atol=1e-13)
    # u̇_χ = ω 6 t (δ − t)/δ³  =>  u_χ = χ0 + ω (3 δ t² − 2 t³)/δ³
    expect_c = 4.0 + w[3] * (3 * delta * t**2 - 2 * t**3) / delta**3
    np.testing.assert_allclose(uc[:, 0], expect_c, rtol=1e-12)
    # the slow-level force recursion: χ_{h,k} = χ_{h,k−1} + Π_k ω with Π_k = 1
    np.testing.assert_allclose(loop.u_chi, 4.0 + w[3], rtol=1e-13)
    np.testing.assert_allclose(loop.u_zeta_dot, -0.2 + w[0] * delta**2 / 2 + w[1] * delta**3 / 3 + w[2] * delta**4 / 4,
                               rtol=1e-12)
    np.testing.assert_allclose(loop.u_zeta, expect_z[-1], rtol=1e-12)


def test_reset_holds_the_arm():
    rng = np.random.default_rng(1)
    eps = 1e-3
    loop = HybridHighGainLoop(eps, np.array([1]), 2, 1)
    S = np.array([[0.4], [1.0]])
    Jt = np.array([[1.0, -0.4]])
    f_hold = rng.normal(size=2)
    chi0 = np.array([5.0])
    loop.reset(f_hold, S, Jt, chi0)
    f0, D, C = loop.law(S, Jt, loop.u_zeta, loop.u_chi)
    # law (10) at rest (q̇ = 0) with force χ0: f = f0 − C χ0
    np.testing.assert_allclose(f0 - C @ chi0, f_hold, atol=1e-12)
    v = rng.normal(size=2)
    # D q̇ = (1/ε) S̃ ζ̇ with ζ̇ = q̇_I
    np.testing.assert_allclose(D @ v, S[:, 0] * v[1] / eps, rtol=1e-12)
    np.testing.assert_allclose(C, Jt.T / eps)


def test_torques_over_an_interval_equal_the_law_per_sample():
    """torques() (vectorised over T samples) = f₀ − D q̇ − C χ from law() at each sample."""
    rng = np.random.default_rng(7)
    for n, m, ind in ((2, 1, [0]), (6, 2, [0, 2, 3, 5])):
        loop = HybridHighGainLoop(1e-3, np.array(ind), n, m)
        dep = np.setdiff1d(np.arange(n), ind)
        T = 9
        Jt = rng.normal(size=(T, m, n))
        uz, uc = rng.normal(size=(T, n - m)), rng.normal(size=(T, m))
        v, chi = rng.normal(size=(T, n)), rng.normal(size=(T, m))
        out = loop.torques(Jt, uz, uc, v, chi)
        for t in range(T):
            S = np.zeros((n, n - m))
            S[ind, np.arange(n - m)] = 1.0
            S[dep] = -np.linalg.solve(Jt[t][:, dep], Jt[t][:, ind])
            f0, D, C = loop.law(S, Jt[t], uz[t], uc[t])
            np.testing.assert_allclose(out[t], f0 - D @ v[t] - C @ chi[t], rtol=1e-10, atol=1e-9)

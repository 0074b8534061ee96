import numpy as np

from cyclic_arm.slow import lift


def test_lifted_form_reproduces_recursion_4():
    rng = np.random.default_rng(4)
    nz, r = 6, 4
    L = [rng.normal(size=(nz, nz)) * 0.5 for _ in range(r)]
    P = [rng.normal(size=(nz, nz)) for _ in range(r)]
    sys = lift(L, P)
    z_last = rng.normal(size=nz)
    phi = np.concatenate([rng.normal(size=nz * (r - 1)), z_last])
    for _ in range(3):
        w = rng.normal(size=(r, nz))
        # recursion (4): z_{h+1,1} = L_1 z_{h,r} + P_1 w_1, z_{h+1,k} = L_k z_{h+1,k-1} + P_k w_k
        z = z_last
        expected = []
        for k in range(r):
            z = L[k] @ z + P[k] @ w[k]
            expected.append(z)
        expected = np.concatenate(expected)
        nu = w.ravel()
        np.testing.assert_allclose(sys.Gamma @ expected, sys.Phi @ phi + sys.Omega @ nu, atol=1e-10)
        np.testing.assert_allclose(sys.step(phi, nu), expected, rtol=1e-10, atol=1e-10)
        phi, z_last = expected, expected[-nz:]


def test_lifted_structure():
    nz, r = 2, 3
    L = [np.full((nz, nz), k + 1.0) for k in range(r)]
    P = [np.eye(nz) * (k + 2.0) for k in range(r)]
    sys = lift(L, P)
    np.testing.assert_array_equal(np.diag(sys.Gamma), 1.0)
    np.testing.assert_array_equal(sys.Gamma[2:4, 0:2], -L[1])
    np.testing.assert_array_equal(sys.Gamma[4:6, 2:4], -L[2])
    np.testing.assert_array_equal(sys.Phi[0:2, 4:6], L[0])
    assert np.count_nonzero(sys.Phi) == np.count_nonzero(L[0])
    np.testing.assert_array_equal(sys.Omega[2:4, 2:4], P[1])

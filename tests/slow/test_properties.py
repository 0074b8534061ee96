"""Property-based checks of the slow-level algebra (hypothesis)."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.linalg import expm

from cyclic_arm.slow import Poly3Basis, lift, triple_integrator

deltas = st.floats(min_value=0.05, max_value=5.0, allow_nan=False)


@settings(max_examples=40, deadline=None)
@given(delta=deltas, n=st.integers(1, 4))
def test_poly3_input_map_invertible_and_closed_form(delta, n):
    model = triple_integrator(n)
    p = model.input_map(delta, Poly3Basis(n))
    assert np.linalg.cond(p) < 1e12
    # scalar closed form per joint (kron structure): rows q, q̇, q̈; columns t, t², t³
    k = np.arange(1, 4)
    scalar = np.array([delta ** (k + 3) / ((k + 1) * (k + 2) * (k + 3)), delta ** (k + 2) / ((k + 1) * (k + 2)),
                       delta ** (k + 1) / (k + 1)])
    np.testing.assert_allclose(p, np.kron(scalar, np.eye(n)), rtol=1e-12, atol=1e-15)


@settings(max_examples=40, deadline=None)
@given(delta=deltas, n=st.integers(1, 4))
def test_transition_is_expm(delta, n):
    model = triple_integrator(n)
    np.testing.assert_allclose(model.transition(delta), expm(model.A * delta), rtol=1e-12, atol=1e-12)


@settings(max_examples=30, deadline=None)
@given(durations=st.lists(deltas, min_size=1, max_size=5), n=st.integers(1, 3), seed=st.integers(0, 2**16))
def test_lifted_form_equals_periodic_recursion(durations, n, seed):
    model, basis = triple_integrator(n), Poly3Basis(n)
    L = [model.transition(d) for d in durations]
    P = [model.input_map(d, basis) for d in durations]
    sys = lift(L, P)
    rng = np.random.default_rng(seed)
    r, nz = len(durations), 3 * n
    phi = rng.normal(size=r * nz)
    nu = rng.normal(size=r * nz)
    z = phi[-nz:]
    expected = []
    for k in range(r):
        z = L[k] @ z + P[k] @ nu[k * nz:(k + 1) * nz]
        expected.append(z)
    np.testing.assert_allclose(sys.step(phi, nu), np.concatenate(expected), rtol=1e-9, atol=1e-9)

"""The truncated series e^{As}: against scipy's expm, bit for bit against the full series, and its work."""

import tracemalloc
from math import factorial

import numpy as np
import pytest
from scipy.linalg import expm

from cyclic_arm.slow import LegendreBasis, MinEnergyBasis, Poly3Basis, response, triple_integrator
from cyclic_arm.slow.expm import expm_apply, expm_grid, expm_grid_times, nilpotent_powers
from cyclic_arm.slow.response import slow_states


def full_series(a, s):
    """Σ_{j<N} A^j s^j / j!, every one of the N terms, as the series was summed before truncation."""
    nz = a.shape[0]
    powers = [np.eye(nz)]
    for _ in range(nz):
        powers.append(powers[-1] @ a)
    out = np.zeros((s.size, nz, nz))
    for j in range(nz):
        out += (s[:, None, None] ** j / factorial(j)) * powers[j][None]
    return out


def full_slow_states(a, v, basis, delta, z0, w, t):
    """The slow response with the full (T·Q, N, N) stack of e^{A(t−s)}, the reference formula."""
    from cyclic_arm.slow.basis import gauss_nodes

    x, wq = gauss_nodes(0.0, 1.0, basis.panels)
    s = (t[:, None] * x[None, :]).ravel()
    lam_w = basis.evaluate(s, delta) @ w
    kern = full_series(a, (t[:, None] * (1.0 - x[None, :])).ravel()) @ v
    forced = np.einsum("pnm,pm->pn", kern, lam_w).reshape(t.size, x.size, -1)
    forced = np.einsum("tqn,q,t->tn", forced, wq, t)
    return np.einsum("tij,j->ti", full_series(a, t), z0) + forced


def strictly_upper(n, seed):
    """A random strictly upper-triangular matrix: nilpotent of index n, entries not 0/1."""
    return np.triu(np.random.default_rng(seed).normal(size=(n, n)), 1)


@pytest.mark.parametrize("a", [triple_integrator(3).A, strictly_upper(7, 1)], ids=["triple", "upper"])
def test_truncated_series_is_scipy_expm(a):
    s = np.array([0.0, 0.3, 1.0, 2.7])
    want = np.array([expm(a * x) for x in s])
    np.testing.assert_allclose(expm_grid(a, s), want, rtol=1e-12, atol=1e-13)
    x = np.random.default_rng(2).normal(size=(a.shape[0], 2))
    np.testing.assert_allclose(expm_grid_times(a, s, x), want @ x, rtol=1e-12, atol=1e-12)
    vecs = np.random.default_rng(3).normal(size=(s.size, a.shape[0]))
    np.testing.assert_allclose(expm_apply(a, s, vecs), np.einsum("pij,pj->pi", want, vecs), rtol=1e-12, atol=1e-12)


def test_a_matrix_that_is_not_nilpotent_falls_back_to_expm():
    a = np.array([[0.0, 1.0], [-4.0, -0.5]])
    assert nilpotent_powers(a) is None
    s = np.array([0.2, 1.1])
    np.testing.assert_allclose(
        expm_grid_times(a, s, np.eye(2)[:, 1:]), np.array([expm(a * x)[:, 1:] for x in s]), rtol=1e-12
    )


def test_the_triple_integrator_stops_at_its_third_power():
    # A³ = 0 for [[0, I, 0], [0, 0, I], [0, 0, 0]]: I, A, A² are the whole series, at any n
    for n in (1, 4, 30):
        powers = nilpotent_powers(triple_integrator(n).A)
        assert len(powers) == 3


def test_truncated_series_is_the_full_series_bit_for_bit():
    a = triple_integrator(6).A
    s = np.linspace(0.0, 1.3, 41)
    assert np.array_equal(expm_grid(a, s), full_series(a, s))


@pytest.mark.parametrize("chunk", [None, 4096], ids=["whole", "chunked"])
@pytest.mark.parametrize("basis", ["poly3", "min-energy", "legendre"])
def test_slow_response_is_the_full_series_response_bit_for_bit(basis, chunk, monkeypatch):
    if chunk is not None:  # a few points at a time: each point's numbers must not depend on it
        monkeypatch.setattr(response, "_CHUNK_BYTES", chunk)
    n, delta = 6, 0.9
    slow = triple_integrator(n)
    b = {
        "poly3": lambda: Poly3Basis(n),
        "min-energy": lambda: MinEnergyBasis(slow.A, slow.V),
        "legendre": lambda: LegendreBasis(slow.A, slow.V, degree=5),
    }[basis]()
    rng = np.random.default_rng(4)
    w, q = rng.normal(size=3 * n), rng.normal(size=n)
    t = np.linspace(0.0, delta, 51)
    got = slow_states(slow.A, slow.V, b, delta, slow.target(q), w, t)
    assert np.array_equal(got, full_slow_states(slow.A, slow.V, b, delta, slow.target(q), w, t))


def test_slow_response_never_forms_the_stack_of_exponentials():
    # 30 joints: N = 90, 51 samples × 16 nodes = 816 points. The (816, 90, 90) stack of e^{A(t−s)}
    # alone is 53 MB, and λ at those points 18 MB; the response is 51 × 90 numbers, the integrand 816 × 90.
    n = 30
    slow = triple_integrator(n)
    t = np.linspace(0.0, 1.0, 51)
    w = np.ones(3 * n)
    tracemalloc.start()
    try:
        slow_states(slow.A, slow.V, Poly3Basis(n), 1.0, slow.target(np.zeros(n)), w, t)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    stack = 816 * 90 * 90 * 8
    assert peak < stack / 4, f"peak {peak / 1e6:.1f} MB, the stack is {stack / 1e6:.1f} MB"

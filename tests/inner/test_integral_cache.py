"""The inner loops' cached integrals belong to the times they were computed on, not to the grid's length."""

from __future__ import annotations

import numpy as np

import cyclic_arm as ca
from cyclic_arm.slow import hybrid_basis


def test_a_grid_of_the_same_length_gets_its_own_integrals():
    basis = ca.CyclicController(ca.Cycle([[0.1, 0.2], [0.0, 0.0]], [1.0, 1.0])).basis
    w = np.linspace(-1.0, 1.0, basis.size)
    fine, shifted = 1e-3 * np.arange(1, 101), 1e-3 * np.arange(1, 101) + 0.5  # both 100 times
    used = ca.HighGainLoop(1e-3, 2)
    used.feedforward(basis, 1.0, w, fine)
    used.reset(np.zeros(2), np.zeros(2), np.zeros(2))
    fresh = ca.HighGainLoop(1e-3, 2)
    np.testing.assert_array_equal(used.feedforward(basis, 1.0, w, shifted), fresh.feedforward(basis, 1.0, w, shifted))


def test_the_hybrid_loop_too():
    basis = hybrid_basis(1, 1)
    w = np.linspace(-1.0, 1.0, basis.size)
    fine, shifted = 1e-3 * np.arange(1, 101), 1e-3 * np.arange(1, 101) + 0.5
    used = ca.HybridHighGainLoop(1e-3, np.array([0]), 2, 1)
    used.feedforward(basis, 1.0, w, fine)
    fresh = ca.HybridHighGainLoop(1e-3, np.array([0]), 2, 1)
    for loop in (used, fresh):
        loop.start_at(np.zeros(1), np.zeros(1))
    got, want = used.feedforward(basis, 1.0, w, shifted), fresh.feedforward(basis, 1.0, w, shifted)
    for a, b in zip(got, want, strict=True):
        assert np.any(b != 0.0)
        np.testing.assert_array_equal(a, b)

"""Lyapunov function of the slow closed loop and the sampled region of convergence."""

from dataclasses import replace

import numpy as np
import pytest

from cyclic_arm import Cycle, CyclicController
from cyclic_arm.analysis.lyapunov import lyapunov
from cyclic_arm.errors import ConfigError
from cyclic_arm.scenario import load_scenario
from cyclic_arm.studies.region import estimate_region

CYCLE = Cycle([[np.pi / 4, -np.pi / 4], [np.pi / 4, 0.0], [0.0, 0.0]], [1.0, 1.0, 1.0])


@pytest.mark.parametrize("law, opts", [("paper", {}), ("lifted-lqr", {})])
def test_lyapunov_solves_the_equation_and_matches_the_series(law, opts):
    ctrl = CyclicController(CYCLE, gain=0.7, law=law, law_options=opts)
    lyap = lyapunov(ctrl)
    M, X, Q = lyap.M, lyap.X, lyap.Q
    np.testing.assert_allclose(M.T @ X @ M - X, -Q, atol=1e-9 * np.abs(X).max())
    assert np.linalg.eigvalsh(X)[0] > 0
    # independent: X = Σ_k (Mᵀ)^k Q M^k, summed until the terms vanish
    series, term = np.zeros_like(X), Q.copy()
    mk = np.eye(M.shape[0])
    for _ in range(2000):
        series += term
        mk = M @ mk
        term = mk.T @ Q @ mk
        if np.abs(term).max() < 1e-15 * np.abs(series).max():
            break
    np.testing.assert_allclose(X, series, rtol=1e-8, atol=1e-10)


def test_paper_law_spectrum_and_the_initial_error_map():
    # on the exact slow model law (5) gives e_{h+1,k} = (I − E) e_{h,k}: ρ = |1 − gain|
    ctrl = CyclicController(CYCLE, gain=0.3)
    lyap = lyapunov(ctrl)
    assert np.max(np.abs(np.linalg.eigvals(lyap.M))) == pytest.approx(0.7, abs=1e-9)
    # an initial position offset e enters only z_{h,r}'s position block: x0 = [0 (α); e; 0; 0]
    n = 2
    S = lyap.S
    np.testing.assert_allclose(S[: 3 * 6], 0.0)
    np.testing.assert_allclose(S[18:20], np.eye(n))
    np.testing.assert_allclose(S[20:], 0.0)
    e = np.array([0.3, -0.1])
    assert lyap.value(e) == pytest.approx(e @ lyap.X[18:20, 18:20] @ e)
    lo, hi = lyap.radii(2.0)
    lam = np.linalg.eigvalsh(lyap.X[18:20, 18:20])
    assert (lo, hi) == pytest.approx((np.sqrt(2.0 / lam[-1]), np.sqrt(2.0 / lam[0])))


def test_sampling_estimate_counts_and_divergent_case():
    sc = load_scenario("two_link_paper")
    sc = replace(sc, disturbance=None)
    ctrl = CyclicController(sc.cycle, gain=sc.controller.gain)
    est = estimate_region(sc, ctrl, levels=2, samples=2, max_radius=0.5, cycles=10)
    assert [s.samples for s in est.levels] == [2, 2]
    assert all(s.converged == 2 for s in est.levels)
    assert est.level == pytest.approx(est.levels[-1].level)
    assert est.levels[-1].radius_max == pytest.approx(0.5)
    assert est.levels[0].level == pytest.approx(est.levels[-1].level / 256)
    # at ε = 1e-2 the poly3 cycle diverges (ε too large for the slow model): nothing converges, the estimate is empty
    bad = replace(sc, controller=replace(sc.controller, eps=1e-2))
    est = estimate_region(bad, ctrl, levels=1, samples=2, max_radius=0.1, cycles=12)
    assert est.levels[0].converged == 0 and est.level == 0.0
    assert "estimate" in est.format()


@pytest.mark.hostile_api
def test_bad_sampling_arguments():
    sc = load_scenario("two_link_paper")
    ctrl = CyclicController(sc.cycle)
    with pytest.raises(ConfigError) as err:
        estimate_region(sc, ctrl, levels=0)
    assert err.value.field == "levels"

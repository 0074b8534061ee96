import numpy as np
import pytest

import cyclic_arm as ca
from cyclic_arm.laws import slow_cycle_matrix


def run_slow(ctrl, cycles, z0, bias=None):
    """Drive a law against the exact slow recursion (4), optionally with a constant bias per interval."""
    ctrl.reset(z0)
    z = z0
    errs = []
    for _ in range(cycles):
        e = 0.0
        for k in range(ctrl.cycle.r):
            w = ctrl.plan(k, z)
            z = ctrl.L[k] @ z + ctrl.P[k] @ w + (0 if bias is None else bias[k])
            ctrl.observe(k, z)
            e = max(e, np.max(np.abs(z - ctrl.targets[k])))
        errs.append(e)
    return np.array(errs)


@pytest.mark.parametrize("gain", [0.25, 0.5, 1.0, 1.5])
def test_paper_law_contracts_by_one_minus_gain(paper_cycle, gain):
    ctrl = ca.CyclicController(paper_cycle, gain=gain)
    z0 = ctrl.targets[-1] + np.r_[0.05, -0.05, 0, 0, 0, 0]
    bias = np.random.default_rng(7).normal(size=(3, 6)) * 1e-2  # a perturbation in cycle 1 only
    ctrl.reset(z0)
    z, errs = z0, []
    for h in range(6):
        row = []
        for k in range(3):
            z = ctrl.L[k] @ z + ctrl.P[k] @ ctrl.plan(k, z) + (bias[k] if h == 0 else 0.0)
            ctrl.observe(k, z)
            row.append(z - ctrl.targets[k])
        errs.append(row)
    errs = np.array(errs)
    # z_{h,k} = alpha_{h,k} on the slow model: cycle 1 shows the bias, cycle 2 shows -E b,
    # and from then on e_{h+1,k} = (I - E) e_{h,k}
    np.testing.assert_allclose(errs[0], bias, atol=1e-9)
    np.testing.assert_allclose(errs[1], -gain * bias, atol=1e-9)
    for h in range(1, 5):
        np.testing.assert_allclose(errs[h + 1], (1 - gain) * errs[h], atol=1e-9)
    # nilpotent for gain = 1: eigenvalues of a defective matrix are only accurate to ~sqrt(eps)
    assert ctrl.slow_radius() == pytest.approx(abs(1 - gain), abs=1e-6)


def test_paper_law_rejects_constant_bias(paper_cycle):
    ctrl = ca.CyclicController(paper_cycle, gain=0.5)
    bias = np.random.default_rng(5).normal(size=(3, 6)) * 1e-2
    errs = run_slow(ctrl, 60, ctrl.targets[-1], bias)
    assert errs[0] > 1e-3
    assert errs[-1] < 1e-12


def test_l1_zero_variant_converges(paper_cycle):
    ctrl = ca.CyclicController(paper_cycle, gain=0.5, law_options={"use_start_state": False})
    assert ctrl.slow_radius() < 1
    errs = run_slow(ctrl, 80, ctrl.targets[-1] + 0.01)
    assert errs[-1] < 1e-10


@pytest.mark.parametrize("gain", [0.0, 2.0, -0.5, 3.0, float("nan")])
@pytest.mark.hostile_api
def test_gain_out_of_range_refused(paper_cycle, gain):
    with pytest.raises(ca.GainError, match=r"controller\.gain"):
        ca.CyclicController(paper_cycle, gain=gain)


def test_matrix_gain(paper_cycle):
    e = np.diag([0.5, 0.5, 0.8, 0.8, 1.0, 1.0])
    ctrl = ca.CyclicController(paper_cycle, gain=e)
    assert ctrl.slow_radius() == pytest.approx(0.5, abs=1e-9)
    with pytest.raises(ca.GainError, match="shape"):
        ca.CyclicController(paper_cycle, gain=np.eye(3))


def test_lqr_radius_two_ways(paper_cycle):
    ctrl = ca.CyclicController(paper_cycle, law="lifted-lqr")
    # generic: from the law run against recursion (4); design: eigenvalues of Fa - Ga K
    assert ctrl.slow_radius() == pytest.approx(ctrl.law.radius, rel=1e-6)
    assert ctrl.law.radius < 1


def test_lqr_rejects_constant_bias(paper_cycle):
    ctrl = ca.CyclicController(paper_cycle, law="lifted-lqr")
    bias = np.random.default_rng(6).normal(size=(3, 6)) * 1e-2
    errs = run_slow(ctrl, 80, ctrl.targets[-1] + 0.02, bias)
    assert errs[-1] < 1e-10


def test_cycle_matrix_does_not_disturb_a_running_law(paper_cycle):
    ctrl = ca.CyclicController(paper_cycle, gain=0.5)
    ctrl.law.alpha[1] += 1.0
    before = ctrl.law.get_state()
    slow_cycle_matrix(ctrl.law)
    np.testing.assert_array_equal(ctrl.law.get_state(), before)


@pytest.mark.parametrize("law", ["internal-state", "eps-corrected"])
def test_internal_state_laws_are_deadbeat_on_the_slow_model(paper_cycle, law):
    # E = I and the unmeasured blocks slaved to the law's own integrators: all modes at 0
    base = ca.CyclicController(paper_cycle)
    opts = {"L": base.L, "P": base.P} if law == "eps-corrected" else {}  # zero correction
    ctrl = ca.CyclicController(paper_cycle, law=law, law_options=opts)
    assert ctrl.slow_radius() < 1e-6


@pytest.mark.hostile_api
def test_unknown_law(paper_cycle):
    with pytest.raises(ca.ConfigError, match=r"valid: eps-corrected, internal-state, lifted-lqr, paper"):
        ca.CyclicController(paper_cycle, law="magic")


@pytest.mark.parametrize("law", ["paper", "lifted-lqr", "internal-state"])
def test_applied_plan_round_trips(paper_cycle, law):
    # after the law adopts w', it plans w' again from the same start (and internal) state
    ctrl = ca.CyclicController(paper_cycle, law=law)
    z0 = ctrl.targets[-1] + 0.01
    ctrl.reset(z0)
    rng = np.random.default_rng(9)
    z = z0
    for k in range(3):
        y_before = getattr(ctrl.law, "y", None)
        w = ctrl.plan(k, z)
        w_new = w + rng.normal(size=w.size) * 1e-2
        assert ctrl.law.accepts_override
        ctrl.law.applied(k, z, w_new)
        if law == "lifted-lqr":  # plans the whole cycle at k = 0; the block is replaced
            np.testing.assert_allclose(ctrl.law.nu[k * 6:(k + 1) * 6], w_new)
        elif law == "internal-state":  # the internal copy of the inner loop advanced on w'
            zt = ctrl.law.mask * z + (1 - ctrl.law.mask) * y_before
            np.testing.assert_allclose(ctrl.law.y, ctrl.L[k] @ zt + ctrl.P[k] @ w_new, atol=1e-12)
            ctrl.law.y = y_before
            np.testing.assert_allclose(ctrl.plan(k, z), w_new, rtol=1e-9, atol=1e-9)
        else:
            np.testing.assert_allclose(ctrl.plan(k, z), w_new, rtol=1e-9, atol=1e-9)
        z = ctrl.L[k] @ z + ctrl.P[k] @ w_new
        ctrl.observe(k, z)


def test_paper_law_applied_is_the_inverse_of_5(paper_cycle):
    ctrl = ca.CyclicController(paper_cycle, gain=0.5)
    z = np.random.default_rng(10).normal(size=6)
    w = np.random.default_rng(11).normal(size=6)
    ctrl.law.applied(1, z, w)
    # α = P w + L z_start, computed independently
    np.testing.assert_allclose(ctrl.law.alpha[1], ctrl.P[1] @ w + ctrl.L[1] @ z, rtol=1e-12)


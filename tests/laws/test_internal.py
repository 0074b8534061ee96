"""The internal-state law: slow-level deadbeat with an integrator, and measured runs on the robot."""

import numpy as np
import pytest
from problems import run_with

import cyclic_arm as ca
from cyclic_arm.errors import ConfigError, GainError
from cyclic_arm.laws import LAWS, InternalStateLaw
from cyclic_arm.laws.internal import block_mask

PAPER_POINTS = [[np.pi / 4, -np.pi / 4], [np.pi / 4, 0.0], [0.0, 0.0]]  # rad
UR5_POINTS = [[0, -1.2, 1, -0.5, 0.3, 0], [0.6, -1, 0.6, -0.9, 0, 0.4], [0.3, -1.5, 1.3, -0.2, -0.3, 0]]  # rad


def paper_controller(law: str, **opts) -> ca.CyclicController:
    return ca.CyclicController(ca.Cycle(points=PAPER_POINTS, durations=[1.0, 1.0, 1.0]), law=law, law_options=opts)


def run_two_link(robot, law, *, eps=1e-3, cycles=12, disturbance=True, **kw):
    ctrl = paper_controller(law)
    dist = ca.PeriodicTorque.build(2, amplitude=[0.5, 0.3], offset=[0.0, 0.2]) if disturbance else None
    return run_with(robot, ctrl, cycles=cycles, eps=eps, dt=1e-3, disturbance=dist,
                    initial_offset=np.array([0.05, -0.05]), **kw)


@pytest.fixture(scope="module")
def two_link():
    return ca.load_robot("two_link_paper")


# ----------------------------------------------------------------- slow level
def slow_plant_run(law, c, m, z0, cycles):
    """Recursion (4) on the inner loop's state x, plus a per-point position disturbance c_k
    and a per-point measurement offset m_k on velocity/acceleration (the O(ε) structure
    of the high-gain loop: q̇ = η − ε f). Returns measured errors (cycles, r)."""
    d = law.design
    x = z0.copy()
    law.reset(z0)
    z = z0.copy()
    errs = np.zeros((cycles, d.r))
    for h in range(cycles):
        for k in range(d.r):
            w = law.plan(k, z)
            x = d.L[k] @ x + d.P[k] @ w + c[k]
            z = x + m[k]
            law.observe(k, z)
            errs[h, k] = np.max(np.abs(z - d.targets[k]))
    return errs


def test_deadbeat_with_integrator_on_slow_model():
    ctrl = paper_controller("internal-state")
    n = 2
    rng = np.random.default_rng(3)
    c = np.zeros((3, 3 * n))
    c[:, :n] = rng.normal(0, 1e-2, (3, n))  # position disturbance [rad]
    m = np.zeros((3, 3 * n))
    m[:, n:] = rng.normal(0, 1e-2, (3, 2 * n))  # velocity/acceleration measurement offsets
    z0 = ctrl.targets[-1] + np.concatenate([[0.05, -0.05], np.zeros(2 * n)])
    errs = slow_plant_run(ctrl.law, c, m, z0, 4)
    assert errs[0].max() > 1e-3  # the first cycle is the slow plan: it sees the disturbance
    np.testing.assert_allclose(errs[1:], 0.0, atol=1e-10)  # E = I: exact from cycle 2 on


def test_paper_law_is_slower_on_the_same_slow_plant():
    ctrl = paper_controller("paper")
    rng = np.random.default_rng(3)
    c = np.zeros((3, 6))
    c[:, :2] = rng.normal(0, 1e-2, (3, 2))
    m = np.zeros((3, 6))
    m[:, 2:] = rng.normal(0, 1e-2, (3, 4))
    errs = slow_plant_run(ctrl.law, c, m, ctrl.targets[-1].copy(), 4)
    assert errs[1:].max() > 1e-4


def test_registered_with_description():
    assert LAWS["internal-state"] is InternalStateLaw
    assert InternalStateLaw.description and "\n" not in InternalStateLaw.description


@pytest.mark.hostile_api
def test_options_are_validated():
    with pytest.raises(ConfigError, match="unknown state block 'jerk'"):
        paper_controller("internal-state", measured=["jerk"])
    with pytest.raises(GainError, match="spectral radius"):
        paper_controller("internal-state", gain=2.5)
    mask = block_mask(["position", "acceleration"], ("position", "velocity", "acceleration"), 6)
    np.testing.assert_array_equal(mask, [1, 1, 0, 0, 1, 1])


def test_state_round_trip():
    law = paper_controller("internal-state").law
    x = np.arange(law.get_state().size, dtype=float)
    law.set_state(x)
    np.testing.assert_array_equal(law.get_state(), x)


# ----------------------------------------------------------------- on the robot
def test_five_cycles_at_eps_1e3_with_disturbance(two_link):
    res = run_two_link(two_link, "internal-state")
    base = run_two_link(two_link, "paper")
    assert not res.diverged
    assert res.cycles_to(1e-6) <= 5
    assert res.final()["position"] < 1e-11  # the T-periodic disturbance is rejected
    assert base.cycles_to(1e-6) is None  # law (5) is still above 1e-6 after 12 cycles


def test_converges_at_eps_1e2_where_law5_diverges(two_link):
    res = run_two_link(two_link, "internal-state", eps=1e-2, cycles=20)
    base = run_two_link(two_link, "paper", eps=1e-2, cycles=20)
    assert base.diverged
    assert not res.diverged
    assert res.final()["position"] < 1e-9
    assert res.cycles_to(1e-6) <= 10


def test_rejection_does_not_depend_on_the_disturbance(two_link):
    with_d = run_two_link(two_link, "internal-state", cycles=10)
    without = run_two_link(two_link, "internal-state", cycles=10, disturbance=False)
    for res in (with_d, without):
        assert res.final()["position"] < 1e-11
        assert res.final()["velocity"] < 1e-9


def test_ur5_needs_at_most_half_the_cycles_of_law5():
    robot = ca.load_robot("ur5")
    cyc = ca.Cycle(points=UR5_POINTS, durations=[1.0, 1.0, 1.0])
    kw = dict(eps=1e-3, dt=1e-3, initial_offset=np.full(6, 0.02))
    fast = run_with(robot, ca.CyclicController(cyc, law="internal-state"), cycles=10, **kw)
    base = run_with(robot, ca.CyclicController(cyc, law="paper"), cycles=25, **kw)
    n_fast, n_base = fast.cycles_to(1e-4), base.cycles_to(1e-4)
    assert n_fast is not None and n_base is not None
    assert 2 * n_fast <= n_base
    assert fast.cycles_to(1e-6) <= 8


def test_all_blocks_measured_is_law5(two_link):
    """With every block measured and E = 0.5 I the law is law (5): identical runs."""
    dist = ca.PeriodicTorque.build(2, amplitude=[0.5, 0.3], offset=[0.0, 0.2])
    kw = dict(cycles=4, eps=1e-3, dt=1e-3, disturbance=dist, initial_offset=np.array([0.05, -0.05]))
    a = run_with(two_link, paper_controller("internal-state", gain=0.5,
                                            measured=["position", "velocity", "acceleration"]), **kw)
    b = run_with(two_link, paper_controller("paper"), **kw)
    np.testing.assert_allclose(a.states, b.states, rtol=0, atol=1e-12)

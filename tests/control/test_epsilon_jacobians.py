"""The corrected maps' Jacobians: analytic through RNEA's derivatives, against finite differences.

The end state of :func:`first_order_end_states` is a smooth function of the start state and
the controls; its Jacobians are checked against central differences of that same function,
at a step of their own, with a fourth-order stencil (truncation O(h⁴)). Its third block
(ḣ(δ⁻), a three-point difference in time over τ = 1e-4 s) multiplies the difference's rounding
by 1/τ, hence the wider bound there.
"""

import numpy as np
import pytest

import cyclic_arm as ca
from cyclic_arm.control import corrected_maps
from cyclic_arm.control.cyclic import CyclicController
from cyclic_arm.control.epsilon import _Interval, end_state_jacobians, first_order_end_states
from cyclic_arm.control.epsilon_limit import first_order_plant
from cyclic_arm.errors import ConfigError
from cyclic_arm.robot import Robot

LAG = 5e-4  # s: the simulator's dt/2


def _case(robot: Robot, seed: int = 0):
    rng = np.random.default_rng(seed)
    points = np.clip(0.3 * rng.uniform(-1.0, 1.0, (3, robot.nv)), robot.lower, robot.upper)
    cycle = ca.Cycle(points=points, durations=[1.0, 0.8, 1.2])
    ctrl = CyclicController(cycle)
    d = ctrl.design
    return ctrl, d.targets[2], d.nominal_controls()[0]


def _central(fn, x: np.ndarray, h: float) -> np.ndarray:
    """∂fn/∂x by the fourth-order central stencil at step ``h``."""
    cols = []
    for i in range(x.size):
        e = np.zeros(x.size)
        e[i] = h
        cols.append((-fn(x + 2 * e) + 8 * fn(x + e) - 8 * fn(x - e) + fn(x - 2 * e)) / (12 * h))
    return np.array(cols).T


@pytest.mark.parametrize("name", ["two_link_paper", "ur5"])
@pytest.mark.parametrize("eps", [1.0, 1e-3])
def test_jacobians_match_finite_differences(name, eps):
    robot = ca.load_robot(name)
    ctrl, xs, w = _case(robot)
    iv = _Interval(ctrl.basis, 1.0, 4, 1e-4)
    lin_x, lin_w, hx, hw = end_state_jacobians(robot, iv, xs, w, LAG)

    def z_of_x(x):
        return first_order_end_states(robot, iv, x, w, (eps,), LAG)[0]

    def z_of_w(u):
        return first_order_end_states(robot, iv, xs, u, (eps,), LAG)[0]

    n = robot.nv
    for analytic, fd in ((lin_x - eps * hx, _central(z_of_x, xs, 1e-3)), (lin_w - eps * hw, _central(z_of_w, w, 1e-3))):
        for block, bound in ((0, 1e-9), (1, 1e-9), (2, 2e-6)):
            rows = slice(block * n, (block + 1) * n)
            scale = np.abs(analytic[rows]).max()
            assert np.abs(fd[rows] - analytic[rows]).max() <= bound * scale


def test_rnea_derivatives_against_differences(ur5):
    """∂τ/∂q and ∂τ/∂q̇ against central differences of RNEA; ∂τ/∂q̈ is CRBA's B(q), mirrored."""
    rng = np.random.default_rng(3)
    q, v, a = rng.uniform(-1.0, 1.0, (3, ur5.nv))
    dq, dv, da = ur5.inverse_dynamics_derivatives(q, v, a)
    h = 1e-6
    eye = np.eye(ur5.nv)
    fq = np.array(
        [(ur5.inverse_dynamics(q + h * e, v, a) - ur5.inverse_dynamics(q - h * e, v, a)) / (2 * h) for e in eye]
    ).T
    fv = np.array(
        [(ur5.inverse_dynamics(q, v + h * e, a) - ur5.inverse_dynamics(q, v - h * e, a)) / (2 * h) for e in eye]
    ).T
    assert np.allclose(dq, fq, rtol=0, atol=1e-7 * np.abs(dq).max())
    assert np.allclose(dv, fv, rtol=0, atol=1e-7 * np.abs(dv).max())
    assert np.array_equal(da, da.T)
    assert np.allclose(da, ur5.mass_matrix(q), rtol=0, atol=1e-13 * np.abs(da).max())


def test_maps_take_one_derivative_pass_per_node(two_link, monkeypatch):
    """Work counted: RNEA is evaluated once per quadrature node and end time of each interval.

    Central differences over the 2N-dimensional (x_s, w) took 4N end states per interval, each
    of them nodes + 3 RNEA calls.
    """
    calls = {"rnea": 0, "derivatives": 0}
    rnea, derivatives = Robot.inverse_dynamics, getattr(Robot, "inverse_dynamics_derivatives", None)

    def counted_rnea(self, *args):
        calls["rnea"] += 1
        return rnea(self, *args)

    def counted_derivatives(self, *args):
        calls["derivatives"] += 1
        return derivatives(self, *args)

    monkeypatch.setattr(Robot, "inverse_dynamics", counted_rnea)
    if derivatives is not None:
        monkeypatch.setattr(Robot, "inverse_dynamics_derivatives", counted_derivatives)
    cycle = ca.Cycle(points=[[0.7, -0.7], [0.7, 0.0], [0.0, 0.0]], durations=[1.0, 1.0, 1.0])
    panels = 4
    corrected_maps(two_link, cycle, 1e-3, panels=panels, derivatives="analytic")
    nodes = _Interval(CyclicController(cycle).basis, 1.0, panels, 1e-4).nodes.size
    assert calls["rnea"] + calls["derivatives"] <= cycle.r * (nodes + 3)
    # the first-order plant (check, eps = "auto") takes them so: one evaluation of the maps at ε = 1, 2
    calls.update(rnea=0, derivatives=0)
    first_order_plant(CyclicController(cycle), two_link, dt=1e-3)
    assert calls["rnea"] + calls["derivatives"] <= cycle.r * (nodes + 3)


def test_analytic_and_central_maps_agree(two_link):
    """The two ways of taking the Jacobians give the same maps, to the differences' rounding."""
    cycle = ca.Cycle(points=[[0.7, -0.7], [0.7, 0.0], [0.0, 0.0]], durations=[1.0, 0.8, 1.2])
    for eps in (1e-3, 1.0):
        a = corrected_maps(two_link, cycle, eps, accel_lag=LAG, derivatives="analytic")
        c = corrected_maps(two_link, cycle, eps, accel_lag=LAG, step=1e-4)
        for key in ("L", "P"):
            for x, y in zip(a[key], c[key], strict=True):
                assert np.abs(x - y).max() <= 1e-5 * np.abs(y).max()


def test_unknown_derivatives_are_refused(two_link):
    cycle = ca.Cycle(points=[[0.7, -0.7], [0.7, 0.0], [0.0, 0.0]], durations=[1.0, 1.0, 1.0])
    with pytest.raises(ConfigError) as err:
        corrected_maps(two_link, cycle, 1e-3, derivatives="forward")
    assert err.value.field == "derivatives"

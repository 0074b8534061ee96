"""Encoder-based slow-state measurement: exactness on polynomials, quantisation, refusals."""

import numpy as np
import pytest

import cyclic_arm as ca
from cyclic_arm import RunOptions, simulate
from cyclic_arm.errors import ConfigError
from cyclic_arm.inner import EncoderMeasurement, HighGainLoop, InnerLoop
from cyclic_arm.inner.measured import endpoint_fit_matrix

RES = np.pi / 10000  # rad


def poly_traj(coef, t):
    """q, q̇, q̈ of sum_i coef[i] t^i (coef: (deg+1, n))."""
    p = [np.polynomial.polynomial.Polynomial(coef[:, j]) for j in range(coef.shape[1])]
    return (np.array([f(t) for f in p]), np.array([f.deriv(1)(t) for f in p]), np.array([f.deriv(2)(t) for f in p]))


def feed(meas, coef, t_end, dt):
    """Drive the wrapper as the simulator does: a sample at each step start, then measure at the end."""
    steps = round(t_end / dt)
    meas.reset(poly_traj(coef, 0.0)[0], np.zeros(coef.shape[1]), np.zeros(coef.shape[1]))
    meas.measure(poly_traj(coef, 0.0)[0], None, None)
    for j in range(steps):
        meas.sample(j * dt, poly_traj(coef, j * dt)[0], None)
    return meas.measure(poly_traj(coef, t_end)[0], None, None)


def test_fit_rows_are_exact_on_polynomials_of_the_degree():
    rng = np.random.default_rng(0)
    coef = rng.normal(size=(4, 1))  # cubic
    ts, n = 2e-3, 40
    tau = -ts * np.arange(n - 1, -1, -1)
    q, v, a = poly_traj(coef, tau)
    rows = endpoint_fit_matrix(n, ts, 3)
    np.testing.assert_allclose(rows @ q[0], [q[0][-1], v[0][-1], a[0][-1]], rtol=1e-7, atol=1e-9)


def test_measure_returns_the_derivatives_of_a_degree6_motion():
    rng = np.random.default_rng(1)
    coef = rng.normal(scale=0.5, size=(7, 2))
    meas = EncoderMeasurement(HighGainLoop(1e-3, 2), ca.Encoder(), dt=1e-3, window=0.5, degree=6)
    z = feed(meas, coef, 1.0, 1e-3)
    q, v, a = poly_traj(coef, 1.0)
    np.testing.assert_allclose(z, np.concatenate([q, v, a]), rtol=1e-6, atol=1e-6)


def test_quantised_estimates_stay_within_the_noise_level():
    rng = np.random.default_rng(2)
    coef = rng.normal(scale=0.5, size=(7, 2))
    meas = EncoderMeasurement(HighGainLoop(1e-3, 2), ca.Encoder(resolution=RES), dt=1e-3, window=0.5, degree=6)
    z = feed(meas, coef, 1.0, 1e-3)
    q, v, a = poly_traj(coef, 1.0)
    # one-sided fit of 501 readings: predicted std (RES/√12)·‖row‖ ≈ 2.8e-5 rad, 1.5e-3 rad/s, 5.4e-2 rad/s²
    std = RES / np.sqrt(12) * np.linalg.norm(meas.rows, axis=1)
    err = np.abs(z.reshape(3, 2) - np.array([q, v, a]))
    assert np.all(err < 5 * std[:, None])


def test_first_measurement_is_at_rest():
    meas = EncoderMeasurement(HighGainLoop(1e-3, 2), ca.Encoder(resolution=RES), dt=1e-3)
    meas.reset(np.array([0.1, 0.2]), np.zeros(2), np.zeros(2))
    z = meas.measure(np.array([0.1, 0.2]), np.zeros(2), np.zeros(2))
    np.testing.assert_allclose(z[:2], [0.1, 0.2], atol=RES / 2)
    np.testing.assert_array_equal(z[2:], 0.0)


class _Sampled(HighGainLoop):
    def __init__(self):
        super().__init__(1e-3, 2)
        self.position_gain = np.ones(2)
        self.sample_steps = 5


@pytest.mark.hostile_api
def test_refusals():
    with pytest.raises(ConfigError, match="already samples"):
        EncoderMeasurement(_Sampled(), ca.Encoder(), dt=1e-3)
    with pytest.raises(ConfigError, match="window") as exc:
        EncoderMeasurement(HighGainLoop(1e-3, 2), ca.Encoder(), dt=1e-3, window=0.003, degree=3)
    assert exc.value.field == "sensors.window"
    with pytest.raises(ConfigError, match="integer >= 2"):
        EncoderMeasurement(HighGainLoop(1e-3, 2), ca.Encoder(), dt=1e-3, degree=1)
    assert isinstance(EncoderMeasurement(HighGainLoop(1e-3, 2), ca.Encoder(), dt=1e-3), InnerLoop)


@pytest.mark.parametrize("law, bound", [("internal-state", 1e-3), ("paper", 0.5)])
def test_no_divergence_under_quantisation(law, bound):
    """True position errors (from the recorded trajectory) stay bounded with encoder measurement."""
    robot = ca.load_robot("two_link_paper")
    cyc = ca.Cycle(points=[[np.pi / 4, -np.pi / 4], [np.pi / 4, 0.0], [0.0, 0.0]], durations=[1.0, 1.0, 1.0])
    ctrl = ca.CyclicController(cyc, law=law)
    inner = EncoderMeasurement(HighGainLoop(1e-3, 2), ca.Encoder(resolution=RES), dt=1e-3, window=0.5, degree=6)
    dist = ca.PeriodicTorque.build(2, amplitude=[0.5, 0.3], offset=[0.0, 0.2])
    res = simulate(robot, ctrl, RunOptions(cycles=10, dt=1e-3, initial_offset=np.array([0.05, -0.05]), record=True,
                                           record_every=1000), disturbance=dist, inner=inner)
    assert not res.diverged and res.cycles == 10
    assert res.meta["eps"] == 1e-3
    q_end = res.trajectory.q.reshape(10, 3, 2)  # true q at each interval end
    true_err = np.abs(q_end - cyc.points[None]).max(axis=(1, 2))
    assert true_err[3:].max() < bound

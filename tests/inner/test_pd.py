"""Section 4's PD loops: slow models against independent integration, ZOH, sensors."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import cyclic_arm as ca
from cyclic_arm import RunOptions, simulate
from cyclic_arm.errors import ConfigError
from cyclic_arm.inner import PDLoop
from cyclic_arm.sensors import Differentiator, Encoder
from cyclic_arm.slow import Poly3Basis, pd_loop_model
from cyclic_arm.studies.paper import J1, J2, KD, KP, RESOLUTION, SAMPLE_TIME

J = np.array([J1 + J2, J2])
KD_, KP_ = np.array(KD), np.array(KP)
N = 2


def lam(t, i):
    """Column i of the paper's basis [t I, t² I, t³ I], written out (not from Poly3Basis)."""
    out = np.zeros(N)
    out[i % N] = t ** (1 + i // N)
    return out


def closed_loop(t, y, u):
    """diag(J) θ̈ = −Kd θ̇ − Kp(θ − r), ṙ = u(t); y = [θ; θ̇; r], any number of columns."""
    y = y.reshape(3 * N, -1)
    th, om, r = y[:N], y[N : 2 * N], y[2 * N :]
    acc = (-KD_[:, None] * om - KP_[:, None] * (th - r)) / J[:, None]
    return np.vstack([om, acc, u(t)]).ravel()


def test_continuous_l_matches_integration():
    delta = 1.0
    L = pd_loop_model(J, KD_, KP_).transition(delta)
    sol = solve_ivp(closed_loop, (0, delta), np.eye(3 * N).ravel(), args=(lambda t: np.zeros((N, 3 * N)),),
                    rtol=1e-11, atol=1e-13)
    np.testing.assert_allclose(L, sol.y[:, -1].reshape(3 * N, 3 * N), rtol=1e-8, atol=1e-10)


def test_continuous_p_matches_integration():
    delta = 1.0
    P = pd_loop_model(J, KD_, KP_).input_map(delta, Poly3Basis(N))

    def u(t):
        return np.column_stack([lam(t, i) for i in range(3 * N)])

    sol = solve_ivp(closed_loop, (0, delta), np.zeros(3 * N * 3 * N), args=(u,), rtol=1e-11, atol=1e-13)
    np.testing.assert_allclose(P, sol.y[:, -1].reshape(3 * N, 3 * N), rtol=1e-8, atol=1e-10)


def sampled_integration(delta, y0, u):
    """Integrate with η = −Kp(θ_s − r_s) held over each period T_s (independent of the model)."""
    y = np.array(y0, float).reshape(3 * N, -1)
    for s in range(round(delta / SAMPLE_TIME)):
        eta = -KP_[:, None] * (y[:N] - y[2 * N :])

        def rhs(t, x, eta=eta):
            x = x.reshape(3 * N, -1)
            return np.vstack([x[N : 2 * N], (-KD_[:, None] * x[N : 2 * N] + eta) / J[:, None], u(t)]).ravel()

        t0 = s * SAMPLE_TIME
        y = solve_ivp(rhs, (t0, t0 + SAMPLE_TIME), y.ravel(), rtol=1e-11, atol=1e-13).y[:, -1].reshape(3 * N, -1)
    return y


def test_sampled_l_and_p_match_zoh_integration():
    delta = 0.2  # 40 samples
    model = pd_loop_model(J, KD_, KP_, sample_time=SAMPLE_TIME)
    L = sampled_integration(delta, np.eye(3 * N), lambda t: np.zeros((N, 3 * N)))
    np.testing.assert_allclose(model.transition(delta), L, rtol=1e-8, atol=1e-10)
    P = sampled_integration(delta, np.zeros((3 * N, 3 * N)), lambda t: np.column_stack([lam(t, i) for i in range(6)]))
    np.testing.assert_allclose(model.input_map(delta, Poly3Basis(N)), P, rtol=1e-7, atol=1e-12)


def test_sampled_model_is_close_to_the_continuous_one():
    cont = pd_loop_model(J, KD_, KP_)
    samp = pd_loop_model(J, KD_, KP_, sample_time=SAMPLE_TIME)
    diff = np.abs(cont.transition(1.0) - samp.transition(1.0)).max()
    assert 1e-4 < diff < 0.1  # an O(T_s) model error, not zero and not large
    assert samp.blocks == cont.blocks == ("position", "velocity", "reference")
    np.testing.assert_array_equal(cont.target([0.1, -0.2]), [0.1, -0.2, 0, 0, 0.1, -0.2])


@pytest.mark.hostile_api
def test_model_rejects_bad_input():
    with pytest.raises(ConfigError, match="same length"):
        pd_loop_model([1.0, 2.0], [1.0], [1.0, 1.0])
    with pytest.raises(ConfigError, match="> 0"):
        pd_loop_model([1.0, 0.0], [1.0, 1.0], [1.0, 1.0])
    with pytest.raises(ConfigError, match="whole number of sample periods"):
        pd_loop_model(J, KD_, KP_, sample_time=SAMPLE_TIME).transition(0.0123)


def test_paper_inertias_match_the_bundled_robot():
    """The controller's diag(J1 + J2, J2) is B(q) without m2 l1² and the cos q2 terms."""
    robot = ca.load_robot("two_link_paper")
    b = robot.mass_matrix(np.array([0.0, np.pi / 2]))  # cos q2 = 0
    m2, l1 = 1.8, 0.3
    np.testing.assert_allclose(b[1, 1], J2, rtol=1e-6)
    np.testing.assert_allclose(b[0, 1], J2, rtol=1e-6)
    np.testing.assert_allclose(b[0, 0] - m2 * l1**2, J1 + J2, rtol=1e-6)


# ----------------------------------------------------------------------- the loop


def test_reset_is_in_equilibrium():
    loop = PDLoop(KD_, KP_, dt=1e-3)
    q0, v0, f = np.array([0.3, -0.1]), np.array([0.2, 0.5]), np.array([0.7, -0.4])
    loop.reset(q0, v0, f)
    np.testing.assert_allclose(-KP_ * (q0 - loop.r) - KD_ * v0, f, atol=1e-14)
    z = loop.measure(q0, v0, np.zeros(N))
    np.testing.assert_allclose(loop.torque(z, v0), f, atol=1e-14)


def test_feedforward_is_kp_r_held_at_the_sample_instants():
    dt, delta = 1e-3, 1.0
    loop = PDLoop(KD_, KP_, dt=dt)
    assert loop.sample_steps == 5
    loop.reset(np.zeros(N), np.zeros(N), np.zeros(N))
    r0 = loop.r.copy()
    w = np.array([0.3, -1.2, 2.0, 0.5, -1.5, 0.7])
    t = dt * np.arange(1, 1001)
    ff = loop.feedforward(Poly3Basis(N), delta, w, t)

    def r_exact(s):  # r0 + ∫0^s Σ_m w_m s'^(m+1) ds', per joint
        return r0 + sum(w[m * N : (m + 1) * N] * s ** (m + 2) / (m + 2) for m in range(3))

    blocks = ff.reshape(200, 5, N)
    np.testing.assert_array_equal(blocks, np.repeat(blocks[:, :1], 5, axis=1))  # held for 5 steps
    np.testing.assert_allclose(blocks[:, 0], KP_ * np.array([r_exact(s) for s in SAMPLE_TIME * np.arange(200)]),
                               rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(loop.r, r_exact(delta), rtol=1e-12)
    with pytest.raises(ConfigError, match="whole number of sample periods"):
        loop.feedforward(Poly3Basis(N), 0.007, w, dt * np.arange(1, 8))


def test_simulated_eta_is_held_between_samples():
    """In the simulator, η = f + Kd q̇ is constant over each 5-step sample period."""
    robot = ca.load_robot("two_link_paper")
    cycle = ca.Cycle(points=[[0.3, -0.2]], durations=[0.5])
    ctrl = ca.CyclicController(cycle, slow_model=pd_loop_model(J, KD_, KP_))
    loop = PDLoop(KD_, KP_, dt=1e-3)
    res = simulate(robot, ctrl, RunOptions(cycles=1, dt=1e-3, q0=np.zeros(2), record=True, record_every=1), inner=loop)
    eta = (res.trajectory.tau + KD_ * res.trajectory.v).reshape(100, 5, N)
    np.testing.assert_allclose(eta, np.repeat(eta[:, :1], 5, axis=1), rtol=0, atol=1e-12)
    assert np.ptp(eta[:, 0], axis=0).min() > 0.1  # and it does change from sample to sample


def test_each_instant_is_sampled_once():
    """measure() at t_k and the simulator's sample() at t_k read the sensors once."""
    loop = PDLoop(KD_, KP_, dt=1e-3, encoder=Encoder(resolution=RESOLUTION), bandwidth=100.0)
    loop.reset(np.zeros(N), np.zeros(N), np.zeros(N))
    loop.feedforward(Poly3Basis(N), 0.01, np.zeros(3 * N), 1e-3 * np.arange(1, 11))
    q = np.array([0.01, -0.02])
    z1 = loop.measure(q, np.zeros(N), np.zeros(N))
    held = loop.sample(0.01, q + 0.5, np.zeros(N))  # same instant: the held reading, no new update
    z2 = loop.measure(q, np.zeros(N), np.zeros(N))
    np.testing.assert_array_equal(z1, z2)
    np.testing.assert_array_equal(held, z1[:N])
    np.testing.assert_allclose(z1[:N], RESOLUTION * np.round(q / RESOLUTION))


def test_ideal_loop_measures_exact_state():
    loop = PDLoop(KD_, KP_, dt=1e-3)
    assert loop.ideal
    loop.reset(np.zeros(N), np.zeros(N), np.zeros(N))
    loop.feedforward(Poly3Basis(N), 0.01, np.zeros(3 * N), 1e-3 * np.arange(1, 11))  # to the next instant
    q, v = np.array([0.123456789, -1.0]), np.array([0.3, 0.4])
    np.testing.assert_array_equal(loop.measure(q, v, np.zeros(N))[: 2 * N], np.concatenate([q, v]))


@pytest.mark.hostile_api
def test_loop_rejects_bad_settings():
    with pytest.raises(ConfigError, match="must divide the sample time"):
        PDLoop(KD_, KP_, dt=0.003)
    with pytest.raises(ConfigError, match="> 0"):
        PDLoop(KD_, [20.0, -1.0], dt=1e-3)


# ----------------------------------------------------------------------- differentiator


def test_differentiator_on_a_ramp():
    ts, slope = SAMPLE_TIME, 0.8
    d = Differentiator(1, ts, 100.0)
    d.reset(np.zeros(1))
    est = np.array([d.update(np.array([slope * ts * k]))[0] for k in range(100)])
    np.testing.assert_allclose(est[-10:], slope, rtol=1e-12)  # exact on a ramp once settled
    assert est[0] == 0.0 and est[5] < slope  # it lags at the start
    # with the paper's encoder the error stays within one quantum times the gain
    d.reset(np.zeros(1))
    enc = Encoder(resolution=RESOLUTION)
    est_q = np.array([d.update(enc.read(np.array([slope * ts * k])))[0] for k in range(200)])
    assert np.abs(est_q[50:] - slope).max() <= d.gain * RESOLUTION

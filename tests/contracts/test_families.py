"""Every member of a family obeys its base class: update laws, bases, inner loops."""

from __future__ import annotations

import inspect

import numpy as np
import pytest
from problems import PAPER_POINTS

from cyclic_arm import Cycle, CyclicController, Encoder, HighGainLoop, PDLoop
from cyclic_arm.inner import INNER_LOOPS, EncoderMeasurement, InnerLoop
from cyclic_arm.laws import LAWS, UpdateLaw, slow_radius
from cyclic_arm.slow import BASES, Basis, make_basis, pd_loop_model, triple_integrator

CYCLE = Cycle(PAPER_POINTS, [1.0, 1.0, 1.0])


def _law(name: str) -> UpdateLaw:
    ctrl = CyclicController(CYCLE)
    opts = {"L": ctrl.design.L, "P": ctrl.design.P} if name == "eps-corrected" else {}
    return LAWS[name](ctrl.design, **opts)


@pytest.mark.parametrize("name", sorted(LAWS))
def test_every_law_keeps_the_update_law_contract(name):
    cls = LAWS[name]
    assert issubclass(cls, UpdateLaw) and not inspect.isabstract(cls)
    assert cls.name == name and cls.description and "\n" not in cls.description
    law = _law(name)
    d = law.design
    law.reset(d.targets[-1])
    for k in range(d.r):  # on the slow model, from the cycle, the law stays on it
        w = law.plan(k, d.targets[k - 1])
        assert w.shape == (d.N,) and np.all(np.isfinite(w))
        z = d.L[k] @ d.targets[k - 1] + d.P[k] @ w
        np.testing.assert_allclose(z, d.targets[k], rtol=0, atol=1e-9)
        law.observe(k, z)
    state = law.get_state().copy()
    law.set_state(state)
    np.testing.assert_array_equal(law.get_state(), state)
    assert slow_radius(law) < 1.0  # geometrically stable at the slow level


@pytest.mark.parametrize("name", sorted(BASES))
def test_every_named_basis_keeps_the_basis_contract(name):
    slow = triple_integrator(2)
    basis = make_basis(name, slow.m, A=slow.A, V=slow.V)
    assert isinstance(basis, Basis) and basis.m == 2
    t = np.linspace(0.0, 1.0, 7)
    lam = basis.evaluate(t, 1.0)
    assert lam.shape == (7, basis.m, basis.size) and np.all(np.isfinite(lam))
    np.testing.assert_allclose(basis(0.5, 1.0), lam[3], rtol=0, atol=1e-14)
    P = slow.input_map(1.0, basis)  # square and invertible: law (5) can solve for w
    assert P.shape == (slow.N, basis.size) == (slow.N, slow.N)
    assert np.linalg.cond(P) < 1e8


def _loop(cls: type[InnerLoop], n: int) -> tuple[InnerLoop, CyclicController]:
    """A loop of ``cls`` and a controller on the slow model it realises."""
    if cls is PDLoop:
        kd, kp = np.full(n, 40.0), np.full(n, 400.0)
        return PDLoop(kd, kp, dt=1e-3), CyclicController(CYCLE, slow_model=pd_loop_model([0.5, 0.1], kd, kp))
    if cls is EncoderMeasurement:
        return EncoderMeasurement(HighGainLoop(1e-3, n), Encoder(), dt=1e-3), CyclicController(CYCLE)
    return cls(1e-3, n), CyclicController(CYCLE)


@pytest.mark.parametrize("cls", INNER_LOOPS, ids=lambda c: c.__name__)
def test_every_inner_loop_starts_by_holding_the_arm(cls):
    """After reset(q0, 0, f_hold), the loop's torque at t = 0⁺ with w = 0 is f_hold (the arm at rest)."""
    n = 2
    loop, ctrl = _loop(cls, n)
    assert isinstance(loop, InnerLoop) and not inspect.isabstract(cls)
    assert np.shape(loop.damping) == (n,)
    q0, f_hold = np.array([0.3, -0.2]), np.array([1.5, -0.7])
    loop.reset(q0, np.zeros(n), f_hold)
    t = 1e-3 * np.arange(1, 1001)  # the step ends of a 1 s interval [s]
    b = loop.feedforward(ctrl.basis, 1.0, np.zeros(ctrl.basis.size), t)
    assert b.shape == (t.size, n)
    held = 0.0 if loop.position_gain is None else loop.position_gain * loop.sample(0.0, q0, np.zeros(n))
    np.testing.assert_allclose(b[0] - held, f_hold, rtol=0, atol=1e-9)
    z = loop.measure(q0, np.zeros(n), np.zeros(n))
    assert z.shape == (ctrl.slow.N,)

"""Re-conditioning poly3 within its span changes nothing for laws that invert P_k."""

import numpy as np
import pytest
from problems import run_with

import cyclic_arm as ca

POINTS = [[np.pi / 4, -np.pi / 4], [np.pi / 4, 0.0], [0.0, 0.0]]  # rad


def scaled_legendre(t: float, delta: float) -> np.ndarray:
    """Columns x, 6x² − 4x, 20x³ − 30x² + 12x on x = t/δ: the span of {t, t², t³}, better conditioned."""
    x = t / delta
    cols = [x, 6 * x**2 - 4 * x, 20 * x**3 - 30 * x**2 + 12 * x]
    return np.hstack([c * np.eye(2) for c in cols])


@pytest.mark.parametrize("law", ["paper", "internal-state"])
def test_same_span_same_closed_loop(law):
    robot = ca.load_robot("two_link_paper")
    cyc = ca.Cycle(points=POINTS, durations=[1.0, 1.0, 1.0])
    alt = ca.CallableBasis(scaled_legendre, 2, 6, panels=1, name="legendre-like")
    c_poly = ca.CyclicController(cyc, law=law)
    c_alt = ca.CyclicController(cyc, law=law, basis=alt)
    assert c_alt.P_cond[0] < 0.2 * c_poly.P_cond[0]  # cond(P): 199 against 1390
    inv_norm = [np.linalg.norm(np.linalg.inv(c.P[0]), 2) for c in (c_poly, c_alt)]
    assert inv_norm[1] < 0.1 * inv_norm[0]  # ‖P⁻¹‖: 159 against 2046
    kw = dict(cycles=4, eps=1e-3, dt=1e-3, initial_offset=np.array([0.05, -0.05]))
    a = run_with(robot, c_poly, **kw)
    b = run_with(robot, c_alt, **kw)
    np.testing.assert_allclose(a.errors["position"], b.errors["position"], rtol=1e-6, atol=1e-12)

"""Every tick form of law (10) in FORCE_LAWS keeps one contract: named, starting where it holds, braking."""

from __future__ import annotations

import numpy as np
import pytest

from cyclic_arm.inner.force_laws import FORCE_LAWS, TickLaw, make_force_law


@pytest.mark.parametrize("name", sorted(FORCE_LAWS))
def test_every_force_law_delivers_the_holding_torque_from_its_start(wall_scene, name):
    """start(q, q̇, f_hold, χ) gives u_ζ, u_χ with which the torque on the arm is f_hold at (q, q̇, χ)."""
    robot, ctrl, true = wall_scene
    eps = 1e-3
    law = make_force_law(name, true, ctrl.chart, eps=eps, dt=1e-3,
                         inertia=robot.mass_matrix if name == "compliant" else None)
    assert isinstance(law, TickLaw) and law.name == name and isinstance(FORCE_LAWS[name], type)
    rng = np.random.default_rng(3)
    for q in ctrl.joint_points:
        qdot, chi, f_hold = rng.normal(size=2) * 0.2, np.array([rng.uniform(1, 10)]), rng.normal(size=2) * 3
        torque = law.torque(q, qdot, *law.start(q, qdot, f_hold, chi), chi)
        assert torque.shape == (2,) and np.all(np.isfinite(torque))
        on_arm = torque - (qdot / eps if law.plant_damps else 0.0)  # the plant's own (1/ε) q̇
        np.testing.assert_allclose(on_arm, f_hold, rtol=1e-9, atol=1e-9)
        # after a fault the held torque gets the law's brake: it takes energy out unless the plant damps
        power = qdot @ law.brake(q, qdot)
        assert power == 0.0 if law.plant_damps else power < 0.0

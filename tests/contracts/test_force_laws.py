"""Every tick form of law (10) in FORCE_LAWS keeps the same contract: named, and starting where it holds."""

from __future__ import annotations

import numpy as np
import pytest
from problems import ROOT

from cyclic_arm.inner.contact import FORCE_LAWS, TickLaw, make_force_law
from cyclic_arm.scenario import load_scenario
from cyclic_arm.scenario.build import build_hybrid


@pytest.fixture(scope="module")
def wall():
    robot, ctrl, kw = build_hybrid(load_scenario(ROOT / "examples" / "scenarios" / "wall_two_link.toml"))
    return robot, ctrl, kw["constraint"]


@pytest.mark.parametrize("name", sorted(FORCE_LAWS))
def test_every_force_law_delivers_the_holding_torque_from_its_start(wall, name):
    """start(q, q̇, f_hold, χ) gives u_ζ, u_χ with which the torque on the arm is f_hold at (q, q̇, χ)."""
    robot, ctrl, true = wall
    eps = 1e-3
    law = make_force_law(name, true, ctrl.chart, eps=eps, dt=1e-3, inertia=robot.mass_matrix)
    assert isinstance(law, TickLaw) and law.name == name and isinstance(FORCE_LAWS[name], type)
    rng = np.random.default_rng(3)
    for q in ctrl.joint_points:
        qdot, chi, f_hold = rng.normal(size=2) * 0.2, np.array([rng.uniform(1, 10)]), rng.normal(size=2) * 3
        torque = law.torque(q, qdot, *law.start(q, qdot, f_hold, chi), chi)
        assert torque.shape == (2,) and np.all(np.isfinite(torque))
        on_arm = torque - (qdot / eps if law.plant_damps else 0.0)  # the plant's own (1/ε) q̇
        np.testing.assert_allclose(on_arm, f_hold, rtol=1e-9, atol=1e-9)

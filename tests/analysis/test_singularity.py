"""Manipulability along the slow plan against the two-link arm's closed form, and check's warning."""

from __future__ import annotations

import numpy as np
from problems import scenario_text

from cyclic_arm import Cycle, CyclicController
from cyclic_arm.analysis.plan import slow_plan
from cyclic_arm.analysis.singularity import NEAR_SINGULAR, manipulability
from cyclic_arm.cli.app import main

L1, L2 = 0.3, 0.7  # m: the paper arm's links to the tip (urdf/two_link_paper.urdf)


def test_planar_manipulability_is_l1_l2_sin_q2(two_link):
    ctrl = CyclicController(Cycle([[0.3, 1.2], [-0.4, 0.4], [0.1, 2.0]], [1.0, 1.0, 1.0]))
    plan = slow_plan(ctrl, two_link, samples=25)
    man = manipulability(plan, two_link, "tip")
    assert man.rows == 3
    np.testing.assert_allclose(man.w, L1 * L2 * np.abs(np.sin(plan.q[:, 1])), rtol=1e-10, atol=1e-14)
    # σ_min/σ_max of the 2×2 block [[-l1 s1 - l2 s12, -l2 s12], [l1 c1 + l2 c12, l2 c12]]
    for q, inv in zip(plan.q, man.inverse_condition, strict=True):
        s1, c1, s12, c12 = np.sin(q[0]), np.cos(q[0]), np.sin(q.sum()), np.cos(q.sum())
        sv = np.linalg.svd([[-L1 * s1 - L2 * s12, -L2 * s12], [L1 * c1 + L2 * c12, L2 * c12]], compute_uv=False)
        assert abs(inv - sv[1] / sv[0]) < 1e-10
    assert not man.near_singular


def test_check_warns_on_a_cycle_through_a_near_singular_pose(tmp_path, capsys):
    stretched = scenario_text(cycles=1).replace(
        "points = [[0.7853981634, -0.7853981634], [0.7853981634, 0.0], [0.0, 0.0]]",
        "points = [[0.7853981634, 0.6], [0.3, 0.01], [0.0, 0.6]]")  # the elbow almost straight at point 2
    path = tmp_path / "stretched.toml"
    path.write_text(stretched)
    assert main(["check", str(path)]) == 0
    captured = capsys.readouterr()
    assert "warning: the cycle passes near a singularity of 'tip'" in captured.err
    assert f"< {NEAR_SINGULAR:g}" in captured.err
    bent = stretched.replace("[0.3, 0.01]", "[0.3, 1.2]")  # the elbow bent throughout
    path.write_text(bent)
    assert main(["check", str(path)]) == 0
    assert "near a singularity" not in capsys.readouterr().err


def test_the_paper_cycle_passes_through_the_stretched_arm(tmp_path, capsys):
    """Its third point, q = (0, 0), is the outstretched arm: the tip's Jacobian has rank 1 there."""
    path = tmp_path / "paper.toml"
    path.write_text(scenario_text(cycles=1))
    assert main(["check", str(path)]) == 0
    assert "q = [0.0, 0.0] rad (σ_min/σ_max = 0 <" in capsys.readouterr().err

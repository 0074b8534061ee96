"""The ε scan at scale: ρ without all eigenvalues, M(ε) from one pass over the law, and check unchanged."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import cyclic_arm as ca
import cyclic_arm.control.epsilon_limit as limit_module
from cyclic_arm.cli.app import main
from cyclic_arm.control.epsilon_limit import corrected_cycle_matrix, corrected_radius, first_order_plant

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = {
    "two_link": ROOT / "cyclic_arm" / "scenarios" / "two_link_paper.toml",
    "ur5": ROOT / "examples" / "scenarios" / "ur5_cycle.toml",
    "panda": ROOT / "examples" / "scenarios" / "panda_cycle.toml",
}
PAPER = [[np.pi / 4, -np.pi / 4], [np.pi / 4, 0.0], [0.0, 0.0]]
UR5 = [[0.15, -0.2, 0.2, -0.1, 0.1, 0.0], [-0.1, 0.1, -0.15, 0.2, -0.2, 0.15], [0.0] * 6]
PANDA = [
    [0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.8],
    [0.5, 0.0, 0.3, -1.6, 0.2, 1.6, 0.5],
    [-0.4, -0.5, -0.2, -2.2, -0.3, 2.0, 1.0],
]
EPS = (1e-6, 1e-4, 1e-3, 3e-3, 3e-2)
#: |ρ_Krylov − ρ_dense| / ρ_dense on the same matrix (seen: a few 1e-15)
RHO_RTOL = 1e-12
#: entries of M(ε) from the polynomial against the direct matrix, over max |M| (the direct
#: matrix's own rounding, from changing its perturbation step, is 2–5e-13 of max |M|)
MATRIX_TOL = 1e-11


def _setup(robot, points, law):
    ctrl = ca.CyclicController(ca.Cycle(np.array(points, float), np.ones(len(points))), law=law)
    return ctrl, first_order_plant(ctrl, robot)


def _robots(two_link, ur5, panda):
    return [(two_link, PAPER), (ur5, UR5), (panda, PANDA)]


@pytest.mark.parametrize("law", ["paper", "internal-state"])
def test_krylov_radius_is_the_dense_radius_of_the_cycle_matrix(two_link, ur5, panda, law):
    from cyclic_arm.slow.spectral import spectral_radius

    for robot, points in _robots(two_link, ur5, panda)[1:]:  # two-link: 24 rows, below ARPACK's basis
        ctrl, plant = _setup(robot, points, law)
        for eps in EPS:
            m = corrected_cycle_matrix(ctrl.law, plant, eps)
            want = float(np.max(np.abs(np.linalg.eigvals(m))))
            got = spectral_radius(m, krylov_from=0)
            assert got == pytest.approx(want, rel=RHO_RTOL), (robot.name, eps)


def test_krylov_radius_on_known_spectra():
    from cyclic_arm.slow.spectral import spectral_radius

    rng = np.random.default_rng(3)
    d = 60
    q, _ = np.linalg.qr(rng.standard_normal((d, d)))
    # a dominant complex pair 0.9 e^{±0.3i}, then a real −0.85 and a spread below 0.5
    block = np.zeros((d, d))
    block[:2, :2] = 0.9 * np.array([[np.cos(0.3), -np.sin(0.3)], [np.sin(0.3), np.cos(0.3)]])
    block[2, 2] = -0.85
    block[3:, 3:] = np.diag(rng.uniform(-0.5, 0.5, d - 3))
    assert spectral_radius(q @ block @ q.T, krylov_from=0) == pytest.approx(0.9, rel=1e-12)
    assert spectral_radius(np.zeros((d, d)), krylov_from=0) == 0.0
    jordan = np.eye(d, k=1)  # nilpotent: ρ = 0, where Arnoldi has nothing to converge to
    assert spectral_radius(jordan, krylov_from=0) == pytest.approx(0.0, abs=1e-6)


@pytest.mark.parametrize("law", ["paper", "internal-state", "lifted-lqr"])
def test_polynomial_cycle_matrix_is_the_direct_one(two_link, ur5, panda, law):
    from cyclic_arm.control.first_order_cycle import FirstOrderCycle

    for robot, points in _robots(two_link, ur5, panda):
        ctrl, plant = _setup(robot, points, law)
        before = ctrl.law.get_state()
        poly = FirstOrderCycle(ctrl.law, plant)
        assert np.array_equal(ctrl.law.get_state(), before)  # the law is left as it was
        for eps in EPS:
            want = corrected_cycle_matrix(ctrl.law, plant, eps)
            got = poly.matrix(eps)
            assert np.max(np.abs(got - want)) <= MATRIX_TOL * np.max(np.abs(want)), (robot.name, law, eps)
            # ρ on the rows that can be nonzero: the direct matrix's, at the rounding of its entries
            rho = float(np.max(np.abs(np.linalg.eigvals(want))))
            assert poly.radius(eps) == pytest.approx(rho, rel=1e-9), (robot.name, law, eps)


def _count_plans(monkeypatch, law) -> dict[str, int]:
    calls = {"n": 0}
    plan = type(law).plan

    def counted(self, *a, **k):
        calls["n"] += 1
        return plan(self, *a, **k)

    monkeypatch.setattr(type(law), "plan", counted)
    return calls


def test_a_scan_of_a_large_cycle_passes_over_the_law_once(panda, monkeypatch):
    # the scan path of a large arm, forced on the panda (126 rows) so that the law can be counted
    monkeypatch.setattr(limit_module, "SCAN_FROM", 0, raising=False)
    ctrl, plant = _setup(panda, PANDA, "internal-state")
    law, d = ctrl.law, ctrl.design
    size = law.get_state().size + 2 * d.N
    calls = _count_plans(monkeypatch, law)
    radii = [corrected_radius(law, plant, e) for e in np.geomspace(1e-6, 1e-1, 25)]
    # one pass of unit perturbations of (state, one δ per interval) and the base point, r plans each
    assert calls["n"] <= (size + d.r * d.N + 1) * d.r, calls["n"]
    direct = [
        float(np.max(np.abs(np.linalg.eigvals(corrected_cycle_matrix(law, plant, e)))))
        for e in np.geomspace(1e-6, 1e-1, 25)
    ]
    np.testing.assert_allclose(radii, direct, rtol=1e-9)


def _check(name: str, out: Path, capsys) -> tuple[list[str], np.ndarray]:
    main(["check", str(SCENARIOS[name]), "--out", str(out)])
    text = capsys.readouterr().out
    return [ln for ln in text.splitlines() if not ln.startswith("wrote ")], np.loadtxt(
        out / "plan.csv", delimiter=",", skiprows=1
    )


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_check_on_the_scan_path_prints_the_same_plan(name, tmp_path, monkeypatch, capsys):
    # today's exact dense path (every size below the threshold) against the scan path for every size
    monkeypatch.setattr(limit_module, "SCAN_FROM", 10**9, raising=False)
    dense_lines, dense_plan = _check(name, tmp_path / "dense", capsys)
    monkeypatch.setattr(limit_module, "SCAN_FROM", 0, raising=False)
    scan_lines, scan_plan = _check(name, tmp_path / "scan", capsys)
    assert np.array_equal(dense_plan, scan_plan)
    assert len(dense_lines) == len(scan_lines)
    # the plan, its torques, conditions and manipulability: the same bytes; ρ and ε at rounding
    rho_lines = [i for i, ln in enumerate(dense_lines) if "eps" in ln]
    assert rho_lines, dense_lines
    for i, (a, b) in enumerate(zip(dense_lines, scan_lines, strict=True)):
        if i not in rho_lines:
            assert a == b
    for i in rho_lines:
        nums_a = [float(t) for t in _numbers(dense_lines[i])]
        nums_b = [float(t) for t in _numbers(scan_lines[i])]
        np.testing.assert_allclose(nums_b, nums_a, rtol=1e-5)  # they print 4–6 significant digits


def _numbers(line: str) -> list[str]:
    import re

    return re.findall(r"[-+]?\d+\.?\d*(?:e[-+]?\d+)?", line)


def test_the_same_plant_is_computed_once_for_equal_controllers(two_link, monkeypatch):
    # check asks for it from the controller that chooses eps = "auto" and from the one built after
    calls = {"n": 0}
    maps = limit_module.corrected_maps_at

    def counted(*a, **k):
        calls["n"] += 1
        return maps(*a, **k)

    monkeypatch.setattr(limit_module, "corrected_maps_at", counted)
    cycle = ca.Cycle(np.array(PAPER) - 0.02, np.ones(3))  # a cycle no other test has asked about
    first = first_order_plant(ca.CyclicController(cycle, law="internal-state"), two_link, dt=1e-3)
    again = first_order_plant(ca.CyclicController(cycle, law="internal-state"), two_link, dt=1e-3)
    assert again is first and calls["n"] == 1
    # another step, another cycle or another basis is another plant
    first_order_plant(ca.CyclicController(cycle, law="internal-state"), two_link, dt=2e-3)
    moved = ca.Cycle(np.array(PAPER) - 0.01, np.ones(3))
    first_order_plant(ca.CyclicController(moved, law="internal-state"), two_link, dt=1e-3)
    first_order_plant(ca.CyclicController(cycle, law="internal-state", basis="min-energy"), two_link, dt=1e-3)
    assert calls["n"] == 4


def test_a_robot_keeps_a_few_plants_not_one_per_cycle(two_link):
    # a sweep over many cycles on one robot object must not keep every plant it asked for
    kept = []
    for i in range(limit_module._KEEP + 3):
        cycle = ca.Cycle(np.array(PAPER) + 0.003 * (i + 1), np.ones(3))
        kept.append(first_order_plant(ca.CyclicController(cycle), two_link, dt=1e-3))
    assert len(limit_module._PLANTS[id(two_link)][1]) == limit_module._KEEP

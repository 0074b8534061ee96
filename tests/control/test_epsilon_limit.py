"""The predicted largest ε against simulation, and ``check``/``eps = "auto"`` built on it."""

from __future__ import annotations

import json

import numpy as np
import pytest

import cyclic_arm as ca
from cyclic_arm import RunOptions, simulate
from cyclic_arm.cli.app import main
from cyclic_arm.cli.codes import EXIT_INFEASIBLE, EXIT_OK
from cyclic_arm.control.epsilon_limit import corrected_radius, epsilon_limit, first_order_plant

PAPER = [[np.pi / 4, -np.pi / 4], [np.pi / 4, 0.0], [0.0, 0.0]]
UR10_POINTS = [[0.15, -0.2, 0.2, -0.1, 0.1, 0.0], [-0.1, 0.1, -0.15, 0.2, -0.2, 0.15], [0.0] * 6]


def _controller(points, law="paper") -> ca.CyclicController:
    return ca.CyclicController(ca.Cycle(np.array(points, float), np.ones(len(points))), law=law)


def _converges(robot, points, eps: float, cycles: int = 40) -> bool:
    """A simulated run from 0.05 rad off: not diverged and final position error below 1e-6 rad."""
    res = simulate(robot, _controller(points), RunOptions(cycles=cycles, eps=eps, dt=1e-3,
                                                          initial_offset=np.array([0.05, -0.05])))
    return not res.diverged and res.cycles == cycles and res.final()["position"] < 1e-6


def test_two_link_prediction_is_within_a_factor_two_of_simulation(two_link):
    lo, hi = 1e-3, 1e-2
    assert _converges(two_link, PAPER, lo) and not _converges(two_link, PAPER, hi)  # the bracket holds
    for _ in range(4):  # bisection in log ε: the bracket shrinks to a factor 10^(1/16) ≈ 1.15
        mid = float(np.sqrt(lo * hi))
        lo, hi = (mid, hi) if _converges(two_link, PAPER, mid) else (lo, mid)
    predicted = epsilon_limit(_controller(PAPER), two_link, 1e-3).limit
    assert lo / 2 <= predicted <= 2 * hi, (predicted, lo, hi)


def test_first_order_radius_tends_to_the_slow_radius_as_eps_vanishes(two_link):
    for law in ("paper", "internal-state"):
        ctrl = _controller(PAPER, law)
        plant = first_order_plant(ctrl, two_link)
        # at ε → 0 and no measurement lag the plant is recursion (4): ρ is the slow closed loop's
        lagless = type(plant)(plant.L0, plant.P0, plant.L0, plant.P0, plant.L1, plant.P1, plant.n, 0.0)
        assert corrected_radius(ctrl.law, lagless, 1e-12) == pytest.approx(ctrl.slow_radius(), abs=1e-6)
        assert corrected_radius(ctrl.law, plant, 2e-2) > corrected_radius(ctrl.law, plant, 1e-4)


def _ur10_scenario(path, eps) -> None:
    pts = ", ".join("[" + ", ".join(repr(x) for x in p) + "]" for p in UR10_POINTS)
    path.write_text(f'[robot]\nname = "ur10"\n[cycle]\npoints = [{pts}]\ndurations = [1.0, 1.0, 1.0]\n'
                    f'[controller]\neps = {eps}\nlaw = "paper"\n[simulation]\ncycles = 40\n')


def test_check_exits_4_on_ur10_at_eps_1e3_and_the_run_diverges(tmp_path, capsys):
    scen = tmp_path / "ur10.toml"
    _ur10_scenario(scen, "1e-3")
    assert main(["check", str(scen)]) == EXIT_INFEASIBLE
    out = capsys.readouterr().out
    assert "predicted largest eps" in out and "INFEASIBLE: eps = 0.001" in out
    robot = ca.load_robot("ur10")
    res = simulate(robot, _controller(UR10_POINTS), RunOptions(cycles=40, eps=1e-3, dt=1e-3,
                                                               initial_offset=np.full(6, 0.02)))
    assert res.diverged or res.final()["position"] > 1e-6  # what check predicted, measured


def test_eps_auto_records_the_chosen_eps_and_converges(tmp_path, capsys):
    scen = tmp_path / "ur10.toml"
    _ur10_scenario(scen, '"auto"')
    assert main(["check", str(scen)]) == EXIT_OK
    capsys.readouterr()
    assert main(["run", str(scen), "--out", str(tmp_path / "out")]) == EXIT_OK
    meta = json.loads((tmp_path / "out" / "summary.json").read_text())
    auto = meta["eps_auto"] if "eps_auto" in meta else meta["meta"]["eps_auto"]
    limit = epsilon_limit(_controller(UR10_POINTS), ca.load_robot("ur10"), 1e-3).limit
    assert auto["predicted_limit"] == pytest.approx(limit, rel=1e-9)
    assert 0 < auto["eps"] <= 0.5 * limit and auto["fraction"] == pytest.approx(auto["eps"] / limit)
    res = ca.Results.load(tmp_path / "out")
    assert not res.diverged and res.final()["position"] < 1e-6


@pytest.mark.hostile_cli
def test_eps_must_be_a_number_or_auto(tmp_path, capfd):
    scen = tmp_path / "ur10.toml"
    _ur10_scenario(scen, '"fast"')
    assert main(["check", str(scen)]) == 2
    err = capfd.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: controller.eps:")

"""``eps = "auto"``: the largest ε predicted to converge nearly as fast as any, measured against ε = 1e-3."""

from __future__ import annotations

import numpy as np
import pytest
from problems import PAPER_POINTS

import cyclic_arm as ca
from cyclic_arm.control.eps_auto import AUTO_SLACK, auto_eps
from cyclic_arm.control.epsilon import corrected_maps
from cyclic_arm.control.epsilon_limit import corrected_radius, first_order_plant

DT = 1e-3
CYCLE = ca.Cycle(points=PAPER_POINTS, durations=[1.0, 1.0, 1.0])


def controller(robot, law: str, eps: float) -> ca.CyclicController:
    opts = corrected_maps(robot, CYCLE, eps, accel_lag=DT / 2) if law == "eps-corrected" else {}
    return ca.CyclicController(CYCLE, law=law, law_options=opts)


def cycles_to_1e6(robot, law: str, eps: float) -> int:
    """Measured: the first cycle from which the position error stays below 1e-6 rad (30 cycles, disturbed)."""
    dist = ca.PeriodicTorque.build(2, amplitude=[0.3, 0.3])
    res = ca.simulate(robot, controller(robot, law, eps),
                      ca.RunOptions(cycles=30, eps=eps, dt=DT, initial_offset=[0.02, -0.02]), disturbance=dist)
    err = res.errors["position"].max(axis=1)
    above = np.flatnonzero(err >= 1e-6)
    assert not res.diverged and above.size < err.size, f"{law} at {eps:g} did not reach 1e-6 rad"
    return int(above[-1] + 2) if above.size else 1


@pytest.mark.parametrize("law", ["paper", "internal-state", "eps-corrected"])
def test_auto_is_no_slower_than_1e3_measured(two_link, law):
    options = {"accel_lag": DT / 2} if law == "eps-corrected" else None
    chosen = auto_eps(controller(two_link, law, 1e-3), two_link, DT, corrected_options=options)
    assert cycles_to_1e6(two_link, law, chosen.eps) <= cycles_to_1e6(two_link, law, 1e-3)


@pytest.mark.parametrize("law", ["paper", "internal-state"])
def test_the_chosen_rate_is_within_the_slack_of_the_fastest(two_link, law):
    """The predicted cycles at ε_auto are within 25 % of those at ε → 0 (1e-7, below any grid), and the
    prediction 2·ε_auto is slower than that: ε_auto is near the largest ε that keeps the rate."""
    ctrl = controller(two_link, law, 1e-3)
    chosen = auto_eps(ctrl, two_link, DT)
    plant = first_order_plant(ctrl, two_link, dt=DT)

    def cycles(eps: float) -> float:
        return np.log(1e-4) / np.log(corrected_radius(ctrl.law, plant, eps))

    fastest = cycles(1e-7)
    assert cycles(chosen.eps) <= (1 + AUTO_SLACK) * fastest * (1 + 1e-9)
    assert cycles(2 * chosen.eps) > (1 + AUTO_SLACK) * fastest
    assert chosen.eps < chosen.limit  # and ρ < 1 there, with margin
    assert "largest ε predicted to need at most 25 % more cycles" in chosen.reason()


def test_a_scenario_with_auto_records_why():
    from problems import scenario_text

    from cyclic_arm.scenario import parse_scenario, run_scenario

    text = scenario_text(cycles=2).replace("eps = 0.001", 'eps = "auto"')
    sc = parse_scenario(text.replace('basis = "poly3"', 'basis = "poly3"\nlaw = "eps-corrected"'))
    auto = run_scenario(sc).meta["eps_auto"]
    assert auto["law"] == "eps-corrected"  # available for the law whose maps depend on ε, too
    assert auto["reason"].startswith('eps = "auto": ') and 0 < auto["fraction"] < 1


@pytest.mark.parametrize("plant", ["mujoco", "pinocchio-ticks"])
def test_a_tick_plant_raises_auto_to_dt(plant):
    """The loop applied once per tick: ε_auto ≥ dt there, while our plant may go below it."""
    from dataclasses import replace

    from problems import scenario_text

    from cyclic_arm.scenario import parse_scenario
    from cyclic_arm.scenario.build import resolve_eps

    text = scenario_text(cycles=2).replace("eps = 0.001", 'eps = "auto"').replace(
        'basis = "poly3"', 'basis = "poly3"\nlaw = "internal-state"')
    sc = parse_scenario(text)
    robot = ca.load_robot("two_link_paper")
    ours = resolve_eps(sc, robot)[1]
    ticked = resolve_eps(replace(sc, plant=plant), robot)[1]
    assert ours["eps"] < DT  # the rate alone picks 4e-4 on this cycle
    assert ticked["eps"] == DT and ticked["floor"] == DT and "raised to dt" in ticked["reason"]


def test_a_tick_plant_takes_dt_when_it_converges_though_beyond_the_margin(ur5):
    """UR5's law (5) on this cycle converges up to about 1.4e-3 s/(kg m²): half of it is below dt, dt is not."""
    from problems import UR5_POINTS

    ctrl = ca.CyclicController(ca.Cycle(points=UR5_POINTS, durations=[1.0, 1.0, 1.0]))
    ours = auto_eps(ctrl, ur5, DT)
    assert ours.limit * 0.5 < DT < ours.limit  # the case: dt beyond the margin, within the limit
    ticked = auto_eps(ctrl, ur5, DT, floor=DT)
    assert ticked.eps == DT and ticked.radius < 1.0 and "raised to dt" in ticked.reason()

"""Values that are legal numbers but make a run meaningless are refused, by the API and the CLI."""

from __future__ import annotations

import numpy as np
import pytest
from problems import PAPER_POINTS, scenario_text

import cyclic_arm as ca
from cyclic_arm.cli import main


@pytest.fixture(scope="module")
def pendulum():
    return ca.load_robot("double_pendulum_continuous")


@pytest.mark.parametrize("value", [1e16, -2e6, 1e300])
@pytest.mark.hostile_api
def test_a_point_beyond_any_resolution_is_refused(pendulum, value):
    with pytest.raises(ca.ConfigError, match="beyond ±1e\\+06") as err:
        ca.Cycle(points=[[0.0, 0.0], [value, 0.1]], durations=[1.0, 1.0])
    assert err.value.field == "cycle.points"
    assert np.spacing(1e6) < 1e-9  # the bound itself still resolves the errors the runs report


@pytest.mark.parametrize("eps", [1e300, 10.0, 2.0])
@pytest.mark.hostile_api
def test_an_eps_slower_than_the_intervals_is_refused(two_link, eps):
    ctrl = ca.CyclicController(ca.Cycle(points=PAPER_POINTS, durations=[1.0, 1.0, 1.0]))
    with pytest.raises(ca.ConfigError, match="time constant") as err:
        ca.simulate(two_link, ctrl, ca.RunOptions(cycles=1, eps=eps))
    assert err.value.field == "controller.eps"


def test_the_bound_on_eps_is_the_loops_time_constant(two_link):
    """ε·λ_max(B) against δ, with λ_max from the mass matrix at the points, computed here by CRBA."""
    lam = max(np.linalg.eigvalsh(two_link.mass_matrix(np.array(q))).max() for q in PAPER_POINTS)
    for eps, refused in ((0.99 / lam, False), (1.01 / lam, True)):
        ctrl = ca.CyclicController(ca.Cycle(points=PAPER_POINTS, durations=[1.0, 1.0, 1.0]))
        try:
            ca.simulate(two_link, ctrl, ca.RunOptions(cycles=1, eps=eps))
            assert not refused
        except ca.ConfigError as err:
            assert refused and err.field == "controller.eps"


@pytest.mark.parametrize("period", [1e-300, 1e-3, 1.9e-3])
@pytest.mark.hostile_api
def test_a_disturbance_faster_than_two_steps_is_refused(two_link, period):
    ctrl = ca.CyclicController(ca.Cycle(points=PAPER_POINTS, durations=[1.0, 1.0, 1.0]))
    dist = ca.PeriodicTorque.build(2, amplitude=[0.1, 0.1], period=period)
    with pytest.raises(ca.ConfigError, match="below two steps") as err:
        ca.simulate(two_link, ctrl, ca.RunOptions(cycles=1), disturbance=dist)
    assert err.value.field == "disturbance.period"


@pytest.mark.parametrize("edit, field", [
    (("[0.7853981634, -0.7853981634]", "[1e16, -0.7853981634]"), "cycle.points"),
    (("eps = 0.001", "eps = 1e300"), "controller.eps"),
    (("offset = [0.0, 0.2]", "offset = [0.0, 0.2]\nperiod = 1e-300"), "disturbance.period"),
])
@pytest.mark.hostile_cli
def test_the_cli_refuses_them_in_one_line(tmp_path, capsys, edit, field):
    path = tmp_path / "s.toml"
    path.write_text(scenario_text(disturbance=True, cycles=1).replace(*edit))
    assert edit[1] in path.read_text()
    assert main(["run", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and field in err[0] and "Traceback" not in err[0]

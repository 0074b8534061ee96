"""Sensor faults injected in simulation: quantisation, noise and dropped samples ."""

import dataclasses

import numpy as np
import pytest
from problems import scenario_text

from cyclic_arm.scenario import parse_scenario, run_scenario

FAULTS = """
[sensors]
resolution = 3.14159265e-4   # pi/10000 rad
noise_std = 1e-5             # rad
dropout = 0.05               # 5 % of the readings lost
window = 0.5
degree = 6
"""


@pytest.mark.parametrize("law, bound", [("internal-state", 2e-3), ("paper", 0.5)])
def test_faulty_sensors_give_a_bounded_error(law, bound):
    sc = parse_scenario(scenario_text(cycles=20, disturbance=True) + FAULTS)
    sc = dataclasses.replace(sc, controller=dataclasses.replace(sc.controller, law=law))
    res = run_scenario(sc)
    assert not res.diverged and res.cycles == 20
    true = res.true_position.max(axis=1)
    assert np.all(np.isfinite(true))
    # bounded: the true error of the last 10 cycles stays below the stated bound
    assert true[-10:].max() < bound
    # the measurement differs from the truth: the faults are really injected
    assert np.max(np.abs(res.errors["position"] - res.true_position)) > 1e-6
    summary = res.summary()
    assert summary["final_true_position"] == pytest.approx(true[-1])


def test_ideal_sensors_measure_the_truth():
    res = run_scenario(parse_scenario(scenario_text(cycles=2)))
    np.testing.assert_allclose(res.errors["position"], res.true_position, rtol=0, atol=0)


BAD_SENSORS = [("resolution", "-1.0"), ("dropout", "1.5"), ("degree", "1"), ("window", "0.001"), ("noise", "0.1")]


@pytest.mark.parametrize("key, value", BAD_SENSORS)
@pytest.mark.hostile_api
def test_bad_sensor_settings(key, value):
    from cyclic_arm.errors import ConfigError
    from cyclic_arm.scenario import build

    text = scenario_text() + f"\n[sensors]\n{key} = {value}\n"
    with pytest.raises(ConfigError, match="sensors"):
        build(parse_scenario(text))

"""A scalar in ``[disturbance]`` means the same value on every joint, as ``PeriodicTorque.build`` reads it."""

from __future__ import annotations

import numpy as np
import pytest
from problems import scenario_text

from cyclic_arm.cli.app import main
from cyclic_arm.disturbance import PeriodicTorque
from cyclic_arm.scenario import build, load_scenario

BASE = scenario_text(cycles=1)


def _scenario(tmp_path, table: str):
    path = tmp_path / "s.toml"
    path.write_text(BASE + f"\n[disturbance]\n{table}\n")
    return path


@pytest.mark.parametrize(
    ("table", "key", "value"),
    [
        ("amplitude = 0.5", "amplitude", 0.5),
        ("amplitude = 2", "amplitude", 2.0),
        ("offset = -0.25", "offset", -0.25),
        ("phase = 1.0", "phase", 1.0),
        ("amplitude = 0.0", "amplitude", 0.0),
    ],
)
def test_a_scalar_is_broadcast_as_the_api_does(tmp_path, table, key, value):
    built = build(load_scenario(_scenario(tmp_path, table)))
    api = PeriodicTorque.build(2, **{key: value})
    np.testing.assert_array_equal(getattr(built.disturbance, key), getattr(api, key))
    np.testing.assert_array_equal(getattr(built.disturbance, key), np.full(2, value))


def test_a_scalar_amplitude_runs_on_the_cli(tmp_path, capsys):
    assert main(["run", str(_scenario(tmp_path, "amplitude = 0.5\noffset = 0.1"))]) == 0


@pytest.mark.parametrize(
    ("table", "field"),
    [
        ('amplitude = "0.5"', "disturbance.amplitude"),
        ("amplitude = true", "disturbance.amplitude"),
        ("amplitude = nan", "disturbance.amplitude"),
        ("offset = inf", "disturbance.offset"),
        ("amplitude = [0.5]", "disturbance.amplitude"),
        ("phase = {a = 1}", "disturbance.phase"),
    ],
)
@pytest.mark.hostile_cli
def test_what_is_not_a_number_or_a_list_of_them_is_still_one_line(tmp_path, capsys, table, field):
    assert main(["run", str(_scenario(tmp_path, table))]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"error: {field}"), err

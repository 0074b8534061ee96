import numpy as np
import pytest
from problems import scenario_text

import cyclic_arm as ca
from cyclic_arm.scenario import build, load_scenario, parse_scenario

BASE = scenario_text()


def test_default_scenario_loads_and_builds():
    sc = load_scenario("two_link_paper")
    b = build(sc)
    assert b.robot.nv == 2 and b.controller.cycle.r == 3 and b.options.cycles == 40
    assert b.disturbance is not None and b.plant.name == "pinocchio"
    np.testing.assert_allclose(sc.cycle.points[0], [np.pi / 4, -np.pi / 4])


def test_urdf_path_relative_to_scenario(tmp_path):
    from cyclic_arm.robot.catalog import bundled_urdf

    (tmp_path / "arm.urdf").write_text(bundled_urdf("two_link_paper").read_text())
    text = BASE.replace('name = "two_link_paper"', 'urdf = "arm.urdf"')
    (tmp_path / "s.toml").write_text(text)
    assert build(load_scenario(tmp_path / "s.toml")).robot.nv == 2


@pytest.mark.parametrize(
    "old, new, match",
    [
        ("[robot]", "[robot", "malformed TOML"),
        ('name = "two_link_paper"', 'name = 3', "robot.name"),
        ("durations = [1.0, 1.0, 1.0]", "durations = [1.0, 1.0]", "cycle.durations"),
        ("durations = [1.0, 1.0, 1.0]", "durations = [1.0, 0.0, 1.0]", r"cycle.durations\[1\]"),
        ("durations = [1.0, 1.0, 1.0]", "durations = [1.0, -1.0, 1.0]", r"cycle.durations\[1\]"),
        ("durations = [1.0, 1.0, 1.0]", "durations = [1.0, nan, 1.0]", "finite"),
        ("[0.0, 0.0]]", "[0.0]]", "cycle.points"),
        ("[0.0, 0.0]]", '[0.0, "a"]]', r"cycle.points\[2\]\[1\]"),
        ("eps = 0.001", "eps = 0.0", "controller.eps"),
        ("eps = 0.001", "eps = inf", "controller.eps"),
        ("gain = 0.5", "gain = true", "controller.gain"),
        ("cycles = 3", "cycles = 2.5", "simulation.cycles"),
        ("cycles = 3", "cyclez = 3", "simulation.cyclez"),
        ("[simulation]", "[simulaton]", "simulaton"),
    ],
)
@pytest.mark.hostile_api
def test_parser_rejects(old, new, match):
    assert old in BASE
    with pytest.raises(ca.ConfigError, match=match):
        parse_scenario(BASE.replace(old, new, 1))


@pytest.mark.parametrize(
    "old, new, exc, match",
    [
        ('name = "two_link_paper"', 'name = "ur55"', ca.RobotNotFound, "unknown robot"),
        ("[0.0, 0.0]]", "[0.0, 0.0, 0.0]]", ca.ConfigError, "same length"),
        ("[0.0, 0.0]]", "[4.0, 0.0]]", ca.ConfigError, "outside the joint limits"),
        ("gain = 0.5", "gain = 2.5", ca.GainError, "spectral radius"),
        ('basis = "poly3"', 'basis = "poly5"', ca.ConfigError, "unknown basis"),
        ('[controller]', '[controller]\nlaw = "magic"', ca.ConfigError, "unknown law"),
    ],
)
@pytest.mark.hostile_api
def test_build_rejects(old, new, exc, match):
    with pytest.raises(exc, match=match):
        build(parse_scenario(BASE.replace(old, new, 1)))

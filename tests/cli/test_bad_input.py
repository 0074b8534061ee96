"""The bad-input matrix: every case gets exit code 2 and one line naming the field (CLI),
or a CyclicArmError subclass (API)."""

from __future__ import annotations

import numpy as np
import pytest
from problems import WALL_JOINT_POINTS, scenario_text

import cyclic_arm as ca
from cyclic_arm.cli.app import main
from cyclic_arm.robot.catalog import bundled_urdf

BASE = scenario_text(cycles=2, disturbance=True)

MASSLESS = "massless"
BROKEN = "broken"

# (id, old text, new text, expected substring of the one stderr line)
SCENARIO_CASES = [
    ("malformed-toml", "[cycle]", "[cycle", "malformed TOML"),
    ("unknown-table", "[simulation]", "[simulations]", "simulations"),
    ("unknown-key", "cycles = 2", "cycle = 2", "simulation.cycle"),
    ("missing-robot", '[robot]\nname = "two_link_paper"', "", "robot"),
    ("robot-name-type", 'name = "two_link_paper"', "name = 7", "robot.name"),
    ("unknown-robot", '"two_link_paper"', '"two_link_paperr"', "robot.name: unknown robot"),
    ("name-and-urdf", 'name = "two_link_paper"', 'name = "two_link_paper"\nurdf = "x.urdf"', "exactly one"),
    ("missing-urdf", 'name = "two_link_paper"', 'urdf = "nope.urdf"', "does not exist"),
    ("urdf-does-not-parse", 'name = "two_link_paper"', f'urdf = "{BROKEN}.urdf"', "cannot parse URDF"),
    ("urdf-zero-mass", 'name = "two_link_paper"', f'urdf = "{MASSLESS}.urdf"', "singular"),
    ("unknown-locked-joint", 'name = "two_link_paper"', 'name = "two_link_paper"\nlocked_joints = ["elbow"]',
     "robot.locked_joints"),
    ("gravity-type", 'name = "two_link_paper"', 'name = "two_link_paper"\ngravity = "yes"', "robot.gravity"),
    ("points-not-list", "points = [[0.7853981634, -0.7853981634], [0.7853981634, 0.0], [0.0, 0.0]]",
     "points = 3", "cycle.points"),
    ("point-wrong-dimension", "[0.0, 0.0]]", "[0.0, 0.0, 0.0]]", "cycle.points"),
    ("point-all-wrong-dimension", "[[0.7853981634, -0.7853981634], [0.7853981634, 0.0], [0.0, 0.0]]",
     "[[0.1], [0.2], [0.0]]", "cycle.points"),
    ("point-nan", "[0.0, 0.0]]", "[0.0, nan]]", "cycle.points[2][1]"),
    ("point-inf", "[0.0, 0.0]]", "[inf, 0.0]]", "cycle.points[2][0]"),
    ("point-string", "[0.0, 0.0]]", '[0.0, "0"]]', "cycle.points[2][1]"),
    ("point-outside-limits", "[0.0, 0.0]]", "[0.0, 3.2]]", "outside the joint limits"),
    ("durations-length", "durations = [1.0, 1.0, 1.0]", "durations = [1.0, 1.0]", "cycle.durations"),
    ("duration-zero", "durations = [1.0, 1.0, 1.0]", "durations = [1.0, 0.0, 1.0]", "cycle.durations[1]"),
    ("duration-negative", "durations = [1.0, 1.0, 1.0]", "durations = [-1.0, 1.0, 1.0]", "cycle.durations[0]"),
    ("duration-nan", "durations = [1.0, 1.0, 1.0]", "durations = [1.0, 1.0, nan]", "cycle.durations[2]"),
    ("eps-zero", "eps = 0.001", "eps = 0.0", "controller.eps"),
    ("eps-negative", "eps = 0.001", "eps = -1e-3", "controller.eps"),
    ("eps-string", "eps = 0.001", 'eps = "small"', "controller.eps"),
    ("gain-too-large", "gain = 0.5", "gain = 2.0", "controller.gain"),
    ("gain-zero", "gain = 0.5", "gain = 0.0", "controller.gain"),
    ("gain-nan", "gain = 0.5", "gain = nan", "controller.gain"),
    ("unknown-basis", 'basis = "poly3"', 'basis = "poly9"', "controller.basis"),
    ("unknown-law", 'basis = "poly3"', 'basis = "poly3"\nlaw = "magic"', "controller.law"),
    ("bad-law-option", 'basis = "poly3"', 'basis = "poly3"\nlaw = "lifted-lqr"\n[controller.options]\nrho = -1.0',
     "controller"),
    ("disturbance-length", "amplitude = [0.5, 0.3]", "amplitude = [0.5, 0.3, 0.1]", "disturbance.amplitude"),
    ("disturbance-nan", "offset = [0.0, 0.2]", "offset = [0.0, nan]", "disturbance.offset[1]"),
    ("disturbance-period", "offset = [0.0, 0.2]", "offset = [0.0, 0.2]\nperiod = 0.0", "disturbance.period"),
    ("dt-zero", "dt = 1e-3", "dt = 0.0", "simulation.dt"),
    ("dt-larger-than-delta", "dt = 1e-3", "dt = 2.0", "simulation.dt"),
    ("dt-not-dividing", "dt = 1e-3", "dt = 0.0007", "simulation.dt"),
    ("cycles-zero", "cycles = 2", "cycles = 0", "simulation.cycles"),
    ("cycles-float", "cycles = 2", "cycles = 2.5", "simulation.cycles"),
    ("offset-length", "initial_offset = [0.05, -0.05]", "initial_offset = [0.05]", "simulation.initial_offset"),
]


WALL = WALL_JOINT_POINTS

# constrained cases on the wall scenario: (id, old, new, expected substring)
WALL_CASES = [
    ("constraint-rank-deficient", "normal = [-1.0, 0.0, 0.0]", "normal = [0.0, 0.0, 1.0]", "rank"),
    ("point-not-projectable", "offset = -0.6 ", "offset = -1.5 ", "cannot project"),
    ("constraint-unknown-kind", 'kind = "plane"', 'kind = "torus"', "constraint.kind"),
    ("constraint-unknown-frame", 'frame = "tip"', 'frame = "hand"', "frame"),
    ("forces-missing", "forces = [5.0, 10.0, 5.0]", "", "cycle.forces"),
    ("forces-length", "forces = [5.0, 10.0, 5.0]", "forces = [5.0, 10.0]", "cycle.forces"),
]


@pytest.mark.parametrize("case, old, new, match", WALL_CASES, ids=[c[0] for c in WALL_CASES])
@pytest.mark.hostile_cli
def test_cli_bad_constrained_scenario(tmp_path, capsys, case, old, new, match):
    assert old in WALL, case
    path = tmp_path / "wall.toml"
    path.write_text(WALL.replace(old, new, 1).replace("cycles = 40", "cycles = 1"))
    code = main(["run", str(path), "--out", str(tmp_path / "out")])
    captured = capsys.readouterr()
    assert code == 2, captured
    assert captured.err.count("\n") == 1 and "Traceback" not in captured.err
    assert match in captured.err
    assert not (tmp_path / "out").exists()


@pytest.fixture()
def scenario_dir(tmp_path):
    import re

    text = bundled_urdf("two_link_paper").read_text()
    (tmp_path / f"{MASSLESS}.urdf").write_text(re.sub(r"<inertial>.*?</inertial>", "", text, flags=re.S))
    (tmp_path / f"{BROKEN}.urdf").write_text(text[: len(text) // 2])
    return tmp_path


@pytest.mark.parametrize("case, old, new, match", SCENARIO_CASES, ids=[c[0] for c in SCENARIO_CASES])
@pytest.mark.hostile_cli
def test_cli_bad_scenario(scenario_dir, capsys, case, old, new, match):
    assert old in BASE, case
    path = scenario_dir / "scenario.toml"
    path.write_text(BASE.replace(old, new, 1))
    code = main(["run", str(path), "--out", str(scenario_dir / "out")])
    captured = capsys.readouterr()
    assert code == 2, captured
    assert captured.err.count("\n") == 1 and captured.err.startswith("error: ")
    assert "Traceback" not in captured.err
    assert match in captured.err
    assert not (scenario_dir / "out").exists()  # nothing half-written


def _cycle():
    return ca.Cycle(points=[[0.5, -0.5], [0.0, 0.0]], durations=[1.0, 1.0])


API_CASES = [
    ("cycle-empty", lambda: ca.Cycle(points=[], durations=[]), ca.ConfigError),
    ("cycle-nan", lambda: ca.Cycle(points=[[np.nan, 0.0]], durations=[1.0]), ca.ConfigError),
    ("cycle-negative-duration", lambda: ca.Cycle(points=[[0.0, 0.0]], durations=[-1.0]), ca.ConfigError),
    ("gain-matrix-shape", lambda: ca.CyclicController(_cycle(), gain=np.eye(2)), ca.GainError),
    ("gain-unstable-matrix", lambda: ca.CyclicController(_cycle(), gain=3 * np.eye(6)), ca.GainError),
    ("singular-basis", lambda: ca.CyclicController(
        _cycle(), basis=ca.CallableBasis(lambda t, d: np.hstack([t * np.eye(2)] * 3), 2, 6)), ca.BasisError),
    ("ill-conditioned-basis", lambda: ca.CyclicController(
        _cycle(), basis=ca.CallableBasis(lambda t, d: np.hstack([t * np.eye(2), (t + 1e-13 * t**2) * np.eye(2),
                                                                 t**3 * np.eye(2)]), 2, 6)), ca.BasisError),
    ("basis-wrong-size", lambda: ca.CyclicController(
        _cycle(), basis=ca.CallableBasis(lambda t, d: np.ones((2, 4)), 2, 4)), ca.BasisError),
    ("high-gain-eps", lambda: ca.HighGainLoop(0.0, 2), ca.ConfigError),
    ("unknown-robot", lambda: ca.load_robot("no_such_arm"), ca.RobotNotFound),
    ("disturbance-shape", lambda: ca.PeriodicTorque.build(2, amplitude=[1.0, 2.0, 3.0]), ca.ConfigError),
    ("encoder-resolution", lambda: ca.Encoder(resolution=-1.0), ca.ConfigError),
]


@pytest.mark.parametrize("case, call, exc", API_CASES, ids=[c[0] for c in API_CASES])
@pytest.mark.hostile_api
def test_api_bad_input(case, call, exc):
    with pytest.raises(exc) as info:
        call()
    assert isinstance(info.value, ca.CyclicArmError)
    assert str(info.value)


@pytest.mark.hostile_cli
def test_cli_bad_paths(tmp_path, capsys):
    scen = tmp_path / "s.toml"
    scen.write_text(BASE)
    afile = tmp_path / "afile"
    afile.write_text("x")
    cases = [
        (["run", str(tmp_path)], "is a directory"),
        (["run", str(scen), "--out", str(afile)], "--out"),
        (["run", str(scen), "--out", str(afile / "sub")], "not a directory"),
        (["run", str(scen), "--plots", str(afile)], "--plots"),
        (["run", str(scen), "--html", str(tmp_path)], "--html"),
        (["run", str(scen), "--html", str(afile / "x.html")], "not a directory"),
    ]
    for argv, match in cases:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and match in err and "Traceback" not in err, (argv, err)


@pytest.mark.hostile_cli
def test_unknown_law_option_names_the_option(tmp_path, capsys):
    scen = tmp_path / "s.toml"
    scen.write_text(BASE.replace('basis = "poly3"', 'basis = "poly3"\n[controller.options]\nrho = 0.1'))
    assert main(["run", str(scen)]) == 2
    err = capsys.readouterr().err
    assert "controller.options.rho" in err and "valid options: gain, use_start_state" in err


def test_matrix_is_large_enough():
    assert len(SCENARIO_CASES) + len(WALL_CASES) + len(API_CASES) >= 30

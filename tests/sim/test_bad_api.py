"""The API bad-input matrix: every bad argument of simulate (free, and constrained on our plant) and Results.save
raises a CyclicArmError subclass whose ``field`` names the argument."""

from __future__ import annotations

import math

import numpy as np
import pytest
from problems import WALL_JOINT_POINTS, run_on_surface, run_with

import cyclic_arm as ca
from cyclic_arm import RunOptions, simulate
from cyclic_arm.scenario import build, parse_scenario


@pytest.fixture(scope="module")
def free():
    robot = ca.load_robot("two_link_paper")
    ctrl = ca.CyclicController(ca.Cycle(points=[[0.5, -0.5], [0.0, 0.0]], durations=[1.0, 1.0]))
    return robot, ctrl


@pytest.fixture(scope="module")
def hybrid():
    sc = parse_scenario(WALL_JOINT_POINTS.replace("cycles = 40", "cycles = 1"))
    b = build(sc)
    return b.robot, b.controller


NAN, INF = math.nan, math.inf

# (id, keyword arguments of simulate, substring of the error's field)
FREE = [
    *[(f"eps-{i}", {"eps": v}, "eps") for i, v in
      enumerate(["1e-3", "small", 0.0, -1e-3, NAN, INF, True, None, [1e-3], b"1"])],
    *[(f"dt-{i}", {"dt": v}, "dt") for i, v in
      enumerate(["1e-3", "x", 0.0, -1e-3, NAN, INF, True, None, 2.0, 7e-4])],
    *[(f"cycles-{i}", {"cycles": v}, "cycles") for i, v in
      enumerate([0, -1, 2.5, "3", NAN, INF, True, None, 10**12])],
    *[(f"initial-offset-{i}", {"initial_offset": v}, "initial_offset") for i, v in
      enumerate(["x", "0.1", [0.1], [0.1, "x"], [NAN, 0.0], [[0.1, 0.1]]])],
    *[(f"q0-{i}", {"q0": v}, "q0") for i, v in enumerate(["x", [0.1], [INF, 0.0]])],
    *[(f"record-every-{i}", {"record_every": v}, "record_every") for i, v in
      enumerate([0, -1, "10", 2.5, True, None])],
    *[(f"divergence-bound-{i}", {"divergence_bound": v}, "divergence_bound") for i, v in
      enumerate([-1, 0, NAN, INF, "50", None])],
    *[(f"divergence-growth-{i}", {"divergence_growth": v}, "divergence_growth") for i, v in enumerate([-1, "10"])],
    *[(f"disturbance-{i}", {"disturbance": v}, "disturbance") for i, v in
      enumerate(["x", 3, np.zeros(2), {"amplitude": [1.0, 1.0]}])],
    ("inner-string", {"inner": "high-gain"}, "inner"),
    ("max-memory-negative", {"max_memory": -1}, "max_memory"),
    ("max-memory-string", {"max_memory": "2GiB"}, "max_memory"),
    ("max-steps-zero", {"max_steps": 0}, "max_steps"),
    ("budget-dt-tiny", {"dt": 1e-8}, "dt"),
]

HYBRID = [
    *[(f"constraint-{i}", {"constraint": v}, "constraint") for i, v in enumerate(["plane", 3, object(), np.eye(2)])],
    ("hybrid-eps-string", {"eps": "1e-3"}, "eps"),
    ("hybrid-eps-negative", {"eps": -1.0}, "eps"),
    ("hybrid-dt-string", {"dt": "1e-3"}, "dt"),
    ("hybrid-record-every-zero", {"record_every": 0}, "record_every"),
    ("hybrid-record-every-string", {"record_every": "5"}, "record_every"),
    ("hybrid-offset-string", {"initial_offset": "x"}, "initial_offset"),
    ("hybrid-disturbance-string", {"disturbance": "x"}, "disturbance"),
    ("hybrid-tangential-string", {"tangential": "friction"}, "tangential"),
    ("hybrid-divergence-bound", {"divergence_bound": -1}, "divergence_bound"),
    ("hybrid-cycles-zero", {"cycles": 0}, "cycles"),
]


def _check(info, field):
    assert isinstance(info.value, ca.CyclicArmError)
    assert info.value.field is not None and field in info.value.field, (info.value.field, str(info.value))
    assert str(info.value)


@pytest.mark.parametrize("case, kwargs, field", FREE, ids=[c[0] for c in FREE])
@pytest.mark.hostile_api
def test_simulate_bad_argument(free, case, kwargs, field):
    robot, ctrl = free
    with pytest.raises(ca.CyclicArmError) as info:
        run_with(robot, ctrl, **{"cycles": 1, **kwargs})
    _check(info, field)


@pytest.mark.parametrize("robot", ["two_link_paper", None, 3], ids=["string", "none", "int"])
@pytest.mark.hostile_api
def test_simulate_bad_robot(free, robot):
    with pytest.raises(ca.CyclicArmError) as info:
        simulate(robot, free[1], RunOptions(cycles=1))
    _check(info, "robot")


@pytest.mark.parametrize("ctrl", ["paper", None], ids=["string", "none"])
@pytest.mark.hostile_api
def test_simulate_bad_controller(free, ctrl):
    with pytest.raises(ca.CyclicArmError) as info:
        simulate(free[0], ctrl, RunOptions(cycles=1))
    _check(info, "controller")


@pytest.mark.parametrize("case, kwargs, field", HYBRID, ids=[c[0] for c in HYBRID])
@pytest.mark.hostile_api
def test_simulate_constrained_bad_argument(hybrid, case, kwargs, field):
    robot, ctrl = hybrid
    with pytest.raises(ca.CyclicArmError) as info:
        run_on_surface(robot, ctrl, **{"cycles": 1, **kwargs})
    _check(info, field)


@pytest.mark.hostile_api
def test_simulate_constrained_bad_robot_and_controller(hybrid, free):
    robot, ctrl = hybrid
    with pytest.raises(ca.CyclicArmError) as info:
        simulate("two_link_paper", ctrl, RunOptions(cycles=1))
    _check(info, "robot")
    with pytest.raises(ca.CyclicArmError, match="needs a constrained") as info:  # a surface for a free arm
        simulate(robot, free[1], RunOptions(cycles=1), plant=ca.PinocchioPlant(constraint=ctrl.constraint))
    _check(info, "plant")


@pytest.fixture(scope="module")
def result(free):
    return run_with(*free, cycles=1)


@pytest.mark.hostile_api
def test_save_onto_existing_file(result, tmp_path):
    afile = tmp_path / "afile"
    afile.write_text("keep me")
    with pytest.raises(ca.CyclicArmError) as info:
        result.save(afile)
    _check(info, "out_dir")
    assert afile.read_text() == "keep me"


@pytest.mark.parametrize("bad", [3, None, ""], ids=["int", "none", "empty"])
@pytest.mark.hostile_api
def test_save_bad_path(result, bad):
    with pytest.raises(ca.CyclicArmError) as info:
        result.save(bad)
    _check(info, "out_dir")


@pytest.mark.hostile_api
def test_divergence_bound_is_not_a_divergence(free):
    """A negative bound is refused, not taken as a run that diverges in cycle 1."""
    with pytest.raises(ca.ConfigError):
        run_with(*free, cycles=2, divergence_bound=-1)


def test_matrix_is_large_enough():
    assert len(FREE) + len(HYBRID) + 3 + 2 + 2 + 1 + 3 >= 60

"""The run contract: one RunOptions, one simulate for free and constrained controllers on every plant."""

from __future__ import annotations

import inspect
import json
from dataclasses import fields

import numpy as np
import pytest
from problems import PAPER_POINTS, UR5_POINTS

import cyclic_arm as ca
from cyclic_arm.scenario import build, parse_scenario
from cyclic_arm.scenario.fields import TABLES

WALL_POINTS = [[-0.983, 1.885], [-0.106, 1.231], [-0.558, 1.612]]
mujoco = pytest.importorskip("mujoco")


def test_simulate_takes_at_most_six_parameters():
    assert len(inspect.signature(ca.simulate).parameters) <= 6


def test_every_simulation_key_is_a_run_option_of_the_same_name():
    """[simulation] maps onto RunOptions key by key (ε comes from [controller])."""
    names = {f.name for f in fields(ca.RunOptions)}
    assert TABLES["simulation"] <= names
    sc = parse_scenario(open("examples/scenarios/ur5_cycle.toml").read())
    assert isinstance(sc.simulation, ca.RunOptions)  # the table is parsed into the run contract itself
    opts = build(sc).options
    for key in TABLES["simulation"]:
        want = getattr(sc.simulation, key)
        assert getattr(opts, key) == (tuple(want) if isinstance(want, list) else want), key


@pytest.mark.parametrize(("field", "value", "match"), [
    ("cycles", 0, "positive integer"), ("cycles", 2.5, "positive integer"), ("cycles", True, "positive integer"),
    ("eps", -1.0, "finite number > 0"), ("dt", "1e-3", "number"), ("record", 1, "true or false"),
    ("record_every", 0, "positive integer"), ("divergence_bound", 0.0, "> 0"), ("q0", "0.1", "finite numbers"),
    ("initial_offset", [[0.1, 0.1]], "finite numbers"), ("initial_force", [np.nan], "finite numbers"),
    ("max_memory", -5, "> 0"), ("guard", 3, "callable"), ("progress", "tick", "callable"),
    ("step", "", "non-empty"),
])
@pytest.mark.hostile_api
def test_run_options_are_validated_once_when_built(field, value, match):
    with pytest.raises(ca.ConfigError, match=match) as info:
        ca.RunOptions(**{field: value})
    assert field in info.value.field


@pytest.mark.hostile_api
def test_replace_checks_again_and_refuses_unknown_fields():
    opts = ca.RunOptions(cycles=3)
    assert opts.replace(cycles=5).cycles == 5 and opts.cycles == 3
    with pytest.raises(ca.ConfigError, match="no field 'cycle'"):
        opts.replace(cycle=5)
    with pytest.raises(ca.ConfigError):
        opts.replace(dt=-1.0)


def _free():
    return ca.CyclicController(ca.Cycle(PAPER_POINTS, [1.0, 1.0, 1.0]))


def _wall(robot):
    wall = ca.make_constraint(robot, "plane", "tip", normal=np.array([-1.0, 0.0, 0.0]), offset=-0.6)
    return ca.HybridCycleController(wall, WALL_POINTS, [5.0, 10.0, 5.0], [1.0, 1.0, 1.0])


@pytest.mark.parametrize("kind", ["free", "constrained"])
def test_one_call_runs_a_free_and_a_constrained_controller_on_mujoco(two_link, kind):
    ctrl = _free() if kind == "free" else _wall(two_link)
    res = ca.simulate(two_link, ctrl, ca.RunOptions(cycles=3), plant="mujoco")
    assert res.meta["plant"] == "mujoco" and res.cycles == 3 and not res.diverged
    assert res.blocks == (("position", "velocity", "acceleration") if kind == "free" else ("tangent", "force"))


@pytest.mark.parametrize("plant", ["pinocchio", "mujoco"])
def test_every_feature_on_every_plant(two_link, plant):
    """Recording, q0, the guard, the budget and the progress: the same on our plant and on MuJoCo."""
    calls, done = [], []

    def guard(controller, h, k, z, w):
        calls.append((h, k))
        return w

    opts = ca.RunOptions(cycles=2, q0=[0.8, -0.7], record=True, record_every=5, guard=guard,
                         progress=lambda d, total: done.append((d, total)))
    res = ca.simulate(two_link, _free(), opts, plant=plant)
    # a servo plans the next interval at the tick that ends one, so it also plans the one after the last
    assert calls[:6] == [(h, k) for h in range(2) for k in range(3)] and calls[6:] in ([], [(2, 0)])
    assert done == [(1, 2), (2, 2)]
    tr = res.trajectory
    assert tr is not None and tr.t.shape[0] > 1000 and np.all(np.diff(tr.t) > 0)
    np.testing.assert_allclose(np.diff(tr.t), 5e-3, rtol=1e-9)
    # the start is q0: the first recorded sample, 5 ms in, is still near it
    assert np.max(np.abs(tr.q[0] - [0.8, -0.7])) < 1e-2
    with pytest.raises(ca.ConfigError, match="memory"):
        ca.simulate(two_link, _free(), ca.RunOptions(cycles=10**7, record=True), plant=plant)


def test_the_same_summary_fields_on_both_plants(two_link, tmp_path):
    keys = {}
    for plant in ("pinocchio", "mujoco"):
        res = ca.simulate(two_link, _free(), ca.RunOptions(cycles=1), plant=plant)
        res.save(tmp_path / plant)
        keys[plant] = set(json.loads((tmp_path / plant / "summary.json").read_text()))
    common = {"plant", "step", "eps", "law", "basis", "dt", "inner_loop", "errors", "final", "limit_violation",
              "stop_reason", "diverged", "steps"}
    assert common <= keys["pinocchio"] and common <= keys["mujoco"]


@pytest.mark.hostile_api
def test_a_plant_refuses_what_it_cannot_run_in_one_line(two_link):
    """The per-tick plants run the high-gain loop only, and step themselves."""
    inner = ca.PDLoop([20.0, 2.0], [2.0, 0.8], dt=1e-3)
    for plant, opts, kwargs, match in [
        ("mujoco", ca.RunOptions(cycles=1), {"inner": inner}, "high-gain loop"),
        ("mujoco", ca.RunOptions(cycles=1, step="python"), {}, "steps itself"),
        (ca.MuJoCoPlant(contact=ca.PlaneContact("tip", (-1.0, 0.0, 0.0), -0.6)), ca.RunOptions(cycles=1), {},
         "needs a constrained"),
    ]:
        with pytest.raises(ca.ConfigError, match=match) as info:
            ca.simulate(two_link, _free(), opts, plant=plant, **kwargs)
        assert info.value.field == "plant" and "\n" not in str(info.value)
    with pytest.raises(ca.ConfigError, match="unknown plant 'bullet'; valid: pinocchio, pinocchio-ticks, mujoco, dr"):
        ca.simulate(two_link, _free(), plant="bullet")
    with pytest.raises(ca.ConfigError, match="starts pressing"):
        ca.simulate(two_link, _wall(two_link), ca.RunOptions(cycles=1, start_in_equilibrium=False), plant="mujoco")


def test_the_public_api_has_the_plant_half():
    for name in ("RunOptions", "PLANTS", "Servo", "HybridServo", "Watchdog", "Engine", "PlaneContact", "FramePlane",
                 "make_constraint", "project", "Payload", "PinocchioPlant", "MuJoCoPlant", "run_ticks"):
        assert name in ca.__all__ and hasattr(ca, name), name


def test_a_payload_is_the_plants_only(ur5):
    """0.5 kg on tool0: the plant's holding torque changes by the payload's gravity, the controller's model does not."""
    pay = ca.Payload("tool0", 0.5, (0.0, 0.0, 0.05))
    ctrl = ca.CyclicController(ca.Cycle(UR5_POINTS, [1.0, 1.0, 1.0]), law="internal-state")
    nominal = ca.simulate(ur5, ctrl, ca.RunOptions(cycles=2, initial_offset=np.full(6, 0.02)))
    ctrl = ca.CyclicController(ca.Cycle(UR5_POINTS, [1.0, 1.0, 1.0]), law="internal-state")
    loaded = ca.simulate(ur5, ctrl, ca.RunOptions(cycles=2, initial_offset=np.full(6, 0.02)),
                         plant=ca.PinocchioPlant(payload=pay))
    assert loaded.meta["plant_settings"] == {"payload": {"frame": "tool0", "mass": 0.5, "com": [0.0, 0.0, 0.05]}}
    assert loaded.robot == nominal.robot == "ur5"
    # the end torques hold the arm at rest at the points: they differ by the payload's gravity, −m J_p' g, with
    # J_p the Jacobian of the payload point by central differences of its position
    import pinocchio as pin

    q = loaded.states[-1, -1, :6]
    data, fid = ur5.model.createData(), ur5.model.getFrameId("tool0")

    def point(x):
        pin.framesForwardKinematics(ur5.model, data, x)
        return data.oMf[fid].act(np.array(pay.com))

    jac = np.column_stack([(point(q + 1e-6 * e) - point(q - 1e-6 * e)) / 2e-6 for e in np.eye(6)])
    diff = loaded.torques[-1, -1] - nominal.torques[-1, -1]
    assert np.max(np.abs(diff)) > 0.1  # N m: 0.5 kg at arm's length
    np.testing.assert_allclose(diff, -pay.mass * jac.T @ ur5.model.gravity.linear, atol=0.05)


@pytest.mark.hostile_cli
def test_a_scenario_payload_reaches_summary_json_and_bad_ones_are_refused(tmp_path):
    from cyclic_arm.cli.app import main

    text = open("examples/scenarios/ur5_cycle.toml").read()
    good = text + '\n[plant]\npayload = { frame = "tool0", mass = 0.5, com = [0.0, 0.0, 0.05] }\n'
    (tmp_path / "s.toml").write_text(good.replace("cycles = 40", "cycles = 2"))
    assert main(["run", str(tmp_path / "s.toml"), "--out", str(tmp_path / "out")]) in (0, 3)
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["plant_settings"]["payload"] == {"frame": "tool0", "mass": 0.5, "com": [0.0, 0.0, 0.05]}
    for payload, field in [('{ frame = "tool9", mass = 0.5 }', "plant.payload.frame"),
                           ('{ frame = "tool0", mass = -1.0 }', "plant.payload.mass"),
                           ('{ frame = "tool0", mass = 0.5, com = [0.0] }', "plant.payload.com"),
                           ('{ frame = "tool0" }', "plant.payload.mass"),
                           ('{ frame = "tool0", mass = 0.5, colour = 1 }', "plant.payload.colour"),
                           ('"tool0"', "plant.payload")]:
        (tmp_path / "b.toml").write_text(text + f"\n[plant]\npayload = {payload}\n")
        proc = __import__("subprocess").run(["cyclic-arm", "run", str(tmp_path / "b.toml")], capture_output=True,
                                            text=True, timeout=120)
        lines = proc.stderr.strip().splitlines()
        assert proc.returncode == 2 and len(lines) == 1 and lines[0].startswith(f"error: {field}"), proc.stderr


@pytest.mark.parametrize(("line", "field"), [
    ("q0 = [0.1]", "simulation.q0"), ("q0 = 0.1", "simulation.q0"), ("start_in_equilibrium = 1", "simulation.start"),
    ("divergence_growth = 0", "simulation.divergence_growth"), ("max_memory = -1", "simulation.max_memory"),
    ("initial_force = [5.0]", "simulation.initial_force"),
])
@pytest.mark.hostile_cli
def test_the_new_simulation_keys_are_checked(tmp_path, line, field):
    from problems import scenario_text

    from cyclic_arm.cli.app import main

    (tmp_path / "s.toml").write_text(scenario_text(cycles=1).replace("[simulation]\n", f"[simulation]\n{line}\n"))
    assert main(["run", str(tmp_path / "s.toml")]) == 2


def test_a_scenario_q0_starts_the_run_there(tmp_path):
    from problems import scenario_text

    text = scenario_text(cycles=1).replace("[simulation]\n", "[simulation]\nq0 = [0.7, -0.6]\nrecord = true\n")
    res = ca.scenario.run_scenario(parse_scenario(text))
    assert np.max(np.abs(res.trajectory.q[0] - [0.7, -0.6])) < 1e-2


@pytest.mark.hostile_api
def test_mujoco_refuses_a_surface_that_is_not_a_plane(two_link):
    sphere = ca.make_constraint(two_link, "sphere", "tip", center=np.zeros(3), radius=0.8)
    ctrl = ca.HybridCycleController(sphere, WALL_POINTS, [5.0, 10.0, 5.0], [1.0, 1.0, 1.0])
    with pytest.raises(ca.ConfigError, match="models a plane contact, not a FrameSphere") as info:
        ca.simulate(two_link, ctrl, ca.RunOptions(cycles=1), plant="mujoco")
    assert info.value.field == "plant"
    assert ca.simulate(two_link, ctrl, ca.RunOptions(cycles=1)).cycles == 1  # our plant runs it

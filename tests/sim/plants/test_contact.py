"""Law (10) on MuJoCo's contact: the scene, the force sensor, the hybrid servo and its refusals."""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest
from problems import ROOT, partition

from cyclic_arm import MuJoCoPlant, RunOptions, simulate
from cyclic_arm.cli.app import main
from cyclic_arm.disturbance import PeriodicTorque
from cyclic_arm.errors import ConfigError
from cyclic_arm.inner.hybrid import HybridHighGainLoop
from cyclic_arm.sim.plants import MuJoCoEngine
from cyclic_arm.sim.plants.contact import PlaneContact
from cyclic_arm.sim.servo import Watchdog
from cyclic_arm.sim.servo_hybrid import HybridServo

pytest.importorskip("mujoco")

WALL = ROOT / "examples" / "scenarios" / "wall_two_link.toml"


def _contact(true, **kw) -> PlaneContact:
    return PlaneContact("tip", tuple(true.normal), true.offset, **kw)


def test_the_sphere_touches_the_plane_exactly_on_the_surface(wall_scene):
    robot, ctrl, true = wall_scene
    plant = MuJoCoEngine(robot, damping=np.zeros(2), dt=1e-3, contact=_contact(true, radius=0.02))
    mj = plant.mj
    n = np.asarray(true.normal)
    sphere, plane = plant._tip_geom, plant._plane_geom
    for q in ctrl.joint_points:  # on v = 0 (Pinocchio's kinematics)
        assert abs(true.value(q)[0]) < 1e-12
        plant.reset(q, np.zeros(2))
        mj.mj_forward(plant.model, plant.data)
        centre = plant.data.geom_xpos[sphere]
        np.testing.assert_allclose(centre, robot.frame_position(q, "tip"), atol=1e-9)  # on the frame
        np.testing.assert_allclose(plant.data.geom_xmat[plane].reshape(3, 3)[:, 2], n, atol=1e-12)  # faces the arm
        gap = n @ centre - n @ plant.data.geom_xpos[plane] - 0.02  # sphere surface to plane
        assert abs(gap) < 1e-9
    off = ctrl.joint_points[0] + np.array([0.05, 0.0])  # lifted off the wall: no contact
    plant.reset(off, np.zeros(2))
    mj.mj_forward(plant.model, plant.data)
    assert true.value(off)[0] > 1e-3 and plant.data.ncon == 0
    assert plant.force()[0] == 0.0


@pytest.mark.parametrize(("push", "friction"), [(3.0, 0.0), (8.0, 0.0), (5.0, 0.5)])
def test_the_force_sensor_reads_a_static_push(wall_scene, push, friction):
    """Pressing with J'F under the holding torque: at rest the contact pushes back with F (χ > 0)."""
    robot, ctrl, true = wall_scene
    plant = MuJoCoEngine(robot, damping=np.full(2, 5.0), dt=1e-3, contact=_contact(true, friction=friction))
    q = ctrl.joint_points[1]
    plant.reset(q, np.zeros(2))
    hold = plant.holding_torque(q) - true.jacobian(q).T @ np.array([push])
    for _ in range(3000):
        plant.step(hold, 1e-3)
    np.testing.assert_allclose(plant.force(), [push], rtol=2e-3)
    assert np.abs(plant.v).max() < 1e-4


@pytest.mark.hostile_api
def test_bad_contact_settings_raise_our_error(wall_scene):
    _, _, true = wall_scene
    for kw, field in (({"solref": (0.02,)}, "plant.solref"), ({"solref": (0.02, -1.0)}, "plant.solref"),
                      ({"solimp": (0.9, 1.5, 0.001, 0.5, 2.0)}, "plant.solimp"), ({"friction": -1.0}, "plant.friction"),
                      ({"friction": "x"}, "plant.friction"), ({"radius": 0.0}, "plant.contact_radius")):
        with pytest.raises(ConfigError) as err:
            _contact(true, **kw)
        assert err.value.field == field


def test_the_contact_settings_reach_mujoco(wall_scene):
    robot, _, true = wall_scene
    c = _contact(true, friction=0.7, cone="elliptic", impratio=4.0, solreffriction=(-1e-9, -0.01))
    plant = MuJoCoEngine(robot, damping=np.zeros(2), dt=1e-3, contact=c)
    m = plant.model
    assert m.npair == 1 and m.pair_dim[0] == 3 and m.opt.cone == plant.mj.mjtCone.mjCONE_ELLIPTIC
    np.testing.assert_array_equal(m.pair_friction[0], [0.7, 0.7, 0.005, 0.0001, 0.0001])
    np.testing.assert_array_equal(m.pair_solreffriction[0], [-1e-9, -0.01])
    assert m.opt.impratio == 4.0 and np.all(m.geom_contype == 0)  # the pair alone makes the contact
    frictionless = MuJoCoEngine(robot, damping=np.zeros(2), dt=1e-3, contact=_contact(true, friction=0.0))
    assert frictionless.model.pair_dim[0] == 1 and frictionless.model.opt.cone == plant.mj.mjtCone.mjCONE_PYRAMIDAL


def _coulomb_force(robot, true, q, v, tau, mu) -> float:
    """χ [N] a rigid wall with Coulomb sliding friction μχ would give at (q, q̇) under the torque τ.

    The wall pushes χ n + μχ t on the tip (t opposes the sliding); χ makes the tip's acceleration
    along n zero: n'(J B⁻¹ (τ − c + J'(n + μ t) χ) + J̇ q̇) = 0, with Pinocchio's model.
    """
    model, data = robot.model, robot.model.createData()
    frame = model.getFrameId("tip")
    n = np.asarray(true.normal)
    pin.forwardKinematics(model, data, q, v, np.zeros(2))
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    jac = pin.getFrameJacobian(model, data, frame, pin.LOCAL_WORLD_ALIGNED)[:3]
    drift = pin.getFrameClassicalAcceleration(model, data, frame, pin.LOCAL_WORLD_ALIGNED).linear
    slide = jac @ v - (n @ jac @ v) * n
    t = -slide / np.linalg.norm(slide)
    b = robot.mass_matrix(q)
    free = n @ (jac @ np.linalg.solve(b, tau - robot.nonlinear_effects(q, v)) + drift)
    return float(-free / (n @ jac @ np.linalg.solve(b, jac.T @ (n + mu * t))))


def _slide(wall_scene, mu: float, **contact) -> tuple[float, float, float, float]:
    """The tip pushed on the wall with 5 N and slid down by a low-gain joint-velocity loop for 0.6 s.

    Returns, over the last 0.4 s: the share of ticks without contact, the mean |friction| / normal
    force, and the mean normal force of the ticks in contact against the Coulomb contact's [N].
    """
    robot, ctrl, true = wall_scene
    plant = MuJoCoEngine(robot, damping=np.zeros(2), dt=1e-3, contact=_contact(true, friction=mu, **contact))
    q0 = ctrl.joint_points[-1]
    plant.reset(q0, np.zeros(2))
    push = np.array([5.0])
    for _ in range(500):
        plant.step(plant.holding_torque(q0) - true.jacobian(q0).T @ push, 1e-3)
    normal, tangent, coulomb, f6 = [], [], [], np.zeros(6)
    for i in range(600):
        q, v = plant.q, plant.v
        jac = true.jacobian(q)
        tau = plant.holding_torque(q) - jac.T @ push + partition(ctrl, jac) @ (5.0 * (np.array([-0.3]) - v[[0]]))
        if i >= 200:
            coulomb.append(_coulomb_force(robot, true, q, v, tau, mu))
        plant.step(tau, 1e-3)
        if i >= 200:
            normal.append(plant.force()[0])
            ft = 0.0
            for c in range(plant.data.ncon):
                plant.mj.mj_contactForce(plant.model, plant.data, c, f6)
                ft += float(np.hypot(f6[1], f6[2]))
            tangent.append(ft)
    normal, coulomb = np.array(normal), np.array(coulomb)
    touching = normal > 0
    return (float(np.mean(~touching)), float(np.sum(tangent) / np.sum(normal)), float(normal[touching].mean()),
            float(coulomb[touching].mean()))


def test_a_sliding_tip_leaves_the_wall_under_mujocos_default_friction_reference(wall_scene):
    """A measured cause of the friction runs' divergence: an engine property, not the law's.

    Sliding at about 7.5 cm/s with μ = 0.5, MuJoCo's convex soft contact pushes harder than a
    rigid wall with Coulomb friction would (the push and the tip's state the same, the Coulomb
    force from Pinocchio's model), and the tip leaves the wall on about a third of the ticks;
    without friction it stays on, and the two forces agree. An elliptic cone with a weakly
    damped friction reference keeps it on under this plain loop, with |friction| = μχ.
    """
    off, ratio, pushed, coulomb = _slide(wall_scene, 0.5)
    assert off > 0.2 and ratio == pytest.approx(0.5, abs=0.01)
    assert 3.0 < coulomb < 4.0 and pushed > coulomb + 1.5  # [N]: about 5.5 against 3.5
    off, _, pushed, coulomb = _slide(wall_scene, 0.0)
    assert off == 0.0 and pushed == pytest.approx(coulomb, rel=1e-4)  # the two models agree without friction
    off, ratio, _, _ = _slide(wall_scene, 0.5, cone="elliptic", solreffriction=(-1e-9, -0.01))
    assert off < 0.02 and ratio == pytest.approx(0.5, abs=0.06)


def test_the_servo_returns_law_10_and_the_plants_damping_share(wall_scene):
    """f (damping in the plant) − f (the servo's own) = (1/ε) q̇; f (own) is law (10) built independently."""
    robot, ctrl, true = wall_scene
    eps, dt = 1e-3, 1e-3
    q = ctrl.joint_points[-1]
    hold = np.array(pin.computeGeneralizedGravity(robot.model, robot.model.createData(), q)) \
        - true.jacobian(q).T @ ctrl.forces[-1]
    out = {}
    for plant_damps in (True, False):
        inner = HybridHighGainLoop(eps, ctrl.chart.independent, 2, 1)
        servo = HybridServo(ctrl, inner, dt=dt, force_law="paper", damping_in_plant=plant_damps)
        servo.start(q, np.zeros(2), hold, force=ctrl.forces[-1])
        u_zeta, u_chi = servo._uz[1000][1], servo._uc[1000][1]  # the grid value at t + dt = dt
        qdot, chi = np.array([0.3, -0.2]), np.array([4.0])
        out[plant_damps] = servo.torque(0.0, q, qdot, force=chi).copy()
    jac = true.jacobian(q)
    ind = ctrl.chart.independent
    s = partition(ctrl, jac)
    law = -(1.0 / eps) * (s @ (qdot[ind] - u_zeta) + jac.T @ (chi - u_chi))
    np.testing.assert_allclose(out[False], law, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(out[True] - out[False], qdot / eps, rtol=1e-12)
    assert abs((jac @ s)[0, 0]) < 1e-14


@pytest.mark.hostile_api
def test_the_force_law_refusals(wall_scene):
    robot, ctrl, _ = wall_scene
    inner = HybridHighGainLoop(1e-3, ctrl.chart.independent, 2, 1)
    cases = [
        ({"force_law": "stiff"}, "plant.force_law"),
        ({"force_law": "compliant", "inertia": robot.mass_matrix, "force_gain": 1.0}, "plant.force_gain"),
        ({"force_law": "compliant", "inertia": robot.mass_matrix, "force_gain": -0.1}, "plant.force_gain"),
        ({"force_law": "compliant", "inertia": robot.mass_matrix, "force_gain": True}, "plant.force_gain"),
        ({"force_law": "compliant"}, "inertia"),
        ({"force_law": "compliant", "inertia": robot.mass_matrix, "damping_in_plant": True}, "damping_in_plant"),
        ({"force_law": "paper", "force_gain": 0.5}, "plant.force_gain"),
        ({"force_law": "paper", "inertia": robot.mass_matrix}, "inertia"),
    ]
    for kwargs, field in cases:
        with pytest.raises(ConfigError) as err:
            HybridServo(ctrl, inner, dt=1e-3, **kwargs)
        assert err.value.field == field, kwargs


@pytest.mark.parametrize("solref", [(0.005, 1.0), (0.02, 1.0)])
def test_the_compliant_law_converges_on_a_frictionless_contact(wall_scene, solref):
    """The wall cycle on MuJoCo's soft contact, the force read one tick late: measured errors fall to rounding."""
    robot, ctrl, true = wall_scene
    disturbance = PeriodicTorque.build(2, amplitude=[0.5, 0.3], offset=[0.0, 0.2])
    res = simulate(robot, ctrl, RunOptions(cycles=20, eps=1e-3, dt=1e-3),
                   plant=MuJoCoPlant(contact=_contact(true, friction=0.0, solref=solref)), disturbance=disturbance)
    assert not res.diverged and res.meta["force_law"] == "compliant"
    tangent, force = res.errors["tangent"].max(axis=1), res.errors["force"].max(axis=1)
    assert tangent[0] > 1e-2 and force[0] > 0.1  # the first plan, from rest at the last point, misses
    assert tangent[-1] < 1e-5 and force[-1] < 1e-4  # [rad], [N]; the issue's target is 1e-4 rad and 0.05 N


def test_after_a_fault_the_compliant_servo_brakes_the_arm_to_rest(wall_scene):
    """The held torque plus the law's brake: the undamped plant slows to a creep instead of running away."""
    robot, ctrl, true = wall_scene
    eps, dt = 1e-3, 1e-3
    plant = MuJoCoEngine(robot, damping=np.zeros(2), dt=dt, contact=_contact(true, friction=0.0))
    q0 = ctrl.joint_points[-1]
    hold = plant.holding_torque(q0) - true.jacobian(q0).T @ ctrl.forces[-1]
    plant.reset(q0, np.zeros(2))
    servo = HybridServo(ctrl, HybridHighGainLoop(eps, ctrl.chart.independent, 2, 1), dt=dt, inertia=robot.mass_matrix,
                        watchdog=Watchdog(position_limits=(q0 - 0.02, q0 + 0.02)))  # the first interval leaves them
    servo.start(plant.q, plant.v, hold, force=plant.force())
    t, speed = 0.0, []
    for _ in range(2000):
        plant.step(servo.torque(t, plant.q, plant.v, force=plant.force()), dt)
        t += dt
        speed.append(np.abs(plant.v).max())
    assert servo.fault is not None and servo.fault.startswith("outside the position limits")
    tripped = next(e.t for e in servo.log.events if e.kind == "fault")
    assert tripped < 1.0 and max(speed[:int(tripped / dt)]) > 0.05  # it was moving when it tripped
    assert max(speed[-200:]) < 1e-2  # [rad/s] 1 s after the trip: the held torque's excess over (1/ε) q̇


@pytest.mark.parametrize(("q", "chi"), [([0.3, -0.3], 5.0), (None, float("nan"))])
@pytest.mark.hostile_api
def test_a_singular_chart_or_a_bad_reading_trips_the_watchdog_without_warnings(wall_scene, q, chi):
    """J̃_D = 0 (link 2 along the wall's normal: q₀ + q₁ = 0) or a NaN force: the servo holds, and says why."""
    import warnings

    robot, ctrl, true = wall_scene
    q0 = ctrl.joint_points[-1]
    hold = robot.nonlinear_effects(q0, np.zeros(2)) - true.jacobian(q0).T @ ctrl.forces[-1]
    inner = HybridHighGainLoop(1e-3, ctrl.chart.independent, 2, 1)
    servo = HybridServo(ctrl, inner, dt=1e-3, inertia=robot.mass_matrix)
    servo.start(q0, np.zeros(2), hold, force=ctrl.forces[-1])
    first = servo.torque(0.0, q0, np.zeros(2), force=ctrl.forces[-1]).copy()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        tau = servo.torque(1e-3, q0 if q is None else np.array(q), np.zeros(2), force=[chi])
    assert servo.fault.startswith("non-finite torque") and np.all(np.isfinite(tau))
    np.testing.assert_allclose(tau, first)  # the last torque, and no brake at rest


def test_the_paper_law_is_chosen_from_the_scenario(tmp_path):
    scenario = ROOT / "examples" / "scenarios" / "wall_two_link_mujoco.toml"
    (tmp_path / "s.toml").write_text(scenario.read_text().replace('force_law = "compliant"', 'force_law = "paper"'))
    code = main(["run", str(tmp_path / "s.toml"), "--cycles", "1", "--out", str(tmp_path / "out")])
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert code == 3 and summary["force_law"] == "paper" and summary["contact"]["plant_damps"]
    assert "force_gain" not in summary


@pytest.mark.hostile_api
def test_the_servo_needs_the_force(wall_scene):
    ctrl = wall_scene[1]
    servo = HybridServo(ctrl, HybridHighGainLoop(1e-3, ctrl.chart.independent, 2, 1), dt=1e-3, force_law="paper")
    with pytest.raises(ConfigError) as err:
        servo.start(ctrl.joint_points[-1], np.zeros(2), np.zeros(2))
    assert err.value.field == "force"
    with pytest.raises(ConfigError):
        HybridServo(ctrl, object(), dt=1e-3)


def _readings(monkeypatch) -> list[float]:
    """Every force reading of MuJoCo plants from now on, in order [N]."""
    readings: list[float] = []
    original = MuJoCoEngine.force

    def recorded(self):
        chi = original(self)
        readings.append(float(chi[0]))
        return chi

    monkeypatch.setattr(MuJoCoEngine, "force", recorded)
    return readings


def test_the_arm_settles_at_the_starting_force_under_a_disturbance(wall_scene, monkeypatch):
    robot, ctrl, true = wall_scene
    readings = _readings(monkeypatch)
    disturbance = PeriodicTorque.build(2, amplitude=[0.5, 0.3], offset=[0.0, 0.2])
    simulate(robot, ctrl, RunOptions(cycles=1, eps=1e-3, dt=1e-3),
             plant=MuJoCoPlant(contact=_contact(true, friction=0.0)), disturbance=disturbance)
    assert readings[0] == pytest.approx(ctrl.forces[-1][0], rel=1e-3)  # read once, at the end of the settle


@pytest.mark.hostile_api
def test_a_contact_on_another_frame_is_refused(wall_scene):
    robot, ctrl, true = wall_scene
    other = PlaneContact("link2", tuple(true.normal), true.offset)
    with pytest.raises(ConfigError, match="the contact is on frame 'link2', the controller's surface on 'tip'") as err:
        simulate(robot, ctrl, RunOptions(cycles=1), plant=MuJoCoPlant(contact=other))
    assert err.value.field == "plant"


@pytest.mark.parametrize("eps", [1e-3, 1e-2])
def test_one_tick_late_force_feedback_grows_by_about_1_over_eps_per_tick(wall_scene, eps, monkeypatch):
    """The measured cause of the divergence on MuJoCo's default contact (docs/generated/mujoco_contact.md).

    Law (10) feeds the force back with the gain 1/ε and the contact answers an applied force
    within the step, so a force error e read one tick late comes back as about e/ε.
    """
    robot, ctrl, true = wall_scene
    readings = _readings(monkeypatch)
    res = simulate(robot, ctrl, RunOptions(cycles=2, eps=eps, dt=1e-3),
                   plant=MuJoCoPlant(contact=_contact(true, friction=0.0), force_law="paper"))
    assert res.diverged and res.errors["tangent"].shape[0] == 0
    chi = np.array(readings[:20])
    errors = np.abs(chi - ctrl.forces[-1][0])
    last = int(np.nonzero(chi > 0)[0].max())  # after it the arm has left the unilateral contact
    assert 2 <= last < 19 and np.all(chi[last + 1:] == 0.0)
    growth = errors[last] / errors[last - 1]
    assert 0.5 / eps < growth < 1.5 / eps


def test_a_scenario_on_the_mujoco_contact_records_its_settings(tmp_path):
    text = WALL.read_text().replace("[simulation]", '[plant]\nengine = "mujoco"\nsolref = [0.05, 1.0]\n'
                                                    'friction = 0.5\n\n[simulation]')
    (tmp_path / "s.toml").write_text(text)
    code = main(["run", str(tmp_path / "s.toml"), "--cycles", "1", "--out", str(tmp_path / "out")])
    assert code in (0, 3)  # it diverges (the table says why); the result is still written
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["plant"] == "mujoco"
    assert json.dumps(summary).count("0.05") >= 1 and '"friction": 0.5' in json.dumps(summary)
    assert '"force_law": "compliant"' in json.dumps(summary) and '"force_gain": 0.0' in json.dumps(summary)


@pytest.mark.parametrize(("extra", "line"), [
    ('[plant]\nsolref = [0.02, 1.0]\n', "error: plant: [plant] solref set(s) a MuJoCo contact or its servo's law; "
                                       'the pinocchio plant\'s surface is rigid (set [plant] engine = "mujoco")'),
    ('[plant]\nengine = "mujoco"\nsolimp = [0.9, 0.95]\n', "error: plant.solimp: must be 5 finite numbers, got "
                                                          "(0.9, 0.95)"),
    ('[plant]\nengine = "mujoco"\ncone = "round"\n', "error: plant.cone: must be one of pyramidal, elliptic, got "
                                                   "'round'"),
    ('[plant]\nengine = "mujoco"\nimpratio = 0\n', "error: plant.impratio: must be a number in (0, 1e6], got 0"),
    ('[plant]\nengine = "mujoco"\nsolreffriction = [0.02]\n', "error: plant.solreffriction: must be 2 finite "
                                                             "numbers, got (0.02,)"),
    ('[plant]\nengine = "mujoco"\nsolreffriction = [0.02, -1.0]\n', "error: plant.solreffriction: must be (time "
                                                                   "constant > 0 s, damping ratio > 0) or "
                                                                   "(−stiffness, −damping), got [0.02, -1.0]"),
    ('[plant]\nengine = "mujoco"\nsolreffriction = [[0], [0]]\n', "error: plant.solreffriction: must be 2 numbers, "
                                                                "got ([0], [0])"),
    ('[plant]\nengine = "mujoco"\nforce_law = "stiff"\n', "error: plant.force_law: unknown force law 'stiff'; "
                                                           "valid: paper, compliant"),
    ('[plant]\nengine = "mujoco"\nforce_gain = 1.5\n', "error: plant.force_gain: must be a number in [0, 1), got "
                                                      "1.5 (from 1 on, a force error read one tick late grows)"),
    ('[plant]\nengine = "mujoco"\nforce_law = "paper"\nforce_gain = 0.5\n', "error: plant.force_gain: the "
                                                                          "paper's law (10) has no force gain (its "
                                                                          "gain on χ is 1/ε)"),
    ('[plant]\nengine = "mujoco"\nfriction = "lots"\n', "error: plant.friction: must be a number in [0, 10], got "
                                                        "'lots'"),
])
@pytest.mark.hostile_cli
def test_bad_contact_settings_exit_2_with_one_line(tmp_path, capsys, extra, line):
    (tmp_path / "s.toml").write_text(WALL.read_text() + "\n" + extra)
    assert main(["run", str(tmp_path / "s.toml"), "--cycles", "1"]) == 2
    assert capsys.readouterr().err.strip().splitlines() == [line]


@pytest.mark.slow
def test_the_wall_example_loop_and_the_cli_give_the_same_errors(tmp_path):
    """examples/mujoco_wall_servo.py (a plain loop over mj_step) against the bundled MuJoCo wall scenario."""
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, str(ROOT / "examples" / "mujoco_wall_servo.py"), "--cycles", "4"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    lines = proc.stdout.strip().splitlines()
    assert lines[-1].startswith("final tangent error ")
    example = np.array([[float(line.split(f"{what} error ")[1].split()[0]) for what in ("tangent", "force")]
                        for line in lines[:-1]])
    scenario = ROOT / "examples" / "scenarios" / "wall_two_link_mujoco.toml"
    assert main(["run", str(scenario), "--cycles", "4", "--out", str(tmp_path)]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    cli = np.c_[np.array(summary["errors"]["tangent"]).max(axis=1), np.array(summary["errors"]["force"]).max(axis=1)]
    np.testing.assert_allclose(example, cli, rtol=1e-3, atol=1e-12)  # the example prints 4 digits
    assert example[-1, 0] < example[0, 0] / 2 and summary["plant"] == "mujoco"

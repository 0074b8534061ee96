"""Drake's point contact for a constrained arm: the scene, the force reading, the hybrid cycle and its refusals."""

from __future__ import annotations

import builtins

import numpy as np
import pytest
from problems import ROOT

from cyclic_arm.cli.app import main
from cyclic_arm.sim.plants import DrakeEngine, PlaneContact

pytest.importorskip("pydrake")

DRAKE_WALL = ROOT / "examples" / "scenarios" / "wall_two_link_drake.toml"
MUJOCO_WALL = ROOT / "examples" / "scenarios" / "wall_two_link_mujoco.toml"


def _contact(true, **kw) -> PlaneContact:
    return PlaneContact("tip", tuple(true.normal), true.offset, **kw)


def _with_plant(text: str, plant: str) -> str:
    """The scenario ``text`` with its [plant] table replaced by ``plant`` (the table's body)."""
    head, tail = text.split("\n[plant]\n")
    return head + "\n[plant]\n" + plant + "\n[simulation]" + tail.split("\n[simulation]")[1]


def test_the_sphere_touches_the_half_space_exactly_on_the_surface(wall_scene):
    """On v(q) = 0 the pair touches (Drake's signed distance 0); lifted 1 mm off, the distance is 1 mm."""
    robot, ctrl, true = wall_scene
    engine = DrakeEngine(robot, damping=np.zeros(2), dt=1e-3, contact=_contact(true, radius=0.02))
    query = engine.plant.get_geometry_query_input_port().Eval(engine.context)
    for q in ctrl.joint_points:
        engine.reset(q, np.zeros(2))
        query = engine.plant.get_geometry_query_input_port().Eval(engine.context)
        (pair,) = query.ComputeSignedDistancePairwiseClosestPoints(0.1)
        assert abs(pair.distance) < 1e-9
    # off the wall along the normal, by moving the tip 1 mm in x (Pinocchio's kinematics, one Newton step)
    q = ctrl.joint_points[1]
    jac = true.jacobian(q)
    lifted = q + np.linalg.pinv(jac) @ np.array([1e-3])
    engine.reset(lifted, np.zeros(2))
    query = engine.plant.get_geometry_query_input_port().Eval(engine.context)
    (pair,) = query.ComputeSignedDistancePairwiseClosestPoints(0.1)
    np.testing.assert_allclose(pair.distance, true.value(lifted)[0], atol=1e-9)
    assert pair.distance > 9e-4


@pytest.mark.parametrize("approximation", ["sap", "similar", "lagged"])
@pytest.mark.parametrize(("push", "friction"), [(5.0, 0.0), (10.0, 0.0), (5.0, 0.5)])
def test_the_force_read_at_rest_balances_the_holding_torque(wall_scene, approximation, push, friction):
    """Pressing with J'F under Pinocchio's g(q): at rest the reading χ solves J_p(q)'(n χ + f_t) = g(q) − τ.

    The reference is Pinocchio's gravity and frame Jacobian at the rest state Drake reached, not Drake's
    own model; without friction the tangential part f_t must vanish as well.
    """
    robot, ctrl, true = wall_scene
    engine = DrakeEngine(
        robot, damping=np.full(2, 1e3), dt=1e-3, contact=_contact(true, friction=friction, approximation=approximation)
    )
    q0 = ctrl.joint_points[1]
    engine.reset(q0, np.zeros(2))
    tau = robot.gravity_torque(q0) - true.jacobian(q0).T @ np.array([push])
    for _ in range(1500):
        q, v = engine.q.copy(), engine.v.copy()
        engine.step(tau, 1e-3)
    assert np.max(np.abs(engine.v)) < 1e-3  # nearly at rest: the tip creeps along the wall
    # the last step, semi-implicit from (q, v): B(q)(v' − v)/dt + c(q, v) + D v' = τ + J_c(q)'f, with f the
    # surface's force over the step at the contact point c, midway in the overlap: r − δ/2 from the frame
    # towards the wall, δ = −v(q) the penetration
    balance = robot.mass_matrix(q) @ (engine.v - v) / 1e-3 + robot.nonlinear_effects(q, v) + 1e3 * engine.v - tau
    n = np.asarray(true.normal)
    arm = -(engine.contact.radius + 0.5 * true.value(q)[0]) * n  # from the frame to c
    jac = robot.frame_jacobian(q, "tip")
    skew = np.array([[0.0, -arm[2], arm[1]], [arm[2], 0.0, -arm[0]], [-arm[1], arm[0], 0.0]])
    jc = jac[:3] - skew @ jac[3:]  # ṗ_c = ṗ + ω × arm
    f = np.linalg.lstsq(jc.T, balance, rcond=None)[0]
    chi = float(engine.force()[0])
    # measured: 2.2e-6 relative without friction; with it the contact point's place in the overlap (which
    # sets the tangential force's lever arm) is Drake's, taken here midway: 9.6e-5
    np.testing.assert_allclose(chi, n @ f, rtol=0, atol=(1e-5 if friction == 0.0 else 3e-4) * push)
    if friction == 0.0:  # without friction the wall carries the whole push, and only along n
        np.testing.assert_allclose(chi, push, rtol=0.02)  # the penetration F/k moves q a little
        assert np.linalg.norm(f - n * (n @ f)) < 1e-5 * push
    # at rest the point contact is k δ: the tip sits inside the wall by χ/k (δ from Pinocchio's kinematics);
    # SAP's compliance differs from it by 2.7 % here, the others by 0.2 % (measured)
    np.testing.assert_allclose(-true.value(q)[0], chi / engine.contact.contact_stiffness, rtol=0.05)


@pytest.mark.slow
def test_the_frictionless_wall_converges_on_drake(tmp_path):
    """40 cycles of the wall scenario on Drake's lagged point contact.

    Measured on this machine: 8.8e-12 rad and 6.1e-11 N, the tip never off the wall; asserted
    against 1e-9 rad and 1e-8 N (the last digits depend on the CPU, amplified by the 1/ε loop).
    """
    assert main(["run", str(DRAKE_WALL), "--out", str(tmp_path)]) == 0
    import json

    summary = json.loads((tmp_path / "summary.json").read_text())
    tan = np.array(summary["errors"]["tangent"]).max(axis=1)
    force = np.array(summary["errors"]["force"]).max(axis=1)
    assert summary["plant"] == "drake" and len(tan) == 40
    assert tan[0] > 1e-2 and force[0] > 0.1  # it started off the cycle
    assert tan[-1] < 1e-9 and force[-1] < 1e-8


def test_a_scenario_on_drake_records_its_contact_settings(tmp_path):
    import json

    text = _with_plant(
        DRAKE_WALL.read_text(),
        'engine = "drake"\nfriction = 0.25\napproximation = "similar"\n'
        "contact_stiffness = 4e4\ncontact_dissipation = 5.0\n",
    )
    (tmp_path / "s.toml").write_text(text)
    assert main(["run", str(tmp_path / "s.toml"), "--cycles", "1", "--out", str(tmp_path / "out")]) in (0, 3)
    meta = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert meta["contact"]["approximation"] == "similar" and meta["contact"]["friction"] == 0.25
    assert meta["contact"]["stiffness_N_per_m"] == 4e4 and meta["contact"]["dissipation_s_per_m"] == 5.0


@pytest.mark.parametrize(
    ("plant", "line"),
    [
        (
            'engine = "drake"\napproximation = "fast"\n',
            "error: plant.approximation: must be one of tamsi, sap, similar, lagged (Drake's discrete contact "
            "approximations), got 'fast'",
        ),
        (
            'engine = "drake"\ncontact_stiffness = -1.0\n',
            "error: plant.contact_stiffness: must be a number > 0 N/m (at most 1e12), got -1.0",
        ),
        (
            'engine = "drake"\nsolref = [0.02, 1.0]\n',
            "error: plant: [plant] solref is not a setting of the drake plant's contact "
            '(set [plant] engine = "mujoco")',
        ),
        (
            'engine = "mujoco"\napproximation = "lagged"\n',
            "error: plant: [plant] approximation is not a setting of the mujoco plant's contact (set [plant] engine = "
            '"drake")',
        ),
        (
            'engine = "drake"\nstiction_tolerance = 0.0\n',
            "error: plant.stiction_tolerance: must be a number > 0 m/s (at most 1e12), got 0.0",
        ),
        (
            'engine = "mujoco"\nstiction_tolerance = 0.01\n',
            "error: plant: [plant] stiction_tolerance is not a setting of the mujoco plant's contact (set [plant] "
            'engine = "drake")',
        ),
        (
            'engine = "drake"\napproximation = "tamsi"\n',
            "error: plant: Drake's TAMSI takes the joint damping D = 1/eps explicitly: dt max eig(B^-1 D) = 6.42 "
            '> 2 at the cycle\'s points, unstable; approximation = "lagged" (or "similar", "sap") takes it implicitly',
        ),
    ],
)
@pytest.mark.hostile_cli
def test_bad_drake_contact_settings_exit_2_with_one_line(tmp_path, capsys, plant, line):
    (tmp_path / "s.toml").write_text(_with_plant(DRAKE_WALL.read_text(), plant))
    assert main(["run", str(tmp_path / "s.toml"), "--cycles", "1", "--out", str(tmp_path / "out")]) == 2
    assert capsys.readouterr().err.strip().splitlines() == [line]


@pytest.mark.parametrize("approximation", ["lagged", "tamsi"])
def test_the_stiction_tolerance_is_the_slip_speed_of_a_held_tip(wall_scene, approximation):
    """Held on the wall under a push along it within the cone, the tip creeps at a speed proportional to v_s.

    Drake's regularised friction reaches μχ at the slip speed v_s; a push f < μχ along the wall is
    held at a slip speed of about v_s f / √((μχ)² − f²). Measured: the v_s this implies is 0.96–0.99
    of the set value on "lagged" and 0.50 on TAMSI, at 1e-4 and 1e-3 m/s; ten times v_s creeps 9.6
    and 9.8 times faster.
    """
    robot, ctrl, true = wall_scene
    q0 = ctrl.joint_points[1]
    n = np.asarray(true.normal)
    tau = (
        robot.gravity_torque(q0)
        - true.jacobian(q0).T @ np.array([10.0])
        - robot.frame_jacobian(q0, "tip")[:3].T @ np.array([0.0, 2.0, 0.0])
    )
    creep = []
    for vs in (1e-4, 1e-3):
        contact = _contact(
            true, friction=0.5, approximation=approximation, contact_stiffness=1e5, stiction_tolerance=vs
        )
        engine = DrakeEngine(robot, damping=np.full(2, 10.0), dt=1e-3, contact=contact)
        engine.reset(q0, np.zeros(2))
        for _ in range(1500):
            engine.step(tau, 1e-3)
        pdot = robot.frame_jacobian(engine.q, "tip")[:3] @ engine.v
        creep.append(float(np.linalg.norm(pdot - n * (n @ pdot))))
    assert 8.0 < creep[1] / creep[0] < 12.0, creep


def test_tamsis_explicit_damping_bound_is_the_measured_one(wall_scene):
    """TAMSI holds the arm at D = 300 (bound 1.5–1.9 < 2) and diverges at D = 500 (2.5–3.2): explicit damping."""
    robot, ctrl, true = wall_scene
    for damping, stable in ((300.0, True), (500.0, False)):
        engine = DrakeEngine(
            robot, damping=np.full(2, damping), dt=1e-3, contact=_contact(true, friction=0.0, approximation="tamsi")
        )
        q = ctrl.joint_points[1]
        bound = (
            1e-3
            * damping
            * max(np.linalg.eigvals(np.linalg.inv(robot.mass_matrix(p))).real.max() for p in ctrl.joint_points)
        )
        assert (bound < 2.0) == stable
        engine.reset(q, np.zeros(2))
        tau = robot.gravity_torque(q) - true.jacobian(q).T @ np.array([5.0])
        for _ in range(60):
            engine.step(tau, 1e-3)
        moved = np.max(np.abs(engine.q - q))
        assert (moved < 1e-2) == stable, moved  # non-finite on divergence compares False


@pytest.mark.hostile_cli
def test_drake_missing_on_a_contact_is_one_line(tmp_path, capsys, monkeypatch):
    real_import = builtins.__import__

    def no_drake(name, *args, **kwargs):
        if name.startswith("pydrake"):
            raise ImportError("No module named 'pydrake'")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_drake)
    assert main(["run", str(DRAKE_WALL), "--cycles", "1", "--out", str(tmp_path)]) == 2
    assert capsys.readouterr().err.strip().splitlines() == [
        "error: plant.engine: the Drake plant needs drake: pip install 'cyclic_arm[drake]'"
    ]


def test_a_failing_mujoco_run_says_where_the_tip_was_and_what_works(tmp_path, capsys):
    """MuJoCo's default friction μ = 1 on the wall: the one line gives the shares off the surface and the fix."""
    text = MUJOCO_WALL.read_text().replace("friction = 0.0 ", "friction = 1.0 ")
    (tmp_path / "s.toml").write_text(text)
    assert main(["run", str(tmp_path / "s.toml"), "--cycles", "4", "--out", str(tmp_path / "out")]) == 3
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert line.startswith("diverged: ") and " at t = " in line
    what = line.split("; the tip was off the surface on ")[1]
    interval, run = (float(x) for x in what.split(" % of the run's")[0].split(" % of the last interval's ticks and "))
    assert 0 <= interval <= 100 and 0 < run <= 100  # μ = 1 lifts it
    assert "(cycle 1, interval 2)" in line or "(cycle 2, " in line
    assert '; MuJoCo\'s convex contact lifts a sliding tip; [plant] engine = "drake", approximation = ' in line


def test_the_contact_advice_names_what_works_only_where_the_engine_is_the_cause(wall_scene):
    from cyclic_arm.sim.plants.contact import contact_advice

    _, _, true = wall_scene
    assert contact_advice("mujoco", _contact(true, friction=0.0), 0.5) is None  # not the friction
    assert contact_advice("drake", None, 0.4) is None
    mujoco = contact_advice("mujoco", _contact(true, friction=1.0), 0.4)
    assert mujoco.startswith(
        'MuJoCo\'s convex contact lifts a sliding tip; [plant] engine = "drake", approximation = "lagged" keeps it on'
    )
    for lifting in ("sap", "similar"):
        advice = contact_advice("drake", _contact(true, friction=0.5, approximation=lifting), 0.4)
        assert advice.startswith(
            f'Drake\'s "{lifting}" approximation lifts a sliding tip; [plant] approximation = "lagged" keeps it on'
        )
    kept = contact_advice("drake", _contact(true, friction=0.5, approximation="lagged"), 0.0)
    assert kept.startswith("the contact kept the tip on; friction = 0 converges")
    # the measured way with friction (docs/generated/friction_feedforward.md): the contact that keeps the tip on
    assert kept.endswith(
        "[controller] tangential_feedforward = 0.5 with [plant] stiction_tolerance = 0.01 converges at μ = 0.5 and 1 "
        "(docs/generated/friction_feedforward.md)"
    )
    assert "tangential_feedforward" not in mujoco

"""The engines' tangential reading r̂^t and law (10)'s feed-forward of it on the servo path.

The reading is checked against statics, not against the engine's own model: the arm rests on
the wall under a torque that pushes its tip along the wall within the friction cone, so that
static friction holds it, and Pinocchio's J_c' solve of the last step's balance at the state the
engine reached gives the contact force; its part along the wall, mapped to the joints, is what
the reading must be. Without friction it must be zero.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest
from problems import ROOT

import cyclic_arm as ca
from cyclic_arm.inner.hybrid import HybridHighGainLoop
from cyclic_arm.scenario import load_scenario
from cyclic_arm.scenario.build import build
from cyclic_arm.sim.plants import DrakePlant, PlaneContact
from cyclic_arm.sim.servo_hybrid import HybridServo

WALL = ROOT / "examples" / "scenarios" / "wall_two_link.toml"
DT, DAMPING = 1e-3, 10.0  # s; N m s/rad of the engine's joint damping, which settles the arm
PUSH, ALONG = 10.0, 2.0  # N into the wall, and along it (+y, up the wall): within μ PUSH for μ ≥ 0.2


def _engine(kind: str, robot, true, friction: float):
    contact = PlaneContact(
        "tip",
        tuple(true.normal),
        true.offset,
        friction=friction,
        **({"cone": "elliptic"} if kind == "mujoco" else {"contact_stiffness": 1e5}),
    )
    if kind == "drake":
        pytest.importorskip("pydrake")
        from cyclic_arm.sim.plants import DrakeEngine

        return DrakeEngine(robot, damping=np.full(2, DAMPING), dt=DT, contact=contact)
    pytest.importorskip("mujoco")
    from cyclic_arm.sim.plants import MuJoCoEngine

    return MuJoCoEngine(robot, damping=np.full(2, DAMPING), dt=DT, contact=contact)


def _contact_jacobian(robot, q: np.ndarray, arm: np.ndarray) -> np.ndarray:
    """Pinocchio's translational Jacobian of the point ``arm`` [m] (world axes) from the tip frame: ṗ + ω × arm."""
    jac = robot.frame_jacobian(q, "tip")
    skew = np.array([[0.0, -arm[2], arm[1]], [arm[2], 0.0, -arm[0]], [-arm[1], arm[0], 0.0]])
    return jac[:3] - skew @ jac[3:]


def _rest_under_a_push(engine, robot, true, q0: np.ndarray):
    """Hold the tip on the wall under τ = g − J_c'(PUSH n + ALONG y) for 1.5 s; the last step's (q, v) and τ."""
    n = np.asarray(true.normal)
    jc = _contact_jacobian(robot, q0, -engine.contact.radius * n)
    tau = robot.gravity_torque(q0) - jc.T @ (PUSH * n + ALONG * np.array([0.0, 1.0, 0.0]))
    engine.reset(q0, np.zeros(2))
    for _ in range(1500):
        q, v = engine.q.copy(), engine.v.copy()
        engine.step(tau, DT)
    return q, v, tau


def _statics(engine, robot, true, q, v, tau) -> tuple[np.ndarray, np.ndarray]:
    """(f, J_c) of the last step: the surface's force on the tip [N] from B(v' − v)/dt + c + D v' = τ + J_c'f.

    The contact point is midway in the overlap, r − δ/2 from the frame towards the wall (δ = −v(q)).
    """
    balance = robot.mass_matrix(q) @ (engine.v - v) / DT + robot.nonlinear_effects(q, v) + DAMPING * engine.v - tau
    n = np.asarray(true.normal)
    jc = _contact_jacobian(robot, q, -(engine.contact.radius + 0.5 * true.value(q)[0]) * n)
    return np.linalg.lstsq(jc.T, balance, rcond=None)[0], jc


@pytest.mark.parametrize("kind", ["drake", "mujoco"])
def test_the_tangential_reading_is_the_static_friction_that_holds_a_push(wall_scene, kind):
    """At rest under a push along the wall the reading is J_c'(f − n n'f), f the J_c' solve of the balance.

    Both engines regularise friction: the held tip creeps down the wall, 0.04 mm/s on Drake (its
    stiction tolerance 1e-4 m/s) and 0.2 mm/s on MuJoCo, and the joint damping takes D q̇ of the
    push. Measured: the reading agrees with the solve to 1e-5 N m on Drake (its contact point in
    the overlap is not exactly midway) and 1e-15 on MuJoCo; the force along the wall is the
    applied 2 N to 0.3 % and 1.6 %.
    """
    robot, ctrl, true = wall_scene
    engine = _engine(kind, robot, true, friction=0.5)
    q, v, tau = _rest_under_a_push(engine, robot, true, ctrl.joint_points[1])
    assert np.max(np.abs(engine.v)) < 1e-3  # at rest: static friction holds the push along the wall
    f, jc = _statics(engine, robot, true, q, v, tau)
    n = np.asarray(true.normal)
    along = f - n * (n @ f)
    reading = engine.tangential()
    np.testing.assert_allclose(reading, jc.T @ along, rtol=0, atol=3e-5 if kind == "drake" else 1e-9)
    np.testing.assert_allclose(along, [0.0, ALONG, 0.0], rtol=0, atol=0.025 * ALONG)
    assert np.linalg.norm(reading) > 0.1  # the push is read, not a zero that passes the tolerance
    np.testing.assert_allclose(float(engine.force()[0]), n @ f, rtol=0, atol=1e-3 * PUSH)


@pytest.mark.parametrize("kind", ["drake", "mujoco"])
def test_without_friction_the_tangential_reading_is_zero(wall_scene, kind):
    """μ = 0: the surface's force is along n only; the same push along the wall slides the tip, and reads nothing."""
    robot, ctrl, true = wall_scene
    engine = _engine(kind, robot, true, friction=0.0)
    _rest_under_a_push(engine, robot, true, ctrl.joint_points[1])
    assert float(engine.force()[0]) > 1.0  # still pressing on the wall
    np.testing.assert_array_equal(engine.tangential(), np.zeros(2))


def _servo(ctrl, robot, q0, k: float) -> HybridServo:
    ctrl = copy.deepcopy(ctrl)
    ctrl.tangential_feedforward = k
    inner = HybridHighGainLoop(1e-3, ctrl.chart.independent, 2, ctrl.m)
    servo = HybridServo(ctrl, inner, dt=DT, inertia=robot.mass_matrix)
    servo.start(q0, np.zeros(2), robot.gravity_torque(q0), force=np.array([5.0]))
    return servo


def test_the_servo_feeds_forward_k_times_the_reading_it_is_given(wall_scene):
    """f = law (10) − k r̂^t, tick by tick, with r̂^t the reading passed with the tick (the previous step's)."""
    robot, ctrl, _ = wall_scene
    q0 = np.array(ctrl.joint_points[-1])
    plain, fed = _servo(ctrl, robot, q0, 0.0), _servo(ctrl, robot, q0, 0.5)
    rng = np.random.default_rng(3)
    for i in range(5):
        q, v = q0 + 1e-4 * rng.standard_normal(2), 1e-3 * rng.standard_normal(2)
        reading = rng.standard_normal(2)
        law = plain.torque(i * DT, q, v, force=np.array([5.0])).copy()
        out = fed.torque(i * DT, q, v, force=np.array([5.0]), tangential=reading)
        np.testing.assert_allclose(out, law - 0.5 * reading, rtol=0, atol=1e-12)
    assert fed.results(robot="two_link").meta["tangential_feedforward"] == 0.5
    assert "tangential_feedforward" not in plain.results(robot="two_link").meta


def test_the_servo_asks_for_the_reading_and_trips_on_a_bad_one(wall_scene):
    robot, ctrl, _ = wall_scene
    q0 = np.array(ctrl.joint_points[-1])
    fed = _servo(ctrl, robot, q0, 0.5)
    with pytest.raises(ca.ConfigError, match="reading") as err:
        fed.torque(0.0, q0, np.zeros(2), force=np.array([5.0]))
    assert err.value.field == "tangential"
    with pytest.raises(ca.ConfigError) as err:
        fed.torque(0.0, q0, np.zeros(2), force=np.array([5.0]), tangential=[1.0, 2.0, 3.0])
    assert err.value.field == "tangential"
    with pytest.raises(ca.ConfigError) as err:  # a servo without the feed-forward takes no reading
        _servo(ctrl, robot, q0, 0.0).torque(0.0, q0, np.zeros(2), force=np.array([5.0]), tangential=np.zeros(2))
    assert err.value.field == "tangential"
    fed.torque(0.0, q0, np.zeros(2), force=np.array([5.0]), tangential=np.array([np.nan, 0.0]))
    assert fed.fault is not None and "tangential reading" in fed.fault


class _NoReading(DrakePlant):
    """An engine plant that does not read the tangential force (e.g. an arm without a force/torque sensor)."""

    capabilities = DrakePlant.capabilities - {"tangential-reading"}


def test_a_plant_without_the_reading_refuses_the_feedforward():
    pytest.importorskip("pydrake")
    built = build(load_scenario(WALL))
    ctrl = built.controller
    ctrl.tangential_feedforward = 0.5
    with pytest.raises(ca.ConfigError, match="tangential") as err:
        ca.simulate(
            built.robot, ctrl, built.options.replace(cycles=1), plant=_NoReading(), disturbance=built.disturbance
        )
    assert err.value.field == "plant"


@pytest.mark.parametrize("plant", ["mujoco", "drake"])
def test_the_engines_take_the_feedforward(plant):
    """One interval with k = 0.5 on each engine (μ = 0.5): accepted, and the servo reports the gain."""
    pytest.importorskip("pydrake" if plant == "drake" else "mujoco")
    from cyclic_arm.sim.plants import PLANTS

    built = build(load_scenario(WALL))
    ctrl, true = built.controller, built.plant.constraint
    ctrl.tangential_feedforward = 0.5
    contact = PlaneContact("tip", tuple(true.normal), true.offset, friction=0.5)
    res = ca.simulate(
        built.robot,
        ctrl,
        built.options.replace(cycles=1),
        plant=PLANTS[plant](contact=contact),
        disturbance=built.disturbance,
    )
    assert res.meta["tangential_feedforward"] == 0.5 and res.cycles == 1

"""Hybrid cycles on a wall with Coulomb friction: law (10) with the measured tangential reaction fed forward.

The wall scenario (three tip heights, 5/10/5 N, a T-periodic disturbance, a start 0.05 rad off)
with Coulomb friction μ = 0.5 on our plant. Law (10) as written does not converge there (the
update law wanders at 1e-2 rad); with k = 0.5 of the measured reaction fed forward it meets the
issue's target, 1e-4 rad and 0.05 N after 40 cycles (docs/servo.md, "Coulomb friction on a
surface").
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import cyclic_arm as ca
from cyclic_arm.inner.tangential import FedForwardReaction
from cyclic_arm.scenario import load_scenario
from cyclic_arm.scenario.build import build, run_scenario

WALL = "examples/scenarios/wall_two_link.toml"
TANGENT_TARGET, FORCE_TARGET = 1e-4, 0.05  # rad (and rad/s, rad/s²), N


def wall(coulomb: float, feedforward: float, **simulation) -> ca.Results:
    """The wall scenario with Coulomb friction ``coulomb`` and the feed-forward gain ``feedforward``."""
    sc = load_scenario(WALL)
    sc = dataclasses.replace(
        sc,
        constraint=dataclasses.replace(sc.constraint, coulomb=coulomb),
        controller=dataclasses.replace(sc.controller, tangential_feedforward=feedforward),
    )
    cycles = simulation.pop("cycles", 40)
    sc = dataclasses.replace(sc, simulation=sc.simulation.replace(**{"record": False, **simulation}))
    return run_scenario(sc, cycles=cycles)


@pytest.mark.slow
def test_coulomb_wall_meets_the_target_with_the_feedforward():
    res = wall(0.5, 0.5)
    assert not res.diverged and res.cycles == 40
    tan, force = res.errors["tangent"].max(axis=1), res.errors["force"].max(axis=1)
    assert tan[-1] < TANGENT_TARGET and force[-1] < FORCE_TARGET
    assert tan[-1] < 1e-3 * tan[0]  # geometric convergence, not a lucky last cycle
    assert res.cycles_to(TANGENT_TARGET, "tangent") is not None
    assert res.meta["coulomb"] == 0.5


@pytest.mark.slow
def test_law_10_alone_does_not_converge_on_the_same_wall():
    """The failure the feed-forward cures: without it the errors stay near 1e-2 rad (measured 4e-3 to 3e-2)."""
    res = wall(0.5, 0.0, cycles=20)
    tan = res.errors["tangent"].max(axis=1)
    assert not res.diverged
    assert tan[-5:].min() > 10 * TANGENT_TARGET


def test_without_friction_the_feedforward_changes_nothing():
    """Nothing rubs, nothing is measured: the run is the frictionless one to the last bit."""
    plain, fed = wall(0.0, 0.0, cycles=8), wall(0.0, 0.5, cycles=8)
    for block in ("tangent", "force"):
        np.testing.assert_array_equal(fed.errors[block], plain.errors[block])
    np.testing.assert_array_equal(fed.states, plain.states)


def test_recorded_torque_includes_the_feedforward_and_rt_is_the_surfaces():
    """RNEA(q, q̇, q̈) = f + J'χ + r^t − d on every step, with r^t Coulomb's law at the last step's χ."""
    res = wall(0.5, 0.5, cycles=1, record=True, record_every=1)
    b = build(load_scenario(WALL))
    robot, surface = b.robot, b.controller.constraint
    fric = ca.CoulombFriction(surface, 0.5)
    tr = res.trajectory
    assert tr.q.shape[0] == 3000
    chi_prev = np.vstack([tr.chi[:1], tr.chi[:-1]])
    worst_dyn = worst_rt = 0.0
    for j in range(1, tr.q.shape[0], 7):
        q, v, a = tr.q[j], tr.v[j], tr.a[j]
        lhs = robot.inverse_dynamics(q, v, a)
        rhs = tr.tau[j] + surface.jacobian(q).T @ tr.chi[j] + tr.rt[j] - tr.d[j]
        worst_dyn = max(worst_dyn, float(np.abs(lhs - rhs).max()))
        worst_rt = max(worst_rt, float(np.abs(tr.rt[j] - fric.torque(q, v, chi_prev[j])).max()))
    assert worst_dyn < 1e-8  # N m; without the feed-forward in f the gap would be k |r^t| ~ 0.5 N m
    assert worst_rt < 1e-12
    assert np.abs(tr.rt).max() > 0.5  # it slid: the identity was checked with friction at work


class _Ramp(ca.TangentialReaction):
    """A reaction that returns the call count times a fixed vector."""

    def __init__(self) -> None:
        self.calls = 0

    def torque(self, q, v, chi=None):
        self.calls += 1
        return self.calls * np.array([1.0, -2.0])


def test_fed_forward_reaction_subtracts_k_times_the_last_step():
    net = FedForwardReaction(_Ramp(), 0.5, 2)
    net.begin(3)
    out = np.array([net.torque(np.zeros(2), np.zeros(2)) for _ in range(4)])
    rt = np.arange(1, 5)[:, None] * np.array([1.0, -2.0])
    expected = rt - 0.5 * np.vstack([np.zeros(2), rt[:-1]])  # nothing measured before the first step
    np.testing.assert_allclose(out, expected)
    np.testing.assert_allclose(net.applied, -0.5 * np.vstack([np.zeros(2), rt[:2]]))  # logs the first 3


@pytest.mark.parametrize("bad", [-0.1, 1.5, float("nan"), "0.5", True])
@pytest.mark.hostile_api
def test_a_bad_feedforward_gain_is_refused(bad):
    robot = ca.load_robot("two_link_paper")
    plane = ca.FramePlane(robot, "tip", [-1.0, 0.0, 0.0], -0.6)
    with pytest.raises(ca.ConfigError, match=r"controller\.tangential_feedforward"):
        ca.HybridCycleController(
            plane, [[-0.983, 1.885], [-0.106, 1.231]], [5.0, 5.0], [1.0, 1.0], tangential_feedforward=bad
        )


@pytest.mark.hostile_cli
def test_the_scenario_key_is_refused_on_a_free_arm_and_taken_on_an_engine(tmp_path, capsys):
    """An engine that reads the tangential force at the tool (MuJoCo, Drake) takes the key; a free arm does not."""
    from cyclic_arm.cli.app import main

    text = open(WALL).read().replace("[controller]\n", "[controller]\ntangential_feedforward = 0.5\n")
    engine = text.replace("[simulation]", '[plant]\nengine = "mujoco"\nfriction = 0.5\n\n[simulation]')
    (tmp_path / "e.toml").write_text(engine)
    assert load_scenario(tmp_path / "e.toml").controller.tangential_feedforward == 0.5
    free = (
        open("cyclic_arm/scenarios/two_link_paper.toml")
        .read()
        .replace("[controller]\n", "[controller]\ntangential_feedforward = 0.5\n")
    )
    (tmp_path / "f.toml").write_text(free)
    assert main(["run", str(tmp_path / "f.toml")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        "error: controller.tangential_feedforward: feeds forward the tangential reaction of a surface: "
        "it needs a [constraint] table"
    ]
    (tmp_path / "b.toml").write_text(text.replace("tangential_feedforward = 0.5", "tangential_feedforward = 2"))
    assert main(["run", str(tmp_path / "b.toml")]) == 2
    assert "controller.tangential_feedforward: must be in [0, 1]" in capsys.readouterr().err

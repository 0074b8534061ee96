"""Coulomb friction along a surface: the regularised law, and a block sliding to rest against the closed form."""

from __future__ import annotations

import numpy as np
import pytest

import cyclic_arm as ca

#: A 2 kg block on two prismatic joints (x, then z): its frame slides on the plane z = 0.
BLOCK = """<?xml version="1.0"?>
<robot name="block">
  <link name="base"/>
  <link name="carriage"><inertial><mass value="1e-9"/>
    <inertia ixx="1e-9" iyy="1e-9" izz="1e-9" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="block"><inertial><mass value="2.0"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/>
  </inertial></link>
  <joint name="x" type="prismatic"><parent link="base"/><child link="carriage"/><axis xyz="1 0 0"/>
    <limit lower="-10" upper="10" effort="100" velocity="10"/></joint>
  <joint name="z" type="prismatic"><parent link="carriage"/><child link="block"/><axis xyz="0 0 1"/>
    <limit lower="-10" upper="10" effort="100" velocity="10"/></joint>
</robot>
"""


@pytest.fixture(scope="module")
def block(tmp_path_factory):
    path = tmp_path_factory.mktemp("block") / "block.urdf"
    path.write_text(BLOCK)
    robot = ca.load_robot(path, gravity=False)
    return robot, ca.make_constraint(robot, "plane", "block", normal=np.array([0.0, 0.0, 1.0]), offset=0.0)


def test_the_law_far_from_and_near_rest(block):
    _, plane = block
    mu, chi, vs = 0.5, np.array([10.0]), 1e-3
    fric = ca.CoulombFriction(plane, mu, velocity_scale=vs)
    q = np.zeros(2)
    fast = fric.torque(q, np.array([0.3, 0.0]), chi)  # sliding at 0.3 m/s along x
    np.testing.assert_allclose(fast, [-mu * 10.0, 0.0], rtol=1e-5)  # μ|χ| against the motion, nothing normal
    slow = fric.torque(q, np.array([1e-6, 0.0]), chi)
    np.testing.assert_allclose(slow[0], -mu * 10.0 * 1e-6 / vs, rtol=1e-5)  # the slope μ|χ|/v_s through 0
    assert fric.torque(q, np.array([0.0, 0.7]), chi)[0] == 0.0  # a normal velocity is not sliding
    np.testing.assert_allclose(fric.torque(q, np.array([0.3, 0.0]), -chi), fast)  # |χ|: a pull rubs too
    with pytest.raises(ca.ConfigError, match=r"constraint\.coulomb"):
        ca.CoulombFriction(plane, -0.1)
    with pytest.raises(ca.ConfigError, match=r"constraint\.coulomb_velocity"):
        ca.CoulombFriction(plane, 0.5, velocity_scale=0.0)


def test_a_block_slides_to_rest_as_the_closed_form_says(block):
    """m ẍ = −μ m g sign(ẋ): it stops after t* = v₀/(μg), having slid v₀²/(2μg); the regularisation adds creep only."""
    _, plane = block
    mass, g, mu, v0, dt = 2.0, 9.81, 0.4, 0.5, 1e-4
    fric = ca.CoulombFriction(plane, mu, velocity_scale=1e-4)
    chi = np.array([mass * g])  # pressed by its weight
    x, v, t, t_stop = 0.0, v0, 0.0, None
    while t < 1.5 * v0 / (mu * g):
        force = fric.torque(np.array([x, 0.0]), np.array([v, 0.0]), chi)[0]
        v += dt * force / mass  # semi-implicit Euler
        x += dt * v
        t += dt
        if t_stop is None and v < 1e-3 * v0:
            t_stop = t
    assert t_stop == pytest.approx(v0 / (mu * g), rel=1e-2)
    assert x == pytest.approx(v0**2 / (2 * mu * g), rel=1e-2)


@pytest.mark.hostile_cli
def test_a_scenario_takes_coulomb_on_our_plant_and_refuses_it_on_an_engine(tmp_path, capsys):
    from cyclic_arm.cli.app import main

    text = open("examples/scenarios/wall_two_link_mujoco.toml").read().replace(
        '[constraint]\n', '[constraint]\ncoulomb = 0.5\n').replace("cycles = 40", "cycles = 1")
    (tmp_path / "m.toml").write_text(text)
    assert main(["run", str(tmp_path / "m.toml")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["error: plant.engine: constraint.coulomb is our plant's Coulomb friction; on mujoco set [plant] "
                   "friction (the contact's sliding friction)"]
    ours = text.replace('engine = "mujoco"', 'engine = "pinocchio"')
    ours = "\n".join(line for line in ours.splitlines() if not line.startswith(("friction =", "solref", "force_")))
    (tmp_path / "p.toml").write_text(ours)
    assert main(["run", str(tmp_path / "p.toml"), "--out", str(tmp_path / "out")]) in (0, 3)
    assert '"coulomb": 0.5' in (tmp_path / "out" / "summary.json").read_text()
    (tmp_path / "n.toml").write_text(ours.replace("coulomb = 0.5", "coulomb = -1"))
    assert main(["run", str(tmp_path / "n.toml")]) == 2
    assert "constraint.coulomb: must be >= 0" in capsys.readouterr().err

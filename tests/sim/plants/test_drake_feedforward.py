"""The wall cycle with Coulomb friction μ = 0.5 on Drake, law (10) feeding forward the tangential reading.

The wall scenario (three tip heights, 5/10/5 N, its T-periodic disturbance, a start 0.05 rad
off) on Drake's "lagged" point contact at 1e5 N/m with the stiction tolerance at 1e-2 m/s, and
k = 0.5 of the tangential force read after each step fed forward. The target is the issue's,
1e-4 rad and 0.05 N. Measured after 20 cycles (docs/generated/friction_feedforward.md has 40):
2.1e-6 rad and 4.6e-4 N, on target from cycle 14; without the feed-forward 1.4e-4 rad and
0.017 N; at Drake's default stiction tolerance, 1e-4 m/s, 9.1e-2 rad and 1.3 N, and at our
plant's 1e-3 m/s 3.5e-2 rad and 5.3 N (the errors wander). 20 cycles, not 40, keep the test
near a minute; from cycle 14 on the errors only fall, by about 2 per cycle.
"""

from __future__ import annotations

import numpy as np
import pytest
from problems import ROOT

import cyclic_arm as ca
from cyclic_arm.scenario import load_scenario
from cyclic_arm.scenario.build import build
from cyclic_arm.sim.plants import DrakePlant, PlaneContact

pytest.importorskip("pydrake")

WALL = ROOT / "examples" / "scenarios" / "wall_two_link.toml"
TANGENT_TARGET, FORCE_TARGET = 1e-4, 0.05  # rad (and rad/s, rad/s²), N


@pytest.mark.slow
def test_the_feedforward_meets_the_target_on_drake_at_mu_one_half():
    built = build(load_scenario(WALL))
    ctrl, true = built.controller, built.plant.constraint
    ctrl.tangential_feedforward = 0.5
    contact = PlaneContact(
        "tip",
        tuple(true.normal),
        true.offset,
        friction=0.5,
        approximation="lagged",
        contact_stiffness=1e5,
        stiction_tolerance=1e-2,
    )
    res = ca.simulate(
        built.robot,
        ctrl,
        built.options.replace(cycles=20, record=True, record_every=1),
        plant=DrakePlant(contact=contact),
        disturbance=built.disturbance,
    )
    assert not res.diverged and res.cycles == 20
    assert res.meta["tangential_feedforward"] == 0.5 and res.meta["contact"]["friction"] == 0.5
    tan, force = res.errors["tangent"].max(axis=1), res.errors["force"].max(axis=1)
    assert tan[0] > 1e-2 and force[0] > 0.1  # it started off the cycle
    assert tan[-1] < TANGENT_TARGET and force[-1] < FORCE_TARGET
    assert tan[-1] < 1e-3 * tan[0]  # geometric convergence, not a lucky last cycle
    assert np.all(np.asarray(res.trajectory.chi)[:, 0] > 0.0)  # the tip never left the wall

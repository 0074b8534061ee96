"""The tick laws' buffered form (torque_into, what a servo calls every tick) gives torque()'s bits."""

from __future__ import annotations

import numpy as np

from cyclic_arm.inner.force_laws import CompliantForceLaw, PaperForceLaw, TickLaw


def laws(wall_scene):
    robot, ctrl, true = wall_scene
    return [CompliantForceLaw(true, ctrl.chart, eps=1e-3, dt=1e-3, inertia=robot.mass_matrix, force_gain=0.4),
            CompliantForceLaw(true, ctrl.chart, eps=1e-3, dt=1e-3, inertia=robot.mass_matrix),
            PaperForceLaw(true, ctrl.chart, eps=1e-3),
            PaperForceLaw(true, ctrl.chart, eps=1e-3, damping_in_plant=False)]


def test_torque_into_equals_torque_bit_for_bit(wall_scene, rng):
    """The same operations in the same order: equal to the last bit, over random states."""
    ctrl = wall_scene[1]
    for law in laws(wall_scene):
        out = np.full(2, np.nan)
        for _ in range(200):
            q = ctrl.joint_points[rng.integers(3)] + rng.normal(scale=0.05, size=2)
            qdot, u_zeta = rng.normal(size=2), rng.normal(size=1)
            u_chi, chi = rng.uniform(0, 20, 1), rng.uniform(0, 20, 1)
            expected = law.torque(q, qdot, u_zeta, u_chi, chi)
            assert law.torque_into(out, q, qdot, u_zeta, u_chi, chi) is out
            np.testing.assert_array_equal(out, expected)


def test_a_law_of_its_own_gets_torque_into_from_its_torque(wall_scene):
    """A user's TickLaw needs only torque(): the default torque_into copies it."""
    class Constant(TickLaw):
        name, plant_damps, gain = "constant", False, 1.0

        def start(self, q, qdot, f_hold, chi):
            return np.zeros(1), np.zeros(1)

        def torque(self, q, qdot, u_zeta, u_chi, chi):
            return np.array([1.5, -2.0])

    out = np.zeros(2)
    Constant().torque_into(out, np.zeros(2), np.zeros(2), np.zeros(1), np.zeros(1), np.zeros(1))
    np.testing.assert_array_equal(out, [1.5, -2.0])

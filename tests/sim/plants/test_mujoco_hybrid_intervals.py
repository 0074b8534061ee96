"""Where the compiled constrained path of the MuJoCo plant applies, what it leaves to the servo, and its kernel.

Its equality with the tick path is the contract of tests/contracts/test_mujoco_constrained.py;
here: the ticks the servo still serves are counted (one per interval end), what the compiled
path cannot run takes the tick path and says why, and the kernel's force reading and its
checks of its buffers.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import cyclic_arm as ca
from cyclic_arm.scenario import build, load_scenario
from cyclic_arm.sim.servo_hybrid import HybridServo

mujoco = pytest.importorskip("mujoco")

WALL = Path(__file__).resolve().parents[3] / "examples" / "scenarios" / "wall_two_link_mujoco.toml"


def _kernel():
    from cyclic_arm.errors import NativeBuildError
    from cyclic_arm.native.mujoco_kernel import mujoco_hybrid_kernel, numpy_blas

    if isinstance(numpy_blas(), str):
        pytest.skip(f"the compiled constrained path needs numpy's OpenBLAS: {numpy_blas()}")
    try:
        return mujoco_hybrid_kernel()
    except NativeBuildError as err:
        pytest.skip(f"no constrained MuJoCo kernel here: {err}")


def _wall(cycles: int = 1, *, disturbance=None, **plant):
    built = build(load_scenario(WALL))
    settings = {"contact": built.plant.contact, **plant}
    dist = built.disturbance if disturbance is None else disturbance
    return ca.simulate(
        built.robot,
        built.controller,
        built.options.replace(cycles=cycles),
        plant=ca.MuJoCoPlant(**settings),
        disturbance=dist,
    )


def test_the_servo_serves_only_the_ticks_that_end_an_interval(monkeypatch):
    """2 cycles of 3 intervals: of the 6001 ticks, the 6 that end an interval go through the servo."""
    _kernel()
    calls = []
    torque = HybridServo.torque

    def counted(self, t, *args, **kwargs):
        calls.append(t)
        return torque(self, t, *args, **kwargs)

    monkeypatch.setattr(HybridServo, "torque", counted)
    res = _wall(cycles=2)
    assert res.meta["step"] == "native" and res.steps == 6001 and not res.diverged
    assert len(calls) == 2 * 3
    assert calls == pytest.approx([1.0, 2.0, 3.0, 4.0, 5.0, 6.0], abs=1e-9)  # each interval's end, δ = 1 s
    calls.clear()
    ref = _wall(cycles=2, compiled=False)
    assert ref.meta["step"] == "servo" and len(calls) == ref.steps == 6001


@pytest.mark.parametrize(
    ("plant", "disturbance", "reason"),
    [
        ({"compiled": False}, None, None),
        ({"force_law": "paper"}, None, "only the compliant law"),
        ({"jitter": 0.1}, None, "jittered or missed ticks"),
        ({"missed_every": 50}, None, "jittered or missed ticks"),
        ({}, ca.CallableDisturbance(lambda t, q, v: 0.1 * v), "depends on the state"),
    ],
)
def test_what_the_compiled_path_cannot_run_takes_the_tick_path_and_says_why(plant, disturbance, reason):
    res = _wall(disturbance=disturbance, **plant)
    assert res.meta["step"] == "servo"
    if reason is None:
        assert "tick_path" not in res.meta
    else:
        assert reason in res.meta["tick_path"]


def test_native_kernels_switched_off_take_the_tick_path(monkeypatch):
    monkeypatch.setenv("CYCLIC_ARM_NATIVE", "0")
    res = _wall()
    assert res.meta["step"] == "servo" and "no constrained MuJoCo kernel" in res.meta["tick_path"]


def _ticks(kernel, engine, robot, surface, contact, gemv_gesv):
    model = robot.model
    gemv, gesv = gemv_gesv
    return kernel.HybridTicks(
        (model, model.createData(), model, model.createData(), engine.model, engine.data),
        (
            int(surface.frame_index),
            np.asarray(surface.normal, float),
            engine.qi.astype(np.int32),
            engine.vi.astype(np.int32),
            np.array([0], np.int32),
            1,
            int(engine._tip_geom),
            int(engine._plane_geom),
            np.asarray(contact.normal, float),
        ),
        (1e3, 1.0, 0.0, gemv, gesv),
    )


def test_the_kernels_force_reading_is_the_engines_and_bad_buffers_are_refused():
    """Pressed into the wall by 12 N at rest: the kernel reads the engine's χ to the bit; wrong inputs raise."""
    kernel = _kernel()
    from cyclic_arm.native.mujoco_kernel import numpy_blas

    built = build(load_scenario(WALL))
    robot, contact = built.robot, built.plant.contact
    surface = contact.surface(robot)
    engine = ca.MuJoCoPlant(contact=contact).engine(robot, damping=np.zeros(2), dt=1e-3)
    q0 = np.asarray(built.controller.joint_points[1])
    engine.reset(q0, np.zeros(2))
    hold = engine.holding_torque(q0) - surface.jacobian(q0).T @ np.array([12.0])
    ticks = _ticks(kernel, engine, robot, surface, contact, numpy_blas())
    ticks.settle(500, hold)
    chi = engine.force()
    assert 10.0 < chi[0] < 14.0  # MuJoCo's soft contact settles near the pushed 12 N
    assert ticks.force() == chi[0]
    with pytest.raises(TypeError, match=r"expected a mujoco\.MjModel"):
        kernel.HybridTicks(
            (robot.model, robot.model.createData(), robot.model, robot.model.createData(), engine.data, engine.data),
            (
                0,
                np.zeros(3),
                engine.qi.astype(np.int32),
                engine.vi.astype(np.int32),
                np.array([0], np.int32),
                1,
                0,
                1,
                np.zeros(3),
            ),
            (1e3, 1.0, 0.0, 1, 1),
        )
    with pytest.raises(ValueError, match="qi"):
        kernel.HybridTicks(
            (robot.model, robot.model.createData(), robot.model, robot.model.createData(), engine.model, engine.data),
            (
                0,
                np.zeros(3),
                engine.qi.astype(np.int64),
                engine.vi.astype(np.int32),
                np.array([0], np.int32),
                1,
                0,
                1,
                np.zeros(3),
            ),
            (1e3, 1.0, 0.0, 1, 1),
        )
    with pytest.raises(ValueError, match="tau"):
        ticks.settle(1, np.zeros(3))

"""The compiled constrained path of the MuJoCo plant equals its reference, the Python tick path.

A constrained run on MuJoCo's plane contact with the compliant law (10) goes twice through the
same MuJoCo model: with its usual ticks in the compiled kernel (``MuJoCoPlant()``,
``meta["step"] == "native"``) and every tick through the servo (``MuJoCoPlant(compiled=False)``,
``"servo"``). Everything a run returns must agree to 1e-12 relative (on this machine, to the bit):
the slow states, torques, controls, the error blocks, the limit violations, the recorded
trajectory with its force χ, and the servo's counts.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import cyclic_arm as ca
from cyclic_arm.scenario import build, load_scenario

pytest.importorskip("mujoco")

RTOL = 1e-12
SCENARIOS = Path(__file__).resolve().parents[2] / "examples" / "scenarios"


def _kernel():
    from cyclic_arm.errors import NativeBuildError
    from cyclic_arm.native.mujoco_kernel import mujoco_hybrid_kernel, numpy_blas

    if isinstance(numpy_blas(), str):
        pytest.skip(f"the compiled constrained path needs numpy's OpenBLAS: {numpy_blas()}")
    try:
        return mujoco_hybrid_kernel()
    except NativeBuildError as err:
        pytest.skip(f"no constrained MuJoCo kernel here: {err}")


def pair(name: str, *, cycles: int = 2, robot=None, plant: dict | None = None, **options):
    """The scenario ``name`` on MuJoCo, compiled and on the tick path, recording every 7th tick."""

    def once(compiled: bool):
        built = build(load_scenario(SCENARIOS / f"{name}.toml"))
        given = built.plant if isinstance(built.plant, ca.MuJoCoPlant) else None
        settings = {} if given is None else {"contact": given.contact, "force_gain": given.force_gain}
        settings.update(plant or {})
        opts = built.options.replace(cycles=cycles, record=True, record_every=7, **options)
        return ca.simulate(
            robot or built.robot,
            built.controller,
            opts,
            plant=ca.MuJoCoPlant(compiled=compiled, **settings),
            disturbance=built.disturbance,
        )

    return once(True), once(False)


def assert_same(fast, ref) -> None:
    """Everything a run returns, to RTOL."""
    assert (fast.steps, fast.cycles) == (ref.steps, ref.cycles)
    assert (fast.diverged, fast.interrupted, fast.stop_reason) == (ref.diverged, ref.interrupted, ref.stop_reason)
    for name in ("states", "torques", "controls", "true_position"):
        assert (getattr(fast, name) is None) == (getattr(ref, name) is None), name
        if getattr(ref, name) is not None:
            np.testing.assert_allclose(getattr(fast, name), getattr(ref, name), rtol=RTOL, atol=0, err_msg=name)
    assert fast.errors.keys() == ref.errors.keys()
    for block in ref.errors:
        np.testing.assert_allclose(fast.errors[block], ref.errors[block], rtol=RTOL, atol=0, err_msg=block)
    assert fast.limit_violation.keys() == ref.limit_violation.keys()
    for key, value in ref.limit_violation.items():
        assert fast.limit_violation[key] == pytest.approx(value, rel=RTOL, abs=0), key
    for name in ("t", "q", "v", "tau", "chi"):
        np.testing.assert_allclose(
            getattr(fast.trajectory, name),
            getattr(ref.trajectory, name),
            rtol=RTOL,
            atol=0,
            err_msg=f"trajectory.{name}",
        )
    keys = ("ticks", "saturated_ticks", "missed_ticks", "max_tick_gap_s", "faults")
    assert {k: fast.meta["servo"][k] for k in keys} == {k: ref.meta["servo"][k] for k in keys}
    assert fast.meta["contact"] == ref.meta["contact"] and fast.meta["constraint"] == ref.meta["constraint"]


@pytest.mark.parametrize(
    ("name", "plant"),
    [
        ("wall_two_link_mujoco", None),  # frictionless, k = 0: the scenario as bundled
        ("wall_two_link_mujoco", {"force_gain": 0.4}),  # the pushed force corrected by the reading
        ("panda_table", None),  # seven joints: B(q) 7 x 7, S~ 7 x 6, the tangential solve 6 x 6
    ],
)
def test_the_compiled_constrained_path_equals_the_tick_path(name, plant):
    _kernel()
    fast, ref = pair(name, plant=plant)
    assert fast.meta["step"] == "native" and "tick_path" not in fast.meta
    assert ref.meta["step"] == "servo"
    assert not ref.diverged and ref.cycles == 2
    assert np.abs(ref.trajectory.chi).max() > 1.0  # the tip presses on the surface
    assert_same(fast, ref)


def test_saturated_ticks_are_clipped_in_the_kernel_as_by_the_servo():
    """Effort limits at 7.5 N m: the servo clips the law's torque on some ticks (measured 259), never trips."""
    _kernel()
    robot = ca.load_robot("two_link_paper")
    robot.model.effortLimit[:] = 7.5
    fast, ref = pair("wall_two_link_mujoco", robot=robot)
    assert fast.meta["step"] == "native" and ref.meta["servo"]["saturated_ticks"] > 100 and not ref.diverged
    assert ref.limit_violation["effort"] == 0.0  # the clipped torque is at the limit, not beyond it
    assert_same(fast, ref)


def test_a_trip_inside_an_interval_is_the_servos_on_both_paths():
    """At 3.5 N m the law's torque passes the trip bound 2 x 3.5 N m inside an interval: that tick is the servo's."""
    _kernel()
    robot = ca.load_robot("two_link_paper")
    robot.model.effortLimit[:] = 3.5
    fast, ref = pair("wall_two_link_mujoco", robot=robot)
    assert fast.meta["step"] == "native"
    assert ref.diverged and "beyond 2 × its effort limit" in ref.stop_reason and "off the surface" in ref.stop_reason
    assert_same(fast, ref)


def test_a_divergence_at_a_cycle_end_stops_both_paths_at_the_same_tick():
    _kernel()
    fast, ref = pair("wall_two_link_mujoco", cycles=3, divergence_bound=1e-3)
    assert fast.meta["step"] == "native" and ref.diverged and ref.cycles == 1
    assert ref.steps == 3000 + 1  # the tick that ended cycle 1 tripped, and the servo held it
    assert_same(fast, ref)

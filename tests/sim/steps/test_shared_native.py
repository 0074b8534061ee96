"""The compiled shared-surface step against its Python reference, and how "auto" picks it."""

import threading
import time

import numpy as np
import pytest
from problems import run_on_surface

from cyclic_arm import (
    ConfigError,
    HybridCycleController,
    PeriodicTorque,
    PinocchioPlant,
    RunOptions,
    native,
    simulate,
)
from cyclic_arm.constraint import FramePlane, project
from cyclic_arm.errors import NativeBuildError
from cyclic_arm.sim.steps import Grid, HybridProblem, make_step

POINTS = [[-0.983, 1.885], [-0.106, 1.231], [-0.558, 1.612]]
FORCES = [5.0, 10.0, 5.0]

pytestmark = pytest.mark.native


def run(robot, surface, step, **kwargs):
    ctrl = HybridCycleController(surface, POINTS, FORCES, [1.0, 1.0, 1.0])
    return run_on_surface(robot, ctrl, step=step, initial_offset=[0.05, -0.05], **kwargs)


def test_native_equals_the_python_step_over_a_long_run(two_link, wall):
    dist = PeriodicTorque.build(2, amplitude=[0.5, 0.3], offset=[0.0, 0.2])
    out = {step: run(two_link, wall, step, cycles=20, disturbance=dist, record=True, record_every=11)
           for step in ("native", "shared-surface")}
    fast, ref = out["native"], out["shared-surface"]
    assert fast.meta["step"] == "native" and ref.meta["step"] == "shared-surface"
    np.testing.assert_allclose(fast.states, ref.states, rtol=0, atol=1e-10)
    np.testing.assert_allclose(fast.torques, ref.torques, rtol=0, atol=1e-9)
    for name in ("q", "v", "a", "tau", "chi", "d"):
        np.testing.assert_allclose(getattr(fast.trajectory, name), getattr(ref.trajectory, name), rtol=0,
                                   atol=1e-7, err_msg=name)
    assert fast.meta["projections"] == ref.meta["projections"] > 0
    assert fast.meta["max_constraint_violation"] < 1e-11
    # not vacuous: the run converged from a visible error, under the disturbance
    tangent = fast.errors["tangent"].max(axis=1)
    assert tangent[0] > 0.1 and tangent[-1] < 1e-6
    assert np.abs(fast.trajectory.d).max() > 0.1


def test_auto_takes_native_unless_disabled(two_link, wall, monkeypatch):
    assert run(two_link, wall, "auto", cycles=1).meta["step"] == "native"
    monkeypatch.setenv("CYCLIC_ARM_NATIVE", "0")
    assert run(two_link, wall, "auto", cycles=1).meta["step"] == "shared-surface"


def test_a_failed_build_falls_back_with_one_warning(two_link, wall, monkeypatch):
    monkeypatch.setitem(native._loaded, "steps", NativeBuildError("no compiler here", field="native"))
    monkeypatch.setattr(native, "_warned", set())
    with pytest.warns(RuntimeWarning, match="no compiler here") as record:
        first = run(two_link, wall, "auto", cycles=1)
        second = run(two_link, wall, "auto", cycles=1)
    assert len(record) == 1
    assert first.meta["step"] == second.meta["step"] == "shared-surface"
    with pytest.raises(NativeBuildError, match="no compiler here"):
        run(two_link, wall, "native", cycles=1)


@pytest.mark.hostile_api
def test_native_and_python_shared_steps_refuse_where_they_do_not_apply(two_link, wall):
    tilted = FramePlane(two_link, "tip", [-np.cos(0.03), np.sin(0.03), 0.0], -0.6)
    for step in ("native", "shared-surface"):
        ctrl = HybridCycleController(tilted, POINTS, FORCES, [1.0, 1.0, 1.0])
        with pytest.raises(ConfigError, match=f"step: the {step} step needs the controller's surface"):
            simulate(two_link, ctrl, RunOptions(cycles=1, step=step), plant=PinocchioPlant(constraint=wall))


def stepper(robot, wall):
    s = make_step("native", HybridProblem(robot, wall, wall, np.array([0]), eps=1e-3, dt=1e-3, alpha=250.0,
                                          chart_limit=1e2, side=1.0, projection_tol=1e-12))
    s.x[s.slices["q"]] = project(wall, np.array(POINTS[2]))
    return s


def test_the_kernel_checks_its_buffers(two_link, wall):
    s = stepper(two_link, wall)
    X = s.buffer(3)
    kernel = s._kernel
    with pytest.raises(ValueError, match="kuz: expected 6 contiguous float64 values"):
        kernel.run(np.zeros((4, 2)), np.zeros(3), None, False, s.x, X)
    with pytest.raises(ValueError, match="rows: expected"):
        kernel.run(np.zeros((3, 2)), np.zeros(3), None, False, s.x, s.buffer(2))
    with pytest.raises(ValueError, match="dgrid: expected"):
        kernel.run(np.zeros((3, 2)), np.zeros(3), np.zeros((3, 2), np.float32), False, s.x, X)
    with pytest.raises(ValueError, match="x: expected"):
        kernel.run(np.zeros((3, 2)), np.zeros(3), None, False, s.x[:-1].copy(), X)
    with pytest.raises(TypeError):
        kernel.run(np.zeros((3, 2)), np.zeros(3), None, False, s.x.copy().tolist(), X)
    kuz = np.full((3, 2), 2.0)
    s.run(Grid(0.0, 0, kuz, np.zeros((3, 1))))  # the right sizes run
    assert np.all(kuz == 2.0)  # only read


def test_one_step_object_runs_in_one_thread_at_a_time(two_link, wall):
    s = stepper(two_link, wall)
    ns = 300_000
    kuz, kuc = np.zeros((ns, 2)), np.full((ns, 1), 5.0e3)
    thread = threading.Thread(target=s.run, args=(Grid(0.0, 0, kuz, kuc),))
    thread.start()
    time.sleep(0.05)  # let it enter the kernel first
    refused = False
    small = np.zeros((1, 2)), np.zeros(1)
    while thread.is_alive() and not refused:
        try:
            s._kernel.run(*small, None, False, s.x.copy(), s.buffer(1).copy())
        except RuntimeError as err:
            refused = "already running in another thread" in str(err)
    thread.join()
    assert refused


def test_the_loop_releases_the_gil(two_link, wall):
    # Held, the GIL would stop this thread's Python for the whole call, so it could never see the
    # kernel's rows half written; released, it sees them fill while the call is still running.
    s = stepper(two_link, wall)
    ns = 300_000
    kuz, kuc = np.zeros((ns, 2)), np.full((ns, 1), 5.0e3)
    rows = np.full((ns, s.x.size), np.nan)
    x = s.x.copy()
    done = threading.Event()

    def work():
        s._kernel.run(kuz, kuc, None, False, x, rows)
        done.set()

    thread = threading.Thread(target=work)
    thread.start()
    seen_mid_call = 0
    while not done.is_set():
        started, finished = not np.isnan(rows[0, 0]), not np.isnan(rows[-1, 0])
        seen_mid_call += started and not finished and not done.is_set()
    thread.join()
    assert not np.isnan(rows).any()  # the call did finish every row
    assert seen_mid_call > 0

"""The compiled free-arm step loop against its Python reference, and how simulate(step=...) picks it."""

import numpy as np
import pytest
from problems import PANDA_POINTS, UR5_POINTS, run_with, scenario_text

from cyclic_arm import ConfigError, Cycle, CyclicController, PDLoop, PeriodicTorque, RunOptions, native, simulate
from cyclic_arm.disturbance import CallableDisturbance
from cyclic_arm.errors import NativeBuildError
from cyclic_arm.inner import HighGainLoop
from cyclic_arm.scenario import build, load_scenario, parse_scenario
from cyclic_arm.sim.steps import FreeProblem, Grid, NativeFreeStep, make_step

pytestmark = pytest.mark.native


def both(robot, controller_factory, **kwargs):
    return {step: run_with(robot, controller_factory(), step=step, **kwargs) for step in ("native", "python")}


def test_the_default_scenario_agrees_to_1e9():
    """The built-in default (40 cycles): the compiled and the Python loop agree to 1e-9."""
    sc = load_scenario("two_link_paper")
    out = {}
    for step in ("native", "python"):
        b = build(sc)
        out[step] = simulate(b.robot, b.controller, b.options.replace(step=step, record=True, record_every=7),
                             disturbance=b.disturbance)
    fast, ref = out["native"], out["python"]
    assert fast.meta["step"] == "native" and ref.meta["step"] == "python"
    assert fast.cycles == ref.cycles == 40
    np.testing.assert_allclose(fast.states, ref.states, rtol=0, atol=1e-9)
    np.testing.assert_allclose(fast.torques, ref.torques, rtol=0, atol=1e-9)
    for name in ("q", "v", "tau"):
        np.testing.assert_allclose(getattr(fast.trajectory, name), getattr(ref.trajectory, name), rtol=0,
                                   atol=1e-9, err_msg=name)
    # not vacuous: it converged under the T-periodic disturbance, from a visible error
    position = fast.errors["position"].max(axis=1)
    assert position[0] > 1e-2 and position[-1] < 1e-8


@pytest.mark.parametrize(("arm", "points"), [("ur5", UR5_POINTS), ("panda", PANDA_POINTS)])
def test_ur5_and_panda_agree(request, arm, points):
    robot = request.getfixturevalue(arm)
    dist = PeriodicTorque.build(robot.nv, amplitude=[0.3] * robot.nv)
    out = both(robot, lambda: CyclicController(Cycle(points, [1.0, 1.0, 1.0]), gain=0.5), cycles=3,
               disturbance=dist, initial_offset=np.full(robot.nv, 0.02))
    np.testing.assert_allclose(out["native"].states, out["python"].states, rtol=0, atol=1e-9)
    assert out["native"].errors["position"][0].max() > 1e-3


def test_auto_takes_native_where_it_applies(two_link, monkeypatch):
    ctrl = CyclicController(Cycle([[0.785, -0.785], [0.785, 0.0], [0.0, 0.0]], [1.0, 1.0, 1.0]), gain=0.5)
    assert simulate(two_link, ctrl, RunOptions(cycles=1)).meta["step"] == "native"
    per_step = CallableDisturbance(lambda t, q, v: 0.1 * v, time_only=False)
    ctrl.reset(np.zeros(ctrl.targets.shape[1]))
    assert simulate(two_link, ctrl, RunOptions(cycles=1), disturbance=per_step).meta["step"] == "python"
    with pytest.raises(ConfigError, match="step: the native step needs"):
        simulate(two_link, ctrl, RunOptions(cycles=1, step="native"), disturbance=per_step)
    monkeypatch.setenv("CYCLIC_ARM_NATIVE", "off")
    assert simulate(two_link, ctrl, RunOptions(cycles=1)).meta["step"] == "python"


def test_a_pd_loop_stays_in_python(two_link):
    pd = PDLoop([40.0, 10.0], [400.0, 100.0], dt=1e-3)
    problem = FreeProblem(two_link.simulation_model(1e-3 * pd.damping), pd, 1e-3)
    assert "scalar damping" in NativeFreeStep.refusal(problem)
    with pytest.raises(ConfigError, match="step: the native step needs a scalar damping"):
        make_step("native", problem)
    assert make_step("auto", problem).name == "python"
    with pytest.raises(ConfigError, match="unknown step 'fast'; valid: auto, native, python"):
        simulate(two_link, CyclicController(Cycle([[0.0, 0.0]], [1.0])), RunOptions(cycles=1, step="fast"))


def test_a_failed_build_falls_back_with_one_warning(two_link, monkeypatch):
    monkeypatch.setitem(native._loaded, "steps", NativeBuildError("no compiler here", field="native"))
    monkeypatch.setattr(native, "_warned", set())

    def ctrl():
        return CyclicController(Cycle([[0.785, -0.785], [0.0, 0.0]], [1.0, 1.0]), gain=0.5)

    with pytest.warns(RuntimeWarning, match="no compiler here") as record:
        steps = [simulate(two_link, ctrl(), RunOptions(cycles=1)).meta["step"] for _ in range(2)]
    assert steps == ["python", "python"] and len(record) == 1
    with pytest.raises(NativeBuildError, match="no compiler here"):
        simulate(two_link, ctrl(), RunOptions(cycles=1, step="native"))


def test_the_kernel_checks_its_buffers(two_link):
    loop = HighGainLoop(1e-3, 2)
    stepper = make_step("native", FreeProblem(two_link.simulation_model(1e-3 * loop.damping), loop, 1e-3))
    x = np.zeros(4)
    with pytest.raises(ValueError, match="rows: expected 24 contiguous float64 values"):
        stepper._kernel.run(np.zeros((5, 2)), x, stepper.buffer(4))
    with pytest.raises(ValueError, match="b: expected"):
        stepper._kernel.run(np.zeros((5, 3)), x, stepper.buffer(5))
    with pytest.raises(ValueError, match="x: expected"):
        stepper._kernel.run(np.zeros((5, 2)), np.zeros(3), stepper.buffer(5))
    rows = stepper.run(Grid(0.0, 0, np.zeros((5, 2))))
    assert rows.shape == (5, 4) and not stepper.held.any() and stepper.acceleration.shape == (2,)


def test_step_is_read_from_the_simulation_table(tmp_path):
    sc = parse_scenario(scenario_text(cycles=1) + 'step = "python"\n')
    assert sc.simulation.step == "python" and build(sc).options.step == "python"
    with pytest.raises(ConfigError, match="unknown step 'general'; valid: auto, native, python") as exc:
        parse_scenario(scenario_text(cycles=1) + 'step = "general"\n')
    assert exc.value.field == "simulation.step"

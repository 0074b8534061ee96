"""First-order ε-correction of the cycle map: against simulation, limits, and the eps-corrected law."""

import numpy as np
import pytest

import cyclic_arm as ca
from cyclic_arm import RunOptions, simulate
from cyclic_arm.control import corrected_maps, first_order_end_state
from cyclic_arm.control.epsilon import _Interval
from cyclic_arm.errors import ConfigError
from cyclic_arm.scenario import parse_scenario, run_scenario

POINTS = [[np.pi / 4, -np.pi / 4], [np.pi / 4, 0.0], [0.0, 0.0]]  # rad


@pytest.fixture(scope="module")
def robot():
    return ca.load_robot("two_link_paper")


@pytest.fixture(scope="module")
def cycle():
    return ca.Cycle(points=POINTS, durations=[1.0, 1.0, 1.0])


def test_first_order_state_predicts_the_simulated_end_state(robot, cycle):
    """One interval from rest: the first-order term accounts for the measured acceleration at the end.

    At the nominal end (at rest, planar arm without gravity) h = B η̇ + c vanishes, so the
    first-order terms of q and q̇ are zero there; q̈ carries −ε ḣ(δ⁻) and the lag dt/2 of the
    simulator's backward-difference q̈.
    """
    eps, dt = 1e-3, 1e-3
    ctrl = ca.CyclicController(cycle, law="paper")
    res = simulate(robot, ctrl, RunOptions(cycles=1, eps=eps, dt=dt))
    z0 = ctrl.targets[-1]
    w = res.controls[0, 0]
    z_sim = res.states[0, 0]
    z_slow = ctrl.L[0] @ z0 + ctrl.P[0] @ w
    z_first = first_order_end_state(robot, _Interval(ctrl.basis, 1.0, 4, 1e-4), z0, w, eps, accel_lag=dt / 2)
    slow_err = np.abs(z_sim - z_slow).reshape(3, 2).max(axis=1)
    first_err = np.abs(z_sim - z_first).reshape(3, 2).max(axis=1)
    assert slow_err[2] > 0.05  # rad/s²: the slow model misses the acceleration by O(ε)
    assert first_err[2] < 0.05 * slow_err[2]
    assert np.all(first_err[:2] <= slow_err[:2] + 1e-12)
    assert np.all(first_err[:2] < 2e-4)


def test_maps_tend_to_the_slow_model_as_eps_vanishes(robot, cycle):
    ctrl = ca.CyclicController(cycle)
    maps = corrected_maps(robot, cycle, 1e-9)
    for k in range(3):
        np.testing.assert_allclose(maps["L"][k], ctrl.L[k], atol=1e-6)
        np.testing.assert_allclose(maps["P"][k], ctrl.P[k], atol=1e-6)
    half = corrected_maps(robot, cycle, 1e-3, scale=0.5)
    full = corrected_maps(robot, cycle, 1e-3)
    np.testing.assert_allclose(half["P"][0] - ctrl.P[0], 0.5 * (full["P"][0] - ctrl.P[0]), rtol=1e-9, atol=1e-12)


@pytest.mark.hostile_api
def test_bad_inputs(robot, cycle):
    with pytest.raises(ConfigError, match="> 0"):
        corrected_maps(robot, cycle, 0.0)
    with pytest.raises(ConfigError) as exc:
        corrected_maps(robot, cycle, 1e-3, scale=-1.0)
    assert exc.value.field == "controller.options.scale"
    with pytest.raises(ConfigError, match="needs the option 'L'"):
        ca.CyclicController(cycle, law="eps-corrected")
    with pytest.raises(ConfigError, match="matrices"):
        ca.CyclicController(cycle, law="eps-corrected", law_options={"L": [np.eye(6)], "P": [np.eye(6)] * 3})


def _run(robot, cycle, eps, cycles, **design):
    ctrl = ca.CyclicController(cycle, law="eps-corrected", law_options=corrected_maps(robot, cycle, eps, **design))
    dist = ca.PeriodicTorque.build(2, amplitude=[0.5, 0.3], offset=[0.0, 0.2])
    return simulate(robot, ctrl, RunOptions(cycles=cycles, eps=eps, dt=1e-3, initial_offset=np.array([0.05, -0.05])),
                    disturbance=dist)


def test_eps_corrected_converges_in_a_few_cycles(robot, cycle):
    res = _run(robot, cycle, 1e-3, 8)
    assert res.cycles_to(1e-6) <= 3
    assert res.final()["position"] < 1e-11
    res = _run(robot, cycle, 1e-2, 12)
    assert res.cycles_to(1e-6) <= 6
    res = _run(robot, cycle, 3e-2, 20, scale=0.5)
    assert not res.diverged and res.final()["position"] < 1e-8


def test_scenario_computes_the_maps():
    text = f"""
[robot]
name = "two_link_paper"
[cycle]
points = {POINTS}
durations = [1.0, 1.0, 1.0]
[controller]
eps = 1e-2
law = "eps-corrected"
[controller.options]
scale = 0.5
[simulation]
cycles = 6
initial_offset = [0.05, -0.05]
"""
    res = run_scenario(parse_scenario(text))
    assert res.meta["law"] == "eps-corrected"
    assert res.final()["position"] < 1e-5
    with pytest.raises(ConfigError) as exc:
        run_scenario(parse_scenario(text.replace("scale = 0.5", 'scale = "half"')))
    assert exc.value.field == "controller.options.scale"


def test_pade_form_agrees_to_first_order(robot, cycle):
    """Padé and truncated forms differ by O(ε²): a tenth of ε gives about a hundredth of the gap."""
    gaps = []
    for eps in (1e-3, 1e-4):
        lin = corrected_maps(robot, cycle, eps)
        pade = corrected_maps(robot, cycle, eps, form="pade")
        gaps.append(max(np.abs(a - b).max() for a, b in zip(lin["P"], pade["P"], strict=True)))
    assert 50 < gaps[0] / gaps[1] < 200
    with pytest.raises(ConfigError, match="unknown form"):
        corrected_maps(robot, cycle, 1e-3, form="taylor2")


def test_pade_converges_where_the_truncated_form_diverges(robot, cycle):
    assert _run(robot, cycle, 3e-2, 12).diverged  # the error grows from 1e-2 to > 10 rad by cycle 10
    res = _run(robot, cycle, 3e-2, 16, form="pade")
    assert not res.diverged and res.cycles_to(1e-6) <= 12


def _scaled_inertia(robot, factors):
    import pinocchio as pin

    model = pin.Model(robot.model)
    for j, f in enumerate(factors, start=1):
        inertia = model.inertias[j]
        model.inertias[j] = pin.Inertia(inertia.mass * f, inertia.lever, inertia.inertia * f)
    return ca.Robot(name="perturbed", model=model)


def test_robust_to_a_wrong_model(robot, cycle):
    """Maps from a model with link 1 30% heavier and link 2 30% lighter still give 3 cycles at ε = 1e-3."""
    wrong = _scaled_inertia(robot, (1.3, 0.7))
    assert not np.allclose(wrong.mass_matrix(np.zeros(2)), robot.mass_matrix(np.zeros(2)))
    opts = corrected_maps(wrong, cycle, 1e-3)
    ctrl = ca.CyclicController(cycle, law="eps-corrected", law_options=opts)
    dist = ca.PeriodicTorque.build(2, amplitude=[0.5, 0.3], offset=[0.0, 0.2])
    res = simulate(robot, ctrl, RunOptions(cycles=6, eps=1e-3, dt=1e-3, initial_offset=np.array([0.05, -0.05])),
                   disturbance=dist)
    assert res.cycles_to(1e-6) <= 3

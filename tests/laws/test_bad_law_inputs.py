"""Bad values of the disturbance, the law options and the ε-correction's scale: our ConfigError naming the field."""

from __future__ import annotations

import numpy as np
import pytest

import cyclic_arm as ca
from cyclic_arm.control import corrected_maps
from cyclic_arm.control.epsilon import MAX_SCALE
from cyclic_arm.errors import ConfigError, CyclicArmError

POINTS = [[np.pi / 4, -np.pi / 4], [np.pi / 4, 0.0], [0.0, 0.0]]  # rad


@pytest.fixture(scope="module")
def cycle():
    return ca.Cycle(points=POINTS, durations=[1.0, 1.0, 1.0])


# (id, keyword arguments of PeriodicTorque.build for 2 joints, the field)
DISTURBANCES = [
    ("amplitude-string", {"amplitude": "x"}, "disturbance.amplitude"),
    ("amplitude-entry-string", {"amplitude": ["a", 1.0]}, "disturbance.amplitude"),
    ("amplitude-text-number", {"amplitude": "0.5"}, "disturbance.amplitude"),
    ("amplitude-bool", {"amplitude": True}, "disturbance.amplitude"),
    ("amplitude-dict", {"amplitude": {"a": 1.0}}, "disturbance.amplitude"),
    ("amplitude-complex", {"amplitude": 1j}, "disturbance.amplitude"),
    ("amplitude-ragged", {"amplitude": [[1.0, 2.0], [3.0]]}, "disturbance.amplitude"),
    ("amplitude-matrix", {"amplitude": [[1.0, 2.0]]}, "disturbance.amplitude"),
    ("offset-string", {"offset": "x"}, "disturbance.offset"),
    ("offset-object", {"offset": [object(), 1.0]}, "disturbance.offset"),
    ("phase-string", {"phase": ["0", "0"]}, "disturbance.phase"),
    ("period-string", {"period": "x"}, "disturbance.period"),
    ("period-bool", {"period": True}, "disturbance.period"),
    ("period-list", {"period": [1.0]}, "disturbance.period"),
    ("period-negative", {"period": -1.0}, "disturbance.period"),
]


@pytest.mark.parametrize("case, kwargs, field", DISTURBANCES, ids=[c[0] for c in DISTURBANCES])
@pytest.mark.hostile_api
def test_periodic_torque_refuses_a_bad_parameter_naming_it(case, kwargs, field):
    with pytest.raises(ConfigError) as info:
        ca.PeriodicTorque.build(2, **kwargs)
    assert info.value.field == field, (info.value.field, str(info.value))


@pytest.mark.parametrize(
    "n", ["2", 2.5, 0, -1, True, None], ids=["string", "float", "zero", "negative", "bool", "none"]
)
@pytest.mark.hostile_api
def test_periodic_torque_refuses_a_bad_joint_count(n):
    with pytest.raises(ConfigError) as info:
        ca.PeriodicTorque.build(n, amplitude=1.0)
    assert info.value.field == "disturbance.n"


def test_periodic_torque_still_takes_what_it_took():
    d = ca.PeriodicTorque.build(
        np.int64(2), amplitude=np.float32(0.5), offset=np.array([0.1, 0.2]), phase=(0, 1), period=3
    )
    np.testing.assert_array_equal(d.amplitude, [0.5, 0.5])
    np.testing.assert_array_equal(d.offset, [0.1, 0.2])
    np.testing.assert_array_equal(d.phase, [0.0, 1.0])
    assert d.period == 3.0 and isinstance(d.period, float)
    np.testing.assert_array_equal(ca.PeriodicTorque.build(2).amplitude, [0.0, 0.0])


@pytest.mark.parametrize(
    "scale",
    [1e308, 3.0, MAX_SCALE * (1 + 1e-9), -1e-12, np.inf, np.nan],
    ids=["1e308", "three", "just-above", "just-below-zero", "inf", "nan"],
)
@pytest.mark.hostile_api
def test_corrected_maps_refuse_a_scale_outside_its_bound(two_link, cycle, scale):
    with pytest.raises(ConfigError, match=r"must be in \[0, 2\]") as info:
        corrected_maps(two_link, cycle, 1e-2, scale=scale)
    assert info.value.field == "controller.options.scale"


def test_the_bound_is_where_the_correction_stops_helping(two_link, cycle):
    """Scaled by s, the map is off by |1 − s|·εL⁽¹⁾ to first order: s = 2 is as far off as s = 0, inside the bound."""
    eps = 1e-4
    exact = corrected_maps(two_link, cycle, eps, scale=1.0)
    none = corrected_maps(two_link, cycle, eps, scale=0.0)
    double = corrected_maps(two_link, cycle, eps, scale=MAX_SCALE)
    for k in range(3):
        off_none = np.linalg.norm(none["P"][k] - exact["P"][k])
        off_double = np.linalg.norm(double["P"][k] - exact["P"][k])
        assert off_none > 0 and off_double == pytest.approx(off_none, rel=1e-9)


@pytest.mark.hostile_cli
def test_a_scenario_with_a_huge_scale_is_refused_not_run(tmp_path, capsys):
    from problems import scenario_text

    from cyclic_arm.cli.app import main

    text = scenario_text(eps=1e-2, cycles=6).replace(
        'basis = "poly3"', 'basis = "poly3"\nlaw = "eps-corrected"\n[controller.options]\nscale = 1e308'
    )
    path = tmp_path / "s.toml"
    path.write_text(text)
    assert main(["run", str(path)]) == 2  # it used to run 6 cycles to a 0.78 rad error and exit 0
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: controller.options.scale: must be in [0, 2]")


# (id, law, options, the field)
LAW_OPTIONS = [
    ("paper-gain-string", "paper", {"gain": "x"}, "controller.gain"),
    ("paper-gain-text-number", "paper", {"gain": "0.5"}, "controller.gain"),
    ("paper-gain-bool", "paper", {"gain": True}, "controller.gain"),
    ("paper-gain-object", "paper", {"gain": object()}, "controller.gain"),
    ("paper-use-start-state-string", "paper", {"use_start_state": "no"}, "controller.options.use_start_state"),
    ("paper-use-start-state-number", "paper", {"use_start_state": 0}, "controller.options.use_start_state"),
    ("internal-gain-unstable", "internal-state", {"gain": 3.0}, "controller.options.gain"),
    ("internal-gain-string", "internal-state", {"gain": "1"}, "controller.options.gain"),
    ("internal-measured-number", "internal-state", {"measured": 3}, "controller.options.measured"),
    ("internal-measured-entry-number", "internal-state", {"measured": [1]}, "controller.options.measured"),
]


@pytest.mark.parametrize("case, law, options, field", LAW_OPTIONS, ids=[c[0] for c in LAW_OPTIONS])
@pytest.mark.hostile_api
def test_a_bad_law_option_raises_our_error_naming_it(cycle, case, law, options, field):
    with pytest.raises(CyclicArmError) as info:
        ca.CyclicController(cycle, law=law, law_options=options)
    assert info.value.field == field, (info.value.field, str(info.value))

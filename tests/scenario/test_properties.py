"""Property-based checks of the scenario parser (hypothesis)."""

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from cyclic_arm.errors import CyclicArmError
from cyclic_arm.scenario import parse_scenario

finite = st.floats(min_value=-3.0, max_value=3.0, allow_nan=False)


def render(points, durations, eps, gain, cycles):
    return (
        '[robot]\nname = "two_link_paper"\n[cycle]\n'
        f"points = {[[float(x) for x in p] for p in points]}\ndurations = {[float(d) for d in durations]}\n"
        f"[controller]\neps = {eps!r}\ngain = {gain!r}\n[simulation]\ncycles = {cycles}\n"
    )


@settings(max_examples=60, deadline=None)
@given(data=st.data(), n=st.integers(1, 7), r=st.integers(1, 5))
def test_valid_scenarios_round_trip(data, n, r):
    points = data.draw(st.lists(st.lists(finite, min_size=n, max_size=n), min_size=r, max_size=r))
    durations = data.draw(st.lists(st.floats(0.01, 10.0), min_size=r, max_size=r))
    eps = data.draw(st.floats(1e-6, 1.0))
    gain = data.draw(st.floats(0.01, 1.99))
    cycles = data.draw(st.integers(1, 1000))
    sc = parse_scenario(render(points, durations, eps, gain, cycles))
    np.testing.assert_array_equal(sc.cycle.points, np.array(points, float))
    np.testing.assert_array_equal(sc.cycle.durations, np.array(durations, float))
    assert sc.controller.eps == eps and sc.controller.gain == gain and sc.simulation.cycles == cycles


bad_value = st.one_of(
    st.just("nan"), st.just("inf"), st.just("-inf"), st.just('"text"'), st.just("true"), st.just("[]"),
    st.just("{}"), st.just("[[1.0], [2.0, 3.0]]"), st.just("0"), st.just("-1.0"),
)


@settings(max_examples=80, deadline=None)
@given(key=st.sampled_from(["points", "durations", "eps", "cycles"]), value=bad_value)
def test_bad_values_raise_config_errors_naming_the_field(key, value):
    text = render([[0.1, 0.2], [0.0, 0.0]], [1.0, 1.0], 1e-3, 0.5, 5)
    lines = [f"{key} = {value}" if line.startswith(f"{key} =") else line for line in text.splitlines()]
    try:
        sc = parse_scenario("\n".join(lines))
    except CyclicArmError as exc:
        assert exc.field is not None and exc.field.split(".")[0] in ("scenario", "cycle", "controller", "simulation")
        return
    # the few values that are legitimately accepted must parse to finite, positive settings
    assert math.isfinite(sc.controller.eps) and sc.controller.eps > 0
    assert np.all(sc.cycle.durations > 0) and sc.simulation.cycles >= 1


@settings(max_examples=150, deadline=None)
@given(text=st.text(max_size=200))
def test_arbitrary_text_never_crashes_the_parser(text):
    try:
        parse_scenario(text)
    except CyclicArmError:
        pass

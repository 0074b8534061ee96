"""Runs too large for the machine are refused before anything is allocated: exit 2, one line
giving the estimate and the limit, with the memory Python allocated on the way counted (no wall time)."""

from __future__ import annotations

import tracemalloc

import pytest
from problems import scenario_text

import cyclic_arm as ca
from cyclic_arm import RunOptions, simulate
from cyclic_arm.cli.app import main
from cyclic_arm.sim.budget import DEFAULT_MAX_MEMORY, DEFAULT_MAX_STEPS, check_run, estimate, limits

BASE = scenario_text(cycles=2)
POINTS = "[[0.7853981634, -0.7853981634], [0.7853981634, 0.0], [0.0, 0.0]]"
N_POINTS = 10**5
MANY = BASE.replace(POINTS, "[" + ",".join(["[0,0]"] * N_POINTS) + "]").replace(
    "durations = [1.0, 1.0, 1.0]", "durations = [" + ",".join(["1"] * N_POINTS) + "]")

#: Most Python may allocate before a refusal [bytes]: a 1e5-point file parses into about 100 MiB.
PEAK = 512 * 2**20

# (id, scenario text, extra argv, expected substrings of the one stderr line)
CASES = [
    ("cycles-1e9", BASE.replace("cycles = 2", "cycles = 1000000000"), [], ["simulation.cycles", "limit"]),
    ("cli-cycles-1e12", BASE, ["--cycles", "1e12"], ["simulation.cycles", "limit"]),
    ("dt-1e-7", BASE.replace("dt = 1e-3", "dt = 1e-7"), [], ["simulation.dt", "step buffers", "limit"]),
    ("points-1e5", MANY, [], ["cycle.points", "lifted form", "limit"]),
    ("legendre-2000", BASE.replace('basis = "poly3"', 'basis = "legendre:2000"'), [],
     ["controller.basis", "limit of 60"]),
    ("speed-1e-300", BASE, ["--viz", "--speed", "1e-300"], ["--speed", "1e-300"]),
]


@pytest.mark.parametrize("case, text, extra, match", CASES, ids=[c[0] for c in CASES])
@pytest.mark.hostile_cli
def test_huge_run_is_refused_quickly(tmp_path, capsys, case, text, extra, match):
    path = tmp_path / "s.toml"
    path.write_text(text)
    tracemalloc.start()
    try:
        code = main(["run", str(path), *extra])
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.count("\n") == 1 and err.startswith("error: ") and "Traceback" not in err
    for m in match:
        assert m in err, err
    print(f"{case}: peak {peak / 2**20:.1f} MiB")
    assert peak < PEAK  # what the refused run would need is terabytes; parsing the file is all that happened


@pytest.mark.hostile_cli
def test_check_samples_is_capped(tmp_path, capsys):
    path = tmp_path / "s.toml"
    path.write_text(BASE)
    tracemalloc.start()
    try:
        with pytest.raises(SystemExit) as info:
            main(["check", str(path), "--samples", "1e9"])
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    err = capsys.readouterr().err
    assert info.value.code == 2 and err.count("\n") == 1 and "--samples" in err and "limit" in err, err
    assert peak < PEAK


def test_estimate_counts_cycles_steps_and_buffers():
    need = estimate(cycles=10, r=3, state_width=6, n=2, p=6, steps=[1000, 1000, 1000], width=6)
    assert need.steps == 30_000
    assert need.buffers == 1001 * (6 + 10 + 1) * 8
    assert need.memory == 10 * 3 * (6 + 2 + 6 + 1) * 8 + need.buffers


def test_budget_is_overridable(monkeypatch):
    assert limits() == (DEFAULT_MAX_MEMORY, DEFAULT_MAX_STEPS)
    need = estimate(cycles=10, r=3, state_width=6, n=2, p=6, steps=[1000] * 3, width=6)
    check_run(need)
    with pytest.raises(ca.ConfigError, match="integration steps") as info:
        check_run(need, max_steps=10_000)
    assert info.value.field == "simulation.cycles"
    monkeypatch.setenv("CYCLIC_ARM_MAX_MEMORY", "1000")
    with pytest.raises(ca.ConfigError, match="step buffers") as info:
        check_run(need)
    assert info.value.field == "simulation.dt"
    monkeypatch.setenv("CYCLIC_ARM_MAX_MEMORY", "lots")
    with pytest.raises(ca.ConfigError) as info:
        check_run(need)
    assert info.value.field == "CYCLIC_ARM_MAX_MEMORY"


@pytest.mark.hostile_api
def test_simulate_refuses_before_allocating():
    robot = ca.load_robot("two_link_paper")
    ctrl = ca.CyclicController(ca.Cycle(points=[[0.5, -0.5], [0.0, 0.0]], durations=[1.0, 1.0]))
    tracemalloc.start()
    try:
        with pytest.raises(ca.ConfigError) as info:
            simulate(robot, ctrl, RunOptions(cycles=1, dt=1e-8))
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert info.value.field == "simulation.dt" and peak < 2**20  # the buffers of 1e8 steps were never allocated
    with pytest.raises(ca.ConfigError) as info:
        simulate(robot, ctrl, RunOptions(cycles=10**9))
    assert info.value.field == "simulation.cycles"
    with pytest.raises(ca.ConfigError) as info:
        simulate(robot, ctrl, RunOptions(cycles=3, max_steps=100))
    assert "limit of 100" in str(info.value)

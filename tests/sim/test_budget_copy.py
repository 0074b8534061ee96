"""The memory budget counts the recorded trajectory twice: its parts and the copy that assembles them.

A recorded run of the two-link arm at budgets set from the trajectory's size in closed form
(cycles · 3 intervals · 1000 steps, one sample a step, 1 + 3n doubles a sample). The recording
is cut at a quarter of the budget, so that its parts and their copy take at most half of it:
a long recording is cut, never refused, and the run allocates (tracemalloc's peak) within
the budget either way; a recording that fits whole is kept whole.
"""

from __future__ import annotations

import tracemalloc

import pytest
from problems import scenario_text

from cyclic_arm.errors import ConfigError
from cyclic_arm.scenario import load_scenario, run_scenario

CYCLES, N, STEPS_PER_CYCLE = 12, 2, 3000  # three intervals of 1 s at dt = 1e-3 s
#: [bytes] the recorded samples: t, q, q̇ and f (1 + 3n doubles) every step
TRAJECTORY = CYCLES * STEPS_PER_CYCLE * (1 + 3 * N) * 8


@pytest.mark.parametrize("share", [0.1, 0.2, 0.4, 0.7, 0.9])
def test_a_recorded_run_fits_its_budget_whole_or_cut(tmp_path, monkeypatch, share):
    """``share``: the trajectory's size over the budget."""
    budget = int(TRAJECTORY / share)
    monkeypatch.setenv("CYCLIC_ARM_MAX_MEMORY", str(budget))
    path = tmp_path / "s.toml"
    recorded = "[simulation]\nrecord = true\nrecord_every = 1"
    path.write_text(scenario_text(cycles=CYCLES).replace("[simulation]", recorded))
    sc = load_scenario(path)
    tracemalloc.start()
    try:
        res = run_scenario(sc)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak <= budget, (peak, budget)
    kept = res.trajectory.t.size * (1 + 3 * N) * 8
    if TRAJECTORY <= budget // 4 - 1024 * (1 + 3 * N) * 8:  # fits whole, with a part's margin
        assert "trajectory_incomplete" not in res.meta, res.meta
        assert res.trajectory.t.size == CYCLES * STEPS_PER_CYCLE
    else:
        assert "trajectory_incomplete" in res.meta and 0 < kept <= budget // 4
    assert res.cycles == CYCLES  # the recording never cuts the run


@pytest.mark.hostile_api
def test_a_run_whose_other_memory_is_over_the_budget_is_still_refused(tmp_path, monkeypatch):
    monkeypatch.setenv("CYCLIC_ARM_MAX_MEMORY", str(20_000))  # below the step buffers of a 1 s interval
    path = tmp_path / "s.toml"
    path.write_text(scenario_text(cycles=CYCLES).replace("[simulation]", "[simulation]\nrecord = true"))
    with pytest.raises(ConfigError) as err:
        run_scenario(load_scenario(path))
    assert "CYCLIC_ARM_MAX_MEMORY" in str(err.value)


def test_the_estimate_counts_the_copy_of_the_trajectory():
    from cyclic_arm.sim.budget import estimate

    sizes = {"cycles": 10, "r": 3, "state_width": 6, "n": 2, "p": 8, "steps": [1000] * 3, "width": 6}
    recorded = estimate(**sizes, record=True, record_every=1).memory
    bare = estimate(**sizes, record=False).memory
    assert recorded - bare == 2 * 10 * 3000 * (1 + 3 * 2) * 8  # well below the cap: counted whole, twice
    on_surface = estimate(**{**sizes, "width": 7}, record=True, record_every=1).memory  # one constraint row
    assert on_surface - estimate(**{**sizes, "width": 7}).memory == 2 * 10 * 3000 * (1 + 6 * 2 + 1) * 8

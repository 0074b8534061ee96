"""Unbounded work of check and region refused before it starts, and their progress lines.

Each refusal is checked without doing the work: the functions that would start it are
replaced by ones that fail the test, so a refusal that comes too late (or never) fails fast.
"""

from __future__ import annotations

import numpy as np
import pytest
from problems import BASE

import cyclic_arm.analysis.lyapunov as lyapunov_module
import cyclic_arm.analysis.plan as plan_module
import cyclic_arm.scenario.task as task_module
from cyclic_arm.analysis.feasibility import check_plan
from cyclic_arm.budgets import DEFAULT_MAX_PLAN_SAMPLES, check_lifted, check_plan_samples, check_simulations
from cyclic_arm.cli import stages
from cyclic_arm.cli.app import main
from cyclic_arm.errors import ConfigError
from cyclic_arm.scenario import build, parse_scenario
from cyclic_arm.studies import region
from cyclic_arm.studies.region import estimate_region


def _no_work(*_a, **_k):
    raise AssertionError("the work started before the budget refused it")


def _points_scenario(r: int) -> str:
    """The two-link arm on ``r`` joint points (small angles), 0.1 s apart."""
    pts = ", ".join(f"[{0.3 * np.sin(k):.6f}, {0.3 * np.cos(k):.6f}]" for k in range(r))
    return BASE.replace(
        "points = [[0.7853981633974483, -0.7853981633974483], [0.7853981633974483, 0.0], [0.0, 0.0]]",
        f"points = [{pts}]",
    ).replace("durations = [1.0, 1.0, 1.0]", f"durations = [{', '.join(['0.1'] * r)}]")


def _positions_scenario(r: int) -> str:
    """The two-link arm's tip on ``r`` task-space positions (x, y, 0) [m], in reach (links of 0.5 m)."""
    pos = ", ".join(f"[{0.75 + 0.05 * np.sin(k):.6f}, {0.4 + 0.05 * np.cos(k):.6f}, 0.0]" for k in range(r))
    return BASE.replace(
        "points = [[0.7853981633974483, -0.7853981633974483], [0.7853981633974483, 0.0], [0.0, 0.0]]",
        f'frame = "tip"\npositions = [{pos}]',
    ).replace("durations = [1.0, 1.0, 1.0]", f"durations = [{', '.join(['0.1'] * r)}]")


def _one_error_line(err: str, field: str) -> None:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and field in lines[0], err


# ---------------------------------------------------------------- task-space positions
@pytest.mark.hostile_api
def test_task_positions_over_the_lifted_budget_are_refused_before_inverse_kinematics(monkeypatch):
    # 10 000 positions of a 2-joint arm: the lifted form is 4 (60 000)² doubles, 115 GB
    monkeypatch.setattr(task_module, "solve_points", _no_work)
    with pytest.raises(ConfigError) as exc:
        parse_scenario(_positions_scenario(10_000))
    assert exc.value.field == "cycle.positions"


@pytest.mark.hostile_cli
def test_task_positions_over_the_budget_exit_2_naming_the_field(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(task_module, "solve_points", _no_work)
    path = tmp_path / "many.toml"
    path.write_text(_positions_scenario(3_000))
    assert main(["check", str(path)]) == 2
    _one_error_line(capsys.readouterr().err, "cycle.positions")


def test_a_few_task_positions_still_solve():
    sc = parse_scenario(_positions_scenario(3))
    assert sc.cycle.r == 3 and sc.task is not None


@pytest.mark.parametrize("r, n, refused", [(100, 6, False), (455, 6, False), (456, 6, True), (1000, 2, False)])
@pytest.mark.hostile_api
def test_the_lifted_budget_is_four_dense_matrices(r, n, refused):
    # 4 (r·3n)² doubles against 2 GiB: 455 points of 6 joints fit (1.9 GiB), 456 do not
    need = 4 * (r * 3 * n) ** 2 * 8
    assert (need > 2 * 1024**3) == refused
    if refused:
        with pytest.raises(ConfigError):
            check_lifted(r, n, field="cycle.positions", max_memory=2 * 1024**3)
    else:
        check_lifted(r, n, field="cycle.positions", max_memory=2 * 1024**3)


# ---------------------------------------------------------------- check on many points
@pytest.mark.hostile_cli
def test_check_on_1000_points_is_refused_before_the_plan(tmp_path, monkeypatch, capsys):
    # 1000 points × 401 samples: 4e5 plan samples, each an RNEA call, a Jacobian and its SVD
    monkeypatch.setattr(plan_module, "slow_states", _no_work)
    path = tmp_path / "many.toml"
    path.write_text(_points_scenario(1000))
    assert main(["check", str(path)]) == 2
    _one_error_line(capsys.readouterr().err, "cycle.points")


@pytest.mark.hostile_cli
def test_check_samples_over_the_budget_names_the_flag(monkeypatch, capsys, tmp_path):
    monkeypatch.setattr(plan_module, "slow_states", _no_work)
    path = tmp_path / "s.toml"
    path.write_text(BASE)
    assert main(["check", str(path), "--samples", "1e5"]) == 2  # 3 × 100 001 samples
    _one_error_line(capsys.readouterr().err, "--samples")


@pytest.mark.hostile_api
def test_check_plan_refuses_the_budget_in_the_api(monkeypatch):
    built = build(parse_scenario(BASE))
    monkeypatch.setattr(plan_module, "slow_states", _no_work)
    with pytest.raises(ConfigError) as exc:
        check_plan(built.controller, built.robot, samples=DEFAULT_MAX_PLAN_SAMPLES)
    assert exc.value.field == "samples"


@pytest.mark.parametrize(
    "r, samples, field",
    [(3, 400, None), (498, 400, None), (499, 400, "cycle.points"), (1, DEFAULT_MAX_PLAN_SAMPLES, "samples")],
)
@pytest.mark.hostile_api
def test_the_plan_budget_counts_intervals_times_samples(r, samples, field):
    # r (samples + 1) against 2e5: 498 × 401 = 199 698 fit, 499 × 401 = 200 099 do not
    if field is None:
        check_plan_samples(r, samples)
    else:
        with pytest.raises(ConfigError) as exc:
            check_plan_samples(r, samples)
        assert exc.value.field == field


# ---------------------------------------------------------------- region
@pytest.mark.hostile_cli
def test_region_with_a_million_levels_and_samples_is_refused_before_any_work(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(lyapunov_module, "lyapunov", _no_work)
    monkeypatch.setattr(region, "lyapunov", _no_work)
    path = tmp_path / "r.toml"
    path.write_text(BASE)
    assert main(["region", str(path), "--levels", "1000000", "--samples", "1000000"]) == 2
    _one_error_line(capsys.readouterr().err, "--samples")


@pytest.mark.hostile_cli
def test_region_max_radius_1e300_exits_2(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(lyapunov_module, "lyapunov", _no_work)
    monkeypatch.setattr(region, "lyapunov", _no_work)
    path = tmp_path / "r.toml"
    path.write_text(BASE)
    assert main(["region", str(path), "--max-radius", "1e300"]) == 2
    _one_error_line(capsys.readouterr().err, "--max-radius")


@pytest.mark.parametrize(
    "kw, field",
    [
        ({"levels": 10**6, "samples": 10**6}, "samples"),
        ({"levels": 10**5, "samples": 2}, "levels"),
        ({"max_radius": 1e300}, "max_radius"),
        ({"max_radius": 101.0}, "max_radius"),
    ],
)
@pytest.mark.hostile_api
def test_estimate_region_refuses_the_budget_in_the_api(kw, field, monkeypatch):
    sc = parse_scenario(BASE)
    ctrl = build(sc).controller
    monkeypatch.setattr(region, "lyapunov", _no_work)
    with pytest.raises(ConfigError) as exc:
        estimate_region(sc, ctrl, **kw)
    assert exc.value.field == field


@pytest.mark.hostile_api
def test_the_region_budget_is_the_steps_of_all_its_runs():
    # levels × samples runs of cycles × Σ δ/dt steps: 6 × 8 × 25 × 3000 = 3.6e6 steps fit in 1e9
    sc = parse_scenario(BASE)
    region.check_region(sc, levels=6, samples=8, max_radius=2.0, cycles=25)
    with pytest.raises(ConfigError):
        check_simulations(6 * 8, 25 * 3000, field="samples", max_steps=6 * 8 * 25 * 3000 - 1)


# ---------------------------------------------------------------- progress lines
@pytest.fixture
def forced(monkeypatch):
    """Progress lines from the first second: every stage says so as it starts."""
    monkeypatch.setattr(stages, "PROGRESS_AFTER", 0.0)


def test_check_prints_its_stages(forced, tmp_path, capsys):
    path = tmp_path / "s.toml"
    path.write_text(BASE)
    assert main(["check", str(path)]) == 0
    err = capsys.readouterr().err
    for stage in ("loading the robot", "planning the slow solution", "manipulability", "predicting the largest eps"):
        assert any(ln.startswith("check ") and stage in ln for ln in err.splitlines()), err


def test_bases_prints_its_stages(forced, tmp_path, capsys):
    path = tmp_path / "s.toml"
    path.write_text(BASE.replace("cycles = 6", "cycles = 2"))
    assert main(["bases", str(path), "--bases", "poly3,min-energy", "--workers", "1"]) == 0
    err = capsys.readouterr().err
    assert "slow plan of basis 'min-energy' (2/2)" in err
    assert "simulating the 2 bases (2/2 done)" in err


def test_no_progress_line_within_the_threshold(tmp_path, capsys, monkeypatch):
    # a threshold no test reaches: the thread never writes, whatever the machine's load
    monkeypatch.setattr(stages, "PROGRESS_AFTER", 1e9)
    path = tmp_path / "s.toml"
    path.write_text(BASE)
    assert main(["check", str(path)]) == 0
    assert "so far" not in capsys.readouterr().err

"""``check`` prints joint indices from 0, as the ``[constraint] independent`` key counts them."""

from __future__ import annotations

import re

from problems import SCENARIOS

from cyclic_arm.cli.app import main
from cyclic_arm.scenario import build, load_scenario


def _chart_line(out: str) -> str:
    return next(ln for ln in out.splitlines() if ln.startswith("chart ζ = q"))


def test_the_wall_chart_is_joint_0(capsys):
    # the paper's ζ = q1 (1-based, Section 3) is the shoulder: index 0, joint "joint1"
    assert main(["check", str(SCENARIOS / "wall_two_link.toml")]) == 0
    line = _chart_line(capsys.readouterr().out)
    assert line.startswith("chart ζ = q[0] ") and "joint1" in line


def test_the_printed_chart_is_the_independent_key_that_gives_it(tmp_path, capsys):
    # the same chart chosen by the key: what check prints can be pasted back into the scenario
    text = (SCENARIOS / "wall_two_link.toml").read_text().replace("[cycle]", "independent = [1]\n\n[cycle]", 1)
    path = tmp_path / "wall.toml"
    path.write_text(text)
    assert build(load_scenario(path)).controller.chart.independent.tolist() == [1]
    assert main(["check", str(path)]) == 0
    line = _chart_line(capsys.readouterr().out)
    assert re.match(r"chart ζ = q\[1\] ", line) and "joint2" in line


def test_the_panda_table_chart_lists_0_based_indices(capsys):
    sc = load_scenario(SCENARIOS / "panda_table.toml")
    chosen = build(sc).controller.chart.independent.tolist()
    assert main(["check", str(SCENARIOS / "panda_table.toml")]) == 0
    line = _chart_line(capsys.readouterr().out)
    assert line.startswith(f"chart ζ = q{chosen} ")
    assert min(chosen) >= 0 and max(chosen) <= 6  # seven arm joints, indices 0..6

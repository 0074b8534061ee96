"""``check`` and ``bases`` with ``eps = "auto"``: they work and say which ε they used (issue 27, item 3)."""

from __future__ import annotations

import re

import pytest
from problems import scenario_text

from cyclic_arm import load_robot
from cyclic_arm.cli.app import main
from cyclic_arm.scenario import parse_scenario
from cyclic_arm.scenario.build import resolve_eps

#: The paper arm's 3-point cycle, 3 cycles, with ε chosen by "auto".
AUTO = scenario_text(cycles=3).replace("eps = 0.001", 'eps = "auto"')
#: A number printed by the commands (4 significant digits).
NUM = r"([0-9.]+(?:e[+-]?[0-9]+)?)"


def auto_eps(basis: str = "poly3", gain: float = 0.5) -> float:
    """ε of "auto" for the paper arm's cycle, as ``run`` resolves it [s/(kg m²)]: every command must agree."""
    from dataclasses import replace

    sc = parse_scenario(AUTO)
    sc = replace(sc, controller=replace(sc.controller, basis=basis, gain=gain))
    return resolve_eps(sc, load_robot("two_link_paper"))[1]["eps"]


def test_check_with_auto_prints_the_eps_it_checked(tmp_path, capsys):
    f = tmp_path / "auto.toml"
    f.write_text(AUTO)
    assert main(["check", str(f), "--samples", "50"]) == 0
    out = capsys.readouterr().out
    m = re.search(rf'eps = "auto": {NUM}', out)
    assert m is not None, out
    assert float(m.group(1)) == pytest.approx(auto_eps(), rel=1e-3)
    assert f"at eps = {m.group(1)}:" in out  # the spectral radius is evaluated at that ε


def test_bases_with_auto_says_the_eps_of_each_basis(tmp_path, capsys):
    f = tmp_path / "auto.toml"
    f.write_text(AUTO)
    assert main(["bases", str(f), "--bases", "poly3,min-energy", "--workers", "1", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    expected = {b: auto_eps(b) for b in ("poly3", "min-energy")}
    assert expected["poly3"] != pytest.approx(expected["min-energy"], rel=1e-3)  # the basis changes the limit
    for text in (out, (tmp_path / "bases.md").read_text()):
        for basis, eps in expected.items():
            m = re.search(rf"{basis}: eps = {NUM}", text)
            assert m is not None, text
            assert float(m.group(1)) == pytest.approx(eps, rel=1e-3)


def test_bases_with_a_number_says_it_too(tmp_path, capsys):
    f = tmp_path / "fixed.toml"
    f.write_text(scenario_text(cycles=3))
    assert main(["bases", str(f), "--bases", "poly3", "--workers", "1"]) == 0
    assert "eps = 0.001 (the scenario's) for every basis" in capsys.readouterr().out

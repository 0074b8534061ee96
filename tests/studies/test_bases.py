"""Basis comparison and the region subcommand, on short runs."""

from dataclasses import replace
from importlib import resources

import numpy as np
import pytest

from cyclic_arm.cli.app import main
from cyclic_arm.scenario import load_scenario
from cyclic_arm.studies.bases import compare_bases, format_bases


def short_default(cycles=6):
    sc = load_scenario("two_link_paper")
    return replace(sc, simulation=replace(sc.simulation, cycles=cycles))


def test_compare_bases_rows():
    sc = short_default()
    rows = compare_bases(sc, ["poly3", "min-energy", "legendre:4"])
    assert [r.basis for r in rows] == ["poly3", "min-energy", "legendre:4"]
    steps = np.diff(np.vstack([sc.cycle.points[-1:], sc.cycle.points]), axis=0)
    e_min = sum(720 * d @ d / t**5 for d, t in zip(steps, sc.cycle.durations, strict=True))
    assert rows[1].energy == pytest.approx(e_min, rel=1e-10)
    assert rows[2].energy == pytest.approx(e_min, rel=1e-9)
    assert rows[0].energy > e_min  # poly3 pays for u(0) = 0
    assert rows[2].peak_torque == pytest.approx(rows[1].peak_torque, rel=1e-9)
    assert all(r.rate < 1 and not r.diverged for r in rows)
    assert format_bases(rows).count("\n") == 5


def test_region_and_bases_subcommands(tmp_path, capsys):
    f = tmp_path / "s.toml"
    text = (resources.files("cyclic_arm") / "scenarios/two_link_paper.toml").read_text()
    f.write_text(text.replace("cycles = 40", "cycles = 5"))
    assert main(["region", str(f), "--levels", "1", "--samples", "1", "--cycles", "5", "--workers", "1",
                 "--out", str(tmp_path)]) == 0
    assert "estimate: V(e) ≤" in (tmp_path / "region.txt").read_text()
    assert main(["bases", str(f), "--bases", "poly3,min-energy", "--workers", "1"]) == 0
    assert "| min-energy |" in capsys.readouterr().out
    assert main(["bases", str(f), "--bases", "legendre:2", "--workers", "1"]) == 2

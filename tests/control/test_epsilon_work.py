"""The first-order plant's work: both ε from one pass of RNEA, and ``check`` scans for the largest ε once."""

from __future__ import annotations

import numpy as np
from problems import BASE

import cyclic_arm.control.epsilon_limit as limit_module
from cyclic_arm import Cycle
from cyclic_arm.cli.app import main
from cyclic_arm.control.cyclic import CyclicController
from cyclic_arm.control.epsilon import corrected_maps, corrected_maps_at
from cyclic_arm.scenario import build, load_scenario

PAPER = [[np.pi / 4, -np.pi / 4], [np.pi / 4, 0.0], [0.0, 0.0]]


def test_maps_at_two_eps_are_the_maps_at_each_bit_for_bit(two_link):
    cycle = Cycle(np.array(PAPER), np.ones(3))
    pair = corrected_maps_at(two_link, cycle, (1.0, 2.0), accel_lag=5e-4)
    for eps, got in zip((1.0, 2.0), pair, strict=True):
        want = corrected_maps(two_link, cycle, eps, accel_lag=5e-4)
        for key in ("L", "P"):
            assert all(np.array_equal(a, b) for a, b in zip(got[key], want[key], strict=True))


def test_the_pair_takes_half_the_rnea_calls(two_link, monkeypatch):
    cycle = Cycle(np.array(PAPER), np.ones(3))
    calls = {"n": 0}
    rnea = type(two_link).inverse_dynamics

    def counted(self, *a, **k):
        calls["n"] += 1
        return rnea(self, *a, **k)

    monkeypatch.setattr(type(two_link), "inverse_dynamics", counted)
    corrected_maps(two_link, cycle, 1.0)
    one = calls["n"]
    calls["n"] = 0
    corrected_maps_at(two_link, cycle, (1.0, 2.0))
    assert calls["n"] == one  # the RNEA terms do not depend on ε


def _count_radii(monkeypatch) -> dict[str, int]:
    calls = {"n": 0}
    radius = limit_module.corrected_radius

    def counted(*a, **k):
        calls["n"] += 1
        return radius(*a, **k)

    monkeypatch.setattr(limit_module, "corrected_radius", counted)
    return calls


def test_check_with_eps_auto_scans_for_the_largest_eps_once(tmp_path, monkeypatch, capsys):
    # what building the scenario costs in ρ evaluations ("auto" scans there), then check in all
    path = tmp_path / "auto.toml"
    path.write_text(BASE.replace('law = "paper"', 'law = "paper"\neps = "auto"'))
    calls = _count_radii(monkeypatch)
    build(load_scenario(path))
    in_build = calls["n"]
    calls["n"] = 0
    main(["check", str(path)])
    assert "predicted largest eps" in capsys.readouterr().out
    # build's scan for "auto" alone: not a second scan, and ρ at the chosen ε is the build's record's
    assert calls["n"] == in_build, (calls["n"], in_build)


def test_check_with_eps_auto_computes_the_slow_radius_once(tmp_path, monkeypatch, capsys):
    """The slow closed loop's ρ is printed once, by the plan's report: the ε predictions do not redo it."""
    path = tmp_path / "auto.toml"
    path.write_text(BASE.replace('law = "paper"', 'law = "paper"\neps = "auto"'))
    calls = {"n": 0}
    slow = CyclicController.slow_radius

    def counted(self):
        calls["n"] += 1
        return slow(self)

    monkeypatch.setattr(CyclicController, "slow_radius", counted)
    main(["check", str(path)])
    assert "spectral radius of the slow closed loop" in capsys.readouterr().out
    assert calls["n"] == 1

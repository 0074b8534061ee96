"""``region`` with ``eps = "auto"``: ε resolved once, as ``run`` resolves it, and recorded (issue 27, item 2)."""

from __future__ import annotations

import importlib
import re
from dataclasses import replace

import pytest
from problems import scenario_text

from cyclic_arm import CyclicController, load_robot
from cyclic_arm.cli.app import main
from cyclic_arm.control.eps_auto import auto_eps
from cyclic_arm.scenario import parse_scenario
from cyclic_arm.studies.region import estimate_region

#: The module, not the function ``cyclic_arm.scenario.build`` that its package exports under the same name.
build_module = importlib.import_module("cyclic_arm.scenario.build")
#: The paper arm's 3-point cycle, 3 cycles, with ε chosen by "auto".
AUTO = scenario_text(cycles=3).replace("eps = 0.001", 'eps = "auto"')


def expected_auto(gain: float = 0.5, basis: str = "poly3") -> tuple[float, float]:
    """(predicted limit, ε) of "auto" for the paper arm's cycle, derived here from the predictor itself."""
    sc = parse_scenario(AUTO)
    ctrl = CyclicController(sc.cycle, gain=gain, basis=basis, law="paper")
    chosen = auto_eps(ctrl, load_robot("two_link_paper"), 1e-3)
    return chosen.limit, chosen.eps


@pytest.fixture
def count_predictions(monkeypatch):
    """Count the calls of the predictor that ``resolve_eps`` makes (serial runs: all in this process)."""
    calls = []
    real = build_module.auto_eps

    def counting(*args, **kwargs):
        calls.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(build_module, "auto_eps", counting)
    return calls


def test_estimate_region_resolves_auto_once_and_runs_at_that_eps(count_predictions):
    sc = parse_scenario(AUTO)
    ctrl = CyclicController(sc.cycle, gain=0.5)
    limit, eps = expected_auto()
    est = estimate_region(sc, ctrl, levels=1, samples=2, max_radius=0.1, cycles=3)
    assert len(count_predictions) == 1  # once for the study, not once per simulated sample
    assert est.eps == pytest.approx(eps, rel=1e-12)
    assert est.eps_auto["eps"] == pytest.approx(eps, rel=1e-12)
    assert est.eps_auto["predicted_limit"] == pytest.approx(limit, rel=1e-12)
    told = f"ε = {eps:.4g} (\"auto\": within 25 % of the fastest predicted rate; ρ < 1 up to {limit:.4g})"
    assert told in est.format()
    # the samples ran at that ε: the same study at the number gives the same outcomes
    fixed = replace(sc, controller=replace(sc.controller, eps=eps))
    ref = estimate_region(fixed, ctrl, levels=1, samples=2, max_radius=0.1, cycles=3)
    assert est.levels == ref.levels and ref.eps_auto is None
    assert "\"auto\"" not in ref.format()


def test_region_command_with_eps_auto_prints_and_writes_the_eps_it_used(tmp_path, capsys, count_predictions):
    f = tmp_path / "auto.toml"
    f.write_text(AUTO)
    code = main(["region", str(f), "--levels", "1", "--samples", "1", "--cycles", "3", "--max-radius", "0.1",
                 "--workers", "1", "--out", str(tmp_path)])
    out = capsys.readouterr().out
    assert code == 0
    assert len(count_predictions) == 1
    limit, eps = expected_auto()
    text = (tmp_path / "region.txt").read_text()
    for where in (out, text):
        m = re.search(r"ε = ([0-9.e+-]+) \(\"auto\": within 25 % of the fastest predicted rate; ρ < 1 up to "
                      r"([0-9.e+-]+)\)", where)
        assert m is not None, where
        assert float(m.group(1)) == pytest.approx(eps, rel=1e-3)  # printed to 4 digits
        assert float(m.group(2)) == pytest.approx(limit, rel=1e-3)
    assert eps <= 0.5 * limit


@pytest.mark.hostile_cli
def test_region_with_auto_and_a_bad_corrected_option_is_one_line(tmp_path, capfd):
    f = tmp_path / "bad.toml"
    f.write_text(AUTO.replace('basis = "poly3"', 'basis = "poly3"\nlaw = "eps-corrected"\noptions = { scale = 9.0 }'))
    assert main(["region", str(f), "--levels", "1", "--samples", "1", "--cycles", "2", "--workers", "1"]) == 2
    err = [line for line in capfd.readouterr().err.strip().splitlines() if line.startswith(("error", "Traceback"))]
    assert len(err) == 1 and err[0].startswith("error: controller.options.scale:"), err

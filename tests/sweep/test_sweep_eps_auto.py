"""``sweep`` with ``eps = "auto"``: ε resolved per combination as ``run`` does, recorded in sweep.csv (issue 27)."""

from __future__ import annotations

import csv
import importlib
import json

import pytest
from problems import scenario_text

from cyclic_arm import CyclicController, load_robot
from cyclic_arm.cli.app import main
from cyclic_arm.control.eps_auto import auto_eps
from cyclic_arm.scenario import parse_scenario
from cyclic_arm.sweep import format_csv, format_markdown, parse_sweep, run_sweep
from cyclic_arm.sweep.executors import process_pool

#: The module, not the function ``cyclic_arm.scenario.build`` that its package exports under the same name.
build_module = importlib.import_module("cyclic_arm.scenario.build")
#: The paper arm's 3-point cycle, 3 cycles, with ε chosen by "auto".
AUTO = scenario_text(cycles=3).replace("eps = 0.001", 'eps = "auto"')
#: Two gains: law (5)'s gain changes the predicted largest ε, so each combination has its own "auto".
GAINS = AUTO + "\n[sweep]\ngain = [0.5, 1.0]\n"


def predicted(gain: float, basis: str = "poly3") -> tuple[float, float]:
    """(ε of "auto", the predicted largest ε) of the paper arm's cycle, from the predictor itself."""
    ctrl = CyclicController(parse_scenario(AUTO).cycle, gain=gain, basis=basis, law="paper")
    chosen = auto_eps(ctrl, load_robot("two_link_paper"), 1e-3)
    return chosen.eps, chosen.limit


def read_csv(path) -> list[dict[str, str]]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_cli_sweep_with_auto_records_each_runs_eps_and_writes_the_report(tmp_path, capsys):
    f = tmp_path / "auto.toml"
    f.write_text(GAINS)
    out = tmp_path / "o"
    assert main(["sweep", str(f), "--out", str(out), "--workers", "1"]) == 0
    rows = read_csv(out / "sweep.csv")
    auto = {g: predicted(g) for g in (0.5, 1.0)}
    assert auto[0.5][0] != pytest.approx(auto[1.0][0], rel=1e-3)  # so one ε for the whole sweep would be wrong
    assert [float(r["gain"]) for r in rows] == [0.5, 1.0]
    for r in rows:
        eps, limit = auto[float(r["gain"])]
        assert float(r["eps"]) == pytest.approx(eps, rel=1e-12)
        assert float(r["eps_auto_limit"]) == pytest.approx(limit, rel=1e-12)
    md = (out / "sweep.md").read_text()
    assert f"| {auto[0.5][0]:g} (auto) | 0.5 | poly3 |" in md
    assert f"| {auto[1.0][0]:g} (auto) | 1 | poly3 |" in md
    assert (out / "sweep.png").stat().st_size > 1000
    assert "eps = \"auto\"" in capsys.readouterr().err  # the wait for the predictions is announced


def test_sweep_eps_is_the_eps_run_chooses(tmp_path):
    f = tmp_path / "auto.toml"
    f.write_text(AUTO)
    assert main(["run", str(f), "--out", str(tmp_path / "run")]) == 0
    auto = json.loads((tmp_path / "run" / "summary.json").read_text())
    auto = auto["eps_auto"] if "eps_auto" in auto else auto["meta"]["eps_auto"]
    (row,) = run_sweep(parse_sweep(AUTO + "\n[sweep]\ngain = [0.5]\n"))
    assert row["eps"] == auto["eps"] and row["eps_auto_limit"] == auto["predicted_limit"]


def test_auto_is_predicted_once_per_gain_and_basis_before_any_run(monkeypatch):
    calls = []
    real = build_module.auto_eps

    def counting(ctrl, robot, dt, **kwargs):
        calls.append(ctrl)
        return real(ctrl, robot, dt, **kwargs)

    monkeypatch.setattr(build_module, "auto_eps", counting)
    spec = parse_sweep(AUTO + '\n[sweep]\ngain = [0.5, 1.0]\namplitude = [0.0, 0.1]\n')
    rows = run_sweep(spec)
    assert len(rows) == 4 and len(calls) == 2  # the disturbance does not change the prediction
    assert [r["eps"] for r in rows[:2]] == [rows[0]["eps"]] * 2 and rows[0]["eps"] != rows[2]["eps"]


def test_auto_next_to_numbers_in_the_sweep_list():
    spec = parse_sweep(AUTO.replace('eps = "auto"', "eps = 0.002") + '\n[sweep]\neps = ["auto", 1e-3]\n')
    rows = run_sweep(spec)
    eps, limit = predicted(0.5)
    assert [r["eps"] for r in rows] == [pytest.approx(eps, rel=1e-12), 1e-3]
    assert rows[0]["eps_auto_limit"] == pytest.approx(limit, rel=1e-12) and rows[1]["eps_auto_limit"] is None
    table = format_markdown(rows)
    assert "| 0.001 | 0.5 | poly3 |" in table and table.count("(auto)") == 1
    assert "\n1,0.001,0.5,poly3,," in format_csv(rows)


def test_process_pool_equals_serial_with_auto(tmp_path):
    spec = parse_sweep(GAINS)
    serial = run_sweep(spec)
    with process_pool(2) as ex:
        par = run_sweep(spec, executor=ex, out=tmp_path)
    assert (tmp_path / "sweep.csv").read_text() == format_csv(serial) == format_csv(par)


@pytest.mark.parametrize("text, field", [
    (GAINS.replace('basis = "poly3"', 'basis = "poly3"\nlaw = "eps-corrected"\noptions = { scale = -1.0 }'),
     "controller.options.scale"),
    (AUTO + '\n[sweep]\neps = ["fast"]\n', "sweep.eps[0]"),
    (AUTO + '\n[sweep]\neps = ["AUTO"]\n', "sweep.eps[0]"),
    (GAINS.replace("[0.0, 0.0]]", "[0.0, 0.0, 0.0]]"), "cycle.points"),  # a 3-joint point on the 2-joint arm
])
@pytest.mark.hostile_cli
def test_bad_auto_sweeps_are_one_line_before_any_run(tmp_path, capfd, text, field):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    out = tmp_path / "o"
    assert main(["sweep", str(f), "--out", str(out), "--workers", "1"]) == 2
    err = [line for line in capfd.readouterr().err.strip().splitlines() if line.startswith(("error", "Traceback"))]
    assert len(err) == 1 and err[0].startswith(f"error: {field}:"), err
    assert not (out / "sweep.csv").exists()


def test_a_sweep_resolves_auto_for_the_corrected_law_as_run_does():
    from dataclasses import replace

    from cyclic_arm.scenario.build import resolve_eps

    text = GAINS.replace('basis = "poly3"', 'basis = "poly3"\nlaw = "eps-corrected"')
    rows = run_sweep(parse_sweep(text))
    sc = parse_scenario(AUTO.replace('basis = "poly3"', 'basis = "poly3"\nlaw = "eps-corrected"'))
    for row in rows:
        one = replace(sc, controller=replace(sc.controller, gain=row["gain"]))
        assert row["eps"] == resolve_eps(one, load_robot("two_link_paper"))[1]["eps"]
        assert row["final_position"] < 1e-6  # 3 cycles: the corrected law converges at the ε it chose

"""Sweep files, serial runs and interruption."""

from pathlib import Path

import numpy as np
import pytest
from problems import BASE, TINY

from cyclic_arm import CyclicController, PeriodicTorque, RunOptions, load_robot, simulate
from cyclic_arm.cli.app import main
from cyclic_arm.errors import ConfigError, CyclicArmError
from cyclic_arm.sweep import format_csv, parse_sweep, run_sweep
from cyclic_arm.sweep.executors import process_pool

ROOT = Path(__file__).resolve().parents[2]

def test_points_are_the_product_in_order():
    spec = parse_sweep(BASE + '[sweep]\neps = [1e-3, 3e-3]\ngain = [0.5]\nbasis = ["poly3", "min-energy"]\n'
                       "amplitude = [0.0, [0.5, 0.3]]\n")
    pts = spec.points()
    assert len(pts) == 8 and [p.index for p in pts] == list(range(8))
    assert [(p.eps, p.basis, p.amplitude) for p in pts[:4]] == [
        (1e-3, "poly3", 0.0), (1e-3, "poly3", (0.5, 0.3)), (1e-3, "min-energy", 0.0), (1e-3, "min-energy", (0.5, 0.3))]
    sc = pts[1].scenario(spec.scenario)
    assert sc.disturbance == {"amplitude": (0.5, 0.3)} and sc.controller.eps == 1e-3


def test_missing_keys_keep_the_scenario_values():
    spec = parse_sweep(BASE + "[sweep]\neps = [2e-3]\n")
    (p,) = spec.points()
    assert (p.gain, p.basis, p.amplitude) == (0.5, "poly3", None)


@pytest.mark.parametrize("table, field", [
    ("", "sweep"),
    ("[sweep]\nepsilon = [1e-3]\n", "sweep.epsilon"),
    ("[sweep]\neps = [0.0]\n", "sweep.eps[0]"),
    ("[sweep]\neps = []\n", "sweep.eps"),
    ('[sweep]\nbasis = ["poly3", 3]\n', "sweep.basis"),
    ('[sweep]\namplitude = [[1.0, "a"]]\n', "sweep.amplitude[0][1]"),
])
@pytest.mark.hostile_api
def test_bad_sweep_files(table, field):
    with pytest.raises(ConfigError) as err:
        parse_sweep(BASE + table)
    assert err.value.field == field


@pytest.mark.parametrize("table, field", [
    ("[sweep]\ngain = [2.5]\n", "sweep.gain"),
    ('[sweep]\nbasis = ["legendre:2"]\n', "sweep.basis"),
    ("[sweep]\namplitude = [[1.0, 2.0, 3.0]]\n", "sweep.amplitude[0]"),
])
@pytest.mark.hostile_api
def test_bad_values_are_refused_before_any_run(table, field):
    with pytest.raises(CyclicArmError) as err:
        run_sweep(parse_sweep(BASE + table))
    assert err.value.field == field


def test_rows_match_direct_simulations():
    spec = parse_sweep(BASE + '[sweep]\neps = [1e-3]\ngain = [1.0]\nbasis = ["min-energy"]\namplitude = [0.4]\n')
    (row,) = run_sweep(spec)
    robot = load_robot("two_link_paper")
    ctrl = CyclicController(spec.scenario.cycle, gain=1.0, basis="min-energy")
    res = simulate(robot, ctrl, RunOptions(cycles=6, eps=1e-3, dt=1e-3, initial_offset=np.array([0.05, -0.05])),
                   disturbance=PeriodicTorque.build(2, amplitude=0.4))
    e = res.errors["position"].max(axis=1)
    assert np.all(e > 1e-11)
    assert row["rate"] == pytest.approx(np.exp(np.mean(np.diff(np.log(e)))), rel=1e-9)
    assert row["final_position"] == pytest.approx(e[-1], rel=1e-12)
    assert row["diverged"] is False and row["cycles"] == 6
    assert row["cycles_to_1e-6"] == (None if e[-1] >= 1e-6 else int(np.flatnonzero(e >= 1e-6)[-1]) + 2)


def test_interrupted_sweep_keeps_completed_rows(tmp_path):
    spec = parse_sweep(TINY)

    def stop_after_two(done, total):
        if done == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep(spec, out=tmp_path, progress=stop_after_two)
    lines = (tmp_path / "sweep.csv").read_text().splitlines()
    assert len(lines) == 3 and lines[1].startswith("0,") and lines[2].startswith("1,")
    assert not [p for p in tmp_path.iterdir() if p.name != "sweep.csv"]  # no temporary files left


def test_process_pool_equals_serial(tmp_path):
    spec = parse_sweep(TINY)
    serial = run_sweep(spec)
    with process_pool(2) as ex:
        par = run_sweep(spec, executor=ex, out=tmp_path)
    assert format_csv(par) == format_csv(serial)
    assert (tmp_path / "sweep.csv").read_text() == format_csv(serial)


def test_cli_sweep_writes_csv_table_and_plot(tmp_path, capsys):
    f = tmp_path / "s.toml"
    f.write_text(BASE + '[sweep]\neps = [1e-3, 1e-2]\ngain = [0.5]\nbasis = ["poly3"]\n')
    assert main(["sweep", str(f), "--out", str(tmp_path / "o"), "--workers", "1"]) == 0
    csv = (tmp_path / "o" / "sweep.csv").read_text().splitlines()
    assert csv[0].split(",")[:8] == ["index", "eps", "gain", "basis", "amplitude", "rate", "cycles_to_1e-6",
                                     "final_position"]
    assert "diverged" in csv[0] and len(csv) == 3
    assert (tmp_path / "o" / "sweep.png").stat().st_size > 1000
    assert "| 0.01 | 0.5 | poly3 |" in (tmp_path / "o" / "sweep.md").read_text()
    with pytest.raises(SystemExit) as ex:
        main(["sweep", str(f), "--workers", "0"])
    assert ex.value.code == 2
    assert main(["sweep", str(tmp_path / "missing.toml")]) == 2
    assert "error:" in capsys.readouterr().err


def test_example_sweep_file_parses():
    spec = parse_sweep((ROOT / "examples/sweeps/two_link.toml").read_text())
    assert len(spec.points()) == 30

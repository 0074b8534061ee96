"""Short runs stay serial: a local pool is started only when the first run says it pays."""

from __future__ import annotations

import pytest
from problems import TINY

from cyclic_arm.sweep import format_csv, parse_sweep, run_sweep
from cyclic_arm.sweep import run as sweep_run
from cyclic_arm.sweep.executors import process_pool


def test_short_runs_stay_in_this_process_and_give_the_serial_rows(monkeypatch):
    notes = []
    monkeypatch.setattr(sweep_run, "WORKER_START_S", 1e9)  # workers would never pay
    spec = parse_sweep(TINY)
    with process_pool(2) as pool:
        rows = run_sweep(spec, executor=pool, serial_when_short=True, note=notes.append)
        assert not pool._processes  # no worker was ever spawned
    assert format_csv(rows) == format_csv(run_sweep(spec))
    assert len(notes) == 1 and "serially" in notes[0]


def test_long_runs_go_to_the_pool(monkeypatch):
    notes = []
    monkeypatch.setattr(sweep_run, "WORKER_START_S", 0.0)  # workers always pay
    spec = parse_sweep(TINY)
    with process_pool(2) as pool:
        rows = run_sweep(spec, executor=pool, serial_when_short=True, note=notes.append)
        assert pool._processes  # the rest ran on the workers
    assert format_csv(rows) == format_csv(run_sweep(spec)) and notes == []


@pytest.mark.parametrize("first_s, runs, serial", [(0.1, 16, True), (0.1, 256, False), (5.0, 2, True), (5.0, 5, False)])
def test_the_choice_weighs_the_serial_time_against_starting_the_workers(first_s, runs, serial):
    """Serial when the rest, t·(runs − 1), is no longer than t·⌈(runs − 1)/slots⌉ plus starting the workers."""
    assert sweep_run.stays_serial(first_s, runs - 1, slots=2, start_s=2.0) is serial


def test_the_cli_says_it_stays_serial_by_default_and_honours_workers(tmp_path, capsys, monkeypatch):
    from cyclic_arm.cli import main

    monkeypatch.setattr(sweep_run, "WORKER_START_S", 1e9)
    f = tmp_path / "tiny.toml"
    f.write_text(TINY)
    assert main(["sweep", str(f), "--out", str(tmp_path / "a")]) == 0
    assert "serially, sooner than starting" in capsys.readouterr().err
    assert main(["sweep", str(f), "--out", str(tmp_path / "b"), "--workers", "2"]) == 0
    assert "serially" not in capsys.readouterr().err  # an explicit --workers is a request, not a hint
    assert (tmp_path / "a" / "sweep.csv").read_text() == (tmp_path / "b" / "sweep.csv").read_text()

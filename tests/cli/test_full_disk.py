"""A full disk under ``cyclic-arm``: one line naming the file, exit 2, the previous results kept, no temporary file.

The disk is a small real tmpfs (skipped where it cannot be mounted) or a byte quota on the files the
atomic writers open (everywhere). Also: an aborted save is judged by the run id in the summary, and
running out of memory in any command is one line.
"""

from __future__ import annotations

import signal
from pathlib import Path

import numpy as np
import pytest
from fulldisk import Quota, fill, temporaries, tmpfs
from problems import scenario_text

from cyclic_arm.cli import app
from cyclic_arm.cli.app import main
from cyclic_arm.results import Results


def _scenario(tmp_path: Path, cycles: int = 2) -> str:
    path = tmp_path / f"s{cycles}.toml"
    path.write_text(scenario_text(cycles=cycles))
    return str(path)


def _one_error_line(err: str) -> str:
    lines = [line for line in err.splitlines() if line.startswith("error:")]
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


@pytest.mark.parametrize("leave", [0, 2048, 8192, 12288, 16384, 24576])
@pytest.mark.hostile_cli
def test_run_out_on_a_full_tmpfs_keeps_the_previous_pair_and_names_the_file(tmp_path, capsys, leave):
    scenario = _scenario(tmp_path)
    with tmpfs(tmp_path / "fs") as fs:
        out = fs / "out"
        assert main(["run", _scenario(tmp_path, cycles=1), "--out", str(out)]) == 0
        before = Results.load(out)
        capsys.readouterr()
        filler = fill(fs, leave)
        code = main(["run", scenario, "--out", str(out)])
        err = capsys.readouterr().err
        after = Results.load(out)  # the old pair or the new one: never nothing
        if code == 2:
            line = _one_error_line(err)
            assert "None" not in line and "No space left on device" in line, line
            assert str(out / "result.npz") in line or str(out / "summary.json") in line, line
            assert "still holds the previous result" in line, line
            assert after.cycles == before.cycles == 1
        else:
            assert code == 0 and after.cycles == 2, err
        assert temporaries(out) == []
        filler.unlink()


@pytest.mark.parametrize("left", [0, 100, 2000, 5000])
@pytest.mark.hostile_cli
def test_run_out_on_a_quota_keeps_the_previous_pair_and_names_the_file(tmp_path, monkeypatch, capsys, left):
    out = tmp_path / "out"
    assert main(["run", _scenario(tmp_path, cycles=1), "--out", str(out)]) == 0
    capsys.readouterr()
    Quota(left).install(monkeypatch)
    assert main(["run", _scenario(tmp_path), "--out", str(out)]) == 2
    line = _one_error_line(capsys.readouterr().err)
    assert line.startswith("error: --out: cannot write ") and "None" not in line, line
    assert "still holds the previous result" in line, line
    monkeypatch.undo()
    assert Results.load(out).cycles == 1 and temporaries(out) == []


@pytest.mark.parametrize(
    ("argv", "written"),
    [
        (["check", "{s}", "--out", "{d}"], "plan.csv"),
        (["run", "{s}", "--plots", "{d}"], ".png"),
        (["bases", "{s}", "--bases", "poly3", "--workers", "1", "--out", "{d}"], "bases.md"),
    ],
    ids=["check-out", "run-plots", "bases-out"],
)
@pytest.mark.parametrize("left", [0, 200])
@pytest.mark.hostile_cli
def test_every_output_on_a_full_disk_is_one_line_naming_the_file(tmp_path, monkeypatch, capsys, argv, written, left):
    out = tmp_path / "out"
    out.mkdir()
    Quota(left).install(monkeypatch)
    code = main([a.format(s=_scenario(tmp_path), d=out) for a in argv])
    line = _one_error_line(capsys.readouterr().err)
    assert code == 2 and "None" not in line and written in line and str(out) in line, line
    assert temporaries(out) == []


def test_an_aborted_save_is_judged_by_the_run_id_not_by_equal_facts(tmp_path, monkeypatch, capsys):
    """The previous pair has the same wall time, steps and cycles as this run: still it is the previous one."""
    from cyclic_arm import results as results_module
    from cyclic_arm import scenario as scenario_module

    out = tmp_path / "out"
    rng = np.random.default_rng(3)
    canned = Results(
        robot="two_link_paper",
        nv=2,
        r=3,
        blocks=("position",),
        errors={"position": rng.random((2, 3))},
        states=rng.random((2, 3, 6)),
        targets=rng.random((3, 6)),
        torques=rng.random((2, 3, 2)),
        controls=rng.random((2, 3, 8)),
        wall_time_s=0.25,
        steps=6000,
    )
    canned.save(out)  # the previous pair: another run with the same facts
    monkeypatch.setattr(scenario_module, "run_scenario", lambda *a, **k: canned)

    def three_interrupts(*args, **kwargs):
        for _ in range(3):
            signal.raise_signal(signal.SIGINT)

    monkeypatch.setattr(results_module, "remove_stale_temporaries", three_interrupts)
    assert main(["run", _scenario(tmp_path), "--out", str(out)]) == 130
    err = capsys.readouterr().err
    assert "of this run were not written" in err and "still holds the previous result" in err, err
    assert "of this run were written" not in err


@pytest.mark.parametrize("command", ["robots", "laws", "check", "bases", "region", "sweep", "paper", "native"])
@pytest.mark.hostile_cli
def test_running_out_of_memory_in_any_command_is_one_line(tmp_path, monkeypatch, capsys, command):
    def exhausted(args):
        raise MemoryError

    monkeypatch.setitem(app.HANDLERS, command, exhausted)
    argv = {"robots": [], "laws": [], "native": [], "paper": ["--out", str(tmp_path / "p")]}.get(
        command, [_scenario(tmp_path)]
    )
    assert main([command, *argv]) == 2
    line = _one_error_line(capsys.readouterr().err)
    assert "ran out of memory" in line and "CYCLIC_ARM_MAX_MEMORY" in line, line

"""``sweep.csv`` on a full disk: a row is in the file whole or not at all; a new sweep removes the old report.

The runs are replaced by a made-up row (the writer is under test, not the simulation), so a sweep
of thousands of rows takes a moment. The full disk is a short ``os.write`` at every offset of a
row, and a small real tmpfs (skipped where it cannot be mounted) at several fill levels.
"""

from __future__ import annotations

import csv
import errno
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from fulldisk import fill, temporaries, tmpfs
from problems import BASE

from cyclic_arm.cli.app import main
from cyclic_arm.sweep import run as sweep_run
from cyclic_arm.sweep.run import COLUMNS

#: Columns of a row.
WIDTH = len(COLUMNS)


def _sweep_file(tmp_path: Path, runs: int) -> str:
    eps = ", ".join(f"{1e-3 * (1 + i / runs):.12g}" for i in range(runs))
    path = tmp_path / "sweep.toml"
    path.write_text(BASE + f'[sweep]\neps = [{eps}]\ngain = [0.5]\nbasis = ["poly3"]\n')
    return str(path)


def _made_up_row(base, point) -> dict:
    """A row of the real columns, with numbers of full precision (rows of about 200 bytes)."""
    x = 1.0 / (point.index + 3)
    return {
        "index": point.index,
        "eps": point.eps,
        "gain": point.gain,
        "basis": point.basis,
        "amplitude": point.amplitude,
        "rate": x / 7,
        "cycles_to_1e-6": 12,
        "final_position": x / 11,
        "final_velocity": x / 13,
        "final_acceleration": x / 17,
        "diverged": False,
        "cycles": 6,
        "slow_radius": x / 19,
        "eps_auto_limit": None,
    }


def _lines(path: Path) -> list[list[str]]:
    with open(path, newline="") as fh:
        return list(csv.reader(fh))


def _assert_whole(path: Path) -> int:
    """Every line of ``path`` has every column and ends with a newline; returns the row count."""
    data = path.read_bytes()
    assert data.endswith(b"\n"), data[-80:]
    lines = _lines(path)
    assert lines[0] == list(COLUMNS)
    torn = [row for row in lines if len(row) != WIDTH]
    assert torn == [], torn[:3]
    return len(lines) - 1


@pytest.fixture()
def fast_runs(monkeypatch):
    monkeypatch.setattr(sweep_run, "run_point", _made_up_row)


def _short_write_after(monkeypatch, rows_ok: int, cut: int) -> None:
    """``os.write`` of sweep rows: ``rows_ok`` rows go through, then one is cut after ``cut`` bytes, then ENOSPC."""
    real = os.write
    state = {"rows": 0, "full": False}

    def write(fd, data):
        if os.fstat(fd).st_size == 0 or not bytes(data[:1]).isdigit():  # the header, or not a row
            return real(fd, data)
        if state["full"]:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        if state["rows"] < rows_ok:
            state["rows"] += 1
            return real(fd, data)
        state["full"] = True
        return real(fd, bytes(data[:cut])) if cut else _raise_enospc()

    monkeypatch.setattr(os, "write", write)


def _raise_enospc():
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


@pytest.mark.parametrize("cut", [0, 1, 2, 4, 8, 16, 32, 64, 100, 150])
@pytest.mark.hostile_cli
def test_a_row_cut_short_by_a_full_disk_is_taken_back(tmp_path, monkeypatch, capsys, fast_runs, cut):
    out = tmp_path / "out"
    _short_write_after(monkeypatch, 35, cut)
    assert main(["sweep", _sweep_file(tmp_path, 60), "--out", str(out), "--workers", "1"]) == 2
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.startswith("error:")]
    assert len(lines) == 1 and str(out / "sweep.csv") in lines[0] and "No space left on device" in lines[0], err
    monkeypatch.undo()
    assert _assert_whole(out / "sweep.csv") == 35


@pytest.mark.parametrize("leave", [0, 1000, 4096, 6000, 9000, 16384])
@pytest.mark.hostile_cli
def test_a_sweep_on_a_full_tmpfs_keeps_whole_rows_only(tmp_path, capsys, fast_runs, leave):
    sweep = _sweep_file(tmp_path, 400)  # about 80 KB of rows
    with tmpfs(tmp_path / "fs", size=64 * 1024) as fs:
        out = fs / "out"
        out.mkdir()
        filler = fill(fs, leave)
        code = main(["sweep", sweep, "--out", str(out), "--workers", "1"])
        err = capsys.readouterr().err
        assert code == 2, err
        line = [x for x in err.splitlines() if x.startswith("error:")]
        assert len(line) == 1 and "None" not in line[0] and str(out) in line[0], err
        if (out / "sweep.csv").exists():
            _assert_whole(out / "sweep.csv")
        assert temporaries(out) == []
        filler.unlink()


def _old_report(out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    (out / "sweep.md").write_text("| the previous sweep |\n")
    (out / "sweep.png").write_bytes(b"\x89PNG previous")


def test_an_interrupted_sweep_leaves_no_previous_report(tmp_path, monkeypatch, capsys):
    out = tmp_path / "out"
    _old_report(out)

    def interrupted(base, point):
        raise KeyboardInterrupt

    monkeypatch.setattr(sweep_run, "run_point", interrupted)
    assert main(["sweep", _sweep_file(tmp_path, 4), "--out", str(out), "--workers", "1"]) == 130
    assert sorted(p.name for p in out.iterdir()) == ["sweep.csv"]


def test_a_sweep_too_large_for_a_report_leaves_no_previous_report(tmp_path, capsys, fast_runs):
    from cyclic_arm.cli.design import REPORT_ROWS

    out = tmp_path / "out"
    _old_report(out)
    assert main(["sweep", _sweep_file(tmp_path, REPORT_ROWS + 1), "--out", str(out), "--workers", "1"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["sweep.csv"]
    assert _assert_whole(out / "sweep.csv") == REPORT_ROWS + 1


def test_a_finished_sweep_replaces_the_previous_report(tmp_path, capsys, fast_runs):
    out = tmp_path / "out"
    _old_report(out)
    assert main(["sweep", _sweep_file(tmp_path, 3), "--out", str(out), "--workers", "1"]) == 0
    assert "previous" not in (out / "sweep.md").read_text()
    assert (out / "sweep.png").read_bytes().startswith(b"\x89PNG\r\n")


def test_a_report_path_that_is_a_directory_is_left_alone(tmp_path, monkeypatch, capsys):
    out = tmp_path / "out"
    (out / "sweep.md").mkdir(parents=True)

    def interrupted(base, point):
        raise KeyboardInterrupt

    monkeypatch.setattr(sweep_run, "run_point", interrupted)
    assert main(["sweep", _sweep_file(tmp_path, 2), "--out", str(out), "--workers", "1"]) == 130
    assert (out / "sweep.md").is_dir()


def test_a_sigkilled_sweep_leaves_no_previous_report(tmp_path):
    """The old report is gone once the new sweep has started, so a SIGKILL then leaves none beside the new rows."""
    out = tmp_path / "out"
    _old_report(out)
    slow = BASE.replace("cycles = 6", "cycles = 200").replace("dt = 1e-3", 'dt = 1e-3\nstep = "python"')
    (tmp_path / "slow.toml").write_text(slow + '[sweep]\neps = [1e-3, 2e-3]\ngain = [0.5]\nbasis = ["poly3"]\n')
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "cyclic_arm.cli",
            "sweep",
            str(tmp_path / "slow.toml"),
            "--out",
            str(out),
            "--workers",
            "1",
        ],
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        for line in proc.stderr:  # the start line: the checks passed and the directory is this sweep's
            if "runs ->" in line:
                break
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.kill()
        proc.wait(timeout=60)
    assert proc.returncode == -signal.SIGKILL
    assert sorted(p.name for p in out.iterdir()) == ["sweep.csv"]

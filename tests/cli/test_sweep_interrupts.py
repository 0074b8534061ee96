"""Ctrl-C of a serial and a parallel sweep, and a worker killed with SIGKILL, through the real CLI.

Each sweep runs in its own session (process group), as a shell runs a foreground job, so
SIGINT goes to the parent and its workers at once, as Ctrl-C at a terminal does.
"""

import csv
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from problems import BASE

psutil = pytest.importorskip("psutil")

#: Cycles of each run: long enough (a second or more) that the signal lands inside a run.
CYCLES = 300

#: 8 combinations of the two-link arm on the Python step (no compiled kernel to build first).
LONG = (
    BASE.replace("cycles = 6", f"cycles = {CYCLES}").replace("dt = 1e-3", 'dt = 1e-3\nstep = "python"')
    + '[sweep]\neps = [1e-3, 2e-3]\ngain = [0.5, 1.0]\nbasis = ["poly3", "min-energy"]\n'
)


def start(tmp_path: Path, *flags: str) -> tuple[subprocess.Popen, Path]:
    (tmp_path / "long.toml").write_text(LONG)
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [sys.executable, "-m", "cyclic_arm.cli", "sweep", str(tmp_path / "long.toml"), "--out", str(out), *flags],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    return proc, out / "sweep.csv"


def wait_for_rows(proc: subprocess.Popen, path: Path, n: int, timeout: float = 240.0) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        assert proc.poll() is None, proc.communicate()
        if path.exists() and path.read_text().count("\n") > n:
            return
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    pytest.fail(f"no {n} rows in {timeout} s")


def rows_of(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def group_gone(pgid: int, timeout: float = 10.0) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        try:
            os.killpg(pgid, 0)
        except ProcessLookupError:
            return True
        time.sleep(0.1)
    os.killpg(pgid, signal.SIGKILL)
    return False


def finish(proc: subprocess.Popen, timeout: float = 60.0) -> tuple[str, str]:
    try:
        return proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        _, err = proc.communicate()
        pytest.fail(f"still running {timeout} s after the signal: {err[-2000:]}")


def check_complete_rows(path: Path) -> list[dict[str, str]]:
    """Every row of ``path`` is a complete run, in index order, with no temporary file beside it."""
    rows = rows_of(path)
    assert rows and all(r["cycles"] == str(CYCLES) and r["diverged"] == "false" for r in rows), rows
    assert [int(r["index"]) for r in rows] == sorted(int(r["index"]) for r in rows)
    assert not [p.name for p in path.parent.iterdir() if p.name.endswith(".tmp")]
    return rows


@pytest.mark.parametrize("workers", ["1", "2"], ids=["serial", "parallel"])
def test_ctrl_c_keeps_the_completed_runs_and_exits_130(tmp_path, workers):
    proc, path = start(tmp_path, "--workers", workers)
    wait_for_rows(proc, path, 1)
    os.killpg(proc.pid, signal.SIGINT)
    out, err = finish(proc)  # a sweep that does not stop fails there, after its timeout
    assert proc.returncode == 130, err
    assert "Traceback" not in err, err
    rows = check_complete_rows(path)
    assert len(rows) < 8
    last = err.strip().splitlines()[-1]
    assert last.startswith(f"interrupted: {len(rows)} of 8 runs completed, kept in"), err
    assert "under way dropped, not written" in last  # the signal landed inside a run: that run is not a row
    assert group_gone(proc.pid), "worker processes left behind"
    md = (path.parent / "sweep.md").read_text()
    assert md.startswith("**Incomplete sweep (interrupted)") and md.count("| poly3 |") + md.count(
        "| min-energy |"
    ) == len(rows)
    assert out.strip().endswith(f"({len(rows)} of 8 runs completed)"), out


def test_killed_worker_keeps_the_completed_runs_and_exits_nonzero_with_one_line(tmp_path):
    proc, path = start(tmp_path, "--workers", "2")
    wait_for_rows(proc, path, 2)
    workers = [c for c in psutil.Process(proc.pid).children(recursive=True) if "spawn_main" in " ".join(c.cmdline())]
    assert len(workers) == 2, workers
    os.kill(workers[0].pid, signal.SIGKILL)
    out, err = finish(proc)
    assert proc.returncode == 6, err
    assert "Traceback" not in err, err
    errors = [line for line in err.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and err.strip().splitlines()[-1] == errors[0], err
    assert "a worker process died" in errors[0] and "runs lost (indices" in errors[0]
    rows = check_complete_rows(path)
    assert 2 <= len(rows) < 8 and f"the {len(rows)} completed rows are kept in" in errors[0]
    md = (path.parent / "sweep.md").read_text()
    assert md.startswith("**Incomplete sweep (runs lost with a worker)")
    assert (path.parent / "sweep.png").stat().st_size > 1000
    assert out.strip().endswith(f"({len(rows)} of 8 runs completed)"), out
    assert group_gone(proc.pid), "worker processes left behind"


@pytest.mark.hostile_cli
def test_a_second_sweep_into_the_same_directory_is_refused(tmp_path, capsys):
    """The first sweep's rows are never replaced under it: the directory is locked for the sweep."""
    from problems import TINY

    from cyclic_arm.cli.app import main
    from cyclic_arm.io import locked_directory

    (tmp_path / "s.toml").write_text(TINY)
    out = tmp_path / "o"
    out.mkdir()
    (out / "sweep.csv").write_text("a sweep's rows\n")
    with locked_directory(out):  # another sweep (or a save) is writing there
        code = main(["sweep", str(tmp_path / "s.toml"), "--out", str(out), "--workers", "1"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and err.startswith("error: --out: another process is writing"), err
    assert (out / "sweep.csv").read_text() == "a sweep's rows\n"
    assert main(["sweep", str(tmp_path / "s.toml"), "--out", str(out), "--workers", "1"]) == 0  # free again

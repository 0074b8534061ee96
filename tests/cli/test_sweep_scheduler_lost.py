"""A sweep on a real Dask scheduler that dies (SIGKILL) or freezes (SIGSTOP) mid-sweep, through the real CLI.

The scheduler and its one worker are ``dask scheduler`` / ``dask worker`` processes started
here on 127.0.0.1 and stopped by PID. The sweep must say in one line what it waits for, then
stop with one ``error:`` line and exit 6, or, on Ctrl-C during that wait, exit 130; either
way with no traceback (Dask's included) and the completed rows kept in ``sweep.csv``.

The waits of a frozen scheduler are shortened for the test (the probe and the patience of
:mod:`cyclic_arm.sweep.watch`), so that it ends in seconds; a dead one uses the real values.
No assertion is on a wall time: the harness only bounds its waits, far above what they take.
"""

import csv
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from problems import BASE

pytest.importorskip("distributed")

pytestmark = [pytest.mark.dask, pytest.mark.hostile_cli]

#: A hang guard, never an assertion: the slowest case ends in about 20 s after the scheduler goes.
GUARD = 150.0

#: Cycles of each run on the Python step: a run lasts a second or more, so runs are under way.
CYCLES = 100

SWEEP = (
    BASE.replace("cycles = 6", f"cycles = {CYCLES}").replace("dt = 1e-3", 'dt = 1e-3\nstep = "python"')
    + '[sweep]\neps = [1e-3, 2e-3]\ngain = [0.5, 1.0]\nbasis = ["poly3", "min-energy"]\n'
)

#: The CLI with the waits for a silent scheduler shortened (seconds, not a minute).
SHORT_WAITS = (
    "import sys\n"
    "import cyclic_arm.sweep.watch as w\n"
    "w.PROBE_AFTER, w.PROBE_TIMEOUT, w.SCHEDULER_PATIENCE = 2.0, 2.0, 4.0\n"
    "from cyclic_arm.cli.app import main\n"
    "sys.exit(main(sys.argv[1:]))\n"
)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Lines:
    """The lines a process writes on a pipe, collected by a thread so the test can wait for one."""

    def __init__(self, stream) -> None:
        self.lines: list[str] = []
        self._thread = threading.Thread(target=self._read, args=(stream,), daemon=True)
        self._thread.start()

    def _read(self, stream) -> None:
        for line in stream:
            self.lines.append(line.rstrip("\n"))

    def wait_for(self, text: str, proc: subprocess.Popen, timeout: float = GUARD) -> str:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            found = [ln for ln in self.lines if text in ln]
            if found:
                return found[0]
            if proc.poll() is not None:
                self._thread.join(5)
                found = [ln for ln in self.lines if text in ln]
                if found:
                    return found[0]
                pytest.fail(f"exited {proc.returncode} without {text!r}: {self.lines[-20:]}")
            time.sleep(0.1)
        pytest.fail(f"no {text!r} in {timeout} s: {self.lines[-20:]}")

    def text(self) -> str:
        self._thread.join(10)
        return "\n".join(self.lines)


def stop(proc: subprocess.Popen) -> None:
    """Kill a process this test started (by PID), after waking it if it was stopped."""
    if proc.poll() is None:
        for sig in (signal.SIGCONT, signal.SIGKILL):
            try:
                os.kill(proc.pid, sig)
            except ProcessLookupError:
                break
        proc.wait(30)


@pytest.fixture
def cluster(tmp_path):
    """A scheduler and one single-threaded worker, each a process of its own; yields (address, scheduler)."""
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    started = []
    try:
        scheduler = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "distributed.cli.dask_scheduler",
                "--host",
                "127.0.0.1",
                "--port",
                str(port),
                "--no-dashboard",
            ],
            stdout=subprocess.DEVNULL,
            stderr=open(tmp_path / "scheduler.log", "w"),
            start_new_session=True,
        )
        started.append(scheduler)
        worker = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "distributed.cli.dask_worker",
                address,
                "--no-nanny",
                "--nthreads",
                "1",
                "--host",
                "127.0.0.1",
                "--no-dashboard",
            ],
            stdout=subprocess.DEVNULL,
            stderr=open(tmp_path / "worker.log", "w"),
            start_new_session=True,
        )
        started.append(worker)
        yield address, scheduler
    finally:
        for proc in reversed(started):
            stop(proc)


def start_sweep(tmp_path: Path, address: str) -> tuple[subprocess.Popen, Lines, Path]:
    (tmp_path / "s.toml").write_text(SWEEP)
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-c",
            SHORT_WAITS,
            "sweep",
            str(tmp_path / "s.toml"),
            "--out",
            str(out),
            "--scheduler",
            address,
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    return proc, Lines(proc.stderr), out / "sweep.csv"


def wait_for_rows(proc: subprocess.Popen, path: Path, n: int) -> None:
    end = time.monotonic() + GUARD * 2  # the worker and the sweep start, then the first runs
    while time.monotonic() < end:
        assert proc.poll() is None, proc.communicate()
        if path.exists() and path.read_text().count("\n") > n:
            return
        time.sleep(0.1)
    pytest.fail(f"no {n} rows")


def complete_rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert all(r["cycles"] == str(CYCLES) and r["diverged"] == "false" for r in rows), rows
    assert [int(r["index"]) for r in rows] == sorted(int(r["index"]) for r in rows)
    return rows


def finish(proc: subprocess.Popen) -> str:
    try:
        proc.wait(GUARD)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        pytest.fail(f"still running {GUARD} s after the scheduler went")
    return proc.stdout.read()


NOISE = ("Traceback", "distributed.", "tornado", "Exception", "ERROR")


@pytest.mark.parametrize(
    ("how", "why"),
    [(signal.SIGKILL, "its connection closed"), (signal.SIGSTOP, "no answer to a request within 2 s")],
    ids=["killed", "stopped"],
)
@pytest.mark.parametrize("ctrl_c", [False, True], ids=["waits-then-stops", "ctrl-c-during-the-wait"])
def test_a_lost_scheduler_is_said_then_stops_the_sweep_keeping_its_rows(tmp_path, cluster, how, why, ctrl_c):
    address, scheduler = cluster
    proc, err, path = start_sweep(tmp_path, address)
    try:
        wait_for_rows(proc, path, 1)
        os.kill(scheduler.pid, how)
        waiting = err.wait_for("stopped answering", proc)
        assert waiting == (
            f"sweep s: the Dask scheduler at {address} stopped answering ({why}); waiting up to "
            f"{10 if how == signal.SIGKILL else 4} s for it to come back (Ctrl-C stops the sweep and keeps the "
            "completed rows)"
        ), err.lines
        if ctrl_c:
            os.killpg(proc.pid, signal.SIGINT)
        out = finish(proc)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    text = err.text()
    assert not [ln for ln in text.splitlines() if any(n in ln for n in NOISE)], text
    assert text.count("stopped answering (") == (1 if ctrl_c else 2), text  # the wait, then the error
    rows = complete_rows(path)
    assert 1 <= len(rows) < 8
    last = text.splitlines()[-1]
    if ctrl_c:
        assert proc.returncode == 130, text
        assert last.startswith(f"interrupted: {len(rows)} of 8 runs completed, kept in {path}"), text
    else:
        assert proc.returncode == 6, text
        assert [ln for ln in text.splitlines() if ln.startswith("error:")] == [last], text
        assert last.startswith(
            f"error: sweep: the Dask scheduler at {address} stopped answering ({why}) and did not come back within"
        ), text
        assert f"the {len(rows)} completed rows are kept in {path}" in last, text
        assert "runs lost (indices" in last and "not started" in last, text
        assert (
            (path.parent / "sweep.md")
            .read_text()
            .startswith("**Incomplete sweep (the Dask scheduler stopped answering)")
        )
    assert out.strip().endswith(f"({len(rows)} of 8 runs completed)"), out

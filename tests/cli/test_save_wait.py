"""``run --out D`` while another process (a sweep) holds D: one line says it waits and for whom; one signal stops it.

The holder is a real second process with the directory's flock, as a sweep holds it; the test
sends the signal once this process is seen blocked on the lock in ``/proc/locks``. If one signal
does not stop the wait, the holder is let go (so the test ends) and the test fails.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
from pathlib import Path

import pytest
from problems import scenario_text

from cyclic_arm.cli.app import main
from cyclic_arm.results import Results

HOLDER = """
import fcntl, os, sys
fd = os.open(sys.argv[1], os.O_RDONLY | os.O_DIRECTORY)
fcntl.flock(fd, fcntl.LOCK_EX)
print("held", flush=True)
sys.stdin.read()  # until the test closes stdin
"""


def _inode(path: Path) -> str:
    st = os.stat(path)
    return f"{os.major(st.st_dev):02x}:{os.minor(st.st_dev):02x}:{st.st_ino}"


def _blocked_on(path: Path, pid: int) -> bool:
    """Whether process ``pid`` waits for the flock of ``path`` (a ``->`` line of /proc/locks)."""
    inode = _inode(path)
    with open("/proc/locks") as fh:
        return any("->" in line and f" {pid} " in line and inode in line for line in fh)


def _hold(out: Path) -> subprocess.Popen:
    out.mkdir(parents=True, exist_ok=True)
    proc = subprocess.Popen(
        [sys.executable, "-c", HOLDER, str(out)], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
    )
    assert proc.stdout.readline().strip() == "held"
    return proc


@pytest.mark.skipif(not os.path.exists("/proc/locks"), reason="needs /proc/locks to see the wait")
@pytest.mark.parametrize(("sig", "code"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)], ids=["SIGINT", "SIGTERM"])
def test_a_save_waiting_for_a_sweep_says_so_and_stops_on_the_first_signal(tmp_path, capsys, sig, code):
    scenario = tmp_path / "s.toml"
    scenario.write_text(scenario_text(cycles=1))
    out = tmp_path / "out"
    holder = _hold(out)
    finished = threading.Event()
    sent = []

    def interrupt_once_blocked() -> None:
        while not finished.is_set() and not _blocked_on(out, os.getpid()):
            finished.wait(0.02)
        if finished.is_set():
            return
        os.kill(os.getpid(), sig)
        sent.append(sig)
        if not finished.wait(30):  # one signal did not stop it: let the save through so the test ends
            holder.stdin.close()

    helper = threading.Thread(target=interrupt_once_blocked, daemon=True)
    helper.start()
    try:
        got = main(["run", str(scenario), "--out", str(out)])
    finally:
        finished.set()
        helper.join(timeout=60)
        if not holder.stdin.closed:
            holder.stdin.close()
        holder.wait(timeout=60)
    err = capsys.readouterr().err
    assert sent == [sig]
    assert got == code, err
    waiting = [line for line in err.splitlines() if line.startswith("waiting for")]
    assert len(waiting) == 1, err
    assert f"process {holder.pid}" in waiting[0] and str(out) in waiting[0], waiting
    assert "this run was not saved" in err and "holds no loadable result" in err, err
    assert list(out.iterdir()) == []  # nothing written, no temporary


def test_a_save_into_a_free_directory_says_nothing_about_waiting(tmp_path, capsys):
    scenario = tmp_path / "s.toml"
    scenario.write_text(scenario_text(cycles=1))
    assert main(["run", str(scenario), "--out", str(tmp_path / "out")]) == 0
    assert "waiting" not in capsys.readouterr().err
    assert Results.load(tmp_path / "out").cycles == 1


@pytest.mark.skipif(not os.path.exists("/proc/locks"), reason="needs /proc/locks to see the wait")
def test_a_save_that_waited_writes_once_the_holder_is_gone(tmp_path, capsys):
    """Without a signal the wait ends when the holder lets go, and the run is saved."""
    scenario = tmp_path / "s.toml"
    scenario.write_text(scenario_text(cycles=1))
    out = tmp_path / "out"
    holder = _hold(out)
    finished = threading.Event()

    def release_once_blocked() -> None:
        while not finished.is_set() and not _blocked_on(out, os.getpid()):
            finished.wait(0.02)
        holder.stdin.close()

    helper = threading.Thread(target=release_once_blocked, daemon=True)
    helper.start()
    try:
        got = main(["run", str(scenario), "--out", str(out)])
    finally:
        finished.set()
        helper.join(timeout=60)
        holder.wait(timeout=60)
    err = capsys.readouterr().err
    assert got == 0, err
    assert sum(line.startswith("waiting for") for line in err.splitlines()) == 1, err
    assert Results.load(out).cycles == 1

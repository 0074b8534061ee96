"""A sweep never hangs on its executor: a silent scheduler, an interrupt after lost runs, a killed parent."""

import os
import signal
import socket
import subprocess
import sys
import textwrap
import threading
import time
from concurrent.futures import Executor, Future

import pytest
from problems import TINY

from cyclic_arm.errors import ConfigError
from cyclic_arm.sweep import SweepInterrupted, parse_sweep, run_sweep
from cyclic_arm.sweep import run as sweep_run
from cyclic_arm.sweep.executors import CONNECT_TIMEOUT, open_executor
from cyclic_arm.sweep.run import RunInterrupted

#: A hang guard, never an assertion: far above anything these tests wait for.
GUARD = 120.0


@pytest.fixture
def silent_listener():
    """A loopback TCP listener that accepts connections and never sends a byte."""
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(8)
    held = []
    stop = threading.Event()

    def accept():
        server.settimeout(0.2)
        while not stop.is_set():
            try:
                held.append(server.accept()[0])
            except TimeoutError:
                continue
            except OSError:
                return

    thread = threading.Thread(target=accept, daemon=True)
    thread.start()
    try:
        yield f"tcp://127.0.0.1:{server.getsockname()[1]}"
    finally:
        stop.set()
        thread.join()
        for conn in held:
            conn.close()
        server.close()


@pytest.mark.dask
def test_a_listener_that_never_speaks_is_refused_not_waited_for(silent_listener):
    pytest.importorskip("distributed")
    outcome = {}

    def connect():
        try:
            with open_executor(scheduler=silent_listener):
                outcome["connected"] = True
        except ConfigError as exc:
            outcome["error"] = exc

    thread = threading.Thread(target=connect, daemon=True)
    thread.start()
    thread.join(GUARD)
    assert not thread.is_alive(), "open_executor hung on a scheduler that never answers"
    err = outcome.get("error")
    assert isinstance(err, ConfigError) and err.field == "--scheduler", outcome
    assert "did not answer" in str(err) and f"{CONNECT_TIMEOUT:g} s" in str(err)


@pytest.mark.dask
@pytest.mark.hostile_cli
def test_cli_exits_2_on_a_listener_that_never_speaks(silent_listener, tmp_path):
    pytest.importorskip("distributed")
    f = tmp_path / "s.toml"
    f.write_text(TINY)
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "cyclic_arm.cli",
            "sweep",
            str(f),
            "--out",
            str(tmp_path / "out"),
            "--scheduler",
            silent_listener,
        ],
        capture_output=True,
        text=True,
        timeout=GUARD,
        check=False,
    )
    assert done.returncode == 2, done.stderr
    lines = [ln for ln in done.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "--scheduler" in lines[0] and "did not answer" in lines[0], done.stderr
    assert "Traceback" not in done.stderr


class _OneLostThenPending(Executor):
    """Run 0 is lost with its worker (RunInterrupted, as a dead worker's run comes back); the rest never end."""

    def __init__(self):
        self.submitted = []

    def submit(self, fn, /, *args, **kwargs):
        fut = Future()
        index = args[1].index
        self.submitted.append(index)
        if index == 0:
            fut.set_exception(RunInterrupted(0, 1, 5))
        return fut


def test_an_interrupt_reports_the_runs_lost_before_it(monkeypatch):
    spec = parse_sweep(TINY)
    executor = _OneLostThenPending()
    real_wait, calls = sweep_run.wait, []

    def wait(fs, **kwargs):
        calls.append(1)
        if len(calls) > 1:  # after run 0 was collected as lost: Ctrl-C
            raise KeyboardInterrupt
        return real_wait(fs, **kwargs)

    monkeypatch.setattr(sweep_run, "wait", wait)
    with pytest.raises(SweepInterrupted) as info:
        run_sweep(spec, executor=executor, max_in_flight=2)
    err = info.value
    assert err.lost == [0]
    assert err.dropped == [1, 2]  # under way at the interrupt: 1, and 2 submitted in 0's place
    assert err.completed == 0 and err.total == spec.size
    assert "1 lost with a worker before the interrupt (indices 0)" in str(err)


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def _descendants(pid: int) -> set[int]:
    found, todo = set(), [pid]
    while todo:
        p = todo.pop()
        for task in os.listdir(f"/proc/{p}/task"):
            try:
                with open(f"/proc/{p}/task/{task}/children") as fh:
                    kids = {int(x) for x in fh.read().split()}
            except FileNotFoundError:
                continue
            todo.extend(kids - found)
            found |= kids
    return found


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux's")
def test_workers_and_the_resource_tracker_die_with_a_killed_parent(tmp_path):
    script = textwrap.dedent("""
        import os, sys, time
        from cyclic_arm.sweep.executors import process_pool
        with process_pool(2) as pool:
            # submitted together, so that the pool (which spawns lazily) starts both workers
            for fut in [pool.submit(time.sleep, 0.5) for _ in range(4)]:
                fut.result()
            print("ready", flush=True)
            time.sleep(600)
    """)
    parent = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    children: set[int] = set()
    try:
        assert parent.stdout.readline().strip() == "ready"
        children |= _descendants(parent.pid)  # the 2 workers and the resource tracker
        assert len(children) >= 3, children
        os.kill(parent.pid, signal.SIGKILL)
        parent.wait(timeout=GUARD)
        deadline = time.monotonic() + GUARD  # a hang guard: they go within a second or so
        while any(_alive(p) for p in children) and time.monotonic() < deadline:
            time.sleep(0.1)
        left = [p for p in children if _alive(p)]
        assert not left, f"left behind after the parent's SIGKILL: {left}"
    finally:
        if parent.poll() is None:
            parent.kill()
            parent.wait()
        for p in children:  # what the code under test failed to stop: not left to the next test
            if _alive(p):
                os.kill(p, signal.SIGKILL)

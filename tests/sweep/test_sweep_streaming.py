"""A sweep streams: lazy combinations, a bounded window of runs in flight, rows appended, one sorted publish."""

import os
import signal
import threading
import tracemalloc
from concurrent.futures import Executor, Future, ThreadPoolExecutor

import pytest
from problems import BASE, TINY

from cyclic_arm.errors import ConfigError
from cyclic_arm.sweep import (
    MAX_POINTS,
    RunInterrupted,
    SweepInterrupted,
    format_csv,
    parse_sweep,
    run_point,
    run_sweep,
)
from cyclic_arm.sweep.executors import SINGLE_THREAD_ENV, process_pool
from cyclic_arm.sweep.run import _sort_csv

#: One cycle of short intervals: a run takes about 10 ms, so many of them fit in a test.
QUICK = (
    BASE.replace("cycles = 6", "cycles = 1")
    .replace("[1.0, 1.0, 1.0]", "[0.05, 0.05, 0.05]")
    .replace("dt = 1e-3", 'dt = 1e-3\nstep = "python"')
)


def quick_sweep(n_eps: int, n_amp: int) -> str:
    eps = ", ".join(f"{1e-3 * (1 + i / n_eps):.6g}" for i in range(n_eps))
    amp = ", ".join(f"{i * 1e-3:.4g}" for i in range(n_amp))
    return QUICK + f"[sweep]\neps = [{eps}]\namplitude = [{amp}]\n"


class CountingExecutor(Executor):
    """Runs each call on one of two threads and records the most calls submitted and not yet collected.

    A call counts as collected when run_sweep reads its result, so the count is exactly the
    window of futures the caller holds.
    """

    def __init__(self) -> None:
        self.pool = ThreadPoolExecutor(2)
        self.lock = threading.Lock()
        self.outstanding = 0
        self.most = 0
        self.submitted = 0

    def submit(self, fn, /, *args, **kwargs):
        fut = _Collected(self)
        with self.lock:
            self.outstanding += 1
            self.submitted += 1
            self.most = max(self.most, self.outstanding)

        def call():
            if fut.set_running_or_notify_cancel():
                try:
                    fut.set_result(fn(*args, **kwargs))
                except BaseException as exc:
                    fut.set_exception(exc)

        self.pool.submit(call)
        return fut

    def shutdown(self, wait=True, *, cancel_futures=False):
        self.pool.shutdown(wait=wait, cancel_futures=cancel_futures)


class _Collected(Future):
    def __init__(self, owner: CountingExecutor) -> None:
        super().__init__()
        self.owner, self.seen = owner, False

    def result(self, timeout=None):
        value = super().result(timeout)
        with self.owner.lock:
            if not self.seen:
                self.seen = True
                self.owner.outstanding -= 1
        return value


def test_at_most_max_in_flight_runs_are_outstanding(tmp_path):
    spec = parse_sweep(quick_sweep(4, 4))
    ex = CountingExecutor()
    try:
        rows = run_sweep(spec, executor=ex, out=tmp_path, max_in_flight=3)
    finally:
        ex.shutdown()
    assert ex.submitted == 16 and len(rows) == 16
    assert ex.most == 3  # a window: never more than the bound, and the bound is used
    assert (tmp_path / "sweep.csv").read_text() == format_csv(run_sweep(spec))


def test_a_million_combinations_stream_in_bounded_memory(tmp_path):
    spec = parse_sweep(quick_sweep(1000, 1000))
    assert spec.size == 10**6
    ex = CountingExecutor()

    def stop(done, total):
        assert total == 10**6
        if done == 20:
            raise KeyboardInterrupt

    tracemalloc.start()
    try:
        with pytest.raises(SweepInterrupted) as info:
            run_sweep(spec, executor=ex, out=tmp_path, progress=stop, max_in_flight=4, keep_rows=False)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
        ex.shutdown(cancel_futures=True)
    # a list of 10⁶ points alone is over 100 MB, and 10⁶ futures several times that
    assert peak < 30 * 2**20, f"{peak / 2**20:.1f} MiB"
    assert ex.most <= 4 and ex.submitted <= 24
    # the runs finished when the interrupt came are kept too; on two threads they finish out of order
    done = info.value.completed
    assert 20 <= done <= 24 and info.value.rows == []
    indices = [int(x.split(",")[0]) for x in (tmp_path / "sweep.csv").read_text().splitlines()[1:]]
    assert len(indices) == done and indices == sorted(set(indices)) and indices[-1] < 24


@pytest.mark.hostile_api
def test_too_many_combinations_are_refused_before_any_run():
    n = int(MAX_POINTS ** (1 / 3)) + 2
    nums = ", ".join(f"{1e-3 * (1 + i / n):.9g}" for i in range(n))
    with pytest.raises(ConfigError, match="over the limit") as info:
        parse_sweep(BASE + f"[sweep]\neps = [{nums}]\ngain = [{', '.join(['0.5'] * n)}]\namplitude = [{nums}]\n")
    assert info.value.field == "sweep"


def test_rows_are_appended_to_one_file_each_complete(tmp_path):
    spec = parse_sweep(TINY)
    (tmp_path / "sweep.csv").write_text("stale,rows\nfrom,before\n")
    seen = []

    def look(done, total):
        text = (tmp_path / "sweep.csv").read_text()
        seen.append((os.stat(tmp_path / "sweep.csv").st_ino, text.count("\n") - 1, text.endswith("\n")))

    rows = run_sweep(spec, out=tmp_path, progress=look)
    assert len({ino for ino, _, _ in seen}) == 1, "the file was replaced, not appended to"
    # progress(0) when the sweep starts: the stale rows are gone, the fresh header is there
    assert [(n, whole) for _, n, whole in seen] == [(0, True), (1, True), (2, True), (3, True), (4, True)]
    assert (tmp_path / "sweep.csv").read_text() == format_csv(rows)


def test_publish_sorts_in_place_only_when_needed(tmp_path):
    path = tmp_path / "sweep.csv"
    body = [f"{i},{i * 0.5!r},x\n" for i in range(50)]
    order = [7, 3, 49, 0, *range(1, 3), *range(4, 7), *range(8, 49)]
    path.write_text("index,a,b\n" + "".join(body[i] for i in order))
    assert _sort_csv(path) == 50
    assert path.read_text() == "index,a,b\n" + "".join(body)
    ino = path.stat().st_ino
    assert _sort_csv(path) == 50 and path.stat().st_ino == ino  # already in order: left in place
    assert [p.name for p in tmp_path.iterdir()] == ["sweep.csv"]


def test_interrupted_run_is_not_a_row():
    long = parse_sweep(
        BASE.replace("cycles = 6", "cycles = 3000").replace("dt = 1e-3", 'dt = 1e-3\nstep = "python"')
        + "[sweep]\neps = [1e-3]\n"
    )
    (point,) = long.points()
    run_point(parse_sweep(TINY).scenario, parse_sweep(TINY).points()[0])  # loads the robot before the clock starts
    timer = threading.Timer(1.5, os.kill, (os.getpid(), signal.SIGINT))
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt) as info:
            run_point(long.scenario, point)
    finally:
        timer.cancel()
    assert isinstance(info.value, RunInterrupted), "SIGINT came before the run loop"
    assert info.value.index == 0 and 0 <= info.value.cycles < 3000 and info.value.planned == 3000


def test_pool_workers_ignore_sigint_and_run_one_blas_thread():
    with process_pool(2) as pool:
        env = {k: pool.submit(os.getenv, k).result(timeout=120) for k in SINGLE_THREAD_ENV}
        handler = pool.submit(signal.getsignal, signal.SIGINT).result(timeout=120)
    assert env == SINGLE_THREAD_ENV
    assert handler == signal.SIG_IGN  # the parent stops the pool on Ctrl-C; a worker never returns a partial run

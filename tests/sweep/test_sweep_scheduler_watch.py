"""The watch of a sweep's Dask scheduler, against stand-ins for ``distributed.Client``.

A closed connection is the client's status; a silent scheduler is a request that is never
answered (the stand-in's ``identity`` runs on a real asyncio loop in a thread, as Dask's
does). Time is a clock the test moves, except the probe's own timeout, which is made short.
The sweep-level cases end a sweep on a stand-in Dask executor whose runs never finish.
"""

import asyncio
import logging
import threading
from concurrent.futures import Executor, Future, ThreadPoolExecutor

import pytest
from problems import TINY

from cyclic_arm.sweep import SweepIncomplete, SweepInterrupted, parse_sweep, run_point, run_sweep
from cyclic_arm.sweep import run as sweep_run
from cyclic_arm.sweep import watch as watch_mod

#: Each case is a scheduler that goes, freezes, refuses or has no workers: a fault the sweep must
#: say and survive (its rows kept), or a closed client's refusal it must not print.
pytestmark = pytest.mark.hostile_api

#: A hang guard, never an assertion.
GUARD = 60.0

ADDRESS = "tcp://127.0.0.1:8786"


class Clock:
    """``time`` for the watch: ``monotonic`` returns what the test sets."""

    def __init__(self) -> None:
        self.now = 1000.0

    def monotonic(self) -> float:
        return self.now


class Scheduler:
    """The client's RPC to the scheduler: ``identity`` answers, fails, or never answers."""

    def __init__(self, answer="silent") -> None:
        self.address = ADDRESS
        self.answer = answer
        self.asked = 0

    async def identity(self, n_workers=0):
        self.asked += 1
        if self.answer == "silent":
            await asyncio.sleep(3600)
        if isinstance(self.answer, BaseException):
            raise self.answer
        return self.answer


class Loop:
    """Dask's IOLoop stand-in: a real asyncio loop on its own thread."""

    def __init__(self) -> None:
        self.asyncio_loop = asyncio.new_event_loop()
        self.thread = threading.Thread(target=self.asyncio_loop.run_forever, daemon=True)
        self.thread.start()

    def stop(self) -> None:
        self.asyncio_loop.call_soon_threadsafe(self.asyncio_loop.stop)
        self.thread.join(GUARD)


class Client:
    def __init__(self, answer="silent") -> None:
        self.status = "running"
        self.scheduler = Scheduler(answer)
        self.loop = Loop()


@pytest.fixture
def clock(monkeypatch):
    c = Clock()
    monkeypatch.setattr(watch_mod, "time", c)
    return c


@pytest.fixture
def client_of():
    made = []

    def make(answer="silent"):
        made.append(Client(answer))
        return made[-1]

    yield make
    for c in made:
        c.loop.stop()


def watching(client):
    notes = []
    return watch_mod.SchedulerWatch(client, notes.append), notes


def settle(watch, clock, until, step=0.0):
    """Check the watch until ``until(watch)`` holds (the probes run on their loop meanwhile)."""
    end = threading.Event()
    for _ in range(int(GUARD / 0.01)):
        clock.now += step
        watch.check()
        if until(watch):
            return
        end.wait(0.01)
    pytest.fail("the watch never got there")


def test_a_closed_connection_is_said_once_then_lost_when_dask_closes(clock, client_of):
    client = client_of()
    watch, notes = watching(client)
    watch.check()
    assert notes == [] and watch.answering
    client.status = "connecting"  # Dask retries the connection
    watch.check()
    clock.now += 3
    watch.check()
    assert not watch.answering
    assert notes == [
        f"the Dask scheduler at {ADDRESS} stopped answering (its connection closed); waiting up to 10 s for it "
        "to come back (Ctrl-C stops the sweep and keeps the completed rows)"
    ]
    client.status = "closed"  # Dask gave up
    with pytest.raises(watch_mod.SchedulerLost, match=r"stopped answering \(its connection closed\) and did not"):
        watch.check()


def test_a_connection_that_never_closes_nor_comes_back_is_lost_after_the_wait(clock, client_of):
    client = client_of()
    watch, _ = watching(client)
    client.status = "connecting"
    watch.check()
    clock.now += 14.0  # within the 10 s and the grace Dask has to close itself
    watch.check()
    clock.now += 2.0
    with pytest.raises(watch_mod.SchedulerLost, match="within 10 s"):
        watch.check()


def test_a_connection_back_within_the_wait_goes_on(clock, client_of):
    client = client_of()
    watch, notes = watching(client)
    client.status = "connecting"
    watch.check()
    clock.now += 5
    client.status = "running"
    watch.check()
    assert watch.answering
    assert notes[-1] == f"the Dask scheduler at {ADDRESS} answers again; the runs it had are lost, the sweep goes on"


@pytest.mark.parametrize(
    "answer",
    ["silent", OSError("connection reset"), TimeoutError()],
    ids=["never-answers", "request-fails", "request-times-out"],
)
def test_a_silent_scheduler_is_asked_said_then_lost(clock, client_of, monkeypatch, answer):
    monkeypatch.setattr(watch_mod, "PROBE_TIMEOUT", 0.05)
    client = client_of(answer)
    watch, notes = watching(client)
    watch.check()
    assert client.scheduler.asked == 0  # a result arrived a moment ago: nothing to ask yet
    clock.now += watch_mod.PROBE_AFTER
    settle(watch, clock, lambda w: not w.answering)
    assert client.scheduler.asked >= 1
    assert notes == [
        f"the Dask scheduler at {ADDRESS} stopped answering (no answer to a request within 0.05 s); waiting up "
        f"to {watch_mod.SCHEDULER_PATIENCE:g} s for it to come back (Ctrl-C stops the sweep and keeps the "
        "completed rows)"
    ]
    clock.now += watch_mod.SCHEDULER_PATIENCE + 1
    with pytest.raises(watch_mod.SchedulerLost, match="no answer to a request"):
        watch.check()


def test_a_silent_scheduler_that_answers_again_keeps_its_runs(clock, client_of, monkeypatch):
    monkeypatch.setattr(watch_mod, "PROBE_TIMEOUT", 0.05)
    client = client_of("silent")
    watch, notes = watching(client)
    clock.now += watch_mod.PROBE_AFTER
    settle(watch, clock, lambda w: not w.answering)
    client.scheduler.answer = {"n_workers": 2}
    settle(watch, clock, lambda w: w.answering, step=watch_mod.PROBE_AFTER / 4)
    assert notes[-1] == f"the Dask scheduler at {ADDRESS} answers again; the sweep goes on"


def test_a_scheduler_without_workers_is_said_once(clock, client_of):
    client = client_of({"n_workers": 0})
    watch, notes = watching(client)
    for _ in range(3):  # three probes, one line
        clock.now += watch_mod.PROBE_AFTER
        asked = client.scheduler.asked
        settle(watch, clock, lambda w, a=asked: client.scheduler.asked > a and w._probe is None)
    assert watch.answering
    assert notes == [
        f"the Dask scheduler at {ADDRESS} has no workers: the runs submitted wait for one (Ctrl-C stops the "
        "sweep and keeps the completed rows)"
    ]


@pytest.mark.parametrize(
    "executor",
    [None, ThreadPoolExecutor(1), type("E", (), {"_client": object()})()],
    ids=["serial", "threads", "no-status"],
)
def test_no_watch_for_an_executor_that_is_not_dask(executor):
    assert watch_mod.scheduler_watch(executor) is None


class ClosedClientError(Exception):
    """distributed.client.ClosedClientError, by name (the filter matches the name)."""


class DaskLike(Executor):
    """A Dask ClientExecutor stand-in: run 0 finishes, the others never do; cancels fail on a closed client."""

    def __init__(self, client) -> None:
        self._client = client
        self.submitted = []

    def submit(self, fn, /, *args, **kwargs):
        if self._client.status == "closed":  # as distributed's Client.submit
            raise ClosedClientError("Client is closed")
        fut = Future()
        index = args[1].index
        self.submitted.append(index)

        def pass_on(f):  # as distributed's cf_callback: the cancel goes to the client
            if f.cancelled() and self._client.status == "closed":
                raise ClosedClientError("Client is closed. Can't send cancel-keys message.")

        fut.add_done_callback(pass_on)
        if index == 0:
            fut.set_result(run_point(*args))
        return fut


def in_thread(fn):
    """``fn()`` on a daemon thread, bounded by the guard: what it returned or raised."""
    outcome = {}

    def target():
        try:
            outcome["value"] = fn()
        except BaseException as exc:
            outcome["error"] = exc

    thread = threading.Thread(target=target, daemon=True)
    thread.start()
    thread.join(GUARD)
    assert not thread.is_alive(), "the sweep still waits for a scheduler that is gone"
    return outcome


@pytest.mark.parametrize("after", ["connecting", "closed"])
def test_a_sweep_on_a_lost_scheduler_stops_with_its_rows(tmp_path, client_of, monkeypatch, after):
    monkeypatch.setattr(sweep_run, "WATCH_EVERY", 0.01)
    from cyclic_arm.sweep import executors

    monkeypatch.setattr(executors, "CONNECT_TIMEOUT", 0.05)  # Dask's retries of the connection
    monkeypatch.setattr(watch_mod, "_CLOSE_GRACE", 0.05)
    client = client_of()
    executor = DaskLike(client)
    spec = parse_sweep(TINY)
    notes = []

    def progress(done, total):
        if done == 1:
            client.status = after  # the scheduler went once run 0 was collected

    outcome = in_thread(
        lambda: run_sweep(spec, executor=executor, out=tmp_path, progress=progress, max_in_flight=2, note=notes.append)
    )
    err = outcome.get("error")
    assert isinstance(err, SweepIncomplete), outcome
    assert err.reason == "the Dask scheduler stopped answering"
    # run 2 is submitted as run 0 is collected, before the next look: a connecting client takes it
    # (Dask buffers it), a closed one refuses it
    submitted = [0, 1, 2] if after == "connecting" else [0, 1]
    assert executor.submitted == submitted
    assert err.completed == 1 and err.lost == submitted[1:] and err.not_started == spec.size - len(submitted)
    assert str(err).startswith(f"the Dask scheduler at {ADDRESS} stopped answering (its connection closed)")
    assert f"the 1 completed rows are kept in {tmp_path / 'sweep.csv'}" in str(err)
    assert [n for n in notes if "stopped answering" in n] == [notes[0]] and len(notes) == 1, notes
    assert (tmp_path / "sweep.csv").read_text().count("\n") == 2  # the header and run 0


def test_ctrl_c_on_a_closed_client_logs_no_traceback(tmp_path, client_of, monkeypatch, caplog):
    client = client_of()
    executor = DaskLike(client)
    spec = parse_sweep(TINY)
    real_wait, calls = sweep_run.wait, []

    def wait(fs, **kwargs):
        calls.append(1)
        if len(calls) > 1:  # run 0 collected; the client has closed; Ctrl-C
            client.status = "closed"
            raise KeyboardInterrupt
        return real_wait(fs, **kwargs)

    monkeypatch.setattr(sweep_run, "wait", wait)
    with caplog.at_level(logging.DEBUG), pytest.raises(SweepInterrupted) as info:
        run_sweep(spec, executor=executor, out=tmp_path, max_in_flight=2)
    assert info.value.completed == 1 and info.value.dropped == [1, 2]
    assert [r for r in caplog.records if r.name == "concurrent.futures"] == []
    assert (tmp_path / "sweep.csv").read_text().count("\n") == 2


def test_cancel_quietly_drops_only_a_closed_clients_refusal(caplog):
    refused, broken = Future(), Future()
    refused.add_done_callback(lambda f: (_ for _ in ()).throw(ClosedClientError("closed")))
    broken.add_done_callback(lambda f: (_ for _ in ()).throw(ValueError("a real bug")))
    with caplog.at_level(logging.DEBUG):
        watch_mod.cancel_quietly([refused, broken])
    assert refused.cancelled() and broken.cancelled()
    logged = [r for r in caplog.records if r.name == "concurrent.futures"]
    assert len(logged) == 1 and isinstance(logged[0].exc_info[1], ValueError)


@pytest.mark.parametrize(
    "error", [TimeoutError("close timed out"), OSError("connection reset"), RuntimeError("loop closed")]
)
def test_closing_a_client_of_a_gone_scheduler_is_no_error(monkeypatch, error):
    from cyclic_arm.sweep import executors

    class Gone:
        status = "running"
        closed_with = None

        def get_executor(self, **kwargs):
            return ThreadPoolExecutor(1)

        def close(self, timeout=None):
            Gone.closed_with = timeout
            raise error

    pytest.importorskip("distributed")
    monkeypatch.setattr(executors, "_connect", lambda *a: Gone())
    with executors.open_executor(scheduler=ADDRESS) as ex:
        assert ex.submit(lambda: 1).result() == 1
    assert Gone.closed_with is not None and Gone.closed_with <= 10  # bounded, not Dask's default


def test_quiet_dask_logging_raises_and_restores_the_levels():
    pytest.importorskip("distributed")
    client_log = logging.getLogger("distributed.client")
    before = client_log.level
    with watch_mod.quiet_dask_logging():
        assert not client_log.isEnabledFor(logging.ERROR)
        assert not logging.getLogger("tornado.application").isEnabledFor(logging.ERROR)
    assert client_log.level == before and client_log.isEnabledFor(logging.ERROR)


def test_dask_threads_leave_interrupts_to_the_main_thread():
    """A Ctrl-C delivered to a Dask thread would run the handler mid-row, past the sweep's mask."""
    import signal

    from cyclic_arm.sweep import executors

    masks = {}

    class Starts:  # as distributed.Client: starts its event-loop thread from the connecting thread
        def __init__(self, *args, **kwargs):
            loop = threading.Thread(target=lambda: masks.update(loop=signal.pthread_sigmask(signal.SIG_BLOCK, [])))
            loop.start()
            loop.join(GUARD)

    executors._connect(Starts, ADDRESS, None)
    assert {signal.SIGINT, signal.SIGTERM} <= masks["loop"]
    assert signal.SIGINT not in signal.pthread_sigmask(signal.SIG_BLOCK, [])  # the main thread's is untouched

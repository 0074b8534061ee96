"""Watching a sweep's Dask scheduler while the sweep waits for its runs.

A run on a Dask cluster reports back through the scheduler. When the scheduler dies, Dask's
client retries the connection for its connect timeout, cancels the runs it had and closes;
the ``concurrent.futures`` view of a run submitted meanwhile never completes. When the
scheduler is stopped (SIGSTOP, a frozen host) the connection stays open and nothing at all
arrives. Either way a sweep that only waited for its runs would wait for ever, in silence.

:class:`SchedulerWatch` is polled by the sweep every :data:`WATCH_EVERY` seconds while it
waits. It notices a closed connection from the client's status, and a silent scheduler by
asking it for its identity (a small request) once no result has arrived for
:data:`PROBE_AFTER` seconds. It says once what the sweep is waiting for, and raises
:class:`SchedulerLost` when the scheduler has not come back within the wait it announced.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import time
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import Executor, Future
from typing import Any

__all__ = [
    "PROBE_AFTER",
    "PROBE_TIMEOUT",
    "SCHEDULER_PATIENCE",
    "WATCH_EVERY",
    "SchedulerLost",
    "SchedulerWatch",
    "cancel_quietly",
    "quiet_dask_logging",
    "scheduler_watch",
]

#: How often a sweep that waits for Dask runs looks at its scheduler [s].
WATCH_EVERY = 1.0

#: After this long without a result (or an answer), the scheduler is asked whether it answers [s].
PROBE_AFTER = 10.0

#: A scheduler that does not answer that request within this long has stopped answering [s].
PROBE_TIMEOUT = 10.0

#: How long a sweep waits for a silent scheduler (open connection, no answer) to answer again [s].
SCHEDULER_PATIENCE = 60.0

#: Beyond the wait announced, the time left to Dask's client to close after its last retry [s].
_CLOSE_GRACE = 5.0


#: Why a scheduler whose connection closed is lost.
_CLOSED = "its connection closed"


class SchedulerLost(ConnectionError):
    """The sweep's Dask scheduler stopped answering and did not come back within the wait announced."""


def scheduler_watch(executor: Executor | None, note: Callable[[str], None] | None = None) -> SchedulerWatch | None:
    """A :class:`SchedulerWatch` of ``executor``'s Dask scheduler; None for an executor that is not Dask's."""
    client = getattr(executor, "_client", None)  # distributed's ClientExecutor keeps its Client there
    if client is None or not hasattr(client, "status"):
        return None
    return SchedulerWatch(client, note)


class SchedulerWatch:
    """Whether a ``distributed.Client``'s scheduler still answers, checked by :meth:`check` at each poll.

    Args:
        client: the connected ``distributed.Client``.
        note: called with one line when the scheduler stops answering, when it answers again,
            and when it has no workers for the runs that wait; default: nothing is said.

    Attributes:
        address: the scheduler's address.
        answering: False from the moment the scheduler is found lost until it answers again.

    Thread safety: used from the thread that runs the sweep only; the probes run on the
    client's own event loop thread.
    """

    def __init__(self, client: Any, note: Callable[[str], None] | None = None) -> None:
        self.client = client
        scheduler = getattr(client, "scheduler", None)
        self.address = str(getattr(scheduler, "address", None) or "(unknown address)")
        self._note = note if note is not None else (lambda line: None)
        now = time.monotonic()
        self._heard = now  # [s, monotonic] the last result or answer
        self._probe: Future | None = None
        self._probe_started = now
        self._lost_since: float | None = None
        self._why = ""
        self._patience = SCHEDULER_PATIENCE
        self._said_no_workers = False

    @property
    def answering(self) -> bool:
        """False from the moment the scheduler is found lost until it answers again."""
        return self._lost_since is None

    def heard(self) -> None:
        """A result arrived: the scheduler answers."""
        self._heard = time.monotonic()
        self._said_no_workers = False

    def check(self) -> None:
        """Look at the scheduler once (without blocking); say what changed.

        Raises:
            SchedulerLost: the connection is closed for good (Dask's client gave up), or
                the scheduler has been silent for longer than the wait announced.
        """
        now = time.monotonic()
        status = getattr(self.client, "status", "closed")
        answered = self._probe_outcome(now)
        if status != "running":
            self._lose(now, _CLOSED, patience=_connect_timeout())
        elif answered is False:
            self._lose(now, f"no answer to a request within {PROBE_TIMEOUT:g} s", patience=SCHEDULER_PATIENCE)
        elif self._lost_since is not None and (answered or self._why == _CLOSED):
            # Dask cancels a client's runs when its connection closes; a silent scheduler keeps them
            had = "the runs it had are lost, " if self._why == _CLOSED else ""
            self._lost_since = None
            self._heard = now
            self._note(f"the Dask scheduler at {self.address} answers again; {had}the sweep goes on")
        if self._lost_since is not None:
            waited = now - self._lost_since
            # a closed connection: Dask's client retries for the patience, then closes itself
            grace = _CLOSE_GRACE if self._why == _CLOSED else 0.0
            if status == "closed" or waited > self._patience + grace:
                raise SchedulerLost(
                    f"the Dask scheduler at {self.address} stopped answering ({self._why}) and did not come back "
                    f"within {self._patience:g} s"
                )
        if status == "running" and self._probe is None and now - max(self._heard, self._probe_started) >= PROBE_AFTER:
            self._start_probe(now)

    def _lose(self, now: float, why: str, *, patience: float) -> None:
        if self._lost_since is not None:
            return
        self._lost_since, self._why, self._patience = now, why, patience
        self._note(
            f"the Dask scheduler at {self.address} stopped answering ({why}); waiting up to {patience:g} s "
            "for it to come back (Ctrl-C stops the sweep and keeps the completed rows)"
        )

    def _probe_outcome(self, now: float) -> bool | None:
        """True: the last request was answered; False: it failed or timed out; None: no news."""
        probe = self._probe
        if probe is None:
            return None
        if not probe.done():
            if now - self._probe_started <= PROBE_TIMEOUT + _CLOSE_GRACE:
                return None  # the request times out on the loop, after PROBE_TIMEOUT
            probe.cancel()
            self._probe = None
            return False
        self._probe = None
        if probe.cancelled() or probe.exception() is not None:
            return False
        self._heard = now
        workers = probe.result().get("n_workers") if isinstance(probe.result(), dict) else None
        if workers == 0 and not self._said_no_workers:
            self._said_no_workers = True
            self._note(
                f"the Dask scheduler at {self.address} has no workers: the runs submitted wait for one "
                "(Ctrl-C stops the sweep and keeps the completed rows)"
            )
        return True

    def _start_probe(self, now: float) -> None:
        client = self.client

        async def identity() -> Any:
            return await asyncio.wait_for(client.scheduler.identity(n_workers=0), PROBE_TIMEOUT)

        try:
            loop = client.loop.asyncio_loop
            self._probe = asyncio.run_coroutine_threadsafe(identity(), loop)
        except (AttributeError, RuntimeError):  # the client's loop is gone: its status says why
            self._probe = None
        self._probe_started = now


def _connect_timeout() -> float:
    """How long Dask's client retries a closed connection: its connect timeout (the one it was made with) [s]."""
    from .executors import CONNECT_TIMEOUT

    return CONNECT_TIMEOUT


class _ClosedClientNoise(logging.Filter):
    """Drops the log record of a cancel that a closed Dask client could not pass on."""

    def filter(self, record: logging.LogRecord) -> bool:
        exc = record.exc_info[1] if record.exc_info else None
        return not (exc is not None and type(exc).__name__ == "ClosedClientError")


def cancel_quietly(futures: Iterable[Future]) -> None:
    """Cancel ``futures``; the runs of a Dask client already closed are gone with it, which is no error.

    ``concurrent.futures`` logs an exception raised by a done-callback with its traceback:
    Dask's callback passes the cancel on to its client, which raises when it is closed.
    """
    log = logging.getLogger("concurrent.futures")
    noise = _ClosedClientNoise()
    log.addFilter(noise)
    try:
        for fut in futures:
            fut.cancel()
    finally:
        log.removeFilter(noise)


@contextlib.contextmanager
def quiet_dask_logging(level: int = logging.CRITICAL) -> Iterator[None]:
    """Raise distributed's and tornado's loggers to ``level`` for the block, then restore them.

    For a command that reports in its own lines: Dask's client logs its reconnection attempts
    and their failure, and tornado the errors of callbacks cancelled with the connection.
    """
    try:
        import distributed  # noqa: F401  (its import configures the loggers raised here)
    except ImportError:  # no Dask: nothing to quieten (the executor says what is missing)
        yield
        return
    names = [n for n in logging.root.manager.loggerDict if n.split(".")[0] in ("distributed", "tornado")]
    loggers = [logging.getLogger(n) for n in ("distributed", "tornado", *names)]
    saved = [(lg, lg.level) for lg in loggers]
    for lg in loggers:
        lg.setLevel(max(lg.level, level))
    try:
        yield
    finally:
        for lg, lvl in saved:
            lg.setLevel(lvl)

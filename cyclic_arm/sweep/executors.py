"""Where a sweep runs: here, on local processes, or on a Dask distributed cluster."""

from __future__ import annotations

import os
from collections.abc import Iterator
from concurrent.futures import Executor, ProcessPoolExecutor
from contextlib import contextmanager

from ..errors import ConfigError

__all__ = ["open_executor"]


@contextmanager
def open_executor(workers: int | None = None, scheduler: str | None = None) -> Iterator[Executor | None]:
    """An executor for the sweep's simulations, closed on exit.

    Args:
        workers: local worker processes (default: the number of CPUs); 1 runs serially
            in this process (yields None).
        scheduler: address of a running Dask scheduler (``tcp://HOST:PORT``); then the
            work goes to that cluster through ``distributed.Client.get_executor()`` and
            ``workers`` is ignored. Needs the ``dask`` extra.

    Raises:
        ConfigError: bad ``workers``, missing ``distributed``, or an unreachable scheduler.
    """
    if scheduler is not None:
        try:
            from distributed import Client
        except ImportError as exc:
            raise ConfigError("needs dask.distributed: pip install 'cyclic_arm[dask]'", field="--scheduler") from exc
        try:
            client = Client(scheduler, timeout="10s")
        except (OSError, TimeoutError, ValueError) as exc:
            msg = f"cannot connect to the Dask scheduler {scheduler!r}: {exc}"
            raise ConfigError(msg, field="--scheduler") from exc
        try:
            yield client.get_executor(pure=False)
        finally:
            client.close()
        return
    if workers is None:
        workers = os.cpu_count() or 1
    if isinstance(workers, bool) or int(workers) != workers or workers < 1:
        raise ConfigError(f"must be a positive integer, got {workers!r}", field="--workers")
    if workers == 1:
        yield None
        return
    pool = ProcessPoolExecutor(max_workers=int(workers))
    try:
        yield pool
    finally:
        pool.shutdown(wait=True, cancel_futures=True)

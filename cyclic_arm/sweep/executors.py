"""Where a sweep runs: here, on local processes, or on a Dask distributed cluster."""

from __future__ import annotations

import multiprocessing
import os
import re
from collections.abc import Iterator
from concurrent.futures import Executor, ProcessPoolExecutor
from contextlib import contextmanager

from ..errors import ConfigError

__all__ = ["SCHEDULER_ADDRESS", "SINGLE_THREAD_ENV", "open_executor", "process_pool"]

#: The scheduler addresses accepted: plain TCP with a host and a port in 1..65535.
SCHEDULER_ADDRESS = re.compile(
    r"tcp://(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+):([1-9][0-9]{0,3}|[1-5][0-9]{4}|6[0-4][0-9]{3}|65[0-4][0-9]{2}"
    r"|655[0-2][0-9]|6553[0-5])")

#: Environment of the local worker processes: one BLAS/OpenMP thread each. Each
#: simulation is single-threaded Python around Pinocchio; threaded BLAS on its small
#: matrices only burns CPU (about 30 % more CPU time per run, measured), and with one
#: worker per core it oversubscribes the machine. Dask's nanny sets the same variables.
SINGLE_THREAD_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


@contextmanager
def process_pool(workers: int) -> Iterator[ProcessPoolExecutor]:
    """A pool of ``workers`` spawned processes, each with :data:`SINGLE_THREAD_ENV`.

    The variables are set in this process only while the pool exists (workers are
    spawned lazily, on submit), then restored.
    """
    saved = {k: os.environ.get(k) for k in SINGLE_THREAD_ENV}
    os.environ.update(SINGLE_THREAD_ENV)
    pool = ProcessPoolExecutor(max_workers=int(workers), mp_context=multiprocessing.get_context("spawn"))
    try:
        yield pool
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


@contextmanager
def open_executor(workers: int | None = None, scheduler: str | None = None) -> Iterator[Executor | None]:
    """An executor for the sweep's simulations, closed on exit.

    Args:
        workers: local worker processes (default: the number of CPUs), spawned with one
            BLAS thread each (:func:`process_pool`); 1 runs serially in this process
            (yields None).
        scheduler: address of a running Dask scheduler (``tcp://HOST:PORT``); then the
            work goes to that cluster through ``distributed.Client.get_executor()`` and
            ``workers`` is ignored. Needs the ``dask`` extra.

    Raises:
        ConfigError: bad ``workers``, missing ``distributed``, or an unreachable scheduler.
    """
    if scheduler is not None:
        if not isinstance(scheduler, str) or not SCHEDULER_ADDRESS.fullmatch(scheduler):
            raise ConfigError(f"must be a Dask scheduler address tcp://HOST:PORT, got {scheduler!r} (other "
                              "protocols, e.g. tls:// or ucx://, need a security or UCX setup the CLI does not "
                              "make)", field="--scheduler")
        try:
            from distributed import Client
        except ImportError as exc:
            raise ConfigError("needs dask.distributed: pip install 'cyclic_arm[dask]'", field="--scheduler") from exc
        try:
            client = Client(scheduler, timeout="10s")
        except (OSError, TimeoutError, ValueError, TypeError, ImportError) as exc:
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
    with process_pool(int(workers)) as pool:
        yield pool

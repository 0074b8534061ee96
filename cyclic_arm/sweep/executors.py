"""Where a sweep runs: here, on local processes, or on a Dask distributed cluster.

A Dask scheduler and its workers exchange pickles with the client: whoever runs them, or can
reach an unauthenticated ``tcp://`` scheduler, can run code on this machine and on every
worker. :func:`open_executor` therefore connects only to a loopback address unless remote
ones are allowed explicitly, and ``tls://`` (certificates from Dask's configuration, or a
``distributed.Security``) is the way to reach another machine: it authenticates both ends
and encrypts the connection.
"""

from __future__ import annotations

import ipaddress
import multiprocessing
import operator
import os
import re
import signal
import sys
import threading
import warnings
from collections.abc import Callable, Iterator
from concurrent.futures import Executor, ProcessPoolExecutor, ThreadPoolExecutor
from contextlib import contextmanager
from typing import Any

from ..errors import ConfigError
from ..io import INTERRUPTS

__all__ = [
    "CLOSE_TIMEOUT",
    "CONNECT_TIMEOUT",
    "SCHEDULER_ADDRESS",
    "SINGLE_THREAD_ENV",
    "SweepPool",
    "check_scheduler",
    "die_with_parent",
    "executor_slots",
    "init_worker",
    "is_loopback",
    "limit_blas_threads",
    "one_blas_thread",
    "open_executor",
    "process_pool",
    "tls_security",
]

#: The scheduler addresses accepted: TCP or TLS, with a host and a port in 1..65535.
SCHEDULER_ADDRESS = re.compile(
    r"(tcp|tls)://(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+):([1-9][0-9]{0,3}|[1-5][0-9]{4}|6[0-4][0-9]{3}|65[0-4][0-9]{2}"
    r"|655[0-2][0-9]|6553[0-5])"
)

#: Environment of the local worker processes: one BLAS/OpenMP thread each. Each
#: simulation is single-threaded Python around Pinocchio; threaded BLAS on its small
#: matrices only burns CPU (about 30 % more CPU time per run, measured), and with one
#: worker per core it oversubscribes the machine. Dask's nanny sets the same variables
#: (``distributed.nanny.pre-spawn-environ``).
SINGLE_THREAD_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}

#: How long connecting to a Dask scheduler may take, handshake included [s].
CONNECT_TIMEOUT = 10.0

_blas_limited = False


def limit_blas_threads() -> bool:
    """Bound the BLAS/OpenMP thread pools already loaded in this process to one thread.

    Uses ``threadpoolctl`` when it is installed, once per process; without it the bound
    comes only from :data:`SINGLE_THREAD_ENV`, which a library reads when it is loaded.

    Returns:
        True if ``threadpoolctl`` applied the limit (now or on an earlier call).
    """
    global _blas_limited
    if _blas_limited:
        return True
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        return False
    threadpool_limits(limits=1)  # called, not entered: the limit stays for the process's life
    _blas_limited = True
    return True


#: The thread-count functions OpenBLAS builds export, (get, set) pairs: plain, 64-bit, numpy's and scipy's.
_OPENBLAS_CALLS = tuple(
    (f"{prefix}_get_num_threads{suffix}", f"{prefix}_set_num_threads{suffix}")
    for prefix in ("openblas", "scipy_openblas")
    for suffix in ("", "64_")
)


def _openblas_pools() -> list[tuple[Callable[[], int], Callable[[int], None]]]:
    """(get, set) of the thread count of every OpenBLAS this process has loaded (Linux: /proc/self/maps)."""
    try:
        import ctypes

        with open("/proc/self/maps") as fh:
            paths = sorted({ln.split()[-1] for ln in fh if "openblas" in ln.lower() and ".so" in ln})
    except (OSError, ImportError):
        return []
    pools = []
    for path in paths:
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for get, set_ in _OPENBLAS_CALLS:
            if hasattr(lib, get) and hasattr(lib, set_):
                pools.append((getattr(lib, get), getattr(lib, set_)))
                break
    return pools


@contextmanager
def one_blas_thread() -> Iterator[None]:
    """Run the block with one BLAS thread in this process, then restore the previous counts.

    A serial sweep runs many small simulations in this process, where threaded OpenBLAS only
    spins (a tiny run took 295 ms instead of 12 ms while other jobs loaded the machine). Uses
    ``threadpoolctl`` when it is installed, else OpenBLAS's own ``*_set_num_threads`` on the
    libraries already loaded; with neither, the block runs unchanged.
    """
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        threadpool_limits = None
    if threadpool_limits is not None:
        with threadpool_limits(limits=1):
            yield
        return
    pools = _openblas_pools()
    saved = [(set_, int(get())) for get, set_ in pools]
    for set_, _ in saved:
        set_(1)
    try:
        yield
    finally:
        for set_, count in saved:
            set_(count)


def init_worker() -> None:
    """Initialiser of each local worker process: ignore SIGINT and bound the BLAS threads.

    Ctrl-C at a terminal reaches the whole process group. A worker interrupted mid-run would
    hand back a partial run (the run loop turns SIGINT into an interrupted result), and an
    idle one would die and break the pool; instead the parent cancels the pending runs and
    terminates the workers (:meth:`SweepPool.terminate_workers`).
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    die_with_parent()
    limit_blas_threads()


def die_with_parent() -> bool:
    """Have Linux send this process SIGTERM when its parent dies (``prctl(PR_SET_PDEATHSIG)``).

    A worker whose parent was SIGKILLed would otherwise live on, reparented to init, holding
    the pool's pipes (and so keeping multiprocessing's resource tracker alive too). If the
    parent is already gone when this runs, the worker ends at once.

    Returns:
        True where it applied (Linux), else False.
    """
    if not sys.platform.startswith("linux"):
        return False
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        if libc.prctl(1, int(signal.SIGTERM), 0, 0, 0) != 0:  # PR_SET_PDEATHSIG = 1
            return False
    except (OSError, AttributeError):
        return False
    parent = multiprocessing.parent_process()
    if parent is not None and os.getppid() != parent.pid:  # it died before prctl took effect
        os.kill(os.getpid(), signal.SIGTERM)
    return True


class SweepPool(ProcessPoolExecutor):
    """A pool of spawned processes (:func:`init_worker` in each) that can be stopped at once.

    Args:
        workers: the number of worker processes.
    """

    def __init__(self, workers: int) -> None:
        super().__init__(max_workers=workers, mp_context=multiprocessing.get_context("spawn"), initializer=init_worker)
        self.workers = workers

    def terminate_workers(self) -> None:
        """Send SIGTERM to every worker process, abandoning the runs they hold.

        The standard library has this only from Python 3.14; ``_processes`` (pid -> Process)
        has been there since 3.2. A worker ignores SIGINT, but not SIGTERM.
        """
        for proc in list((self._processes or {}).values()):
            if proc.is_alive():
                proc.terminate()


@contextmanager
def process_pool(workers: int) -> Iterator[SweepPool]:
    """A :class:`SweepPool` of ``workers`` processes, each with :data:`SINGLE_THREAD_ENV`.

    The variables are set in this process only while the pool exists (workers are
    spawned lazily, on submit, and inherit them), then restored. On a normal exit the pool
    waits for its runs; when an exception (e.g. KeyboardInterrupt) leaves the block, the
    pending runs are cancelled and the workers terminated, so the exit is prompt.
    """
    saved = {k: os.environ.get(k) for k in SINGLE_THREAD_ENV}
    os.environ.update(SINGLE_THREAD_ENV)
    pool = SweepPool(int(workers))
    try:
        yield pool
    except BaseException:
        pool.terminate_workers()
        raise
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def is_loopback(host: str) -> bool:
    """Whether ``host`` (an IP address or ``localhost``) is this machine's loopback.

    Any other host name counts as remote: it is not resolved (no DNS query is made), and a
    name can point anywhere.
    """
    if host.lower() == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def check_scheduler(address: Any, *, allow_remote: bool = False) -> str | None:
    """Check a Dask scheduler address before any connection.

    Args:
        address: ``tcp://HOST:PORT`` or ``tls://HOST:PORT``.
        allow_remote: accept a host that is not the loopback (the caller trusts it).

    Returns:
        None for a loopback address; for an allowed remote one, the one-line warning to show.

    Raises:
        ConfigError: a malformed address or another protocol, or a remote host without
            ``allow_remote`` (field ``--scheduler``).
    """
    m = SCHEDULER_ADDRESS.fullmatch(address) if isinstance(address, str) else None
    if m is None:
        raise ConfigError(
            f"must be a Dask scheduler address tcp://HOST:PORT or tls://HOST:PORT, got {address!r} "
            "(other protocols, e.g. ucx://, need a setup the CLI does not make)",
            field="--scheduler",
        )
    protocol, host = m.group(1), m.group(2)
    if is_loopback(host):
        return None
    if not allow_remote:
        raise ConfigError(
            f"{address!r} is not a loopback address; a Dask scheduler and its workers exchange pickled "
            "code with this process, so whoever runs or can reach them can run code here: pass "
            "--allow-remote-scheduler if the machine and the network are trusted, preferably with "
            "tls:// (docs/analysis.md, 'On another machine')",
            field="--scheduler",
        )
    if protocol == "tls":
        return (
            f"--scheduler {address} is another machine: it and its workers run code this process sends and "
            "send back pickles it loads, so they must be trusted (TLS authenticates them with your certificates)"
        )
    return (
        f"--scheduler {address} is another machine over tcp://, neither authenticated nor encrypted: the "
        "scheduler, its workers and the network must be trusted, since anyone on the way can run code here and "
        "on the workers (tls:// authenticates both ends)"
    )


def tls_security(security: Any = None) -> Any:
    """The ``distributed.Security`` for a ``tls://`` scheduler: ``security``, else Dask's configuration.

    Dask reads ``distributed.comm.tls.ca-file``, ``distributed.comm.tls.client.cert`` and
    ``distributed.comm.tls.client.key`` from its config files (``~/.config/dask/*.yaml``) or
    the environment (``DASK_DISTRIBUTED__COMM__TLS__CA_FILE`` and so on).

    Raises:
        ConfigError: no CA file or client certificate is configured, or the TLS settings are
            invalid (field ``--scheduler``).
    """
    if security is None:
        from distributed.security import Security

        try:
            security = Security()
        except (ValueError, TypeError) as exc:
            raise ConfigError(f"Dask's TLS settings are invalid: {exc}", field="--scheduler") from exc
    if not (security.tls_ca_file and security.tls_client_cert):
        raise ConfigError(
            "tls:// needs Dask's TLS settings distributed.comm.tls.ca-file, .client.cert and "
            ".client.key (in a Dask config file, or DASK_DISTRIBUTED__COMM__TLS__CA_FILE, "
            "..._CLIENT__CERT, ..._CLIENT__KEY), or a distributed.Security",
            field="--scheduler",
        )
    return security


def executor_slots(executor: Executor | None) -> int:
    """How many runs ``executor`` runs at once: its workers, or its Dask cluster's threads.

    None (serial) is 1; an executor of unknown kind counts as the number of CPUs.
    """
    if executor is None:
        return 1
    if isinstance(executor, SweepPool):
        return executor.workers
    if isinstance(executor, (ProcessPoolExecutor, ThreadPoolExecutor)):
        return int(executor._max_workers)  # private but present since Python 3.2; no public accessor
    client = getattr(executor, "_client", None)  # distributed's ClientExecutor keeps its Client there
    if client is not None:
        try:
            return max(1, sum(client.nthreads().values()))
        except (OSError, RuntimeError, ValueError):  # a closing client: fall back to the CPUs
            pass
    return os.cpu_count() or 1


def _dask_executor(
    scheduler: str, security: Any, warn: Callable[[str], None] | None, allow_remote: bool
) -> tuple[Any, Executor]:
    """Connect to ``scheduler`` (checked first); return the client and its executor."""
    warning = check_scheduler(scheduler, allow_remote=allow_remote)
    try:
        from distributed import Client
    except ImportError as exc:
        raise ConfigError("needs dask.distributed: pip install 'cyclic_arm[dask]'", field="--scheduler") from exc
    if scheduler.startswith("tls://"):
        security = tls_security(security)
    if warning is not None:
        if warn is None:
            warnings.warn(warning, stacklevel=4)
        else:
            warn(warning)
    client = _connect(Client, scheduler, security)
    return client, client.get_executor(pure=False)


def _connect(client_type: Any, scheduler: str, security: Any) -> Any:
    """A ``distributed.Client`` of ``scheduler``, connected within :data:`CONNECT_TIMEOUT` seconds.

    Dask's own timeout does not cover a peer that accepts the TCP connection and then never
    speaks (its handshake waits for ever), so the connection is made in a daemon thread and
    waited for at most the timeout (plus a grace for Dask's own error to arrive first); a
    connection still pending then is abandoned to that thread. That thread, and the threads
    Dask starts from it, block SIGINT and SIGTERM: signals go to the main thread only.

    Raises:
        ConfigError: the scheduler refused, failed or did not answer in time (field ``--scheduler``).
    """
    outcome: dict[str, Any] = {}

    def connect() -> None:
        # Dask's event-loop threads start from this one and inherit its mask: with SIGINT and
        # SIGTERM blocked in them, a Ctrl-C always reaches the main thread, where the sweep holds
        # it back while a finished row is written (io.block_interrupts masks that thread only)
        signal.pthread_sigmask(signal.SIG_BLOCK, INTERRUPTS)
        try:
            outcome["client"] = client_type(scheduler, timeout=f"{CONNECT_TIMEOUT:g}s", security=security)
        except BaseException as exc:  # handed to the waiting thread
            outcome["error"] = exc

    thread = threading.Thread(target=connect, name="dask-connect", daemon=True)
    thread.start()
    thread.join(CONNECT_TIMEOUT + 5.0)
    if thread.is_alive():
        raise ConfigError(
            f"cannot connect to the Dask scheduler {scheduler!r}: it accepted the connection but did not answer "
            f"the handshake within {CONNECT_TIMEOUT:g} s (is a Dask scheduler listening there?)",
            field="--scheduler",
        )
    exc = outcome.get("error")
    if isinstance(exc, (OSError, TimeoutError, ValueError, TypeError, RuntimeError, ImportError)):
        # ssl.SSLError is an OSError; a refused certificate often surfaces as a timeout
        msg = f"cannot connect to the Dask scheduler {scheduler!r}: {str(exc).splitlines()[0] if str(exc) else exc!r}"
        raise ConfigError(msg, field="--scheduler") from exc
    if exc is not None:
        raise exc
    return outcome["client"]


#: How long closing a Dask client may take [s]: a scheduler that stopped answering never acknowledges it.
CLOSE_TIMEOUT = 5.0


def _close_client(client: Any) -> None:
    """Close ``client`` within :data:`CLOSE_TIMEOUT`; a scheduler that is gone cannot make that an error.

    The sweep's rows are written by then: a close that times out, or finds the connection
    closed, only abandons what Dask held for this client.
    """
    try:
        client.close(timeout=CLOSE_TIMEOUT)
    except (OSError, TimeoutError, RuntimeError):  # distributed's TimeoutError is the built-in one
        pass


@contextmanager
def open_executor(
    workers: int | None = None,
    scheduler: str | None = None,
    *,
    allow_remote: bool = False,
    security: Any = None,
    warn: Callable[[str], None] | None = None,
) -> Iterator[Executor | None]:
    """An executor for the sweep's simulations, closed on exit.

    Args:
        workers: local worker processes (default: the number of CPUs), spawned with one
            BLAS thread each (:func:`process_pool`); 1 runs serially in this process
            (yields None).
        scheduler: address of a running Dask scheduler (``tcp://HOST:PORT`` or
            ``tls://HOST:PORT``); then the work goes to that cluster through
            ``distributed.Client.get_executor()`` and ``workers`` is ignored. Needs the
            ``dask`` extra.
        allow_remote: accept a scheduler that is not on the loopback (:func:`check_scheduler`).
        security: a ``distributed.Security`` for ``tls://``; default: Dask's configuration
            (:func:`tls_security`).
        warn: called with the one-line trust warning of a remote scheduler; default
            :func:`warnings.warn`.

    Raises:
        ConfigError: bad ``workers``, a bad or (without ``allow_remote``) remote scheduler,
            missing TLS settings, missing ``distributed``, or an unreachable scheduler.
    """
    if scheduler is not None:
        client, executor = _dask_executor(scheduler, security, warn, allow_remote)
        try:
            yield executor
        finally:
            _close_client(client)
        return
    if workers is None:
        workers = os.cpu_count() or 1
    try:
        count = -1 if isinstance(workers, bool) else operator.index(workers)  # any integer type, not 2.5 or "2"
    except TypeError:
        count = -1
    if count < 1:
        raise ConfigError(f"must be a positive integer, got {workers!r}", field="--workers")
    if count == 1:
        yield None
        return
    with process_pool(count) as pool:
        yield pool

"""Run a sweep on any ``concurrent.futures.Executor``: serial, local processes or Dask.

Each combination is an independent simulation (:func:`run_point`, a top-level function so
process pools and Dask workers can pickle it). The combinations are generated lazily and at
most ``max_in_flight`` runs are submitted and not yet collected at any time, so the memory
of a sweep does not grow with its number of combinations.

``sweep.csv`` while a sweep runs is its header, then one line per completed run, appended
in completion order by a single ``write`` (no fsync per row: a killed process keeps the
lines, a power cut may not). A run that is interrupted, or lost with its worker, is never
written: every line is a complete run. When the sweep ends (finished, interrupted, or with
lost runs) the file is published in index order: replaced atomically by a sorted, fsync'd
copy (or just fsync'd when already in order). The rows carry no timings, so the CSV of a
parallel run equals, byte for byte, the CSV of the serial run.

On a Dask cluster the wait for runs also watches the scheduler (:mod:`.watch`): one that
stops answering is said once, with how long the sweep waits for it, and one that does not
come back stops the sweep like a lost worker (its runs under way are lost, the rows kept).

``eps = "auto"`` is resolved before any run, in this process, once per (gain, basis) pair
(:func:`validate`): each point then runs at a number, the one a ``run`` of the same
scenario would choose, and its row records that number and the prediction behind it.
"""

from __future__ import annotations

import contextlib
import csv
import errno
import io
import operator
import os
import stat
import time
from array import array
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, BrokenExecutor, CancelledError, Executor, Future, wait
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from ..analysis.rate import convergence_rate
from ..control.cyclic import CyclicController
from ..errors import ConfigError, CyclicArmError, SimulationError
from ..io import atomic_write_bytes, block_interrupts, locked_directory, staged_file, unblock_interrupts
from ..scenario import Scenario, run_scenario
from ..scenario.build import load_scenario_robot, resolve_eps
from .executors import SweepPool, executor_slots, limit_blas_threads, one_blas_thread
from .report import REPORT_FILES
from .spec import SweepPoint, SweepSpec
from .watch import WATCH_EVERY, SchedulerLost, SchedulerWatch, cancel_quietly, scheduler_watch

__all__ = [
    "COLUMNS",
    "IN_FLIGHT_PER_SLOT",
    "TOL",
    "AutoEps",
    "RunInterrupted",
    "SweepIncomplete",
    "SweepInterrupted",
    "format_csv",
    "resolved_points",
    "run_point",
    "run_point_in_worker",
    "run_sweep",
    "validate",
]

#: Position tolerance of the ``cycles_to_1e-6`` column [rad].
TOL = 1e-6

#: Columns of ``sweep.csv``.
COLUMNS = (
    "index",
    "eps",
    "gain",
    "basis",
    "amplitude",
    "rate",
    "cycles_to_1e-6",
    "final_position",
    "final_velocity",
    "final_acceleration",
    "diverged",
    "cycles",
    "slow_radius",
    "eps_auto_limit",
)

#: What :func:`validate` resolves ``eps = "auto"`` to: per (gain, basis), the record
#: ``{"fraction", "predicted_limit", "eps"}`` of :func:`~cyclic_arm.scenario.build.resolve_eps`.
AutoEps = dict[tuple[float, str], dict[str, Any]]

#: Runs in flight per worker slot by default: two keep every worker busy while the parent
#: collects a result and submits the next.
IN_FLIGHT_PER_SLOT = 2


class RunInterrupted(KeyboardInterrupt):
    """A run stopped by SIGINT or SIGTERM before its last cycle; it is never written as a row.

    Args:
        index: the combination's index.
        cycles: the cycles it completed.
        planned: the cycles it was to run.
    """

    def __init__(self, index: int, cycles: int, planned: int) -> None:
        super().__init__(index, cycles, planned)  # the args rebuild it when a worker pickles it back
        self.index, self.cycles, self.planned = index, cycles, planned

    def __str__(self) -> str:
        return f"run {self.index} interrupted after {self.cycles} of {self.planned} cycles"


class SweepInterrupted(KeyboardInterrupt):
    """An interrupted sweep; ``sweep.csv`` holds exactly its completed runs, in index order.

    Args:
        rows: the completed rows kept in memory, sorted by index (empty with ``keep_rows=False``).
        completed: the number of completed runs (the rows of ``sweep.csv``).
        dropped: the indices of the runs under way, abandoned and not written.
        total: the sweep's number of combinations.
        lost: the indices of the runs lost with a worker before the interrupt (not written either).
    """

    def __init__(
        self, rows: list[dict[str, Any]], completed: int, dropped: list[int], total: int, lost: list[int] | None = None
    ) -> None:
        super().__init__(completed, total)
        self.rows, self.completed, self.dropped, self.total = rows, completed, dropped, total
        self.lost = sorted(lost or [])

    def __str__(self) -> str:
        text = (
            f"interrupted: {self.completed} of {self.total} runs completed; {len(self.dropped)} under way "
            "dropped, not written"
        )
        if self.lost:
            text += f"; {len(self.lost)} lost with a worker before the interrupt (indices {_indices(self.lost)})"
        return text


class SweepIncomplete(SimulationError):
    """Runs were lost with a worker (a killed process, a broken pool); the completed rows are kept.

    Args:
        message: what was lost and where the kept rows are.
        rows: the completed rows kept in memory, sorted by index (empty with ``keep_rows=False``).
        completed: the number of completed runs (the rows of ``sweep.csv``).
        lost: the indices of the runs that failed with their worker.
        not_started: how many combinations were never submitted.
        reason: what lost them, in a few words ("runs lost with a worker", or "the Dask
            scheduler stopped answering").
    """

    def __init__(
        self,
        message: str,
        *,
        rows: list[dict[str, Any]],
        completed: int,
        lost: list[int],
        not_started: int,
        reason: str = "runs lost with a worker",
    ) -> None:
        super().__init__(message)
        self.rows, self.completed, self.lost, self.not_started = rows, completed, lost, not_started
        self.reason = reason


def run_point(base: Scenario, point: SweepPoint) -> dict[str, Any]:
    """Simulate one combination and measure it.

    Returns:
        A row: the point's values, the measured convergence rate per cycle
        (:func:`cyclic_arm.analysis.rate.convergence_rate`), the first cycle after which
        the position error stays below 1e-6 rad (None if never), the final max errors
        per block, whether the run diverged, the completed cycles and ρ of the slow loop.
        ``eps`` is the number the run used [s/(kg m²)]; ``eps_auto_limit`` is, for an ε
        resolved from ``"auto"``, the predicted largest ε it is a fraction of (None when
        ε was given). A point still at ``"auto"`` is resolved by its run, as ``run`` does.

    Raises:
        RunInterrupted: SIGINT or SIGTERM stopped the run (the run loop returns the cycles
            it completed, which are not a complete run of the point).
    """
    sc = point.scenario(base)
    res = run_scenario(sc, record=False)
    if res.interrupted:
        raise RunInterrupted(point.index, res.cycles, sc.simulation.cycles)
    fin = res.final()
    eps, limit = point.eps, point.eps_auto_limit
    if eps == "auto":  # not resolved by run_sweep (a caller's own point): the run chose it, and says how
        auto = res.meta["eps_auto"]
        eps, limit = auto["eps"], auto["predicted_limit"]
    return {
        "index": point.index,
        "eps": eps,
        "gain": point.gain,
        "basis": point.basis,
        "amplitude": point.amplitude,
        "rate": convergence_rate(res),
        "cycles_to_1e-6": res.cycles_to(TOL),
        "final_position": fin.get("position"),
        "final_velocity": fin.get("velocity"),
        "final_acceleration": fin.get("acceleration"),
        "diverged": bool(res.diverged),
        "cycles": res.cycles,
        "slow_radius": float(res.meta["slow_radius"]),
        "eps_auto_limit": limit,
    }


def run_point_in_worker(base: Scenario, point: SweepPoint) -> dict[str, Any]:
    """:func:`run_point` on a Dask worker: bound its BLAS threads first (:func:`limit_blas_threads`)."""
    limit_blas_threads()
    return run_point(base, point)


def validate(spec: SweepSpec) -> AutoEps:
    """Check every gain/basis pair and amplitude before any simulation starts; resolve ``"auto"``.

    With an ε of ``"auto"``, each (gain, basis) pair gets its ε from
    :func:`~cyclic_arm.scenario.build.resolve_eps`, the function ``run`` uses: the gain and
    the basis change the predicted largest ε, the disturbance amplitude does not. It costs
    one prediction per pair (about 0.5 s on the two-link arm), made here once instead of in
    every run.

    Returns:
        The resolved ``"auto"`` per (gain, basis) (:data:`AutoEps`); empty when every ε is a number.

    Raises:
        CyclicArmError: the first bad value, naming its ``sweep.*`` field (``controller.eps``
            when the scenario's ``"auto"`` cannot be resolved for a pair).
    """
    sc = spec.scenario
    for i, a in enumerate(spec.amplitude):  # the cheap checks first: resolving "auto" takes seconds
        if isinstance(a, tuple) and len(a) != sc.cycle.n:
            raise ConfigError(
                f"must have {sc.cycle.n} entries (one per joint), got {len(a)}", field=f"sweep.amplitude[{i}]"
            )
    robot = load_scenario_robot(sc.robot) if "auto" in spec.eps else None
    eps_field = "controller.eps"
    if robot is not None and sc.controller.eps != "auto":
        eps_field = f"sweep.eps[{spec.eps.index('auto')}]"  # the list's "auto", not the scenario's
    auto: AutoEps = {}
    for g in spec.gain:
        for b in spec.basis:
            try:
                if robot is not None and (g, b) not in auto:
                    ctl = replace(sc.controller, eps="auto", gain=g, basis=b)
                    _, auto[(g, b)] = resolve_eps(replace(sc, controller=ctl), robot)
                if not _maps_from_the_robot(sc):
                    CyclicController(sc.cycle, gain=g, basis=b, law=sc.controller.law,
                                     law_options=sc.controller.options)
            except CyclicArmError as exc:
                fld = _sweep_field(exc.field, eps_field)
                raise type(exc)(f"{exc.message} (gain {g:g}, basis {b!r})", field=fld) from exc
    return auto


def _maps_from_the_robot(sc) -> bool:
    """Whether the law is ``eps-corrected`` without its maps: each run's build computes them at its ε."""
    return sc.controller.law == "eps-corrected" and not {"L", "P"} <= set(sc.controller.options)


def _sweep_field(fld: str | None, eps_field: str) -> str | None:
    """The field to name for a pair's error: the ``[sweep]`` key that set the controller's value."""
    if fld == "controller.basis":
        return "sweep.basis"
    if fld == "controller.eps":
        return eps_field
    if fld is not None and fld.startswith(("robot", "cycle.", "controller.options.")):  # not a [sweep] key
        return fld
    return "sweep.gain"  # the gain, or a law option checked together with it


def resolved_points(spec: SweepSpec, auto: AutoEps) -> Iterator[SweepPoint]:
    """The combinations in product order, an ε of ``"auto"`` replaced by its pair's number from ``auto``."""
    for p in spec.iter_points():
        if p.eps == "auto":
            rec = auto[(p.gain, p.basis)]
            p = replace(p, eps=rec["eps"], eps_auto_limit=rec["predicted_limit"])
        yield p


def _cell(x: Any) -> str:
    if x is None:
        return ""
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, float):
        return repr(x)
    if isinstance(x, tuple):
        return ";".join(repr(float(v)) for v in x)
    return str(x)


def _line(cells: Iterable[str]) -> bytes:
    """One CSV line, as :func:`format_csv` writes it."""
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(cells)
    return buf.getvalue().encode()


def format_csv(rows: list[dict[str, Any]]) -> str:
    """CSV text of ``rows`` (sorted by index), floats at full precision."""
    lines = [_line(COLUMNS)] + [_line(_cell(r[c]) for c in COLUMNS) for r in sorted(rows, key=lambda r: r["index"])]
    return b"".join(lines).decode()


class _LiveCSV:
    """``sweep.csv`` of a running sweep: a fresh header, rows appended, published in index order."""

    def __init__(self, path: Path) -> None:
        self.path = path
        # the directory is this sweep's until publish: another sweep would replace its rows
        self._lock = contextlib.ExitStack()
        try:
            self._lock.enter_context(locked_directory(path.parent, wait=False))
        except BlockingIOError as exc:
            raise ConfigError(
                f"another process is writing into {path.parent} (a sweep or a save); wait for it "
                "or choose another directory",
                field="--out",
            ) from exc
        try:
            # a previous sweep's report would stand beside this sweep's rows if this one ends
            # without its own (interrupted, killed, or too large for a report): it goes first
            for name in REPORT_FILES:
                _remove_file(path.parent / name)
            atomic_write_bytes(path, _line(COLUMNS))  # a previous sweep's file is replaced at once, never mixed in
            self.fd: int | None = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CLOEXEC)
            self.size = os.fstat(self.fd).st_size  # [bytes] the complete lines written so far
        except BaseException:
            self._lock.close()
            raise

    def append(self, row: dict[str, Any]) -> None:
        """Append ``row`` with one ``write``: a line is in the file whole or not at all.

        A write that stops short (a full disk takes part of a line, then refuses the rest) is
        undone: the file is cut back to its last complete line (shrinking takes no space), and
        the OSError (ENOSPC) names the file.

        Raises:
            OSError: the line could not be written whole; the file holds the lines before it.
        """
        line = _line(_cell(row[c]) for c in COLUMNS)
        try:
            written = os.write(self.fd, line)
            if written != len(line):
                raise OSError(
                    errno.ENOSPC, f"{os.strerror(errno.ENOSPC)} (wrote {written} of the row's {len(line)} bytes)"
                )
        except OSError as exc:
            os.ftruncate(self.fd, self.size)
            if exc.filename is None:
                exc.filename = str(self.path)
            raise
        self.size += written

    def publish(self) -> int:
        """Close the file and put its rows in index order (atomically, fsync'd); return the row count."""
        try:
            if self.fd is not None:
                fd, self.fd = self.fd, None
                os.close(fd)
            return _sort_csv(self.path)
        finally:
            self._lock.close()


def _remove_file(path: Path) -> None:
    """Remove ``path`` unless it is a directory (a link is removed, never followed)."""
    try:
        if not stat.S_ISDIR(os.lstat(path).st_mode):
            path.unlink()
    except FileNotFoundError:
        pass


def _sort_csv(path: Path) -> int:
    """Rewrite the CSV at ``path`` with its rows in index order, in bounded memory.

    Only the index, offset and length of each line are held (24 bytes a row); the lines are
    copied in order into a temporary file that then replaces ``path``. A file already in
    order is fsync'd in place.

    Returns:
        The number of rows.
    """
    index, offset, length = array("q"), array("q"), array("q")
    with open(path, "rb") as fh:
        pos = len(fh.readline())
        for line in fh:
            index.append(int(line[: line.index(b",")]))
            offset.append(pos)
            length.append(len(line))
            pos += len(line)
        keys = np.frombuffer(index, dtype=np.int64) if index else np.zeros(0, np.int64)
        if np.all(keys[1:] > keys[:-1]):
            os.fsync(fh.fileno())
            return len(index)
        order = np.argsort(keys, kind="stable")
        with staged_file(path) as staged:
            fh.seek(0)
            staged.file.write(fh.readline())
            for i in order:
                fh.seek(offset[i])
                staged.file.write(fh.read(length[i]))
            staged.commit()
    return len(index)


def _lost_run_errors() -> tuple[type[BaseException], ...]:
    """The exceptions of a run lost with its worker, not of the run itself."""
    errors: tuple[type[BaseException], ...] = (BrokenExecutor, CancelledError, RunInterrupted)
    try:
        from distributed import KilledWorker  # Dask gave up on the run after its workers died
    except ImportError:
        return errors
    return (*errors, KilledWorker)


def _succeeded(fut: Future) -> bool:
    """Whether ``fut`` has finished with a result (without waiting)."""
    return fut.done() and not fut.cancelled() and fut.exception(timeout=0) is None


def _describe(exc: BaseException) -> str:
    if isinstance(exc, BrokenExecutor):
        return "a worker process died (killed, or out of memory)"
    if isinstance(exc, SchedulerLost):
        return str(exc)
    text = str(exc).splitlines()[0] if str(exc) else ""
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _in_flight_bound(executor: Executor | None, max_in_flight: int | None) -> int:
    if max_in_flight is None:
        return IN_FLIGHT_PER_SLOT * executor_slots(executor)
    try:
        bound = -1 if isinstance(max_in_flight, bool) else operator.index(max_in_flight)
    except TypeError:
        bound = -1
    if bound < 1:
        raise ConfigError(f"must be a positive integer, got {max_in_flight!r}", field="max_in_flight")
    return bound


def _indices(indices: list[int], most: int = 8) -> str:
    shown = ", ".join(str(i) for i in sorted(indices)[:most])
    return shown + (f", … ({len(indices)} in all)" if len(indices) > most else "")


#: Wall time [s] a local pool's workers take to start (spawned interpreters importing the package:
#: 3.2 s of CPU for two, measured, in parallel on two cores) before they return a first row.
WORKER_START_S = 2.0


def stays_serial(first_s: float, remaining: int, *, slots: int, start_s: float) -> bool:
    """Whether ``remaining`` runs of ``first_s`` [s] each finish sooner here than on ``slots`` new workers.

    Serial takes first_s·remaining; the pool takes first_s·⌈remaining/slots⌉ after ``start_s``.
    """
    return first_s * remaining <= first_s * -(-remaining // max(1, slots)) + start_s


def run_sweep(
    spec: SweepSpec,
    *,
    executor: Executor | None = None,
    out: str | Path | None = None,
    progress: Callable[[int, int], None] | None = None,
    max_in_flight: int | None = None,
    keep_rows: bool = True,
    serial_when_short: bool = False,
    note: Callable[[str], None] | None = None,
) -> list[dict[str, Any]]:
    """Run every combination of ``spec``; ``out`` is this sweep's until its ``sweep.csv`` is published.

    ``progress(0, total)`` is called once the sweep has started (its checks passed, ``out`` locked).

    Args:
        spec: the sweep.
        executor: where the simulations run (any ``concurrent.futures.Executor``, e.g. a
            :class:`~cyclic_arm.sweep.executors.SweepPool` or
            ``distributed.Client.get_executor()``); None runs them here, one after the other.
        out: directory for ``sweep.csv``: rows appended as runs complete, published in index
            order at the end (see the module's docstring).
        progress: called as ``progress(done, total)`` after each row.
        max_in_flight: most runs submitted and not yet collected; default
            :data:`IN_FLIGHT_PER_SLOT` per worker slot (:func:`executor_slots`).
        keep_rows: keep the rows in memory to return them; False keeps the memory flat for
            a huge sweep (read the rows from ``sweep.csv``) and returns an empty list.
        serial_when_short: with a local :class:`~cyclic_arm.sweep.executors.SweepPool`, run the
            first point here and stay here when the rest would finish sooner than starting the
            workers (:func:`stays_serial`, :data:`WORKER_START_S`); the pool is then never started.
        note: called with one line when ``serial_when_short`` keeps the sweep here, and, on a
            Dask executor, when its scheduler stops answering (what the sweep waits for, and
            how long), answers again, or has no workers
            (:class:`~cyclic_arm.sweep.watch.SchedulerWatch`).

    Returns:
        The rows, sorted by index.

    Raises:
        SweepInterrupted: SIGINT or SIGTERM (a KeyboardInterrupt subclass). Pending runs
            are cancelled, runs under way dropped, and ``sweep.csv`` holds the completed ones.
        SweepIncomplete: runs lost with a worker (a broken pool stops the sweep; Dask's
            KilledWorker loses that run only), or with a Dask scheduler that stopped answering
            and did not come back within the wait announced (it stops the sweep); the
            completed rows are in ``sweep.csv``.
        CyclicArmError: a bad value or an ``"auto"`` that cannot be resolved, before any run
            (:func:`validate`); ``ConfigError`` (field ``--out``) when another sweep or save
            is writing into ``out``.
    """
    auto = validate(spec)
    bound = _in_flight_bound(executor, max_in_flight)
    total = spec.size
    # sweep.csv begun and the start reported as one step: an interrupt lands before both (nothing
    # written) or after both (the interrupted sweep's file, published below), never between them
    block_interrupts()
    try:
        live = _LiveCSV(Path(out) / "sweep.csv") if out is not None else None
    except BaseException:
        unblock_interrupts()
        raise
    rows: list[dict[str, Any]] = []
    state = {"done": 0}
    running: dict[Future, int] = {}  # the parallel runs submitted and not yet collected
    current: list[int] = []  # the serial run under way
    lost: list[int] = []
    causes: list[BaseException] = []

    def done(row: dict[str, Any], *, report: bool = True) -> None:
        if live is not None:
            live.append(row)
        state["done"] += 1
        if keep_rows:
            rows.append(row)
        if progress is not None and report:
            progress(state["done"], total)

    try:
        try:
            if progress is not None:
                progress(0, total)  # the sweep has started: its checks passed, its sweep.csv is fresh
        finally:
            unblock_interrupts()
        points = resolved_points(spec, auto)

        def serial(some: Iterable[SweepPoint]) -> None:
            with one_blas_thread():  # many small runs here: threaded BLAS would only spin
                for p in some:
                    current[:] = [p.index]
                    row = run_point(spec.scenario, p)
                    block_interrupts()  # the finished row is written and counted, or listed as dropped
                    try:
                        current.clear()
                        done(row)
                    finally:
                        unblock_interrupts()

        if serial_when_short and isinstance(executor, SweepPool) and total > 1:
            start = time.perf_counter()
            serial([next(points)])
            first_s, slots = time.perf_counter() - start, executor_slots(executor)
            if stays_serial(first_s, total - 1, slots=slots, start_s=WORKER_START_S):
                executor = None
                if note is not None:
                    note(f"runs take {first_s:.2g} s: the other {total - 1} run here, serially, sooner than "
                         f"starting {slots} workers would let them")
        if executor is None:
            serial(points)
        else:
            watch = scheduler_watch(executor, note)
            _run_parallel(spec.scenario, points, executor, bound, running, done, lost, causes, watch)
    except KeyboardInterrupt as exc:
        cancel_quietly(running)
        for fut in sorted((f for f in running if _succeeded(f)), key=running.__getitem__):
            done(fut.result(), report=False)  # finished before the interrupt, not yet collected: a complete run
            del running[fut]
        dropped = sorted([*current, *running.values()])
        completed = live.publish() if live is not None else state["done"]
        raise SweepInterrupted(sorted(rows, key=lambda r: r["index"]), completed, dropped, total, lost) from exc
    except BaseException:
        cancel_quietly(running)
        if live is not None:
            live.publish()
        raise
    completed = live.publish() if live is not None else state["done"]
    rows.sort(key=lambda r: r["index"])
    if causes:  # runs lost, or a broken executor that refused the next submission
        not_started = total - completed - len(lost)
        where = f" in {live.path}" if live is not None else ""
        parts = [f"{len(lost)} of {total} runs lost (indices {_indices(lost)})"] if lost else []
        parts += [f"{not_started} not started"] if not_started else []
        # the scheduler's loss explains the runs Dask cancelled with the connection too
        cause = next((c for c in causes if isinstance(c, SchedulerLost)), causes[0])
        msg = (
            f"{_describe(cause)}: {' and '.join(parts)}; the {completed} completed rows are kept{where}; "
            "run the sweep again for the rest"
        )
        lost_with = "the Dask scheduler stopped answering" if isinstance(cause, SchedulerLost) else None
        reason = lost_with or "runs lost with a worker"
        raise SweepIncomplete(
            msg, rows=rows, completed=completed, lost=sorted(lost), not_started=not_started, reason=reason
        )
    return rows


def _run_parallel(
    base: Scenario,
    points: Iterator[SweepPoint],
    executor: Executor,
    bound: int,
    running: dict[Future, int],
    done: Callable[[dict[str, Any]], None],
    lost: list[int],
    causes: list[BaseException],
    watch: SchedulerWatch | None = None,
) -> None:
    """Keep at most ``bound`` runs in ``running``, collect each as it completes.

    A run lost with its worker goes to ``lost`` (its error to ``causes``); after a broken
    executor (every later submit would fail) nothing more is submitted. With a ``watch`` (a
    Dask executor) the wait looks at the scheduler every :data:`~cyclic_arm.sweep.watch.WATCH_EVERY`
    seconds; nothing is submitted while it does not answer, and when it is lost for good the
    runs under way are lost with it (:class:`~cyclic_arm.sweep.watch.SchedulerLost` in ``causes``).
    """
    lost_errors = _lost_run_errors()
    dask = getattr(executor, "_client", None) is not None  # distributed's ClientExecutor
    fn = run_point_in_worker if dask else run_point  # a local pool bounds its threads in init_worker
    broken = gone = False

    def scheduler_lost(finished: set[Future]) -> bool:
        """Look at the scheduler; when it is lost, the runs under way (not ``finished``) are lost with it."""
        try:
            watch.check()
        except SchedulerLost as exc:
            lost.extend(running.pop(f) for f in [f for f in running if f not in finished])
            causes.append(exc)
            return True
        return False

    while True:
        while not broken and (watch is None or watch.answering) and len(running) < bound:
            p = next(points, None)
            if p is None:
                break
            try:
                running[executor.submit(fn, base, p)] = p.index
            except BrokenExecutor as exc:
                causes.append(exc)
                broken = True
            except Exception:
                # a Dask client that closed between two looks refuses the submission: its scheduler is gone
                if watch is None or not scheduler_lost(set()):
                    raise
                broken = gone = True
        if not running and (watch is None or watch.answering or gone):
            return
        if watch is None:
            finished, _ = wait(running, return_when=FIRST_COMPLETED)
        else:
            if running:
                finished, _ = wait(running, timeout=WATCH_EVERY, return_when=FIRST_COMPLETED)
            else:  # every run was lost with the connection: wait for the scheduler, or for its end
                time.sleep(WATCH_EVERY)
                finished = set()
            if finished:
                watch.heard()
            # a run that finished as the scheduler went is collected below; the rest are lost
            if not gone and scheduler_lost(finished):
                broken = gone = True
        for fut in sorted(finished, key=running.__getitem__):
            block_interrupts()  # a collected row is written and counted before a Ctrl-C acts
            try:
                index = running.pop(fut)
                try:
                    row = fut.result()
                except lost_errors as exc:
                    lost.append(index)
                    causes.append(exc)
                    broken = broken or isinstance(exc, BrokenExecutor)
                else:
                    done(row)
            finally:
                unblock_interrupts()
        if gone:  # what finished with the scheduler's last answer is collected; nothing else will come
            return

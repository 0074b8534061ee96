"""Run a sweep on any ``concurrent.futures.Executor``: serial, local processes or Dask.

Each combination is an independent simulation (:func:`run_point`, a top-level function
so process pools and Dask workers can pickle it). Rows are collected as they complete,
and ``sweep.csv`` is rewritten atomically after each one, in index order: an interrupted
sweep keeps every completed row. The rows carry no timings, so the CSV of a parallel run
equals, byte for byte, the CSV of the serial run.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Callable
from concurrent.futures import Executor, as_completed
from pathlib import Path
from typing import Any

from ..analysis.rate import convergence_rate
from ..control.cyclic import CyclicController
from ..errors import ConfigError, CyclicArmError
from ..io import atomic_write_bytes
from ..scenario import Scenario, run_scenario
from .spec import SweepPoint, SweepSpec

__all__ = ["COLUMNS", "TOL", "format_csv", "run_point", "run_sweep", "validate"]

#: Position tolerance of the ``cycles_to_1e-6`` column [rad].
TOL = 1e-6

#: Columns of ``sweep.csv``.
COLUMNS = (
    "index", "eps", "gain", "basis", "amplitude", "rate", "cycles_to_1e-6", "final_position", "final_velocity",
    "final_acceleration", "diverged", "cycles", "slow_radius",
)


def run_point(base: Scenario, point: SweepPoint) -> dict[str, Any]:
    """Simulate one combination and measure it.

    Returns:
        A row: the point's values, the measured convergence rate per cycle
        (:func:`cyclic_arm.analysis.rate.convergence_rate`), the first cycle after which
        the position error stays below 1e-6 rad (None if never), the final max errors
        per block, whether the run diverged, the completed cycles and ρ of the slow loop.
    """
    res = run_scenario(point.scenario(base), record=False)
    fin = res.final()
    return {
        "index": point.index,
        "eps": point.eps,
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
    }


def validate(spec: SweepSpec) -> None:
    """Check every gain/basis pair and amplitude before any simulation starts.

    Raises:
        CyclicArmError: the first bad value, naming its ``sweep.*`` field.
    """
    sc = spec.scenario
    for g in spec.gain:
        for b in spec.basis:
            try:
                CyclicController(sc.cycle, gain=g, basis=b, law=sc.controller.law, law_options=sc.controller.options)
            except CyclicArmError as exc:
                fld = "sweep.basis" if exc.field == "controller.basis" else "sweep.gain"
                raise type(exc)(f"{exc.message} (gain {g:g}, basis {b!r})", field=fld) from exc
    for i, a in enumerate(spec.amplitude):
        if isinstance(a, tuple) and len(a) != sc.cycle.n:
            raise ConfigError(f"must have {sc.cycle.n} entries (one per joint), got {len(a)}",
                              field=f"sweep.amplitude[{i}]")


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


def format_csv(rows: list[dict[str, Any]]) -> str:
    """CSV text of ``rows`` (sorted by index), floats at full precision."""
    buf = io.StringIO()
    wr = csv.writer(buf, lineterminator="\n")
    wr.writerow(COLUMNS)
    for row in sorted(rows, key=lambda r: r["index"]):
        wr.writerow([_cell(row[c]) for c in COLUMNS])
    return buf.getvalue()


def run_sweep(
    spec: SweepSpec,
    *,
    executor: Executor | None = None,
    out: str | Path | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> list[dict[str, Any]]:
    """Run every combination of ``spec``.

    Args:
        spec: the sweep.
        executor: where the simulations run (any ``concurrent.futures.Executor``, e.g. a
            ``ProcessPoolExecutor`` or ``distributed.Client.get_executor()``); None runs
            them here, one after the other.
        out: directory for ``sweep.csv``, rewritten atomically after each completed row.
        progress: called as ``progress(done, total)`` after each row.

    Returns:
        The rows, sorted by index. On KeyboardInterrupt the pending work is cancelled,
        the completed rows stay in ``sweep.csv`` and the interrupt propagates.
    """
    validate(spec)
    points = spec.points()
    csv_path = Path(out) / "sweep.csv" if out is not None else None
    rows: list[dict[str, Any]] = []

    def done(row: dict[str, Any]) -> None:
        rows.append(row)
        if csv_path is not None:
            atomic_write_bytes(csv_path, format_csv(rows).encode())
        if progress is not None:
            progress(len(rows), len(points))

    if executor is None:
        for p in points:
            done(run_point(spec.scenario, p))
    else:
        futures = [executor.submit(run_point, spec.scenario, p) for p in points]
        try:
            for fut in as_completed(futures):
                done(fut.result())
        except BaseException:
            for fut in futures:
                fut.cancel()
            raise
    return sorted(rows, key=lambda r: r["index"])

"""Sweeps of a scenario over ε, gain, basis and disturbance amplitude, on any Executor."""

from .report import format_markdown, plot_sweep
from .run import COLUMNS, RunInterrupted, SweepIncomplete, SweepInterrupted, format_csv, run_point, run_sweep
from .spec import MAX_POINTS, SweepPoint, SweepSpec, load_sweep, parse_sweep

__all__ = [
    "COLUMNS",
    "MAX_POINTS",
    "RunInterrupted",
    "SweepIncomplete",
    "SweepInterrupted",
    "SweepPoint",
    "SweepSpec",
    "format_csv",
    "format_markdown",
    "load_sweep",
    "parse_sweep",
    "plot_sweep",
    "run_point",
    "run_sweep",
]

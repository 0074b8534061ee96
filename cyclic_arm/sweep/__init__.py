"""Sweeps of a scenario over ε, gain, basis and disturbance amplitude, on any Executor."""

from .report import format_markdown, plot_sweep
from .run import COLUMNS, format_csv, run_point, run_sweep
from .spec import SweepPoint, SweepSpec, load_sweep, parse_sweep

__all__ = [
    "COLUMNS",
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

"""Figures (matplotlib): convergence curves, one cycle's signals, the figures of a run."""

from .figures import POINT_MARKERS, plot_convergence, plot_cycle_signal
from .run import write_run_plots

__all__ = ["POINT_MARKERS", "plot_convergence", "plot_cycle_signal", "write_run_plots"]

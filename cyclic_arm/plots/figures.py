"""Figures of a run: convergence curves and one cycle's signals.

They are drawn on :class:`matplotlib.figure.Figure` objects, never through pyplot, so that
importing this module leaves the user's backend alone.

Reads :class:`~cyclic_arm.results.Results` only. Used by ``cyclic-arm run --plots`` and
``cyclic-arm paper``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from ..errors import ConfigError
from ..results import Results

__all__ = ["POINT_MARKERS", "plot_convergence", "plot_cycle_signal"]

#: Markers of points 1, 2, 3 as in the paper's Figures 6–8 (then cycling).
POINT_MARKERS = ("*", "x", "o", "s", "^", "v", "d", "+")


def plot_convergence(
    values: np.ndarray,
    path: str | Path,
    *,
    ylabel: str,
    title: str = "",
) -> Path:
    """Semilog plot of a (cycles, r) array of per-point errors against the cycle number.

    Args:
        values: errors per cycle (rows) and point (columns); non-positive values are
            clipped to the smallest positive float so they remain visible.
        path: PNG file to write.
        ylabel: label of the y axis, with its unit.
        title: figure title.
    """
    values = np.asarray(values, float)
    if values.ndim != 2 or values.shape[0] == 0:
        raise ConfigError(f"need a non-empty (cycles, r) array, got shape {values.shape}", field="plots")
    fig = Figure(figsize=(6, 4))
    ax = fig.subplots()
    cyc = np.arange(1, values.shape[0] + 1)
    for k in range(values.shape[1]):
        ax.semilogy(cyc, np.maximum(values[:, k], np.finfo(float).tiny), linestyle="-", linewidth=0.6,
                    marker=POINT_MARKERS[k % len(POINT_MARKERS)], label=f"point {k + 1}")
    ax.set_xlabel("cycle")
    ax.xaxis.get_major_locator().set_params(integer=True)
    ax.grid(True, which="both", alpha=0.3)
    return _finish(fig, ax, path, ylabel, title)


def plot_cycle_signal(
    res: Results,
    cycle: int,
    signal: str,
    path: str | Path,
    *,
    title: str = "",
) -> Path:
    """Joint positions, velocities or torques during one cycle, interval ends marked.

    Args:
        res: a run recorded with a trajectory.
        cycle: 1-based cycle number.
        signal: ``"q"`` [rad], ``"v"`` [rad/s] or ``"tau"`` [N m].
        path: PNG file to write.
        title: figure title.
    """
    if res.trajectory is None:
        raise ConfigError("the run has no recorded trajectory (record=True)", field="plots")
    if signal not in ("q", "v", "tau"):
        raise ConfigError(f"signal must be q, v or tau, got {signal!r}", field="plots")
    if res.durations is None:
        raise ConfigError("the results carry no interval durations", field="plots")
    durations = res.durations
    period = float(np.sum(durations))
    tr = res.trajectory
    t0 = (cycle - 1) * period
    sel = (tr.t > t0 - 1e-12) & (tr.t <= t0 + period + 1e-12)
    if not np.any(sel):
        raise ConfigError(f"cycle {cycle} is not in the recorded trajectory", field="plots")
    data = getattr(tr, signal)[sel]
    label = {"q": "position [rad]", "v": "velocity [rad/s]", "tau": "torque [N m]"}[signal]
    fig = Figure(figsize=(6, 4))
    ax = fig.subplots()
    for j in range(data.shape[1]):
        ax.plot(tr.t[sel] - t0, data[:, j], label=f"joint {j + 1}")
    for t_end in np.cumsum(durations):
        ax.axvline(t_end, color="0.5", linestyle=":", linewidth=0.8)
    ax.axhline(0.0, color="0.3", linewidth=0.5)
    ax.set_xlabel(f"time in cycle {cycle} [s]")
    ax.grid(True, alpha=0.3)
    return _finish(fig, ax, path, label, title)


def _finish(fig: Figure, ax: Axes, path: str | Path, ylabel: str, title: str) -> Path:
    """Label, legend, save as PNG [110 dpi] and close a figure; returns the path."""
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title)
    ax.legend()
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    return path
